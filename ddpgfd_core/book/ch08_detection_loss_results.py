"""Chapter 08's readers of the shipped pixel results: the detection probe, the scripted demonstrator's tolerance,
the pixel runs (one hour each, by reading and encoder; over seeds; beside Table 1), the perceived-state probe and the
shipped pixel policies. Everything here reads ``data/``; nothing trains."""

from __future__ import annotations

import csv
import json
import os
from typing import Any, Sequence

import numpy as np

from ddpgfd_core.book.ch08_detection_loss import NAMES, TASK
from ddpgfd_core.book.runtime import RESULTS_DIR, ROOT
from ddpgfd_core.run.runs import read_metrics

PIXEL_POLICY = os.path.join(ROOT, "data", "checkpoints", "pick_and_place_ours_pixels_s0.pt")
PIXEL_RUN_CSV = os.path.join(RESULTS_DIR, "learning_pick_and_place_ours_pixels.csv")
PROBE_CSV = os.path.join(RESULTS_DIR, "detection_probe.csv")
PROBE_JSON = os.path.join(RESULTS_DIR, "detection_probe.json")
GRASP_JSON = os.path.join(RESULTS_DIR, "grasp_precision.json")
PIXEL_FIXES_DIR = os.path.join(RESULTS_DIR, "fidelity_pixels")
"""The pixel runs with the fidelity fixes and detection pre-training (``python -m ddpgfd_core sweep
--aggregate-only --out data/runs/fidelity_pixels --results data/results/fidelity_pixels``): ``curves.csv`` holds
every evaluation line, with the detection errors logged beside it."""
PERCEIVED_JSON = os.path.join(RESULTS_DIR, "perceived_state_probe.json")
"""``benchmarks/perceived_state_probe.py``: the shipped state policy told the positions of detection heads trained as
a pixel run trains them, with more updates, and with scenes of the scripted demonstrator among their frames."""
PIXEL_RUNS_JSON = os.path.join(RESULTS_DIR, "pixel_runs.json")
"""``benchmarks/pixel_runs.py``: the pixel runs by the actor's input and by how the encoder learns, one hour each."""
PIXEL_SEEDS_JSON = os.path.join(RESULTS_DIR, "pixel_runs_seeds.json")
"""``benchmarks/pixel_runs.py`` over the seeds of the frozen-encoder, full-state pixel runs of ``ours`` and
``rainbow_ddpg`` on pick-and-place: one row per run, and the seeds of each (method, reading, encoder) together."""
PIXEL_FIXES_ARCHIVE = os.path.join(ROOT, "data", "runs", "fidelity_pixels")
"""The archived pixel runs those results are aggregated from (``python -m ddpgfd_core archive``)."""
PIXEL_FIXES_POLICY = os.path.join(ROOT, "data", "checkpoints", "pick_and_place_ours_pixels_fixes_s0.pt")
"""The exported last checkpoint of the pixel run with the fixes, seed 0."""
DET_FIELDS = ("det_err_object", "det_err_gripper", "det_err_target")


def read_csv_rows(path: str) -> tuple[list[str], list[dict[str, float]]]:
    """(column names, rows with every value as a float; empty cells NaN) of a results CSV."""
    if not os.path.isfile(path):
        raise ValueError(f"{path!r} does not exist; it ships in data/results/ (see its JSON for the command).")
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        rows = [{k: float(v) if v not in ("", None) else float("nan") for k, v in r.items()} for r in reader]
        return list(reader.fieldnames or []), rows


def probe_curve(path: str = PROBE_CSV) -> dict[str, np.ndarray]:
    """``benchmarks/detection_probe``'s curve: ``detection_updates``, ``wall_s`` and the held-out ``object``,
    ``gripper``, ``target`` errors (metres), as arrays."""
    columns, rows = read_csv_rows(path)
    missing = [c for c in ("detection_updates", *NAMES) if c not in columns]
    if missing:
        raise ValueError(f"{path!r} lacks the columns {missing}.")
    return {c: np.array([r[c] for r in rows]) for c in columns}


def read_json(path: str) -> dict[str, Any]:
    if not os.path.isfile(path):
        raise ValueError(f"{path!r} does not exist; it ships in data/results/.")
    with open(path) as f:
        return json.load(f)


def grasp_tolerance(path: str = GRASP_JSON, task: str = TASK) -> dict[str, dict[str, np.ndarray]]:
    """``benchmarks/grasp_precision``: the scripted demonstrator's success when it is given the object's (grasp
    point's) or the goal's position ``error_m`` metres off. {"object"|"goal": {"error_m", "success_rate",
    "episodes"}} for ``task`` (5-D actions)."""
    record = read_json(path)
    out: dict[str, dict[str, np.ndarray]] = {}
    for what in ("object", "goal"):
        rows = sorted((r for r in record["results"] if r["task"] == task and r["wrong"] == what),
                      key=lambda r: r["error_m"])
        if not rows:
            raise ValueError(f"{path!r} has no rows for task={task!r}, wrong={what!r}.")
        out[what] = {k: np.array([r[k] for r in rows]) for k in ("error_m", "success_rate", "episodes")}
    return out


def tolerated_error(tolerance: dict[str, np.ndarray], min_success: float = 0.99) -> float:
    """The largest tested offset (metres) at which the demonstrator still succeeds in at least ``min_success`` of
    the episodes."""
    ok = tolerance["error_m"][tolerance["success_rate"] >= min_success]
    return float(ok.max()) if ok.size else 0.0


def demonstrator_success_at(tolerance: dict[str, np.ndarray], error_m: float) -> float:
    """The demonstrator's success rate with a position ``error_m`` metres off, interpolated linearly between the
    tested offsets; NaN beyond the largest one tested (no extrapolation)."""
    e, s = tolerance["error_m"], tolerance["success_rate"]
    if not 0.0 <= error_m <= e.max():
        return float("nan")
    return float(np.interp(error_m, e, s))


def logged_detection_curves(path: str | None = None, task: str = TASK) -> dict[str, dict[str, np.ndarray]]:
    """The detection errors each pixel run logged against env steps, from a results ``curves.csv`` (default:
    ``PIXEL_FIXES_DIR``'s): {"<method> seed <s>": {"env_steps", "wall_s", "success_rate", "det_err_object",
    "det_err_gripper", "det_err_target"}} as arrays (metres; the mean over the actor batches since the evaluation
    before, i.e. on training batches, not held-out frames). Evaluations without a logged actor update are left
    out. Empty when the file is absent (no pixel run with the fixes has been archived)."""
    path = path or os.path.join(PIXEL_FIXES_DIR, "curves.csv")
    if not os.path.isfile(path):
        return {}
    runs: dict[str, list[dict[str, str]]] = {}
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            if r["task"] == task and r["obs"] == "pixels" and all(r.get(k) not in ("", None) for k in DET_FIELDS):
                runs.setdefault(f"{r['method']} seed {r['seed']}", []).append(r)
    out = {}
    for label, rows in runs.items():
        rows.sort(key=lambda r: int(float(r["env_steps"])))
        out[label] = {k: np.array([float(r[k]) if r[k] != "" else np.nan for r in rows])
                      for k in ("env_steps", "wall_s", "success_rate", *DET_FIELDS)}
    return out


def detection_pretrain_lines(archive: str | None = None) -> dict[str, dict[str, Any]]:
    """The ``detection_pretrain`` line of each archived pixel run's ``metrics.jsonl`` (default archive:
    ``PIXEL_FIXES_ARCHIVE``), by run folder name: the detection errors on its training batches before and after
    pre-training (``first_det_err_*``, ``det_err_*``, metres), the updates and frames. Empty without runs."""
    archive = archive or PIXEL_FIXES_ARCHIVE
    out: dict[str, dict[str, Any]] = {}
    if not os.path.isdir(archive):
        return out
    for name in sorted(os.listdir(archive)):
        first = next((row for row in read_metrics(os.path.join(archive, name)) if row.get("kind") ==
                      "detection_pretrain"), None)
        if first is not None:
            out[name] = first
    return out


def perceived_state_rows(path: str = PERCEIVED_JSON) -> list[dict[str, Any]]:
    """One row per probed head: how it was trained (detection updates, demonstrator scenes), the state policy's
    success told the true state and each set of the head's positions (``success_rate``, fractions), the episodes,
    the head's held-out errors (cm) on the true-state episodes' frames, by where the goal was, and its errors (cm)
    on its last 100 training batches (``train_errors_cm``)."""
    d = read_json(path)
    return [{"detection_steps": h["detection_steps"], "demonstrator_scenes": h["demonstrator_scenes"],
             "episodes": d["episodes"], "policy": os.path.basename(d["policy"]), "success_rate": h["success_rate"],
             "errors_cm": h["held_out_errors_cm"], "train_errors_cm": h["train_errors_cm"]} for h in d["heads"]]


def pixel_run_rows(path: str = PIXEL_RUNS_JSON) -> list[dict[str, Any]]:
    """One row per pixel run of ``benchmarks/pixel_runs.py``: its reading of the actor's input, its encoder, seed,
    env steps in its budget and their rate, best and last 20-episode evaluation, final test (fraction of
    ``final_test_episodes``) and its detection errors (cm) at the end."""
    keys = ("actor_inputs", "encoder", "seed", "env_steps", "env_steps_per_s", "best_eval", "last_eval",
            "final_test", "final_test_episodes", "det_errors_cm")
    return [{k: r[k] for k in keys} for r in read_json(path)["runs"]]


def pixel_seed_groups(path: str = PIXEL_SEEDS_JSON) -> list[dict[str, Any]]:
    """One entry per (method, actor_inputs, encoder, bf16_encoder) of ``pixel_runs_seeds.json`` run at two or more
    seeds: its seeds, each seed's final test (fraction of ``final_test_episodes``), env steps and run commit, and the
    other configuration fields in which the file's runs differ (``other_differences``). A run whose encoder ran at
    another precision (``bf16_encoder``, resolved from the CPU it started on) is never in the same group."""
    d = read_json(path)
    groups = []
    keys = ("method", "actor_inputs", "encoder", "bf16_encoder")
    for g in d["seed_groups"]:
        key = tuple(g[k] for k in keys)
        runs = sorted((r for r in d["runs"] if tuple(r[k] for k in keys) == key), key=lambda r: r["seed"])
        groups.append({"method": key[0], "actor_inputs": key[1], "encoder": key[2], "bf16_encoder": key[3],
                       "seeds": [r["seed"] for r in runs], "final_test": [r["final_test"] for r in runs],
                       "final_test_episodes": [r["final_test_episodes"] for r in runs],
                       "env_steps": [r["env_steps"] for r in runs], "run_commit": [r["run_commit"] for r in runs],
                       "final_test_mean": g["final_test_mean"], "other_differences": list(d["other_differences"])})
    return groups


def pixel_table1_rows(groups: Sequence[dict[str, Any]], summary: str | None = None,
                      task: str = "pick_and_place") -> list[dict[str, Any]]:
    """Table 1's pick-and-place rows side by side: the paper's (a pixel experiment), the book's state runs (final
    test mean over seeds, ``data/results/fidelity/summary.json``, 5-D actions) and the book's pixel runs
    (``groups`` from ``pixel_seed_groups``, the method's group with the most seeds; None where a method has no pixel
    group). A method without pixel runs of its own whose pixel preset *is* another method's (``her`` with pixels is
    ``aac``: the same configuration field for field) shows that method's runs, named in ``pixels_same_as``.
    Fractions throughout."""
    from ddpgfd_core.book.runtime import FIDELITY_DIR
    from ddpgfd_core.analysis.results import PAPER_TABLE1, TABLE1_METHODS

    entries = read_json(summary or os.path.join(FIDELITY_DIR, "summary.json"))["entries"]

    def best_group(method: str) -> list[dict[str, Any]]:
        return sorted((g for g in groups if g["method"] == method), key=lambda g: -len(g["seeds"]))[:1]

    rows = []
    for method in TABLE1_METHODS:
        paper = PAPER_TABLE1.get((task, method))
        state = [e for e in entries if (e["task"], e["method"], e["obs"], e["action_dims"]) == (task, method, "state", 5)]
        pixels, same_as = best_group(method), None
        if not pixels:
            twin = next((m for m in TABLE1_METHODS if m != method and best_group(m) and same_pixel_agent(method, m)), None)
            if twin is not None:
                pixels, same_as = best_group(twin), twin
        rows.append({"method": method, "paper": None if paper is None else paper / 100,
                     "state": state[0]["test_mean"] if state else None,
                     "state_seeds": int(state[0]["n_tested"]) if state else 0,
                     "pixels": pixels[0]["final_test_mean"] if pixels else None,
                     "pixel_seeds": len(pixels[0]["seeds"]) if pixels else 0, "pixels_same_as": same_as})
    return rows


def same_pixel_agent(method: str, other: str, task: str = "pick_and_place") -> bool:
    """Whether two methods' presets with pixel observations are one configuration, field for field (their names
    aside): ``her`` and ``aac`` are (``aac`` is HER whose actor sees the image)."""
    from ddpgfd_core.presets import make_config

    a, b = (make_config(m, task=task, obs="pixels").to_dict() for m in (method, other))
    a.pop("method"), b.pop("method")
    return a == b


def logged_run_errors(path: str = GRASP_JSON) -> list[dict[str, Any]]:
    """The pixel runs' last logged detection errors (metres; ``det_err_*`` of their last evaluation line in
    ``metrics.jsonl``, i.e. measured on training batches) as ``grasp_precision.json`` lists them."""
    return list(read_json(path).get("runs", []))


def load_pixel_policy(path: str = PIXEL_POLICY) -> tuple[Any, Any, dict[str, Any]]:
    """(agent, config, manifest) of the shipped pixel policy (``evaluation.load_agent``: a
    ``torch.load(weights_only=True)`` file; its manifest records the training run)."""
    from ddpgfd_core.run.evaluation import load_agent

    if not os.path.isfile(path):
        raise ValueError(f"{path!r} does not exist; it ships in data/checkpoints/.")
    agent, config = load_agent(path)
    manifest_path = path + ".manifest.json"
    manifest = read_json(manifest_path) if os.path.isfile(manifest_path) else {}
    return agent, config, manifest


__all__ = ["demonstrator_success_at", "DET_FIELDS", "detection_pretrain_lines", "GRASP_JSON", "grasp_tolerance", "load_pixel_policy", "logged_detection_curves", "logged_run_errors", "PERCEIVED_JSON", "perceived_state_rows", "PIXEL_FIXES_ARCHIVE", "PIXEL_FIXES_DIR", "PIXEL_FIXES_POLICY", "PIXEL_POLICY", "PIXEL_RUN_CSV", "pixel_run_rows", "PIXEL_RUNS_JSON", "pixel_seed_groups", "PIXEL_SEEDS_JSON", "pixel_table1_rows", "PROBE_CSV", "same_pixel_agent", "probe_curve", "PROBE_JSON", "read_csv_rows", "read_json", "tolerated_error"]
