"""Sample efficiency of a method on a task: success rate against env steps and wall-clock, several seeds.

    python -m benchmarks.learning --task pick_and_place --method ours --obs state --seeds 0 1 2 --steps 200000
    python -m benchmarks.learning ... --aggregate-only      # only rebuild the CSV, plot and JSON from the runs
    python -m benchmarks.learning ... --override demo_episodes=100 --runs runs/learning_d100 --variant d100
    python -m benchmarks.learning --obs pixels --seeds 0 --steps 400000 --hours 3   # a wall-clock budget

Each seed is a run folder ``RUNS/<task>_<method>_<obs>_s<seed>`` (default ``RUNS`` = ``runs/learning``, git-ignored).
A finished run is skipped, an interrupted one is resumed from its checkpoint, so the command can be repeated
across sessions until every seed is done. Then the evaluations of all runs (deterministic policy, evaluation
seeds disjoint from training seeds) go to ``data/results/learning_<task>_<method>_<obs>.csv`` (one row per
evaluation), a plot ``.png`` beside it, and a ``.json`` with the command, commit, machine and the final success of
each seed, including runs that are not finished yet (marked so). With ``--hours H`` a run stops (evaluated and
checkpointed) once it has trained H hours in all, and counts as finished when it reached its steps or its hours.
"""

from __future__ import annotations

import argparse
import csv
import json
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import torch  # noqa: E402

from benchmarks.record import provenance, write_json  # noqa: E402
from ddpgfd_core import train as training  # noqa: E402
from ddpgfd_core.runs import git_commit  # noqa: E402
from ddpgfd_core.evaluation import final_test  # noqa: E402
from ddpgfd_core.runs import FINAL_TEST_EPISODES as FINAL_EPISODES  # noqa: E402
from ddpgfd_core.runs import FINAL_TEST_SEED_OFFSET as FINAL_SEED_OFFSET  # noqa: E402
from ddpgfd_core.runs import CONFIG_NAME, has_checkpoint, reached_budget, read_evals, run_provenance  # noqa: E402

LAST_K = 5
"""Besides the last evaluation, the table gives the mean of the last LAST_K (less noisy: 20 episodes each)."""
FIELDS = ("seed", "env_steps", "updates", "wall_s", "success_rate", "return_mean", "q_filter_pass", "critic_loss")


def run_dir(root: str, task: str, method: str, obs: str, seed: int) -> str:
    return os.path.join(root, f"{task}_{method}_{obs}_s{seed}")


def run_commit(folder: str) -> dict:
    """The commit a run was started at (``ddpgfd_core.runs.run_provenance``)."""
    prov = run_provenance(folder)
    out = {"run_commit": prov["commit"]}
    if "inferred_from" in prov:
        out["run_commit_inferred_from"] = prov["inferred_from"]
    return out


def config_changes(args: argparse.Namespace, path: str) -> dict:
    """Fields of a run's config.json that differ from its preset (``section.field``: value)."""
    from ddpgfd_core.config import RunConfig

    with open(path) as f:
        return RunConfig.from_dict(json.load(f)).changes_from_preset()


def finished(last_eval: dict, args: argparse.Namespace) -> bool:
    """A run is done when it reached ``--steps``, or ``--hours`` of wall-clock training if given."""
    return reached_budget(last_eval, args.steps, args.hours)


def run_or_resume(folder: str, args: argparse.Namespace, seed: int) -> None:
    evals = read_evals(folder)
    if evals and finished(evals[-1], args):
        print(f"{folder}: finished, skipped", flush=True)
        return
    if has_checkpoint(folder):
        print(f"{folder}: resuming", flush=True)
        training.resume(folder, max_hours=args.hours)
    else:
        print(f"{folder}: starting", flush=True)
        overrides = dict(kv.split("=", 1) for kv in args.override)
        overrides = {k: json.loads(v) if v[:1] in "0123456789-[{tf" else v for k, v in overrides.items()}
        training.train(task=args.task, method=args.method, obs=args.obs, steps=args.steps, seed=seed, out=folder,
                       eval_every=args.eval_every, eval_episodes=args.eval_episodes, progress=False,
                       max_hours=args.hours, **overrides)


def aggregate(args: argparse.Namespace, commit: str) -> dict:
    name = f"learning_{args.task}_{args.method}_{args.obs}" + (f"_{args.variant}" if args.variant else "")
    out_dir = os.path.join("data", "results")
    os.makedirs(out_dir, exist_ok=True)
    rows, finals = [], {}
    # every seed of this task/method/obs on disk, so that runs started by parallel processes land in one table
    prefix = f"{args.task}_{args.method}_{args.obs}_s"
    on_disk = {int(d[len(prefix):]) for d in (os.listdir(args.runs) if os.path.isdir(args.runs) else [])
               if d.startswith(prefix) and d[len(prefix):].isdigit()}
    seeds = sorted(set(args.seeds) | on_disk)
    for seed in seeds:
        evals = read_evals(run_dir(args.runs, args.task, args.method, args.obs, seed))
        for r in evals:
            rows.append({k: (seed if k == "seed" else r.get(k)) for k in FIELDS})
        if evals:
            finals[str(seed)] = {"env_steps": evals[-1]["env_steps"], "success_rate": evals[-1]["success_rate"],
                                 "wall_s": evals[-1]["wall_s"], "finished": finished(evals[-1], args),
                                 **run_commit(run_dir(args.runs, args.task, args.method, args.obs, seed))}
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
            test = final_test(run_dir(args.runs, args.task, args.method, args.obs, seed), seed) \
                if finals[str(seed)]["finished"] else None
            finals[str(seed)]["final_test"] = test
            test_cell = "-" if test is None else f"{100 * test['success_rate']:.0f} %"
            lines.append(f"| {seed} | {mine[-1]['env_steps']} | {mine[-1]['wall_s'] / 3600:.2f} | "
                         f"{100 * mine[-1]['success_rate']:.0f} % | {100 * last_k:.0f} % | {test_cell} | "
                         f"{100 * max(r['success_rate'] for r in mine):.0f} % | {finished(mine[-1], args)} | "
                         f"`{finals[str(seed)]['run_commit'][:10]}` |")
    final_values = [finals[str(seed)]["success_rate"] for seed in seeds if str(seed) in finals]
    summary: dict = {}
    if final_values:
        from ddpgfd_core.results import bootstrap_ci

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
    for seed in seeds:  # what each run was configured with, beside the preset (from its config.json)
        path = os.path.join(run_dir(args.runs, args.task, args.method, args.obs, seed), CONFIG_NAME)
        if os.path.isfile(path):
            overrides[str(seed)] = config_changes(args, path)
    record = provenance("learning.py", commit, task=args.task, method=args.method, obs=args.obs, seeds=seeds,
                        variant=args.variant, runs=args.runs, config_beside_preset=overrides,
                        steps=args.steps, hours=args.hours, eval_episodes=args.eval_episodes,
                        final_test_episodes=FINAL_EPISODES, final_test_seed_offset=FINAL_SEED_OFFSET, torch_threads=torch.get_num_threads(),
                        final=finals, **record_extra)
    write_json(os.path.join(out_dir, name + ".json"), record)
    return record


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--task", default="pick_and_place")
    parser.add_argument("--method", default="ours")
    parser.add_argument("--obs", choices=("state", "pixels"), default="state")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=200_000)
    parser.add_argument("--eval-every", type=int, default=10_000)
    parser.add_argument("--eval-episodes", type=int, default=20)
    parser.add_argument("--runs", default=os.path.join("runs", "learning"))
    parser.add_argument("--override", nargs="*", default=[], help="config overrides for new runs, key=value")
    parser.add_argument("--variant", default="", help="suffix of the results name for runs with overrides, e.g. d100 "
                        "(then use another --runs folder too)")
    parser.add_argument("--hours", type=float, default=None, help="wall-clock budget per run (all its segments)")
    parser.add_argument("--aggregate-only", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    commit = git_commit()
    if not args.aggregate_only:
        for seed in args.seeds:
            run_or_resume(run_dir(args.runs, args.task, args.method, args.obs, seed), args, seed)
            aggregate(args, commit)
    print(json.dumps(aggregate(args, commit)["final"]))


if __name__ == "__main__":
    main()
