"""The four parts of a run's configuration, as documented dataclasses: ``EnvConfig`` (which task, what the actor
sees), ``AgentConfig`` (networks, losses, optimisers, exploration), ``ReplayConfig`` (buffer, priorities, n-step,
demo reward, HER) and ``TrainConfig`` (the loop).

Every field carries a comment with its meaning, unit and allowed range; ``__post_init__`` checks the range and
raises ``ValueError`` with one sentence naming the bad value and what is allowed (``reject``). The allowed values
of the env fields are ``envs.OBS_MODES`` and ``envs.ACTION_DIMS``. This module sits just above ``envs`` and below
everything else: the agent (``algo``) reads its ``AgentConfig`` and ``ReplayConfig`` from here. A whole run, a
method's preset and its ablations are ``ddpgfd_core.presets`` (``RunConfig``, ``make_config``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from ddpgfd_core.envs import ACTION_DIMS, KUKA_ENV_IDS, OBS_MODES, TOY_ENV_IDS

DEMO_REWARDS = ("all_ones", "sparse_last", "env", "sparse_cut")
"""The demo reward rules (``replay.relabel_demo_rewards``; ``replay.DEMO_REWARD_RULES`` is this tuple)."""
EXPLORATION = ("gaussian", "ou")
ACTOR_INPUTS = ("full_state", "robot_goal", "robot")
"""What a pixel actor sees beside the image (``AgentConfig.actor_inputs``)."""
ENCODERS = ("end_to_end", "frozen")
"""How a pixel actor's CNN is trained (``AgentConfig.encoder``)."""
MAX_SEED = 2**32 - 1
"""Largest run seed (numpy and torch take it as it is)."""


def reject(name: str, value: Any, allowed: str) -> None:
    raise ValueError(f"{name}={value!r} is not allowed; {allowed}.")


def _int_at_least(name: str, value: Any, low: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        reject(name, value, f"use an integer >= {low}")


def _num_in(name: str, value: Any, low: float, high: float, low_open: bool = False, high_open: bool = False) -> None:
    """``value`` is a finite number in the interval (an infinite ``high`` only means "no upper bound")."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if ok and not math.isfinite(value):
        bound = f"{'>' if low_open else '>='} {low}" if math.isinf(high) else \
            f"in {'(' if low_open else '['}{low}, {high}{')' if high_open else ']'}"
        reject(name, value, f"use a finite number {bound}")
    if ok:
        ok = (value > low if low_open else value >= low) and (value < high if high_open else value <= high)
    if not ok:
        lo = "(" if low_open else "["
        hi = ")" if high_open else "]"
        reject(name, value, f"use a number in {lo}{low}, {high}{hi}")


def check_choice(name: str, value: Any, options: tuple[str, ...]) -> None:
    if value not in options:
        reject(name, value, "use one of " + ", ".join(repr(o) for o in options))


@dataclass
class EnvConfig:
    """Which environment, and what the actor sees."""

    task: str = "pick_and_place"
    """Task name: a key of ``ddpgfd_core.envs.KUKA_ENV_IDS`` or ``TOY_ENV_IDS`` (e.g. ``point_reach``)."""
    obs: str = "state"
    """``"state"``: MLP actor on ``state`` (the default everywhere); ``"pixels"``: CNN actor on the RGB image + robot
    low-dim ``observation`` (the paper's actor)."""
    action_dims: int = 5
    """Action dimensions: 4 = (x, y, z, gripper), 5 = (x, y, z, rz, gripper); PointReach uses the first 2."""
    image_size: int = 64
    """Side of the square camera image, pixels, 8-256 (pixel mode only)."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Extra keyword arguments for ``gymnasium.make`` (e.g. ``{"horizon": 30}`` for PointReach)."""

    def __post_init__(self) -> None:
        tasks = tuple(KUKA_ENV_IDS) + tuple(TOY_ENV_IDS)
        check_choice("task", self.task, tasks)
        check_choice("obs", self.obs, OBS_MODES)
        _int_at_least("action_dims", self.action_dims, 2)
        if self.task in KUKA_ENV_IDS and self.action_dims not in ACTION_DIMS:
            reject("action_dims", self.action_dims, "the Kuka tasks take 4 or 5")
        _int_at_least("image_size", self.image_size, 8)
        if self.image_size > 256:
            reject("image_size", self.image_size, "use an integer in [8, 256]")
        if not isinstance(self.env_kwargs, dict):
            reject("env_kwargs", self.env_kwargs, "use a dict of keyword arguments")

    @property
    def env_id(self) -> str:
        """The gymnasium id of ``task``."""
        return {**KUKA_ENV_IDS, **TOY_ENV_IDS}[self.task]

    def make_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for ``gymnasium.make(self.env_id, ...)``."""
        kw: dict[str, Any] = {"action_dims": self.action_dims, "obs_mode": self.obs}
        if self.obs == "pixels":
            kw["image_size"] = self.image_size
        kw.update(self.env_kwargs)
        return kw


@dataclass
class AgentConfig:
    """Networks, losses, optimisers and exploration of the DDPG-from-demonstrations agent."""

    # --- networks ---
    actor_hidden: tuple[int, ...] = (256, 256, 256)
    """Hidden widths of the actor's MLP head (state actor: on ``state``; pixel actor: after the fusion), each >= 1."""
    critic_hidden: tuple[int, ...] = (256, 256, 256, 256)
    """Hidden widths of each critic MLP on (state, action), each >= 1 (Rainbow-DDPG: 4 x 256)."""
    conv_layers: int = 4
    """Pixel actor: number of 3x3 stride-2 conv layers, 1-8."""
    conv_filters: int = 32
    """Pixel actor: filters per conv layer, >= 1."""
    image_dense: int = 256
    """Pixel actor: width of the dense layer after the convs, >= 1."""
    obs_hidden: int = 64
    """Pixel actor: width of the MLP on the robot low-dim ``observation``, >= 1."""
    normalize_obs: bool = True
    """Standardise the low-dim inputs (``state``, ``observation``) with running mean/std, clipped to +-5."""
    twin_critics: bool = True
    """Two critics, targets from the min of the two target critics (TD3); False = one critic (DDPG)."""

    # --- returns and targets ---
    gamma: float = 0.98
    """Discount per env step, in (0, 1). Feasible Q range for rewards in {0, 1}: [0, 1/(1-gamma)]."""
    tau: float = 0.01
    """Polyak rate of the target networks per target update, in (0, 1]: target <- (1-tau) target + tau online."""
    clip_targets: bool = True
    """Clip critic targets to the feasible return range [0, 1/(1-gamma)] (rewards in {0, 1})."""
    target_noise: float = 0.0
    """TD3 target-policy smoothing: std of Gaussian noise on target actions, >= 0 (0 = off)."""
    target_noise_clip: float = 0.5
    """Clip of the target-policy smoothing noise, >= 0."""
    policy_average_tau: float = 0.0
    """0 = every action comes from the online actor. In (0, 1]: the agent also keeps a slow Polyak average of the
    actor (average <- (1 - rate) average + rate actor after each actor step) and takes its *deterministic*
    actions from it -- periodic evaluations, final tests, exported policies -- while exploring with the online
    actor. A candidate against the 20-45 point swings of the deterministic policy between evaluations (switch
    ``avg_policy``, rate 0.001: a memory of about 1000 actor steps, 4000 env steps at the presets' rates)."""
    policy_delay: int = 2
    """Critic updates per actor (and target) update, >= 1."""

    # --- losses ---
    lambda_n: float = 0.5
    """Weight of the n-step TD loss beside the 1-step one, >= 0 (0 = 1-step only)."""
    critic_l2: float = 1e-4
    """L2 weight decay of the critic weights (not biases), added to the critic loss, >= 0."""
    lambda_q: float = 1.0
    """Weight of the policy term -Q1(s, pi(s)) in the actor loss, >= 0."""
    lambda_bc: float = 5.0
    """Weight of the behaviour-cloning loss on demo samples (Eq. 6), >= 0 (0 = off)."""
    q_filter: bool = True
    """Apply BC only where Q1(s, a_D) > Q1(s, pi(s)) (the Q-filter of Eq. 6)."""
    lambda_det: float = 100.0
    """Weight of the detection loss (squared position error, metres^2), >= 0; pixel actor only."""
    lambda_action_l2: float = 0.0
    """Weight of the action magnitude penalty mean(pi(s)^2) (Nair et al.), >= 0."""
    lr_actor: float = 1e-4
    """Adam learning rate of the actor, in (0, 1)."""
    lr_critic: float = 1e-3
    """Adam learning rate of the critics, in (0, 1)."""
    detection_lr: float = 1e-3
    """Adam learning rate of the detection pre-training steps (the actor's optimiser, at this rate for those steps
    only), in (0, 1). At ``lr_actor`` = 1e-4, 2000 steps left the held-out object error at 5 cm."""
    grad_clip: float = 0.0
    """Max global gradient norm per network, >= 0 (0 = no clipping)."""
    bf16: bool = False
    """Run the forward passes under ``torch.autocast("cpu", torch.bfloat16)`` (faster on AMX/AVX512-bf16 CPUs).
    Off by default: the one bf16 state run (critics in bf16) reached 45 % where fp32 runs reached 65-77 %."""
    bf16_encoder: bool | None = None
    """Pixel actor only: run its conv layers under bf16 autocast, everything after them (the dense layers, the
    detection head, the critics) in float32. None (the default) = on where this CPU multiplies bf16 in hardware
    (``machine.native_bf16``: AVX512-bf16 or AMX), off elsewhere, resolved when the config is made so that the
    stored config says what the run did. Measured (``benchmarks/update_speed.py``), a pixel update of batch 64: on
    an AVX512-bf16 CPU 77-83 ms in float32 and 41-43 ms with bf16 convs; on an AVX2-only CPU 60 ms in float32 and
    511 ms with bf16 convs (emulated), so a fixed True would make pixel runs 8x slower on most laptops."""

    compile_networks: bool = False
    """Replace the methods of the actor, the critics and their targets that an update calls by their
    ``torch.compile``d versions (inductor; needs a C++ compiler; the first updates of each batch shape compile, tens
    of seconds). Measured side by side (``benchmarks/compile_trial.py``, ``data/results/compile_trial.json``): the
    64 x 64 pixel update of batch 64 about 1.5x faster, the state update unchanged; off by default (CI and the
    book stay eager)."""

    # --- priorities (the paper: p_i = delta_i^2 + lambda |grad_a Q(s_i, a_i)|^2 + eps (+ eps_D for demos)) ---
    priority_lambda: float = 1.0
    """lambda: weight of |grad_a Q1(s_i, a_i)|^2 in the priority, >= 0 (0 skips that gradient)."""
    priority_eps: float = 1e-6
    """eps: priority floor for every transition, > 0."""
    priority_eps_demo: float = 0.1
    """eps_D: priority bonus of demo transitions, >= 0."""

    # --- exploration ---
    exploration: str = "gaussian"
    """Action noise: ``"gaussian"`` (independent per step) or ``"ou"`` (Ornstein-Uhlenbeck, Eq. 5's N_t)."""
    noise_sigma: float = 0.2
    """Noise std in action units (actions lie in [-1, 1]), >= 0."""
    ou_theta: float = 0.15
    """OU mean-reversion rate per step, in (0, 1]."""
    random_eps: float = 0.0
    """Probability of a uniformly random action instead of the noisy policy, in [0, 1]."""
    actor_inputs: str = "full_state"
    """Pixel actor only: the numbers it sees beside the RGB image (``ACTOR_INPUTS``). The paper reads three ways.
    Section 3.2: "The input of the actor network includes RGB image and full low dimensional state, while the twin
    critic networks only receive the full-low dimensional state": ``"full_state"`` (the default), the image + the
    critics' whole ``state`` (robot, object, goal). Section 4.1: "the states of environment, such as robot arm
    state, gripper state, goal position can be obtained by corresponding api function": ``"robot_goal"``, the image
    + the robot's 15 numbers + ``desired_goal``, the object found in the image (what Pinto et al.'s AAC actor gets).
    Section 1: "The input of the policy is only RGB image and auxiliary low-dimensional information (joint angles,
    gripper state, etc)": ``"robot"``, the image + the robot's numbers, object and goal both from the image.
    The default by the method section's words and by measurement (``benchmarks/perceived_state_probe.py``, the
    README's perceived-state table): the shipped state policy, told the positions a pixel run's detection head
    reads off the frames of new episodes in place of the true ones, loses most of its successes when told the
    object's or the goal's and nearly all when told both, also with a head trained on scenes of the scripted
    demonstrator, whose errors are half as large (the goal is a marker 3 px wide at 64 px; success needs 3 cm).
    Only the full state leaves a pixel actor what the task needs; the other readings stay runnable. Hindsight
    relabelling (HER with pixels) needs the goal among the numbers: ``"full_state"`` or ``"robot_goal"``. The
    state actor sees ``state`` whatever this says."""
    encoder: str = "end_to_end"
    """Pixel actor only: how its CNN is trained (``ENCODERS``). ``"end_to_end"`` (the paper): by every actor loss
    (policy, BC and detection) at every actor step, images in the replay buffer. ``"frozen"``: by the detection
    pre-training alone (``TrainConfig.detection_pretrain_steps`` > 0), then fixed; the replay buffer keeps each
    frame's ``image_dense`` features (1 KB) instead of its image (12 KB at 64 px), and an update runs no CNN, so a
    pixel update costs about what a state update does. The detection head keeps learning on the fixed features
    (its errors are still logged). Measured in the encoder's gradients of the end-to-end pixel run after
    pre-training (``detection_probe.json``): policy 1.6e-7, BC 1.3e-3, detection 8.6, i.e. the end-to-end encoder
    is trained almost only by the detection loss anyway."""

    def __post_init__(self) -> None:
        if self.bf16_encoder is None:  # resolved here, so the stored config records the choice
            from ddpgfd_core.machine import native_bf16

            self.bf16_encoder = native_bf16()
        for name in ("actor_hidden", "critic_hidden"):
            if not isinstance(getattr(self, name), (list, tuple)):
                reject(name, getattr(self, name), "use a non-empty tuple of integers >= 1")
        self.actor_hidden = tuple(self.actor_hidden)
        self.critic_hidden = tuple(self.critic_hidden)
        for name in ("actor_hidden", "critic_hidden"):
            widths = getattr(self, name)
            if len(widths) == 0 or any(isinstance(w, bool) or not isinstance(w, int) or w < 1 for w in widths):
                reject(name, widths, "use a non-empty tuple of integers >= 1")
        _int_at_least("conv_layers", self.conv_layers, 1)
        if self.conv_layers > 8:
            reject("conv_layers", self.conv_layers, "use an integer in [1, 8]")
        for name in ("conv_filters", "image_dense", "obs_hidden", "policy_delay"):
            _int_at_least(name, getattr(self, name), 1)
        _num_in("gamma", self.gamma, 0.0, 1.0, low_open=True, high_open=True)
        _num_in("tau", self.tau, 0.0, 1.0, low_open=True)
        _num_in("policy_average_tau", self.policy_average_tau, 0.0, 1.0)
        for name in ("lr_actor", "lr_critic", "detection_lr"):
            _num_in(name, getattr(self, name), 0.0, 1.0, low_open=True, high_open=True)
        for name in (
            "target_noise", "target_noise_clip", "lambda_n", "critic_l2", "lambda_q", "lambda_bc", "lambda_det",
            "lambda_action_l2", "grad_clip", "priority_lambda", "priority_eps_demo", "noise_sigma",
        ):
            _num_in(name, getattr(self, name), 0.0, float("inf"))
        _num_in("priority_eps", self.priority_eps, 0.0, float("inf"), low_open=True)
        check_choice("exploration", self.exploration, EXPLORATION)
        _num_in("ou_theta", self.ou_theta, 0.0, 1.0, low_open=True)
        _num_in("random_eps", self.random_eps, 0.0, 1.0)
        check_choice("actor_inputs", self.actor_inputs, ACTOR_INPUTS)
        check_choice("encoder", self.encoder, ENCODERS)
        for name in ("normalize_obs", "twin_critics", "clip_targets", "q_filter", "bf16", "bf16_encoder",
                     "compile_networks"):
            if not isinstance(getattr(self, name), bool):
                reject(name, getattr(self, name), "use True or False")


@dataclass
class ReplayConfig:
    """Prioritized replay with a demo region, n-step returns, demo reward relabelling and HER."""

    capacity: int = 0
    """Agent-region size in stored observations (one per env step plus one per episode), >= 0; demos get their own
    region. 0 (the default) = ``whole_run_capacity``: for state runs every transition of the run (nothing is ever
    overwritten), for pixel runs ``PIXEL_CAPACITY``. Measured: with the last 5e4 transitions only (Rainbow-DDPG's
    size; ablation ``small_buffer``), every stacking seed peaked at 80-95 % before 1e5 env steps and then fell
    27-53 points once the early demo-state-start episodes were overwritten (``buffer_demo_start``); keeping the
    whole run held the peak (final tests pick 94-99 %, stack 82-99 %, 2 seeds each). Nair et al. keep 1e6."""
    prioritized: bool = True
    """Sample by priority (sum tree); False = uniform sampling, weights all 1."""
    alpha: float = 0.8
    """Priority exponent: P(i) = p_i^alpha / sum_k p_k^alpha, in [0, 1]."""
    beta0: float = 0.4
    """Initial importance-sampling exponent, in [0, 1]; annealed linearly to ``beta_end`` over ``beta_steps``."""
    beta_end: float = 0.4
    """Final importance-sampling exponent, in [0, 1]. Default 0.4 = ``beta0`` (constant, Rainbow-DDPG's value):
    annealed to 1 over a 2e5-step run, the batch's effective sample size fell from about 56 to about 30 of 64
    (``benchmarks/fidelity_probe.py``), and part of the logged critic loss's fall was beta rising, not learning.
    ``beta_end=1`` (ablation ``beta_to_1``) is the textbook PER schedule."""
    beta_steps: int = 0
    """Env steps over which beta reaches ``beta_end``, >= 0 (0 = the run's ``steps``)."""
    demo_fraction: float = 0.25
    """Share of every batch drawn from the demo region, in [0, 1]: ``round(f * batch_size)`` demo rows, each region
    sampled by its own priorities with importance weights inside the region (``replay.py``). 0 = the paper's
    single sum tree over demos and agent (ablation ``no_demo_share``), under which the |grad_a Q|^2 term
    outgrows eps_D and the demo share of a batch of 64 fell from 29 % to 3 % by 5e4 steps, and BC with it.
    0.25 keeps the share that run had while its curve rose (29 % in its first 1e4 steps); Nair et al. use 12.5 %
    (128 of 1024), RLPD 50 %."""
    n_step: int = 10
    """n of the n-step return (bootstrapped with gamma^n), >= 1; 1 makes the n-step term equal the 1-step one."""
    demo_reward: str = "all_ones"
    """Demo relabelling: ``all_ones`` (the paper: every step of a successful demo rewarded 1), ``env`` (the rewards
    the env paid when the demo was recorded: Eq. 8; ``rainbow_ddpg``'s fair Eq. 7, see the module docstring),
    ``sparse_last`` (Eq. 7 read literally: 1 only at a successful demo's last step) or ``sparse_cut`` (Eq. 7 as
    Rainbow-DDPG's code applies it: the demo cut at its first success, that step rewarded 1 and terminal)."""
    her_k: int = 0
    """HER ``future`` relabelling ratio k (a fraction k/(k+1) of agent samples get a future goal), >= 0; 0 = off."""

    def __post_init__(self) -> None:
        _int_at_least("capacity", self.capacity, 0)
        if not isinstance(self.prioritized, bool):
            reject("prioritized", self.prioritized, "use True or False")
        _num_in("alpha", self.alpha, 0.0, 1.0)
        _num_in("beta0", self.beta0, 0.0, 1.0)
        _num_in("beta_end", self.beta_end, 0.0, 1.0)
        _int_at_least("beta_steps", self.beta_steps, 0)
        _num_in("demo_fraction", self.demo_fraction, 0.0, 1.0)
        _int_at_least("n_step", self.n_step, 1)
        check_choice("demo_reward", self.demo_reward, DEMO_REWARDS)
        _int_at_least("her_k", self.her_k, 0)


@dataclass
class TrainConfig:
    """The training loop: lengths, schedules, demos, evaluation and checkpoints."""

    steps: int = 1_000_000
    """Env steps to train for (agent steps; replaying a demo prefix does not count), >= 1."""
    seed: int = 0
    """Seed of every generator of the run (networks, noise, replay sampling, training-episode seeds), >= 0."""
    batch_size: int = 64
    """Transitions per gradient update, >= 1."""
    updates_per_step: float = 0.5
    """Gradient updates per env step, > 0 (fractions accumulate: 0.5 = one update every 2 steps)."""
    learning_starts: int = 1000
    """Env steps before the first update when there are no demos, >= 0 (with demos, updates start at once)."""
    random_steps: int = 0
    """Env steps of uniformly random actions at the start, >= 0."""
    pretrain_steps: int = 2000
    """Gradient updates on demo transitions only, before any env step, >= 0."""
    detection_pretrain_steps: int = 2000
    """Pixel actor with a detection loss (``lambda_det`` > 0) only: Adam steps of its encoder and detection head
    alone, before any other update, on frames whose object, gripper and goal positions the simulator gives for
    free (the demo frames and ``detection_scenes`` fresh scenes), >= 0. Without it the head
    reached 1.6 cm / 2.3 cm (object / goal) mean errors only late in a 2.5e5-step run."""
    detection_scenes: int = 400
    """Fresh scenes (reset with seeds of their own) added to the demo frames for detection pre-training, >= 0: each
    gives its first frame and those after ``detection_scene_steps`` uniformly random actions. Many short scenes
    rather than a few long episodes: the goal and the object move only between scenes, and with the 20 demos' and
    20 random episodes' 40 goals the head learned the goal to only 12 cm on held-out frames."""
    detection_scene_steps: int = 5
    """Random actions per detection scene, >= 0."""
    detection_demonstrator_scenes: int = 0
    """Fresh scenes (Kuka tasks only) that the scripted demonstrator plays to their end, every frame of which is
    added, with the simulator's positions, to the frames of detection pre-training, >= 0. Their actions and rewards
    go nowhere (no transition reaches the replay buffer, and the run's demos stay ``demo_episodes``): they show the
    head the object lifted and carried and the gripper over the whole workspace, which neither the 20 demo scenes
    nor the few random actions of ``detection_scenes`` show often. Measured by
    ``benchmarks/perceived_state_probe.py`` on frames of new episodes (held-out errors, state policy told the
    head's positions)."""
    demo_episodes: int = 20
    """Demo episodes to load (the first ones; 0 = no demos), >= 0."""
    demo_path: str = ""
    """Demo file for the Kuka tasks (``ddpgfd_core.run.demos.load_demos``); PointReach records scripted demos."""
    drop_failed_demos: bool = True
    """Leave unsuccessful demo episodes out of the buffer (as Rainbow-DDPG does)."""
    demo_reset_start: float = 0.0
    """Probability that a training episode starts from a demo state, at step 0, in [0, 1]."""
    demo_reset_end: float = 0.0
    """That probability after ``demo_reset_steps`` env steps (linear anneal), in [0, 1]."""
    demo_reset_steps: int = 40_000
    """Env steps over which the demo-reset probability anneals, >= 1. A fixed length, not the run's budget:
    Rainbow-DDPG anneals over the first fifth of its 1e6 steps; stretched over a whole 2e5-step run, about half of
    all episodes started in the 20 demo scenes (ablation ``old_resets``: 200,000 and resets anywhere)."""
    demo_reset_before_success: bool = True
    """Start a demo reset only before the demo first reached its goal, at least ``demo_reset_margin`` steps before:
    the prefix length is uniform in [0, t_s - margin] where a_{t_s} is the demo's first rewarded action. False: in
    [0, T) as before, so that many resets started with the object already at its goal."""
    demo_reset_margin: int = 5
    """Steps a demo reset keeps clear of the demo's first success (see above), >= 0."""
    eval_every: int = 10_000
    """Env steps between evaluations (and metrics lines), >= 1."""
    eval_episodes: int = 10
    """Episodes per evaluation, deterministic policy, on evaluation seeds disjoint from training seeds, >= 1."""
    checkpoint_every: int = 50_000
    """Env steps between checkpoints, >= 1 (one is also written at the end and on Ctrl-C)."""
    checkpoint_minutes: float = 20.0
    """Also write a checkpoint once this many minutes of wall clock have passed since the last one (>= 0; 0: by
    ``checkpoint_every`` only), so that a killed run (a session's end, a lost machine) loses at most this much
    training, however slowly it steps: a pixel run on a CPU needs about an hour for 50,000 steps. Saving has no
    effect on what the run learns."""
    progress: bool = True
    """Show a tqdm progress bar."""

    def __post_init__(self) -> None:
        for name, low in (
            ("steps", 1), ("seed", 0), ("batch_size", 1), ("learning_starts", 0), ("random_steps", 0),
            ("pretrain_steps", 0), ("detection_pretrain_steps", 0), ("detection_scenes", 0), ("detection_scene_steps", 0),
            ("detection_demonstrator_scenes", 0),
            ("demo_episodes", 0), ("demo_reset_steps", 1), ("demo_reset_margin", 0),
            ("eval_every", 1),
            ("eval_episodes", 1), ("checkpoint_every", 1),
        ):
            _int_at_least(name, getattr(self, name), low)
        if self.seed > MAX_SEED:
            reject("seed", self.seed, f"use an integer in [0, {MAX_SEED}]")
        _num_in("updates_per_step", self.updates_per_step, 0.0, 1000.0, low_open=True)
        _num_in("checkpoint_minutes", self.checkpoint_minutes, 0.0, 1e6)
        _num_in("demo_reset_start", self.demo_reset_start, 0.0, 1.0)
        _num_in("demo_reset_end", self.demo_reset_end, 0.0, 1.0)
        if not isinstance(self.demo_path, str):
            reject("demo_path", self.demo_path, "use a path string")
        for name in ("drop_failed_demos", "progress", "demo_reset_before_success"):
            if not isinstance(getattr(self, name), bool):
                reject(name, getattr(self, name), "use True or False")


__all__ = ["ACTOR_INPUTS", "AgentConfig", "DEMO_REWARDS", "ENCODERS", "EXPLORATION", "EnvConfig", "MAX_SEED", "ReplayConfig",
           "TrainConfig", "check_choice", "reject"]
