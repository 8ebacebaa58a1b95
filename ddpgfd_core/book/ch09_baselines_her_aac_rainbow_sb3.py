"""Chapter 09's reference run from another library: stable-baselines3's TD3 + HER on pick-and-place
(``benchmarks/sb3_her.py``), read from ``data/results/``, set beside our ``her`` preset setting by setting, and
the exercise on how many env steps it took to sample what our ``her`` samples in its whole run."""

from __future__ import annotations

import csv
import json
import os
from dataclasses import replace
from typing import Any

from ddpgfd_core.book.checks import AnswerCheck
from ddpgfd_core.book.runtime import RESULTS_DIR
from ddpgfd_core.presets import RunConfig, make_config
from ddpgfd_core.run.build import replay_capacity

SB3_FILE = os.path.join(RESULTS_DIR, "sb3_td3_her_pick_and_place")
"""``.json`` (command, commit, settings, final result) and ``.csv`` (one row per evaluation) of
``benchmarks/sb3_her.py``."""
SB3_TD3_DEFAULTS = {"policy_delay": 2, "target_policy_noise": 0.2, "target_noise_clip": 0.5}
"""stable-baselines3 TD3's own defaults for what ``benchmarks/sb3_her.py`` does not set (``TD3.__init__``)."""


def sb3_reference(stem: str = SB3_FILE) -> dict[str, Any]:
    """The stable-baselines3 TD3 + HER reference run: its ``.json`` record and its ``.csv`` curve (``rows``)."""
    if not os.path.isfile(stem + ".json") or not os.path.isfile(stem + ".csv"):
        raise ValueError(f"{stem + '.json'!r} or its .csv does not exist; `python -m benchmarks.sb3_her` writes "
                         f"them.")
    with open(stem + ".json") as f:
        record = json.load(f)
    with open(stem + ".csv", newline="") as f:
        rows = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]
    return {**record, "rows": rows}


def her_against_sb3(sb3: dict[str, Any], config: RunConfig | None = None) -> list[tuple[str, str, str]]:
    """Setting by setting: our ``her`` preset (``make_config("her", task=...)``) beside the SB3 run's settings
    (its ``settings`` record, plus SB3 TD3's defaults for what the script left at its default)."""
    c = config or make_config("her", task=sb3.get("task", "pick_and_place"))
    s, a, t, r = sb3["settings"], c.agent, c.train, c.replay
    steps = int(sb3["steps"])
    ours_updates = int(steps * t.updates_per_step)
    sb3_updates = (steps - int(s["learning_starts"])) * int(s["gradient_steps"]) // int(s["train_freq"])
    hidden = lambda h: " x ".join(str(x) for x in h)  # noqa: E731
    return [
        ("learner", "DDPG (presets.py preset 'her')", "TD3 (stable-baselines3 " + str(sb3.get("sb3")) + ")"),
        ("critics", "twin" if a.twin_critics else "one", "twin (min of 2)"),
        ("actor update every", f"{a.policy_delay} critic step" + ("s" if a.policy_delay > 1 else ""),
         f"{SB3_TD3_DEFAULTS['policy_delay']} critic steps"),
        ("target policy smoothing noise", f"{a.target_noise:g}",
         f"{SB3_TD3_DEFAULTS['target_policy_noise']:g} (clip {SB3_TD3_DEFAULTS['target_noise_clip']:g})"),
        ("actor / critic hidden layers", f"{hidden(a.actor_hidden)} / {hidden(a.critic_hidden)}",
         f"{hidden(s['net_arch'])} / {hidden(s['net_arch'])}"),
        ("learning rate actor / critic", f"{a.lr_actor:g} / {a.lr_critic:g}",
         f"{s['learning_rate']:g} / {s['learning_rate']:g}"),
        ("gamma", f"{a.gamma:g}", f"{s['gamma']:g}"),
        ("tau", f"{a.tau:g}", f"{s['tau']:g}"),
        ("batch size", str(t.batch_size), str(s["batch_size"])),
        ("gradient updates per env step", f"{t.updates_per_step:g}", f"{s['gradient_steps'] / s['train_freq']:g}"),
        ("updates in the budget", f"{ours_updates:,}", f"{sb3_updates:,}"),
        ("transitions sampled in the budget", f"{ours_updates * t.batch_size:,}",
         f"{sb3_updates * int(s['batch_size']):,}"),
        ("replay capacity", f"{replay_capacity(replace(c, train=replace(t, steps=steps))):,}",
         f"{int(s['buffer_size']):,}"),
        ("exploration", f"Gaussian {a.noise_sigma:g} + {100 * a.random_eps:g} % random actions",
         f"Gaussian {s['noise_sigma']:g}"),
        ("input normalisation", "running mean/std" if a.normalize_obs else "none", "none"),
        ("critic targets clipped to [0, 1/(1-gamma)]", "yes" if a.clip_targets else "no", "no"),
        ("HER", f"future, k = {r.her_k}", f"{s['goal_selection_strategy']}, k = {s['n_sampled_goal']}"),
        ("env steps, seed", f"{steps:,} (the sweep), seeds 0-2", f"{steps:,}, seed {sb3['seed']}"),
    ]


def _sb3_matching_steps(sb3: dict[str, Any]) -> float:
    her = make_config("her")
    ours_samples = sb3["steps"] * her.train.updates_per_step * her.train.batch_size
    return sb3["settings"]["learning_starts"] + ours_samples / sb3["settings"]["batch_size"]


check_sb3_steps = AnswerCheck(
    _sb3_matching_steps,
    doc="Exercise 2: ``check_sb3_steps(answer, sb3)``, the env steps at which SB3 has sampled as many transitions "
        "as our her in its whole run.",
    hint="our her: 2e5 x 0.5 updates of 64 rows; SB3: one update of 256 rows per env step after its first 1,000 "
         "steps.",
    explain="about an eighth of the budget it was given; it reached 0 % with eight times the samples.")


__all__ = ["check_sb3_steps", "her_against_sb3", "sb3_reference", "SB3_FILE", "SB3_TD3_DEFAULTS"]
