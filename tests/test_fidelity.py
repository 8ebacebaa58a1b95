"""The fidelity fixes of issue 14, each against the behaviour it replaces: the demo share of a batch, the fair
Eq. 7 labels, demo resets before the demo's first success, a constant beta, and an object off the table as an
absorbing end. Each test would fail on the code before the fix."""

from __future__ import annotations

import json
from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest
import torch

from ddpgfd_core.presets import ABLATIONS, make_config
from ddpgfd_core.envs import KUKA_ENV_IDS
from ddpgfd_core.algo.replay import (Episode, PrioritizedReplay, effective_sample_size, first_success_step,
                                relabel_demo_rewards)
from ddpgfd_core.run.train import Trainer, demo_reset_choices, importance_exponent

torch.set_num_threads(1)


def _episode(t: int, rng: np.random.Generator, rewards: np.ndarray | None = None) -> Episode:
    return Episode(obs={"state": rng.normal(size=(t + 1, 3)).astype(np.float32)},
                   actions=rng.normal(size=(t, 2)).astype(np.float32),
                   rewards=np.zeros(t, np.float32) if rewards is None else np.asarray(rewards, np.float32),
                   success=rewards is not None and bool(rewards[-1]))


def _buffer_with_gradient_priorities(demo_fraction: float, agent_transitions: int = 20_000) -> PrioritizedReplay:
    """20 demos of 50 steps and an agent region, priorities as the paper's formula gives them in a run:
    |grad_a Q|^2 of 10-20 dominating, eps_D = 0.1 on demos."""
    rng = np.random.default_rng(0)
    rb = PrioritizedReplay(agent_transitions + 100, 0.98, np.random.default_rng(1), ("state",), n_step=1,
                           demo_fraction=demo_fraction)
    rb.add_demos([_episode(50, rng) for _ in range(20)])
    for _ in range(agent_transitions // 50):
        rb.add_episode(_episode(49, rng))
    valid = np.flatnonzero(rb.data["valid"])
    demo = rb.data["is_demo"][valid]
    rb.update_priorities(valid, rng.uniform(10, 20, valid.size) + 1e-6 + 0.1 * demo)
    return rb


# --- 1. the demo share of a batch -----------------------------------------------------------------------------
def test_demo_share_stays_at_its_target_when_gradient_priorities_dominate():
    rb = _buffer_with_gradient_priorities(0.25)
    shares = [rb.sample(64, 0.4).is_demo.float().mean().item() for _ in range(50)]
    assert shares == [0.25] * 50  # 16 of 64 rows, every batch


def test_one_sum_tree_lets_the_demo_share_collapse():
    """The paper's sampling (demo_fraction = 0): 1,000 demo rows among 20,000 agent rows of similar priority get
    about their count's share (~5 %), far below the 25 % the fix guarantees."""
    rb = _buffer_with_gradient_priorities(0.0)
    share = np.mean([rb.sample(64, 0.4).is_demo.float().mean().item() for _ in range(50)])
    assert share < 0.10


def test_region_weights_are_importance_weights_within_each_region():
    """Equal priorities inside each region (demos 10x the agent's): every weight is 1, although a demo is far more
    likely to be drawn than under one sum tree; with unequal priorities the weights follow (N_r P_r(i))^-beta."""
    rng = np.random.default_rng(0)
    rb = PrioritizedReplay(2000, 0.98, np.random.default_rng(1), ("state",), n_step=1, demo_fraction=0.5)
    rb.add_demos([_episode(10, rng) for _ in range(5)])
    for _ in range(20):
        rb.add_episode(_episode(9, rng))
    valid = np.flatnonzero(rb.data["valid"])
    demo = rb.data["is_demo"][valid]
    rb.update_priorities(valid, np.where(demo, 10.0, 1.0))
    batch = rb.sample(32, beta=1.0)
    assert batch.is_demo.sum().item() == 16
    assert torch.allclose(batch.weights, torch.ones(32, dtype=batch.weights.dtype))
    # one agent slot 100x as likely as its peers: it is drawn often and gets the smallest weight
    hot = valid[~demo][0]
    rb.update_priorities(np.array([hot]), np.array([100.0]))
    batch = rb.sample(32, beta=1.0)
    rows = np.flatnonzero(batch.indices == hot)
    assert rows.size > 0 and np.isclose(batch.weights[rows[0]].item(), batch.weights.min().item())


def test_only_demos_while_the_agent_region_is_empty():
    rng = np.random.default_rng(0)
    rb = PrioritizedReplay(500, 0.98, np.random.default_rng(1), ("state",), n_step=1, demo_fraction=0.25)
    rb.add_demos([_episode(10, rng) for _ in range(3)])
    assert rb.demo_rows(64) == 64 and rb.sample(64).is_demo.all()


def test_effective_sample_size():
    assert effective_sample_size(np.ones(64)) == pytest.approx(64.0)
    assert effective_sample_size(np.r_[1.0, np.zeros(63)]) == pytest.approx(1.0)


def test_runs_log_the_demo_share_and_the_effective_sample_size(tmp_path):
    cfg = make_config("ours", task="point_reach", obs="state", action_dims=2, steps=200, pretrain_steps=20,
                      demo_episodes=5, eval_every=100, eval_episodes=3, batch_size=32, progress=False,
                      actor_hidden=(16,), critic_hidden=(16,), updates_per_step=1.0)
    Trainer(cfg, tmp_path / "run").run()
    lines = [json.loads(x) for x in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    evals = [x for x in lines if x["kind"] == "eval"]
    # all-demo batches until the first agent episode is stored (step 20), then 8 of 32 rows in every batch
    assert evals[0]["demo_fraction"] > 0.25 and evals[1]["demo_fraction"] == pytest.approx(0.25)
    assert all(0 < x["is_ess"] <= 1 for x in evals)
    assert all(0 <= x["buffer_demo_start"] <= 1 and 0 <= x["buffer_span"] <= x["env_steps"] for x in evals)


# --- 2. the fair Eq. 7 ----------------------------------------------------------------------------------------
ENV_REWARDS = np.array([0, 0, 0, 1, 1, 1, 0, 1, 1], np.float32)  # reached the goal at t=3, held it (one slip)


def test_the_fair_eq7_never_labels_a_demo_step_0_where_the_env_paid_1():
    rule = make_config("rainbow_ddpg").replay.demo_reward
    r = relabel_demo_rewards(ENV_REWARDS, True, rule)
    assert not np.any((r == 0) & (ENV_REWARDS == 1))
    # the literal Eq. 7 does, at every at-goal step but the last
    literal = relabel_demo_rewards(ENV_REWARDS, True, "sparse_last")
    assert np.sum((literal == 0) & (ENV_REWARDS == 1)) == 4


def test_sparse_cut_ends_the_demo_at_its_first_success_as_a_terminal_step():
    rng = np.random.default_rng(0)
    rb = PrioritizedReplay(100, 0.9, np.random.default_rng(1), ("state",), n_step=3, demo_reward="sparse_cut")
    demo = _episode(len(ENV_REWARDS), rng, ENV_REWARDS)
    assert first_success_step(demo.rewards) == 3
    assert rb.add_demos([demo]) == 4  # a_0 .. a_3
    batch = rb.get(np.arange(4))
    assert batch.reward.tolist() == [0, 0, 0, 1]
    assert batch.discount[3].item() == 0.0 and batch.discount_n[1].item() == 0.0  # terminal, no bootstrap past it
    assert np.allclose(batch.reward_n.numpy()[1], 0.9**2)


def test_no_relabel_ablation_is_the_fair_rule():
    assert make_config("ours", ("no_relabel",)).replay.demo_reward == make_config("rainbow_ddpg").replay.demo_reward


# --- 3. demo resets -------------------------------------------------------------------------------------------
def test_no_demo_reset_starts_at_or_after_the_demos_first_success():
    train = make_config("ours").train
    demo = _episode(len(ENV_REWARDS) + 6, np.random.default_rng(0), np.r_[np.zeros(6), ENV_REWARDS])
    first = first_success_step(demo.rewards)  # 9: s_10 is the first state at the goal
    n = demo_reset_choices(demo, train)
    assert n - 1 <= first - train.demo_reset_margin  # the longest prefix keeps the margin
    old = demo_reset_choices(demo, SimpleNamespace(demo_reset_before_success=False, demo_reset_margin=5))
    assert old == len(demo) and old - 1 > first  # before the fix: up to the last step


def test_demo_resets_in_a_run_start_before_success(tmp_path):
    cfg = make_config("ours", task="point_reach", obs="state", action_dims=2, steps=400, pretrain_steps=0,
                      demo_episodes=5, eval_every=400, eval_episodes=2, batch_size=16, progress=False,
                      actor_hidden=(16,), critic_hidden=(16,), demo_reset_start=1.0, demo_reset_end=1.0)
    trainer = Trainer(cfg, tmp_path / "run")
    starts = []
    real = trainer._start_episode

    def spy():
        obs = real()
        starts.append(trainer.state.ep_prefix)
        return obs

    trainer._start_episode = spy
    trainer.run()
    longest = max(demo_reset_choices(d, cfg.train) for d in trainer.demos) - 1
    firsts = [first_success_step(d.rewards) for d in trainer.demos]
    assert starts and max(starts) <= longest and max(starts) <= max(firsts) - cfg.train.demo_reset_margin


def test_the_reset_schedule_does_not_stretch_with_the_budget():
    for steps in (200_000, 500_000):
        assert make_config("ours", steps=steps).train.demo_reset_steps == 40_000


# --- 4. beta --------------------------------------------------------------------------------------------------
def test_beta_is_constant_by_default_and_anneals_under_the_ablation():
    r = make_config("ours").replay
    assert importance_exponent(r.beta0, r.beta_end, 10**6, 200_000) == r.beta0 == 0.4
    r1 = make_config("ours", ("beta_to_1",)).replay
    assert importance_exponent(r1.beta0, r1.beta_end, 100_000, 200_000) == pytest.approx(0.7)


# --- 5. an object off the table ---------------------------------------------------------------------------------
@pytest.mark.parametrize("terminal", [True, False])
def test_an_object_off_the_table_is_a_terminal_end(terminal):
    env = gym.make(KUKA_ENV_IDS["pick_and_place"], action_dims=4, lost_terminal=terminal)
    env.reset(seed=0)
    sim = env.unwrapped
    sim.task.is_lost = lambda _sim: True  # as if the cube had been pushed off
    _, _, terminated, truncated, info = env.step(np.zeros(4, np.float32))
    assert info["object_lost"] and (terminated, truncated) == (terminal, not terminal)
    env.close()


def test_every_fix_has_an_ablation_switch():
    for name in ("no_demo_share", "beta_to_1", "old_resets", "lost_truncated", "eq7_sparse_last", "eq7_sparse_cut"):
        assert name in ABLATIONS
    cfg = make_config("ours", ("no_demo_share", "old_resets", "lost_truncated"))
    assert cfg.replay.demo_fraction == 0 and not cfg.train.demo_reset_before_success
    assert cfg.env.make_kwargs()["lost_terminal"] is False


# --- issue 15: the detection head trained before RL ------------------------------------------------------------
def test_detection_pretraining_lowers_the_detection_error_and_is_logged(tmp_path):
    cfg = make_config("ours", task="point_reach", obs="pixels", action_dims=2, image_size=16, conv_filters=8,
                      conv_layers=2, image_dense=32, obs_hidden=16, actor_hidden=(16,), critic_hidden=(16,), steps=20,
                      pretrain_steps=0, demo_episodes=5, detection_pretrain_steps=300, detection_scenes=6,
                      eval_every=20, eval_episodes=1, batch_size=32, progress=False, lr_actor=1e-3)
    trainer = Trainer(cfg, tmp_path / "run")
    images, targets = trainer.detection_frames()
    assert len(images) == len(targets) == 5 * 21 + 6 * 6  # 5 demos of 20 steps, 6 scenes of 5 random steps
    trainer.run()
    line = json.loads((tmp_path / "run" / "metrics.jsonl").read_text().splitlines()[0])
    assert line["kind"] == "detection_pretrain" and line["detection_updates"] == 300
    for name in ("object", "gripper", "target"):  # about 0.7 -> 0.1 (arena units) in this run
        assert line[f"det_err_{name}"] < 0.3 * line[f"first_det_err_{name}"]
    assert trainer.agent.detection_updates == 300
    resumed = Trainer.from_checkpoint(tmp_path / "run")  # done once: a resumed run does not repeat it
    assert not resumed._detection_pretraining_due()


def test_no_detection_pretraining_without_a_detection_loss(tmp_path):
    cfg = make_config("aac", task="point_reach", action_dims=2, image_size=16, conv_filters=8, image_dense=32,
                      obs_hidden=16, actor_hidden=(16,), critic_hidden=(16,), steps=10, eval_every=10,
                      eval_episodes=1, batch_size=8, progress=False)
    assert cfg.train.detection_pretrain_steps > 0 and cfg.agent.lambda_det == 0
    trainer = Trainer(cfg, tmp_path / "run")
    assert not trainer._detection_pretraining_due()
