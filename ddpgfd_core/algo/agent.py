"""The DDPG-from-demonstrations agent: ``act`` and ``update``.

One ``update(batch)`` is one critic step and, every ``policy_delay`` critic steps, one actor step plus a Polyak
update of both target networks (TD3's delayed updates). What each step optimises is in ``losses.py``; this file
only wires networks, optimisers and those pure functions together.
"""

from __future__ import annotations

import copy
import ctypes
import math
import sys
from contextlib import nullcontext
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from torch import Tensor, nn

from ddpgfd_core import migrate
from ddpgfd_core.algo import losses as L
from ddpgfd_core.config import AgentConfig
from ddpgfd_core.algo.networks import PixelActor, RunningNorm, StateActor, TwinCritic, compile_methods
from ddpgfd_core.algo.replay import Batch, PrioritizedReplay, effective_sample_size


HEAP_MMAP_THRESHOLD = 32 * 1024 * 1024
"""glibc's largest ``M_MMAP_THRESHOLD`` on 64-bit Linux: allocations up to it come from the heap, not ``mmap``."""

HEAP_TRIM_THRESHOLD = 512 * 1024 * 1024
"""Free heap memory glibc may keep at the top of the heap before giving it back to the system (``M_TRIM_THRESHOLD``)."""

_heap_tuned: bool | None = None


def keep_freed_memory_in_heap() -> bool:
    """Ask glibc to serve tensors of up to 32 MB from the heap and to keep freed memory there (a process-wide
    setting, like ``torch.set_flush_denormal``). Returns whether it took effect (False off glibc Linux).

    A pixel update allocates and frees activations of 16 MB (128 images x 32 filters x 32 x 32 floats) many times.
    glibc serves blocks above its mmap threshold with a fresh ``mmap`` and returns them with ``munmap``, so every
    such tensor is zero-filled page by page by the kernel when first written: about 4,000 page faults each. Measured
    (``benchmarks/update_speed.py``, one thread, AVX2 EPYC): a 4-conv ``ours`` pixel update of batch 64 took 78 ms,
    of which the first ReLU and conv over 128 target images took most; with this setting 43 ms, with bit-identical
    results (only where memory comes from changes, not the arithmetic). The cost: up to ``HEAP_TRIM_THRESHOLD`` of
    freed memory stays with the process instead of going back to the system."""
    global _heap_tuned
    if _heap_tuned is None:
        _heap_tuned = False
        if sys.platform.startswith("linux"):
            try:
                mallopt = ctypes.CDLL(None).mallopt
            except (OSError, AttributeError):  # not glibc (musl has no mallopt symbol to call)
                return False
            mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
            m_trim_threshold, m_mmap_threshold = -1, -3  # glibc's <malloc.h> constants
            _heap_tuned = bool(mallopt(m_mmap_threshold, HEAP_MMAP_THRESHOLD)) \
                and bool(mallopt(m_trim_threshold, HEAP_TRIM_THRESHOLD))
    return _heap_tuned


ACTOR_LOW_KEYS: dict[str, tuple[str, ...]] = {
    "full_state": ("state",),
    "robot": ("observation",),
    "robot_goal": ("observation", "desired_goal"),
}
"""The observation keys a pixel actor reads beside its image, for each ``AgentConfig.actor_inputs``."""


@dataclass(frozen=True)
class AgentSpec:
    """Sizes the networks need: ``pixels`` picks the actor; dims are per-sample feature sizes; ``actor_low``: the
    observation keys a pixel actor reads beside its image (``ACTOR_LOW_KEYS[AgentConfig.actor_inputs]``);
    ``goal_dim``: the width of ``desired_goal`` where the actor reads it; ``features`` > 0: the replay buffer keeps
    that many encoder features per frame in place of the image (``AgentConfig.encoder == "frozen"``)."""

    action_dim: int
    state_dim: int
    obs_dim: int
    pixels: bool
    image_size: int = 64
    goal_dim: int = 0
    actor_low: tuple[str, ...] = ("state",)
    features: int = 0

    @classmethod
    def from_env(cls, env: gym.Env, pixels: bool, actor_inputs: str = "full_state", features: int = 0) -> AgentSpec:
        space = env.observation_space
        if pixels and "image" not in space.spaces:
            raise ValueError("the env gives no 'image' observation; make it with obs_mode='pixels'.")
        if actor_inputs not in ACTOR_LOW_KEYS:
            raise ValueError(f"actor_inputs={actor_inputs!r} is not allowed; use one of {list(ACTOR_LOW_KEYS)}.")
        low = ACTOR_LOW_KEYS[actor_inputs] if pixels else ("state",)
        image_size = int(space["image"].shape[0]) if pixels else 0
        return cls(
            action_dim=int(env.action_space.shape[0]),
            state_dim=int(space["state"].shape[0]),
            obs_dim=int(space["observation"].shape[0]),
            pixels=pixels,
            image_size=image_size,
            goal_dim=int(space["desired_goal"].shape[0]) if "desired_goal" in low else 0,
            actor_low=low,
            features=features if pixels else 0,
        )

    @classmethod
    def for_run(cls, env: gym.Env, config: Any) -> AgentSpec:
        """The spec of a run configured by ``config`` (a ``RunConfig``) on its env."""
        pixels = config.env.obs == "pixels"
        features = config.agent.image_dense if pixels and config.agent.encoder == "frozen" else 0
        return cls.from_env(env, pixels, config.agent.actor_inputs, features)

    def low_dim(self, key: str) -> int:
        """The width of the low-dimensional input ``key``."""
        return {"state": self.state_dim, "observation": self.obs_dim, "desired_goal": self.goal_dim}[key]

    @property
    def obs_keys(self) -> tuple[str, ...]:
        """Observation keys the networks (and so the replay buffer) read: critics ``state``; a pixel actor its
        ``actor_low`` keys and ``image`` (or ``features``, where the encoder is frozen)."""
        if not self.pixels:
            return ("state",)
        frames = "features" if self.features else "image"
        return ("state", *(("observation",) if "observation" in self.actor_low else ()), frames,
                *(("desired_goal",) if "desired_goal" in self.actor_low else ()))


class NonFiniteUpdate(FloatingPointError):
    """An update whose loss, or whose actor weights after the step, are not finite (the message says which); the
    trainer turns it into ``TrainingDiverged`` with when it happened and which checkpoint is kept."""


class Agent:
    """Actor, K critics, their targets and Adam optimisers; its own numpy and torch generators."""

    def __init__(self, config: AgentConfig, spec: AgentSpec, seed: int) -> None:
        self.config = config
        self.spec = spec
        # After about a thousand updates some weights, activations and Adam moments become subnormal floats, and
        # CPU arithmetic on subnormals is slow: one update went from 10 ms to 125 ms. Flushing them to zero
        # (a process-wide torch setting) keeps the 10 ms and changes no value above 1e-38.
        torch.set_flush_denormal(True)
        keep_freed_memory_in_heap()  # large activations without a page fault per 4 KB (see the function)
        with torch.random.fork_rng(devices=[]):  # initialise from `seed` without touching the global RNG
            torch.manual_seed(seed)
            if spec.pixels:
                self.actor: nn.Module = PixelActor(
                    spec.image_size, sum(spec.low_dim(k) for k in spec.actor_low), spec.action_dim,
                    low_keys=spec.actor_low, conv_layers=config.conv_layers, conv_filters=config.conv_filters,
                    image_dense=config.image_dense, obs_hidden=config.obs_hidden, hidden=config.actor_hidden,
                    bf16_encoder=config.bf16_encoder,
                )
            else:
                self.actor = StateActor(spec.state_dim, spec.action_dim, config.actor_hidden)
            self.critic = TwinCritic(spec.state_dim, spec.action_dim, config.critic_hidden,
                                     2 if config.twin_critics else 1)
        # running input normalisers, shared by the online and target networks
        # the critics' state and, for a pixel actor, the numbers beside its image
        dims = {k: spec.low_dim(k) for k in ("state", *(spec.actor_low if spec.pixels else ()))}
        self.norm = nn.ModuleDict({k: RunningNorm(d) for k, d in dims.items()})
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        # deterministic actions from a slow Polyak average of the actor (``policy_average_tau``), or the actor
        self.actor_average = copy.deepcopy(self.actor).requires_grad_(False) if config.policy_average_tau > 0 \
            else None
        if config.compile_networks:
            self.compile_networks()
        # fused Adam (one kernel over all parameters) costs about half of foreach Adam on CPU: ~0.5 ms per update
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=config.lr_actor, fused=True)
        # The critic's L2 term, critic_l2 * sum ||W||^2 (Rainbow-DDPG), enters as Adam's coupled weight decay on the
        # weight matrices (2 * critic_l2 * W added to their gradient inside the fused step): the same gradient as
        # the loss term, without a forward and backward pass over the half-million weights at every update (13 %
        # of an update's time at batch 64). It is added after gradient clipping (``grad_clip``), not before.
        self.critic_opt = torch.optim.Adam(
            [{"params": self.critic.weight_matrices(), "weight_decay": 2.0 * config.critic_l2},
             {"params": list(self.critic.biases), "weight_decay": 0.0}], lr=config.lr_critic, fused=True)
        self.rng = np.random.default_rng([seed, 1])  # exploration noise
        self.torch_gen = torch.Generator().manual_seed(seed + 1)  # target-policy smoothing noise
        self.updates = 0  # critic updates done
        self.detection_updates = 0  # detection pre-training steps done (``detection_step``)
        self.encoder_frozen = False  # ``freeze_encoder`` was called: updates read stored features, not images
        self.ou_state = np.zeros(spec.action_dim)
        self.clip = L.feasible_return_range(config.gamma) if config.clip_targets else None

    def compile_networks(self) -> None:
        """``torch.compile`` the methods an update calls on the actor, the critics and their targets, in place
        (``networks.compile_methods``; what ``AgentConfig.compile_networks`` does at construction)."""
        for net in (self.actor, self.critic, self.actor_target, self.critic_target):
            compile_methods(net)

    # --- acting ----------------------------------------------------------------------------------------------
    def reset_noise(self) -> None:
        """Call at every episode start (restarts the Ornstein-Uhlenbeck process)."""
        self.ou_state[:] = 0.0

    def observe(self, obs: dict[str, np.ndarray]) -> None:
        """Add stored observations (arrays with a leading time axis) to the input normalisers' statistics.

        The trainer calls it for the demos and for each finished episode, as it stores them."""
        if self.config.normalize_obs:
            for k, norm in self.norm.items():
                norm.update(torch.as_tensor(np.asarray(obs[k], np.float32)))

    def normalize(self, obs: dict[str, Tensor]) -> dict[str, Tensor]:
        """The inputs the networks see: low-dim keys standardised (``RunningNorm``), images unchanged."""
        if not self.config.normalize_obs:
            return obs
        return {k: self.norm[k](v) if k in self.norm else v for k, v in obs.items()}

    def act(self, obs: dict[str, np.ndarray], explore: bool) -> np.ndarray:
        """Action (A,) float32 in [-1, 1] for one observation dict; ``explore`` adds noise / random actions."""
        inputs = self.normalize({k: torch.as_tensor(obs[k]).unsqueeze(0) for k in self.actor.input_keys})
        actor = self.actor if explore or self.actor_average is None else self.actor_average
        with torch.no_grad():
            action = actor(inputs)[0][0].float().numpy().astype(np.float64)
        if explore:
            cfg = self.config
            if self.rng.random() < cfg.random_eps:
                return self.rng.uniform(-1.0, 1.0, action.shape).astype(np.float32)
            noise = self.rng.normal(0.0, cfg.noise_sigma, action.shape)
            if cfg.exploration == "ou":  # x <- x - theta x + sigma N(0, 1), dt = 1 step
                self.ou_state += -cfg.ou_theta * self.ou_state + noise
                noise = self.ou_state
            action = action + noise
        return np.clip(action, -1.0, 1.0).astype(np.float32)

    # --- learning --------------------------------------------------------------------------------------------
    def _autocast(self):
        return torch.autocast("cpu", dtype=torch.bfloat16) if self.config.bf16 else nullcontext()

    def _targets(self, batch: Batch, use_n: bool) -> tuple[Tensor, Tensor | None]:
        """1-step and n-step targets (Eq. 4, min of twin target critics, clipped); s' and s_{t+k} in one pass."""
        cfg = self.config
        b = batch.reward.shape[0]
        nxt = {k: torch.cat([batch.next_obs[k], batch.next_obs_n[k]]) for k in batch.next_obs} if use_n \
            else batch.next_obs
        with torch.no_grad(), self._autocast():
            a_next = self.actor_target(nxt)[0].float()
            if cfg.target_noise > 0:
                noise = torch.randn(a_next.shape, generator=self.torch_gen) * cfg.target_noise
                a_next = (a_next + noise.clamp(-cfg.target_noise_clip, cfg.target_noise_clip)).clamp(-1.0, 1.0)
            q_next = self.critic_target(nxt["state"], a_next).float()  # (K, B or 2B)
        y_1 = L.td_target(batch.reward, batch.discount, q_next[:, :b], self.clip)
        y_n = L.td_target(batch.reward_n, batch.discount_n, q_next[:, b:], self.clip) if use_n else None
        return y_1, y_n

    def update(self, batch: Batch) -> dict[str, Any]:
        """One critic step (+ actor and target step every ``policy_delay``). Returns named floats and, under
        ``"priorities"``, the new priorities (B,) float64 for ``PrioritizedReplay.update_priorities``."""
        cfg = self.config
        use_n = cfg.lambda_n > 0
        batch = batch._replace(obs=self.normalize(batch.obs), next_obs=self.normalize(batch.next_obs),
                               next_obs_n=self.normalize(batch.next_obs_n))
        y_1, y_n = self._targets(batch, use_n)

        # --- critic (Eq. 3, importance-weighted, 1-step + lambda_n n-step, + L2) ---
        with self._autocast():
            if cfg.priority_lambda > 0:  # Q and grad_a Q1 from one forward pass (TwinCritic.forward_with_action_grad)
                q, grad_a = self.critic.forward_with_action_grad(batch.obs["state"], batch.action)
                q = q.float()
            else:
                q = self.critic(batch.obs["state"], batch.action).float()  # (K, B)
        c = L.critic_loss(q, y_1, y_n, weights=batch.weights, lambda_n=cfg.lambda_n, critic_l2=0.0,
                          weight_matrices=())  # L2: the optimiser's weight decay
        l2 = self.critic.weight_norm_sq() if cfg.critic_l2 > 0 else 0.0
        grad_sq = L.action_gradient_sq(grad_a) if cfg.priority_lambda > 0 else torch.zeros_like(y_1)
        self.critic_opt.zero_grad(set_to_none=True)
        c.loss.backward()
        if cfg.grad_clip > 0:
            nn.utils.clip_grad_norm_(self.critic.parameters(), cfg.grad_clip)
        self.critic_opt.step()
        self.updates += 1

        prio = L.priorities(c.td_1, c.td_n, grad_sq, batch.is_demo, lambda_n=cfg.lambda_n,
                            lambda_grad=cfg.priority_lambda, eps=cfg.priority_eps, eps_demo=cfg.priority_eps_demo)
        out: dict[str, Any] = {
            "critic_loss": c.loss.item() + cfg.critic_l2 * l2, "critic_loss_1": c.loss_1.item(),
            "critic_loss_n": c.loss_n.item(), "critic_l2": l2, "q_mean": q[0].mean().item(), "target_mean": y_1.mean().item(),
            "td_abs": c.td_1.abs().mean().item(), "demo_fraction": batch.is_demo.float().mean().item(),
            "is_ess": effective_sample_size(batch.weights.numpy()) / len(batch.weights),
            "priorities": prio.double().numpy(),
        }

        # --- actor (Eq. 5 + BC with Q-filter, Eq. 6 + detection), delayed; then Polyak targets ---
        if self.updates % cfg.policy_delay == 0:
            out.update(self._actor_step(batch))
            with torch.no_grad():
                for net, target in ((self.actor, self.actor_target), (self.critic, self.critic_target)):
                    torch._foreach_lerp_(list(target.parameters()), list(net.parameters()), cfg.tau)
                if self.actor_average is not None:
                    torch._foreach_lerp_(list(self.actor_average.parameters()), list(self.actor.parameters()),
                                         cfg.policy_average_tau)
        self._check_finite(out)
        return out

    def _check_finite(self, out: dict[str, Any]) -> None:
        """Raise ``NonFiniteUpdate`` when this update's losses, or the actor it just stepped, are not finite: before
        its priorities, an action or a checkpoint can carry them on."""
        bad = [k for k in ("critic_loss", "actor_loss") if k in out and not math.isfinite(out[k])]
        if bad:
            raise NonFiniteUpdate(f"{bad[0]} is {out[bad[0]]}")
        if "actor_loss" in out and not all(bool(torch.isfinite(p).all()) for p in self.actor.parameters()):
            raise NonFiniteUpdate("actor parameters are not finite")

    def _actor_step(self, batch: Batch) -> dict[str, float]:
        cfg = self.config
        b = batch.action.shape[0]
        self.critic.requires_grad_(False)  # gradients flow through the critic to the actor only
        try:
            demo = batch.is_demo
            with self._autocast():
                pi, det = self.actor(batch.obs)
                pi = pi.float()
                state = batch.obs["state"]
                # Q1(s, pi(s)) on the batch and Q1(s, a_D) on its demo rows, from the just-updated critic 1
                q1 = self.critic.q1(torch.cat([state, state[demo]]), torch.cat([pi, batch.action[demo]])).float()
            q_pi = q1[:b]
            q_demo = torch.zeros_like(q_pi)
            q_demo[demo] = q1[b:].detach()
            a = L.actor_loss(q_pi, pi, a_demo=batch.action, is_demo=batch.is_demo, q_demo=q_demo,
                             det_pred=None if det is None else det.float(), det_target=batch.detection,
                             lambda_q=cfg.lambda_q,
                             lambda_bc=cfg.lambda_bc, q_filter=cfg.q_filter,
                             lambda_det=cfg.lambda_det if det is not None else 0.0,
                             lambda_action_l2=cfg.lambda_action_l2)
            self.actor_opt.zero_grad(set_to_none=True)
            a.loss.backward()
            if cfg.grad_clip > 0:
                nn.utils.clip_grad_norm_(self.actor.parameters(), cfg.grad_clip)
            self.actor_opt.step()
        finally:
            self.critic.requires_grad_(True)
        out = {
            "actor_loss": a.loss.item(), "actor_policy": a.policy.item(), "actor_bc": a.bc.item(),
            "actor_detection": a.detection.item(), "q_filter_pass": a.q_filter_pass.item(),
            "q_demo": a.q_demo.item(), "q_pi_demo": a.q_pi_demo.item(),
        }
        if det is not None:
            for name, err in zip(("object", "gripper", "target"), a.det_errors.tolist()):
                out[f"det_err_{name}"] = err
        return out

    def freeze_encoder(self) -> None:
        """Fix the pixel actor's encoder (``AgentConfig.encoder == "frozen"``, after detection pre-training): no
        later loss changes it, and the target and averaged actors get the same encoder, so that features stored
        once (``encode_images``) are what every copy of the actor would compute."""
        if not isinstance(self.actor, PixelActor):
            raise ValueError("only a pixel actor has an encoder to freeze (obs='pixels').")
        for p in self.actor.encoder_parameters():
            p.requires_grad_(False)
        with torch.no_grad():
            for copy_ in (self.actor_target, self.actor_average):
                if copy_ is not None:
                    for p, q in zip(copy_.encoder_parameters(), self.actor.encoder_parameters()):
                        p.copy_(q)
        self.encoder_frozen = True

    @torch.no_grad()
    def encode_images(self, images: np.ndarray, chunk: int = 256) -> np.ndarray:
        """The actor's encoder features (N, image_dense) float32 of uint8 frames (N, H, W, 3), ``chunk`` at a time."""
        if not isinstance(self.actor, PixelActor):
            raise ValueError("only a pixel actor encodes images (obs='pixels').")
        parts = [self.actor.encode(torch.as_tensor(images[i:i + chunk])).numpy()
                 for i in range(0, len(images), chunk)]
        return np.concatenate(parts).astype(np.float32) if parts else \
            np.zeros((0, self.config.image_dense), np.float32)

    def detection_step(self, images: Tensor, targets: Tensor) -> dict[str, float]:
        """One Adam step of the pixel actor's encoder and detection head alone on the detection loss, before RL:
        ``images`` (B, H, W, 3) uint8, ``targets`` (B, 9) object, gripper and target positions (metres, from the
        simulator). Returns the loss and the mean error of each position (metres) on this batch, before the step."""
        if not isinstance(self.actor, PixelActor):
            raise ValueError("detection pre-training needs the pixel actor (obs='pixels').")
        loss, errors = L.detection_loss(self.actor.detect(images), targets)
        self.actor_opt.zero_grad(set_to_none=True)
        loss.backward()
        for group in self.actor_opt.param_groups:  # the actor's optimiser at the detection rate, this step only
            group["lr"] = self.config.detection_lr
        self.actor_opt.step()
        for group in self.actor_opt.param_groups:
            group["lr"] = self.config.lr_actor
        self.detection_updates += 1
        out = {"detection_loss": loss.item()}
        for name, err in zip(("object", "gripper", "target"), errors.tolist()):
            out[f"det_err_{name}"] = err
        return out

    def learn_step(self, replay: PrioritizedReplay, batch_size: int, beta: float,
                   demo_only: bool = False) -> dict[str, float]:
        """One learning step, the same in pre-training and training: sample ``batch_size`` transitions (importance
        exponent ``beta``; ``demo_only``: from the demo region), ``update`` on them, and write the new priorities
        back. Returns ``update``'s diagnostics without the priorities."""
        batch = replay.sample(batch_size, beta, demo_only=demo_only)
        out = self.update(batch)
        replay.update_priorities(batch.indices, out.pop("priorities"))
        return out

    def pretrain(self, replay: PrioritizedReplay, n: int, batch_size: int, beta: float = 1.0) -> dict[str, float]:
        """``n`` learning steps on demo transitions only (DDPGfD pre-training). Returns the mean of each
        diagnostic."""
        sums: dict[str, float] = {}
        counts: dict[str, int] = {}
        for _ in range(n):
            out = self.learn_step(replay, batch_size, beta, demo_only=True)
            for k, v in out.items():
                if np.isfinite(v):
                    sums[k] = sums.get(k, 0.0) + v
                    counts[k] = counts.get(k, 0) + 1
        if self.actor_average is not None:  # the average starts from the pre-trained actor, not the random one
            self.actor_average.load_state_dict(self.actor.state_dict())
        return {k: sums[k] / counts[k] for k in sums}

    # --- checkpointing ---------------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Networks, targets, optimisers, counters and generator states (tensors, ints, plain dicts only)."""
        return {
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "actor_target": self.actor_target.state_dict(),
            "critic_target": self.critic_target.state_dict(),
            "norm": self.norm.state_dict(),
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "updates": self.updates,
            "detection_updates": self.detection_updates,
            "encoder_frozen": self.encoder_frozen,
            "rng": self.rng.bit_generator.state,
            "torch_gen": self.torch_gen.get_state(),
            "ou_state": torch.from_numpy(self.ou_state.copy()),
            **({} if self.actor_average is None else {"actor_average": self.actor_average.state_dict()}),
        }

    def _load_modules(self, state: dict[str, Any], names: tuple[str, ...], missing: str) -> None:
        """Load ``state[name]`` into each module ``self.<name>``; a missing entry or a shape mismatch raises
        ``ValueError`` with one sentence (``missing`` is formatted with ``name``)."""
        for name in names:
            if name not in state:
                raise ValueError(missing.format(name=name))
            try:
                getattr(self, name).load_state_dict(state[name])
            except RuntimeError as exc:
                first = str(exc).strip().splitlines()
                raise ValueError(f"the stored {name} does not fit this configuration "
                                 f"({first[1].strip() if len(first) > 1 else first[0]}).") from None

    def policy_state(self) -> dict[str, Any]:
        """What acting needs: the actor that gives the deterministic actions (the Polyak average where
        ``policy_average_tau`` > 0, else the actor) and the input normalisers (an exported policy file)."""
        actor = self.actor if self.actor_average is None else self.actor_average
        return {"actor": actor.state_dict(), "norm": self.norm.state_dict()}

    def load_policy_state(self, state: dict[str, Any]) -> None:
        """Load ``policy_state()`` output: the agent can then ``act`` (not train: critics stay untrained)."""
        self._load_modules(state, ("actor", "norm"), "the stored policy has no {name!r} entry.")
        for net in (self.actor_target, self.actor_average):
            if net is not None:
                net.load_state_dict(self.actor.state_dict())

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self._load_modules(state, ("actor", "critic", "actor_target", "critic_target", "norm"),
                           "the stored agent has no {name!r} entry; it was written by an older version.")
        state = migrate.agent_state(dict(state), averaged_actor=self.actor_average is not None)
        if self.actor_average is not None:
            self.actor_average.load_state_dict(state["actor_average"])
        # deep copies: Optimizer.load_state_dict keeps the given tensors, which may belong to another live agent
        self.actor_opt.load_state_dict(copy.deepcopy(state["actor_opt"]))
        weights = self.critic_opt.param_groups[0]
        self.critic_opt.load_state_dict(migrate.critic_opt_state(
            copy.deepcopy(state["critic_opt"]), len(weights["params"]), weights["weight_decay"]))
        self.updates = int(state["updates"])
        self.detection_updates = int(state["detection_updates"])
        if state.get("encoder_frozen", False):
            self.freeze_encoder()
        self.rng.bit_generator.state = state["rng"]
        self.torch_gen.set_state(state["torch_gen"].clone())
        self.ou_state = state["ou_state"].numpy().copy()


__all__ = ["ACTOR_LOW_KEYS", "Agent", "AgentSpec", "NonFiniteUpdate", "keep_freed_memory_in_heap"]
