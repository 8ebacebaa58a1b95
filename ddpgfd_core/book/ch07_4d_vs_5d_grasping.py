"""Chapter 07: 4-D against 5-D actions (the paper's Table 2): the grasp geometry, the scripted demonstrator on both
action spaces and both object sets, the learned rows the project holds, and the chapter's widget and exercises.

- ``grasp_width`` (the reference of the exercise): the extent of a bar or capsule along the fingers' closing
  direction, from its long side, short side and the yaw between its long axis and that direction;
- ``grasp_trials``: the scripted demonstrator run live for a few episodes, with each episode's geometry as it lies
  at the start (measured from the simulator, not from the formula), so the formula can be checked against the env;
- ``learned_grasping_rows``: the Table 2 rows in ``data/results`` (which run, which fixes), read, never typed;
- ``grasp_fit_widget``: long side, short side and yaw -> the width across fixed-yaw fingers, each press a point.
"""

from __future__ import annotations

import json
import os
from collections import Counter
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ddpgfd_core.book.checks import AnswerCheck, FunctionCheck
from ddpgfd_core.book.runtime import FIDELITY_DIR, RESULTS_DIR, check_int
from ddpgfd_core.presets import split_label

OPEN_FINGERS = 0.10
"""m between the finger pads when open (``envs.demonstrators.OPEN_GAP``; a test checks they agree)."""
GRASP_SHAPES = ("box", "capsule")
PAPER_TABLE2 = {4: 0.54, 5: 0.72}
"""The paper's Table 2 (irregular objects, learned policies): 4-D 54 %, 5-D 72 %."""


# ---------------------------------------------------------------------------------------------------- geometry
def _check_sides(long_side: float, short_side: float) -> None:
    for name, v in (("long_side", long_side), ("short_side", short_side)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not np.isfinite(v) or v <= 0:
            raise ValueError(f"{name}={v!r} is not allowed; use a positive length in metres.")
    if short_side > long_side:
        raise ValueError(f"short_side={short_side!r} is not allowed; use at most long_side={long_side!r}.")


def grasp_width(long_side: float, short_side: float, relative_yaw: float | np.ndarray,
                shape: str = "box") -> float | np.ndarray:
    """Extent (m) of an object lying flat along the fingers' closing direction, ``relative_yaw`` (rad) being the
    angle between the object's long axis and that direction.

    A box L x W: L |cos a| + W |sin a| (its corners' projection). A capsule of total length L and diameter W:
    (L - W) |cos a| + W (the cylinder's axis projected, plus a cap's radius at each end)."""
    _check_sides(long_side, short_side)
    if shape not in GRASP_SHAPES:
        raise ValueError(f"shape={shape!r} is not allowed; use one of {GRASP_SHAPES}.")
    c, s = np.abs(np.cos(relative_yaw)), np.abs(np.sin(relative_yaw))
    out = long_side * c + short_side * s if shape == "box" else (long_side - short_side) * c + short_side
    return float(out) if np.ndim(out) == 0 else out


def buggy_grasp_width(long_side: float, short_side: float, relative_yaw: float | np.ndarray,
                      shape: str = "box") -> float | np.ndarray:
    """The exercise's function with one silent bug: it runs, returns widths in the right range, and is wrong."""
    a = np.radians(relative_yaw)
    c, s = np.abs(np.cos(a)), np.abs(np.sin(a))
    out = long_side * c + short_side * s if shape == "box" else (long_side - short_side) * c + short_side
    return float(out) if np.ndim(out) == 0 else out


def fits_fraction(long_side: float, short_side: float, shape: str = "box", n: int = 3600) -> float:
    """Share of yaws, uniform on [-pi, pi), at which the object fits between open fingers at a fixed yaw."""
    a = np.linspace(-np.pi, np.pi, n, endpoint=False)
    return float(np.mean(grasp_width(long_side, short_side, a, shape) <= OPEN_FINGERS))


def grasp_exercise_cases(seed: int = 0, n: int = 12) -> list[tuple]:
    """Hidden cases for the exercise: (long side, short side, relative yaw, shape), yaws beyond +-pi included."""
    rng = np.random.default_rng(seed)
    cases = [(0.15, 0.07, 0.0, "box"), (0.15, 0.07, 0.5 * np.pi, "box"), (0.15, 0.07, -2.5, "capsule")]
    for _ in range(n - len(cases)):
        long_side = float(rng.uniform(0.10, 0.20))
        cases.append((long_side, float(rng.uniform(0.03, long_side)), float(rng.uniform(-2 * np.pi, 2 * np.pi)),
                      str(rng.choice(GRASP_SHAPES))))
    return cases


# ---------------------------------------------------------------------------------------------- live episodes
@dataclass(frozen=True)
class GraspTrial:
    """One scripted episode and its object as it lay at the start: ``long_side`` / ``short_side`` (m, the
    object's extent along and across its narrowest direction), ``axis_yaw`` (rad, the long axis, mod pi),
    ``width`` (m, across the demonstrator's grasp, from ``ScriptedDemonstrator.grasp``), ``shape``."""

    task: str
    action_dims: int
    seed: int
    shape: str
    long_side: float
    short_side: float
    axis_yaw: float
    grasp_yaw: float
    width: float
    success: bool
    actions: np.ndarray
    stages: tuple[str, ...]


def grasp_trials(task: str = "elongated", action_dims: int = 4, episodes: int = 20, seed: int = 31337) -> list[GraspTrial]:
    """Run the scripted demonstrator for ``episodes`` episodes (seeds ``demos.episode_seeds(seed, episodes)``, the
    benchmark's), measuring each object at the start from the simulator's own points."""
    from ddpgfd_core.book.figures import StageLog
    from ddpgfd_core.run.demos import episode_seeds, make_env
    from ddpgfd_core.envs.demonstrators import make_demonstrator
    from ddpgfd_core.envs.tasks.irregular import narrowest_yaw
    from ddpgfd_core.envs.episode import record_episode

    if task not in ("elongated", "irregular"):
        raise ValueError(f"task={task!r} is not allowed; use 'elongated' or 'irregular'.")
    if action_dims not in (4, 5):
        raise ValueError(f"action_dims={action_dims!r} is not allowed; use 4 or 5.")
    check_int("episodes", episodes, 1)
    check_int("seed", seed, 0)
    env = make_env({"task": task, "action_dims": action_dims})
    inner = env.unwrapped
    log = StageLog(make_demonstrator(env))
    out = []
    try:
        for s in episode_seeds(seed, episodes):
            env.reset(seed=int(s))
            grasp = log.demonstrator.grasp()
            xy = inner.task.world_vertices(inner.sim)[:, :2]
            narrow, short_side = narrowest_yaw(xy)
            axis = narrow + 0.5 * np.pi
            long_side = float(np.ptp(xy @ np.array([np.cos(axis), np.sin(axis)])))
            shape = getattr(inner.task, "shape", "") or os.path.basename(getattr(inner.task, "object_file", ""))
            episode = record_episode(env, log, int(s))
            out.append(GraspTrial(task, action_dims, int(s), shape, long_side, float(short_side),
                                  float(np.arctan2(np.sin(axis), np.cos(axis))), float(grasp.yaw), float(grasp.width),
                                  bool(episode.success), episode.actions, tuple(log.stages)))
    finally:
        env.close()
    return out


def trial_summary(trials: Sequence[GraspTrial]) -> dict[str, Any]:
    """Success, and how often the object is wider than the open fingers across the grasp (and success then)."""
    if not trials:
        raise ValueError("trial_summary needs at least one trial.")
    ok = np.array([t.success for t in trials])
    wide = np.array([t.width > OPEN_FINGERS for t in trials])
    return {"episodes": len(trials), "successes": int(ok.sum()), "success_rate": float(ok.mean()),
            "wider": int(wide.sum()), "successes_when_wider": int(ok[wide].sum()),
            "successes_when_fits": int(ok[~wide].sum())}


def formula_against_env(trials: Sequence[GraspTrial]) -> dict[str, float]:
    """``grasp_width`` from each box's measured sides and yaw (gripper at yaw 0) against the env's grasp width."""
    boxes = [t for t in trials if t.shape == "box" and t.action_dims == 4]
    if not boxes:
        return {"boxes": 0, "max_error_mm": float("nan")}
    err = [abs(grasp_width(t.long_side, t.short_side, t.axis_yaw - 0.0) - t.width) for t in boxes]
    return {"boxes": len(boxes), "max_error_mm": 1000 * float(max(err))}


def shipped_demonstrators(results_dir: str = RESULTS_DIR) -> list[dict[str, Any]]:
    """The rows of ``demonstrators.json`` and ``demonstrators_elongated.json`` for irregular and elongated objects,
    with each file's command, seed and date."""
    rows = []
    for name in ("demonstrators.json", "demonstrators_elongated.json"):
        path = os.path.join(results_dir, name)
        if not os.path.exists(path):
            continue
        with open(path) as f:
            record = json.load(f)
        for r in record["results"]:
            if r["task"] in ("irregular", "elongated"):
                rows.append({**r, "file": name, "command": record["command"], "seed": record["seed"],
                             "created": record["created"], "cpus": record["machine"]["cpus"]})
    return rows


def contrast_seed(trials_4d: Sequence[GraspTrial], trials_5d: Sequence[GraspTrial]) -> int | None:
    """Index of the first episode in which the 4-D demonstrator fails on an object wider than the open fingers
    across its grasp and the 5-D one succeeds on the same seed; ``None`` if the sample has none."""
    for i, (a, b) in enumerate(zip(trials_4d, trials_5d)):
        if a.seed == b.seed and not a.success and a.width > OPEN_FINGERS and b.success:
            return i
    return None


def trial_frames(trial: GraspTrial, size: tuple[int, int] = (240, 180)) -> tuple[list[np.ndarray], list[str]]:
    """Pictures of a trial at the start of its DESCEND, GRASP and LIFT stages and at its end (actions replayed)."""
    from ddpgfd_core.book.figures import render_steps, stage_starts

    starts = dict((s, t) for t, s in reversed(stage_starts(trial.stages)))  # first start of each stage
    steps = [starts[s] for s in ("descend", "grasp", "lift") if s in starts] + [len(trial.actions)]
    names = [s for s in ("descend", "grasp", "lift") if s in starts] + ["end"]
    frames = render_steps(trial.task, trial.action_dims, seed=trial.seed, actions=trial.actions, steps=steps,
                          size=size)
    return frames, [f"{trial.action_dims}-D, step {t}: {n}" for t, n in zip(steps, names)]


def plot_width_against_yaw(trials: Sequence[GraspTrial] = (), long_side: float = 0.15, short_side: float = 0.07,
                           points: Sequence[tuple[int, float, float, bool]] = (), title: str = ""):
    """Width across fixed-yaw fingers against the yaw between the object's long axis and the closing direction: the
    range of the elongated set's boxes (shaded), one object's curve, the live 4-D trials (filled: success), and the
    widget's points ``(number, yaw, width, fits)``."""
    import matplotlib.pyplot as plt

    from ddpgfd_core.envs.tasks.elongated import LONG, SHORT

    a = np.linspace(-0.5 * np.pi, 0.5 * np.pi, 361)
    fig, ax = plt.subplots(figsize=(7.2, 3.6))
    lo, hi = grasp_width(LONG[0], SHORT[0], a), grasp_width(LONG[1], SHORT[1], a)
    ax.fill_between(np.degrees(a), 100 * lo, 100 * hi, color="0.85", label="elongated set's boxes (range)")
    ax.plot(np.degrees(a), 100 * grasp_width(long_side, short_side, a), color="C0", lw=1.5,
            label=f"box {100 * long_side:.1f} x {100 * short_side:.1f} cm")
    ax.axhline(100 * OPEN_FINGERS, color="k", ls="--", lw=1, label="open fingers (10 cm)")
    four = [t for t in trials if t.action_dims == 4]
    for ok, marker in ((True, "o"), (False, "x")):
        sel = [t for t in four if t.success == ok]
        if sel:
            rel = np.degrees([np.arctan2(np.sin(2 * t.axis_yaw), np.cos(2 * t.axis_yaw)) / 2 for t in sel])
            ax.scatter(rel, [100 * t.width for t in sel], marker=marker, s=28,
                       color="C2" if ok else "C3", label=f"live 4-D demos, {'success' if ok else 'failure'}")
    for i, (n, yaw, width, fits) in enumerate(points):
        last = i == len(points) - 1
        ax.scatter([np.degrees(yaw)], [100 * width], marker="*", s=140 if last else 70, color="C1",
                   alpha=1.0 if last else 0.45, zorder=5, label="your points" if last else None)
        ax.annotate(str(n), (np.degrees(yaw), 100 * width), textcoords="offset points", xytext=(5, 4), fontsize=8)
    ax.set(xlabel="yaw between the long axis and the closing direction (degrees)",
           ylabel="width across the fingers (cm)", xlim=(-90, 90), title=title or None)
    ax.set_xticks(range(-90, 91, 30))
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    fig.tight_layout()
    return fig


# ---------------------------------------------------------------------------------------------- learned rows
def _entries(path: str) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    if not os.path.exists(path):
        return [], {}
    with open(path) as f:
        record = json.load(f)
    return [e for e in record.get("entries", []) if e["task"] in ("irregular", "elongated")], record


def learned_grasping_rows(results_dir: str = RESULTS_DIR, fidelity_dir: str = FIDELITY_DIR) -> list[dict[str, Any]]:
    """Every learned 4-D / 5-D row the project holds, labelled by the run that made it: the sweep before the
    fidelity fixes (``summary.json``), its 100-demo + HER variant (``irregular_d100_her4``), and any irregular or
    elongated rows of the rerun with the fixes (``fidelity/summary.json``). A variant of the rerun (a method label
    with switches, ``ours+her4``) gets a label of its own, ``with the fidelity fixes + her4``, so that
    ``action_space_gap`` never pools it with the plain preset's seeds. ``paper`` is the paper's Table 2 number on
    the irregular set and None on the elongated set, which the paper did not run."""
    sources = [(os.path.join(results_dir, "summary.json"), "before the fidelity fixes, 20 demos"),
               (os.path.join(results_dir, "irregular_d100_her4", "summary.json"),
                "before the fidelity fixes, 100 demos + HER (k = 4)"),
               (os.path.join(fidelity_dir, "summary.json"), "with the fidelity fixes")]
    rows = []
    for path, label in sources:
        entries, record = _entries(path)
        for e in entries:
            switches = split_label(e["method"])[1]
            mine = f"{label} + {' + '.join(switches)}" if switches and label == "with the fidelity fixes" else label
            rows.append({"source": os.path.relpath(path, results_dir), "label": mine, "task": e["task"],
                         "method": e["method"], "actions": e["action_dims"], "seeds": e["seeds"],
                         "env_steps": e["env_steps"], "final_test": e["final_test"],
                         "test_mean": e["test_mean"],
                         "paper": PAPER_TABLE2.get(e["action_dims"]) if e["task"] == "irregular" else None,
                         "commit": record.get("commit", ""), "created": record.get("created", "")})
    return rows


def action_space_gap(rows: Sequence[dict[str, Any]], task: str, label: str = "with the fidelity fixes",
                     seed: int = 0) -> dict[str, Any] | None:
    """5-D against 4-D on ``task`` for the learned rows of one ``label`` (``learned_grasping_rows``): each action
    space's final tests with a 95 % bootstrap CI over seeds, ``compare_methods(5-D, 4-D)`` (difference of means
    and its CI, probability of improvement, Welch), and ``apart``: the two CIs do not overlap (the fidelity issue's
    test of the paper's claim on the controlled set). None until both action spaces have at least two seeds."""
    from ddpgfd_core.analysis.statistics import bootstrap_ci, compare_methods

    finals = {r["actions"]: list(r["final_test"]) for r in rows if r["task"] == task and r["label"] == label}
    if any(len(finals.get(dims, [])) < 2 for dims in (4, 5)):
        return None
    cis = {dims: bootstrap_ci(finals[dims], seed=seed) for dims in (4, 5)}
    return {"task": task, "label": label, "final_test": finals, "ci": cis,
            "compare": compare_methods(finals[5], finals[4], seed=seed),
            "apart": cis[5][0] > cis[4][1] or cis[4][0] > cis[5][1]}


def demo_scenario_rows(path: str | None = None, task: str = "irregular") -> list[dict[str, Any]]:
    """``demo_scenarios.json``'s runs of ``task``: the policy's success from its own demos' start states (k = 0)
    and after k demo actions, against fresh episodes; ``commit`` is the row's own where the file keeps one, else the
    file's (``file_commit``)."""
    path = path or os.path.join(RESULTS_DIR, "demo_scenarios.json")
    with open(path) as f:
        record = json.load(f)
    rows = []
    for r in record["runs"]:
        if r["config"]["task"] != task:
            continue
        rows.append({"run": r["run"], "actions": r["config"]["action_dims"], "seed": r["config"]["seed"],
                     "demo_episodes": r["demo_scenarios"][0]["episodes"],
                     "demo_states": [s["success_rate"] for s in r["demo_scenarios"]],
                     "prefixes": [s["prefix"] for s in r["demo_scenarios"]],
                     "fresh": r["fresh"]["success_rate"], "fresh_episodes": r["fresh"]["episodes"],
                     "commit": r.get("commit", record["commit"]), "file_commit": record["commit"],
                     "created": record["created"]})
    return rows


def grasp_yaw_file(task: str = "elongated") -> str:
    """``benchmarks/grasp_yaw.py``'s results for ``task`` ('elongated' or 'irregular'): ``grasp_yaw_<task>.json``."""
    if task not in ("elongated", "irregular"):
        raise ValueError(f"task={task!r} is not allowed; use 'elongated' or 'irregular'.")
    return os.path.join(RESULTS_DIR, f"grasp_yaw_{task}.json")


def grasp_yaw_rows(path: str | None = None, task: str = "elongated") -> list[dict[str, Any]]:
    """``grasp_yaw_<task>.json`` (``benchmarks/grasp_yaw.py``; or ``path``) as rows, one per run and player (the run's policy,
    then the scripted demonstrator with the same action space on the same final-test episodes): success, how many
    episodes closed the fingers near the object, the median yaw error at that moment (degrees; 0 = across the
    narrow side), lifts and successes among aligned grasps (error under ``aligned_rad``) and the others (``lifted``:
    the lifts after a grasp near the object, their sum; ``lifted_all``: every episode that lifted it), and the
    episodes that lifted the object and still failed (``lifted_and_lost``: medians of the closest the object came to
    its goal, where it ended, how far from its centre it was held, m; how many were still up at the end) beside those
    that succeeded (``lifted_and_won``), and lifts and successes over the episodes whose object was wider than the
    open fingers at the 4-D gripper's fixed yaw 0 as it lay at the start (``wide``) and over the others (``fits``);
    each of these is None in a file written before the benchmark measured it. A scripted row's ``run`` names the
    episodes it played (``for_runs``: the runs that share them). ``commit`` is the commit that measured the row
    (rows kept by ``--update`` keep theirs), ``file_commit`` and ``created`` those of the file's last write."""
    path = path or grasp_yaw_file(task)
    with open(path) as f:
        record = json.load(f)
    rows = []
    for r in record["runs"]:
        med, lost, won = r["median_yaw_error_rad"], r.get("lifted_and_lost"), r.get("lifted_and_won")
        rows.append({"run": r["run"], "who": r["who"], "actions": r["action_dims"], "seed": r["seed"],
                     "episodes": r["episodes"], "success_rate": r["success_rate"], "grasped_near": r["grasped_near"],
                     "median_yaw_error_deg": None if med is None else float(np.degrees(med)),
                     "aligned": r["aligned"], "not_aligned": r["not_aligned"],
                     "lifted": r["aligned"]["lifted"] + r["not_aligned"]["lifted"],
                     "lifted_and_lost": lost, "lifted_and_won": won, "wide": r.get("wide"), "fits": r.get("fits"),
                     "for_runs": r.get("for_runs", [r["run"]]),
                     "lifted_all": None if lost is None else lost["episodes"] + won["episodes"],
                     "aligned_deg": float(np.degrees(record["aligned_rad"])),
                     "commit": r.get("commit", record["commit"]), "file_commit": record["commit"],
                     "created": record["created"]})
    return rows


def commits_of(rows: Sequence[dict[str, Any]]) -> str:
    """The commits that measured ``rows`` (``grasp_yaw_rows``), oldest row first, each with how many rows it
    measured: ``"348e8c9aab74 (19 rows), 82ad43e708c7 (2 rows)"``."""
    counts = Counter(r["commit"][:12] for r in rows)  # in the order each commit first appears
    return ", ".join(f"{c} ({n} row{'s' if n > 1 else ''})" for c, n in counts.items())


def paired_action_spaces(path: str | None = None, task: str = "elongated") -> list[dict[str, Any]]:
    """4-D against 5-D on the same episodes: for each pair of policies in ``grasp_yaw_<task>.json`` (or ``path``)
    that differ only in the action space (same method, same seed, so the same final-test episodes), the 2 x 2 table
    of their successes (``both``, ``only 5-D``, ``only 4-D``, ``neither``) and McNemar's exact p
    (``book.mcnemar_exact_p``): whether, at that seed, the two policies differ by more than which episodes they were
    dealt. The split over seeds is ``action_space_gap``'s; this one holds the episodes fixed."""
    from ddpgfd_core.analysis.statistics import mcnemar_exact_p, paired_table

    path = path or grasp_yaw_file(task)
    with open(path) as f:
        runs = {r["run"]: r for r in json.load(f)["runs"] if r["who"] == "policy"}
    out = []
    for name, five in runs.items():
        four = runs.get(name.replace("_5d_", "_4d_")) if "_5d_" in name else None
        if four is None:
            continue
        seeds_5, seeds_4 = ([e["seed"] for e in r["per_episode"]] for r in (five, four))
        if seeds_5 != seeds_4:
            raise ValueError(f"{name} and its 4-D twin were measured on different episodes; rerun grasp_yaw on both.")
        won_5, won_4 = ([e["success"] for e in r["per_episode"]] for r in (five, four))
        t = paired_table(won_5, won_4)
        out.append({"run": name.replace("_5d_", "_{4,5}d_"), "seed": five["seed"], "episodes": len(won_5),
                    "both": t["both"], "only 5-D": t["only A"], "only 4-D": t["only B"], "neither": t["neither"],
                    "success_5d": five["success_rate"], "success_4d": four["success_rate"],
                    "mcnemar_p": mcnemar_exact_p(won_5, won_4)})
    return out


# ------------------------------------------------------------------------------------------------------ widget
def grasp_fit(long_side_cm: float, short_side_cm: float, yaw_deg: float, shape: str = "box") -> dict[str, Any]:
    """What the widget's button computes: width across fingers at a fixed yaw for an object whose long axis lies at
    ``yaw_deg`` degrees to the closing direction, whether it fits, and the share of yaws at which it would."""
    for name, v in (("long_side_cm", long_side_cm), ("short_side_cm", short_side_cm), ("yaw_deg", yaw_deg)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
            raise ValueError(f"{name}={v!r} is not allowed; use a finite number.")
    for name, v in (("long_side_cm", long_side_cm), ("short_side_cm", short_side_cm)):
        if v <= 0:
            raise ValueError(f"{name}={v!r} is not allowed; use a positive length in cm.")
    if short_side_cm > long_side_cm:
        raise ValueError(f"short_side_cm={short_side_cm!r} is not allowed; use at most the long side, {long_side_cm!r}.")
    long_side, short_side = long_side_cm / 100, short_side_cm / 100
    yaw = float(np.radians(yaw_deg))
    width = grasp_width(long_side, short_side, yaw, shape)
    return {"width": width, "fits": width <= OPEN_FINGERS, "yaw": yaw, "long_side": long_side,
            "short_side": short_side, "shape": shape, "fits_fraction": fits_fraction(long_side, short_side, shape)}


def grasp_fit_widget(trials: Sequence[GraspTrial] = ()):
    """The chapter's widget: long side, short side, yaw and shape -> the width across fingers held at a fixed yaw
    (the 4-D demonstrator's), drawn over the live trials; each press adds a point, "Clear points" starts again."""
    import ipywidgets as W
    import matplotlib.pyplot as plt
    from IPython.display import display

    from ddpgfd_core.book.widgets import STYLE, RunHistory, manual

    controls = dict(
        long_side_cm=W.FloatText(value=15.0, description="long side (cm)", style=STYLE),
        short_side_cm=W.FloatText(value=7.0, description="short side (cm)", style=STYLE),
        yaw_deg=W.FloatSlider(value=30.0, min=-90.0, max=90.0, step=1.0, description="yaw (degrees)", style=STYLE),
        shape=W.Dropdown(options=list(GRASP_SHAPES), value="box", description="shape", style=STYLE),
    )
    history = RunHistory({k: c.value for k, c in controls.items()})

    def run(long_side_cm: float, short_side_cm: float, yaw_deg: float, shape: str) -> dict[str, Any]:
        fit = grasp_fit(long_side_cm, short_side_cm, yaw_deg, shape)
        number = history.add(dict(long_side_cm=long_side_cm, short_side_cm=short_side_cm, yaw_deg=yaw_deg,
                                  shape=shape), fit)
        points = [(n, r["yaw"], r["width"], r["fits"]) for n, _, r in history.labelled()]
        fig = plot_width_against_yaw(trials, fit["long_side"], fit["short_side"], points,
                                     title="each press adds a point (your object's curve in blue)")
        display(fig)
        plt.close(fig)
        print(f"run {number}: width across the fingers {100 * fit['width']:.1f} cm "
              f"({'fits between' if fit['fits'] else 'wider than'} the open 10 cm); this {shape} fits at "
              f"{100 * fit['fits_fraction']:.0f} % of yaws")
        return fit

    return manual(run, "Measure", history, "Clear points", **controls)



check_grasp_width = FunctionCheck(
    grasp_width, lambda: grasp_exercise_cases(seed=0), "my_grasp_width",
    doc="Exercise 1: ``my_grasp_width(long_side, short_side, relative_yaw, shape)`` -> width (m), hidden cases.",
    hint="project the object onto the closing direction: both sides contribute, each with the absolute value of a "
         "cosine or a sine; a capsule's ends are round.")
check_buggy_width = AnswerCheck(
    lambda: 100 * buggy_grasp_width(0.15, 0.07, np.pi / 2),
    doc="Exercise 2: by buggy_grasp_width, the width (cm) of a 15 x 7 cm box at yaw pi / 2.",
    hint="evaluate the buggy function itself at pi / 2 and give the result in centimetres.",
    explain="the function reads its angle in degrees, so pi / 2 is 1.57 degrees: almost along the long side. The "
            "env's yaws are radians; a case at a right angle would have caught it.")

__all__ = ["check_buggy_width", "check_grasp_width", "action_space_gap", "grasp_yaw_file", "grasp_yaw_rows", "commits_of", "buggy_grasp_width", "contrast_seed", "demo_scenario_rows", "fits_fraction", "formula_against_env",
           "grasp_exercise_cases", "grasp_fit", "grasp_fit_widget", "grasp_trials", "grasp_width", "GRASP_SHAPES",
           "GraspTrial", "learned_grasping_rows", "OPEN_FINGERS", "paired_action_spaces", "PAPER_TABLE2",
           "plot_width_against_yaw",
           "shipped_demonstrators", "trial_frames", "trial_summary"]
