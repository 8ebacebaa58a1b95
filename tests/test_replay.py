"""Replay buffer: sum tree, importance weights, demo region, n-step returns, demo relabelling, HER."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from ddpgfd_core.algo.replay import Episode, PrioritizedReplay, SumTree, relabel_demo_rewards

torch.set_num_threads(1)


# --- sum tree against brute force ---------------------------------------------------------------------------------
@settings(max_examples=60, deadline=None)
@given(
    capacity=st.integers(1, 40),
    updates=st.lists(st.tuples(st.integers(0, 39), st.integers(0, 9)), min_size=1, max_size=60),
    data=st.data(),
)
def test_sum_tree_matches_brute_force(capacity, updates, data):
    tree, brute = SumTree(capacity), np.zeros(capacity)
    for i, p in updates:  # integer priorities: every sum below is exact in float64
        i %= capacity
        tree.update([i], [p])
        brute[i] = p
    assert tree.total == brute.sum()
    assert np.array_equal(tree[np.arange(capacity)], brute)
    for n in range(capacity + 1):
        assert tree.prefix_sum(n) == brute[:n].sum()
    if brute.sum() > 0:
        us = np.array(data.draw(st.lists(st.integers(0, int(brute.sum()) - 1), min_size=1, max_size=20))) + 0.5
        expected = np.searchsorted(np.cumsum(brute), us, side="right")
        found = tree.find(us)
        assert np.array_equal(found, expected)
        assert np.all(brute[found] > 0)  # zero-priority leaves are never sampled


def test_sum_tree_batched_update_last_duplicate_wins():
    tree = SumTree(5)
    tree.update([1, 3, 1], [2.0, 4.0, 7.0])
    assert tree[1] == 7.0 and tree.total == 11.0


# --- helpers ------------------------------------------------------------------------------------------------------
def make_episode(t: int, start: float = 0.0, rewards=None, terminated=False, success=False, goal_dim=2) -> Episode:
    """T steps; state[i] = [start + i, ...] so a slot's observation tells its step."""
    steps = start + np.arange(t + 1, dtype=np.float32)
    state = np.stack([steps, np.zeros(t + 1), np.full(t + 1, 9.0), np.full(t + 1, 9.0)], axis=1).astype(np.float32)
    ag = np.stack([steps, np.zeros(t + 1)], axis=1).astype(np.float32)
    dg = np.full((t + 1, goal_dim), 9.0, np.float32)
    obs = {"state": state, "achieved_goal": ag, "desired_goal": dg, "object_pos": np.zeros((t + 1, 3), np.float32),
           "gripper_pos": np.ones((t + 1, 3), np.float32), "target_pos": np.full((t + 1, 3), 2.0, np.float32)}
    r = np.zeros(t, np.float32) if rewards is None else np.asarray(rewards, np.float32)
    return Episode(obs=obs, actions=np.tile(steps[:t, None], (1, 2)), rewards=r, terminated=terminated,
                   success=success)


def buffer(capacity=100, n_step=3, gamma=0.5, **kw) -> PrioritizedReplay:
    return PrioritizedReplay(capacity, gamma, np.random.default_rng(0), ("state",), n_step=n_step, **kw)


# --- n-step returns -----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("terminated", [False, True])
def test_n_step_return_hand_built_episode(terminated):
    gamma = 0.5
    rb = buffer(n_step=3, gamma=gamma)
    rb.add_episode(make_episode(5, rewards=[0, 0, 1, 0, 1], terminated=terminated))
    b = rb.get(np.arange(5))
    # R_t = sum_{j<k} gamma^j r_{t+j}, k = min(3, 5 - t)
    assert np.allclose(b.reward_n, [0 + 0 + 0.25, 0 + 0.5 + 0, 1 + 0 + 0.25, 0 + 0.5, 1.0])
    assert np.allclose(b.reward, [0, 0, 1, 0, 1])
    # bootstrap from s_{t+k} with gamma^k (not gamma^(k-1)); s_T is terminal only if the env terminated
    assert np.array_equal(b.next_obs_n["state"][:, 0], [3, 4, 5, 5, 5])
    end = 0.0 if terminated else 1.0
    assert np.allclose(b.discount_n, [gamma**3, gamma**3, gamma**3 * end, gamma**2 * end, gamma * end])
    assert np.allclose(b.discount, [gamma] * 4 + [gamma * end])
    assert np.array_equal(b.next_obs["state"][:, 0], [1, 2, 3, 4, 5])
    assert np.allclose(b.detection[0], [0, 0, 0, 1, 1, 1, 2, 2, 2])


def test_truncated_final_transition_is_not_terminal():
    rb = buffer(n_step=1, gamma=0.9)
    rb.add_episode(make_episode(2, rewards=[0, 1]))  # truncated (terminated=False), as the Kuka envs always are
    b = rb.get(np.array([1]))
    assert b.discount.item() == pytest.approx(0.9) and b.discount_n.item() == pytest.approx(0.9)


# --- priorities and weights ---------------------------------------------------------------------------------------
def test_importance_weights_and_sampling_distribution():
    alpha, beta = 0.5, 0.4
    rb = buffer(capacity=20, n_step=1, alpha=alpha)
    rb.add_episode(make_episode(4))
    rb.update_priorities(np.arange(4), np.array([1.0, 4.0, 9.0, 16.0]))
    p = np.array([1.0, 2.0, 3.0, 4.0])  # p^alpha
    probs = p / p.sum()
    b = rb.sample(8, beta)
    w = (4 * probs[b.indices]) ** -beta
    assert np.allclose(b.weights.numpy(), w / w.max(), atol=1e-6)
    counts = np.bincount(np.concatenate([rb.sample(100, beta).indices for _ in range(100)]), minlength=4)
    assert np.allclose(counts / counts.sum(), probs, atol=0.02)  # stratified sampling: close to P(i)
    with pytest.raises(ValueError, match="priorities must be finite"):
        rb.update_priorities(np.arange(2), np.array([1.0, 0.0]))


def test_uniform_replay_has_unit_weights():
    rb = buffer(prioritized=False)
    rb.add_episode(make_episode(6))
    rb.update_priorities(np.arange(3), np.array([100.0, 1.0, 1.0]))  # ignored
    b = rb.sample(32)
    assert torch.all(b.weights == 1.0)
    assert set(b.indices.tolist()) <= set(range(6))


# --- demo region ----------------------------------------------------------------------------------------------------
def test_demos_are_never_evicted_and_agent_episodes_evict_whole():
    rb = buffer(capacity=16, n_step=2)
    demo = make_episode(3, start=100.0, rewards=[0, 0, 1], success=True)
    assert rb.add_demos([demo]) == 3
    demo_state = rb.data["state"][:4].copy()
    for e in range(20):
        rb.add_episode(make_episode(5, start=1000.0 * (e + 1)))
    assert np.array_equal(rb.data["state"][:4], demo_state)
    assert rb.data["valid"][:3].all() and rb.data["is_demo"][:4].all()
    # 16 agent slots hold two whole 6-slot episodes; everything sampleable is consistent
    assert len(rb) == 3 + 2 * 5
    b = rb.get(np.flatnonzero(rb.data["valid"]))
    same_episode = (b.next_obs_n["state"][:, 0] - b.obs["state"][:, 0]) <= 2
    assert same_episode.all()
    assert b.is_demo.sum() == 3
    demo_batch = rb.sample(64, demo_only=True)
    assert demo_batch.is_demo.all() and set(demo_batch.indices.tolist()) <= {0, 1, 2}
    with pytest.raises(RuntimeError, match="before any agent episode"):
        rb.add_demos([demo])


def test_agent_region_stats_follow_what_the_buffer_holds():
    """``buffer_demo_start`` is the share of stored agent transitions from demo-state starts and ``buffer_span``
    the stamps they cover: both change as old episodes are evicted, and a checkpoint without them still loads."""
    rb = buffer(capacity=18, n_step=1)
    assert np.isnan(rb.agent_region_stats()["buffer_demo_start"])
    rb.add_demos([make_episode(3, start=100.0, rewards=[0, 0, 1], success=True)])
    for e in range(3):  # three 6-slot episodes fill the 18 agent slots: two from demo states, one fresh
        rb.add_episode(make_episode(5, start=1000.0 * (e + 1)), stamp=10 * e, demo_start=e < 2)
    assert rb.agent_region_stats() == {"buffer_demo_start": pytest.approx(2 / 3), "buffer_span": 20.0}
    for e in range(3, 6):  # three fresh ones evict all of the above
        rb.add_episode(make_episode(5, start=1000.0 * (e + 1)), stamp=10 * e)
    assert rb.agent_region_stats() == {"buffer_demo_start": 0.0, "buffer_span": 20.0}
    state = rb.state_dict()
    for key in ("stored_at", "demo_start"):
        del state["data"][key]
    old = buffer(capacity=18, n_step=1)
    old.load_state_dict(state)
    assert old.agent_region_stats()["buffer_span"] == 0.0 and len(old) == len(rb)


def test_bytes_per_transition_counts_images():
    rb = PrioritizedReplay(50, 0.9, np.random.default_rng(0), ("state", "image"), n_step=1)
    e = make_episode(4)
    e.obs["image"] = np.zeros((5, 16, 16, 3), np.uint8)
    rb.add_episode(e)
    assert rb.data["image"].dtype == np.uint8
    assert rb.bytes_per_transition() >= 16 * 16 * 3 + 4 * 4


# --- demo relabelling -----------------------------------------------------------------------------------------------
def test_demo_reward_rules():
    env_r = np.array([0, 0, 1, 1], np.float32)
    assert relabel_demo_rewards(env_r, True, "all_ones").tolist() == [1, 1, 1, 1]  # the paper
    assert relabel_demo_rewards(env_r, True, "sparse_last").tolist() == [0, 0, 0, 1]  # Eq. 7
    assert relabel_demo_rewards(env_r, True, "env").tolist() == [0, 0, 1, 1]
    assert relabel_demo_rewards(env_r, False, "all_ones").tolist() == [0, 0, 1, 1]  # failures keep env rewards
    with pytest.raises(ValueError, match="'bogus' is not allowed"):
        relabel_demo_rewards(env_r, True, "bogus")
    for rule, expected in (("all_ones", [1, 1, 1]), ("sparse_last", [0, 0, 1])):
        rb = buffer(demo_reward=rule)
        rb.add_demos([make_episode(3, rewards=[0, 1, 1], success=True)])
        assert rb.get(np.arange(3)).reward.tolist() == expected


# --- HER --------------------------------------------------------------------------------------------------------------
def reach_reward(ag, dg, info):
    return (np.linalg.norm(ag - dg, axis=-1) < 0.5).astype(np.float32)


@pytest.mark.parametrize("demo_reward", ["all_ones", "sparse_last"])
def test_her_future_relabelling(demo_reward):
    rb = PrioritizedReplay(200, 0.9, np.random.default_rng(1), ("state",), n_step=2, her_k=4, demo_reward=demo_reward,
                           compute_reward=reach_reward, state_goal_slice=slice(2, 4), prioritized=False)
    rb.add_demos([make_episode(6, start=50.0, rewards=np.zeros(6), success=True)])
    rb.add_episode(make_episode(8))
    b = rb.sample(2000)
    state = b.obs["state"].numpy()
    t = state[:, 0]
    goal_x = state[:, 2]
    relabelled = goal_x != 9.0
    demo = b.is_demo.numpy()
    assert 0.7 < relabelled[~demo].mean() < 0.9  # k/(k+1) = 0.8
    if demo_reward == "all_ones":
        assert not relabelled[demo].any()  # demo rewards are not the env's: never relabel them
    else:
        assert relabelled[demo].any()
    # the goal is an achieved goal of a later observation of the same episode: x in [t+1, T]
    agent = ~demo & relabelled
    assert np.all(goal_x[agent] >= t[agent] + 1) and np.all(goal_x[agent] <= 8)
    # goals replaced in every observation of the transition; rewards recomputed by compute_reward
    assert np.array_equal(b.next_obs_n["state"][:, 2].numpy()[relabelled], goal_x[relabelled])
    expected_r = (np.abs(t + 1 - goal_x) < 0.5).astype(np.float32)  # achieved goal after step t is t + 1
    assert np.array_equal(b.reward.numpy()[relabelled], expected_r[relabelled])


def test_her_rewrites_a_pixel_actors_goal_input_like_the_state_goal():
    # obs key "desired_goal" is what a pixel actor with actor_inputs="robot_goal" reads: relabelled with the same goal
    rb = PrioritizedReplay(200, 0.9, np.random.default_rng(2), ("state", "desired_goal"), n_step=2, her_k=4,
                           compute_reward=reach_reward, state_goal_slice=slice(2, 4), prioritized=False)
    rb.add_episode(make_episode(8))
    b = rb.sample(500)
    for obs in (b.obs, b.next_obs, b.next_obs_n):
        assert np.array_equal(obs["desired_goal"].numpy(), obs["state"][:, 2:4].numpy())
    assert (b.obs["desired_goal"][:, 0] != 9.0).any() and (b.obs["desired_goal"][:, 0] == 9.0).any()


# --- state dict ---------------------------------------------------------------------------------------------------------
def test_state_dict_round_trip_continues_identically():
    a = buffer(capacity=30)
    a.add_demos([make_episode(3, success=True)])
    for e in range(7):
        a.add_episode(make_episode(4, start=10.0 * e))
    a.update_priorities(np.array([0, 1, 5]), np.array([3.0, 0.5, 2.0]))
    b = buffer(capacity=30)
    b.load_state_dict(a.state_dict())
    for _ in range(3):
        x, y = a.sample(16, 0.7), b.sample(16, 0.7)
        assert np.array_equal(x.indices, y.indices) and torch.equal(x.weights, y.weights)
    with pytest.raises(ValueError, match="does not match"):
        buffer(capacity=31).load_state_dict(a.state_dict())
