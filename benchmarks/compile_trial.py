"""Does ``torch.compile`` speed up the learner on this CPU? A trial, not a default.

Run:  .venv/bin/python -m benchmarks.compile_trial [--seconds 5] [--rounds 3] [--out data/results/compile_trial.json]

The same ``Agent.update`` as ``benchmarks/update_speed.py`` (the paper's update, ``ours``: batch 256, 4 x 256 twin
critics, 10-step targets, |grad_a Q|^2 priorities, BC + Q-filter; and the 64 x 64 pixel update at batch 64), once
eager and once with the methods of the actor, the critics and their targets that the update calls wrapped by
``torch.compile`` (inductor, the default
backend, which writes and builds C++ for the CPU), measured in interleaved rounds so that a change of load hits
both alike. Also recorded: the time of the first compiled update (compilation), whether compilation or any update
raised (the error's first line), and whether the compiled update gives the eager one's losses on the same weights
and batch (the largest relative difference over the first updates).

The project keeps ``torch.compile`` out of training unless this shows a clear gain that holds: see the README's
speed section for the decision and the numbers.
"""

from __future__ import annotations

import argparse
import copy
import os
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from benchmarks.update_speed import ACTION_DIM, BATCH, STATE_DIM, pixel_agent_and_batches, random_replay, timed
from ddpgfd_core.algo.agent import Agent, AgentSpec
from ddpgfd_core.config import AgentConfig

def state_case() -> tuple[Agent, list[Any]]:
    agent = Agent(AgentConfig(), AgentSpec(action_dim=ACTION_DIM, state_dim=STATE_DIM, obs_dim=0, pixels=False),
                  seed=0)
    replay = random_replay(np.random.default_rng(0), prioritized=True)
    batches = [replay.sample(BATCH, 0.4) for _ in range(8)]
    for b in batches:
        b.is_demo[: BATCH // 4] = True
    return agent, batches


def pixel_case() -> tuple[Agent, list[Any]]:
    return pixel_agent_and_batches(AgentConfig(bf16_encoder=True))


def _losses(out: Any) -> np.ndarray:
    """The numbers an update returns (its loss record), as one float array."""
    values = out._asdict().values() if hasattr(out, "_asdict") else (out.values() if isinstance(out, dict) else [])
    return np.array([float(v) for v in values if isinstance(v, (int, float)) or (torch.is_tensor(v) and v.numel() == 1)],
                    dtype=np.float64)


def trial(name: str, make: Callable[[], tuple[Agent, list[Any]]], seconds: float, rounds: int) -> dict[str, Any]:
    eager, batches = make()
    compiled = copy.deepcopy(eager)
    record: dict[str, Any] = {"case": name, "error": None}
    try:
        compiled.compile_networks()
        start = time.perf_counter()
        first_compiled = _losses(compiled.update(batches[0]))
        record["compile_s"] = time.perf_counter() - start
        first_eager = _losses(eager.update(batches[0]))
        diffs = [np.max(np.abs(first_compiled - first_eager) / np.maximum(np.abs(first_eager), 1e-6))
                 if first_eager.size else float("nan")]
        for b in batches[1:4]:
            a, c = _losses(eager.update(b)), _losses(compiled.update(b))
            diffs.append(float(np.max(np.abs(c - a) / np.maximum(np.abs(a), 1e-6))) if a.size else float("nan"))
        record["max_rel_loss_diff_first_updates"] = float(np.nanmax(diffs)) if diffs else None
    except Exception as exc:  # noqa: BLE001 -- the trial reports what failed instead of stopping
        record["error"] = f"{type(exc).__name__}: {str(exc).strip().splitlines()[0] if str(exc).strip() else ''}"
        return record
    samples: dict[str, list[float]] = {"eager": [], "compiled": []}
    for _ in range(rounds):
        for label, agent in (("eager", eager), ("compiled", compiled)):
            i = [0]

            def step(agent: Agent = agent, i: list[int] = i) -> None:
                agent.update(batches[i[0] % len(batches)])
                i[0] += 1

            samples[label].append(timed(step, seconds, warmup=3))
    rates = {k: float(np.median(v)) for k, v in samples.items()}
    record.update(samples_updates_per_s=samples, updates_per_s=rates, speedup=rates["compiled"] / rates["eager"])
    return record


def markdown(results: list[dict[str, Any]], loop: dict[str, Any] | None) -> str:
    """The trial as a Markdown table (what the README shows)."""
    lines = ["| what | eager | torch.compile | speed-up | first compiled call | largest relative loss difference |",
             "|---|---|---|---|---|---|"]
    names = {"state": "state update, batch 256 (ours)", "pixels": "pixel update, batch 64 (ours, bf16 convs)"}
    for r in results:
        if r["error"]:
            lines.append(f"| {names[r['case']]} | | failed: {r['error']} | | | |")
            continue
        rate = r["updates_per_s"]
        lines.append(f"| {names[r['case']]} | {rate['eager']:.1f} updates/s | {rate['compiled']:.1f} updates/s | "
                     f"{r['speedup']:.2f}x | {r['compile_s']:.0f} s | {r['max_rel_loss_diff_first_updates']:.0e} |")
    if loop:
        lines.append(f"| pixel training loop, {loop['steps']} env steps ({loop['task']}) | "
                     f"{loop['eager_env_steps_per_s']:.1f} env steps/s | {loop['compiled_env_steps_per_s']:.1f} env "
                     f"steps/s | {loop['speedup']:.2f}x | included | |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="seconds per measurement (default 5)")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds; medians reported (default 3)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument("--cases", nargs="+", default=["state", "pixels"], choices=["state", "pixels"])
    parser.add_argument("--pixel-loop-steps", type=int, default=0,
                        help="also time the whole pixel training loop, eager and compiled, over this many env steps "
                             "each, the compiled one's compilation included (0 = skip)")
    parser.add_argument("--out", default=os.path.join("data", "results", "compile_trial.json"),
                        help="results JSON ('' = do not write)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    cases = {"state": state_case, "pixels": pixel_case}
    results = []
    for name in args.cases:
        r = trial(name, cases[name], args.seconds, args.rounds)
        results.append(r)
        if r["error"]:
            print(f"{name}: torch.compile failed: {r['error']}")
        else:
            print(f"{name}: eager {r['updates_per_s']['eager']:.1f}, compiled {r['updates_per_s']['compiled']:.1f} "
                  f"updates/s ({r['speedup']:.2f}x); first compiled update {r['compile_s']:.0f} s; largest relative "
                  f"loss difference over 4 updates {r['max_rel_loss_diff_first_updates']:.1e}", flush=True)
    loop = None
    if args.pixel_loop_steps > 0:
        from benchmarks.update_speed import pixel_loop_steps_per_s

        loop = {"steps": args.pixel_loop_steps, "task": "pick_and_place",
                "eager_env_steps_per_s": pixel_loop_steps_per_s(args.pixel_loop_steps),
                "compiled_env_steps_per_s": pixel_loop_steps_per_s(args.pixel_loop_steps, compile_networks=True)}
        loop["speedup"] = loop["compiled_env_steps_per_s"] / loop["eager_env_steps_per_s"]
        print(f"pixel training loop: eager {loop['eager_env_steps_per_s']:.1f}, compiled "
              f"{loop['compiled_env_steps_per_s']:.1f} env steps/s ({loop['speedup']:.2f}x)")
    if args.out:
        from benchmarks.record import provenance, write_json
        from ddpgfd_core.run.runs import git_commit

        load = os.getloadavg()
        write_json(args.out, provenance("compile_trial.py", git_commit(), seconds=args.seconds, rounds=args.rounds,
                                        threads=args.threads, torch=torch.__version__, load_average=list(load),
                                        results=results, pixel_loop=loop,
                                        markdown=markdown(results, loop)))
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
