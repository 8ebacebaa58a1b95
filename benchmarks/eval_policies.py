"""Evaluate every shipped policy in ``data/checkpoints/`` and write ``data/results/policies.json``.

    python -m benchmarks.eval_policies [--episodes 50] [--seed 7] [--files F.pt ... --out data/results/X.json]

Each ``*.pt`` there was written by ``python -m ddpgfd_core export`` (actor + input normalisers, with a
``.manifest.json``: sha256, source run, commit, command, seed). This script checks each file against its manifest's
sha256, evaluates it with ``ddpgfd_core.run.train.evaluate`` (deterministic policy, ``--episodes`` episodes on the
evaluation seeds ``EVAL_SEED_BASE + 100_000 * seed + i``, disjoint from training seeds), and records the success
rate beside what the policy is (task, method label with its switches, e.g. ``ours+demos_100+her4``, the other
fields changed from that preset, obs, action dims, env steps trained) in a Markdown table.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import torch  # noqa: E402

from benchmarks.record import provenance, write_json  # noqa: E402
from ddpgfd_core.run.runs import file_sha256, git_commit  # noqa: E402
from ddpgfd_core.run.train import evaluate  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--folder", default=os.path.join("data", "checkpoints"))
    parser.add_argument("--files", nargs="+", default=None, metavar="F.pt",
                        help="evaluate these policy files instead of every one in --folder (with their own --out)")
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--out", default=os.path.join("data", "results", "policies.json"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    rows = []
    paths = args.files if args.files else sorted(glob.glob(os.path.join(args.folder, "*.pt")))
    if args.files and os.path.abspath(args.out) == os.path.abspath(os.path.join("data", "results", "policies.json")):
        raise SystemExit("error: --files evaluates a few policies; give it its own --out, so that policies.json "
                         "keeps every shipped policy.")
    for path in paths:
        manifest = json.load(open(path + ".manifest.json"))
        if file_sha256(path) != manifest["sha256"]:
            raise SystemExit(f"{path} does not match the sha256 in its manifest.")
        start = time.perf_counter()
        result = evaluate(path, episodes=args.episodes, seed=args.seed)
        rows.append({"file": os.path.basename(path), "sha256": manifest["sha256"], "bytes": manifest["bytes"],
                     "task": manifest["task"], "method": manifest.get("label", manifest["method"]), "obs": manifest["obs"],
                     "action_dims": manifest["action_dims"], "train_seed": manifest["seed"],
                     "changes_from_preset": manifest.get("changes_from_preset"),
                     "env_steps": manifest["env_steps"], "success_rate": result["success_rate"],
                     "return_mean": result["return_mean"], "episodes": result["episodes"],
                     "eval_seeds": result["seeds"], "eval_s": round(time.perf_counter() - start, 1)})
        print(json.dumps(rows[-1]), flush=True)
    table = ["| policy file | task | method | changed from preset | obs | actions | trained env steps "
             "| success (eval episodes) | size |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        changes = r["changes_from_preset"]
        changed = "not recorded" if changes is None else ", ".join(
            f"{k.split('.')[-1]}={v}" for k, v in sorted(changes.items())
            if k not in ("train.eval_episodes", "train.eval_every", "train.progress")) or "none"
        table.append(f"| `{r['file']}` | {r['task']} | {r['method']} | {changed} | {r['obs']} | {r['action_dims']}-D | "
                     f"{r['env_steps']} | {100 * r['success_rate']:.0f} % ({r['episodes']}) | "
                     f"{r['bytes'] / 1e6:.2f} MB |")
    write_json(args.out, provenance("eval_policies.py", git_commit(), seed=args.seed, episodes=args.episodes,
                                    policies=rows, markdown="\n".join(table)))
    print("\n".join(table))


if __name__ == "__main__":
    main()
