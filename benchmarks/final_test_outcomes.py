"""Give archived final tests their per-episode outcomes from the shipped policies of the same checkpoints.

    python -m benchmarks.final_test_outcomes [--archive data/runs/fidelity] [--tasks pick_and_place]

A run's final test (100 episodes on evaluation seed ``1000 + training seed``) used to keep its success rate only;
since the outcomes are kept too (``successes`` in ``final_test.json``), two runs of the same training seed, which are
tested on the same scenes, can be compared episode by episode (McNemar's test) instead of as two binomial draws.
For an archived run the checkpoint is gone, but where a policy exported from that very checkpoint ships in
``data/checkpoints/`` (its manifest's ``source_sha256`` is the test's ``checkpoint_sha256``), the test can be run
again: ``evaluation.add_test_outcomes`` does, checks that the success rate comes out exactly as recorded, and
writes the outcomes into the archived ``final_test.json`` (with ``successes_from``: the policy, its sha256, this
commit and command). Runs without such a policy are listed and left alone. About a second per episode on one core.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import torch  # noqa: E402

from ddpgfd_core.run.evaluation import add_test_outcomes  # noqa: E402
from ddpgfd_core.run.runs import FINAL_TEST_NAME  # noqa: E402


def policies_by_source(folder: Path) -> dict[str, Path]:
    """Each shipped policy under ``folder`` by the sha256 of the checkpoint it was exported from."""
    out = {}
    for manifest in sorted(folder.glob("*.pt.manifest.json")):
        source = json.loads(manifest.read_text()).get("source_sha256")
        if source:
            out[source] = manifest.with_name(manifest.name[: -len(".manifest.json")])
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--archive", type=Path, default=Path("data", "runs", "fidelity"))
    parser.add_argument("--policies", type=Path, default=Path("data", "checkpoints"))
    parser.add_argument("--tasks", nargs="+", default=None, help="only runs whose folder starts with one of these")
    args = parser.parse_args()
    torch.set_num_threads(1)
    command = "python -m benchmarks.final_test_outcomes " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    policies = policies_by_source(args.policies)
    for cache in sorted(args.archive.glob(f"*/{FINAL_TEST_NAME}")):
        run = cache.parent
        if args.tasks and not any(run.name.startswith(t + "_") for t in args.tasks):
            continue
        test = json.loads(cache.read_text())
        if "successes" in test:
            print(f"{run.name}: has its outcomes")
            continue
        policy = policies.get(test.get("checkpoint_sha256"))
        if policy is None:
            print(f"{run.name}: no shipped policy of its checkpoint; left without outcomes")
            continue
        start = time.perf_counter()
        done = add_test_outcomes(run, policy, command)
        print(f"{run.name}: {sum(done['successes'])}/{len(done['successes'])} from {policy.name}, "
              f"rate as recorded ({done['success_rate']}), {time.perf_counter() - start:.0f} s", flush=True)


if __name__ == "__main__":
    main()
