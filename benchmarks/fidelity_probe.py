"""Measure the mechanisms behind issue 14 before and after their fixes, without training.

    python -m benchmarks.fidelity_probe [--seed 0] [--out data/results/fidelity_probe.json]

1. Demo share of a batch. A buffer with 20 demos of 50 steps (1,000 transitions) and an agent region filled to
   1e4 ... 5e4 transitions, priorities drawn from the paper's formula p = delta^2 + lambda |grad_a Q|^2 + eps (+ eps_D)
   at the scale a real run logged (|grad_a Q1|^2 lognormal with median 10 on agent rows and 18 on demo rows,
   delta^2 lognormal with median 2), lambda = 1, eps_D = 0.1: the share of demo rows over 200 batches of 64 with
   one sum tree (``demo_fraction=0``, the paper) and with ``demo_fraction=0.25``. (The importance weights'
   effective sample size depends on the spread of a real run's priorities, which these synthetic ones do not
   have; training runs log it as ``is_ess`` in ``metrics.jsonl``.)
2. Demo labels. For the first 20 demos of each shipped demo file: how many steps each holds the goal after first
   reaching it, and how many demo steps each rule labels 0 where the env paid 1.
3. Demo resets. Over a 2e5-step run (episodes of 50 steps), the expected share of episodes that start from a demo
   state under the old schedule (0.9 -> 0.1 over 2e5 steps) and the new one (over 4e4), and the share of demo
   resets that start at or after the demo's first success under the old prefix rule and the new one.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from benchmarks.record import provenance, write_json
from ddpgfd_core.run.demos import git_commit, load_demos
from ddpgfd_core.algo.replay import Episode, PrioritizedReplay, first_success_step, relabel_demo_rewards
from ddpgfd_core.run.train import demo_reset_choices

DEMO_FILES = ("pick_and_place_5d", "stack_5d", "irregular_4d", "irregular_5d")


def _episode(t: int, rng: np.random.Generator) -> Episode:
    return Episode(obs={"state": rng.normal(size=(t + 1, 4)).astype(np.float32)},
                   actions=np.zeros((t, 2), np.float32), rewards=np.zeros(t, np.float32))


def demo_share(agent_transitions: int, demo_fraction: float, seed: int, batches: int = 200) -> dict[str, float]:
    """Demo share of batches of 64 from a buffer with synthetic paper-formula priorities."""
    rng = np.random.default_rng(seed)
    rb = PrioritizedReplay(agent_transitions + 100, 0.98, np.random.default_rng([seed, 1]), ("state",), n_step=1,
                           alpha=0.8, demo_fraction=demo_fraction)
    rb.add_demos([_episode(50, rng) for _ in range(20)])
    for _ in range(agent_transitions // 50):
        rb.add_episode(_episode(49, rng))
    valid = np.flatnonzero(rb.data["valid"])
    demo = rb.data["is_demo"][valid]
    grad_sq = rng.lognormal(np.log(np.where(demo, 18.0, 10.0)), 0.5)
    delta_sq = rng.lognormal(np.log(2.0), 1.0, valid.size)
    rb.update_priorities(valid, delta_sq + grad_sq + 1e-6 + 0.1 * demo)
    out: dict[str, float] = {"agent_transitions": agent_transitions, "demo_fraction": demo_fraction}
    share = [rb.sample(64, 0.4).is_demo.float().mean().item() for _ in range(batches)]
    out["demo_share_mean"] = float(np.mean(share))
    return out


def demo_labels(name: str) -> dict[str, object]:
    """Per demo: steps held at the goal after first reaching it; demo steps labelled 0 where the env paid 1."""
    demos = [d for d in load_demos(Path("data/demos") / f"{name}.npz").episodes[:20] if d.success]
    hold = [len(d.rewards) - first_success_step(d.rewards) - 1 for d in demos]
    contradictions = {}
    for rule in ("all_ones", "env", "sparse_last", "sparse_cut"):
        bad = 0
        for d in demos:
            env_r = np.asarray(d.rewards)
            r = relabel_demo_rewards(env_r, True, rule)
            bad += int(np.sum((r == 0) & (env_r[: len(r)] == 1)))
        contradictions[rule] = bad
    return {"demos": len(demos), "steps": int(sum(len(d.rewards) for d in demos)), "hold_min": int(min(hold)),
            "hold_max": int(max(hold)), "hold_mean": float(np.mean(hold)),
            "steps_labelled_0_where_env_paid_1": contradictions}


def demo_resets(name: str, steps: int = 200_000, horizon: int = 50) -> dict[str, float]:
    """Share of episodes starting from demo states, and share of demo resets at or after first success."""
    demos = [d for d in load_demos(Path("data/demos") / f"{name}.npz").episodes[:20] if d.success]
    out: dict[str, float] = {}
    t = np.arange(0, steps, horizon)
    for label, anneal in (("old", 200_000), ("new", 40_000)):
        rate = 0.9 + (0.1 - 0.9) * np.minimum(1.0, t / anneal)
        out[f"{label}_schedule_share_of_episodes_from_demo_states"] = float(rate.mean())
    for label, before in (("old", False), ("new", True)):
        cfg = SimpleNamespace(demo_reset_before_success=before, demo_reset_margin=5)
        late = []
        for d in demos:
            ep = Episode(obs={}, actions=np.asarray(d.actions), rewards=np.asarray(d.rewards))
            n = demo_reset_choices(ep, cfg)
            first = first_success_step(d.rewards)
            late.append(np.mean(np.arange(n) > first))  # a prefix of length p starts in s_p; s_{first+1} is at goal
        out[f"{label}_prefix_rule_share_of_resets_at_or_after_first_success"] = float(np.mean(late))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="data/results/fidelity_probe.json")
    args = ap.parse_args()
    record = provenance("-m benchmarks.fidelity_probe", git_commit(), seed=args.seed)
    record["demo_share"] = [demo_share(n, f, args.seed) for f in (0.0, 0.25) for n in (10_000, 25_000, 50_000)]
    record["demo_labels"] = {name: demo_labels(name) for name in DEMO_FILES}
    record["demo_resets"] = {name: demo_resets(name) for name in DEMO_FILES if not name.startswith("irregular_4")}
    lines = ["| mechanism | measured before the fix | after |", "|---|---|---|"]
    share = {(r["demo_fraction"], r["agent_transitions"]): r["demo_share_mean"] for r in record["demo_share"]}
    lines.append("| demo rows in a batch of 64 (20 demos, agent region 1e4 / 2.5e4 / 5e4, paper priorities with "
                 "the squared action gradient dominating) | " + " / ".join(f"{100 * share[(0.0, n)]:.1f} %" for n in (10_000, 25_000, 50_000))
                 + " | " + " / ".join(f"{100 * share[(0.25, n)]:.1f} %" for n in (10_000, 25_000, 50_000)) + " |")
    for name, row in record["demo_labels"].items():
        c = row["steps_labelled_0_where_env_paid_1"]
        lines.append(f"| {name}: demo steps labelled 0 where the env paid 1 (of {row['steps']}; goal held "
                     f"{row['hold_min']}-{row['hold_max']} steps after first reached) | sparse_last: {c['sparse_last']} "
                     f"| env (fair Eq. 7): {c['env']}, sparse_cut: {c['sparse_cut']} |")
    for name, row in record["demo_resets"].items():
        lines.append(f"| {name}: episodes of a 2e5-step run started in a demo state / demo resets starting at or "
                     f"after the demo's first success | "
                     f"{100 * row['old_schedule_share_of_episodes_from_demo_states']:.0f} % / "
                     f"{100 * row['old_prefix_rule_share_of_resets_at_or_after_first_success']:.0f} % | "
                     f"{100 * row['new_schedule_share_of_episodes_from_demo_states']:.0f} % / "
                     f"{100 * row['new_prefix_rule_share_of_resets_at_or_after_first_success']:.0f} % |")
    record["markdown"] = "\n".join(lines)
    write_json(args.out, record)
    print(record["markdown"])
    for row in record["demo_share"]:
        print(row)
    for name, row in record["demo_labels"].items():
        print(name, row)
    for name, row in record["demo_resets"].items():
        print(name, row)


if __name__ == "__main__":
    main()
