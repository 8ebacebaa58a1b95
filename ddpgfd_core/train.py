"""The training loop (collect, store, update, evaluate, log, checkpoint) and the command functions.

Command functions (``ddpgfd_core.cli`` wires ``python -m ddpgfd_core train|resume|eval`` to these)::

    train(task: str, method: str = "ours", obs: str | None = None, steps: int = 1_000_000, seed: int = 0,
          out: str | Path = "runs/run", max_hours: float | None = None, **overrides) -> dict
        # overrides: any config field, e.g. batch_size=256, demo_path="data/demos/x.npz", agent__gamma=0.99,
        # and ablations=("no_bc", ...) (keys of config.ABLATIONS); max_hours: a wall-clock budget for the run
        # returns {"out", "checkpoint", "env_steps", "updates", "success_rate", "wall_s", "interrupted",
        #          "budget_reached"}
    resume(out_dir: str | Path, max_hours: float | None = None) -> dict    # same return value as train
    evaluate(checkpoint: str | Path, episodes: int = 10, seed: int = 0) -> dict
        # returns {"success_rate", "episodes", "return_mean", "return_std", "env_steps", "seeds": [first, last]}

``task`` is a key of ``ddpgfd_core.envs.KUKA_ENV_IDS`` or ``TOY_ENV_IDS`` (``point_reach`` for fast runs);
``method`` one of ``config.METHODS``; ``obs`` ``"state"`` or ``"pixels"`` (None keeps the method's default).

A run directory holds ``config.json``, ``provenance.json`` (commit, command line, start time, run id),
``metrics.jsonl`` (one JSON object per evaluation, plus one after pre-training) and ``checkpoint.pt``. The
checkpoint is written atomically (temporary file, fsync, ``os.replace``, fsync of the directory) every
``checkpoint_every`` env steps, every ``checkpoint_minutes`` of wall clock, at the end and on Ctrl-C or SIGTERM,
so a SIGKILL at any moment leaves the previous good checkpoint (a killed write's temporary file is deleted at the
next start). It holds a sha256 of its own contents (verified by every ``load_checkpoint``), the run id, and the
size and sha256 of ``metrics.jsonl`` when it was written: a resume refuses a checkpoint of another run, a changed
``config.json`` or a ``metrics.jsonl`` it was not saved with, and cuts the file back to that size (the lines a
killed run wrote after its checkpoint, which it writes again). A loss or weight that turns non-finite stops the
run with ``TrainingDiverged``, its last good checkpoint kept. It loads with ``torch.load(..., weights_only=True)``:
networks, optimisers, the replay buffer (arrays as tensors), step counters and every generator state (numpy states as
plain dicts of ints, torch states as uint8 tensors) and the sha256 of the demo file the run read (a resume refuses
a changed file). The env is not pickled: an episode in progress is
restored by resetting with its seed and replaying its actions (the envs are deterministic given both, whatever
they ran before: ``envs/sim.py`` sorts contact pairs), and
the restored observation is compared with the saved one. So k steps + checkpoint + resume + (K - k) steps
gives the same parameters, bit for bit, as K steps straight.

Seeds: training episodes reset with seeds drawn from the run's generator in [0, 1e9); evaluation episodes use
``EVAL_SEED_BASE + 100_000 * seed + i`` (>= 1e9, disjoint); PointReach demos use seeds from ``DEMO_SEED_BASE``.

Reset to demo states (Rainbow-DDPG): with probability ``demo_reset_start`` annealed linearly to
``demo_reset_end`` over ``demo_reset_steps``, an episode starts by resetting with a demo's seed and replaying its
first t actions (t uniform in [0, t_s - margin], before the demo's first success, see ``demo_reset_choices``); the
agent then acts for the rest of the fixed horizon.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import sys
import threading
import time
import uuid
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import gymnasium as gym
import numpy as np
import torch
from tqdm.auto import tqdm

import ddpgfd_core  # noqa: F401  (registers the envs)
from ddpgfd_core.agent import Agent, AgentSpec
from ddpgfd_core.config import RunConfig, make_config
from ddpgfd_core.demos import file_sha256
from ddpgfd_core.envs import TOY_ENV_IDS
from ddpgfd_core.replay import DETECTION_KEYS, Episode, PrioritizedReplay, episode_from_demo, first_success_step
from ddpgfd_core.results import metrics_lines, read_metrics

EVAL_SEED_BASE = 1_000_000_000
"""Evaluation seeds start here; training episode seeds are drawn below it."""
DEMO_SEED_BASE = 2_000_000_000
"""PointReach demos are recorded on seeds DEMO_SEED_BASE, DEMO_SEED_BASE + 1, ..."""
CHECKPOINT_FORMAT = "ddpgfd_core.checkpoint"
CHECKPOINT_VERSION = 1
CHECKPOINT_NAME = "checkpoint.pt"
POLICY_FORMAT = "ddpgfd_core.policy"
"""A policy file (``export_policy``): configuration, actor and input normalisers only -- what ``eval`` needs."""


class CheckpointError(ValueError):
    """A checkpoint that cannot be used: missing, corrupt, truncated, or from another format/configuration."""


def _metrics_mark(data: bytes) -> dict[str, Any]:
    """What a checkpoint records of ``metrics.jsonl``: its size and sha256 when the checkpoint was written."""
    import hashlib

    return {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}


def _read_json(path: Path, what: str) -> Any:
    """The JSON in ``path`` (None when there is no such file); unreadable JSON raises ``CheckpointError``."""
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"{str(path)!r} is not a readable {what} ({exc}), so restore it to resume the "
                              f"run.") from None


# ------------------------------------------------------------------------------------------------------------------
# Environment, demos, evaluation
# ------------------------------------------------------------------------------------------------------------------
def make_env(config: RunConfig) -> gym.Env:
    """The run's env: ``gymnasium.make(config.env.env_id, action_dims=..., obs_mode=..., [image_size=...])``; keyword
    arguments the env does not take (``env_kwargs``) raise ``ValueError``."""
    try:
        return gym.make(config.env.env_id, disable_env_checker=True, **config.env.make_kwargs())
    except TypeError as exc:
        raise ValueError(f"env_kwargs={config.env.env_kwargs!r} is not allowed for the {config.env.task} env "
                         f"({exc}).") from None


def default_demo_path(task: str, action_dims: int) -> Path:
    """Where a Kuka task's demo file is looked for when ``demo_path`` is empty: ``data/demos/<task>_<A>d.npz``
    under the current directory, else under the repository that holds this package."""
    name = Path("data/demos") / f"{task}_{action_dims}d.npz"
    repo = Path(__file__).resolve().parents[1] / name
    return name if name.exists() or not repo.exists() else repo


def demo_file(config: RunConfig) -> Path | None:
    """The demo file a run reads (``demo_path``, else ``default_demo_path``), or None when it reads none (no demos,
    or PointReach, whose demos are scripted in memory)."""
    if config.train.demo_episodes == 0 or config.env.task in TOY_ENV_IDS:
        return None
    return Path(config.train.demo_path or default_demo_path(config.env.task, config.env.action_dims))


def load_demo_episodes(config: RunConfig, with_images: bool = True) -> list[Episode]:
    """The run's demo episodes (``demo_episodes`` of them, failures dropped if asked), images for pixel runs."""
    n = config.train.demo_episodes
    if n == 0:
        return []
    pixels = config.env.obs == "pixels"
    if config.env.task in TOY_ENV_IDS:
        from ddpgfd_core.envs.toy import collect_demos

        kwargs = config.env.make_kwargs()
        if not (pixels and with_images):  # no images needed: record the cheaper state observations
            kwargs["obs_mode"] = "state"
            kwargs.pop("image_size", None)
        raw = collect_demos(n, DEMO_SEED_BASE, kwargs)
        episodes = [episode_from_demo(d) for d in raw]
        for e, d in zip(episodes, raw):
            e.extras["seed"] = d.seed
    else:
        from ddpgfd_core.demos import DemoFileError, episode_images, load_demos  # written beside the Kuka envs

        path = demo_file(config)
        assert path is not None
        if not path.exists():
            raise DemoFileError(f"demo file {str(path)!r} does not exist; pass demo_path=<file written by "
                                f"ddpgfd_core.demos> or set demo_episodes=0.")
        demo_set = load_demos(str(path))
        task = demo_set.env_kwargs.get("task", config.env.task)
        if task != config.env.task:
            raise DemoFileError(f"demo file {str(path)!r} holds {task} demos; this run's task is {config.env.task}, "
                                f"so pass a demo file recorded for it.")
        dims = demo_set.env_kwargs.get("action_dims", config.env.action_dims)
        if dims != config.env.action_dims:
            raise ValueError(f"demo file {str(path)!r} holds {dims}-D actions; this run uses "
                             f"action_dims={config.env.action_dims}.")
        episodes = []
        for i, d in enumerate(demo_set.episodes[:n]):
            images = episode_images(demo_set, i, config.env.image_size) if pixels and with_images else None
            e = episode_from_demo(d, images)
            e.extras["seed"] = int(d.seed)
            episodes.append(e)
    if config.train.drop_failed_demos:
        episodes = [e for e in episodes if e.success]
        if not episodes:
            raise ValueError(f"none of the {n} demo episodes succeeded, so none is left after dropping failures.")
    return episodes


def demo_reset_choices(demo: Episode, train: Any) -> int:
    """How many prefix lengths a demo reset may replay from ``demo`` (drawn uniformly from [0, choices)): the demo's
    whole length T, or with ``train.demo_reset_before_success`` only up to ``demo_reset_margin`` steps before the
    demo's first rewarded action t_s, i.e. t_s - margin + 1 choices (at least 1: the demo's initial state)."""
    if not train.demo_reset_before_success:
        return len(demo)
    first = first_success_step(demo.rewards)
    last_ok = (len(demo) - 1 if first is None else first) - train.demo_reset_margin
    return max(1, min(len(demo), last_ok + 1))


def importance_exponent(beta0: float, beta_end: float, env_steps: int, beta_steps: int) -> float:
    """beta of the importance weights after ``env_steps``: linear from ``beta0`` to ``beta_end`` over ``beta_steps``."""
    return beta0 + (beta_end - beta0) * min(1.0, env_steps / beta_steps)


def run_episode(agent: Agent, env: gym.Env, seed: int, prefix: Sequence[np.ndarray] = (),
                watch: Callable[[dict[str, Any], bool], None] | None = None) -> tuple[bool, float]:
    """One deterministic-policy episode from ``reset(seed=seed)``, after replaying the actions ``prefix`` (e.g. a
    demo's first steps; their rewards are not counted): (success at the end, return). ``watch(info, first)``, if
    given, sees the env's info once the policy takes over (``first`` True) and after each of its steps."""
    obs, info = env.reset(seed=seed)
    for a in prefix:
        obs, _, _, _, info = env.step(a)
    if watch is not None:
        watch(info, True)
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(agent.act(obs, explore=False))
        total += float(reward)
        done = terminated or truncated
        if watch is not None:
            watch(info, False)
    return bool(info["is_success"]), total


def evaluation_seeds(seed: int, episodes: int) -> list[int]:
    """The episode seeds of evaluation ``seed``: ``EVAL_SEED_BASE + 100_000 * seed + i`` for i < ``episodes``
    (disjoint from training seeds, which lie below ``EVAL_SEED_BASE``)."""
    return [EVAL_SEED_BASE + 100_000 * seed + i for i in range(episodes)]


def evaluate_agent(agent: Agent, env: gym.Env, episodes: int, seed: int) -> dict[str, Any]:
    """Success rate and returns over the ``episodes`` seeds of ``evaluation_seeds(seed, episodes)``."""
    seeds = evaluation_seeds(seed, episodes)
    results = [run_episode(agent, env, s) for s in seeds]
    returns = np.array([r for _, r in results])
    return {
        "success_rate": float(np.mean([s for s, _ in results])),
        "episodes": episodes,
        "return_mean": float(returns.mean()),
        "return_std": float(returns.std()),
        "seeds": [seeds[0], seeds[-1]],
    }


# ------------------------------------------------------------------------------------------------------------------
# Checkpoints
# ------------------------------------------------------------------------------------------------------------------
CHECKSUM_KEY = "payload_sha256"
"""The key under which ``save_checkpoint`` stores the sha256 of everything else in the payload."""


def _digest(h: Any, obj: Any) -> None:
    """Feed ``obj`` (the nested dicts, lists, tensors and scalars of a payload) into the hash ``h``, order-free for
    dict keys and exact for tensors (dtype, shape and bytes)."""
    if isinstance(obj, torch.Tensor):
        flat = obj.detach().cpu().contiguous().reshape(-1)
        h.update(f"T{flat.dtype}{tuple(obj.shape)}|".encode())
        h.update(memoryview(flat.view(torch.uint8).numpy()))
    elif isinstance(obj, dict):
        h.update(f"D{len(obj)}|".encode())
        for key in sorted(obj, key=lambda k: (type(k).__name__, str(k))):
            _digest(h, key)
            _digest(h, obj[key])
    elif isinstance(obj, (list, tuple)):
        h.update(f"L{len(obj)}|".encode())
        for item in obj:
            _digest(h, item)
    elif isinstance(obj, float):
        h.update(f"F{obj.hex()}|".encode())
    elif obj is None or isinstance(obj, (bool, int, str)):
        text = repr(obj).encode()
        h.update(f"{type(obj).__name__}{len(text)}|".encode() + text)
    else:
        h.update(f"O{type(obj).__qualname__}|{obj!r}|".encode())


def payload_sha256(payload: dict[str, Any]) -> str:
    """sha256 over a checkpoint payload's contents (tensor bytes included), its own checksum key left out."""
    import hashlib

    h = hashlib.sha256()
    _digest(h, {k: v for k, v in payload.items() if k != CHECKSUM_KEY})
    return h.hexdigest()


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_temps(path: str | Path) -> list[Path]:
    """Delete the temporary files ``.<name>.tmp-<pid>`` that writes of ``path`` left behind when they were killed
    (their process is gone, or it is this one); a live process's write in progress is left alone."""
    path = Path(path)
    removed = []
    for tmp in path.parent.glob(f".{path.name}.tmp-*"):
        pid = tmp.name.rsplit("-", 1)[1]
        if pid.isdigit() and (int(pid) == os.getpid() or not _pid_alive(int(pid))):
            tmp.unlink(missing_ok=True)
            removed.append(tmp)
    return removed


def write_json_atomic(path: Path, record: Any) -> None:
    """Write ``record`` as indented JSON through a temporary file and ``os.replace``, so that a kill leaves the old
    file or the new one, never a torn one."""
    remove_stale_temps(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        tmp.write_text(json.dumps(record, indent=2) + "\n")
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def save_checkpoint(path: str | Path, payload: dict[str, Any]) -> None:
    """Write ``payload`` atomically with its checksum (``payload_sha256``): temp file in the same folder, fsync,
    ``os.replace``, fsync the folder. A failed write removes its temp file; stale ones of killed writes go first."""
    from ddpgfd_core.demos import check_output_file

    path = Path(path)
    check_output_file(path)
    remove_stale_temps(path)
    payload = {**payload, CHECKSUM_KEY: payload_sha256(payload)}
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            torch.save(payload, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Load a checkpoint with ``weights_only=True`` and verify its checksum; a bad file raises ``CheckpointError``
    with one sentence. (A checkpoint written before checksums existed has none to verify.)"""
    path = Path(path)
    if path.is_dir():
        path = path / CHECKPOINT_NAME
    if not path.is_file():
        raise CheckpointError(f"there is no checkpoint at {str(path)!r}.")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any failure to unpickle means the file is unusable
        raise CheckpointError(f"{str(path)!r} is not a readable checkpoint (corrupt or truncated file: "
                              f"{type(exc).__name__}).") from None
    if not isinstance(payload, dict) or payload.get("format") not in (CHECKPOINT_FORMAT, POLICY_FORMAT):
        raise CheckpointError(f"{str(path)!r} is not a ddpgfd_core checkpoint.")
    if payload.get("version") != CHECKPOINT_VERSION:
        raise CheckpointError(f"{str(path)!r} has checkpoint version {payload.get('version')!r}; this ddpgfd_core "
                              f"reads version {CHECKPOINT_VERSION}.")
    stored = payload.get(CHECKSUM_KEY)
    if stored is not None and stored != payload_sha256(payload):
        raise CheckpointError(f"{str(path)!r} fails its checksum: its contents changed after it was written (a "
                              f"damaged disk or copy), so restore it from a copy or start the run again.")
    return payload


PARTS = {CHECKPOINT_FORMAT: ("config", "agent", "replay", "loop"), POLICY_FORMAT: ("config", "policy", "loop")}
"""The parts each kind of checkpoint must hold to be evaluated or resumed."""


def require_parts(payload: dict[str, Any], path: str | Path) -> None:
    """Raise ``CheckpointError`` when the checkpoint lacks one of the parts its format needs."""
    for part in PARTS[payload["format"]]:
        if not isinstance(payload.get(part), dict):
            raise CheckpointError(f"{str(path)!r} lacks {part!r}, so it is not a complete ddpgfd_core checkpoint.")


# ------------------------------------------------------------------------------------------------------------------
# Loop state
# ------------------------------------------------------------------------------------------------------------------
@dataclass
class LoopState:
    """Everything the loop carries between steps besides agent and replay (all of it checkpointed)."""

    rng: np.random.Generator
    env_steps: int = 0
    updates: int = 0
    pretrain_updates: int = 0
    update_credit: float = 0.0
    episodes: int = 0
    wall_s: float = 0.0
    recent_success: list[bool] = field(default_factory=list)
    # episode in progress: reset seed, demo-prefix + agent actions applied since reset, recorded rows
    ep_seed: int | None = None
    ep_prefix: int = 0
    ep_env_actions: list[np.ndarray] = field(default_factory=list)
    ep_obs: dict[str, list[np.ndarray]] = field(default_factory=dict)
    ep_actions: list[np.ndarray] = field(default_factory=list)
    ep_rewards: list[float] = field(default_factory=list)
    # diagnostics accumulated since the last metrics line
    sums: dict[str, float] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)

    def accumulate(self, out: dict[str, float]) -> None:
        for k, v in out.items():
            if isinstance(v, float) and math.isfinite(v):
                self.sums[k] = self.sums.get(k, 0.0) + v
                self.counts[k] = self.counts.get(k, 0) + 1

    def drain_means(self) -> dict[str, float]:
        means = {k: self.sums[k] / self.counts[k] for k in self.sums}
        self.sums, self.counts = {}, {}
        return means

    def state_dict(self) -> dict[str, Any]:
        stack = lambda rows: torch.from_numpy(np.stack(rows)) if rows else None  # noqa: E731
        return {
            "rng": self.rng.bit_generator.state,
            "env_steps": self.env_steps, "updates": self.updates, "pretrain_updates": self.pretrain_updates,
            "update_credit": self.update_credit, "episodes": self.episodes, "wall_s": self.wall_s,
            "recent_success": [bool(s) for s in self.recent_success],
            "ep_seed": self.ep_seed, "ep_prefix": self.ep_prefix,
            "ep_env_actions": stack(self.ep_env_actions),
            "ep_obs": {k: stack(v) for k, v in self.ep_obs.items()},
            "ep_actions": stack(self.ep_actions),
            "ep_rewards": [float(r) for r in self.ep_rewards],
            "sums": dict(self.sums), "counts": dict(self.counts),
        }

    def load_state_dict(self, s: dict[str, Any]) -> None:
        unstack = lambda t: [] if t is None else list(t.numpy())  # noqa: E731
        self.rng.bit_generator.state = s["rng"]
        for k in ("env_steps", "updates", "pretrain_updates", "episodes", "ep_prefix"):
            setattr(self, k, int(s[k]))
        self.update_credit, self.wall_s = float(s["update_credit"]), float(s["wall_s"])
        self.recent_success = list(s["recent_success"])
        self.ep_seed = None if s["ep_seed"] is None else int(s["ep_seed"])
        self.ep_env_actions = unstack(s["ep_env_actions"])
        self.ep_obs = {k: unstack(v) for k, v in s["ep_obs"].items()}
        self.ep_actions = unstack(s["ep_actions"])
        self.ep_rewards = list(s["ep_rewards"])
        self.sums, self.counts = dict(s["sums"]), dict(s["counts"])


class _StopFlag:
    """SIGINT (Ctrl-C) and SIGTERM set a flag that the loop checks between steps (it then checkpoints and stops); a
    second signal interrupts at once. ``signal`` names the first one."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.stop = False
        self.signal: str | None = None
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> _StopFlag:
        if threading.current_thread() is threading.main_thread():
            for signum in self.SIGNALS:
                self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def _handle(self, signum: int, frame: Any) -> None:
        if self.stop:
            raise KeyboardInterrupt
        self.stop = True
        self.signal = signal.Signals(signum).name

    def __exit__(self, *exc: Any) -> None:
        for signum, previous in self._previous.items():
            signal.signal(signum, signal.SIG_DFL if previous is None else previous)


class TrainingDiverged(RuntimeError):
    """A run whose losses or parameters became non-finite; its last good checkpoint is kept."""


# ------------------------------------------------------------------------------------------------------------------
# The loop
# ------------------------------------------------------------------------------------------------------------------
class Trainer:
    """Holds the run's objects; ``run()`` is the one loop. Build with ``Trainer(config, out)``; resume with
    ``Trainer.from_checkpoint(out)``."""

    def __init__(self, config: RunConfig, out: str | Path, checkpoint: dict[str, Any] | None = None) -> None:
        self.config = cfg = config
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        remove_stale_temps(self.out / CHECKPOINT_NAME)
        (self.out / ".metrics.jsonl.tmp").unlink(missing_ok=True)  # left by a kill while cutting metrics back
        if checkpoint is None:
            self._refuse_foreign_metrics()
            self.run_id: str | None = uuid.uuid4().hex
            self._metrics_mark: dict[str, Any] | None = _metrics_mark(b"")
            self._saved_steps: int | None = None
        else:
            self._check_folder(checkpoint)
            self.run_id = checkpoint.get("run_id")
            self._metrics_mark = checkpoint.get("metrics")  # None: written before checkpoints recorded it
            self._saved_steps = int(checkpoint["loop"]["env_steps"])
        self._trim_pending = True
        seed = cfg.train.seed
        self.env = make_env(cfg)
        self.eval_env = make_env(cfg)
        self.spec = AgentSpec.from_env(self.env, cfg.env.obs == "pixels", cfg.agent.actor_goal)
        self.agent = Agent(cfg.agent, self.spec, seed)
        unwrapped = self.env.unwrapped
        self.replay = PrioritizedReplay(
            cfg.replay.capacity, cfg.agent.gamma, np.random.default_rng([seed, 2]), self.spec.obs_keys,
            cfg.replay.n_step, cfg.replay.alpha, cfg.replay.prioritized, cfg.replay.demo_reward, cfg.replay.her_k,
            getattr(unwrapped, "compute_reward", None), getattr(unwrapped, "state_goal_slice", None),
            demo_fraction=cfg.replay.demo_fraction,
        )
        self.state = LoopState(rng=np.random.default_rng([seed, 3]))
        # a resumed run has its demos in the replay buffer; it reloads them (without images) only for demo resets,
        # from the very file it started with (a regenerated file would silently change where resets start)
        resets = cfg.train.demo_reset_start > 0 or cfg.train.demo_reset_end > 0
        path = demo_file(cfg)
        self.demo_sha256 = file_sha256(str(path)) if path is not None and path.exists() else None
        started_with = None if checkpoint is None else checkpoint.get("demo_sha256")
        if resets and started_with is not None and started_with != self.demo_sha256:
            raise CheckpointError(f"the demo file {str(path)!r} has changed since this run started (sha256 "
                                  f"{started_with[:12]}..., now {str(self.demo_sha256)[:12]}...); restore that file "
                                  f"to resume the run, or start a new one.")
        self.demos = load_demo_episodes(cfg, with_images=True) if checkpoint is None else \
            load_demo_episodes(cfg, with_images=False) if resets else []
        eval_seeds = range(EVAL_SEED_BASE + 100_000 * seed, EVAL_SEED_BASE + 100_000 * seed + cfg.train.eval_episodes)
        clash = [e.extras["seed"] for e in self.demos if e.extras.get("seed") in eval_seeds]
        if clash:
            raise ValueError(f"demo seed {clash[0]} is also an evaluation seed of this run; record the demos with "
                             f"another seed or train with another seed.")
        if checkpoint is None:
            self.replay.add_demos(self.demos)
            for e in self.demos:
                self.agent.observe(e.obs)
        else:
            try:
                self.agent.load_state_dict(checkpoint["agent"])
                self.replay.load_state_dict(checkpoint["replay"])
                self.state.load_state_dict(checkpoint["loop"])
            except (KeyError, TypeError, ValueError) as exc:
                raise CheckpointError(f"{str(self.out / CHECKPOINT_NAME)!r} does not match its own configuration "
                                      f"({type(exc).__name__}: {exc}).") from None
        self.obs: dict[str, np.ndarray] | None = None
        if checkpoint is not None:
            self._restore_episode(checkpoint["loop"].get("ep_last_state"))
        self._guard_updates()

    @classmethod
    def from_checkpoint(cls, out: str | Path) -> Trainer:
        payload = load_checkpoint(out)
        if payload["format"] == POLICY_FORMAT:
            raise CheckpointError(f"{str(out)!r} is an exported policy (actor only), which can be evaluated but "
                                  f"not resumed; resume from the run's checkpoint.pt.")
        require_parts(payload, out)
        try:
            config = RunConfig.from_dict(payload["config"])
        except ValueError as exc:
            raise CheckpointError(str(exc)) from None
        return cls(config, Path(out) if Path(out).is_dir() else Path(out).parent, payload)

    # --- the folder and the checkpoint belong together ----------------------------------------------------------
    def _refuse_foreign_metrics(self) -> None:
        path = self.out / "metrics.jsonl"
        if path.exists() and path.stat().st_size > 0:
            raise ValueError(f"{str(self.out)!r} already holds metrics.jsonl of another run, which a new run would "
                             f"overwrite; resume that run from its checkpoint, or move the file away or choose "
                             f"another folder.")

    def _check_folder(self, checkpoint: dict[str, Any]) -> None:
        """Refuse a checkpoint that is not this folder's: another run's id (``provenance.json``), another
        configuration (``config.json``), or a ``metrics.jsonl`` other than the one it was saved with."""
        ckpt = str(self.out / CHECKPOINT_NAME)
        theirs, prov = checkpoint.get("run_id"), _read_json(self.out / "provenance.json", "run provenance")
        if prov is not None and not isinstance(prov, dict):
            raise CheckpointError(f"{str(self.out / 'provenance.json')!r} is not a JSON object, so restore it to "
                                  f"resume the run.")
        mine = None if prov is None else prov.get("run_id")
        if theirs is not None and mine is not None and theirs != mine:
            raise CheckpointError(f"{ckpt!r} belongs to another run (run id {theirs[:12]}...) than the folder it is "
                                  f"in (run id {str(mine)[:12]}...), so resuming would mix two runs; put the "
                                  f"run's own checkpoint back or start a new run.")
        self._check_config_json()
        mark = checkpoint.get("metrics")
        path = self.out / "metrics.jsonl"
        if mark is not None:
            data = path.read_bytes()[: int(mark["bytes"])] if path.exists() else b""
            if _metrics_mark(data) != {"bytes": int(mark["bytes"]), "sha256": mark["sha256"]}:
                raise CheckpointError(f"{str(path)!r} is not the one this checkpoint was saved with (its first "
                                      f"{mark['bytes']} bytes differ from what {ckpt!r} recorded), so resuming would "
                                      f"lose or mix evaluation lines; restore the run's own metrics.jsonl or start "
                                      f"a new run.")

    def _check_config_json(self) -> None:
        path = self.out / "config.json"
        if not path.exists():
            return
        stored = _read_json(path, "run configuration")
        try:
            folder = RunConfig.from_dict(stored).to_dict()
        except ValueError as exc:
            raise CheckpointError(f"{str(path)!r} is not a valid run configuration ({str(exc).rstrip('.')}), so "
                                  f"restore it to resume the run.") from None
        ours = self.config.to_dict()
        diffs = [f"{k} is {folder[k]!r}, the checkpoint's {ours[k]!r}" for k in ("method", "ablations")
                 if folder[k] != ours[k]]
        diffs += [f"{sec}.{k} is {folder[sec].get(k)!r}, the checkpoint's {v!r}" for sec in ("env", "agent", "replay",
                  "train") for k, v in ours[sec].items() if folder[sec].get(k) != v]
        if diffs:
            raise CheckpointError(f"{str(path)!r} differs from its checkpoint (" + "; ".join(diffs[:3]) + "), so "
                                  f"resuming would train one configuration and report another; restore config.json "
                                  f"or start a new run.")

    # --- divergence ---------------------------------------------------------------------------------------------
    def _guard_updates(self) -> None:
        """Check every gradient update (pre-training included) for non-finite losses before its priorities or any
        checkpoint can carry them on."""
        update = self.agent.update

        def checked(batch: Any) -> dict[str, Any]:
            out = update(batch)
            bad = [k for k in ("critic_loss", "actor_loss") if k in out and not math.isfinite(out[k])]
            if bad:
                raise self._diverged(self._when(), f"{bad[0]} is {out[bad[0]]}")
            if "actor_loss" in out and not all(bool(torch.isfinite(p).all()) for p in self.agent.actor.parameters()):
                raise self._diverged(self._when(), "actor parameters are not finite")  # before it acts with them
            return out

        self.agent.update = checked  # type: ignore[method-assign]

    def _when(self) -> str:
        st = self.state
        if st.pretrain_updates < self.config.train.pretrain_steps:
            return f"in pre-training (update {self.agent.updates})"
        return f"at env step {st.env_steps} (update {self.agent.updates})"

    def _nonfinite_network(self) -> str | None:
        """The first of the agent's networks with a non-finite parameter, or None."""
        for name in ("actor", "critic", "actor_target", "critic_target"):
            if not all(bool(torch.isfinite(p).all()) for p in getattr(self.agent, name).parameters()):
                return name
        return None

    def _diverged(self, when: str, what: str) -> TrainingDiverged:
        kept = "no checkpoint was written yet" if self._saved_steps is None else \
            f"the last good checkpoint, at env step {self._saved_steps}, is kept in {str(self.out / CHECKPOINT_NAME)!r}"
        return TrainingDiverged(f"training diverged {when}: {what}; {kept}, so lower the learning rates or loss "
                                f"weights (or clip gradients) before training on.")

    # --- episodes ---------------------------------------------------------------------------------------------
    def _record(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        for k in self.replay.store_keys:
            self.state.ep_obs.setdefault(k, []).append(np.asarray(obs[k]).copy())
        for k in DETECTION_KEYS:
            self.state.ep_obs.setdefault(k, []).append(np.asarray(info.get(k, np.zeros(3)), np.float32))

    def _demo_reset_rate(self) -> float:
        t = self.config.train
        frac = min(1.0, self.state.env_steps / t.demo_reset_steps)
        return t.demo_reset_start + (t.demo_reset_end - t.demo_reset_start) * frac

    def _start_episode(self) -> dict[str, np.ndarray]:
        """Reset (possibly to a demo state, by replaying a demo prefix) and start recording."""
        st = self.state
        rate = self._demo_reset_rate()
        prefix: np.ndarray = np.zeros((0, self.spec.action_dim), np.float32)
        if rate > 0 and self.demos and st.rng.random() < rate:
            demo = self.demos[int(st.rng.integers(len(self.demos)))]
            seed = int(demo.extras["seed"])
            prefix = demo.actions[: int(st.rng.integers(demo_reset_choices(demo, self.config.train)))]
        else:
            seed = int(st.rng.integers(EVAL_SEED_BASE))
        obs, info = self.env.reset(seed=seed)
        for a in prefix:
            obs, _, _, _, info = self.env.step(a)
        st.ep_seed, st.ep_prefix = seed, len(prefix)
        st.ep_env_actions = [np.asarray(a, np.float32) for a in prefix]
        st.ep_obs, st.ep_actions, st.ep_rewards = {}, [], []
        self._record(obs, info)
        self.agent.reset_noise()
        return obs

    def _restore_episode(self, last_state: torch.Tensor | None) -> None:
        """Bring the env back to the checkpointed mid-episode state by replaying seed and actions."""
        st = self.state
        if st.ep_seed is None:
            return
        obs, _ = self.env.reset(seed=st.ep_seed)
        for a in st.ep_env_actions:
            obs, _, _, _, _ = self.env.step(a)
        if last_state is not None and not np.array_equal(obs["state"], last_state.numpy()):
            raise CheckpointError("replaying the episode in progress did not reproduce the saved state, so this "
                                  "env is not deterministic under reset(seed) + actions.")
        self.obs = obs

    def _finish_episode(self, terminated: bool, success: bool) -> None:
        st = self.state
        obs = {k: np.stack(v) for k, v in st.ep_obs.items()}
        episode = Episode(obs=obs, actions=np.stack(st.ep_actions), rewards=np.asarray(st.ep_rewards, np.float32),
                          terminated=terminated, success=success)
        self.replay.add_episode(episode)
        self.agent.observe(obs)
        st.episodes += 1
        st.recent_success = (st.recent_success + [success])[-20:]
        st.ep_seed = None

    # --- checkpoint / metrics ---------------------------------------------------------------------------------
    def checkpoint(self) -> Path:
        """Save the run (never with non-finite weights: ``TrainingDiverged`` instead, the last good one kept)."""
        bad = self._nonfinite_network()
        if bad is not None:
            raise self._diverged(f"at env step {self.state.env_steps}", f"{bad} parameters are not finite")
        metrics = self._metrics_now()
        loop = self.state.state_dict()
        loop["ep_last_state"] = torch.from_numpy(np.asarray(self.obs["state"]).copy()) if self.obs is not None \
            and self.state.ep_seed is not None else None
        payload = {
            "format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "config": self.config.to_dict(),
            "agent": self.agent.state_dict(), "replay": self.replay.state_dict(), "loop": loop,
            "demo_sha256": self.demo_sha256, "run_id": self.run_id, "metrics": metrics,
        }
        path = self.out / CHECKPOINT_NAME
        save_checkpoint(path, payload)
        self._metrics_mark, self._saved_steps = metrics, self.state.env_steps
        return path

    # --- detection pre-training ---------------------------------------------------------------------------
    def _detection_pretraining_due(self) -> bool:
        cfg = self.config
        return (self.spec.pixels and cfg.agent.lambda_det > 0
                and self.agent.detection_updates < cfg.train.detection_pretrain_steps)

    def detection_frames(self) -> tuple[np.ndarray, np.ndarray]:
        """Frames for detection pre-training: (images (N, H, W, 3) uint8, positions (N, 9) metres) from the demo
        region of the replay buffer and ``detection_scenes`` fresh scenes (first frame + ``detection_scene_steps``
        uniformly random actions each) on seeds drawn from the run's seed (``[seed, 5]``), so the same run always
        sees the same frames."""
        cfg, d = self.config, self.replay.data
        used = d["used"][: self.replay.demo_size] if d else np.zeros(0, bool)
        images = [d["image"][: self.replay.demo_size][used]] if used.any() else []
        targets = [d["detection"][: self.replay.demo_size][used]] if used.any() else []
        rng = np.random.default_rng([cfg.train.seed, 5])
        for _ in range(cfg.train.detection_scenes):
            obs, info = self.env.reset(seed=int(rng.integers(EVAL_SEED_BASE)))
            done, steps = False, 0
            while True:
                images.append(obs["image"][None])
                targets.append(np.concatenate([info.get(k, np.zeros(3)) for k in DETECTION_KEYS])[None].astype(np.float32))
                if done or steps == cfg.train.detection_scene_steps:
                    break
                steps += 1
                obs, _, terminated, truncated, info = self.env.step(
                    rng.uniform(-1.0, 1.0, self.spec.action_dim).astype(np.float32))
                done = terminated or truncated
        self.state.ep_seed = None  # the training env was used: the next step starts a new episode
        return np.concatenate(images), np.concatenate(targets).astype(np.float32)

    def _pretrain_detection(self, flag: _StopFlag, segment_start: float) -> None:
        """``detection_pretrain_steps`` steps of ``Agent.detection_step`` on ``detection_frames``; batch b of
        step i is drawn with ``default_rng([seed, 4, i])``, so a run stopped part-way continues exactly."""
        cfg, agent = self.config, self.agent
        images, targets = self.detection_frames()
        start_updates = agent.detection_updates
        first: dict[str, float] = {}
        sums: dict[str, float] = {}
        tail = 0
        while agent.detection_updates < cfg.train.detection_pretrain_steps and not flag.stop:
            i = agent.detection_updates
            idx = np.random.default_rng([cfg.train.seed, 4, i]).integers(len(images), size=cfg.train.batch_size)
            out = agent.detection_step(torch.from_numpy(images[idx]), torch.from_numpy(targets[idx]))
            if i == start_updates:
                first = out
            if cfg.train.detection_pretrain_steps - i <= 100:  # the last 100 steps' mean is what is logged
                tail += 1
                for k, v in out.items():
                    sums[k] = sums.get(k, 0.0) + v
        if agent.detection_updates >= cfg.train.detection_pretrain_steps:
            self._log({"kind": "detection_pretrain", "env_steps": self.state.env_steps,
                       "detection_updates": agent.detection_updates, "frames": int(len(images)),
                       "wall_s": round(self.state.wall_s + time.perf_counter() - segment_start, 3),
                       **{f"first_{k}": v for k, v in first.items()},
                       **{k: v / max(tail, 1) for k, v in sums.items()}})

    def _metrics_now(self) -> dict[str, Any]:
        """Size and sha256 of ``metrics.jsonl`` as it is now, flushed to disk (what the checkpoint has seen)."""
        path = self.out / "metrics.jsonl"
        if not path.exists():
            return _metrics_mark(b"")
        with open(path, "rb") as f:
            data = f.read()
            os.fsync(f.fileno())
        return _metrics_mark(data)

    def _log(self, record: dict[str, Any]) -> None:
        with open(self.out / "metrics.jsonl", "a") as f:
            f.write(json.dumps(record) + "\n")

    def _trim_metrics(self) -> None:
        """Before the first segment, cut ``metrics.jsonl`` back to what it held at the checkpoint: the lines a
        killed run wrote after it (a torn last line too), which this run writes again identically."""
        path = self.out / "metrics.jsonl"
        if self._trim_pending and path.exists():
            mark = self._metrics_mark
            if mark is None:  # a checkpoint from before the marks: keep lines up to its env steps
                st = self.state
                pretrain_done = st.pretrain_updates >= self.config.train.pretrain_steps
                keep = [line for line, r in metrics_lines(path) if r is not None
                        and r.get("env_steps", 0) <= st.env_steps and (pretrain_done or r.get("kind") != "pretrain")]
                tmp = path.with_name(".metrics.jsonl.tmp")
                tmp.write_text("".join(line + "\n" for line in keep))
                os.replace(tmp, path)
            elif path.stat().st_size > int(mark["bytes"]):
                os.truncate(path, int(mark["bytes"]))
        self._trim_pending = False
        evals = [r["env_steps"] for r in read_metrics(path) if r.get("kind") == "eval"]
        self._last_eval_steps = evals[-1] if evals else -1  # env steps of the last "eval" line in the file

    def _evaluate_and_log(self, segment_start: float, bar: Any, kind: str = "eval") -> dict[str, Any]:
        st = self.state
        ev = evaluate_agent(self.agent, self.eval_env, self.config.train.eval_episodes, self.config.train.seed)
        record = {
            "kind": kind, "env_steps": st.env_steps, "updates": st.updates, "episodes": st.episodes,
            "wall_s": round(st.wall_s + time.perf_counter() - segment_start, 3),
            "success_rate": ev["success_rate"], "return_mean": ev["return_mean"], "return_std": ev["return_std"],
            "eval_episodes": ev["episodes"],
            "train_success_rate": float(np.mean(st.recent_success)) if st.recent_success else float("nan"),
            **st.drain_means(),
        }
        self._log(record)
        if kind == "eval":
            self._last_eval_steps = st.env_steps
        bar.set_postfix(success=f"{ev['success_rate']:.2f}", refresh=False)
        return record

    # --- the loop ---------------------------------------------------------------------------------------------
    def run(self, stop_at: int | None = None, callback: Callable[[Trainer], None] | None = None,
            max_wall_s: float | None = None) -> dict[str, Any]:
        """Train until ``config.train.steps`` env steps (or ``stop_at``, or Ctrl-C); returns a summary dict.

        ``callback(trainer)`` runs after every env step (live plots in notebooks, tests). ``max_wall_s``: a
        wall-clock budget for the whole run (every segment so far included): once reached the run evaluates (unless
        it just did), logs a ``{"kind": "budget_stop", ..., "max_wall_s"}`` line, saves its checkpoint and stops,
        ``budget_reached`` in the summary; ``resume`` with a larger budget continues it.
        """
        if max_wall_s is not None and not max_wall_s > 0:
            raise ValueError(f"max_wall_s={max_wall_s!r} is not allowed; use a number of seconds > 0 or None.")
        cfg, st, agent, replay = self.config, self.state, self.agent, self.replay
        t = cfg.train
        total = t.steps if stop_at is None else min(t.steps, stop_at)
        beta_steps = cfg.replay.beta_steps or t.steps
        segment_start = time.perf_counter()
        steps_at_start = st.env_steps
        last: dict[str, Any] = {}
        self._trim_metrics()
        interrupted = budget_reached = False
        with _StopFlag() as flag, tqdm(total=t.steps, initial=st.env_steps, disable=not t.progress,
                                       dynamic_ncols=True, desc=f"{cfg.method}/{cfg.env.task}") as bar:
            # --- the pixel actor's detection head on simulator-labelled frames, before anything else ---
            if self._detection_pretraining_due():
                self._pretrain_detection(flag, segment_start)
            # --- pre-training on demos (DDPGfD), in chunks so Ctrl-C can stop it ---
            while st.pretrain_updates < t.pretrain_steps and not flag.stop:
                n = min(100, t.pretrain_steps - st.pretrain_updates)
                st.accumulate(agent.pretrain(replay, n, t.batch_size, cfg.replay.beta0))
                st.pretrain_updates += n
                st.updates += n
                if st.pretrain_updates == t.pretrain_steps:
                    last = self._evaluate_and_log(segment_start, bar, kind="pretrain")
            # --- collect, store, update, evaluate, checkpoint ---
            while st.env_steps < total and not flag.stop:
                if max_wall_s is not None and st.wall_s + time.perf_counter() - segment_start >= max_wall_s:
                    budget_reached = True  # checked before each step, so also when resumed with it spent
                    break
                if st.ep_seed is None:
                    self.obs = self._start_episode()
                assert self.obs is not None
                if st.env_steps < t.random_steps:
                    action = st.rng.uniform(-1.0, 1.0, self.spec.action_dim).astype(np.float32)
                else:
                    action = agent.act(self.obs, explore=True)
                obs, reward, terminated, truncated, info = self.env.step(action)
                st.env_steps += 1
                st.ep_env_actions.append(action)
                st.ep_actions.append(action)
                st.ep_rewards.append(float(reward))
                self._record(obs, info)
                self.obs = obs
                if terminated or truncated:
                    self._finish_episode(bool(terminated), bool(info["is_success"]))

                st.update_credit += t.updates_per_step
                can_learn = len(replay) >= t.batch_size and (replay.demo_transitions > 0
                                                              or st.env_steps >= t.learning_starts)
                while st.update_credit >= 1.0:
                    st.update_credit -= 1.0
                    if can_learn:
                        beta = importance_exponent(cfg.replay.beta0, cfg.replay.beta_end, st.env_steps, beta_steps)
                        batch = replay.sample(t.batch_size, beta)
                        out = agent.update(batch)
                        replay.update_priorities(batch.indices, out.pop("priorities"))
                        st.accumulate(out)
                        st.updates += 1

                bar.update(1)
                if st.env_steps % t.eval_every == 0 or st.env_steps == t.steps:
                    last = self._evaluate_and_log(segment_start, bar)
                    elapsed = time.perf_counter() - segment_start
                    bar.set_postfix(success=f"{last['success_rate']:.2f}",
                                    sps=f"{(st.env_steps - steps_at_start) / max(elapsed, 1e-9):.0f}")
                by_time = t.checkpoint_minutes > 0 and time.perf_counter() - segment_start >= 60.0 * t.checkpoint_minutes
                if (st.env_steps % t.checkpoint_every == 0 or by_time) and st.env_steps < t.steps:
                    self._save(segment_start)
                    segment_start, steps_at_start = time.perf_counter(), st.env_steps
                if callback is not None:
                    callback(self)
            if budget_reached:
                if self._last_eval_steps != st.env_steps:  # what the run reached in its budget
                    last = self._evaluate_and_log(segment_start, bar)
                self._log({"kind": "budget_stop", "env_steps": st.env_steps,
                           "wall_s": round(st.wall_s + time.perf_counter() - segment_start, 3),
                           "max_wall_s": max_wall_s})
            interrupted = flag.stop
            path = self._save(segment_start)
        if st.updates == 0 and st.env_steps > 0 and len(replay) < t.batch_size:
            warnings.warn(f"batch_size={t.batch_size} is more than the {len(replay)} transitions stored, so this run "
                          f"made no gradient update; use a smaller batch_size or more steps.", stacklevel=2)
        return {
            "out": str(self.out), "checkpoint": str(path), "env_steps": st.env_steps, "updates": st.updates,
            "success_rate": last.get("success_rate", float("nan")), "wall_s": st.wall_s,
            "interrupted": interrupted, "budget_reached": budget_reached, "signal": flag.signal,
        }

    def _save(self, segment_start: float) -> Path:
        self.state.wall_s += time.perf_counter() - segment_start
        return self.checkpoint()


# ------------------------------------------------------------------------------------------------------------------
# Commands
# ------------------------------------------------------------------------------------------------------------------
def _check_hours(max_hours: float | None) -> None:
    if max_hours is not None and (isinstance(max_hours, bool) or not isinstance(max_hours, (int, float))
                                  or not max_hours > 0):
        raise ValueError(f"max_hours={max_hours!r} is not allowed; use a number of hours > 0 or None.")


def check_run_folder(out: Path) -> None:
    """``out`` can hold a run folder: neither it nor a folder above it is a file (``ValueError``)."""
    for p in (out, *out.parents):
        if p.exists():
            if not p.is_dir():
                raise ValueError(f"out={str(out)!r} is not allowed: {str(p)!r} is a file; name a folder for the "
                                 f"run.")
            return


SAVING_FIELDS = (("train", "progress"), ("train", "checkpoint_every"), ("train", "checkpoint_minutes"))
"""Config fields that change how a run shows progress and saves, not what it learns or logs."""


def _drop_metrics_of_a_killed_start(out: Path, config: RunConfig) -> None:
    """A folder with ``metrics.jsonl`` but no checkpoint is a run killed before its first checkpoint when its
    ``config.json`` is this configuration (saving aside): its lines are deleted, the new run writes them again.
    Any other such folder is refused (``ValueError``), its metrics kept."""
    path = out / "metrics.jsonl"
    if not path.exists() or path.stat().st_size == 0:
        return
    try:
        stored = RunConfig.from_dict(json.loads((out / "config.json").read_text())).to_dict()
    except (OSError, ValueError):
        stored = None
    mine = config.to_dict()
    if stored is not None:
        for sec, key in SAVING_FIELDS:
            stored[sec][key] = mine[sec][key]
    if stored != mine:
        raise ValueError(f"{str(out)!r} already holds metrics.jsonl of another run but no checkpoint, and starting "
                         f"here would overwrite it; move the file away or choose another out folder.")
    path.unlink()


def train(task: str, method: str = "ours", obs: str | None = None, steps: int = 1_000_000, seed: int = 0,
          out: str | Path = "runs/run", max_hours: float | None = None, **overrides: Any) -> dict[str, Any]:
    """Start a run in ``out`` (which must not hold one already) and train it; see the module docstring.

    ``method`` may be a label with ablations (``"ours+no_bc"``), or pass ``ablations=(...)`` among the overrides.
    Everything is checked before the folder is made: a run that cannot start leaves no half-made folder."""
    out = Path(out)
    check_run_folder(out)
    if (out / CHECKPOINT_NAME).exists():
        raise FileExistsError(f"{str(out)!r} already holds a run; resume it with resume({str(out)!r}) or choose "
                              f"another out directory.")
    _check_hours(max_hours)
    if obs is not None:
        overrides["obs"] = obs
    ablations = overrides.pop("ablations", ())
    config = make_config(method, ablations, task=task, steps=steps, seed=seed, **overrides)
    _drop_metrics_of_a_killed_start(out, config)
    created = not out.exists()
    try:
        trainer = Trainer(config, out)
    except BaseException:
        if created:
            shutil.rmtree(out, ignore_errors=True)
        raise
    write_json_atomic(out / "config.json", config.to_dict())
    from ddpgfd_core.demos import git_commit

    started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    from ddpgfd_core.results import config_sha256

    provenance = {"commit": git_commit(), "argv": sys.argv, "started": started, "label": config.label,
                  "run_id": trainer.run_id, "config_sha256": config_sha256(config.to_dict())}
    write_json_atomic(out / "provenance.json", provenance)
    return trainer.run(max_wall_s=None if max_hours is None else 3600.0 * max_hours)


def resume(out_dir: str | Path, max_hours: float | None = None) -> dict[str, Any]:
    """Continue the run in ``out_dir`` from its checkpoint, exactly where it stopped (``max_hours``: stop once the
    run's total wall-clock time reaches it, see ``Trainer.run``). A checkpoint that is not the folder's own
    (another run, another ``config.json``, other metrics) is refused before anything changes.

    Each resume is appended to the run's ``provenance.json`` (``resumes``: commit, command line, time, env steps),
    since the code that continues a run may be newer than the code that started it."""
    from ddpgfd_core.demos import git_commit
    from ddpgfd_core.record import run_provenance

    _check_hours(max_hours)
    trainer = Trainer.from_checkpoint(out_dir)
    folder = trainer.out
    if (folder / "config.json").exists():
        prov = run_provenance(folder)
        if trainer.run_id is not None:
            prov.setdefault("run_id", trainer.run_id)
        prov.setdefault("resumes", []).append({
            "commit": git_commit(), "argv": sys.argv, "time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "env_steps": trainer.state.env_steps})
        write_json_atomic(folder / "provenance.json", prov)
    return trainer.run(max_wall_s=None if max_hours is None else 3600.0 * max_hours)


def load_agent(checkpoint: str | Path, payload: dict[str, Any] | None = None) -> tuple[Agent, RunConfig]:
    """The trained agent and its configuration from a checkpoint file or run directory."""
    payload = load_checkpoint(checkpoint) if payload is None else payload
    require_parts(payload, checkpoint)
    try:
        config = RunConfig.from_dict(payload["config"])
    except ValueError as exc:
        raise CheckpointError(str(exc)) from None
    env = make_env(config)
    agent = Agent(config.agent, AgentSpec.from_env(env, config.env.obs == "pixels", config.agent.actor_goal), config.train.seed)
    try:
        if payload["format"] == POLICY_FORMAT:
            agent.load_policy_state(payload["policy"])
        else:
            agent.load_state_dict(payload["agent"])
    except (ValueError, KeyError, TypeError) as exc:
        raise CheckpointError(f"{str(checkpoint)!r} does not match its own configuration ({exc}).") from None
    env.close()
    return agent, config


def export_policy(checkpoint: str | Path, out: str | Path, command: str = "") -> dict[str, Any]:
    """Write the actor of a run (and its input normalisers) to ``out``, a small file ``evaluate`` loads.

    The file (``torch.load(..., weights_only=True)``-safe) holds the run's configuration, the actor, the
    normalisers, the env steps trained and provenance (source checkpoint sha256, this commit and command, the
    training run's own commit and command line, seed). A
    ``<out>.manifest.json`` beside it records the file's sha256 with the same provenance. Returns the manifest.
    """
    from ddpgfd_core.demos import check_output_file, file_sha256, git_commit

    check_output_file(Path(out))
    src = Path(checkpoint)
    src = src / CHECKPOINT_NAME if src.is_dir() else src
    payload = load_checkpoint(src)
    if payload["format"] == POLICY_FORMAT:
        raise CheckpointError(f"{str(src)!r} is already an exported policy.")
    from ddpgfd_core.record import run_provenance

    agent, config = load_agent(src, payload)
    provenance = {
        "source_checkpoint": str(src), "source_sha256": file_sha256(str(src)), "commit": git_commit(),
        "command": command, "training_run": run_provenance(src.parent) if (src.parent / "config.json").exists()
        else None, "seed": config.train.seed, "env_steps": int(payload["loop"]["env_steps"]),
        "updates": int(payload["loop"]["updates"]), "task": config.env.task, "method": config.method,
        "obs": config.env.obs, "action_dims": config.env.action_dims, "label": config.label,
        "changes_from_preset": config.changes_from_preset(),
    }
    policy = {"format": POLICY_FORMAT, "version": CHECKPOINT_VERSION, "config": config.to_dict(),
              "policy": agent.policy_state(), "loop": {"env_steps": provenance["env_steps"]},
              "provenance": provenance}
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    save_checkpoint(out, policy)
    manifest = {"file": out.name, "sha256": file_sha256(str(out)), "bytes": out.stat().st_size, **provenance}
    write_json_atomic(Path(str(out) + ".manifest.json"), manifest)
    return manifest


def evaluate(checkpoint: str | Path, episodes: int = 10, seed: int = 0) -> dict[str, Any]:
    """Deterministic-policy evaluation of a checkpoint (or an exported policy file) on seeds
    ``EVAL_SEED_BASE + 100_000 * seed + i``."""
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes={episodes!r} is not allowed; use an integer >= 1.")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed={seed!r} is not allowed; use an integer >= 0.")
    payload = load_checkpoint(checkpoint)
    agent, config = load_agent(checkpoint, payload)
    env = make_env(config)
    try:
        result = evaluate_agent(agent, env, episodes, seed)
    finally:
        env.close()
    return {**result, "env_steps": int(payload["loop"]["env_steps"]), "task": config.env.task, "method": config.method}


__all__ = ["CheckpointError", "EVAL_SEED_BASE", "Trainer", "TrainingDiverged", "evaluate", "evaluate_agent", "evaluation_seeds", "export_policy", "load_agent",
           "load_checkpoint", "make_env", "resume", "save_checkpoint", "train"]
