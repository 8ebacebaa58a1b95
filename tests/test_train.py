"""Training loop: exact resume, Ctrl-C, SIGKILL safety, bad checkpoints, commands, learning on PointReach."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from ddpgfd_core.presets import make_config
from ddpgfd_core.run.train import (CHECKPOINT_FORMAT, CHECKPOINT_VERSION, CheckpointError, Trainer, evaluate,
                               load_checkpoint, resume, save_checkpoint, train)

torch.set_num_threads(1)
TOY = dict(task="point_reach", action_dims=2, actor_hidden=(32, 32), critic_hidden=(32, 32), batch_size=32,
           detection_pretrain_steps=50, detection_scenes=10,  # pixel runs: a short detection pre-training
           eval_episodes=5, progress=False, conv_filters=8, image_dense=32, obs_hidden=16, image_size=16)


def small_config(method: str = "ours", **kw):
    base = dict(TOY, obs="state", steps=300, pretrain_steps=40, demo_episodes=5, eval_every=100,
                checkpoint_every=1000, updates_per_step=1.0, demo_reset_start=0.5, demo_reset_end=0.2,
                demo_reset_steps=300, target_noise=0.1, exploration="ou", random_eps=0.1)
    return make_config(method, **{**base, **kw})


def assert_same_run(a: Trainer, b: Trainer) -> None:
    for name in ("actor", "critic", "actor_target", "critic_target"):
        for (ka, va), (kb, vb) in zip(getattr(a.agent, name).state_dict().items(),
                                      getattr(b.agent, name).state_dict().items()):
            assert ka == kb and torch.equal(va, vb), f"{name}.{ka} differs"
    sa, sb = a.agent.critic_opt.state_dict()["state"], b.agent.critic_opt.state_dict()["state"]
    assert all(torch.equal(sa[i]["exp_avg_sq"], sb[i]["exp_avg_sq"]) for i in sa)
    for k, v in a.replay.data.items():
        assert np.array_equal(v, b.replay.data[k]), f"replay {k} differs"
    assert np.array_equal(a.replay.tree.tree, b.replay.tree.tree)
    assert a.state.rng.bit_generator.state == b.state.rng.bit_generator.state
    assert (a.state.env_steps, a.state.updates, a.state.episodes) == (b.state.env_steps, b.state.updates,
                                                                       b.state.episodes)


@pytest.mark.parametrize("obs", ["state", "pixels", "pixels, frozen encoder"])
def test_resume_is_bit_for_bit(tmp_path, obs):
    steps, k = (300, 130) if obs == "state" else (120, 50)  # k is mid-episode (horizon 20)
    frozen = {"encoder": "frozen"} if "frozen" in obs else {}
    cfg = small_config(obs=obs.split(",")[0], steps=steps, demo_reset_steps=steps, **frozen)
    straight = Trainer(cfg, tmp_path / "straight")
    straight.run()
    split = Trainer(cfg, tmp_path / "split")
    first = split.run(stop_at=k)
    assert first["env_steps"] == k and split.state.ep_seed is not None  # stopped inside an episode
    resumed = Trainer.from_checkpoint(tmp_path / "split")
    resumed.run()
    assert_same_run(straight, resumed)
    lines = [json.loads(x) for x in (tmp_path / "split" / "metrics.jsonl").read_text().splitlines()]
    straight_lines = [json.loads(x) for x in (tmp_path / "straight" / "metrics.jsonl").read_text().splitlines()]
    assert [x["env_steps"] for x in lines] == [x["env_steps"] for x in straight_lines]
    assert [x.get("success_rate") for x in lines] == [x.get("success_rate") for x in straight_lines]


def test_a_frozen_encoder_is_trained_by_detection_alone_and_its_features_fill_the_buffer(tmp_path):
    cfg = small_config(obs="pixels", steps=120, encoder="frozen")
    trainer = Trainer(cfg, tmp_path / "run")
    initial = [p.detach().clone() for p in trainer.agent.actor.encoder_parameters()]
    assert trainer.replay.demo_transitions == 0  # the demos wait for the trained encoder
    seen = {}

    def first_step(t: Trainer) -> None:
        if not seen:
            seen["encoder"] = [p.detach().clone() for p in t.agent.actor.encoder_parameters()]

    trainer.run(callback=first_step)
    agent, replay = trainer.agent, trainer.replay
    assert agent.encoder_frozen and trainer.state.updates > 0
    assert any(not torch.equal(a, b) for a, b in zip(initial, seen["encoder"]))  # detection pre-training trained it
    assert all(torch.equal(a, b) for a, b in zip(seen["encoder"], agent.actor.encoder_parameters()))  # then fixed
    assert all(torch.equal(a, b) for a, b in zip(agent.actor.encoder_parameters(),
                                                 agent.actor_target.encoder_parameters()))
    assert "image" not in replay.data and replay.data["features"].shape[1:] == (cfg.agent.image_dense,)
    assert replay.demo_transitions == sum(len(e) for e in trainer.demos)
    # the stored features are the encoder's features of the demo frames, row for row
    first = trainer.demos[0]
    rows = slice(0, len(first) + 1)
    assert np.array_equal(replay.data["features"][rows], agent.encode_images(first.obs["image"]))
    # the policy acts on images as before: the same action from an image as from its stored features
    obs = {k: torch.as_tensor(v[:1]) for k, v in first.obs.items() if k in agent.actor.input_keys}
    with torch.no_grad():
        from_image = agent.actor(agent.normalize(obs))[0]
        stored = {**{k: v for k, v in obs.items() if k != "image"},
                  "features": torch.as_tensor(replay.data["features"][:1])}
        from_features = agent.actor(agent.normalize(stored))[0]
    assert torch.allclose(from_image, from_features, atol=1e-6)


def test_the_actor_reads_what_actor_inputs_names():
    from ddpgfd_core.algo.agent import Agent, AgentSpec
    from ddpgfd_core.run.build import make_env

    expected = {"full_state": ("image", "state"), "robot": ("image", "observation"),
                "robot_goal": ("image", "observation", "desired_goal")}
    for inputs, keys in expected.items():
        cfg = small_config(obs="pixels", actor_inputs=inputs)
        env = make_env(cfg)
        spec = AgentSpec.for_run(env, cfg)
        env.close()
        agent = Agent(cfg.agent, spec, 0)
        assert agent.actor.input_keys == keys
        assert agent.actor.obs_fc.in_features == sum(spec.low_dim(k) for k in keys[1:])
        assert set(spec.obs_keys) == {"state", *keys}


def test_resume_is_bit_for_bit_on_the_kuka_arm(tmp_path):
    """The real env (contacts, grasps, demo resets) with a buffer small enough to wrap: the resumed run's env is
    fresh, the straight run's has 733 steps of history, and both must see the same physics (before contact pairs
    were sorted, ``envs/sim.py``, this run drifted at env step 1010)."""
    cfg = make_config("rainbow_ddpg", task="pick_and_place", obs="state", steps=1500, pretrain_steps=50,
                      demo_episodes=3, eval_every=500, eval_episodes=3, checkpoint_every=10**6, batch_size=32,
                      progress=False, actor_hidden=(32, 32), critic_hidden=(32, 32), learning_starts=100,
                      capacity=400)
    straight = Trainer(cfg, tmp_path / "straight")
    straight.run()
    split = Trainer(cfg, tmp_path / "split")
    split.run(stop_at=733)
    assert split.state.ep_seed is not None  # stopped inside an episode
    resumed = Trainer.from_checkpoint(tmp_path / "split")
    resumed.run()
    assert_same_run(straight, resumed)


def test_resume_refuses_a_demo_file_that_changed_since_the_run_started(tmp_path):
    from ddpgfd_core.run.demos import collect_demos, save_demos

    demo_path = tmp_path / "demos.npz"
    save_demos(collect_demos("pick_and_place", 5, episodes=2, seed=1), str(demo_path), command="test")
    cfg = make_config("rainbow_ddpg", task="pick_and_place", obs="state", steps=200, pretrain_steps=5, demo_episodes=2,
                      demo_path=str(demo_path), eval_every=10**6, eval_episodes=1, batch_size=16, progress=False,
                      actor_hidden=(16,), critic_hidden=(16,), learning_starts=50)
    Trainer(cfg, tmp_path / "run").run(stop_at=60)
    assert Trainer.from_checkpoint(tmp_path / "run").state.env_steps == 60  # the same file: resumes
    save_demos(collect_demos("pick_and_place", 5, episodes=2, seed=2), str(demo_path), command="test")
    with pytest.raises(CheckpointError, match=r"the demo file .* has changed since this run started"):
        Trainer.from_checkpoint(tmp_path / "run")


def test_ctrl_c_saves_and_resume_matches(tmp_path):
    cfg = small_config(steps=200)
    straight = Trainer(cfg, tmp_path / "straight")
    straight.run()

    def press_ctrl_c(trainer: Trainer) -> None:
        if trainer.state.env_steps == 77:
            signal.raise_signal(signal.SIGINT)

    summary = Trainer(cfg, tmp_path / "split").run(callback=press_ctrl_c)
    assert summary["interrupted"] and summary["env_steps"] == 77
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # handler restored
    resumed = Trainer.from_checkpoint(tmp_path / "split")
    resumed.run()
    assert_same_run(straight, resumed)


def test_wall_clock_budget_stops_evaluates_and_resumes_exactly(tmp_path, monkeypatch):
    cfg = small_config(steps=200, eval_every=100)
    straight = Trainer(cfg, tmp_path / "straight")
    straight.run()
    # a fake clock: every call advances 1 s, so a budget of B seconds stops the run after about B clock reads
    clock = iter(range(10**9))
    monkeypatch.setattr("ddpgfd_core.run.train.time.perf_counter", lambda: float(next(clock)))
    split = Trainer(cfg, tmp_path / "split")
    summary = split.run(max_wall_s=60)
    steps = summary["env_steps"]
    assert summary["budget_reached"] and 0 < steps < 200 and not summary["interrupted"]
    evals = [json.loads(x) for x in (tmp_path / "split" / "metrics.jsonl").read_text().splitlines()]
    assert evals[-1]["env_steps"] == steps  # evaluated where the budget ran out
    monkeypatch.undo()
    # resuming with the budget already spent trains nothing and evaluates no second time: it only logs the stop
    again = Trainer.from_checkpoint(tmp_path / "split")
    assert again.run(max_wall_s=1e-9)["budget_reached"] and again.state.env_steps == steps
    lines = [json.loads(x) for x in (tmp_path / "split" / "metrics.jsonl").read_text().splitlines()]
    assert [x["kind"] for x in lines[-3:]] == ["eval", "budget_stop", "budget_stop"]
    resumed = Trainer.from_checkpoint(tmp_path / "split")
    assert resumed.state.env_steps == steps
    assert not resumed.run(max_wall_s=10**6)["budget_reached"]
    assert_same_run(straight, resumed)
    with pytest.raises(ValueError, match="max_wall_s=0 is not allowed"):
        Trainer(cfg, tmp_path / "bad").run(max_wall_s=0)


def run_python(code: str, *args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", textwrap.dedent(code), *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"})


def test_sigkill_during_checkpoint_writing_leaves_a_loadable_checkpoint(tmp_path):
    path = tmp_path / "checkpoint.pt"
    writer = run_python(
        """
        import os, sys, time, torch
        from ddpgfd_core.run import train as T
        real_replace = os.replace
        def slow_replace(src, dst):  # widen the window between the temp file and the rename
            time.sleep(0.02)
            real_replace(src, dst)
        T.os.replace = slow_replace
        for i in range(100000):
            T.save_checkpoint(sys.argv[1], {"format": T.CHECKPOINT_FORMAT, "version": T.CHECKPOINT_VERSION,
                                            "i": i, "blob": torch.full((1_000_000,), float(i))})
            print(i, flush=True)
        """,
        str(path),
    )
    assert writer.stdout.readline().strip() == "0"  # first checkpoint is complete
    for delay in (0.013, 0.029, 0.041):  # land inside torch.save, fsync and the rename
        time.sleep(delay)
        payload = load_checkpoint(path)
        assert float(payload["blob"][0]) == payload["i"]
    writer.send_signal(signal.SIGKILL)
    writer.wait()
    payload = load_checkpoint(path)
    assert torch.all(payload["blob"] == payload["i"])
    leftovers = [p for p in tmp_path.iterdir() if p.name.startswith(".checkpoint.pt.tmp")]
    assert len(leftovers) <= 1  # a partial temp file may remain; it is never read


def test_sigkill_during_training_then_resume(tmp_path):
    out = tmp_path / "run"
    trainer = run_python(
        """
        import sys, torch
        torch.set_num_threads(1)
        from ddpgfd_core.run.train import train
        train("point_reach", "her", obs="state", steps=100000, seed=0, out=sys.argv[1], action_dims=2,
              actor_hidden=(16,), critic_hidden=(16,), batch_size=16, checkpoint_every=40, eval_every=100000,
              progress=False, learning_starts=20)
        """,
        str(out),
    )
    deadline = time.time() + 60
    while not (out / "checkpoint.pt").exists() and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(0.3)
    trainer.send_signal(signal.SIGKILL)
    trainer.wait()
    steps = int(load_checkpoint(out)["loop"]["env_steps"])
    assert steps > 0 and steps % 40 == 0
    resumed = Trainer.from_checkpoint(out)
    assert resumed.state.env_steps == steps
    resumed.run(stop_at=steps + 40)
    assert load_checkpoint(out)["loop"]["env_steps"] == steps + 40


def test_corrupt_or_mismatched_checkpoint_fails_with_one_sentence(tmp_path):
    bad = tmp_path / "garbage.pt"
    bad.write_bytes(b"this is not a checkpoint")
    with pytest.raises(CheckpointError, match=r"is not a readable checkpoint \(corrupt or truncated file"):
        load_checkpoint(bad)
    Trainer(small_config(steps=20, pretrain_steps=0), tmp_path / "run").run()
    good = (tmp_path / "run" / "checkpoint.pt").read_bytes()
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(good[: len(good) // 2])
    with pytest.raises(CheckpointError, match="corrupt or truncated"):
        load_checkpoint(truncated)
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(3)}, other)
    with pytest.raises(CheckpointError, match="is not a ddpgfd_core checkpoint"):
        load_checkpoint(other)
    save_checkpoint(other, {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION + 1})
    with pytest.raises(CheckpointError, match="has checkpoint version 2; this ddpgfd_core reads version 1"):
        load_checkpoint(other)
    with pytest.raises(CheckpointError, match="there is no checkpoint at"):
        evaluate(tmp_path / "missing.pt")
    payload = load_checkpoint(tmp_path / "run")
    payload["config"]["agent"]["critic_hidden"] = [8]
    save_checkpoint(tmp_path / "mismatch.pt", payload)
    with pytest.raises(CheckpointError, match="does not match its own configuration"):
        evaluate(tmp_path / "mismatch.pt")


def test_checkpoint_loads_with_weights_only_and_commands_work(tmp_path):
    out = tmp_path / "cmd"
    summary = train("point_reach", "ddpg", obs="state", steps=80, seed=3, out=out, eval_every=40, learning_starts=10,
                    **{k: v for k, v in TOY.items() if k not in ("task", "image_size", "conv_filters", "image_dense",
                                                                 "obs_hidden")})
    assert summary["env_steps"] == 80 and not summary["interrupted"]
    torch.load(out / "checkpoint.pt", weights_only=True)  # no pickled objects
    lines = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
    assert [x["env_steps"] for x in lines] == [40, 80]
    assert {"wall_s", "success_rate", "return_mean", "critic_loss", "train_success_rate"} <= lines[0].keys()
    result = evaluate(out / "checkpoint.pt", episodes=4, seed=1)
    assert set(result) >= {"success_rate", "episodes", "return_mean"} and result["episodes"] == 4
    assert result["seeds"][0] >= 1_000_000_000  # evaluation seeds are disjoint from training seeds (< 1e9)
    json.dumps(result)
    with pytest.raises(FileExistsError, match="already holds a run"):
        train("point_reach", "ddpg", obs="state", steps=60, out=out)
    assert resume(out)["env_steps"] == 80  # already finished: resuming does nothing more
    prov = json.loads((out / "provenance.json").read_text())
    assert prov["commit"] and prov["label"] == "ddpg" and [r["env_steps"] for r in prov["resumes"]] == [80]


def test_export_policy_is_small_and_evaluates_like_the_checkpoint(tmp_path):
    from ddpgfd_core.cli import main
    from ddpgfd_core.run.train import export_policy

    out = tmp_path / "run"
    trainer = Trainer(small_config(steps=120), out)
    trainer.run()
    assert trainer.agent.norm["state"].count > 0  # demos and episodes went into the normaliser
    manifest = export_policy(out, tmp_path / "policy.pt", command="test")
    policy_file = tmp_path / "policy.pt"
    assert manifest["sha256"] and manifest["env_steps"] == 120 and manifest["seed"] == 0
    assert json.loads((tmp_path / "policy.pt.manifest.json").read_text())["sha256"] == manifest["sha256"]
    assert policy_file.stat().st_size < (out / "checkpoint.pt").stat().st_size / 2
    payload = torch.load(policy_file, weights_only=True)
    assert set(payload["policy"]) == {"actor", "norm"}
    full, small = evaluate(out, episodes=4, seed=2), evaluate(policy_file, episodes=4, seed=2)
    assert full["success_rate"] == small["success_rate"] and full["return_mean"] == small["return_mean"]
    with pytest.raises(CheckpointError, match="can be evaluated but not resumed"):
        resume(policy_file)
    with pytest.raises(CheckpointError, match="already an exported policy"):
        export_policy(policy_file, tmp_path / "again.pt")
    assert main(["export", "--checkpoint", str(out), "--out", str(tmp_path / "cli.pt")]) == 0
    assert (tmp_path / "cli.pt.manifest.json").exists()
    # an output inside the run folder (the checkpoint itself, or beside it) is refused and changes nothing
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    for target in (out / "checkpoint.pt", out / "policy.pt"):
        with pytest.raises(CheckpointError, match="is inside a run folder .* export to a path outside it"):
            export_policy(out, target)
        assert main(["export", "--checkpoint", str(out), "--out", str(target)]) != 0
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_learning_her_on_point_reach(tmp_path):
    """DDPG + HER (future, k=4) solves PointReach: >= 90 % success after 3000 env steps (about 6 s)."""
    summary = train("point_reach", "her", obs="state", steps=3000, seed=0, out=tmp_path / "her", action_dims=2,
                    actor_hidden=(64, 64), critic_hidden=(64, 64), batch_size=64, updates_per_step=0.5,
                    lr_actor=1e-3, learning_starts=200, eval_every=1000, eval_episodes=20, progress=False)
    assert summary["success_rate"] >= 0.9


@pytest.mark.parametrize("bf16", [False, True])
def test_learning_ours_with_demos_on_point_reach(tmp_path, bf16):
    """The paper's agent (PER, 10-step, BC + Q-filter, all-ones demo reward) reaches >= 80 % success within
    2000 env steps from 20 scripted demos (about 5 s a seed), in float32 and under bf16 autocast, on at least two
    of three seeds (a single seed is a coin toss at this size: with the issue-14 defaults, bf16 seed 1 peaks at
    55 % while seeds 2-4 reach 100 %). The seeds run until two of them have decided the test either way, so the
    third runs only when the first two disagree."""
    best = []
    for seed in (2, 3, 1):
        out = tmp_path / f"ours{seed}"
        train("point_reach", "ours", obs="state", steps=2000, seed=seed, out=out, action_dims=2, bf16=bf16,
              actor_hidden=(64, 64), critic_hidden=(64, 64), batch_size=64, updates_per_step=0.5, lr_actor=1e-3,
              pretrain_steps=300, lambda_q=0.1, lambda_bc=20.0, eval_every=500, eval_episodes=20, progress=False)
        lines = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
        assert lines[0]["kind"] == "pretrain" and lines[0]["q_filter_pass"] >= 0.0
        best.append(max(x["success_rate"] for x in lines))
        if sum(b >= 0.8 for b in best) >= 2 or sum(b < 0.8 for b in best) >= 2:
            break
    assert sum(b >= 0.8 for b in best) >= 2, best


def test_checkpoints_by_wall_clock_leave_the_run_unchanged(tmp_path, monkeypatch):
    """``checkpoint_minutes`` saves however slowly a run steps, and saving changes nothing the run learns."""
    saves = {"n": 0}
    original = Trainer.checkpoint

    def counting(self):
        saves["n"] += 1
        return original(self)

    monkeypatch.setattr(Trainer, "checkpoint", counting)
    plain = Trainer(small_config(steps=120, checkpoint_minutes=0.0), tmp_path / "plain")
    plain.run()
    assert saves["n"] == 1  # only the final one: checkpoint_every (1000) is never reached
    saves["n"] = 0
    often = Trainer(small_config(steps=120, checkpoint_minutes=1e-9), tmp_path / "often")
    often.run()
    assert saves["n"] == 120  # after each of steps 1..119, then the final one
    assert_same_run(plain, often)
    with pytest.raises(ValueError, match="checkpoint_minutes"):
        small_config(checkpoint_minutes=-1.0)


def test_metrics_log_the_share_of_episodes_that_lost_their_object(tmp_path):
    trainer = Trainer(small_config("ddpg", steps=200, eval_every=100), tmp_path / "run")
    real = trainer.env.step

    def step(action):  # the first episode ends at its 10th step with the object off the table
        obs, reward, terminated, truncated, info = real(action)
        if trainer.state.episodes == 0 and trainer.state.env_steps == 9:
            return obs, reward, True, truncated, {**info, "object_lost": True}
        return obs, reward, terminated, truncated, info

    trainer.env.step = step
    trainer.run()
    evals = [json.loads(x) for x in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()
             if json.loads(x)["kind"] == "eval"]
    episodes_before = [e["episodes"] for e in evals]
    assert evals[0]["episodes_lost"] == pytest.approx(1 / episodes_before[0])
    assert evals[1]["episodes_lost"] == 0.0  # PointReach itself never reports a lost object


def test_detection_frames_add_whole_demonstrator_scenes_and_nothing_to_the_buffer(tmp_path):
    kw = dict(task="pick_and_place", obs="pixels", steps=10, demo_episodes=1, pretrain_steps=0, detection_scenes=1,
              detection_pretrain_steps=1, image_size=16, progress=False, conv_filters=4, image_dense=16)
    plain = Trainer(make_config("ours", **kw), tmp_path / "plain")
    images, targets = plain.detection_frames()
    more = Trainer(make_config("ours", **kw, detection_demonstrator_scenes=2), tmp_path / "more")
    images2, targets2 = more.detection_frames()
    extra = len(images2) - len(images)
    assert extra >= 2 * 20  # two whole scenes of the demonstrator (an episode lasts 50 steps unless it ends early)
    assert np.array_equal(images2[:len(images)], images) and np.array_equal(targets2[:len(images)], targets)
    # the extra frames are labelled by the simulator: the object is lifted in some, as the demonstrator carries it
    assert targets2[len(images):, 2].max() > targets[:, 2].min() + 0.05
    assert more.replay.demo_transitions == plain.replay.demo_transitions
    with pytest.raises(ValueError, match="detection_demonstrator_scenes=1 is not allowed; only the Kuka tasks"):
        make_config("ours", task="point_reach", obs="pixels", detection_demonstrator_scenes=1)


HOLD_LOCK = """
import sys, time
from ddpgfd_core.run.runs import run_lock
with run_lock(sys.argv[1]) as mine:
    print("held" if mine else "busy", flush=True)
    time.sleep(60)
"""


def test_one_writer_per_run_folder(tmp_path):
    """A second process on a run folder is refused in one sentence and changes nothing; a lock whose process died
    (SIGKILL) is taken over."""
    from ddpgfd_core.cli import main
    from ddpgfd_core.run.runs import RunFolderBusy
    from ddpgfd_core.run.train import export_policy

    out = tmp_path / "run"
    assert main(["train", "--task", "point_reach", "--method", "her", "--steps", "60", "--seed", "0", "--out", str(out),
                 "--set", "eval_every=30", "--set", "eval_episodes=2", "--set", "progress=false",
                 "--set", "actor_hidden=[16]", "--set", "critic_hidden=[16]", "--set", "batch_size=16"]) == 0
    (out / "final_test.json").unlink(missing_ok=True)
    holder = subprocess.Popen([sys.executable, "-c", HOLD_LOCK, str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        before = {p.name: p.read_bytes() for p in out.iterdir()}
        with pytest.raises(RunFolderBusy, match="another process is writing to the run folder"):
            resume(out)
        with pytest.raises(FileExistsError, match="already holds a run"):  # a finished run: refused either way
            train(task="point_reach", method="her", steps=60, seed=1, out=out)
        from ddpgfd_core.run.evaluation import final_test

        with pytest.raises(RunFolderBusy):
            final_test(out, 0, 2)
        with pytest.raises(RunFolderBusy):
            export_policy(out, tmp_path / "policy.pt")
        assert main(["resume", str(out)]) == 2
        assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    finally:
        holder.kill()
        holder.wait()
    # the holder died without releasing anything: the lock is free again
    assert final_test(out, 0, 2)["episodes"] == 2
    # two starts on one new folder: the second is refused while the first holds it, and leaves nothing behind
    fresh = tmp_path / "fresh"
    holder = subprocess.Popen([sys.executable, "-c", HOLD_LOCK, str(fresh)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(RunFolderBusy, match="so starting a run there would mix two writers"):
            train(task="point_reach", method="her", steps=60, seed=1, out=fresh)
        assert sorted(p.name for p in fresh.iterdir()) == [".sweep.lock"]
    finally:
        holder.kill()
        holder.wait()
