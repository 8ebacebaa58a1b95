"""Each stored format an older version wrote, built by hand, read by today's loaders through ``migrate``."""

from __future__ import annotations

import numpy as np
import torch

from ddpgfd_core import migrate
from ddpgfd_core.presets import RunConfig, make_config


def test_a_config_from_before_actor_inputs_reads_as_the_inputs_it_had():
    for goal, inputs in ((True, "robot_goal"), (False, "robot")):
        d = make_config("ours", obs="pixels").to_dict()
        del d["agent"]["actor_inputs"], d["agent"]["encoder"]
        d["agent"]["actor_goal"] = goal
        cfg = RunConfig.from_dict(d)
        assert (cfg.agent.actor_inputs, cfg.agent.encoder) == (inputs, "end_to_end")
    d = make_config("ours", obs="pixels").to_dict()
    del d["agent"]["actor_inputs"]  # written before either field: the robot's numbers
    assert RunConfig.from_dict(d).agent.actor_inputs == "robot"


def test_a_config_from_before_the_fidelity_fixes_keeps_what_that_run_did():
    d = make_config("ours", obs="pixels").to_dict()
    for section, fields in migrate.LEGACY_DEFAULTS.items():
        for name in fields:
            d[section].pop(name, None)
    old = RunConfig.from_dict(d)
    for section, fields in migrate.LEGACY_DEFAULTS.items():
        for name, value in fields.items():
            assert getattr(getattr(old, section), name) == value, f"{section}.{name}"
    assert old.env.make_kwargs()["lost_terminal"] is False  # a lost object was truncated then
    toy = make_config("ours", task="point_reach").to_dict()
    del toy["replay"]["demo_fraction"]
    assert "lost_terminal" not in RunConfig.from_dict(toy).env.env_kwargs  # PointReach has no object to lose
    today = make_config("ours", obs="pixels").to_dict()
    assert RunConfig.from_dict(today).to_dict() == today  # a current config passes through unchanged
    assert RunConfig.from_dict(today).replay.demo_fraction == 0.25 and "lost_terminal" not in today["env"]["env_kwargs"]


def test_a_critic_optimiser_with_one_group_is_split_into_weights_and_biases():
    w, b = torch.nn.Parameter(torch.ones(2, 2)), torch.nn.Parameter(torch.zeros(2))
    one = torch.optim.Adam([w, b], lr=1e-3)
    (w.sum() + b.sum()).backward()
    one.step()
    stored = one.state_dict()
    split = migrate.critic_opt_state(stored, weight_tensors=1, weight_decay=2e-4)
    assert [g["params"] for g in split["param_groups"]] == [[0], [1]]
    assert [g["weight_decay"] for g in split["param_groups"]] == [2e-4, 0.0]
    two = torch.optim.Adam([{"params": [w], "weight_decay": 2e-4}, {"params": [b], "weight_decay": 0.0}], lr=1e-3)
    two.load_state_dict(split)
    assert torch.equal(two.state[w]["exp_avg"], one.state[w]["exp_avg"])  # the moments carry over
    again = migrate.critic_opt_state(two.state_dict(), weight_tensors=1, weight_decay=5.0)
    assert [g["weight_decay"] for g in again["param_groups"]] == [2e-4, 0.0]  # today's format: untouched


def test_an_agent_from_before_detection_pretraining_and_the_averaged_actor():
    state = {"actor": {"w": 1}}
    done = migrate.agent_state(dict(state), averaged_actor=True)
    assert done["detection_updates"] == migrate.NEVER_PRETRAINED and done["actor_average"] is state["actor"]
    assert "actor_average" not in migrate.agent_state(dict(state), averaged_actor=False)
    assert migrate.agent_state({"actor": {}, "detection_updates": 7}, averaged_actor=False)["detection_updates"] == 7


def test_a_replay_buffer_from_before_the_step_stamps():
    data = migrate.replay_data({"reward": np.ones(4, np.float32)})
    assert data["stored_at"].tolist() == [0, 0, 0, 0] and data["demo_start"].tolist() == [False] * 4
    stamped = {"reward": np.ones(2), "stored_at": np.array([5, 6]), "demo_start": np.array([True, False])}
    assert migrate.replay_data(dict(stamped))["stored_at"].tolist() == [5, 6]
    assert migrate.replay_data({}) == {}


def test_a_real_agent_from_before_detection_pretraining_loads():
    """End to end: an Agent's own state without ``detection_updates`` loads into a fresh Agent, which then never
    pre-trains (the critic optimiser's split is tested end to end in tests/test_agent.py)."""
    from ddpgfd_core.run.build import build_run

    cfg = make_config("ours", task="point_reach", seed=0, steps=10)
    state = build_run(cfg).agent.state_dict()
    del state["detection_updates"]
    other = build_run(cfg).agent
    other.load_state_dict(state)
    assert other.detection_updates == migrate.NEVER_PRETRAINED
