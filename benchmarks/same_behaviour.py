"""Did a refactor change behaviour? Run the same small fixed-seed runs from two commits and compare them bit for bit.

    git worktree add --detach /tmp/before <old commit>; git worktree add --detach /tmp/after <new commit>
    (cd /tmp/before && PYTHONPATH=$PWD python -m benchmarks.same_behaviour run --out /tmp/sb_before)
    (cd /tmp/after  && PYTHONPATH=$PWD python -m benchmarks.same_behaviour run --out /tmp/sb_after)
    python -m benchmarks.same_behaviour compare /tmp/sb_before /tmp/sb_after

``run`` trains, with the package it imports (so set ``PYTHONPATH`` to the tree under test): a PointReach state
run (2000 steps, seed 0), a short Kuka pick-and-place state run (600 steps, 3 demos, seed 0), a PointReach pixel
run (300 steps, seed 1, detection pre-training included), and evaluates the shipped state policy
``data/checkpoints/pick_and_place_ours_state_fixes_s0.pt`` on 5 episodes (seed 0). ``compare`` checks that every
``metrics.jsonl`` line (less its wall-clock fields, and fields only one side logs) and every actor / critic /
target tensor of the final checkpoints are identical, and that the evaluations printed the same values (on the
fields both print); it exits 1 otherwise. A few minutes on one core; a diagnostic, nothing is written to ``data/``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

RUNS: dict[str, list[str]] = {
    "pr": ["train", "--task", "point_reach", "--method", "ours", "--obs", "state", "--steps", "2000", "--seed", "0",
           "--set", "action_dims=2", "--set", "progress=false", "--set", "eval_every=500"],
    "kuka": ["train", "--task", "pick_and_place", "--method", "ours", "--obs", "state", "--steps", "600", "--seed",
             "0", "--set", "pretrain_steps=50", "--set", "demo_episodes=3", "--set", "eval_every=300", "--set",
             "eval_episodes=2", "--set", "batch_size=32", "--set", "progress=false"],
    "px": ["train", "--task", "point_reach", "--method", "ours", "--obs", "pixels", "--steps", "300", "--seed", "1",
           "--set", "action_dims=2", "--set", "progress=false", "--set", "eval_every=150", "--set",
           "eval_episodes=2", "--set", "batch_size=16", "--set", "detection_pretrain_steps=20", "--set",
           "detection_scenes=3", "--set", "pretrain_steps=30"],
}
EVAL = ["eval", "--checkpoint", "data/checkpoints/pick_and_place_ours_state_fixes_s0.pt", "--episodes", "5",
        "--seed", "0"]
NETWORKS = ("actor", "critic", "actor_target", "critic_target")
WALL_KEYS = ("wall_s", "max_wall_s")


def run(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for name, args in RUNS.items():
        folder = out / name
        if folder.exists():
            raise SystemExit(f"{str(folder)!r} exists already; choose an empty --out folder.")
        subprocess.run([sys.executable, "-m", "ddpgfd_core", *args, "--out", str(folder)], check=True)
    done = subprocess.run([sys.executable, "-m", "ddpgfd_core", *EVAL], check=True, capture_output=True, text=True)
    (out / "eval.txt").write_text(done.stdout)


def _metrics(folder: Path) -> list[dict]:
    """The run's metrics lines (``runs.read_metrics``), less their wall-clock fields."""
    from ddpgfd_core.run.runs import read_metrics

    return [{k: v for k, v in row.items() if k not in WALL_KEYS} for row in read_metrics(folder)]


def compare(a: Path, b: Path) -> bool:
    import torch

    from ddpgfd_core.run.checkpoints import load_checkpoint  # checksum and format checked

    same = True
    for name in RUNS:
        ma, mb = _metrics(a / name), _metrics(b / name)
        one_sided = sorted({k for x, y in zip(ma, mb) for k in set(x) ^ set(y)})  # a field new in one commit
        lines_same = len(ma) == len(mb) and all(
            json.dumps({k: x[k] for k in x if k in y}, sort_keys=True)
            == json.dumps({k: y[k] for k in y if k in x}, sort_keys=True) for x, y in zip(ma, mb))
        if one_sided:
            print(f"{name}: fields logged by one side only, not compared: {', '.join(one_sided)}")
        ca, cb = (load_checkpoint(p / name)["agent"] for p in (a, b))
        tensors_same = all(set(ca[n]) == set(cb[n]) and all(torch.equal(ca[n][k], cb[n][k]) for k in ca[n])
                           for n in NETWORKS)
        print(f"{name}: {len(ma)} metrics lines identical={lines_same}; network tensors identical={tensors_same}")
        same &= lines_same and tensors_same
    ea, eb = (json.loads((p / "eval.txt").read_text().strip().splitlines()[-1]) for p in (a, b))
    shared = sorted(set(ea) & set(eb))  # a field one side does not print yet (e.g. ``successes``) is not a change
    eval_same = all(ea[k] == eb[k] for k in shared)
    print(f"eval identical on {', '.join(shared)}={eval_same}: {json.dumps(ea)}"
          + "".join(f"; only one side prints {k!r}" for k in sorted(set(ea) ^ set(eb))))
    same &= eval_same
    print("SAME BEHAVIOUR" if same else "DIFFERENT BEHAVIOUR")
    return same


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run", help="train and evaluate with the imported package")
    p.add_argument("--out", required=True, type=Path)
    p = sub.add_parser("compare", help="compare two `run` folders")
    p.add_argument("before", type=Path)
    p.add_argument("after", type=Path)
    args = parser.parse_args()
    if args.command == "run":
        run(args.out)
    else:
        sys.exit(0 if compare(args.before, args.after) else 1)


if __name__ == "__main__":
    main()
