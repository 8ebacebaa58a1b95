"""Agent: acting, one update's bookkeeping, delayed actor / Polyak targets, pixel actor, round trip; config checks."""

from __future__ import annotations

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import torch

import ddpgfd_core  # noqa: F401
from ddpgfd_core.algo.agent import Agent, AgentSpec
from ddpgfd_core.config import AgentConfig, EnvConfig, ReplayConfig, TrainConfig
from ddpgfd_core.presets import make_config
from ddpgfd_core.envs.toy import PointReachEnv, collect_demos
from ddpgfd_core.algo.networks import TwinCritic
from ddpgfd_core.algo.replay import PrioritizedReplay, episode_from_demo

torch.set_num_threads(1)
SMALL = dict(actor_hidden=(32, 32), critic_hidden=(32, 32), conv_filters=8, image_dense=32, obs_hidden=16)


def setup(obs: str = "state", seed: int = 0, **agent_kw):
    env = gym.make("ddpgfd/PointReach-v0", obs_mode=obs, image_size=16)
    spec = AgentSpec.from_env(env, obs == "pixels")
    agent = Agent(AgentConfig(**{**SMALL, **agent_kw}), spec, seed)
    kwargs = {"obs_mode": obs, "image_size": 16}
    replay = PrioritizedReplay(500, 0.98, np.random.default_rng(seed), spec.obs_keys, n_step=5)
    replay.add_demos([episode_from_demo(d) for d in collect_demos(4, 10_000, kwargs)])
    return env, agent, replay


def test_act_bounds_determinism_and_noise():
    env, agent, _ = setup(noise_sigma=0.5)
    obs, _ = env.reset(seed=3)
    a0, a1 = agent.act(obs, explore=False), agent.act(obs, explore=False)
    assert a0.shape == (2,) and a0.dtype == np.float32 and np.array_equal(a0, a1)
    noisy = np.stack([agent.act(obs, explore=True) for _ in range(200)])
    assert np.all(np.abs(noisy) <= 1.0) and noisy.std(axis=0).min() > 0.2
    _, ou_agent, _ = setup(exploration="ou", noise_sigma=0.1)
    ou = np.stack([ou_agent.act(obs, explore=True) for _ in range(50)]) - ou_agent.act(obs, explore=False)
    assert np.corrcoef(ou[:-1, 0], ou[1:, 0])[0, 1] > 0.5  # OU noise is correlated in time
    _, rand_agent, _ = setup(random_eps=1.0)
    rand = np.stack([rand_agent.act(obs, explore=True) for _ in range(300)])
    assert rand.min() < -0.9 and rand.max() > 0.9


def test_update_bookkeeping_delay_and_polyak():
    _, agent, replay = setup(policy_delay=2, tau=0.1)
    actor_before = [p.detach().clone() for p in agent.actor.parameters()]
    target_before = [p.detach().clone() for p in agent.critic_target.parameters()]
    batch = replay.sample(16, 0.4)
    out = agent.update(batch)
    assert {"critic_loss", "critic_loss_1", "critic_loss_n", "critic_l2", "q_mean", "td_abs"} <= out.keys()
    assert "actor_loss" not in out  # delayed: first actor step at update 2
    assert all(torch.equal(a, b) for a, b in zip(actor_before, agent.actor.parameters()))
    prio = out["priorities"]
    assert prio.shape == (16,) and np.all(prio > 0)
    assert np.all(prio >= 0.1)  # every sample is a demo here: eps_D = 0.1 is added
    replay.update_priorities(batch.indices, prio)
    out = agent.update(replay.sample(16, 0.4))
    assert {"actor_loss", "actor_bc", "q_filter_pass", "q_demo", "q_pi_demo"} <= out.keys()
    assert not all(torch.equal(a, b) for a, b in zip(actor_before, agent.actor.parameters()))
    # Polyak: target <- 0.9 target + 0.1 online
    for tb, t, o in zip(target_before, agent.critic_target.parameters(), agent.critic.parameters()):
        assert torch.allclose(t, 0.9 * tb + 0.1 * o.detach(), atol=1e-6)


def test_pretrain_on_demos_reduces_bc_loss():
    _, agent, replay = setup(lr_actor=1e-3, lambda_q=0.0, q_filter=False)
    first = agent.pretrain(replay, 20, 32)
    agent.pretrain(replay, 300, 32)
    later = agent.pretrain(replay, 20, 32)
    assert later["actor_bc"] < 0.5 * first["actor_bc"]
    assert later["demo_fraction"] == 1.0


def test_pixel_actor_detection_head_and_update():
    env, agent, replay = setup("pixels", lambda_det=1.0)
    obs, _ = env.reset(seed=0)
    assert obs["image"].shape == (16, 16, 3) and obs["image"].dtype == np.uint8
    assert agent.act(obs, explore=True).shape == (2,)
    batch = replay.sample(8)
    assert batch.obs["image"].dtype == torch.uint8
    action, det = agent.actor(batch.obs)
    assert action.shape == (8, 2) and det.shape == (8, 9)
    for _ in range(2):
        out = agent.update(batch)
    assert {"det_err_object", "det_err_gripper", "det_err_target", "actor_detection"} <= out.keys()


def test_twin_critic_equals_two_separate_critics():
    torch.manual_seed(0)
    critic = TwinCritic(4, 2, (8, 8), n_critics=2)
    s, a = torch.randn(5, 4), torch.randn(5, 2)
    q = critic(s, a)
    x = torch.cat([s, a], -1)
    for k in range(2):
        h = x
        for i, (w, b) in enumerate(zip(critic.weights, critic.biases)):
            h = h @ w[k] + b[k]
            if i < len(critic.weights) - 1:
                h = torch.relu(h)
        assert torch.allclose(q[k], h[:, 0], atol=1e-6)
    assert torch.allclose(critic.q1(s, a), q[0], atol=1e-6)


def test_seeded_init_and_no_global_rng_use():
    torch.manual_seed(123)
    before = torch.random.get_rng_state()
    _, a, _ = setup(seed=5)
    assert torch.equal(before, torch.random.get_rng_state())
    _, b, _ = setup(seed=5)
    assert all(torch.equal(x, y) for x, y in zip(a.actor.parameters(), b.actor.parameters()))


def test_state_dict_round_trip_continues_bit_for_bit():
    _, a, replay = setup(target_noise=0.2)
    for _ in range(3):
        a.update(replay.sample(16))
    _, b, _ = setup(seed=99, target_noise=0.2)
    b.load_state_dict(a.state_dict())
    batch = replay.sample(16)
    out_a, out_b = a.update(batch), b.update(batch)
    assert out_a["critic_loss"] == out_b["critic_loss"]
    assert all(torch.equal(x, y) for x, y in zip(a.actor.parameters(), b.actor.parameters()))
    obs = {"state": np.zeros(4, np.float32)}
    assert np.array_equal(a.act(obs, True), b.act(obs, True))
    _, c, _ = setup(critic_hidden=(16, 16))
    with pytest.raises(ValueError, match="does not fit this configuration"):
        c.load_state_dict(a.state_dict())


# --- configuration ----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: AgentConfig(lr_actor=-1e-3), "lr_actor=-0.001 is not allowed; use a number in (0.0, 1.0)"),
        (lambda: AgentConfig(gamma=1.0), "gamma=1.0 is not allowed"),
        (lambda: ReplayConfig(demo_reward="ones"), "demo_reward='ones' is not allowed; use one of"),
        (lambda: EnvConfig(task="pick"), "task='pick' is not allowed; use one of 'pick_and_place'"),
        (lambda: EnvConfig(action_dims=3), "action_dims=3 is not allowed; the Kuka tasks take 4 or 5"),
        (lambda: TrainConfig(batch_size=0), "batch_size=0 is not allowed; use an integer >= 1"),
        (lambda: make_config("ours", obs="pixels", her_k=4, actor_inputs="robot"),
         "her_k=4 is not allowed; HER with pixels needs the goal among the actor's numbers"),
        (lambda: make_config("ours", obs="pixels", encoder="frozen", detection_pretrain_steps=0),
         "encoder='frozen' is not allowed; a frozen encoder is trained only by the detection pre-training"),
        (lambda: AgentConfig(actor_inputs="goal"), "actor_inputs='goal' is not allowed; use one of 'full_state'"),
        (lambda: make_config("sac"), "method='sac' is not allowed"),
        (lambda: make_config("ours", bogus=1), "override bogus=1 is not allowed"),
    ],
)
def test_config_errors_are_one_clear_sentence(make, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")) as info:
        make()
    assert str(info.value).count(". ") == 0 and str(info.value).endswith(".")


def test_presets_and_overrides():
    ours, rainbow = make_config("ours"), make_config("rainbow_ddpg")
    # one default everywhere (issue 16): state observations and 5-D actions, but for aac, a pixel method by definition
    assert (ours.env.obs, ours.env.action_dims, make_config("aac").env.obs) == ("state", 5, "pixels")
    assert ours.agent.twin_critics and ours.replay.demo_reward == "all_ones"
    assert ours.agent.lambda_det > 0 and ours.agent.q_filter and ours.train.pretrain_steps > 0
    assert rainbow.replay.demo_reward == "env" and rainbow.train.demo_reset_start == 0.9  # the fair Eq. 7
    assert make_config("her").replay.her_k == 4 and make_config("ddpg").train.demo_episodes == 0
    cfg = make_config("ours", task="point_reach", obs="state", batch_size=7, agent__gamma=0.9)
    assert (cfg.env.obs, cfg.train.batch_size, cfg.agent.gamma) == ("state", 7, 0.9)
    assert type(cfg).from_dict(cfg.to_dict()) == cfg


def test_point_reach_env_interface():
    env = gym.make("ddpgfd/PointReach-v0", action_dims=5, obs_mode="pixels", image_size=12)
    obs, info = env.reset(seed=7)
    assert env.action_space.shape == (5,)
    assert set(obs) == {"observation", "achieved_goal", "desired_goal", "state", "image"}
    assert obs["image"].shape == (12, 12, 3)
    assert all(info[k].shape == (3,) for k in ("object_pos", "gripper_pos", "target_pos"))
    again, _ = env.reset(seed=7)
    assert all(np.array_equal(obs[k], again[k]) for k in obs)
    steps, truncated = 0, False
    while not truncated:
        obs, r, terminated, truncated, info = env.step(env.action_space.sample())
        assert not terminated and r == env.unwrapped.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
        steps += 1
    assert steps == env.unwrapped.horizon
    batch = env.unwrapped.compute_reward(np.zeros((4, 2)), np.array([[0, 0], [0.05, 0], [1, 0], [0, 0.2]]), None)
    assert batch.tolist() == [1, 1, 0, 0]
    assert all(d.success for d in collect_demos(5, 0, {"action_dims": 5}))
    with pytest.raises(ValueError, match="obs_mode='rgb' is not allowed"):
        PointReachEnv(obs_mode="rgb")


def test_running_norm_matches_numpy_and_is_identity_before_data():
    from ddpgfd_core.algo.networks import RunningNorm

    norm = RunningNorm(3, clip=5.0, min_std=1e-2)
    x = torch.tensor([[1.0, 2.0, 3.0]])
    assert torch.equal(norm(x), x)  # identity before any update
    rng = np.random.default_rng(0)
    a = rng.normal([0.5, -2.0, 0.03], [0.1, 3.0, 0.0], size=(200, 3)).astype(np.float32)
    b = rng.normal([0.5, -2.0, 0.03], [0.1, 3.0, 0.0], size=(50, 3)).astype(np.float32)
    norm.update(torch.from_numpy(a))
    norm.update(torch.from_numpy(b))  # two updates = one update on all rows
    both = np.concatenate([a, b]).astype(np.float64)
    np.testing.assert_allclose(norm.mean.numpy(), both.mean(0), rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(norm.std.numpy(), np.maximum(both.std(0), 1e-2), rtol=1e-4)
    z = norm(torch.from_numpy(both).float()).numpy()
    np.testing.assert_allclose(z[:, :2].mean(0), 0.0, atol=1e-4)
    np.testing.assert_allclose(z[:, :2].std(0), 1.0, atol=1e-3)
    far = norm(torch.tensor([[100.0, 100.0, 100.0]]))
    assert torch.equal(far, torch.full((1, 3), 5.0))  # clipped


def test_agent_normalises_inputs_and_stores_the_statistics():
    env, agent, replay = setup()
    obs, _ = env.reset(seed=0)
    before = agent.act(obs, explore=False)
    states = np.stack([env.reset(seed=s)[0]["state"] for s in range(50)]) * 100.0 + 7.0
    agent.observe({"state": states})
    assert torch.allclose(agent.norm["state"].mean, torch.from_numpy(states.mean(0)), atol=1e-3)
    assert not np.array_equal(agent.act(obs, explore=False), before)  # the actor now sees normalised input
    env2, other, _ = setup(seed=5)
    other.load_state_dict(agent.state_dict())
    assert np.array_equal(other.act(obs, explore=False), agent.act(obs, explore=False))
    _, plain, _ = setup(normalize_obs=False)
    plain.observe({"state": states})
    assert torch.equal(plain.norm["state"].count, torch.zeros((), dtype=torch.float64))
    state = agent.state_dict()
    del state["norm"]
    with pytest.raises(ValueError, match="has no 'norm' entry"):
        other.load_state_dict(state)


def test_critic_l2_as_weight_decay_equals_the_loss_term():
    """The agent applies critic_l2 * sum ||W||^2 as Adam's coupled weight decay 2 * critic_l2 on the weights: the
    critic after one update must equal a critic trained with the L2 term inside the loss (fp32, 1e-6)."""
    from ddpgfd_core.algo import losses as L

    env, agent, replay = setup(critic_l2=0.05, lambda_n=0.5, priority_lambda=0.0, policy_delay=10)
    reference = TwinCritic(agent.spec.state_dim, agent.spec.action_dim, SMALL["critic_hidden"], 2)
    reference.load_state_dict(agent.critic.state_dict())
    opt = torch.optim.Adam(reference.parameters(), lr=agent.config.lr_critic)
    batch = replay.sample(16, 0.4)
    normed = batch._replace(obs=agent.normalize(batch.obs), next_obs=agent.normalize(batch.next_obs),
                            next_obs_n=agent.normalize(batch.next_obs_n))
    y_1, y_n = agent._targets(normed, True)
    q = reference(normed.obs["state"], normed.action)
    loss = L.critic_loss(q, y_1, y_n, weights=normed.weights, lambda_n=0.5, critic_l2=0.05,
                         weight_matrices=reference.weight_matrices()).loss
    opt.zero_grad()
    loss.backward()
    opt.step()
    out = agent.update(batch)
    assert out["critic_loss"] == pytest.approx(loss.item(), rel=1e-5)
    for (name, a), b in zip(agent.critic.state_dict().items(), reference.state_dict().values()):
        assert torch.allclose(a, b, atol=1e-6), name


def test_a_checkpoint_from_before_the_weight_decay_loads_and_continues():
    """Before the critic's L2 became Adam's weight decay, its optimiser had one parameter group; such a state
    loads (split into the weights' and the biases' groups, moments kept) and the agent trains on."""
    env, agent, replay = setup(critic_l2=1e-4)
    agent.update(replay.sample(8, 0.4))
    state = agent.state_dict()
    opt = state["critic_opt"]
    merged = [i for g in opt["param_groups"] for i in g["params"]]
    state["critic_opt"] = {"state": opt["state"], "param_groups": [{**opt["param_groups"][0], "params": merged,
                                                                     "weight_decay": 0.0}]}
    other = setup(critic_l2=1e-4)[1]
    other.load_state_dict(state)
    layers = len(other.critic.weights)
    assert [len(g["params"]) for g in other.critic_opt.param_groups] == [layers, layers]
    assert other.critic_opt.param_groups[0]["weight_decay"] == pytest.approx(2e-4)
    for i in opt["state"]:
        assert torch.equal(other.critic_opt.state_dict()["state"][i]["exp_avg"], opt["state"][i]["exp_avg"])
    other.update(replay.sample(8, 0.4))


@pytest.mark.parametrize("hidden", [(8,), (16, 8, 8)])
def test_action_gradient_by_hand_equals_autograd(hidden):
    """The priorities' grad_a Q1, back-propagated by hand through critic 1 only, equals autograd's (fp32, 1e-5),
    and the Q values are those of ``forward``."""
    from ddpgfd_core.algo import losses as L

    torch.manual_seed(0)
    critic = TwinCritic(6, 3, hidden, n_critics=2)
    s, a = torch.randn(32, 6), torch.randn(32, 3)
    q, grad = critic.forward_with_action_grad(s, a)
    a_req = a.clone().requires_grad_(True)
    q_ref = critic(s, a_req)
    assert torch.allclose(q, q_ref, atol=1e-6)
    (ref,) = torch.autograd.grad(q_ref[0].sum(), a_req)
    assert torch.allclose(grad, ref, atol=1e-5) and not grad.requires_grad
    assert torch.allclose(L.action_gradient_sq(grad), ref.pow(2).sum(-1), atol=1e-5)


@pytest.mark.skipif(not any(__import__("shutil").which(c) for c in ("cc", "gcc", "clang")),
                    reason="torch.compile's CPU backend needs a C compiler, and this machine has none")
def test_compiled_networks_give_the_eager_update_and_checkpoint():
    """``compile_networks=True`` (torch.compile of the update's methods) gives the eager agent's losses on the same
    weights and batches (fp32, 1e-5), keeps the state_dict keys, and loads an eager checkpoint."""
    _, eager, replay = setup(target_noise=0.2)
    _, compiled, _ = setup(target_noise=0.2, compile_networks=True)
    compiled.load_state_dict(eager.state_dict())
    assert compiled.state_dict().keys() == eager.state_dict().keys()
    for _ in range(3):
        batch = replay.sample(16)
        a, c = eager.update(batch), compiled.update(batch)
        for key in ("critic_loss", "actor_loss"):
            if key in a:
                assert c[key] == pytest.approx(a[key], rel=1e-5, abs=1e-7), key
        assert np.allclose(c["priorities"], a["priorities"], rtol=1e-4, atol=1e-7)
    for x, y in zip(eager.actor.parameters(), compiled.actor.parameters()):
        assert torch.allclose(x, y, rtol=1e-4, atol=1e-6)
    obs = {"state": np.zeros(4, np.float32)}
    assert np.allclose(eager.act(obs, True), compiled.act(obs, True), atol=1e-5)


def test_deterministic_actions_from_a_polyak_average_of_the_actor():
    """``policy_average_tau``: the average follows average <- (1 - rate) average + rate actor after each actor
    step, starts from the pre-trained actor, gives the deterministic actions (exploring stays with the actor), is
    checkpointed and exported; at 0 (the default) there is no average and nothing changes."""
    _, plain, _ = setup()
    assert plain.actor_average is None and "actor_average" not in plain.state_dict()
    _, agent, replay = setup(policy_delay=1, policy_average_tau=0.25)
    agent.pretrain(replay, 3, 16)
    assert all(torch.equal(a, b) for a, b in zip(agent.actor_average.parameters(), agent.actor.parameters()))
    before = [p.detach().clone() for p in agent.actor_average.parameters()]
    agent.update(replay.sample(16, 0.4))
    for b, avg, online in zip(before, agent.actor_average.parameters(), agent.actor.parameters()):
        assert torch.allclose(avg, 0.75 * b + 0.25 * online.detach(), atol=1e-6)
    assert not all(torch.equal(a, b) for a, b in zip(agent.actor_average.parameters(), agent.actor.parameters()))
    obs = {"state": np.full(4, 0.3, np.float32)}
    inputs = agent.normalize({"state": torch.as_tensor(obs["state"]).unsqueeze(0)})
    with torch.no_grad():
        by_average = agent.actor_average(inputs)[0][0].numpy()
        by_actor = agent.actor(inputs)[0][0].numpy()
    assert np.allclose(agent.act(obs, False), np.clip(by_average, -1, 1), atol=1e-6)
    assert not np.allclose(by_average, by_actor)
    _, copy_, _ = setup(seed=5, policy_delay=1, policy_average_tau=0.25)
    copy_.load_state_dict(agent.state_dict())
    assert np.array_equal(copy_.act(obs, False), agent.act(obs, False))
    _, policy, _ = setup(seed=7, policy_average_tau=0.25)
    policy.load_policy_state(agent.policy_state())  # the exported policy is the averaged one
    assert np.allclose(policy.act(obs, False), agent.act(obs, False), atol=1e-6)
    _, from_plain, _ = setup(seed=9, policy_delay=1, policy_average_tau=0.25)
    from_plain.load_state_dict(plain.state_dict())  # a checkpoint without an average: it starts from the actor
    assert all(torch.equal(a, b) for a, b in zip(from_plain.actor_average.parameters(), plain.actor.parameters()))


PAGE_FAULT_PROBE = """
import resource, sys, torch
from torch import nn
from ddpgfd_core.algo.agent import keep_freed_memory_in_heap
torch.set_num_threads(1)
net = nn.Sequential(nn.Conv2d(3, 32, 3, 2, 1), nn.ReLU())  # the pixel actor's first layer on 128 target images
x = torch.rand(128, 3, 64, 64).contiguous(memory_format=torch.channels_last)
tuned = keep_freed_memory_in_heap() if sys.argv[1] == "tuned" else False
with torch.no_grad():
    for _ in range(5):
        net(x)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(20):
        net(x)
    print(int(tuned), resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_keep_freed_memory_in_heap_removes_the_page_faults_of_large_activations():
    """Without the setting each 16 MB activation comes from a fresh mmap (one page fault per 4 KB, 4,096 a tensor, at
    every pass); with it the same twenty passes fault at most while the heap first grows to hold them (once, where
    the process's earlier allocations left the heap short), a small fraction of the default's."""
    faults = {}
    for mode in ("default", "tuned"):
        out = subprocess.run([sys.executable, "-c", PAGE_FAULT_PROBE, mode], capture_output=True, text=True,
                             check=True).stdout.split()
        faults[mode] = (int(out[0]), int(out[1]))
    assert faults["tuned"][0] == 1, "mallopt did not take effect"
    assert faults["default"][1] >= 20 * 4096  # a fresh 16 MB tensor at every pass
    assert faults["tuned"][1] <= 4096 + 100  # at most one heap growth of one tensor's size
    assert faults["tuned"][1] < faults["default"][1] / 10
