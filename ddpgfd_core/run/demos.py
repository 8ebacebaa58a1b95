"""Demonstration files: collect scripted demos, save them compactly, load them with checks, regenerate images.

A demo file is a compressed ``.npz`` holding, for every attempted episode, its seed, actions, low-dimensional
observations, rewards and success flag, plus a JSON header (schema version, env configuration, how it was made)
and a sha256 of its own contents. Images are not stored: the simulator is deterministic, so
:func:`episode_images` regenerates them by replaying an episode's seed and actions (and checks that the replay
matches the stored states; :func:`replay_episode` gives the replay itself, which a pixel run stores in place of
an episode that drifts on the machine at hand). Beside each file, ``<file>.manifest.json`` records the file's sha256, the command,
commit and seed that made it.

Layout inside the ``.npz`` (E episodes, lengths T_e, N = sum T_e)::

    header        JSON string (schema_version, env_kwargs, episode seeds, created_by, ...)
    content_sha256  sha256 of all arrays below, in name order
    lengths       (E,) int64      success (E,) bool      seeds (E,) int64
    actions       (N, A) float32  rewards (N,) float32
    obs/<key>     (N + E, d) float32 for observation, achieved_goal, desired_goal, state,
                  object_pos, gripper_pos, target_pos (T_e + 1 rows per episode)
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import gymnasium as gym
import numpy as np

from ddpgfd_core.envs.episode import (INFO_KEYS, OBS_KEYS, Episode, EpisodeRecorder,  # noqa: F401  (re-exported)
                                 FunctionPolicy, record_episode)
from ddpgfd_core.run.runs import CODE_PATHS, check_output_file, file_sha256, git_commit  # noqa: F401  (re-exported)

SCHEMA_VERSION = 1


class DemoFileError(ValueError):
    """A demo file that is missing, corrupt, of another schema version, or fails its checksum."""


DemoEpisode = Episode
"""A demonstration is an ``ddpgfd_core.envs.episode.Episode`` (the one episode type); this name stays for readers of
the demo files' API. ``seed`` is set (the episode's reset seed) and ``extras`` is never stored."""


@dataclass
class DemoSet:
    """Episodes of one task and action space, with the env configuration that replays them."""

    env_kwargs: dict[str, Any]
    episodes: list[DemoEpisode]
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def success_rate(self) -> float:
        return float(np.mean([e.success for e in self.episodes])) if self.episodes else 0.0

    def successful(self) -> "DemoSet":
        """The same set with the failed episodes dropped."""
        return DemoSet(self.env_kwargs, [e for e in self.episodes if e.success], dict(self.meta))

    def __len__(self) -> int:
        return len(self.episodes)


# ---------------------------------------------------------------------------------------------- collecting
def episode_seeds(seed: int, n: int) -> list[int]:
    """``n`` distinct episode seeds derived from one seed (stable across NumPy versions)."""
    return [int(s) for s in np.random.SeedSequence(seed).generate_state(n, dtype=np.uint32)]


def make_env(env_kwargs: dict[str, Any], **overrides: Any) -> gym.Env:
    """The env a demo set was recorded in (``env_kwargs`` holds ``task`` plus the env's keywords)."""
    from ddpgfd_core.envs import KUKA_ENV_IDS

    kwargs = {**env_kwargs, **overrides}
    task = kwargs.pop("task")
    if task not in KUKA_ENV_IDS:
        raise ValueError(f"Unknown task {task!r}; choose one of {sorted(KUKA_ENV_IDS)}.")
    try:
        return gym.make(KUKA_ENV_IDS[task], **kwargs)
    except TypeError as exc:
        raise ValueError(f"env keywords {kwargs!r} are not allowed for the {task} task ({exc}).") from None


MAX_DEMO_EPISODES = 100_000
"""The most episodes one demo file holds (``collect_demos``): about 50 steps each, a file of that size is some GB in
memory while it is recorded."""


def collect_demos(
    task: str, action_dims: int, episodes: int, seed: int, progress: bool = False,
    should_stop: Callable[[], bool] | None = None, recorded: DemoSet | None = None,
    after_episode: Callable[[DemoSet], None] | None = None, **env_kwargs: Any
) -> DemoSet:
    """Run the task's scripted demonstrator for ``episodes`` episodes (all kept, each with its success flag).

    ``should_stop()``, asked after each episode, ends the recording early with the episodes so far (a stop signal:
    the ``demos`` command then writes them as a valid file). ``after_episode(demos_so_far)`` is called after each
    episode (the command writes the file now and then, so that even SIGKILL loses only the last minute).
    ``recorded``, a partial recording of the same task, seed and env, is continued: its episodes are the first of
    ``episode_seeds(seed, episodes)``, and each episode depends only on its seed, so the result equals one
    uninterrupted recording."""
    from ddpgfd_core.envs.demonstrators import make_demonstrator

    for name, value, low in (("episodes", episodes, 1), ("seed", seed, 0)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise ValueError(f"{name}={value!r} is not allowed; use an integer >= {low}.")
    if episodes > MAX_DEMO_EPISODES:
        raise ValueError(f"episodes={episodes!r} is not allowed; one demo file holds at most {MAX_DEMO_EPISODES:,} "
                         f"episodes, so record several files with other seeds.")
    config = {"task": task, "action_dims": int(action_dims), **env_kwargs}
    seeds = episode_seeds(seed, episodes)
    out = list(recorded.episodes) if recorded is not None else []
    if recorded is not None:
        check_continues(recorded, config, seed, seeds)
    env = make_env(config)
    demonstrator = make_demonstrator(env)
    for i in range(len(out), episodes):
        out.append(record_episode(env, demonstrator, seeds[i]))
        if progress:
            print(f"\repisode {i + 1}/{episodes}, success so far {np.mean([e.success for e in out]):.3f}", end="", file=sys.stderr)
        stop = should_stop is not None and should_stop()
        if after_episode is not None and i + 1 < episodes and not stop:
            after_episode(_demo_set(config, out, seed, episodes))
        if stop:
            break
    if progress:
        print(file=sys.stderr)
    env.close()
    return _demo_set(config, out, seed, episodes)


def _demo_set(config: dict[str, Any], episodes: list[DemoEpisode], seed: int, requested: int) -> DemoSet:
    meta = {"seed": int(seed), "episodes": len(episodes)}
    if len(episodes) < requested:
        meta["requested_episodes"] = int(requested)  # a partial recording: the first len(episodes) of the seeds
    return DemoSet(env_kwargs=config, episodes=list(episodes), meta=meta)


def check_continues(recorded: DemoSet, config: dict[str, Any], seed: int, seeds: Sequence[int]) -> None:
    """Raise ``ValueError`` (one sentence) unless ``recorded`` is the start of the recording that ``config``,
    ``seed`` and ``seeds`` describe."""
    if recorded.env_kwargs != config:
        raise ValueError(f"the file to resume was recorded with {recorded.env_kwargs!r}, not {config!r}; "
                         f"resume with the same task, action dims and split.")
    if recorded.meta.get("seed") != seed:
        raise ValueError(f"the file to resume was recorded with seed {recorded.meta.get('seed')!r}, not {seed}; "
                         f"resume with the same seed.")
    if len(recorded) > len(seeds):
        raise ValueError(f"the file to resume already holds {len(recorded)} episodes, more than the {len(seeds)} "
                         f"asked for.")
    if [e.seed for e in recorded.episodes] != list(seeds[:len(recorded)]):
        raise ValueError("the file to resume holds episodes whose seeds are not the first of this seed's sequence; "
                         "record it again.")


class SaveSchedule:
    """When a long recording writes its episodes so far: every ``seconds`` seconds, but never more often than ten
    times the last write took (so writing costs at most about a tenth of the time, however large the file gets)."""

    def __init__(self, seconds: float, clock: Callable[[], float] = time.monotonic) -> None:
        if not seconds >= 0:
            raise ValueError(f"seconds={seconds!r} is not allowed; use a number >= 0.")
        self.seconds, self.clock = float(seconds), clock
        self.last, self.took = clock(), 0.0

    def due(self) -> bool:
        return self.clock() - self.last >= max(self.seconds, 10.0 * self.took)

    def wrote(self, started: float) -> None:
        """Record a write that began at ``started`` (a ``clock()`` value) and has just ended."""
        self.last = self.clock()
        self.took = self.last - started


# ---------------------------------------------------------------------------------------------- file format
def _arrays(demos: DemoSet) -> dict[str, np.ndarray]:
    eps = demos.episodes
    arrays = {
        "lengths": np.asarray([len(e) for e in eps], dtype=np.int64),
        "success": np.asarray([e.success for e in eps], dtype=bool),
        "seeds": np.asarray([e.seed for e in eps], dtype=np.int64),
        "actions": np.concatenate([e.actions for e in eps]).astype(np.float32),
        "rewards": np.concatenate([e.rewards for e in eps]).astype(np.float32),
    }
    for k in OBS_KEYS:
        arrays[f"obs/{k}"] = np.concatenate([e.obs[k] for e in eps]).astype(np.float32)
    return arrays


def content_sha256(arrays: dict[str, np.ndarray]) -> str:
    """sha256 over every array's name, dtype, shape and bytes, in name order."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _write_atomic(*files: tuple[str, bytes]) -> None:
    """Write each ``(path, data)`` to ``<path>.tmp`` with fsync, then ``os.replace`` them one right after another, so
    that a kill leaves either the old pair or the new one except in the microseconds between two renames (the demo
    file and its manifest: everything the manifest needs is computed before anything is renamed). A failed write
    removes the temporary files."""
    tmps = [(f"{path}.tmp", path) for path, _ in files]
    try:
        for (tmp, _), (_, data) in zip(tmps, files):
            with open(tmp, "wb") as f:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())
        for tmp, path in tmps:
            os.replace(tmp, path)
    except BaseException:
        for tmp, _ in tmps:
            if os.path.exists(tmp):
                os.unlink(tmp)
        raise


def save_demos(demos: DemoSet, path: str, command: str | None = None) -> dict[str, Any]:
    """Write ``demos`` to ``path`` (.npz) and its manifest beside it; returns the manifest."""
    check_output_file(path)
    if not demos.episodes:
        raise ValueError("a demo set needs at least one episode to be saved.")
    arrays = _arrays(demos)
    header = {
        "schema_version": SCHEMA_VERSION,
        "env_kwargs": demos.env_kwargs,
        "meta": demos.meta,
        "n_episodes": len(demos),
        "success_rate": demos.success_rate,
    }
    buf = io.BytesIO()
    np.savez_compressed(
        buf, header=np.asarray(json.dumps(header, sort_keys=True)), content_sha256=np.asarray(content_sha256(arrays)), **arrays
    )
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    data = buf.getvalue()
    manifest = {
        "file": os.path.basename(path),
        "sha256": hashlib.sha256(data).hexdigest(),
        "schema_version": SCHEMA_VERSION,
        "command": command or " ".join(sys.argv),
        "commit": git_commit(),
        "seed": demos.meta.get("seed"),
        "episodes": len(demos),
        "successful_episodes": int(sum(e.success for e in demos.episodes)),
        "success_rate": demos.success_rate,
        "env_kwargs": demos.env_kwargs,
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    text = json.dumps(manifest, indent=2, sort_keys=True) + "\n"
    _write_atomic((path, data), (f"{path}.manifest.json", text.encode()))
    return manifest


def _check_demo_arrays(path: str, header: dict[str, Any], data: dict[str, np.ndarray]) -> None:
    """Raise ``DemoFileError`` (one sentence naming ``path``) unless the arrays of a demo file fit together: every
    array present, episode lengths that add up to the action, reward and observation rows, actions as wide as the
    file's ``action_dims``, and every number finite."""
    def bad(what: str) -> DemoFileError:
        return DemoFileError(f"Demo file {path!r} {what}; it was not written by ddpgfd_core.run.demos or was damaged.")

    if not isinstance(header.get("env_kwargs"), dict):
        raise bad("has no env_kwargs in its header")
    needed = ["lengths", "seeds", "success", "actions", "rewards", *(f"obs/{k}" for k in OBS_KEYS)]
    missing = [k for k in needed if k not in data]
    if missing:
        raise bad(f"lacks the array(s) {', '.join(missing)}")
    lengths = data["lengths"]
    if lengths.ndim != 1 or lengths.dtype.kind not in "iu" or (lengths < 1).any():
        raise bad("has episode lengths that are not positive integers")
    n, steps = len(lengths), int(lengths.sum())
    for k in ("seeds", "success"):
        if len(data[k]) != n:
            raise bad(f"has {len(data[k])} {k} for {n} episodes")
    for k in ("actions", "rewards"):
        if len(data[k]) != steps:
            raise bad(f"has {len(data[k])} rows of {k} where its episode lengths add up to {steps}")
    for k in OBS_KEYS:
        if len(data[f"obs/{k}"]) != steps + n:
            raise bad(f"has {len(data[f'obs/{k}'])} rows of obs/{k} where its {n} episodes need {steps + n}")
    dims = header["env_kwargs"].get("action_dims")
    if data["actions"].ndim != 2 or (dims is not None and data["actions"].shape[1] != dims):
        raise bad(f"has actions of shape {data['actions'].shape} for action_dims={dims}")
    for k, v in data.items():
        if v.dtype.kind == "f" and not np.isfinite(v).all():
            raise bad(f"holds a non-finite number in {k}")


def load_demos(path: str, successful_only: bool = False, check_manifest: bool = True) -> DemoSet:
    """Read a demo file, checking its schema version, its content checksum and, if present and ``check_manifest``,
    its manifest. A recording killed between writing the file and its manifest leaves the previous save's manifest
    beside a newer, complete file: ``demos --resume`` reads it with ``check_manifest=False`` (the file's own content
    checksum is still checked) and writes both again."""
    if not os.path.isfile(path):
        raise DemoFileError(f"Demo file {path!r} does not exist.")
    manifest_path = f"{path}.manifest.json"
    if check_manifest and os.path.isfile(manifest_path):
        try:
            with open(manifest_path) as f:
                manifest = json.load(f)
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise DemoFileError(f"Demo manifest {manifest_path!r} is not readable JSON ({exc}); restore it or delete "
                                f"it.") from None
        if not isinstance(manifest, dict):
            raise DemoFileError(f"Demo manifest {manifest_path!r} is not a JSON object; restore it or delete it.")
        expected = manifest.get("sha256")
        if expected and file_sha256(path) != expected:
            raise DemoFileError(f"Demo file {path!r} does not match the sha256 in its manifest; it is corrupt or was changed.")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
        header = json.loads(str(data.pop("header")))
        stored_sha = str(data.pop("content_sha256"))
    except Exception as exc:  # noqa: BLE001 - zlib.error, zipfile, numpy and json all raise their own kinds
        raise DemoFileError(f"Demo file {path!r} is not a readable demo file ({type(exc).__name__}).") from None
    if not isinstance(header, dict):
        raise DemoFileError(f"Demo file {path!r} has no readable header; it is not a demo file of this library.")
    if header.get("schema_version") != SCHEMA_VERSION:
        raise DemoFileError(
            f"Demo file {path!r} has schema version {header.get('schema_version')!r}; this library reads version {SCHEMA_VERSION}."
        )
    if content_sha256(data) != stored_sha:
        raise DemoFileError(f"Demo file {path!r} fails its content checksum; it is corrupt.")
    _check_demo_arrays(path, header, data)
    lengths = data["lengths"]
    episodes = []
    a0 = o0 = 0
    for i, t in enumerate(lengths):
        t = int(t)
        episodes.append(
            DemoEpisode(
                seed=int(data["seeds"][i]),
                actions=data["actions"][a0 : a0 + t],
                obs={k: data[f"obs/{k}"][o0 : o0 + t + 1] for k in OBS_KEYS},
                rewards=data["rewards"][a0 : a0 + t],
                success=bool(data["success"][i]),
            )
        )
        a0, o0 = a0 + t, o0 + t + 1
    demos = DemoSet(env_kwargs=header["env_kwargs"], episodes=episodes, meta=header.get("meta", {}))
    return demos.successful() if successful_only else demos


# ---------------------------------------------------------------------------------------------- images
REPLAY_ATOL = 1e-4
"""The largest |replayed - stored| state entry at which a demo replay counts as exact (``replay_drift``)."""


def replay_episode(demos: DemoSet, index: int, image_size: int | None = None) -> DemoEpisode:
    """Episode ``index`` replayed on this machine from its seed and stored actions: the replay's own observations
    (with ``image`` (T + 1, H, W, 3) uint8 when ``image_size`` is given), env rewards (Eq. 8) and success, so that
    states, images and rewards belong to the same simulated trajectory. It ends where the replay ends (a replay
    whose object leaves the table is terminated early)."""
    ep = demos.episodes[index]
    pixels = image_size is not None
    env = make_env(demos.env_kwargs, **({"obs_mode": "pixels", "image_size": image_size} if pixels
                                        else {"obs_mode": "state"}))
    keys = [*OBS_KEYS, "image"] if pixels else list(OBS_KEYS)
    try:
        obs, info = env.reset(seed=ep.seed)
        recorder = EpisodeRecorder(keys, INFO_KEYS, dtype=None, info_dtype=np.float32)
        recorder.start(obs, info)
        terminated = False
        for a in ep.actions:
            obs, reward, terminated, truncated, info = env.step(a)
            recorder.step(a, obs, reward, info)
            if terminated or truncated:
                break
    finally:
        env.close()
    replayed = recorder.finish(terminated=terminated, success=bool(info["is_success"]), seed=ep.seed)
    replayed.obs = {k: (v if k == "image" else v.astype(np.float32)) for k, v in replayed.obs.items()}
    return replayed


def replay_drift(demo: DemoEpisode, replayed: DemoEpisode) -> float:
    """The largest |replayed - stored| state entry over the steps both have (inf when their lengths differ)."""
    if len(demo) != len(replayed):
        return float("inf")
    return float(np.max(np.abs(replayed.obs["state"] - demo.obs["state"])))


def replayed_with_images(demos: DemoSet, index: int, image_size: int,
                         atol: float = REPLAY_ATOL) -> tuple[DemoEpisode, np.ndarray, float]:
    """(episode, images, drift) for a pixel run's use of episode ``index``: the stored episode with the images of its
    replay where the replay stays within ``atol`` of the stored states, else the replay itself (states, images and
    rewards of one simulated trajectory; contact-rich steps can take another path on another CPU's floating point).
    ``drift`` is ``replay_drift``'s, so ``drift > atol`` says which was taken."""
    replayed = replay_episode(demos, index, image_size)
    stored = demos.episodes[index]
    drift = replay_drift(stored, replayed)
    return (replayed if drift > atol else stored), replayed.obs["image"], drift


def episode_images(demos: DemoSet, index: int, image_size: int = 64, atol: float = REPLAY_ATOL) -> np.ndarray:
    """Images (T + 1, H, W, 3) uint8 of episode ``index``, regenerated by replaying its seed and actions.

    Raises ``DemoFileError`` if the replay drifts from the stored states by more than ``atol``: the file was
    recorded with another simulator or env version, or on a CPU whose floating point takes contact-rich episodes
    elsewhere (on this workplace's CPUs 7 to 56 of each shipped file's 110 episodes drift:
    ``benchmarks/demo_replay.py``, ``data/results/demo_replay.json``). A training run takes such an episode's replay
    whole instead (``replayed_with_images``).
    """
    replayed = replay_episode(demos, index, image_size)
    drift = replay_drift(demos.episodes[index], replayed)
    if drift > atol:
        raise DemoFileError(
            f"Replaying episode {index} drifts {drift:.2e} from the stored states; it was recorded with another simulator or env version."
        )
    return replayed.obs["image"]
