"""The Kuka environments: Gymnasium API, reward, seeding, bad arguments, long random runs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import ddpgfd_core  # noqa: F401  (registers the ids)
from ddpgfd_core.envs import KUKA_ENV_IDS
from ddpgfd_core.envs.demonstrators import ScriptedDemonstrator
from ddpgfd_core.envs.kuka_env import KukaGoalEnv
from ddpgfd_core.envs.tasks.base import DISTANCE_THRESHOLD, goal_reached
from ddpgfd_core.envs.tasks.irregular import object_files

TASKS = sorted(KUKA_ENV_IDS)


@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("obs_mode", ["state", "pixels"])
@pytest.mark.parametrize("action_dims", [4, 5])
def test_check_env(task: str, obs_mode: str, action_dims: int) -> None:
    env = gym.make(KUKA_ENV_IDS[task], action_dims=action_dims, obs_mode=obs_mode, image_size=32)
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    assert env.action_space.shape == (action_dims,)
    assert env.observation_space.contains(obs)
    assert ("image" in obs) == (obs_mode == "pixels")
    env.close()


def test_spaces_and_detection_targets() -> None:
    env = gym.make(KUKA_ENV_IDS["stack"], action_dims=5)
    obs, info = env.reset(seed=3)
    assert obs["observation"].shape == (15,)
    assert obs["achieved_goal"].shape == obs["desired_goal"].shape == (6,)
    assert obs["state"].shape == (15 + 2 * 16 + 6,)
    for key in ("object_pos", "gripper_pos", "target_pos"):
        assert info[key].shape == (3,)
    np.testing.assert_allclose(info["object_pos"], obs["achieved_goal"][:3])
    np.testing.assert_allclose(info["target_pos"], obs["desired_goal"][:3])
    np.testing.assert_allclose(info["gripper_pos"], obs["observation"][7:10])
    # block A's goal is 5 cm above block B's start
    np.testing.assert_allclose(obs["desired_goal"][:3] - obs["desired_goal"][3:], [0, 0, 0.05], atol=1e-6)


def test_three_centimetre_boundary() -> None:
    goal = np.zeros((4, 3))
    achieved = np.array([[0.0299, 0, 0], [0.0301, 0, 0], [0, 0.02, 0.02], [0, 0.022, 0.022]])
    np.testing.assert_array_equal(goal_reached(achieved, goal), [1.0, 0.0, 1.0, 0.0])
    assert DISTANCE_THRESHOLD == 0.03
    # stacking: both blocks must be within 3 cm of their own goals
    dg = np.zeros((3, 6))
    ag = np.array([[0.01, 0, 0, 0.01, 0, 0], [0.01, 0, 0, 0.04, 0, 0], [0.04, 0, 0, 0, 0, 0]])
    np.testing.assert_array_equal(goal_reached(ag, dg), [1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="same shape"):
        goal_reached(np.zeros(3), np.zeros(6))


@pytest.mark.parametrize("task", TASKS)
def test_batched_compute_reward_equals_step_reward(task: str) -> None:
    from ddpgfd_core.envs.demonstrators import make_demonstrator

    env = gym.make(KUKA_ENV_IDS[task], action_dims=5)
    demo = make_demonstrator(env)
    ags, dgs, rewards, successes = [], [], [], []
    for seed in (11, 12):
        obs, _ = env.reset(seed=seed)
        demo.reset()
        done = False
        while not done:
            obs, r, term, trunc, info = env.step(demo.act(obs))
            ags.append(obs["achieved_goal"])
            dgs.append(obs["desired_goal"])
            rewards.append(r)
            successes.append(info["is_success"])
            done = term or trunc
            assert not term  # success never terminates
    batched = env.unwrapped.compute_reward(np.stack(ags), np.stack(dgs), {})
    np.testing.assert_array_equal(batched, np.asarray(rewards, dtype=np.float32))
    np.testing.assert_array_equal(batched, np.asarray(successes, dtype=np.float32))
    assert set(np.unique(batched)) <= {0.0, 1.0}
    assert batched.max() == 1.0  # the demonstrator reached the goal: both values were compared


def _rollout(env: gym.Env, seed: int, n: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    out = [obs["state"].copy()]
    for _ in range(n):
        obs, r, *_ = env.step(rng.uniform(-1, 1, env.action_space.shape))
        out.append(np.append(obs["state"], r))
    return out


@pytest.mark.parametrize("task", TASKS)
def test_same_seed_same_episode_bit_for_bit(task: str) -> None:
    env_a = gym.make(KUKA_ENV_IDS[task], action_dims=5)
    env_b = gym.make(KUKA_ENV_IDS[task], action_dims=5)
    first = _rollout(env_a, 5, 30)
    _rollout(env_a, 6, 17)  # other episodes in between must not matter
    _rollout(env_b, 99, 40)
    for again in (_rollout(env_a, 5, 30), _rollout(env_b, 5, 30)):
        for x, y in zip(first, again):
            np.testing.assert_array_equal(x, y)
    other = _rollout(env_a, 7, 1)
    assert not np.array_equal(first[0], other[0])


def _replay(env: gym.Env, seed: int, actions: list[np.ndarray]) -> np.ndarray:
    obs, _ = env.reset(seed=seed)
    states = [obs["state"]]
    for a in actions:
        obs, *_ = env.step(a)
        states.append(obs["state"])
    return np.stack(states)


def test_contact_rich_episodes_replay_exactly_whatever_came_before() -> None:
    """Grasps, drops and pushes (the demonstrator with heavy noise) create and destroy contact pairs in an order
    that depends on earlier episodes; the solver must not depend on that order (resume and demo resets replay a
    seed and its actions and need the very same states). Before pairs were sorted, seeds 23, 28 and 29 drifted."""
    env = gym.make(KUKA_ENV_IDS["pick_and_place"], action_dims=5).unwrapped
    demonstrator, rng = ScriptedDemonstrator(env), np.random.default_rng(1)
    recorded = []
    for seed in range(30):
        obs, _ = env.reset(seed=seed)
        demonstrator.reset()
        actions, states = [], [obs["state"]]
        for _ in range(env.horizon):
            actions.append(np.clip(demonstrator.act(obs) + 0.5 * rng.normal(size=5), -1, 1).astype(np.float32))
            obs, _, terminated, truncated, _ = env.step(actions[-1])
            states.append(obs["state"])
            if terminated or truncated:
                break
        recorded.append((seed, actions, np.stack(states)))
    fresh = gym.make(KUKA_ENV_IDS["pick_and_place"], action_dims=5).unwrapped
    for seed, actions, states in recorded[::-1]:  # another history: the same env in reverse order, a new env
        np.testing.assert_array_equal(_replay(env, seed, actions), states, err_msg=f"seed {seed}, same env")
        np.testing.assert_array_equal(_replay(fresh, seed, actions), states, err_msg=f"seed {seed}, new env")


def test_pixels_are_deterministic_and_show_motion() -> None:
    env = gym.make(KUKA_ENV_IDS["pick_and_place"], action_dims=4, obs_mode="pixels", image_size=48)
    o1, _ = env.reset(seed=1)
    o2, _ = env.reset(seed=1)
    np.testing.assert_array_equal(o1["image"], o2["image"])
    assert o1["image"].shape == (48, 48, 3) and o1["image"].dtype == np.uint8
    for _ in range(5):
        o3, *_ = env.step(np.array([0.0, 0.0, -1.0, 1.0]))
    assert np.abs(o3["image"].astype(int) - o1["image"].astype(int)).sum() > 0


def test_render_is_separate_from_observation() -> None:
    env = gym.make(KUKA_ENV_IDS["pick_and_place"], render_mode="rgb_array", render_size=(160, 120))
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    plain = gym.make(KUKA_ENV_IDS["pick_and_place"])
    plain.reset(seed=0)
    assert plain.render() is None


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"task": "juggle"}, "Unknown task 'juggle'"),
        ({"action_dims": 3}, "action_dims must be 4 or 5, got 3"),
        ({"image_size": 0}, "image_size must be an integer from 8 to 512 pixels, got 0"),
        ({"obs_mode": "depth"}, "obs_mode must be one of"),
        ({"task": "irregular", "split": "validation"}, "split must be one of"),
    ],
)
def test_bad_arguments_raise_one_clear_sentence(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        KukaGoalEnv(**kwargs)


def test_bad_action_is_rejected() -> None:
    env = gym.make(KUKA_ENV_IDS["pick_and_place"], action_dims=4)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be 4 finite numbers"):
        env.step(np.array([0.0, 0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="action must be 4 finite numbers"):
        env.step(np.zeros(5))


def test_irregular_split_is_sorted_disjoint_and_seeded() -> None:
    train, test = object_files("train"), object_files("test")
    assert len(train) == 899 and len(test) == 100  # 900 / 100, minus object 168 whose mesh is NaN
    assert train == sorted(train) and not set(train) & set(test)
    assert all(f.split("/")[-2].endswith("0") for f in test)
    env = gym.make(KUKA_ENV_IDS["irregular"], split="test")
    env.reset(seed=4)
    first = env.unwrapped.task.object_file
    env.reset(seed=5)
    env.reset(seed=4)
    assert env.unwrapped.task.object_file == first and first in test


def test_environments_in_one_process_are_independent() -> None:
    a = gym.make(KUKA_ENV_IDS["pick_and_place"])
    b = gym.make(KUKA_ENV_IDS["pick_and_place"])
    oa, _ = a.reset(seed=2)
    b.reset(seed=3)
    for _ in range(10):
        b.step(b.action_space.sample())
    oa2, _ = a.reset(seed=2)
    np.testing.assert_array_equal(oa["state"], oa2["state"])
    assert a.unwrapped.sim.client._client != b.unwrapped.sim.client._client


@pytest.mark.slow
def test_irregular_state_says_how_large_the_object_is() -> None:
    env = gym.make(KUKA_ENV_IDS["irregular"], action_dims=5).unwrapped
    sizes = []
    for seed in range(6):
        obs, _ = env.reset(seed=seed)
        assert obs["state"].shape == (15 + 16 + 6 + 3,)
        vertices, com = env.task.world_vertices(env.sim), obs["achieved_goal"]
        np.testing.assert_allclose(obs["state"][31:37], np.concatenate([vertices.min(0) - com, vertices.max(0) - com]),
                                   atol=1e-6)
        below, above = obs["state"][31:34], obs["state"][34:37]
        assert np.all(below < 0) and np.all(above > 0)
        np.testing.assert_allclose(com[2] + below[2], 0.0, atol=0.003)  # it rests on the table (z = 0)
        sizes.append(above - below)
    assert np.ptp(np.array(sizes), axis=0).min() > 0.005  # the objects differ from episode to episode
    cube = gym.make(KUKA_ENV_IDS["pick_and_place"], action_dims=5)
    assert cube.reset(seed=0)[0]["state"].shape == (15 + 16 + 3,)  # a cube's size never changes: not in the state


@pytest.mark.parametrize("task", TASKS)
def test_ten_thousand_random_steps(task: str) -> None:
    env = gym.make(KUKA_ENV_IDS[task], action_dims=5)
    env.action_space.seed(0)
    obs, _ = env.reset(seed=0)
    lost = 0
    for _ in range(10_000):
        obs, r, term, trunc, info = env.step(env.action_space.sample())
        for key in ("observation", "achieved_goal", "desired_goal", "state"):
            assert np.all(np.isfinite(obs[key])), key
        pos = obs["achieved_goal"].reshape(-1, 3)
        off_table = np.any(pos[:, 2] < -0.05) or np.any(np.abs(pos[:, 1]) > 0.49)
        assert not off_table or (info["object_lost"] and term and not trunc), "an object left the table without being reported as a terminal end"
        if info["object_lost"]:
            lost += 1
        if term or trunc:
            obs, _ = env.reset()
    assert lost < 200  # random actions rarely push objects off the table


def test_workspace_limits_are_enforced() -> None:
    from ddpgfd_core.envs.kuka_env import WORKSPACE_HIGH, WORKSPACE_LOW

    env = gym.make(KUKA_ENV_IDS["pick_and_place"], action_dims=5)
    env.reset(seed=0)
    for push in ([1, 1, 1], [-1, -1, -1]):
        for _ in range(45):
            obs, *_ = env.step(np.array([*push, 0.0, 1.0]))
        tcp = obs["observation"][7:10]
        assert np.all(tcp <= WORKSPACE_HIGH + 0.01) and np.all(tcp >= WORKSPACE_LOW - 0.01), tcp
    # the yaw stays within its range however long it is pushed
    for _ in range(30):
        obs, *_ = env.step(np.array([0.0, 0.0, 0.0, 1.0, 1.0]))
    from ddpgfd_core.envs.robot import YAW_LIMIT

    assert abs(obs["observation"][13]) <= YAW_LIMIT + 0.02


def test_four_dimensional_actions_keep_the_yaw_fixed() -> None:
    env = gym.make(KUKA_ENV_IDS["pick_and_place"], action_dims=4)
    env.reset(seed=0)
    for _ in range(20):
        obs, *_ = env.step(env.action_space.sample())
    assert abs(obs["observation"][13]) < 0.02


@pytest.mark.parametrize("task", TASKS)
def test_state_ends_with_the_desired_goal(task: str) -> None:
    env = gym.make(KUKA_ENV_IDS[task])
    obs, _ = env.reset(seed=1)
    np.testing.assert_array_equal(obs["state"][env.unwrapped.state_goal_slice], obs["desired_goal"])


def test_elongated_objects_are_wider_than_the_open_fingers_and_replay_exactly() -> None:
    """The controlled Table 2 set: each object's long side is wider than the open fingers (10 cm) and its short
    side fits; episodes are deterministic under reset(seed) and the same actions on one machine.

    Whether a shipped demo replays onto its stored states depends on the machine as well: the file replayed exactly
    where it was recorded (2026-12-15, this test then asserted it), and on this workplace's AMD EPYC machine of
    2026-12-18, with the same pinned wheels, some of these contact-rich episodes drift by up to 0.26 m
    (pick-and-place and stacking stay within 1e-4). So this test asserts what holds on every machine: a replay is
    repeatable, and one that leaves the stored states is refused in one sentence."""
    from ddpgfd_core.run.demos import DemoFileError, episode_images, load_demos, make_env
    from ddpgfd_core.envs.demonstrators import OPEN_GAP
    from ddpgfd_core.envs.tasks.irregular import narrowest_yaw

    env = gym.make(KUKA_ENV_IDS["elongated"])
    for seed in range(4):
        obs, _ = env.reset(seed=seed)
        task = env.unwrapped.task
        assert task.shape in ("box", "capsule") and task.dimensions[0] > OPEN_GAP > task.dimensions[1]
        _, narrow = narrowest_yaw(task.world_vertices(env.unwrapped.sim)[:, :2])
        assert narrow < OPEN_GAP
        again, _ = env.reset(seed=seed)
        np.testing.assert_array_equal(obs["state"], again["state"])
    env.close()
    demos = load_demos("data/demos/elongated_5d.npz")
    ep = demos.episodes[0]
    replays = []
    for _ in range(2):
        env = make_env(demos.env_kwargs, obs_mode="state")
        states = [env.reset(seed=ep.seed)[0]["state"]]
        states += [env.step(a)[0]["state"] for a in ep.actions]
        env.close()
        replays.append(np.stack(states))
    np.testing.assert_array_equal(replays[0], replays[1])
    drift = float(np.max(np.abs(replays[0] - ep.obs["state"])))
    if drift <= 1e-4:  # the recording machine's CPU: the images come back
        assert episode_images(demos, 0, 16).shape == (len(ep.actions) + 1, 16, 16, 3)
    else:
        with pytest.raises(DemoFileError, match=f"Replaying episode 0 drifts {drift:.2e} from the stored states"):
            episode_images(demos, 0, 16)


def test_an_action_of_another_shape_or_kind_and_an_unknown_render_mode_are_refused():
    import gymnasium as gym

    for env_id, dims in (("ddpgfd/KukaPickAndPlace-v0", 4), ("ddpgfd/PointReach-v0", 2)):
        env = gym.make(env_id, action_dims=dims, disable_env_checker=True)
        env.reset(seed=0)
        for bad in (np.zeros((2, 2)) if dims == 4 else np.zeros((2, 1)), np.ones(dims, bool), np.zeros(dims + 1),
                    np.array([np.nan] * dims)):
            with pytest.raises(ValueError, match=f"action must be {dims} finite numbers in"):
                env.step(bad)
        env.step(np.zeros(dims, np.float32))  # the action space's own shape
        env.step([0.0] * dims)
        env.close()
    with pytest.raises(ValueError, match="render_mode='nonsense' is not allowed; use None or 'rgb_array'"):
        gym.make("ddpgfd/PointReach-v0", render_mode="nonsense", disable_env_checker=True)
