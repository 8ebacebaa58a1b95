"""The training loop: ``Trainer`` runs a run's parts (``build.build_run``) in its folder (``runs``): collect,
store, update, evaluate, log, checkpoint. See ``ddpgfd_core.run.train`` for what a run folder guarantees (atomic
checkpoints, exact resumes, divergence checks) and the commands that start and resume runs."""

from __future__ import annotations

import dataclasses
import os
import time
import uuid
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch
from tqdm.auto import tqdm

from ddpgfd_core.algo.agent import NonFiniteUpdate
from ddpgfd_core.run.build import EVAL_SEED_BASE, RunParts, build_run, demo_reset_choices
from ddpgfd_core.run.checkpoints import (CHECKPOINT_FORMAT, CHECKPOINT_VERSION, POLICY_FORMAT, CheckpointError,
                                     load_checkpoint, read_json, require_parts, save_checkpoint)
from ddpgfd_core.presets import RunConfig
from ddpgfd_core.run.evaluation import evaluate_agent
from ddpgfd_core.run.loop_state import LoopState, StopFlag, TrainingDiverged, importance_exponent
from ddpgfd_core.envs.episode import Episode, EpisodeRecorder
from ddpgfd_core.algo.replay import DETECTION_KEYS
from ddpgfd_core.run.runs import (CHECKPOINT_NAME, CONFIG_NAME, METRICS_NAME, METRICS_TRIM_TMP, PROVENANCE_NAME,
                              append_metrics, metrics_lines, metrics_mark, metrics_mark_now, read_metrics,
                              remove_stale_temps)


class Trainer:
    """Holds the run's objects; ``run()`` is the one loop. Build with ``Trainer(config, out)``; resume with
    ``Trainer.from_checkpoint(out)``."""

    def __init__(self, config: RunConfig, out: str | Path, checkpoint: dict[str, Any] | None = None,
                 parts: RunParts | None = None, on_log: Callable[[dict[str, Any]], None] | None = None) -> None:
        """``parts``: what ``build_run(config, resuming=checkpoint is not None, ...)`` returns (built here when
        None). ``on_log(record)`` sees every line as it is appended to ``metrics.jsonl`` (live plots, tests)."""
        self.config = cfg = config
        self.out = Path(out)
        self.on_log = on_log
        self.out.mkdir(parents=True, exist_ok=True)
        remove_stale_temps(self.out / CHECKPOINT_NAME)
        (self.out / METRICS_TRIM_TMP).unlink(missing_ok=True)  # left by a kill while cutting metrics back
        if checkpoint is None:
            self._refuse_foreign_metrics()
            self.run_id: str | None = uuid.uuid4().hex
            self._metrics_mark: dict[str, Any] | None = metrics_mark(b"")
            self._saved_steps: int | None = None
        else:
            self._check_folder(checkpoint)
            self.run_id = checkpoint.get("run_id")
            self._metrics_mark = checkpoint.get("metrics")  # None: written before checkpoints recorded it
            self._saved_steps = int(checkpoint["loop"]["env_steps"])
        self._trim_pending = True
        if parts is None:
            parts = build_run(cfg, resuming=checkpoint is not None,
                              started_with=None if checkpoint is None else checkpoint.get("demo_sha256"))
        self.parts = parts
        self.env, self.eval_env, self.spec = parts.env, parts.eval_env, parts.spec
        self.agent, self.replay, self.demos, self.demo_sha256 = parts.agent, parts.replay, parts.demos, parts.demo_sha256
        # a frozen encoder's run records each frame's image and stores its features (``_stored``)
        recorded = ["image" if k == "features" else k for k in self.replay.store_keys]
        self.state = LoopState(rng=np.random.default_rng([cfg.train.seed, 3]), recorder=EpisodeRecorder(
            [*recorded, *DETECTION_KEYS], DETECTION_KEYS, dtype=None, info_default=np.zeros(3)))
        if checkpoint is not None:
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

    @classmethod
    def from_checkpoint(cls, out: str | Path, on_log: Callable[[dict[str, Any]], None] | None = None) -> Trainer:
        """The run in ``out`` (a folder or its checkpoint file), ready to continue where its checkpoint stopped."""
        payload = load_checkpoint(out)
        if payload["format"] == POLICY_FORMAT:
            raise CheckpointError(f"{str(out)!r} is an exported policy (actor only), which can be evaluated but "
                                  f"not resumed; resume from the run's checkpoint.pt.")
        require_parts(payload, out)
        try:
            config = RunConfig.from_dict(payload["config"])
        except ValueError as exc:
            raise CheckpointError(str(exc)) from None
        return cls(config, Path(out) if Path(out).is_dir() else Path(out).parent, payload, on_log=on_log)

    # --- the folder and the checkpoint belong together ----------------------------------------------------------
    def _refuse_foreign_metrics(self) -> None:
        path = self.out / METRICS_NAME
        if path.exists() and path.stat().st_size > 0:
            raise ValueError(f"{str(self.out)!r} already holds metrics.jsonl of another run, which a new run would "
                             f"overwrite; resume that run from its checkpoint, or move the file away or choose "
                             f"another folder.")

    def _check_folder(self, checkpoint: dict[str, Any]) -> None:
        """Refuse a checkpoint that is not this folder's: another run's id (``provenance.json``), another
        configuration (``config.json``), or a ``metrics.jsonl`` other than the one it was saved with."""
        ckpt = str(self.out / CHECKPOINT_NAME)
        theirs, prov = checkpoint.get("run_id"), read_json(self.out / PROVENANCE_NAME, "run provenance")
        if prov is not None and not isinstance(prov, dict):
            raise CheckpointError(f"{str(self.out / PROVENANCE_NAME)!r} is not a JSON object, so restore it to "
                                  f"resume the run.")
        mine = None if prov is None else prov.get("run_id")
        if theirs is not None and mine is not None and theirs != mine:
            raise CheckpointError(f"{ckpt!r} belongs to another run (run id {theirs[:12]}...) than the folder it is "
                                  f"in (run id {str(mine)[:12]}...), so resuming would mix two runs; put the "
                                  f"run's own checkpoint back or start a new run.")
        self._check_config_json()
        mark = checkpoint.get("metrics")
        path = self.out / METRICS_NAME
        if mark is not None:
            data = path.read_bytes()[: int(mark["bytes"])] if path.exists() else b""
            if metrics_mark(data) != {"bytes": int(mark["bytes"]), "sha256": mark["sha256"]}:
                raise CheckpointError(f"{str(path)!r} is not the one this checkpoint was saved with (its first "
                                      f"{mark['bytes']} bytes differ from what {ckpt!r} recorded), so resuming would "
                                      f"lose or mix evaluation lines; restore the run's own metrics.jsonl or start "
                                      f"a new run.")

    def _check_config_json(self) -> None:
        path = self.out / CONFIG_NAME
        if not path.exists():
            return
        stored = read_json(path, "run configuration")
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
    @contextmanager
    def _diverging(self) -> Iterator[None]:
        """Learning steps inside this block that turn non-finite (``agent.NonFiniteUpdate``) stop the run with
        ``TrainingDiverged``: when it happened and which checkpoint is kept."""
        try:
            yield
        except NonFiniteUpdate as exc:
            raise self._diverged(self._when(), str(exc)) from None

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
            seed = int(demo.seed)
            prefix = demo.actions[: int(st.rng.integers(demo_reset_choices(demo, self.config.train)))]
        else:
            seed = int(st.rng.integers(EVAL_SEED_BASE))
        obs, info = self.env.reset(seed=seed)
        for a in prefix:
            obs, _, _, _, info = self.env.step(a)
        st.ep_seed, st.ep_prefix = seed, len(prefix)
        st.ep_env_actions = [np.asarray(a, np.float32) for a in prefix]
        st.recorder.start(obs, info)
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

    def _stored(self, episode: Episode) -> Episode:
        """The episode as the replay buffer keeps it: with a frozen encoder its images replaced by the encoder's
        features (``Agent.encode_images``), otherwise unchanged."""
        if not self.spec.features:
            return episode
        obs = {k: v for k, v in episode.obs.items() if k != "image"}
        obs["features"] = self.agent.encode_images(episode.obs["image"])
        return dataclasses.replace(episode, obs=obs)

    def _freeze_encoder(self) -> None:
        """After detection pre-training, where the encoder is to be frozen: freeze it and store the demos with
        their features (the buffer was left empty for them by ``build_run``)."""
        self.agent.freeze_encoder()
        self.replay.add_demos([self._stored(e) for e in self.demos])

    def _finish_episode(self, terminated: bool, success: bool) -> None:
        st = self.state
        episode = self._stored(st.recorder.finish(terminated=terminated, success=success))
        self.replay.add_episode(episode, stamp=st.env_steps, demo_start=st.ep_prefix > 0)
        self.agent.observe(episode.obs)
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
        region of the replay buffer (or the demo episodes, where the buffer keeps features), ``detection_scenes``
        fresh scenes (first frame + ``detection_scene_steps`` uniformly random actions each) on seeds drawn from the
        run's seed (``[seed, 5]``) and ``detection_demonstrator_scenes`` whole scenes of the scripted demonstrator
        (seeds from ``[seed, 6]``), so the same run always sees the same frames."""
        cfg, d = self.config, self.replay.data
        if self.spec.features:  # the buffer holds no images: the demo episodes themselves (the same frames)
            images = [e.obs["image"] for e in self.demos]
            targets = [np.concatenate([e.obs[k] for k in DETECTION_KEYS], axis=-1) for e in self.demos]
        else:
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
        if cfg.train.detection_demonstrator_scenes:  # whole scenes the scripted demonstrator plays: labels only
            from ddpgfd_core.envs.demonstrators import make_demonstrator

            demonstrator = make_demonstrator(self.env)
            rng = np.random.default_rng([cfg.train.seed, 6])
            for _ in range(cfg.train.detection_demonstrator_scenes):
                obs, info = self.env.reset(seed=int(rng.integers(EVAL_SEED_BASE)))
                demonstrator.reset()
                while True:
                    images.append(obs["image"][None])
                    targets.append(np.concatenate([info[k] for k in DETECTION_KEYS])[None].astype(np.float32))
                    obs, _, terminated, truncated, info = self.env.step(demonstrator.act(obs))
                    if terminated or truncated:
                        break
        self.state.ep_seed = None  # the training env was used: the next step starts a new episode
        return np.concatenate(images), np.concatenate(targets).astype(np.float32)

    def _pretrain_detection(self, flag: StopFlag, segment_start: float) -> None:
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
        return metrics_mark_now(self.out)

    def _log(self, record: dict[str, Any]) -> None:
        """Append ``record`` to ``metrics.jsonl``, then show it to ``on_log``."""
        append_metrics(self.out, record)
        if self.on_log is not None:
            self.on_log(record)

    def _trim_metrics(self) -> None:
        """Before the first segment, cut ``metrics.jsonl`` back to what it held at the checkpoint: the lines a
        killed run wrote after it (a torn last line too), which this run writes again identically."""
        path = self.out / METRICS_NAME
        if self._trim_pending and path.exists():
            mark = self._metrics_mark
            if mark is None:  # a checkpoint from before the marks: keep lines up to its env steps
                st = self.state
                pretrain_done = st.pretrain_updates >= self.config.train.pretrain_steps
                keep = [line for line, r in metrics_lines(path) if r is not None
                        and r.get("env_steps", 0) <= st.env_steps and (pretrain_done or r.get("kind") != "pretrain")]
                tmp = path.with_name(METRICS_TRIM_TMP)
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
            **self.replay.agent_region_stats(),  # what the buffer holds: demo-state starts, how far back it reaches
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
        with StopFlag() as flag, tqdm(total=t.steps, initial=st.env_steps, disable=not t.progress,
                                       dynamic_ncols=True, desc=f"{cfg.method}/{cfg.env.task}") as bar:
            # --- the pixel actor's detection head on simulator-labelled frames, before anything else ---
            if self._detection_pretraining_due():
                self._pretrain_detection(flag, segment_start)
            if self.spec.features and not agent.encoder_frozen and not self._detection_pretraining_due():
                self._freeze_encoder()
            # --- pre-training on demos (DDPGfD), in chunks so Ctrl-C can stop it ---
            while st.pretrain_updates < t.pretrain_steps and not flag.stop:
                n = min(100, t.pretrain_steps - st.pretrain_updates)
                with self._diverging():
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
                st.recorder.step(action, obs, reward, info)
                self.obs = obs
                if terminated or truncated:
                    # the share of episodes since the last metrics line that ended with an object off the table
                    # (the case ``lost_terminal`` decides; a variant that never meets it cannot differ from ours)
                    st.accumulate({"episodes_lost": float(bool(info.get("object_lost", False)))})
                    self._finish_episode(bool(terminated), bool(info["is_success"]))

                st.update_credit += t.updates_per_step
                can_learn = len(replay) >= t.batch_size and (replay.demo_transitions > 0
                                                              or st.env_steps >= t.learning_starts)
                while st.update_credit >= 1.0:
                    st.update_credit -= 1.0
                    if can_learn:
                        beta = importance_exponent(cfg.replay.beta0, cfg.replay.beta_end, st.env_steps, beta_steps)
                        with self._diverging():
                            st.accumulate(agent.learn_step(replay, t.batch_size, beta))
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
        """Add this segment's wall clock to the run's and write the checkpoint."""
        self.state.wall_s += time.perf_counter() - segment_start
        return self.checkpoint()


__all__ = ["Trainer"]
