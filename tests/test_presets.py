"""Every method preset builds and trains a few updates on every Kuka task; the ablation switches do one thing each."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ddpgfd_core.presets import ABLATIONS, METHODS, make_config
from ddpgfd_core.envs import KUKA_ENV_IDS
from ddpgfd_core.run.train import Trainer

torch.set_num_threads(1)
TINY = dict(actor_hidden=(16,), critic_hidden=(16,), conv_layers=2, conv_filters=4, image_dense=16, obs_hidden=8,
            image_size=16, batch_size=16, eval_episodes=1, eval_every=10**6, checkpoint_every=10**6, progress=False)


@pytest.mark.parametrize("task", sorted(KUKA_ENV_IDS))
@pytest.mark.parametrize("method", METHODS)
def test_preset_builds_and_updates_on_every_task(tmp_path, task, method):
    kw = dict(TINY, task=task, steps=150, learning_starts=100)  # one episode (50-70 steps) ends before updates
    cfg = make_config(method, **kw)
    if cfg.train.demo_episodes:
        cfg = make_config(method, **kw, demo_episodes=2, pretrain_steps=5)
    trainer = Trainer(cfg, tmp_path / "run")
    before = [p.detach().clone() for p in trainer.agent.critic.parameters()]
    summary = trainer.run()
    assert summary["env_steps"] == 150 and summary["updates"] > 0
    after = list(trainer.agent.critic.parameters())
    assert any(not torch.equal(a, b) for a, b in zip(before, after))  # the critic learned something
    assert all(torch.isfinite(p).all() for p in trainer.agent.actor.parameters())
    assert (trainer.replay.demo_transitions > 0) == (cfg.train.demo_episodes > 0)
    if method == "aac":  # pixel actor with HER: it reads the goal as numbers, which the replay relabels
        assert trainer.agent.actor.input_keys == ("image", "state") and trainer.replay.her_k == 4
        assert trainer.replay.state_goal_slice is not None  # where HER rewrites the goal inside the state


def test_each_ablation_changes_only_its_fields():
    base = make_config("ours").to_dict()
    for name, changes in ABLATIONS.items():
        cfg = make_config("ours", ablations=(name,)).to_dict()
        changed = {(s, k) for s in ("env", "agent", "replay", "train") for k in base[s] if base[s][k] != cfg[s][k]}
        assert {k for _, k in changed} <= set(changes), name
        for section, key in changed:
            assert cfg[section][key] == changes[key]
    assert make_config("ours", ablations=("no_bc",)).agent.lambda_bc == 0.0
    assert make_config("ours", ablations=("4d",)).env.action_dims == 4
    both = make_config("ours", ablations=("no_per", "no_nstep"), n_step=3)  # explicit overrides win
    assert not both.replay.prioritized and both.agent.lambda_n == 0.0 and both.replay.n_step == 3
    with pytest.raises(ValueError, match="ablation='no_such' is not allowed; use one of"):
        make_config("ours", ablations=("no_such",))
    labelled = make_config("ours+no_bc+4d")
    assert labelled.method == "ours" and labelled.ablations == ("no_bc", "4d") and labelled.label == "ours+no_bc+4d"
    assert labelled.agent.lambda_bc == 0.0 and labelled.env.action_dims == 4
    assert type(labelled).from_dict(labelled.to_dict()) == labelled


def test_an_ablation_read_from_another_methods_runs_has_that_methods_configuration():
    from ddpgfd_core.analysis.ablations import SAME_CONFIG_AS, ablation_table

    for label, twin in SAME_CONFIG_AS.items():
        a, b = make_config(label).to_dict(), make_config(twin).to_dict()
        assert {s: a[s] for s in ("env", "agent", "replay", "train")} == {s: b[s] for s in ("env", "agent", "replay",
                                                                                            "train")}, label
    entry = dict(task="pick_and_place", obs="state", action_dims=5, seeds=[0], folders=["f"], env_steps=[200_000],
                 target_steps=[200_000], finished=[True], n_seeds=1, n_finished=1, mean=0.9, ci_low=0.9, ci_high=0.9,
                 iqm=0.9, final_test=[0.97], n_tested=1, test_mean=0.97, test_ci_low=0.97, test_ci_high=0.97)
    entries = [dict(entry, method="ours"), dict(entry, method="rainbow_ddpg"), dict(entry, method="ours+no_bc")]
    markdown, rows = ablation_table(entries)
    assert [r["method"] for r in rows] == ["ours", "ours+no_bc", "ours+no_relabel (= rainbow_ddpg)"]
    assert "| ours+no_relabel (= rainbow_ddpg) |" in markdown and rows[-1]["test_pct"] == 97.0
    own = ablation_table([*entries, dict(entry, method="ours+no_relabel", test_mean=0.5)])[1]
    assert own[-1]["method"] == "ours+no_relabel" and own[-1]["test_pct"] == 50.0  # its own runs win


def test_cli_ablate_flag(tmp_path):
    from ddpgfd_core.cli import main
    import json

    out = tmp_path / "run"
    assert main(["train", "--task", "point_reach", "--method", "ours", "--steps", "30", "--seed", "0", "--out", str(out),
                 "--ablate", "no_bc", "--ablate", "no_per", "--set", "action_dims=2", "--set", "progress=false",
                 "--set", "pretrain_steps=5", "--set", "demo_episodes=2", "--set", "eval_every=30",
                 "--set", "eval_episodes=1", "--set", "actor_hidden=[8]", "--set", "critic_hidden=[8]",
                 "--set", "batch_size=16"]) == 0
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["ablations"] == ["no_bc", "no_per"]
    assert json.loads((out / "provenance.json").read_text())["label"] == "ours+no_bc+no_per"
    assert cfg["agent"]["lambda_bc"] == 0.0 and cfg["replay"]["prioritized"] is False
    assert np.isfinite(json.loads((out / "metrics.jsonl").read_text().splitlines()[-1])["critic_loss"])


def test_changes_from_preset_lists_only_hand_set_fields():
    cfg = make_config("ours+no_per", task="stack", obs="state", demo_episodes=100, her_k=4, seed=3, steps=5)
    assert cfg.changes_from_preset() == {"train.demo_episodes": 100, "replay.her_k": 4}
    assert make_config("aac", task="irregular", action_dims=4).changes_from_preset() == {}


@pytest.mark.parametrize("native", [True, False])
def test_the_bf16_encoder_follows_the_cpu_unless_set_and_the_stored_config_records_the_choice(monkeypatch, native):
    """bf16 convs pay only where the CPU multiplies bf16 in hardware (an AVX2-only CPU ran a pixel update 8x
    slower with them): the default follows ``machine.native_bf16``; an explicit value wins; the run's stored
    config holds the resolved bool, so a resume on another machine trains as the run began."""
    from ddpgfd_core.config import AgentConfig
    from ddpgfd_core.presets import RunConfig

    monkeypatch.setattr("ddpgfd_core.machine.native_bf16", lambda: native)
    assert AgentConfig().bf16_encoder is native
    assert AgentConfig(bf16_encoder=not native).bf16_encoder is (not native)
    stored = make_config("ours", obs="pixels").to_dict()
    assert stored["agent"]["bf16_encoder"] is native
    monkeypatch.setattr("ddpgfd_core.machine.native_bf16", lambda: not native)  # another machine resumes it
    assert RunConfig.from_dict(stored).agent.bf16_encoder is native


def test_the_default_buffer_keeps_every_transition_of_a_state_run_and_caps_pixels():
    from ddpgfd_core.run.build import PIXEL_CAPACITY, replay_capacity
    steps, horizon = 200_000, 50
    state = make_config("ours", task="stack", steps=steps)
    assert state.replay.capacity == 0
    # an episode of T steps takes T + 1 slots: the 5e4-slot buffer of before kept a quarter of this run
    assert replay_capacity(state) >= steps + steps // horizon
    assert replay_capacity(make_config("rainbow_ddpg", steps=steps)) == replay_capacity(state)
    assert replay_capacity(make_config("ours", obs="pixels", steps=steps)) == PIXEL_CAPACITY
    assert replay_capacity(make_config("ours", ablations=("small_buffer",), steps=steps)) == 50_000
    assert replay_capacity(make_config("ours", capacity=1234, steps=steps)) == 1234
