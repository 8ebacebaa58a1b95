"""What a sweep runs: a ``Grid`` (tasks x methods x obs x action dims x seeds, with one step budget and the config
overrides every run shares) expands into one ``RunSpec`` per run, each with its folder ``<task>_<method>_<obs>_<A>d_s<seed>``
(``run_name``); ``parse_seeds`` reads the command line's seeds (``0 1 2``, ``0-4``). ``sweep`` runs them."""

from __future__ import annotations

import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ddpgfd_core.config import OBS_MODES
from ddpgfd_core.envs import KUKA_ENV_IDS, TOY_ENV_IDS
from ddpgfd_core.presets import ABLATIONS, METHODS, make_config, split_label
from ddpgfd_core.run.runs import FINAL_TEST_EPISODES

MAX_SEEDS = 10_000
"""Most seeds one range of ``parse_seeds`` may span."""


def parse_seeds(tokens: Iterable[str | int]) -> list[int]:
    """``["0-4"]`` -> ``[0, 1, 2, 3, 4]``, ``["0", "2", "5-6"]`` -> ``[0, 2, 5, 6]``: single seeds and inclusive
    ranges ``N-M`` (0 <= N <= M), duplicates dropped, in the order given."""
    seeds: list[int] = []
    for token in tokens:
        text = str(token).strip()
        match = re.fullmatch(r"(\d+)(?:-(\d+))?", text, flags=re.ASCII)
        low = int(match.group(1)) if match else 0
        high = int(match.group(2) or low) if match else -1
        if low > high:
            raise ValueError(f"seed {text!r} is not allowed; use a seed N or an inclusive range N-M with "
                             f"0 <= N <= M, e.g. 0-4.")
        if high - low >= MAX_SEEDS:
            raise ValueError(f"seed range {text!r} spans more than {MAX_SEEDS} seeds; use a shorter range.")
        seen = set(seeds)
        seeds += [s for s in range(low, high + 1) if s not in seen]
    return seeds


@dataclass(kw_only=True)
class RunSpec:
    """One run of a sweep: what to train and where."""

    task: str
    method: str
    obs: str
    action_dims: int
    seed: int
    steps: int
    """Env steps to train for."""
    folder: str
    """The run folder (absolute, so that workers with another working directory find it)."""
    overrides: dict[str, Any] = field(default_factory=dict)
    """Extra config overrides (``make_config`` keys) for a new run."""
    hours: float | None = None
    """Wall-clock budget of the run (all its segments), or None: train to ``steps``."""
    final_episodes: int = FINAL_TEST_EPISODES
    """Episodes of the final test the worker runs once the run has finished (``evaluation.final_test``; 0: none)."""

    @property
    def name(self) -> str:
        return Path(self.folder).name

    def config_dict(self) -> dict[str, Any]:
        """The configuration ``train.train`` would write to ``config.json`` for this run."""
        return make_config(self.method, task=self.task, steps=self.steps, seed=self.seed, obs=self.obs,
                           action_dims=self.action_dims, **self.overrides).to_dict()


def _unique(values: Iterable[Any]) -> tuple[Any, ...]:
    out: list[Any] = []
    for v in values:
        if v not in out:
            out.append(v)
    return tuple(out)


@dataclass
class Grid:
    """tasks x methods x obs x action_dims x seeds, each run ``steps`` env steps, folders under ``out``.

    ``overrides`` are config fields for every run (``make_config`` keys, e.g. ``eval_every=10000``); the
    progress bar is off unless they set ``progress``. Construction checks every value and that each run's
    configuration is valid (``ValueError``, one sentence).
    """

    tasks: Sequence[str]
    methods: Sequence[str]
    seeds: Sequence[int]
    steps: int
    out: str | os.PathLike[str]
    obs: Sequence[str] = ("state",)
    action_dims: Sequence[int] = (5,)
    overrides: dict[str, Any] = field(default_factory=dict)
    hours: float | None = None
    """Wall-clock budget per run (``RunSpec.hours``)."""
    final_episodes: int = FINAL_TEST_EPISODES
    """Episodes of each finished run's final test (``RunSpec.final_episodes``; 0: none)."""

    def __post_init__(self) -> None:
        known_tasks = tuple(KUKA_ENV_IDS) + tuple(TOY_ENV_IDS)
        for name, values, allowed in (("task", self.tasks, known_tasks), ("method", self.methods, METHODS),
                                      ("obs", self.obs, OBS_MODES)):
            if isinstance(values, str) or not values:
                raise ValueError(f"a sweep needs a list of at least one {name}, got {values!r}.")
            for v in values:
                if name == "method":  # a method may carry ablations: "ours+no_bc"
                    v, ablations = split_label(v)
                    bad = [a for a in ablations if a not in ABLATIONS]
                    if bad:
                        raise ValueError(f"ablation {bad[0]!r} is not known; use one of "
                                         + ", ".join(map(repr, ABLATIONS)) + ".")
                if v not in allowed:
                    raise ValueError(f"{name} {v!r} is not known; use one of " + ", ".join(map(repr, allowed)) + ".")
        for name, values, low in (("seeds", self.seeds, 0), ("action_dims", self.action_dims, 2)):
            if isinstance(values, (str, int)) or not values or any(
                    isinstance(v, bool) or not isinstance(v, int) or v < low for v in values):
                raise ValueError(f"{name}={values!r} is not allowed; use a non-empty list of integers >= {low}.")
        if isinstance(self.steps, bool) or not isinstance(self.steps, int) or self.steps < 1:
            raise ValueError(f"steps={self.steps!r} is not allowed; use an integer >= 1.")
        if self.hours is not None and (isinstance(self.hours, bool) or not isinstance(self.hours, (int, float))
                                       or not self.hours > 0):
            raise ValueError(f"hours={self.hours!r} is not allowed; use a number > 0 or None.")
        if isinstance(self.final_episodes, bool) or not isinstance(self.final_episodes, int) or self.final_episodes < 0:
            raise ValueError(f"final_episodes={self.final_episodes!r} is not allowed; use an integer >= 0 (0: no final "
                             f"test).")
        self.tasks, self.methods, self.obs = _unique(self.tasks), _unique(self.methods), _unique(self.obs)
        self.seeds, self.action_dims = _unique(self.seeds), _unique(self.action_dims)
        for key in ("task", "method", "steps", "seed", "obs", "action_dims"):
            if key in self.overrides:
                raise ValueError(f"override {key!r} is set by the grid itself; use the sweep's own argument for it.")
        self.overrides = {"progress": False, **self.overrides}
        for spec in self.runs():
            try:
                spec.config_dict()
            except ValueError as exc:
                raise ValueError(f"run {spec.name}: {str(exc).rstrip('.')}.") from None

    def runs(self) -> list[RunSpec]:
        """Every run, seed-major (all combinations at seed 0 first, then seed 1, ...), so that a sweep cut short
        has comparable seeds of every method."""
        root = Path(self.out).resolve()
        return [RunSpec(task=task, method=method, obs=obs, action_dims=dims, seed=seed, steps=self.steps,
                        folder=str(root / run_name(task, method, obs=obs, action_dims=dims, seed=seed)),
                        overrides=dict(self.overrides), hours=self.hours, final_episodes=self.final_episodes)
                for seed in self.seeds for task in self.tasks for method in self.methods for obs in self.obs
                for dims in self.action_dims]


def run_name(task: str, method: str, *, obs: str, action_dims: int, seed: int) -> str:
    """A run's folder name: ``<task>_<method>_<obs>_<A>d_s<seed>``."""
    return f"{task}_{method}_{obs}_{action_dims}d_s{seed}"


__all__ = ["Grid", "MAX_SEEDS", "RunSpec", "parse_seeds", "run_name"]
