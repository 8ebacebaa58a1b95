"""Prioritized replay with a demo region, n-step returns, demo reward relabelling and HER.

Layout. Whole episodes are stored contiguously, one *slot* per observation: an episode of T steps takes T + 1
slots (s_0 .. s_T); slot t holds s_t, a_t, r_t and is a sampleable transition for t < T, the last slot holds the
final observation only. Slots ``[0, D)`` are the demo region, filled once by ``add_demos`` and never
overwritten; slots ``[D, D + capacity)`` are the agent region, a ring of whole episodes (writing a new episode
evicts every old episode it overlaps). Transitions become sampleable when their episode is added
(``add_episode``, called at the episode's end).

Returns (targets are formed in ``losses.py``). For a transition at step t of an episode that ended after T steps:

- 1-step: r_t, bootstrap from s_{t+1} with discount gamma * (1 - terminal_{t+1}).
- n-step: k = min(n, T - t); R = sum_{j<k} gamma^j r_{t+j}; bootstrap from s_{t+k} with gamma^k (not gamma^(k-1))
  times (1 - terminal_{t+k}). A time-limit end (truncation) is *not* terminal: the final observation is
  bootstrapped from. The Kuka envs never terminate, so ``terminal`` is always 0 for them.

Priorities (Schaul et al.; the paper's p_i): sampling probability P(i) = p_i^alpha / sum_k p_k^alpha from a sum
tree; importance weights w_i = (N P(i))^-beta divided by the batch's largest weight; new transitions get the
largest priority seen so far. The learner computes p_i = delta_i^2 + lambda |grad_a Q(s_i, a_i)|^2 + eps (+ eps_D
for demos) and hands it back with ``update_priorities``.

Demo rewards (``relabel_demo_rewards``): ``all_ones`` (the paper: every transition of a successful demo gets
reward 1), ``env`` (as recorded: Eq. 8, the fair Eq. 7 in an env that never ends on success, see ``presets.py``),
``sparse_last`` (Eq. 7 read literally: 1 only at the last step of a successful demo, so the demo's at-goal steps
before it are labelled 0 although the env pays 1 there) or ``sparse_cut`` (Eq. 7 as Rainbow-DDPG's code has it: the
demo ends at its first success, that step rewarded 1 and terminal). Unsuccessful demos keep their recorded rewards
under every rule.

Demo share of a batch (``demo_fraction`` f > 0): ``round(f B)`` rows are drawn from the demo region and the rest
from the agent region, each by priority *within its region*, with importance weights w_i = (N_r P_r(i))^-beta
(N_r: the region's transitions, P_r(i) = p_i^alpha / sum over the region) divided by the batch's largest weight.
The paper's priorities are unchanged; only the mixing of the two regions is fixed, as Nair et al. (2018) draw 128
demo transitions into each batch of 1024. With f = 0 both regions share one sum tree (the paper's sampling), and
demos keep their share only while their priorities keep up with the agent's.

HER ``future`` (k > 0): at sampling time a fraction k/(k+1) of the transitions get as goal the achieved goal of a
uniformly drawn later observation of their episode (s_{t+1} .. s_T); desired goals in s_t, s_{t+1}, s_{t+k} and
the goal entries of ``state`` are replaced and every reward of the n-step window is recomputed with the env's
batched ``compute_reward``. With ``all_ones`` demo rewards, demo transitions are never relabelled (their rewards
are not the env's).
"""

from __future__ import annotations

from typing import Any, Callable, NamedTuple, Sequence

import numpy as np
import torch
from torch import Tensor

from ddpgfd_core import migrate
from ddpgfd_core.config import DEMO_REWARDS
from ddpgfd_core.envs.episode import Episode

DETECTION_KEYS = ("object_pos", "gripper_pos", "target_pos")
"""Per-step positions (3,) each that the pixel actor's detection head predicts, concatenated to (9,)."""


# ------------------------------------------------------------------------------------------------------------------
# Sum tree
# ------------------------------------------------------------------------------------------------------------------
class SumTree:
    """Binary tree whose leaves hold non-negative priorities and whose nodes hold sums of their children.

    Array layout: node 1 is the root, node i has children 2i and 2i+1, leaf j is node ``size + j`` (``size`` is
    ``capacity`` rounded up to a power of two). Every node is recomputed as left + right after an update, so the
    tree is a pure function of its leaves. All operations are vectorised over batches of indices.
    """

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"SumTree capacity={capacity!r} is not allowed; use an integer >= 1.")
        self.capacity = int(capacity)
        self.size = 1 << max(0, (self.capacity - 1).bit_length())
        self.depth = self.size.bit_length() - 1
        self.tree = np.zeros(2 * self.size, np.float64)

    @property
    def total(self) -> float:
        return float(self.tree[1])

    def __getitem__(self, index: np.ndarray | int) -> np.ndarray:
        return self.tree[self.size + np.asarray(index)]

    def update(self, index: np.ndarray | Sequence[int], value: np.ndarray | Sequence[float]) -> None:
        """Set leaves ``index`` (int array) to ``value`` (>= 0); with repeated indices the last value wins."""
        index = np.asarray(index, np.int64).reshape(-1)
        value = np.broadcast_to(np.asarray(value, np.float64), index.shape)
        if index.size == 0:
            return
        if np.any(index < 0) or np.any(index >= self.capacity):
            raise IndexError(f"SumTree index out of range [0, {self.capacity}).")
        if np.any(~(value >= 0)):
            raise ValueError("SumTree priorities must be finite and >= 0.")
        # keep the last occurrence of each index
        rev_unique, rev_pos = np.unique(index[::-1], return_index=True)
        nodes = rev_unique + self.size
        self.tree[nodes] = value[::-1][rev_pos]
        for _ in range(self.depth):
            nodes = np.unique(nodes >> 1)
            self.tree[nodes] = self.tree[2 * nodes] + self.tree[2 * nodes + 1]

    def find(self, u: np.ndarray) -> np.ndarray:
        """Leaf index j for each u in [0, total): the j with sum(leaves[:j]) <= u < sum(leaves[:j+1]).

        A zero-priority leaf is never returned while the total is positive (ties go to the non-empty side).
        """
        u = np.asarray(u, np.float64).copy()
        node = np.ones(u.shape, np.int64)
        for _ in range(self.depth):
            left = 2 * node
            left_sum = self.tree[left]
            go_right = (u >= left_sum) & (self.tree[left + 1] > 0)
            go_right |= left_sum <= 0
            u = np.where(go_right, u - left_sum, u)
            node = left + go_right
        return node - self.size

    def prefix_sum(self, n: int) -> float:
        """sum(leaves[:n])."""
        if n <= 0:
            return 0.0
        if n >= self.size:
            return self.total
        total, node = 0.0, n + self.size  # sum of leaves strictly left of leaf n
        while node > 1:
            if node & 1:
                total += self.tree[node - 1]
            node >>= 1
        return total


# ------------------------------------------------------------------------------------------------------------------
# Episodes and batches
# ------------------------------------------------------------------------------------------------------------------
def episode_from_demo(demo: Episode, images: np.ndarray | None = None) -> Episode:
    """The demo as the buffer stores it: arrays as float32 actions and rewards, ``images`` (T+1, H, W, 3) uint8
    added as ``obs["image"]`` when given; the demo's ``seed`` and ``success`` kept (a new object; ``demo`` is not
    changed)."""
    obs = {k: np.asarray(v) for k, v in demo.obs.items()}
    if images is not None:
        obs["image"] = np.asarray(images, np.uint8)
    return Episode(obs=obs, actions=np.asarray(demo.actions, np.float32),
                   rewards=np.asarray(demo.rewards, np.float32), terminated=bool(demo.terminated),
                   success=bool(demo.success), seed=demo.seed)


DEMO_REWARD_RULES = DEMO_REWARDS
"""The demo reward rules (see the module docstring): ``config.DEMO_REWARDS``."""


def first_success_step(rewards: np.ndarray) -> int | None:
    """Index t of the first step whose recorded (env) reward is 1: the action a_t brought the object to its goal,
    so s_{t+1} is the first state at the goal. None when the episode never reached it."""
    hits = np.flatnonzero(np.asarray(rewards) > 0)
    return int(hits[0]) if hits.size else None


def relabel_demo_rewards(rewards: np.ndarray, success: bool, rule: str) -> np.ndarray:
    """Demo rewards (T,) under ``rule``: ``all_ones`` (the paper), ``env`` (Eq. 8, as recorded), ``sparse_last``
    (Eq. 7 read literally) or ``sparse_cut`` (Eq. 7 at the first success; the caller also cuts the episode there,
    see ``cut_at_first_success``, so the returned rewards are 0 ... 0 1 over the first T_s + 1 steps).

    Only successful demos are relabelled; a failed demo keeps ``rewards`` under every rule.
    """
    rewards = np.asarray(rewards, np.float32)
    if rule not in DEMO_REWARD_RULES:
        raise ValueError(f"demo reward rule {rule!r} is not allowed; use one of "
                         + ", ".join(repr(r) for r in DEMO_REWARD_RULES) + ".")
    if rule == "env" or not success:
        return rewards.copy()
    if rule == "all_ones":
        return np.ones_like(rewards)
    if rule == "sparse_cut":
        first = first_success_step(rewards)
        out = np.zeros(len(rewards) if first is None else first + 1, np.float32)
        out[-1] = 1.0
        return out
    out = np.zeros_like(rewards)  # sparse_last, Eq. 7: r_t = 1 iff t = T
    out[-1] = 1.0
    return out


def effective_sample_size(weights: np.ndarray | Tensor) -> float:
    """Kish's effective sample size (sum w)^2 / sum w^2 of importance weights: B when all are equal, 1 when one
    weight dominates."""
    w = np.asarray(weights, np.float64)
    return float(w.sum() ** 2 / max((w**2).sum(), 1e-300))


class Batch(NamedTuple):
    """A sampled batch, B transitions, as torch tensors (``indices`` stays numpy for ``update_priorities``).

    ``obs`` / ``next_obs`` / ``next_obs_n``: key -> (B, ...) at s_t, s_{t+1}, s_{t+k}; ``reward`` (B,) r_t;
    ``discount`` (B,) gamma (1 - terminal_{t+1}); ``reward_n`` (B,) sum_{j<k} gamma^j r_{t+j};
    ``discount_n`` (B,) gamma^k (1 - terminal_{t+k}); ``detection`` (B, 9) positions at s_t (metres);
    ``weights`` (B,) importance weights (max 1); ``is_demo`` (B,) bool.
    """

    obs: dict[str, Tensor]
    action: Tensor
    reward: Tensor
    next_obs: dict[str, Tensor]
    discount: Tensor
    reward_n: Tensor
    next_obs_n: dict[str, Tensor]
    discount_n: Tensor
    detection: Tensor
    weights: Tensor
    indices: np.ndarray
    is_demo: Tensor


# ------------------------------------------------------------------------------------------------------------------
# Replay buffer
# ------------------------------------------------------------------------------------------------------------------
class PrioritizedReplay:
    """Sum-tree prioritized replay over whole episodes with a never-overwritten demo region (see module doc)."""

    def __init__(
        self,
        capacity: int,
        gamma: float,
        rng: np.random.Generator,
        obs_keys: Sequence[str] = ("state",),
        *,
        n_step: int = 10,
        alpha: float = 0.8,
        prioritized: bool = True,
        demo_reward: str = "all_ones",
        her_k: int = 0,
        compute_reward: Callable[[np.ndarray, np.ndarray, Any], np.ndarray] | None = None,
        state_goal_slice: slice | None = None,
        demo_fraction: float = 0.0,
    ) -> None:
        """Args:
            capacity: agent-region slots (about one per env step).
            gamma: discount per step, for the n-step returns.
            rng: the buffer's own generator (sampling, HER draws); its state is part of ``state_dict``.
            obs_keys: observation keys the networks read (``state``; plus ``observation``, ``image`` for pixels).
            n_step, alpha, prioritized, demo_reward, her_k, demo_fraction: see ``ReplayConfig``.
            compute_reward: the env's batched ``compute_reward(achieved_goal, desired_goal, info)`` (HER only).
            state_goal_slice: where ``desired_goal`` sits inside ``state`` (HER only).
        """
        if her_k > 0 and (compute_reward is None or state_goal_slice is None):
            raise ValueError("HER relabelling (her_k > 0) needs the env's compute_reward and its state_goal_slice.")
        relabel_demo_rewards(np.zeros(1), True, demo_reward)  # validates the rule name
        if not 0.0 <= demo_fraction <= 1.0:
            raise ValueError(f"demo_fraction={demo_fraction!r} is not allowed; use a number in [0, 1].")
        self.demo_fraction = float(demo_fraction)
        self.capacity = int(capacity)
        self.gamma = float(gamma)
        self.rng = rng
        self.obs_keys = tuple(obs_keys)
        self.n_step = int(n_step)
        self.alpha = float(alpha)
        self.prioritized = bool(prioritized)
        self.demo_reward = demo_reward
        self.her_k = int(her_k)
        self.compute_reward = compute_reward
        self.state_goal_slice = state_goal_slice
        self.store_keys = tuple(dict.fromkeys(self.obs_keys + (("achieved_goal", "desired_goal") if her_k else ())))
        self.data: dict[str, np.ndarray] = {}
        self.tree: SumTree | None = None
        self.demo_size = 0  # slots in the demo region
        self.demo_transitions = 0
        self.next_slot = 0  # where the next agent episode starts
        self.max_priority = 1.0

    # --- storage ---------------------------------------------------------------------------------------------
    def _allocate(self, episode: Episode, demo_slots: int) -> None:
        n = demo_slots + self.capacity
        missing = [k for k in self.store_keys if k not in episode.obs]
        if missing:
            raise ValueError(f"episode observations lack {missing}; the buffer stores {list(self.store_keys)}.")
        for k in self.store_keys:
            v = episode.obs[k]
            self.data[k] = np.zeros((n, *v.shape[1:]), v.dtype)
        self.data["action"] = np.zeros((n, episode.actions.shape[1]), np.float32)
        self.data["reward"] = np.zeros(n, np.float32)
        self.data["detection"] = np.zeros((n, 3 * len(DETECTION_KEYS)), np.float32)
        self.data["episode_start"] = np.zeros(n, np.int64)
        self.data["episode_end"] = np.zeros(n, np.int64)  # slot of the episode's final observation
        self.data["used"] = np.zeros(n, bool)  # slot belongs to a live episode
        self.data["valid"] = np.zeros(n, bool)  # slot is a sampleable transition
        self.data["terminal_end"] = np.zeros(n, bool)  # the episode's final observation is terminal
        self.data["is_demo"] = np.zeros(n, bool)
        self.data["stored_at"] = np.zeros(n, np.int64)  # the caller's stamp (the trainer: env steps) at storing
        self.data["demo_start"] = np.zeros(n, bool)  # the episode began at a demo state (a demo-state reset)
        self.tree = SumTree(n)
        self.demo_size = demo_slots
        self.next_slot = demo_slots

    def _write(self, episode: Episode, start: int, is_demo: bool, stamp: int = 0,
               demo_start: bool = False) -> np.ndarray:
        t = len(episode)
        if t < 1:
            raise ValueError("an episode must have at least one step.")
        for k in self.store_keys:
            if episode.obs[k].shape[0] != t + 1:
                raise ValueError(f"obs[{k!r}] has {episode.obs[k].shape[0]} rows; an episode of {t} steps needs {t + 1}.")
        sl = slice(start, start + t + 1)
        for k in self.store_keys:
            self.data[k][sl] = episode.obs[k]
        d = self.data
        d["action"][sl] = 0.0
        d["action"][start : start + t] = episode.actions
        d["reward"][sl] = 0.0
        d["reward"][start : start + t] = episode.rewards
        if all(k in episode.obs for k in DETECTION_KEYS):
            d["detection"][sl] = np.concatenate([episode.obs[k] for k in DETECTION_KEYS], axis=-1)
        else:
            d["detection"][sl] = 0.0
        d["episode_start"][sl] = start
        d["episode_end"][sl] = start + t
        d["used"][sl] = True
        d["valid"][sl] = True
        d["valid"][start + t] = False
        d["terminal_end"][sl] = bool(episode.terminated)
        d["is_demo"][sl] = is_demo
        d["stored_at"][sl] = stamp
        d["demo_start"][sl] = demo_start
        idx = np.arange(start, start + t)
        assert self.tree is not None
        self.tree.update(idx, self.max_priority**self.alpha if self.prioritized else 1.0)
        return idx

    def add_demos(self, episodes: Sequence[Episode]) -> int:
        """Fill the demo region (once, before any agent episode); rewards relabelled by ``demo_reward``.

        Returns the number of demo transitions stored.
        """
        if self.tree is not None:
            raise RuntimeError("add_demos must be called once, before any agent episode is added.")
        if not episodes:
            return 0
        relabelled = [self._relabel_demo(e) for e in episodes]
        self._allocate(relabelled[0], sum(len(e) + 1 for e in relabelled))
        start = 0
        for e in relabelled:
            self._write(e, start, is_demo=True)
            start += len(e) + 1
        self.demo_transitions = sum(len(e) for e in relabelled)
        return self.demo_transitions

    def _relabel_demo(self, e: Episode) -> Episode:
        """A demo episode with its rewards under ``demo_reward``; ``sparse_cut`` also ends it at its first success,
        terminal (no bootstrap past it), as a demo ends in Rainbow-DDPG's code."""
        rewards = relabel_demo_rewards(e.rewards, e.success, self.demo_reward)
        if len(rewards) == len(e):
            return Episode(obs=e.obs, actions=e.actions, rewards=rewards, terminated=e.terminated, success=e.success,
                           seed=e.seed)
        t = len(rewards)
        return Episode(obs={k: v[: t + 1] for k, v in e.obs.items()}, actions=e.actions[:t], rewards=rewards,
                       terminated=True, success=e.success, seed=e.seed)

    def _evict(self, lo: int, hi: int) -> None:
        """Invalidate every agent episode that overlaps slots [lo, hi)."""
        d = self.data
        used = d["used"][lo:hi]
        if not used.any():
            return
        for s in np.unique(d["episode_start"][lo:hi][used]):
            e = d["episode_end"][s]
            d["used"][s : e + 1] = False
            d["valid"][s : e + 1] = False
            assert self.tree is not None
            self.tree.update(np.arange(s, e + 1), 0.0)

    def add_episode(self, episode: Episode, *, stamp: int = 0, demo_start: bool = False) -> None:
        """Store an agent episode (call at its end), evicting the oldest overlapping episodes. ``stamp`` (the
        trainer passes its env steps) and ``demo_start`` (the episode began at a demo state) are kept per slot for
        ``agent_region_stats``."""
        if self.tree is None:
            self._allocate(episode, 0)
        t = len(episode)
        if t + 1 > self.capacity:
            raise ValueError(f"an episode of {t} steps needs {t + 1} slots; the agent region holds {self.capacity}.")
        end = self.demo_size + self.capacity
        if self.next_slot + t + 1 > end:
            self._evict(self.next_slot, end)
            self.next_slot = self.demo_size
        self._evict(self.next_slot, self.next_slot + t + 1)
        self._write(episode, self.next_slot, is_demo=False, stamp=stamp, demo_start=demo_start)
        self.next_slot += t + 1

    def agent_region_stats(self) -> dict[str, float]:
        """What the agent region holds now: ``buffer_demo_start``, the share of its sampleable transitions from
        episodes that began at a demo state, and ``buffer_span``, newest minus oldest ``stamp`` among them (the
        trainer's stamps are env steps: how far back the buffer reaches). NaN before any agent episode."""
        if self.tree is None:
            return {"buffer_demo_start": float("nan"), "buffer_span": float("nan")}
        agent = slice(self.demo_size, self.demo_size + self.capacity)
        valid = self.data["valid"][agent]
        if not valid.any():
            return {"buffer_demo_start": float("nan"), "buffer_span": float("nan")}
        stamps = self.data["stored_at"][agent][valid]
        return {"buffer_demo_start": float(self.data["demo_start"][agent][valid].mean()),
                "buffer_span": float(stamps.max() - stamps.min())}

    def __len__(self) -> int:
        """Sampleable transitions (demo + agent)."""
        return 0 if self.tree is None else int(self.data["valid"].sum())

    def bytes_per_transition(self) -> int:
        """Bytes stored per slot (about one slot per transition; an episode of T steps uses T + 1 slots).

        Sum over stored arrays of the per-slot size: e.g. a 64x64 pixel Kuka run stores the image (64*64*3 =
        12,288 B uint8), ``state`` (4 B per dim), ``observation``, action, reward, detection (36 B) and ~35 B of
        bookkeeping: about 12.6 kB per transition, 0.63 GB for 5e4 transitions.
        """
        if self.tree is None:
            raise RuntimeError("bytes_per_transition is known once the first episode has been added.")
        per_slot = sum(int(a[0].nbytes) for a in self.data.values())
        return per_slot + 16 * self.tree.size // self.tree.capacity  # + the sum tree's 2 * size float64 nodes

    # --- sampling --------------------------------------------------------------------------------------------
    def sample(self, batch_size: int, beta: float = 1.0, demo_only: bool = False) -> Batch:
        """Stratified prioritized sample of ``batch_size`` transitions (``demo_only``: from the demo region).

        With ``demo_fraction`` > 0 and both regions filled, ``demo_rows(batch_size)`` rows come from the demo
        region and the rest from the agent region, each weighted within its region (module docstring)."""
        if self.tree is None or len(self) == 0:
            raise RuntimeError("cannot sample from an empty replay buffer.")
        n_demo = batch_size if demo_only else self.demo_rows(batch_size)
        if demo_only or (self.demo_fraction > 0 and n_demo > 0):
            if self.tree.prefix_sum(self.demo_size) <= 0:
                raise RuntimeError("no demo transitions to sample.")
            parts = [self._sample_region(True, n_demo, beta)]
            if n_demo < batch_size:
                parts.append(self._sample_region(False, batch_size - n_demo, beta))
            idx = np.concatenate([p[0] for p in parts])
            w = np.concatenate([p[1] for p in parts])
            return self.get(idx, w / w.max() if self.prioritized else np.ones(batch_size))
        total = self.tree.total
        if total <= 0:
            raise RuntimeError("no transitions to sample.")
        u = (np.arange(batch_size) + self.rng.random(batch_size)) * (total / batch_size)
        idx = self.tree.find(np.minimum(u, np.nextafter(total, 0)))
        if self.prioritized:
            probs = self.tree[idx] / total
            w = (len(self) * probs) ** (-beta)
            weights = w / w.max()
        else:
            weights = np.ones(batch_size)
        return self.get(idx, weights)

    def demo_rows(self, batch_size: int) -> int:
        """Demo rows in a batch of ``batch_size`` under ``demo_fraction``: ``round(f B)``, all of them while the agent
        region is empty, none without demos; 0 when f = 0 (then the sum tree alone decides)."""
        if self.tree is None or self.demo_transitions == 0 or self.demo_fraction <= 0:
            return 0
        if self.next_slot == self.demo_size:  # no agent episode yet (once there is one, the region never empties)
            return batch_size
        return int(round(self.demo_fraction * batch_size))

    def _sample_region(self, demo: bool, n: int, beta: float) -> tuple[np.ndarray, np.ndarray]:
        """``n`` stratified prioritized draws from the demo (``demo``) or agent region: (slots, unnormalised
        importance weights (N_r P_r(i))^-beta with P_r the probability within the region)."""
        assert self.tree is not None
        lo = 0.0 if demo else self.tree.prefix_sum(self.demo_size)
        hi = self.tree.prefix_sum(self.demo_size) if demo else self.tree.total
        region = slice(0, self.demo_size) if demo else slice(self.demo_size, None)
        total = hi - lo
        if total <= 0:
            raise RuntimeError(f"no {'demo' if demo else 'agent'} transitions to sample.")
        u = lo + (np.arange(n) + self.rng.random(n)) * (total / n)
        idx = self.tree.find(np.clip(u, lo, np.nextafter(hi, lo)))
        wrong = (idx >= self.demo_size) if demo else (idx < self.demo_size)
        if np.any(wrong):  # a floating-point edge at the region boundary
            slots = np.flatnonzero(self.data["valid"][region]) + (0 if demo else self.demo_size)
            idx[wrong] = slots[self.rng.integers(0, slots.size, int(wrong.sum()))]
        n_valid = int(self.data["valid"][region].sum())
        return idx, (n_valid * self.tree[idx] / total) ** (-beta)

    def get(self, idx: np.ndarray, weights: np.ndarray | None = None) -> Batch:
        """The batch of transitions at slots ``idx`` (B,), with 1-step and n-step returns (and HER)."""
        d = self.data
        idx = np.asarray(idx, np.int64)
        if not d["valid"][idx].all():
            raise IndexError("get() was asked for slots that hold no transition.")
        b, n = idx.shape[0], self.n_step
        end = d["episode_end"][idx]
        k = np.minimum(n, end - idx)  # steps of the n-step window, >= 1
        offsets = np.arange(n)
        window = np.minimum(idx[:, None] + offsets, end[:, None])  # (B, n) slots t .. t+n-1 (clamped)
        in_window = offsets[None, :] < k[:, None]
        rewards = d["reward"][window]  # (B, n)

        goals = None
        if self.her_k > 0:
            goals, relabel = self._her_goals(idx, end)
            if relabel.any():
                ag_next = d["achieved_goal"][np.minimum(window + 1, end[:, None])]  # achieved after each step
                g = np.broadcast_to(goals[:, None, :], ag_next.shape)
                new_r = np.asarray(self.compute_reward(ag_next.reshape(b * n, -1), g.reshape(b * n, -1), {}),
                                   np.float32).reshape(b, n)
                rewards = np.where(relabel[:, None], new_r, rewards)

        discounts = self.gamma ** offsets
        reward_n = (rewards * in_window * discounts).sum(axis=1)
        next_n = idx + k
        term_1 = d["terminal_end"][idx] & (idx + 1 == end)
        term_n = d["terminal_end"][idx] & (next_n == end)

        def obs_at(slots: np.ndarray) -> dict[str, Tensor]:
            out = {}
            for key in self.obs_keys:
                v = d[key][slots]
                if goals is not None and key == "state":
                    v = v.copy()
                    v[relabel, self.state_goal_slice] = goals[relabel]
                elif goals is not None and key == "desired_goal":  # a pixel actor's goal input
                    v = v.copy()
                    v[relabel] = goals[relabel]
                out[key] = torch.from_numpy(v)
            return out

        f32 = lambda a: torch.from_numpy(np.asarray(a, np.float32))  # noqa: E731
        return Batch(
            obs=obs_at(idx),
            action=torch.from_numpy(d["action"][idx]),
            reward=f32(rewards[:, 0]),
            next_obs=obs_at(idx + 1),
            discount=f32(self.gamma * (1.0 - term_1)),
            reward_n=f32(reward_n),
            next_obs_n=obs_at(next_n),
            discount_n=f32(self.gamma**k * (1.0 - term_n)),
            detection=torch.from_numpy(d["detection"][idx]),
            weights=f32(np.ones(b) if weights is None else weights),
            indices=idx,
            is_demo=torch.from_numpy(d["is_demo"][idx]),
        )

    def _her_goals(self, idx: np.ndarray, end: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """HER ``future``: goals (B, G) and which rows are relabelled (B,) bool."""
        d = self.data
        relabel = self.rng.random(idx.shape[0]) < self.her_k / (self.her_k + 1.0)
        if self.demo_reward in ("all_ones", "sparse_cut"):  # their rewards (or ends) are not the env's
            relabel &= ~d["is_demo"][idx]
        future = idx + 1 + np.floor(self.rng.random(idx.shape[0]) * (end - idx)).astype(np.int64)  # in [t+1, T]
        future = np.minimum(future, end)
        goals = np.where(relabel[:, None], d["achieved_goal"][future], d["desired_goal"][idx])
        return goals.astype(np.float32), relabel

    def update_priorities(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        """Set raw priorities p_i (> 0, already holding eps and eps_D) of slots ``indices``; stored as p_i^alpha."""
        if not self.prioritized:
            return
        indices = np.asarray(indices, np.int64)
        p = np.asarray(priorities, np.float64)
        if p.shape != indices.shape or not np.all(np.isfinite(p)) or np.any(p <= 0):
            raise ValueError("priorities must be finite, > 0 and one per index.")
        keep = self.data["valid"][indices]  # skip slots evicted since they were sampled
        assert self.tree is not None
        self.tree.update(indices[keep], p[keep] ** self.alpha)
        self.max_priority = max(self.max_priority, float(p.max()))

    # --- checkpointing ---------------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Arrays as tensors, scalars as ints/floats, the generator's state as a plain dict."""
        return {
            "data": {k: torch.from_numpy(v.copy()) for k, v in self.data.items()},
            "tree": None if self.tree is None else torch.from_numpy(self.tree.tree.copy()),
            "demo_size": self.demo_size,
            "demo_transitions": self.demo_transitions,
            "next_slot": self.next_slot,
            "max_priority": self.max_priority,
            "rng": self.rng.bit_generator.state,
            "capacity": self.capacity,
            "store_keys": list(self.store_keys),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state["capacity"] != self.capacity or list(state["store_keys"]) != list(self.store_keys):
            raise ValueError(
                f"the stored replay buffer (capacity {state['capacity']}, keys {state['store_keys']}) does not match "
                f"this one (capacity {self.capacity}, keys {list(self.store_keys)})."
            )
        self.data = migrate.replay_data({k: v.numpy().copy() for k, v in state["data"].items()})
        if state["tree"] is None:
            self.tree = None
        else:
            n = next(iter(self.data.values())).shape[0]
            self.tree = SumTree(n)
            self.tree.tree[:] = state["tree"].numpy()
        self.demo_size = int(state["demo_size"])
        self.demo_transitions = int(state["demo_transitions"])
        self.next_slot = int(state["next_slot"])
        self.max_priority = float(state["max_priority"])
        self.rng.bit_generator.state = state["rng"]


__all__ = ["Batch", "DEMO_REWARD_RULES", "DETECTION_KEYS", "Episode", "PrioritizedReplay", "SumTree",
           "effective_sample_size", "episode_from_demo", "first_success_step", "relabel_demo_rewards"]
