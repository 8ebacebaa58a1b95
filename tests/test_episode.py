"""One episode type and one recorder: demos, PointReach demos, the book's rollouts and the training loop's own
episodes are the same ``Episode``, recorded by the same ``EpisodeRecorder``."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ddpgfd_core.run import demos
from ddpgfd_core.algo import replay
from ddpgfd_core.presets import make_config
from ddpgfd_core.envs.toy import PointReachEnv, collect_demos
from ddpgfd_core.envs.episode import Episode, EpisodeRecorder, FunctionPolicy, record_episode
from ddpgfd_core.algo.replay import DETECTION_KEYS
from ddpgfd_core.run.train import Trainer

torch.set_num_threads(1)


def test_every_producer_returns_the_one_episode_type():
    assert demos.DemoEpisode is Episode and replay.Episode is Episode
    (demo,) = collect_demos(1, seed=3)
    assert type(demo) is Episode and demo.seed == 3 and len(demo) == demo.obs["state"].shape[0] - 1
    assert replay.episode_from_demo(demo).seed == 3


def test_episode_fields_are_keyword_only():
    with pytest.raises(TypeError):
        Episode({}, np.zeros((1, 2)), np.zeros(1))  # type: ignore[misc]


def test_recorder_step_by_step_equals_record_episode():
    env = PointReachEnv(action_dims=2)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (env.horizon, 2)).astype(np.float32)
    it = iter(actions)
    whole = record_episode(env, FunctionPolicy(lambda obs: next(it)), seed=11)
    rec = EpisodeRecorder(demos.OBS_KEYS)
    obs, info = env.reset(seed=11)
    rec.start(obs, info)
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        rec.step(a, obs, r, info)
        if term or trunc:
            break
    stepped = rec.finish(terminated=term, success=info["is_success"], seed=11)
    assert stepped.obs.keys() == whole.obs.keys()
    for k in whole.obs:
        assert np.array_equal(stepped.obs[k], whole.obs[k]) and stepped.obs[k].dtype == whole.obs[k].dtype
    assert np.array_equal(stepped.actions, whole.actions) and np.array_equal(stepped.rewards, whole.rewards)
    assert (stepped.success, stepped.terminated, stepped.seed) == (whole.success, whole.terminated, whole.seed)


def test_recorder_copies_rows_and_checks_what_it_is_given():
    rec = EpisodeRecorder(["state", "object_pos"], info_keys=("object_pos",), dtype=None)
    state = np.zeros(2)
    rec.start({"state": state}, {"object_pos": np.ones(3)})
    state += 5  # an env that reuses its arrays must not change what was recorded
    assert rec.rows["state"][0].tolist() == [0.0, 0.0] and rec.rows["object_pos"][0].dtype == np.float32
    with pytest.raises(KeyError):
        rec.step(np.zeros(2), {"state": state}, 0.0, {})  # no default for a missing info row
    with pytest.raises(ValueError, match="no step was recorded"):
        EpisodeRecorder(["state"]).finish(terminated=False, success=False)
    with pytest.raises(ValueError, match="recorded with other keys"):
        EpisodeRecorder(["state", "image"]).resume({"state": [np.zeros(2)]}, [], [])


def test_the_training_loop_records_what_a_rollout_of_its_actions_records(tmp_path):
    cfg = make_config("ours", task="point_reach", action_dims=2, obs="state", steps=120, pretrain_steps=0,
                      demo_episodes=2, eval_every=1000, progress=False, actor_hidden=(16, 16),
                      critic_hidden=(16, 16), batch_size=16, demo_reset_start=0.0, demo_reset_end=0.0)
    trainer = Trainer(cfg, tmp_path / "run")
    seeds: list[int] = []
    reset = trainer.env.reset
    trainer.env.reset = lambda seed=None, **kw: (seeds.append(seed), reset(seed=seed, **kw))[1]
    stored: list[Episode] = []
    add = trainer.replay.add_episode
    trainer.replay.add_episode = lambda e, **kw: (stored.append(e), add(e, **kw))[1]
    trainer.run()
    assert stored, "the run finished no episode"
    keys = [*trainer.replay.store_keys, *DETECTION_KEYS]
    env = PointReachEnv(action_dims=2)
    for e, seed in zip(stored, seeds):
        it = iter(e.actions)
        again = record_episode(env, FunctionPolicy(lambda obs: next(it)), seed=seed, keys=keys,
                               info_keys=DETECTION_KEYS, dtype=None)
        for k in keys:
            assert np.allclose(e.obs[k], again.obs[k]), k
        assert np.array_equal(e.rewards, again.rewards) and e.success == again.success
