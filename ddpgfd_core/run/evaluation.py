"""Evaluating policies: one deterministic episode (``run_episode``), a checkpoint on the evaluation seeds
(``evaluate``), a finished run's final test (``final_test``, cached in its folder), loading a trained agent
(``load_agent``) and exporting its actor as a small policy file (``export_policy``)."""

from __future__ import annotations

import json
from contextlib import nullcontext
from pathlib import Path
from typing import Any, Callable, Sequence

import gymnasium as gym
import numpy as np

from ddpgfd_core.algo.agent import Agent, AgentSpec
from ddpgfd_core.run.build import evaluation_seeds, make_env
from ddpgfd_core.run.checkpoints import (CHECKPOINT_VERSION, POLICY_FORMAT, CheckpointError, load_checkpoint,
                                     require_parts, save_checkpoint)
from ddpgfd_core.presets import RunConfig
from ddpgfd_core.run.record import write_json
from ddpgfd_core.run.runs import (ARCHIVE_MANIFEST, CHECKPOINT_NAME, CONFIG_NAME, FINAL_TEST_EPISODES, FINAL_TEST_NAME,
                              FINAL_TEST_SEED_OFFSET, RunFolderBusy, check_output_file, file_sha256, git_commit,
                              provenance_run_id, run_provenance, write_json_atomic)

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


def evaluate_agent(agent: Agent, env: gym.Env, episodes: int, seed: int) -> dict[str, Any]:
    """Success rate and returns over the ``episodes`` seeds of ``evaluation_seeds(seed, episodes)``, with each
    episode's outcome (``successes``: 1 or 0, in seed order), so that two policies tested on the same seeds can be
    compared episode by episode (McNemar's test, ``book.mcnemar_exact_p``)."""
    seeds = evaluation_seeds(seed, episodes)
    results = [run_episode(agent, env, s) for s in seeds]
    returns = np.array([r for _, r in results])
    return {
        "success_rate": float(np.mean([s for s, _ in results])),
        "episodes": episodes,
        "return_mean": float(returns.mean()),
        "return_std": float(returns.std()),
        "seeds": [seeds[0], seeds[-1]],
        "successes": [int(s) for s, _ in results],
    }


def load_agent(checkpoint: str | Path, payload: dict[str, Any] | None = None) -> tuple[Agent, RunConfig]:
    """The trained agent and its configuration from a checkpoint file or run directory."""
    payload = load_checkpoint(checkpoint) if payload is None else payload
    require_parts(payload, checkpoint)
    try:
        config = RunConfig.from_dict(payload["config"])
    except ValueError as exc:
        raise CheckpointError(str(exc)) from None
    env = make_env(config)
    agent = Agent(config.agent, AgentSpec.for_run(env, config), config.train.seed)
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
    check_output_file(Path(out))
    src = Path(checkpoint)
    src = src / CHECKPOINT_NAME if src.is_dir() else src
    target = Path(out).resolve()
    if target == src.resolve() or any((target.parent / name).exists() for name in (CONFIG_NAME, CHECKPOINT_NAME)):
        raise CheckpointError(f"{str(out)!r} is inside a run folder (or is the checkpoint itself), and writing there "
                              f"would replace what resumes the run; export to a path outside it, e.g. "
                              f"data/checkpoints/{src.parent.name or 'policy'}.pt.")
    from ddpgfd_core.run.runs import run_lock

    with run_lock(src.parent) if (src.parent / CONFIG_NAME).exists() else nullcontext(True) as mine:
        if not mine:
            raise RunFolderBusy(f"another process is writing to the run folder {str(src.parent)!r}, so its checkpoint "
                                f"may change under the export; wait for it to finish.")
        payload = load_checkpoint(src)
    if payload["format"] == POLICY_FORMAT:
        raise CheckpointError(f"{str(src)!r} is already an exported policy.")

    agent, config = load_agent(src, payload)
    provenance = {
        "source_checkpoint": str(src), "source_sha256": file_sha256(str(src)), "commit": git_commit(),
        "command": command, "training_run": run_provenance(src.parent) if (src.parent / CONFIG_NAME).exists()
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
    """Deterministic-policy evaluation of a checkpoint (or an exported policy file) on the seeds
    ``evaluation_seeds(seed, episodes)``."""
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


def check_checkpoint_belongs(folder: Path, payload: dict[str, Any]) -> None:
    """Raise ``CheckpointError`` when the checkpoint ``payload`` found in the run ``folder`` is another run's: its run
    id is not the one in the folder's ``provenance.json``, or its configuration is not the folder's
    ``config.json`` (a checkpoint copied in from elsewhere would otherwise be tested and counted as this run)."""
    from ddpgfd_core.run.runs import read_config

    where = str(folder / CHECKPOINT_NAME)
    mine, theirs = provenance_run_id(folder), payload.get("run_id")
    if mine is not None and theirs is not None and mine != theirs:
        raise CheckpointError(f"{where!r} belongs to another run (run id {str(theirs)[:12]}...) than the folder it "
                              f"is in ({str(mine)[:12]}...), so its test would be counted as this run's; put the "
                              f"run's own checkpoint back.")
    if (folder / CONFIG_NAME).is_file() and "config" in payload:
        stored = read_config(folder)
        if RunConfig.from_dict(stored) != RunConfig.from_dict(payload["config"]):
            task = payload["config"].get("env", {}).get("task")
            raise CheckpointError(f"{where!r} was saved with another configuration (task {task!r}) than the folder's "
                                  f"config.json, so its test would be counted as this run's; put the run's own "
                                  f"checkpoint back.")


def final_test(folder: str | Path, seed: int, episodes: int = FINAL_TEST_EPISODES) -> dict[str, Any] | None:
    """The run's last checkpoint on ``episodes`` fresh episodes (evaluation seed ``FINAL_TEST_SEED_OFFSET + seed``),
    as ``evaluate`` returns it plus ``checkpoint_sha256``, ``sim_version`` and the checkpoint's ``run_id``; None without a checkpoint (an
    archived run, ``runs.archive_runs``, has none: its cache is returned when ``episodes`` and the physics match).

    Cached in ``<folder>/final_test.json`` and redone only when the checkpoint, ``episodes`` or the physics
    (``envs.sim.SIM_VERSION``) changed, or when the cache lacks the per-episode ``successes`` (caches written
    before they were kept) and the checkpoint is still there: the same test again, now with its outcomes."""
    from ddpgfd_core.envs.sim import SIM_VERSION  # here: PointReach runs never import the simulator

    folder = Path(folder)
    path, cache = folder / CHECKPOINT_NAME, folder / FINAL_TEST_NAME
    cached: dict[str, Any] = {}
    if cache.is_file():
        try:
            cached = json.loads(cache.read_text())
        except json.JSONDecodeError:
            cached = {}
    if not path.is_file():
        archived = (folder / ARCHIVE_MANIFEST).is_file()
        return cached if archived and (cached.get("episodes"), cached.get("sim_version")) == (
            episodes, SIM_VERSION) else None
    sha = file_sha256(path)
    of_this_run = cached.get("run_id") is None or cached["run_id"] == provenance_run_id(folder)  # not copied in
    if (cached.get("checkpoint_sha256"), cached.get("episodes"), cached.get("sim_version")) == (
            sha, episodes, SIM_VERSION) and "successes" in cached and of_this_run:
        return cached
    from ddpgfd_core.run.runs import writing_run

    with writing_run(folder, "writing its final test"):
        payload = load_checkpoint(path)
        check_checkpoint_belongs(folder, payload)
        result = evaluate(path, episodes=episodes, seed=FINAL_TEST_SEED_OFFSET + seed)
        result.update(checkpoint_sha256=sha, sim_version=SIM_VERSION, seed_offset=FINAL_TEST_SEED_OFFSET,
                      run_id=payload.get("run_id"))
        write_json(cache, result)
    return result


def complete_test_outcomes(root: str | Path) -> list[tuple[Path, float, float]]:
    """Run again, on the same seeds, the final test of every run folder below ``root`` whose ``final_test.json``
    lacks the per-episode ``successes`` (written by code from before they were kept) while its checkpoint is still
    there (``final_test`` does it), so that the archive gets them. Returns (folder, the success rate recorded
    before, the rate now) for each folder tested again: the two differ only if the acting code changed in between.
    Locked (running) folders are left alone."""
    from ddpgfd_core.run.runs import is_locked, read_config

    done = []
    for cache in sorted(Path(root).rglob(FINAL_TEST_NAME)):
        folder = cache.parent
        if not (folder / CHECKPOINT_NAME).is_file() or is_locked(folder):
            continue
        try:
            cached = json.loads(cache.read_text())
        except json.JSONDecodeError:
            continue
        if "successes" in cached:
            continue
        now = final_test(folder, int(read_config(folder)["train"]["seed"]), int(cached["episodes"]))
        done.append((folder, float(cached["success_rate"]), float(now["success_rate"])))
    return done


def add_test_outcomes(folder: str | Path, policy: str | Path, command: str = "") -> dict[str, Any]:
    """Give an archived run's final test its per-episode ``successes`` from the exported ``policy`` of the same
    checkpoint, for a run whose checkpoint is gone and whose ``final_test.json`` was written before outcomes were
    kept. The policy's manifest must name the checkpoint the test was run on (its ``source_sha256`` is the cache's
    ``checkpoint_sha256``); the policy is tested again on the same seeds, and the outcomes are written only if the
    success rate comes out exactly as cached (else ``ValueError``: the physics or the acting code changed since).
    The cache records where its outcomes came from (``successes_from``) and the archive manifest the new sha256.
    Returns the updated cache; one that already has outcomes is returned unchanged."""
    from ddpgfd_core.envs.sim import SIM_VERSION

    folder, policy = Path(folder), Path(policy)
    cache_path = folder / FINAL_TEST_NAME
    if not cache_path.is_file():
        raise ValueError(f"{str(folder)!r} has no {FINAL_TEST_NAME}: it is not a final-tested run.")
    cached = json.loads(cache_path.read_text())
    if "successes" in cached:
        return cached
    manifest_path = Path(str(policy) + ".manifest.json")
    manifest = json.loads(manifest_path.read_text()) if manifest_path.is_file() else {}
    if manifest.get("source_sha256") != cached.get("checkpoint_sha256"):
        raise ValueError(f"{str(policy)!r} was not exported from the checkpoint {str(folder)!r} was tested on "
                         f"(sha256 {str(manifest.get('source_sha256'))[:12]} against "
                         f"{str(cached.get('checkpoint_sha256'))[:12]}).")
    if cached.get("sim_version") != SIM_VERSION:
        raise ValueError(f"{str(folder)!r} was tested under physics version {cached.get('sim_version')}, this code "
                         f"runs {SIM_VERSION}: the episodes would not be the same.")
    seed = int(cached["seeds"][0] - evaluation_seeds(0, 1)[0]) // 100_000
    result = evaluate(policy, episodes=int(cached["episodes"]), seed=seed)
    if result["seeds"] != cached["seeds"] or result["success_rate"] != cached["success_rate"]:
        raise ValueError(f"{str(policy)!r} scores {result['success_rate']} on seeds {result['seeds']} where "
                         f"{str(folder)!r} recorded {cached['success_rate']} on {cached['seeds']}: the physics or "
                         f"the acting code changed, so its outcomes are not that test's.")
    cached.update(successes=result["successes"], successes_from={
        "policy": policy.name, "policy_sha256": file_sha256(policy), "commit": git_commit(), "command": command,
        "return_mean": result["return_mean"]})
    write_json_atomic(cache_path, cached)
    archive = folder / ARCHIVE_MANIFEST
    if archive.is_file():
        record = json.loads(archive.read_text())
        record.setdefault("sha256", {})[FINAL_TEST_NAME] = file_sha256(cache_path)
        write_json_atomic(archive, record)
    return cached


__all__ = ["FINAL_TEST_EPISODES", "FINAL_TEST_SEED_OFFSET", "add_test_outcomes", "complete_test_outcomes", "evaluate", "evaluate_agent",
           "export_policy", "final_test", "load_agent", "run_episode"]
