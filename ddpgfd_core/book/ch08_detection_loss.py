"""Chapter 08 (``notebooks/08_detection_loss.ipynb``): the pixel actor's auxiliary detection loss (Fig. 4b).

- frames with their true positions: replayed demos (``demos.episode_images``) and fresh random scenes, the same
  frames ``Trainer.detection_frames`` gives a run (``demo_frames``, ``scene_frames``);
- the pixel actor's encoder and detection head trained alone on them (``Agent.detection_step``), with the error of
  each position measured on held-out frames as it trains (``train_detection``);
- the camera: the env's view and projection matrices written out in numpy (``camera_matrices``), a 3-D point
  projected to its pixel (``project``), and predictions drawn on frames (``plot_predictions``);
- the shipped data: the detection probe's curve, the old pixel run's logged errors, the shipped pixel policy's head
  on held-out frames, and the scripted demonstrator's tolerance to wrong positions (``grasp_precision.json``);
- the loss weight: this library's ``lambda_det`` on squared metres against Rainbow-DDPG's 5e5 per position, as
  gradients (``rainbow_detection_loss``, ``coordinate_gradient``) and under Adam (``adam_scale_check``);
- the exercises' references, a detection head that can read the robot's state (``leaky_detector``), and the
  chapter's widget (``detection_widget``).

Positions are metres in the world frame (origin on the table top); errors are mean Euclidean distances.
"""

from __future__ import annotations

import csv
import json
import os
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from ddpgfd_core.book.checks import AnswerCheck, FunctionCheck
from ddpgfd_core.book.runtime import RESULTS_DIR, ROOT, by_size, check_int

TASK = "pick_and_place"
IMAGE_SIZE = 64
ACTION_DIMS = 5
NAMES = ("object", "gripper", "target")
"""The three positions the head predicts, in the order of ``replay.DETECTION_KEYS``."""
COLORS = {"object": "tab:red", "gripper": "tab:blue", "target": "tab:green"}
HELD_OUT_FIRST = 20
"""Held-out frames come from demo episodes 20, 21, ... of the shipped demo file: a run loads its first 20 demos
(``TrainConfig.demo_episodes``), so these are never trained on (the same split as ``benchmarks/detection_probe``)."""
RAINBOW_WEIGHT = 5e5
"""Rainbow-DDPG's weight of each of its three detection losses (``--lambda-obj-conf-predict`` etc., main.py)."""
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


# ------------------------------------------------------------------------------------------------------ frames
@dataclass
class Frames:
    """Images with the positions the head must predict, and the robot's own state at each frame."""

    images: np.ndarray
    """(N, H, W, 3) uint8."""
    targets: np.ndarray
    """(N, 9) float32, metres: object, gripper (the TCP) and target (the goal) positions."""
    observation: np.ndarray
    """(N, 15) float32: the robot's low-dim state (``obs["observation"]``), what the actor sees beside the image."""
    group: np.ndarray
    """(N,) int: the demo episode or scene each frame comes from."""
    source: str
    seconds: float = 0.0
    """Wall-clock seconds it took to make the frames."""

    def __len__(self) -> int:
        return int(self.images.shape[0])

    def take(self, index: np.ndarray | Sequence[int]) -> Frames:
        """The frames at ``index`` (a new ``Frames``)."""
        i = np.asarray(index)
        return Frames(self.images[i], self.targets[i], self.observation[i], self.group[i], self.source)

    def positions(self, name: str) -> np.ndarray:
        """(N, 3) true positions of ``name`` (one of ``NAMES``)."""
        k = _name_index(name)
        return self.targets[:, 3 * k : 3 * k + 3]


def _name_index(name: str) -> int:
    if name not in NAMES:
        raise ValueError(f"name={name!r} is not allowed; use one of {NAMES}.")
    return NAMES.index(name)


def join(*parts: Frames) -> Frames:
    """The frames of ``parts`` one after the other (sources joined with ' + ', seconds added)."""
    if not parts:
        raise ValueError("join needs at least one Frames.")
    return Frames(np.concatenate([p.images for p in parts]), np.concatenate([p.targets for p in parts]),
                  np.concatenate([p.observation for p in parts]), np.concatenate([p.group for p in parts]),
                  " + ".join(p.source for p in parts), float(sum(p.seconds for p in parts)))


def _positions(source: dict[str, np.ndarray]) -> np.ndarray:
    from ddpgfd_core.replay import DETECTION_KEYS

    return np.concatenate([np.asarray(source[k], np.float32) for k in DETECTION_KEYS], axis=-1)


def demo_frames(first: int, count: int, task: str = TASK, image_size: int = IMAGE_SIZE) -> Frames:
    """Every frame of demo episodes ``first`` .. ``first + count - 1`` of the task's shipped 5-D demo file,
    regenerated by replaying each episode's seed and actions, with the positions the file stores: what a pixel
    run's demo region holds (T + 1 frames per episode). Where a replay drifts from the stored states on this
    machine (contact-rich steps can take another path on another CPU's floating point), the episode's replay is
    taken whole, images, positions and robot state, as a training run takes it (``demos.replayed_with_images``);
    ``Frames.source`` then names those episodes."""
    from ddpgfd_core.build import default_demo_path
    from ddpgfd_core.demos import REPLAY_ATOL, load_demos, replayed_with_images

    check_int("first", first, 0)
    check_int("count", count, 1)
    start = time.perf_counter()
    demos = load_demos(str(default_demo_path(task, ACTION_DIMS)))
    if first + count > len(demos.episodes):
        raise ValueError(f"first + count = {first + count} is not allowed; the demo file holds "
                         f"{len(demos.episodes)} episodes.")
    images, targets, observation, group, replayed_whole = [], [], [], [], []
    for i in range(first, first + count):
        ep, frames, drift = replayed_with_images(demos, i, image_size)
        if drift > REPLAY_ATOL:
            replayed_whole.append(i)
        images.append(frames)
        targets.append(_positions(ep.obs))
        observation.append(np.asarray(ep.obs["observation"], np.float32))
        group.append(np.full(len(frames), i))
    source = f"demos {first}-{first + count - 1}"
    if replayed_whole:
        source += f" (replays of {', '.join(map(str, replayed_whole))})"
    return Frames(np.concatenate(images), np.concatenate(targets), np.concatenate(observation),
                  np.concatenate(group), source, time.perf_counter() - start)


def scene_frames(scenes: int, scene_steps: int = 5, seed: int = 0, task: str = TASK,
                 image_size: int = IMAGE_SIZE) -> Frames:
    """``scenes`` fresh scenes, each its first frame and the frames after ``scene_steps`` uniformly random actions:
    the scenes ``Trainer.detection_frames`` adds for a run of seed ``seed`` (the same generator,
    ``default_rng([seed, 5])``, the same draws, so the same frames)."""
    import gymnasium as gym

    import ddpgfd_core  # noqa: F401  (registers the envs)
    from ddpgfd_core.build import EVAL_SEED_BASE
    from ddpgfd_core.envs import KUKA_ENV_IDS

    check_int("scenes", scenes, 0)
    check_int("scene_steps", scene_steps, 0)
    start = time.perf_counter()
    env = gym.make(KUKA_ENV_IDS[task], disable_env_checker=True, action_dims=ACTION_DIMS, obs_mode="pixels",
                   image_size=image_size)
    rng = np.random.default_rng([seed, 5])
    images, targets, observation, group = [], [], [], []
    try:
        for scene in range(scenes):
            obs, info = env.reset(seed=int(rng.integers(EVAL_SEED_BASE)))
            done, steps = False, 0
            while True:
                images.append(obs["image"])
                targets.append(_positions(info))
                observation.append(obs["observation"])
                group.append(scene)
                if done or steps == scene_steps:
                    break
                steps += 1
                obs, _, terminated, truncated, info = env.step(rng.uniform(-1.0, 1.0, ACTION_DIMS).astype(np.float32))
                done = terminated or truncated
    finally:
        env.close()
    if not images:
        empty = np.zeros((0, image_size, image_size, 3), np.uint8)
        return Frames(empty, np.zeros((0, 9), np.float32), np.zeros((0, 15), np.float32), np.zeros(0, int),
                      "no scenes", time.perf_counter() - start)
    return Frames(np.stack(images), np.stack(targets).astype(np.float32), np.stack(observation).astype(np.float32),
                  np.asarray(group), f"{scenes} scenes x {scene_steps + 1} frames", time.perf_counter() - start)


# ----------------------------------------------------------------------------------------- the head, trained alone
def detection_config(detection_lr: float = 1e-3, seed: int = 0) -> Any:
    """The paper's pixel run (``make_config("ours", obs="pixels")``, 5-D pick-and-place) with ``detection_lr``:
    its agent is what the chapter trains (checks every value). Its actor reads the robot's own numbers beside the
    image (``actor_inputs="robot"``, reading A), which exercise 5's leaky head feeds to the detection layer; the
    encoder and the detection head are the same layers under every reading."""
    from ddpgfd_core.config import make_config

    return make_config("ours", task=TASK, obs="pixels", action_dims=ACTION_DIMS, steps=1, seed=seed,
                       detection_lr=detection_lr, progress=False, actor_inputs="robot")


def detection_agent(config: Any) -> Any:
    """A fresh ``Agent`` of ``config`` (its pixel actor initialised from the run's seed, as a run's is)."""
    from ddpgfd_core.agent import Agent, AgentSpec
    from ddpgfd_core.build import make_env

    env = make_env(config)
    try:
        spec = AgentSpec.for_run(env, config)
    finally:
        env.close()
    return Agent(config.agent, spec, config.train.seed)


def predict(detect: Callable[..., Any], frames: Frames, chunk: int = 256, with_state: bool = False) -> np.ndarray:
    """(N, 9) predicted positions of ``frames`` (metres), in chunks, without gradients. ``detect(images)`` is e.g.
    ``actor.detect``; with ``with_state`` it is called as ``detect(images, observation)``."""
    import torch

    out = []
    with torch.no_grad():
        for i in range(0, len(frames), chunk):
            images = torch.from_numpy(frames.images[i : i + chunk])
            args = (images, torch.from_numpy(frames.observation[i : i + chunk])) if with_state else (images,)
            out.append(detect(*args).float().numpy())
    return np.concatenate(out) if out else np.zeros((0, 9), np.float32)


def position_errors(pred: np.ndarray, frames: Frames) -> np.ndarray:
    """(3,) mean Euclidean error (metres) of object, gripper and target over the frames: the ``errors`` that
    ``losses.detection_loss`` returns."""
    diff = (np.asarray(pred, np.float64) - frames.targets).reshape(-1, 3, 3)
    return np.linalg.norm(diff, axis=-1).mean(axis=0)


def mean_position_errors(train: Frames, held: Frames) -> np.ndarray:
    """(3,) held-out errors (metres) of the head that ignores the image and always predicts the mean position of
    the training frames: the yardstick a trained head must beat to have found anything in the image."""
    guess = np.broadcast_to(train.targets.mean(axis=0), held.targets.shape)
    return position_errors(guess, held)


@dataclass
class DetectionCurve:
    """A detection head's held-out errors as it trains."""

    updates: list[int]
    errors: list[np.ndarray]
    """One (3,) array per entry of ``updates``: held-out mean errors (metres) of object, gripper, target."""
    train_loss: list[float]
    """The detection loss of each update's batch (metres^2, before the step)."""
    wall_s: list[float]
    """Seconds of training (not counting the held-out measurements) at each entry of ``updates``."""
    settings: dict[str, Any] = field(default_factory=dict)
    agent: Any = None

    def final(self) -> np.ndarray:
        return self.errors[-1]

    def as_array(self) -> np.ndarray:
        """(K, 3) errors in metres."""
        return np.stack(self.errors)


def _check_lr(name: str, value: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 < value < 1.0:
        raise ValueError(f"{name}={value!r} is not allowed; use a number in (0.0, 1.0).")


def train_detection(train: Frames, held: Frames, updates: int, detection_lr: float = 1e-3, seed: int = 0,
                    every: int | None = None, batch_size: int = 64,
                    live: Callable[[DetectionCurve], None] | None = None) -> DetectionCurve:
    """``updates`` Adam steps of a fresh pixel actor's encoder and detection head on ``train``
    (``Agent.detection_step``: the detection loss alone, at ``detection_lr``), measuring the held-out errors on
    ``held`` before the first step and every ``every`` steps (default: 10 measurements).

    Step i trains on the batch ``default_rng([seed, 4, i]).integers(len(train), size=batch_size)``, as a run's
    detection pre-training does, so with a run's frames and seed this is that run's pre-training. ``live(curve)``
    is called after each measurement."""
    import torch

    check_int("updates", updates, 1)
    check_int("batch_size", batch_size, 1)
    if len(train) == 0 or len(held) == 0:
        raise ValueError("train and held must each hold at least one frame.")
    config = detection_config(detection_lr, seed)  # checks detection_lr
    every = every or max(updates // 10, 1)
    check_int("every", every, 1)
    agent = detection_agent(config)
    curve = DetectionCurve([0], [position_errors(predict(agent.actor.detect, held), held)], [], [0.0],
                           dict(detection_lr=detection_lr, updates=updates, frames=len(train), seed=seed), agent)
    if live is not None:
        live(curve)
    images, targets = torch.from_numpy(train.images), torch.from_numpy(train.targets)
    trained_s = 0.0
    for i in range(updates):
        start = time.perf_counter()
        idx = torch.from_numpy(np.random.default_rng([seed, 4, i]).integers(len(train), size=batch_size))
        out = agent.detection_step(images[idx], targets[idx])
        trained_s += time.perf_counter() - start
        curve.train_loss.append(out["detection_loss"])
        if (i + 1) % every == 0 or i + 1 == updates:
            curve.updates.append(i + 1)
            curve.errors.append(position_errors(predict(agent.actor.detect, held), held))
            curve.wall_s.append(round(trained_s, 2))
            if live is not None:
                live(curve)
    return curve


# ---------------------------------------------------------------------------------------------- shipped results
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
        path = os.path.join(archive, name, "metrics.jsonl")
        if not os.path.isfile(path):
            continue
        with open(path) as f:
            for line in f:
                row = json.loads(line)
                if row.get("kind") == "detection_pretrain":
                    out[name] = row
                    break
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
    group). Fractions throughout."""
    from ddpgfd_core.book.runtime import FIDELITY_DIR
    from ddpgfd_core.results import PAPER_TABLE1, TABLE1_METHODS

    entries = read_json(summary or os.path.join(FIDELITY_DIR, "summary.json"))["entries"]
    rows = []
    for method in TABLE1_METHODS:
        paper = PAPER_TABLE1.get((task, method))
        state = [e for e in entries if (e["task"], e["method"], e["obs"], e["action_dims"]) == (task, method, "state", 5)]
        pixels = sorted((g for g in groups if g["method"] == method), key=lambda g: -len(g["seeds"]))[:1]
        rows.append({"method": method, "paper": None if paper is None else paper / 100,
                     "state": state[0]["test_mean"] if state else None,
                     "state_seeds": int(state[0]["n_tested"]) if state else 0,
                     "pixels": pixels[0]["final_test_mean"] if pixels else None,
                     "pixel_seeds": len(pixels[0]["seeds"]) if pixels else 0})
    return rows


def logged_run_errors(path: str = GRASP_JSON) -> list[dict[str, Any]]:
    """The pixel runs' last logged detection errors (metres; ``det_err_*`` of their last evaluation line in
    ``metrics.jsonl``, i.e. measured on training batches) as ``grasp_precision.json`` lists them."""
    return list(read_json(path).get("runs", []))


def load_pixel_policy(path: str = PIXEL_POLICY) -> tuple[Any, Any, dict[str, Any]]:
    """(agent, config, manifest) of the shipped pixel policy (``evaluation.load_agent``: a
    ``torch.load(weights_only=True)`` file; its manifest records the training run)."""
    from ddpgfd_core.evaluation import load_agent

    if not os.path.isfile(path):
        raise ValueError(f"{path!r} does not exist; it ships in data/checkpoints/.")
    agent, config = load_agent(path)
    manifest_path = path + ".manifest.json"
    manifest = read_json(manifest_path) if os.path.isfile(manifest_path) else {}
    return agent, config, manifest


def readable_positions(obs: dict[str, np.ndarray], info: dict[str, Any], atol: float = 1e-5) -> dict[str, list[str]]:
    """For each low-dim key of an observation, which of the three positions appear in it as three consecutive
    numbers (so a network reading that key can copy them): {key: [names]}."""
    found: dict[str, list[str]] = {}
    for key, value in obs.items():
        if key == "image":
            continue
        v = np.asarray(value, np.float64).ravel()
        windows = [v[i : i + 3] for i in range(len(v) - 2)]
        found[key] = [n for n, k in zip(NAMES, ("object_pos", "gripper_pos", "target_pos"))
                      if any(np.allclose(w, info[k], atol=atol) for w in windows)]
    return found


# ----------------------------------------------------------------------------------------------------- the camera
def camera_matrices(camera: Any, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """(view V, projection P), each 4 x 4, of the env's ``CameraSpec``: the matrices PyBullet's
    ``computeViewMatrixFromYawPitchRoll`` (z up) and ``computeProjectionMatrixFOV`` build, as row-major numpy
    arrays (PyBullet returns them column-major, flattened), so that ``P @ V @ [x, y, z, 1]`` is a point's clip
    coordinates.

    The eye sits ``distance`` from ``target``, at ``target + distance * (sin(yaw) cos(pitch), -cos(yaw) cos(pitch),
    -sin(pitch))``, looking at it with z up; ``fov`` is the vertical field of view in degrees."""
    check_int("width", width, 1)
    check_int("height", height, 1)
    target = np.asarray(camera.target, np.float64)
    yaw, pitch = np.radians(camera.yaw), np.radians(camera.pitch)
    eye = target + camera.distance * np.array([np.sin(yaw) * np.cos(pitch), -np.cos(yaw) * np.cos(pitch),
                                               -np.sin(pitch)])
    forward = (target - eye) / np.linalg.norm(target - eye)
    side = np.cross(forward, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    up = np.cross(side, forward)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = side, up, -forward
    view[:3, 3] = -view[:3, :3] @ eye
    f = 1.0 / np.tan(np.radians(camera.fov) / 2.0)
    near, far = camera.near, camera.far
    proj = np.array([[f * height / width, 0.0, 0.0, 0.0], [0.0, f, 0.0, 0.0],
                     [0.0, 0.0, (far + near) / (near - far), 2.0 * far * near / (near - far)],
                     [0.0, 0.0, -1.0, 0.0]])
    return view, proj


def project_with(points: np.ndarray, view: np.ndarray, proj: np.ndarray, width: int, height: int) -> np.ndarray:
    """Pixel coordinates (N, 2) = (column u, row v) of world points (N, 3) (or one point (3,) -> (2,)): clip =
    P V [x, y, z, 1], divide by its w, then u = (x_ndc + 1) W / 2 - 1/2, v = (1 - y_ndc) H / 2 - 1/2 (row 0 at
    the top; pixel centres at integers, as ``imshow`` draws them)."""
    p = np.asarray(points, np.float64)
    one = p.ndim == 1
    p = p.reshape(-1, 3)
    clip = np.c_[p, np.ones(len(p))] @ (proj @ view).T
    ndc = clip[:, :3] / clip[:, 3:4]
    uv = np.c_[(ndc[:, 0] + 1.0) * width / 2.0 - 0.5, (1.0 - ndc[:, 1]) * height / 2.0 - 0.5]
    return uv[0] if one else uv


def project(points: np.ndarray, camera: Any = None, width: int = IMAGE_SIZE, height: int = IMAGE_SIZE) -> np.ndarray:
    """Pixel coordinates (N, 2) of world points (N, 3) in the env's camera image (default camera, 64 x 64)."""
    if camera is None:
        from ddpgfd_core.envs.sim import CameraSpec

        camera = CameraSpec()
    view, proj = camera_matrices(camera, width, height)
    return project_with(points, view, proj, width, height)


# ---------------------------------------------------------------------------------------------------- figures


# ------------------------------------------------------------------------------------------------ the loss weight
def rainbow_detection_loss(pred: Any, target: Any, weight: float = RAINBOW_WEIGHT) -> Any:
    """Rainbow-DDPG's form of the detection loss (its ``ddpg.py``): for each of the three positions,
    ``weight * mean over the batch and the 3 coordinates of the squared error``, in raw simulator coordinates
    (metres), summed. pred, target (B, 9) tensors -> scalar tensor."""
    sq = (pred - target).pow(2).view(-1, 3, 3)  # (B, position, coordinate)
    return weight * sq.mean(dim=(0, 2)).sum()


def coordinate_gradient(loss_fn: Callable[[Any, Any], Any], error_m: float, batch_size: int = 64) -> float:
    """d loss / d pred[0, 0] by autograd, for a batch of ``batch_size`` frames whose predictions are exact except
    the first frame's object x, which is ``error_m`` metres off: the pull the loss puts on one predicted number."""
    import torch

    check_int("batch_size", batch_size, 1)
    target = torch.zeros(batch_size, 9)
    pred = target.clone()
    pred[0, 0] = error_m
    pred.requires_grad_(True)
    loss_fn(pred, target).backward()
    return float(pred.grad[0, 0])


def adam_scale_check(frames: Frames, scale: float, steps: int = 5, lr: float = 1e-3, seed: int = 0,
                     batch_size: int = 32) -> dict[str, float]:
    """Train two copies of the same fresh detection head for ``steps`` Adam steps on the same batches, one on the
    detection loss and one on ``scale`` times it, and compare: the largest difference of their predictions on
    ``frames`` (metres) and the largest prediction change of the first copy (metres), for scale."""
    import copy

    import torch

    from ddpgfd_core import losses as L

    check_int("steps", steps, 1)
    if not scale > 0:
        raise ValueError(f"scale={scale!r} is not allowed; use a number > 0.")
    base = detection_agent(detection_config(lr, seed)).actor
    base.bf16_encoder = False  # float32 throughout, so that only the scale differs
    nets = [copy.deepcopy(base), copy.deepcopy(base)]
    before = predict(nets[0].detect, frames)
    for net, factor in zip(nets, (1.0, scale)):
        opt = torch.optim.Adam(net.parameters(), lr=lr)
        for i in range(steps):
            idx = torch.from_numpy(np.random.default_rng([seed, 4, i]).integers(len(frames), size=batch_size))
            loss = factor * L.detection_loss(net.detect(torch.from_numpy(frames.images)[idx]),
                                             torch.from_numpy(frames.targets)[idx])[0]
            opt.zero_grad()
            loss.backward()
            opt.step()
    a, b = predict(nets[0].detect, frames), predict(nets[1].detect, frames)
    return {"scale": float(scale), "max_difference_m": float(np.abs(a - b).max()),
            "max_change_m": float(np.abs(a - before).max())}


# ------------------------------------------------------------------------------------------- exercise references
def detection_loss_value(pred: np.ndarray, target: np.ndarray) -> float:
    """The reference of exercise 1: ``losses.detection_loss(pred, target)[0]`` as a float, for numpy inputs."""
    import torch

    from ddpgfd_core import losses as L

    return float(L.detection_loss(torch.as_tensor(np.asarray(pred, np.float32)),
                                  torch.as_tensor(np.asarray(target, np.float32)))[0])


def loss_cases(seed: int = 0) -> list[tuple[np.ndarray, np.ndarray]]:
    """Hidden cases of exercise 1: (pred, target) pairs of shape (B, 9) with B = 1, 3, 16, 64."""
    rng = np.random.default_rng([seed, 8])
    cases = []
    for b in (1, 3, 16, 64):
        target = rng.uniform(-0.3, 0.7, (b, 9)).astype(np.float32)
        cases.append((target + rng.normal(0.0, 0.05, (b, 9)).astype(np.float32), target))
    return cases


def projection_cases(seed: int = 0) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, int, int]]:
    """Hidden cases of exercise 2: (point (3,), V, P, width, height) with the env's camera at 64 x 64, 84 x 84 and
    a 96 x 64 image, points drawn in and above the workspace."""
    from ddpgfd_core.envs.sim import CameraSpec

    rng = np.random.default_rng([seed, 9])
    cases = []
    for w, h in ((64, 64), (84, 84), (96, 64)):
        view, proj = camera_matrices(CameraSpec(), w, h)
        for _ in range(3):
            cases.append((rng.uniform([0.35, -0.2, 0.0], [0.75, 0.2, 0.3]), view, proj, w, h))
    return cases


# --------------------------------------------------------------------------------------------- the silent bug
def leaky_detector(actor: Any, observation: Any) -> Any:
    """A detection head wired as a colleague wired it (exercise 5): built on a pixel actor, standardising the
    robot state with statistics of ``observation`` (N, 15), as the agent does. It trains faster than the
    library's head and reports a smaller gripper error."""
    import torch
    from torch import nn
    from torch.nn import functional as F

    from ddpgfd_core.networks import DETECTION_DIM, RunningNorm

    class LeakyDetector(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.actor = actor  # a PixelActor: encode(image), obs_fc
            self.norm = RunningNorm(observation.shape[-1])
            self.norm.update(observation)
            self.head = nn.Linear(actor.image_fc.out_features + actor.obs_fc.out_features, DETECTION_DIM)

        def forward(self, image: torch.Tensor, observation: torch.Tensor) -> torch.Tensor:
            features = self.actor.encode(image)  # (B, 256) image features
            low_dim = F.relu(self.actor.obs_fc(self.norm(observation)))  # (B, 64) robot state features
            return self.head(torch.cat([features, low_dim], dim=-1))  # (B, 9) positions

    return LeakyDetector()


def train_leaky(train: Frames, held: Frames, updates: int, lr: float = 1e-3, seed: int = 0,
                batch_size: int = 64) -> tuple[Any, np.ndarray]:
    """Train a ``leaky_detector`` (on a fresh pixel actor of ``seed``, its new head initialised from ``seed`` too)
    with Adam on the detection loss, on the same batches as ``train_detection``; returns (detector, held-out errors
    (3,) metres). The same seed gives the same detector."""
    import torch

    from ddpgfd_core import losses as L

    check_int("updates", updates, 1)
    _check_lr("lr", lr)
    actor = detection_agent(detection_config(lr, seed)).actor
    with torch.random.fork_rng(devices=[]):  # the new head's weights from ``seed``, the global RNG untouched
        torch.manual_seed(seed)
        detector = leaky_detector(actor, torch.from_numpy(train.observation))
    opt = torch.optim.Adam([p for p in detector.parameters() if p.requires_grad], lr=lr)
    images, targets = torch.from_numpy(train.images), torch.from_numpy(train.targets)
    observation = torch.from_numpy(train.observation)
    for i in range(updates):
        idx = torch.from_numpy(np.random.default_rng([seed, 4, i]).integers(len(train), size=batch_size))
        loss = L.detection_loss(detector(images[idx], observation[idx]), targets[idx])[0]
        opt.zero_grad()
        loss.backward()
        opt.step()
    return detector, position_errors(predict(detector, held, with_state=True), held)


def leak_ablation(detector: Any, frames: Frames) -> float:
    """The reference of exercise 5: the leaky detector's mean gripper error (metres) on ``frames`` when every
    frame's observation is replaced by the frames' mean observation (the image alone must then place the
    gripper)."""
    mean = np.broadcast_to(frames.observation.mean(axis=0), frames.observation.shape).astype(np.float32)
    blind = Frames(frames.images, frames.targets, np.ascontiguousarray(mean), frames.group, frames.source)
    return float(position_errors(predict(detector, blind, with_state=True), blind)[1])


# ---------------------------------------------------------------------------------------------------- the widget



check_detection_loss = FunctionCheck(
    detection_loss_value, loss_cases, "my_detection_loss",
    doc="Exercise 1: ``my_detection_loss(pred (B, 9), target (B, 9))`` -> L_det, on hidden batches.",
    hint="Group the 9 numbers into 3 positions of 3 coordinates; sum the squared errors within each position, "
         "average over the batch, then add the three positions (not a mean over all 9).")
check_project = FunctionCheck(
    project_with, projection_cases, "my_project",
    doc="Exercise 2: ``my_project(point, view, proj, width, height)`` -> (u, v), on hidden cameras and sizes.",
    hint="Multiply P @ V @ [x, y, z, 1] and divide by the 4th component; x_n in [-1, 1] runs left to right over the "
         "columns, y_n bottom to top while rows count from the top; pixel centres sit at integers (subtract 1/2).")


def mean_of_nine_loss(pred: Any, target: Any, weight: float = 1.0) -> Any:
    """A colleague's detection loss: ``weight`` times one mean of the squared error over the batch and all nine
    coordinates (object, gripper, target; x, y, z), on the same metres."""
    return weight * ((pred - target) ** 2).mean()


def _nine_mean_weight() -> float:
    from ddpgfd_core import losses
    from ddpgfd_core.config import AgentConfig

    ours = coordinate_gradient(lambda p, t: AgentConfig().lambda_det * losses.detection_loss(p, t)[0], 0.02, 64)
    return ours / coordinate_gradient(mean_of_nine_loss, 0.02, 64)


check_nine_mean_weight = AnswerCheck(
    _nine_mean_weight, rtol=1e-2,
    doc="Exercise 3: the weight of ``mean_of_nine_loss`` that pulls on one coordinate exactly as hard as this "
        "library's detection term at lambda_det = 100.",
    hint="Write both losses for one coordinate of one frame and differentiate: here lambda_det e^2 / B (a sum over "
         "positions of a mean over frames); there w e^2 / (9 B); e and B cancel.",
    explain="nine times lambda_det: a mean over nine coordinates divides each one's pull by nine, so its weight must "
            "be nine times larger for the same gradient. A weight means nothing without its reduction.")
check_blind_gripper_error = FunctionCheck(
    leak_ablation, lambda leaky, held: [(leaky, held), (leaky, held.take(range(0, len(held), 3)))],
    "my_blind_gripper_error",
    doc="Exercise 5: ``check_blind_gripper_error(fn, leaky, held)``: ``fn(detector, frames)`` -> the gripper error "
        "(m) with every observation replaced by the frames' mean.",
    hint="Build an observation array whose every row is frames.observation.mean(axis=0) (float32), call the "
         "detector under torch.no_grad() on the images and that array, and measure the gripper's mean Euclidean "
         "error (columns 3:6).")

__all__ = ["check_blind_gripper_error", "check_detection_loss", "check_nine_mean_weight", "check_project", "mean_of_nine_loss", "ACTION_DIMS", "adam_scale_check", "camera_matrices", "COLORS", "coordinate_gradient", "demo_frames", "demonstrator_success_at", "detection_agent", "detection_pretrain_lines", "detection_config", "detection_loss_value", "DetectionCurve", "DET_FIELDS", "Frames", "GRASP_JSON", "grasp_tolerance", "HELD_OUT_FIRST", "IMAGE_SIZE", "join", "leak_ablation", "leaky_detector", "load_pixel_policy", "logged_detection_curves", "logged_run_errors", "loss_cases", "mean_position_errors", "NAMES", "PIXEL_FIXES_ARCHIVE", "PIXEL_FIXES_DIR", "PIXEL_FIXES_POLICY", "pixel_run_rows", "pixel_seed_groups", "pixel_table1_rows", "PIXEL_SEEDS_JSON", "PIXEL_POLICY", "PIXEL_RUNS_JSON", "PIXEL_RUN_CSV", "position_errors", "predict", "PROBE_CSV", "probe_curve", "PERCEIVED_JSON", "perceived_state_rows", "PROBE_JSON", "project", "project_with", "projection_cases", "rainbow_detection_loss", "RAINBOW_WEIGHT", "read_csv_rows", "read_json", "readable_positions", "scene_frames", "TASK", "tolerated_error", "train_detection", "train_leaky"]
