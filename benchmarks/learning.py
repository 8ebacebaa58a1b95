"""Sample efficiency of one group of runs of a sweep folder: success rate against env steps and wall clock, per seed.

    python -m ddpgfd_core sweep --tasks pick_and_place --methods ours --obs state --seeds 0-2 --steps 200000 \
        --out runs/sweep                                   # the runs: the sweep is the one runner
    python -m benchmarks.learning --runs runs/sweep --task pick_and_place --method ours --obs state
    python -m benchmarks.learning --runs runs/learning_d100 --variant d100 ...   # runs with overrides

This script trains nothing: it is a view over the run folders below ``--runs`` (found by their ``config.json``,
``results.find_runs``, so any folder names), those of one (task, method, obs, action dims) group, ``--seeds`` if
given. Their evaluations (deterministic policy, evaluation seeds disjoint from training seeds) go to
``data/results/learning_<task>_<method>_<obs>[_<variant>].csv`` (one row per evaluation), a plot ``.png`` beside
it, and a ``.json`` with the command, commit, machine and the final success of each seed, including runs that are
not finished yet (marked so; finished: ``RunRecord.finished``, the run's own steps or its wall-clock budget, or
``--steps``/``--hours`` when given). A finished run gets its final test (``evaluation.final_test``, cached).
``--aggregate-only`` is accepted for the commands recorded before this script stopped training (it is the only
mode now).
"""

from __future__ import annotations

import argparse
import csv
import json
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import torch  # noqa: E402

from benchmarks.record import provenance, write_json  # noqa: E402
from ddpgfd_core.config import OBS_MODES  # noqa: E402
from ddpgfd_core.run.evaluation import final_test  # noqa: E402
from ddpgfd_core.analysis.results import RunRecord, find_runs  # noqa: E402
from ddpgfd_core.analysis.statistics import bootstrap_ci  # noqa: E402
from ddpgfd_core.run.runs import FINAL_TEST_EPISODES as FINAL_EPISODES  # noqa: E402
from ddpgfd_core.run.runs import FINAL_TEST_SEED_OFFSET as FINAL_SEED_OFFSET  # noqa: E402
from ddpgfd_core.run.runs import git_commit, read_config, reached_budget, run_provenance  # noqa: E402

LAST_K = 5
"""Besides the last evaluation, the table gives the mean of the last LAST_K (less noisy: 20 episodes each)."""
FIELDS = ("seed", "env_steps", "updates", "wall_s", "success_rate", "return_mean", "q_filter_pass", "critic_loss")


def group(args: argparse.Namespace) -> list[RunRecord]:
    """The runs below ``args.runs`` of the group (task, method, obs, action dims), ``args.seeds`` if given, by
    seed; two runs of one seed are refused (one sentence, exit)."""
    runs = [r for r in find_runs(args.runs) if (r.task, r.method, r.obs, r.action_dims) ==
            (args.task, args.method, args.obs, args.action_dims) and (not args.seeds or r.seed in args.seeds)]
    seeds = [r.seed for r in runs]
    twice = sorted({s for s in seeds if seeds.count(s) > 1})
    if twice:
        raise SystemExit(f"{args.runs!r} holds several runs of seed {twice[0]} for this group; pass --runs with one "
                         f"run per seed.")
    return sorted(runs, key=lambda r: r.seed)


def finished(run: RunRecord, args: argparse.Namespace) -> bool:
    """The run reached ``--steps`` (or ``--hours``) when given, else its own configured steps or budget."""
    if args.steps is None and args.hours is None:
        return run.finished
    return bool(run.evals) and reached_budget(run.evals[-1], args.steps or run.target_steps, args.hours)


def run_commit(folder: str) -> dict:
    """The commit a run was started at (``ddpgfd_core.run.runs.run_provenance``)."""
    prov = run_provenance(folder)
    out = {"run_commit": prov["commit"]}
    if "inferred_from" in prov:
        out["run_commit_inferred_from"] = prov["inferred_from"]
    return out


def config_changes(folder: os.PathLike[str]) -> dict:
    """Fields of a run's config.json that differ from its preset (``section.field``: value)."""
    from ddpgfd_core.presets import RunConfig

    return RunConfig.from_dict(read_config(folder)).changes_from_preset()


def aggregate(args: argparse.Namespace, commit: str) -> dict:
    name = f"learning_{args.task}_{args.method}_{args.obs}" + (f"_{args.variant}" if args.variant else "")
    out_dir = os.path.join("data", "results")
    os.makedirs(out_dir, exist_ok=True)
    rows, finals = [], {}
    runs = group(args)
    seeds = [r.seed for r in runs]
    folders = {r.seed: r.folder for r in runs}
    for run in runs:
        for r in run.evals:
            rows.append({k: (run.seed if k == "seed" else r.get(k)) for k in FIELDS})
        if run.evals:
            last = run.evals[-1]
            finals[str(run.seed)] = {"env_steps": last["env_steps"], "success_rate": last["success_rate"],
                                     "wall_s": last["wall_s"], "finished": finished(run, args),
                                     **run_commit(run.folder)}
    with open(os.path.join(out_dir, name + ".csv"), "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    if rows:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.6))
        for seed in seeds:
            mine = [r for r in rows if r["seed"] == seed]
            if mine:
                ax1.plot([r["env_steps"] for r in mine], [r["success_rate"] for r in mine], marker=".", label=f"seed {seed}")
                ax2.plot([r["wall_s"] / 3600 for r in mine], [r["success_rate"] for r in mine], marker=".", label=f"seed {seed}")
        ax1.set_xlabel("env steps")
        ax2.set_xlabel("wall-clock hours (this machine)")
        for ax in (ax1, ax2):
            ax.set_ylabel("success rate (deterministic policy)")
            ax.set_ylim(-0.02, 1.02)
            ax.grid(alpha=0.3)
            ax.legend()
        fig.suptitle(f"{args.task}, {args.method}, {args.obs} observations" + (f", {args.variant}" if args.variant else ""))
        fig.tight_layout()
        fig.savefig(os.path.join(out_dir, name + ".png"), dpi=90)
    lines = [f"| seed | env steps | wall-clock h | final success | mean of last {LAST_K} | final policy on "
             f"{FINAL_EPISODES} new episodes | best success | finished | run commit |",
             "|---|---|---|---|---|---|---|---|---|"]
    for seed in seeds:
        mine = [r for r in rows if r["seed"] == seed]
        if mine:
            last_k = sum(r["success_rate"] for r in mine[-LAST_K:]) / len(mine[-LAST_K:])
            finals[str(seed)][f"mean_last_{LAST_K}"] = last_k
            test = final_test(folders[seed], seed) if finals[str(seed)]["finished"] else None
            finals[str(seed)]["final_test"] = test
            test_cell = "-" if test is None else f"{100 * test['success_rate']:.0f} %"
            lines.append(f"| {seed} | {mine[-1]['env_steps']} | {mine[-1]['wall_s'] / 3600:.2f} | "
                         f"{100 * mine[-1]['success_rate']:.0f} % | {100 * last_k:.0f} % | {test_cell} | "
                         f"{100 * max(r['success_rate'] for r in mine):.0f} % | {finals[str(seed)]['finished']} | "
                         f"`{finals[str(seed)]['run_commit'][:10]}` |")
    final_values = [finals[str(seed)]["success_rate"] for seed in seeds if str(seed) in finals]
    summary: dict = {}
    if final_values:
        low, high = bootstrap_ci(final_values)
        summary = {"mean_final_success": float(sum(final_values) / len(final_values)), "ci95": [low, high],
                   "seeds_counted": len(final_values)}
        last_values = [finals[str(seed)][f"mean_last_{LAST_K}"] for seed in seeds if str(seed) in finals]
        summary[f"mean_last_{LAST_K}"] = float(sum(last_values) / len(last_values))
        tests = [finals[str(seed)]["final_test"]["success_rate"] for seed in seeds
                 if str(seed) in finals and finals[str(seed)]["final_test"] is not None]
        test_cell = ""
        if tests:
            t_low, t_high = bootstrap_ci(tests)
            summary["final_test_mean"], summary["final_test_ci95"] = float(sum(tests) / len(tests)), [t_low, t_high]
            test_cell = f"{100 * summary['final_test_mean']:.0f} % [{100 * t_low:.0f}, {100 * t_high:.0f}]"
        lines.append(f"| mean of {len(final_values)} | | | {100 * summary['mean_final_success']:.0f} % "
                     f"[{100 * low:.0f}, {100 * high:.0f}] (95 % bootstrap CI over seeds) | "
                     f"{100 * summary[f'mean_last_{LAST_K}']:.0f} % | {test_cell} | | | |")
    record_extra = {"markdown": "\n".join(lines), "summary": summary}
    overrides = {}
    for run in runs:  # what each run was configured with, beside the preset (from its config.json)
        overrides[str(run.seed)] = config_changes(run.folder)
    eval_episodes = sorted({int(r["eval_episodes"]) for run in runs for r in run.evals if "eval_episodes" in r})
    record = provenance("learning.py", commit, task=args.task, method=args.method, obs=args.obs,
                        action_dims=args.action_dims, seeds=seeds, folders=[str(r.folder) for r in runs],
                        variant=args.variant, runs=args.runs, config_beside_preset=overrides,
                        steps=args.steps, hours=args.hours, eval_episodes=eval_episodes,
                        final_test_episodes=FINAL_EPISODES, final_test_seed_offset=FINAL_SEED_OFFSET, torch_threads=torch.get_num_threads(),
                        final=finals, **record_extra)
    write_json(os.path.join(out_dir, name + ".json"), record)
    return record


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", default=os.path.join("runs", "sweep"), help="a sweep folder (any run folders)")
    parser.add_argument("--task", default="pick_and_place")
    parser.add_argument("--method", default="ours", help="a method or variant label, e.g. ours+no_bc")
    parser.add_argument("--obs", choices=OBS_MODES, default="state")
    parser.add_argument("--action-dims", type=int, default=5)
    parser.add_argument("--seeds", type=int, nargs="+", default=None, help="only these seeds (default: all)")
    parser.add_argument("--steps", type=int, default=None, help="count a run finished at these env steps")
    parser.add_argument("--hours", type=float, default=None, help="... or at this wall-clock budget")
    parser.add_argument("--variant", default="", help="suffix of the results name for runs with overrides, e.g. d100")
    parser.add_argument("--aggregate-only", action="store_true", help="accepted; the only mode")
    args = parser.parse_args()
    torch.set_num_threads(1)
    record = aggregate(args, git_commit())
    if not record["final"]:
        raise SystemExit(f"{args.runs!r} holds no evaluated run of {args.task} / {args.method} / {args.obs} / "
                         f"{args.action_dims}-D; run the sweep first (see this script's docstring).")
    print(json.dumps(record["final"]))


if __name__ == "__main__":
    main()
