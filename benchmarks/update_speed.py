"""Gradient updates per second at batch 256 (state mode) beside stable-baselines3 TD3, and loop env steps/s.

Run:  .venv/bin/python -m benchmarks.update_speed [--threads 1] [--seconds 5] [--rounds 3] [--no-sb3] [--out F]

What is measured, all in one process on the same inputs:

1. ``ddpgfd td3-equivalent``: our ``Agent.update`` with SB3 TD3's work per update -- twin critics, actor and
   targets every 2nd update, 1-step targets, no n-step, no priority gradient, no BC; actor and each critic
   3 x 256 (SB3 ``net_arch=[256, 256, 256]``), state 40-D, action 5-D, batch 256, uniform replay.
2. ``ddpgfd ours``: the paper's update (10-step targets, |grad_a Q|^2 priorities, BC + Q-filter, L2), critics
   4 x 256 as in the ``ours`` preset.
3. each of the above under bf16 autocast (``bf16=True``); only meaningful on CPUs with AMX / AVX512-bf16.
4. ``sb3 TD3``: ``TD3.train(gradient_steps=N, batch_size=256)`` on a replay buffer of random transitions.
   stable-baselines3 is not a dependency of the library: the ``bench`` extra pins it (``pip install -e
   '.[bench]'``); without it these rows are left out, with a line saying so. Pass ``--no-sb3`` to skip it.
5. env steps/s of the whole training loop (``Trainer.run`` of ``ours`` in state mode: act, env step, store, 0.5
   updates per step at batch 64, resets to demo states from 20 demos, no pre-training, evaluation off) on ``--task``
   (default ``point_reach``; a Kuka task measures the simulator too), timed from its env step ``LOOP_WARMUP_STEPS``
   to its last (``timed_loop``: not the evaluation a run makes at its budget, nor its last checkpoint).
6. the pixel update (``ours`` pixel actor on 64 x 64 images, batch 64, 10-step targets): milliseconds per update in
   float32 and with the conv encoder under bf16 autocast (``bf16_encoder``), interleaved; the first conv alone on
   128 images (what a target pass feeds it) against what its arithmetic takes at the measured matmul rate; and,
   with ``--pixel-loop-steps`` > 0, env steps/s of the whole training loop on pick-and-place in
   ``--pixel-loop-rounds`` interleaved rounds (median reported) of three learners measured the same way: ``ours``
   with state, ``ours`` with pixels and its encoder trained end to end (the default ``bf16_encoder``: bf16 convs
   where the CPU multiplies bf16 in hardware, ``record.native_bf16``), and ``ours`` with pixels and a frozen
   encoder (``encoder="frozen"``: features in the buffer, no CNN in an update).
7. this machine's arithmetic limit measured by the same script: GFLOP/s of a 256 x 256 x 256 matmul in float32 and
   under bf16 autocast, one thread, so each learner's distance to the limit shows.
8. the arithmetic of one update of each learner (``flops_per_call``: the matrix products of its forward and backward
   passes, counted by ``torch.utils.flop_counter``): GFLOP per update, the GFLOP/s its rate does, that rate's share
   of the matmul limit of its precision, and the updates/s the limit would allow. A learner that does twice the
   arithmetic per update cannot reach the other's rate at the same share of the limit.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import tempfile
import time
from typing import Callable

import gymnasium as gym
import numpy as np
import torch

from ddpgfd_core.algo.agent import Agent, AgentSpec  # noqa: E402
from ddpgfd_core.config import AgentConfig  # noqa: E402
from ddpgfd_core.presets import make_config
from ddpgfd_core.algo.replay import Episode, PrioritizedReplay  # noqa: E402

STATE_DIM, ACTION_DIM, BATCH = 40, 5, 256
SB3_VERSION = "2.9.2"


def timed(step: Callable[[], None], seconds: float, warmup: int = 5) -> float:
    """Calls per second of ``step`` over about ``seconds`` of wall time (after ``warmup`` calls)."""
    for _ in range(warmup):
        step()
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        step()
        n += 1
    return n / (time.perf_counter() - start)


def random_replay(rng: np.random.Generator, n: int = 20_000, prioritized: bool = False) -> PrioritizedReplay:
    replay = PrioritizedReplay(n + 100, 0.98, rng, ("state",), n_step=10, prioritized=prioritized)
    t = 50
    for _ in range(n // (t + 1)):
        replay.add_episode(Episode(
            obs={"state": rng.standard_normal((t + 1, STATE_DIM)).astype(np.float32)},
            actions=rng.uniform(-1, 1, (t, ACTION_DIM)).astype(np.float32),
            rewards=(rng.random(t) < 0.1).astype(np.float32)))
    return replay


def ours_update_step(config: AgentConfig, demo_fraction: float = 0.0) -> Callable[[], None]:
    """One ``Agent.update`` per call under ``config`` on batches of ``BATCH`` from a buffer of random episodes, the
    first ``demo_fraction`` of each batch's rows marked as demos so that BC and the Q-filter do their work."""
    spec = AgentSpec(action_dim=ACTION_DIM, state_dim=STATE_DIM, obs_dim=0, pixels=False)
    agent = Agent(config, spec, seed=0)
    rng = np.random.default_rng(0)
    replay = random_replay(rng)
    batches = [replay.sample(BATCH) for _ in range(8)]
    for b in batches:
        b.is_demo[: int(demo_fraction * BATCH)] = True
    i = [0]

    def step() -> None:
        agent.update(batches[i[0] % len(batches)])
        i[0] += 1

    return step


def ours_updates_per_s(config: AgentConfig, seconds: float, demo_fraction: float = 0.0) -> float:
    return timed(ours_update_step(config, demo_fraction), seconds)


def flops_per_call(step: Callable[[], None], calls: int = 2) -> float:
    """Floating-point operations of one call of ``step``, the mean over ``calls`` calls (2 covers the actor's
    every-second-update delay), as ``torch.utils.flop_counter`` counts them: the matrix products of the forward and
    backward passes (2 per multiply-add); the element-wise work (activations, Adam) is not counted."""
    from torch.utils.flop_counter import FlopCounterMode

    step()  # warm: the first call may allocate or build what later calls reuse
    with FlopCounterMode(display=False) as counter:
        for _ in range(calls):
            step()
    return counter.get_total_flops() / calls


def have_sb3() -> bool:
    """stable-baselines3 is importable; else say how to install it (the ``bench`` extra pins it) and go on
    without its rows."""
    try:
        importlib.import_module("stable_baselines3")
        return True
    except ImportError:
        print(f"stable-baselines3 is not installed, so its rows are left out; install it with pip install -e "
              f"'.[bench]' (stable-baselines3=={SB3_VERSION}).")
        return False


class _BoxEnv(gym.Env):
    """A do-nothing env that only defines SB3's observation and action spaces."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (STATE_DIM,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (ACTION_DIM,), np.float32)

    def reset(self, *, seed=None, options=None):
        return np.zeros(STATE_DIM, np.float32), {}

    def step(self, action):
        return np.zeros(STATE_DIM, np.float32), 0.0, False, False, {}


def sb3_td3(rows: int = 20_000):
    """stable-baselines3 TD3 (``net_arch`` 3 x 256, batch ``BATCH``) with ``rows`` random transitions stored, ready
    for ``model.train``."""
    from stable_baselines3 import TD3

    model = TD3("MlpPolicy", _BoxEnv(), batch_size=BATCH, learning_starts=0, buffer_size=rows, seed=0,
                policy_kwargs={"net_arch": [256, 256, 256]}, device="cpu")
    rng = np.random.default_rng(0)
    for _ in range(rows):
        model.replay_buffer.add(rng.standard_normal((1, STATE_DIM)).astype(np.float32),
                                rng.standard_normal((1, STATE_DIM)).astype(np.float32),
                                rng.uniform(-1, 1, (1, ACTION_DIM)).astype(np.float32),
                                np.array([0.0]), np.array([False]), [{}])
    model._setup_learn(total_timesteps=1)
    return model


def sb3_update_step(rows: int = 2_000) -> Callable[[], None]:
    """One stable-baselines3 TD3 gradient step per call (``sb3_td3`` with ``rows`` stored), as ``ours_update_step``
    is one of ours."""
    model = sb3_td3(rows)
    return lambda: model.train(gradient_steps=1, batch_size=BATCH)


def sb3_updates_per_s(seconds: float) -> float:
    model = sb3_td3()
    chunk = 20
    return chunk * timed(lambda: model.train(gradient_steps=chunk, batch_size=BATCH), seconds, warmup=1)


def matmul_gflops(bf16: bool, seconds: float, n: int = 256) -> float:
    """GFLOP/s of an n x n x n matmul (2 n^3 flops), float32 or under bf16 autocast."""
    a, b = torch.randn(n, n), torch.randn(n, n)

    def step() -> None:
        if bf16:
            with torch.autocast("cpu", dtype=torch.bfloat16):
                a @ b
        else:
            a @ b

    return timed(step, seconds) * 2 * n**3 / 1e9


def pixel_agent_and_batches(config: AgentConfig) -> tuple[Agent, list]:
    """The ``ours`` pixel actor under ``config`` (64 x 64 images, 34-D state, 15-D robot observation) and four
    batches of 64 (25 % demo rows) from a buffer of random episodes."""
    spec = AgentSpec(action_dim=ACTION_DIM, state_dim=34, obs_dim=15, pixels=True, image_size=64)
    agent = Agent(config, spec, seed=0)
    rng = np.random.default_rng(0)
    replay = PrioritizedReplay(3000, 0.98, np.random.default_rng(1), spec.obs_keys, n_step=10, demo_fraction=0.25)

    def episode(t: int = 50) -> Episode:
        return Episode(obs={"state": rng.standard_normal((t + 1, 34)).astype(np.float32),
                            "observation": rng.standard_normal((t + 1, 15)).astype(np.float32),
                            "image": rng.integers(0, 255, (t + 1, 64, 64, 3), dtype=np.uint8)},
                       actions=rng.uniform(-1, 1, (t, ACTION_DIM)).astype(np.float32),
                       rewards=np.zeros(t, np.float32), success=True)

    replay.add_demos([episode() for _ in range(5)])
    for _ in range(30):
        replay.add_episode(episode())
    return agent, [replay.sample(64, 0.4) for _ in range(4)]


def pixel_update_ms(bf16_encoder: bool, seconds: float) -> float:
    """Milliseconds per ``Agent.update`` of the ``ours`` pixel actor (64 x 64 images, batch 64, 25 % demo rows)."""
    agent, batches = pixel_agent_and_batches(AgentConfig(bf16_encoder=bf16_encoder))
    i = [0]

    def step() -> None:
        agent.update(batches[i[0] % len(batches)])
        i[0] += 1

    return 1000.0 / timed(step, seconds, warmup=3)


LOOP_WARMUP_STEPS = 100
"""Env steps a loop measurement lets pass before its clock starts (first resets, first updates, allocator warm-up)."""


def loop_rate(summary: dict, marks: dict[int, float], first: int, last: int) -> float:
    """env steps/s of a finished ``Trainer.run`` (its summary) between env steps ``first`` and ``last``, from the
    clock ``marks`` taken after those steps (``timed_loop``). A run stopped by a signal (``Trainer.run`` catches
    SIGINT / SIGTERM and returns early) measured a part, so no number comes."""
    if summary["interrupted"]:
        raise SystemExit(f"the training loop was stopped by signal {summary['signal']} after {summary['env_steps']} "
                         "env steps; nothing is written.")
    return (last - first) / (marks[last] - marks[first])


def timed_loop(config, steps: int) -> tuple[float, "object"]:
    """(env steps/s, trainer) of ``Trainer.run`` for ``config`` over its env steps ``LOOP_WARMUP_STEPS``..``steps``:
    acting, stepping, storing and updating, as a long run spends its time between evaluations. The run's budget
    (``config.train.steps``) is one step past ``steps`` and it stops at ``steps``, so neither the evaluation a run makes when it reaches its
    budget nor the checkpoint it writes when it stops is timed (in a 1500-step pixel measurement those 20
    evaluation episodes were 1000 more env steps)."""
    from ddpgfd_core.run.train import Trainer

    if steps <= LOOP_WARMUP_STEPS:
        raise SystemExit(f"--loop-steps / --pixel-loop-steps {steps} is not allowed; use more than "
                         f"{LOOP_WARMUP_STEPS} (the steps before the clock starts).")
    if config.train.steps != steps + 1:
        raise ValueError(f"config.train.steps is {config.train.steps}; build it with steps + 1 = {steps + 1}.")
    marks: dict[int, float] = {}

    def mark(trainer) -> None:
        if trainer.state.env_steps in (LOOP_WARMUP_STEPS, steps):
            marks[trainer.state.env_steps] = time.perf_counter()

    with tempfile.TemporaryDirectory() as out:
        trainer = Trainer(config, out)
        summary = trainer.run(stop_at=steps, callback=mark)
    return loop_rate(summary, marks, LOOP_WARMUP_STEPS, steps), trainer


def pixel_loop_steps_per_s(steps: int, **overrides: object) -> float:
    """env steps/s of ``Trainer.run`` for ``ours`` with pixels on pick-and-place (default ``bf16_encoder``, 0.5
    updates per step at batch 64, no pre-training, no evaluation), with ``overrides`` of the config. A frozen
    encoder gets one detection pre-training step on the demo frames (it needs one), before the clock starts."""
    frozen = overrides.get("encoder") == "frozen"
    cfg = make_config("ours", task="pick_and_place", obs="pixels", steps=steps + 1, pretrain_steps=0,
                      detection_pretrain_steps=1 if frozen else 0, detection_scenes=0, eval_every=10**9,
                      checkpoint_every=10**9, progress=False, **overrides)
    return timed_loop(cfg, steps)[0]


def first_conv_ms(seconds: float, images: int = 128, size: int = 64, filters: int = 32) -> dict[str, float]:
    """The pixel actor's first conv (3 -> ``filters``, 3x3, stride 2) on ``images`` frames, no gradient: ``conv_ms``
    alone, on the float input as ``PixelActor.encode`` hands it over (channels-last, scaled to [0, 1]);
    ``conv_relu_ms`` with the in-place ReLU after it, as the actor runs it; ``prep_ms`` for that input's conversion
    from uint8 frames; ``gflop`` (the conv's multiply-adds x 2)."""
    from ddpgfd_core.algo.agent import keep_freed_memory_in_heap
    from torch import nn

    keep_freed_memory_in_heap()
    conv = nn.Conv2d(3, filters, 3, stride=2, padding=1)
    layer = nn.Sequential(conv, nn.ReLU(inplace=True))
    frames = torch.randint(0, 256, (images, size, size, 3), dtype=torch.uint8)

    def prep() -> torch.Tensor:
        return frames.permute(0, 3, 1, 2).float().div_(255.0)

    x = prep()

    def run(net) -> Callable[[], None]:
        def step() -> None:
            with torch.no_grad():
                net(x)
        return step

    out = (size + 1) // 2
    return {"conv_ms": 1000.0 / timed(run(conv), seconds), "conv_relu_ms": 1000.0 / timed(run(layer), seconds),
            "prep_ms": 1000.0 / timed(prep, seconds), "gflop": 2.0 * images * filters * out * out * 27 / 1e9}


def loop_steps_per_s(task: str, steps: int) -> tuple[float, float]:
    """(env steps/s of Trainer.run, env steps/s of the bare env with random actions) on ``task``."""
    cfg = make_config("ours", task=task, obs="state", steps=steps + 1, action_dims=5 if task != "point_reach" else 2,
                      pretrain_steps=0, demo_episodes=20, eval_every=10**9,
                      checkpoint_every=10**9, progress=False, batch_size=64, updates_per_step=0.5)
    loop, trainer = timed_loop(cfg, steps)
    env = trainer.env
    env.reset(seed=0)
    rng = np.random.default_rng(0)

    def env_step() -> None:
        _, _, term, trunc, _ = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        if term or trunc:
            env.reset(seed=int(rng.integers(1 << 30)))

    return loop, timed(env_step, 2.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    parser.add_argument("--seconds", type=float, default=5.0, help="seconds per measurement (default 5)")
    parser.add_argument("--rounds", type=int, default=3,
                        help="interleaved rounds over all learners; the median of each is reported (default 3)")
    parser.add_argument("--no-sb3", action="store_true", help="skip stable-baselines3 TD3")
    parser.add_argument("--task", default="point_reach", help="task for the loop measurement")
    parser.add_argument("--loop-steps", type=int, default=2000, help="env steps for the loop measurement")
    parser.add_argument("--pixel-loop-steps", type=int, default=0,
                        help="env steps of each training-loop measurement on pick-and-place, state and pixels "
                             "(0 = skip; 1500 takes minutes a round)")
    parser.add_argument("--pixel-loop-rounds", type=int, default=3,
                        help="interleaved rounds of those loop measurements; the median is reported (default 3)")
    parser.add_argument("--out", default=os.path.join("data", "results", "update_speed.json"),
                        help="results JSON (default data/results/update_speed.json; '' = do not write)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {args.threads} thread(s), batch {BATCH}, state {STATE_DIM}-D, "
          f"action {ACTION_DIM}-D")

    td3_like = AgentConfig(actor_hidden=(256,) * 3, critic_hidden=(256,) * 3, lambda_n=0.0, priority_lambda=0.0,
                           lambda_bc=0.0, q_filter=False, critic_l2=0.0, lambda_det=0.0, policy_delay=2,
                           target_noise=0.2, lr_actor=1e-3, tau=0.005)
    ours = AgentConfig()
    # name -> (config, demo share of a batch); each learner's step is built the same way for timing and counting
    ddpgfd = {
        "ddpgfd td3-equivalent (3x256, 1-step)": (td3_like, 0.0),
        "ddpgfd td3-equivalent, bf16 autocast": (AgentConfig(**{**td3_like.__dict__, "bf16": True}), 0.0),
        "ddpgfd ours (4x256 critics, 10-step, grad prio, BC)": (ours, 0.25),
        "ddpgfd ours, bf16 autocast": (AgentConfig(**{**ours.__dict__, "bf16": True}), 0.25),
    }
    learners: dict[str, Callable[[], float]] = {
        name: (lambda c=c, f=f: ours_updates_per_s(c, args.seconds, f)) for name, (c, f) in ddpgfd.items()}
    counted: dict[str, Callable[[], Callable[[], None]]] = {
        name: (lambda c=c, f=f: ours_update_step(c, f)) for name, (c, f) in ddpgfd.items()}
    bf16_learners = {name for name, (c, _) in ddpgfd.items() if c.bf16}
    sb3_name = f"stable-baselines3 {SB3_VERSION} TD3 (3x256)"
    if not args.no_sb3 and have_sb3():
        learners[sb3_name] = lambda: sb3_updates_per_s(args.seconds)
        counted[sb3_name] = sb3_update_step
    # interleaved rounds, so that a change of load on the machine hits every learner alike
    samples: dict[str, list[float]] = {name: [] for name in learners}
    for r in range(args.rounds):
        for name, measure in learners.items():
            samples[name].append(measure())
            print(f"round {r + 1}/{args.rounds}  {name:55s} {samples[name][-1]:8.1f} updates/s", flush=True)
    rates = {name: float(np.median(v)) for name, v in samples.items()}
    print(f"\n{'learner (median of rounds)':55s} {'updates/s':>10s} {'x SB3':>7s}")
    sb3 = rates.get(sb3_name)
    for name, rate in rates.items():
        ratio = f"{rate / sb3:7.2f}" if sb3 else "      -"
        print(f"{name:55s} {rate:10.1f} {ratio}")
    limits = {"matmul_fp32_gflops": matmul_gflops(False, 2.0), "matmul_bf16_gflops": matmul_gflops(True, 2.0)}
    print(f"\nmatmul 256^3, one thread: {limits['matmul_fp32_gflops']:.0f} GFLOP/s float32, "
          f"{limits['matmul_bf16_gflops']:.0f} GFLOP/s bf16 autocast")
    # the arithmetic of one update, so each rate reads against the limit: GFLOP/s done, its share of the matmul
    # limit of the learner's precision, and the updates/s that limit would allow
    work = {}
    for name, build in counted.items():
        gflop = flops_per_call(build()) / 1e9
        limit = limits["matmul_bf16_gflops" if name in bf16_learners else "matmul_fp32_gflops"]
        work[name] = {"gflop_per_update": gflop, "gflops": gflop * rates[name], "limit_gflops": limit,
                      "share_of_limit": gflop * rates[name] / limit, "updates_per_s_at_limit": limit / gflop}
        print(f"{name:55s} {gflop:6.3f} GFLOP/update, {work[name]['gflops']:5.1f} GFLOP/s = "
              f"{100 * work[name]['share_of_limit']:3.0f} % of the limit ({work[name]['updates_per_s_at_limit']:.0f} "
              f"updates/s there)")
    pixel: dict[str, list[float]] = {"fp32": [], "bf16_encoder": []}
    for _ in range(args.rounds):
        for name, flag in (("fp32", False), ("bf16_encoder", True)):
            pixel[name].append(pixel_update_ms(flag, args.seconds))
    pixel_ms = {k: float(np.median(v)) for k, v in pixel.items()}
    print(f"pixel update (batch 64): {pixel_ms['fp32']:.1f} ms float32, {pixel_ms['bf16_encoder']:.1f} ms with bf16 "
          f"convs ({pixel_ms['fp32'] / pixel_ms['bf16_encoder']:.2f}x)")
    first_conv = first_conv_ms(args.seconds)
    first_conv["ms_at_matmul_rate"] = first_conv["gflop"] / limits["matmul_fp32_gflops"] * 1e3
    first_conv["x_arithmetic"] = first_conv["conv_ms"] / first_conv["ms_at_matmul_rate"]
    print(f"first conv on 128 images of 64 px: {first_conv['conv_ms']:.2f} ms, {first_conv['x_arithmetic']:.1f}x "
          f"what its {first_conv['gflop']:.3f} GFLOP take at the matmul rate; with its ReLU "
          f"{first_conv['conv_relu_ms']:.2f} ms; uint8 -> float input {first_conv['prep_ms']:.2f} ms")
    loop_convs = "bf16" if AgentConfig().bf16_encoder else "float32"  # the default the loop ran with
    loops: dict[str, list[float]] = {}
    if args.pixel_loop_steps > 0:
        learners_loop = {
            "state": lambda: loop_steps_per_s("pick_and_place", args.pixel_loop_steps)[0],
            "pixels, end to end": lambda: pixel_loop_steps_per_s(args.pixel_loop_steps),
            "pixels, frozen encoder": lambda: pixel_loop_steps_per_s(args.pixel_loop_steps, encoder="frozen"),
        }
        loops = {name: [] for name in learners_loop}
        for r in range(args.pixel_loop_rounds):
            for name, measure in learners_loop.items():
                loops[name].append(measure())
                print(f"round {r + 1}/{args.pixel_loop_rounds}  training loop on pick_and_place, {name:24s} "
                      f"{loops[name][-1]:6.1f} env steps/s", flush=True)
    loop_median = {name: float(np.median(v)) for name, v in loops.items()}
    pixel_loop = loop_median.get("pixels, end to end")
    if loops:
        for name in ("pixels, end to end", "pixels, frozen encoder"):
            print(f"{name}: {loop_median[name]:.1f} env steps/s = {loop_median[name] / loop_median['state']:.2f}x "
                  f"the state loop ({loop_median['state']:.1f})")
    loop, env_only = loop_steps_per_s(args.task, args.loop_steps)
    print(f"\ntraining loop on {args.task} (ours, state, batch 64, 0.5 updates/step): {loop:.0f} env steps/s; "
          f"bare env with random actions: {env_only:.0f} steps/s")
    if args.out:
        from benchmarks.record import provenance, write_json
        from ddpgfd_core.run.runs import git_commit

        table = ["| learner | updates/s (batch 256) | x SB3 TD3 | GFLOP per update | GFLOP/s (share of the matmul "
                 "limit) | updates/s at the limit |", "|---|---|---|---|---|---|"]
        for name, rate in rates.items():
            w = work[name]
            table.append(f"| {name} | {rate:.1f} | {f'{rate / sb3:.2f}' if sb3 else '-'} | {w['gflop_per_update']:.3f} | "
                         f"{w['gflops']:.1f} ({100 * w['share_of_limit']:.0f} %) | {w['updates_per_s_at_limit']:.0f} |")
        table.append(f"\nmatmul limit (256 x 256 x 256, one thread): {limits['matmul_fp32_gflops']:.0f} GFLOP/s float32, "
                     f"{limits['matmul_bf16_gflops']:.0f} GFLOP/s bf16; pixel update (batch 64): "
                     f"{pixel_ms['fp32']:.1f} ms float32, {pixel_ms['bf16_encoder']:.1f} ms bf16 convs; first conv "
                     f"on 128 images: {first_conv['conv_ms']:.2f} ms, {first_conv['x_arithmetic']:.1f}x its arithmetic at "
                     f"the matmul rate ({first_conv['conv_relu_ms']:.2f} ms with its ReLU); training loop "
                     f"({args.task}, state): {loop:.0f} env steps/s (bare env {env_only:.0f})"
                     + ("" if pixel_loop is None else
                        "; training loop on pick_and_place (median of rounds): " + ", ".join(
                            f"{name} {rate:.1f} env steps/s" for name, rate in loop_median.items())
                        + f" ({loop_convs} convs end to end)"))
        record = provenance(
            "update_speed.py", git_commit(), threads=args.threads, seconds=args.seconds, rounds=args.rounds,
            batch=BATCH, state_dim=STATE_DIM, action_dim=ACTION_DIM, samples=samples, updates_per_s=rates,
            ratio_to_sb3={n: r / sb3 for n, r in rates.items()} if sb3 else None,
            loop={"task": args.task, "env_steps_per_s": loop, "bare_env_steps_per_s": env_only,
                  "steps": args.loop_steps},
            markdown="\n".join(table), work=work, limits=limits, pixel_update_ms_samples=pixel, pixel_update_ms=pixel_ms,
            pixel_loop={"task": "pick_and_place", "env_steps_per_s": pixel_loop, "steps": args.pixel_loop_steps,
                        "convs": loop_convs, "rounds": args.pixel_loop_rounds, "samples": loops,
                        "median_env_steps_per_s": loop_median,
                        "ratio_to_state": {k: v / loop_median["state"] for k, v in loop_median.items()} if loops
                        else None},
            first_conv=first_conv,
        )
        write_json(args.out, record)
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
