"""What the training loop carries between env steps (``LoopState``, checkpointed with the run), how a signal
stops it (``StopFlag``), and the schedules it follows (``importance_exponent``)."""

from __future__ import annotations

import math
import signal
import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from ddpgfd_core.envs.episode import EpisodeRecorder


def importance_exponent(beta0: float, beta_end: float, env_steps: int, beta_steps: int) -> float:
    """beta of the importance weights after ``env_steps``: linear from ``beta0`` to ``beta_end`` over ``beta_steps``."""
    return beta0 + (beta_end - beta0) * min(1.0, env_steps / beta_steps)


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
    # episode in progress: reset seed, demo-prefix + agent actions applied since reset, and its recorder (the rows
    # kept so far; the trainer gives it the keys the buffer stores)
    ep_seed: int | None = None
    ep_prefix: int = 0
    ep_env_actions: list[np.ndarray] = field(default_factory=list)
    recorder: EpisodeRecorder = field(default_factory=lambda: EpisodeRecorder(()))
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
            "ep_obs": {k: stack(v) for k, v in self.recorder.rows.items()},
            "ep_actions": stack(self.recorder.actions),
            "ep_rewards": [float(r) for r in self.recorder.rewards],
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
        self.recorder.resume({k: unstack(v) for k, v in s["ep_obs"].items()}, unstack(s["ep_actions"]),
                             list(s["ep_rewards"]))
        self.sums, self.counts = dict(s["sums"]), dict(s["counts"])


class StopFlag:
    """SIGINT (Ctrl-C), SIGTERM and SIGHUP (the terminal closed) set a flag that the loop checks between steps (it
    then checkpoints and stops); a second signal interrupts at once. ``signal`` names the first one. A signal the
    process ignores when the flag is raised (SIGHUP under ``nohup``) stays ignored."""

    SIGNALS = tuple(s for s in (signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", None)) if s is not None)

    def __init__(self) -> None:
        self.stop = False
        self.signal: str | None = None
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> StopFlag:
        if threading.current_thread() is threading.main_thread():
            for signum in self.SIGNALS:
                if signal.getsignal(signum) is signal.SIG_IGN:  # ignored on purpose (``nohup``): left ignored
                    continue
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


_StopFlag = StopFlag

__all__ = ["LoopState", "StopFlag", "TrainingDiverged", "importance_exponent"]
