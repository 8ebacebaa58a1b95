"""Chapter 08's helpers: the frames (the same as a run's), the camera projection (against PyBullet's own matrices
and the rendered pixels), the detection head trained alone, the shipped data readers, the loss-weight arithmetic,
the exercises' references, the leaky head and the widget."""

from __future__ import annotations

import json
import tempfile

import gymnasium as gym
import numpy as np
import pytest
import torch

import ddpgfd_core  # noqa: F401  (registers the envs)
from ddpgfd_core import book
from ddpgfd_core.algo import losses as L
from ddpgfd_core.envs.sim import CameraSpec


@pytest.fixture(scope="module")
def small():
    """Two demo episodes and four scenes to train on, one held-out demo episode."""
    train = book.join(book.demo_frames(0, 2), book.scene_frames(4, 2, seed=0))
    held = book.demo_frames(book.HELD_OUT_FIRST, 1)
    return train, held


@pytest.fixture(scope="module")
def env():
    e = gym.make("ddpgfd/KukaPickAndPlace-v0", obs_mode="pixels", image_size=64, disable_env_checker=True)
    yield e.unwrapped
    e.close()


# ---------------------------------------------------------------------------------------------------- frames
def test_the_frames_are_the_ones_a_run_pre_trains_on(small):
    from ddpgfd_core.presets import make_config
    from ddpgfd_core.run.train import Trainer

    train, _ = small
    cfg = make_config("ours", task="pick_and_place", obs="pixels", steps=1, seed=0, progress=False, demo_episodes=2,
                      detection_scenes=4, detection_scene_steps=2)
    with tempfile.TemporaryDirectory() as tmp:
        images, targets = Trainer(cfg, tmp).detection_frames()
    assert np.array_equal(images, train.images) and np.array_equal(targets, train.targets)
    assert len(train) == 2 * 51 + 4 * 3 and set(train.group[-12:]) == {0, 1, 2, 3}
    assert train.observation.shape == (len(train), 15)
    # the gripper target is the TCP, which the robot's own state holds
    np.testing.assert_allclose(train.positions("gripper"), train.observation[:, 7:10], atol=1e-6)


def test_frames_reject_bad_requests():
    with pytest.raises(ValueError, match="first \\+ count = 200 is not allowed; the demo file holds 110 episodes"):
        book.demo_frames(100, 100)
    with pytest.raises(ValueError, match="scenes=-1 is not allowed"):
        book.scene_frames(-1)
    assert len(book.scene_frames(0)) == 0
    with pytest.raises(ValueError, match="name='goal' is not allowed"):
        book.join(book.scene_frames(1, 0)).positions("goal")


# ---------------------------------------------------------------------------------------------------- camera
@pytest.mark.parametrize("camera,size", [(CameraSpec(), (64, 64)), (CameraSpec(), (96, 64)),
                                         (CameraSpec(target=(0.6, 0.1, 0.1), distance=0.7, yaw=-20.0, pitch=-55.0,
                                                     fov=60.0), (84, 84))])
def test_camera_matrices_are_pybullets(env, camera, size):
    w, h = size
    c = env.sim.client
    view = np.array(c.computeViewMatrixFromYawPitchRoll(cameraTargetPosition=list(camera.target),
                                                        distance=camera.distance, yaw=camera.yaw, pitch=camera.pitch,
                                                        roll=0.0, upAxisIndex=2)).reshape(4, 4).T
    proj = np.array(c.computeProjectionMatrixFOV(camera.fov, w / h, camera.near, camera.far)).reshape(4, 4).T
    v, p = book.camera_matrices(camera, w, h)
    np.testing.assert_allclose(v, view, atol=1e-6)
    np.testing.assert_allclose(p, proj, atol=1e-6)


def test_projected_positions_land_on_their_bodies_in_the_rendered_image(env):
    import pybullet as pb

    w = h = 64
    view, proj = book.camera_matrices(env.camera, w, h)
    flat = lambda m: m.T.ravel().tolist()  # noqa: E731  (pybullet wants column-major lists)
    hits = {"object_pos": 0, "target_pos": 0}
    for seed in range(6):
        _, info = env.reset(seed=seed)
        seg = np.asarray(env.sim.client.getCameraImage(w, h, viewMatrix=flat(view), projectionMatrix=flat(proj),
                                                       renderer=pb.ER_TINY_RENDERER)[4]).reshape(h, w)
        for key, body in (("object_pos", env.task.objects[0]), ("target_pos", env._marker)):
            u, v = book.project(info[key], env.camera, w, h)
            hits[key] += int(seg[int(round(v)), int(round(u))] == body)
    assert hits == {"object_pos": 6, "target_pos": 6}
    uv = book.project(np.array([[0.5, 0.0, 0.15], [0.5, 0.0, 0.15]]))  # the camera's target: the image centre
    np.testing.assert_allclose(uv, [[31.5, 31.5]] * 2, atol=1e-6)


# ------------------------------------------------------------------------------------------ training the head
def test_the_head_learns_and_the_same_seed_gives_the_same_curve(small):
    train, held = small
    a = book.train_detection(train, held, 24, seed=0, every=8)
    b = book.train_detection(train, held, 24, seed=0, every=8)
    assert a.updates == [0, 8, 16, 24] and len(a.train_loss) == 24
    np.testing.assert_array_equal(a.as_array(), b.as_array())
    assert a.final().max() < 0.5 * a.errors[0].min()  # from about 55 cm to well under half of it
    pred = book.predict(a.agent.actor.detect, held)
    _, errors = L.detection_loss(torch.from_numpy(pred), torch.from_numpy(held.targets))
    np.testing.assert_allclose(book.position_errors(pred, held), errors.numpy(), rtol=1e-5)
    with pytest.raises(ValueError, match="updates=0 is not allowed"):
        book.train_detection(train, held, 0)
    with pytest.raises(ValueError, match="detection_lr=-0.1 is not allowed; use a number in \\(0.0, 1.0\\)"):
        book.train_detection(train, held, 1, detection_lr=-0.1)


def test_what_each_input_holds(env):
    obs, info = env.reset(seed=0)
    found = book.readable_positions(obs, info)
    assert found["observation"] == ["gripper"]
    assert found["state"] == ["object", "gripper", "target"]
    assert found["achieved_goal"] == ["object"] and found["desired_goal"] == ["target"]


# ------------------------------------------------------------------------------------------------ shipped data
def test_the_shipped_results_read_as_the_chapter_says():
    columns, rows = book.read_csv_rows(book.PIXEL_RUN_CSV)
    assert rows and not [c for c in columns if c.startswith("det_err")]  # the old pixel run logged none
    probe = book.probe_curve()
    assert probe["detection_updates"][0] == 0 and probe["detection_updates"][-1] == 2000
    assert probe["object"][-1] < 0.1 * probe["object"][0]
    tol = book.grasp_tolerance()
    assert book.tolerated_error(tol["object"]) == pytest.approx(0.02)
    assert book.tolerated_error(tol["goal"]) == pytest.approx(0.02)
    runs = {r["run"]: r for r in book.logged_run_errors()}
    assert runs["pick_and_place_ours_pixels_5d_s0"]["det_err_object"] == pytest.approx(0.0161, abs=1e-4)
    with pytest.raises(ValueError, match="does not exist"):
        book.read_csv_rows("/nonexistent/x.csv")


def test_the_shipped_pixel_policy_loads_with_its_detection_head():
    from ddpgfd_core.algo.networks import PixelActor

    agent, config, manifest = book.load_pixel_policy()
    assert isinstance(agent.actor, PixelActor) and config.env.obs == "pixels" and config.agent.lambda_det == 100.0
    assert manifest["training_run"]["argv"][-1] == "400000"


# ---------------------------------------------------------------------------------------------- the loss weight
def test_gradient_scales_of_the_two_weightings():
    ours = book.coordinate_gradient(lambda p, t: 100.0 * L.detection_loss(p, t)[0], 0.02, 64)
    rainbow = book.coordinate_gradient(book.rainbow_detection_loss, 0.02, 64)
    assert ours == pytest.approx(2 * 100.0 * 0.02 / 64)  # d/dp of lambda * (1/B) sum ||e||^2
    assert rainbow == pytest.approx(2 * 5e5 * 0.02 / (3 * 64), rel=1e-5)  # weight * mean over B and 3 coordinates
    assert rainbow / ours == pytest.approx(5e5 / 3 / 100, rel=1e-5)
    pred, target = torch.randn(8, 9), torch.randn(8, 9)
    sq = (pred - target).pow(2)
    per_position = [sq[:, 3 * k : 3 * k + 3].mean() for k in range(3)]
    assert float(book.rainbow_detection_loss(pred, target)) == pytest.approx(5e5 * float(sum(per_position)), rel=1e-5)


def test_adam_does_not_see_a_constant_loss_scale(small):
    _, held = small
    out = book.adam_scale_check(held, 1666.7, steps=3)
    assert out["max_change_m"] > 0.01 and out["max_difference_m"] < 0.01 * out["max_change_m"]


# ------------------------------------------------------------------------------------------ exercise references
def test_exercise_references_and_checkers(capsys):
    cases = book.loss_cases()
    assert [c[0].shape for c in cases] == [(1, 9), (3, 9), (16, 9), (64, 9)]
    right = lambda p, t: float((((p - t) ** 2).reshape(-1, 3, 3).sum(-1)).mean(0).sum())  # noqa: E731
    wrong = lambda p, t: float(((p - t) ** 2).mean())  # noqa: E731  (Rainbow's mean over coordinates)
    assert book.check_function(right, book.detection_loss_value, cases, "f", show_case=False) is True
    assert book.check_function(wrong, book.detection_loss_value, cases, "f", show_case=False, hint="h") is False

    def projection(point, view, proj, w, h):
        clip = proj @ view @ np.r_[point, 1.0]
        x, y = clip[:2] / clip[3]
        return np.array([(x + 1) * w / 2 - 0.5, (1 - y) * h / 2 - 0.5])

    pcases = book.projection_cases()
    assert len(pcases) == 9
    assert book.check_function(projection, book.project_with, pcases, "g", show_case=False) is True
    unflipped = lambda p, v, q, w, h: projection(p, v, q, w, h) * [1, -1] + [0, h - 1]  # noqa: E731  (row 0 at bottom)
    assert book.check_function(unflipped, book.project_with, pcases, "g", show_case=False) is False
    out = capsys.readouterr().out
    assert "expected" not in out and "hidden case" in out


def test_the_leaky_head_reads_the_robot_state(small):
    train, held = small
    detector, errors = book.train_leaky(train, held, 10)
    assert errors.shape == (3,)
    np.testing.assert_array_equal(book.train_leaky(train, held, 10)[1], errors)  # seeded, head included
    image = torch.from_numpy(held.images[:4])
    obs = torch.from_numpy(held.observation[:4]).requires_grad_(True)
    detector(image, obs)[:, 3:6].sum().backward()
    assert obs.grad[:, 7:10].abs().sum() > 0  # the TCP position reaches the gripper prediction
    assert book.leak_ablation(detector, held) >= 0.0
    src = __import__("inspect").getsource(book.leaky_detector)
    assert "obs_fc" in src and "torch.cat([features, low_dim]" in src


# ------------------------------------------------------------------------------------------------------ widget
def test_the_widget_runs_nothing_until_pressed_and_reports_bad_values(small, capsys):
    train, held = small
    w = book.detection_widget(train, held)
    assert w.last is None and w.manual_button.description == "Train" and w.clear_button is not None
    w.f(detection_lr=-1.0, updates=5, scenes=0, seed=0)
    w.f(detection_lr=1e-3, updates=0, scenes=0, seed=0)
    w.f(detection_lr=1e-3, updates=5, scenes=-2, seed=0)
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines == ["Not run: detection learning rate = -1.0 is not allowed; use a number in (0.0, 1.0).",
                     "Not run: updates = 0 is not allowed; use an integer >= 1.",
                     "Not run: fresh scenes = -2 is not allowed; use an integer >= 0."]
    assert w.last is None
    w.f(detection_lr=1e-3, updates=4, scenes=2, seed=0)
    assert w.last is not None and w.last.updates[-1] == 4 and len(w.history) == 1
    assert "run 1: held-out error after 4 updates" in capsys.readouterr().out


def test_yardsticks(small):
    train, held = small
    base = book.mean_position_errors(train, held)
    guess = np.broadcast_to(train.targets.mean(0), held.targets.shape)
    np.testing.assert_allclose(base, book.position_errors(guess, held))
    tol = book.grasp_tolerance()["object"]  # 0..5 cm: 100, 100, 100, 85, 67.5, 44.5 %
    assert book.demonstrator_success_at(tol, 0.01) == 1.0
    assert book.demonstrator_success_at(tol, 0.035) == pytest.approx((0.85 + 0.675) / 2)
    assert np.isnan(book.demonstrator_success_at(tol, 0.08))


def test_logged_detection_curves_read_the_pixel_rows_of_a_curves_csv(tmp_path):
    import csv

    import matplotlib.pyplot as plt

    from ddpgfd_core.analysis.results import CURVE_FIELDS

    path = tmp_path / "curves.csv"
    rows = [dict(task="pick_and_place", method="ours", obs="pixels", action_dims=5, seed=0, env_steps=20000,
                 wall_s=900, success_rate=0.1, det_err_object=0.02, det_err_gripper=0.01, det_err_target=0.03),
            dict(task="pick_and_place", method="ours", obs="pixels", action_dims=5, seed=0, env_steps=10000,
                 wall_s=450, success_rate=0.0, det_err_object=0.04, det_err_gripper=0.02, det_err_target=0.05),
            dict(task="pick_and_place", method="ours", obs="pixels", action_dims=5, seed=0, env_steps=30000,
                 wall_s=1300, success_rate=0.2),  # no actor update logged since the last evaluation: left out
            dict(task="pick_and_place", method="ours", obs="state", action_dims=5, seed=0, env_steps=10000,
                 wall_s=100, success_rate=0.5, det_err_object=0.5, det_err_gripper=0.5, det_err_target=0.5)]
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CURVE_FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    curves = book.logged_detection_curves(str(path))
    assert list(curves) == ["ours seed 0"]  # the state row is not a pixel run
    c = curves["ours seed 0"]
    assert c["env_steps"].tolist() == [10000, 20000] and c["det_err_target"].tolist() == [0.05, 0.03]
    assert book.logged_detection_curves(str(tmp_path / "absent.csv")) == {}
    fig = book.plot_logged_detection(curves, tolerance_m=0.02)
    assert len(fig.axes) == 2 and len(fig.axes[0].lines) == 4
    plt.close(fig)
    with pytest.raises(ValueError, match="no pixel run has logged detection errors"):
        book.plot_logged_detection({})


def test_detection_pretrain_lines_read_each_archived_runs_pretraining(tmp_path):
    run = tmp_path / "pick_and_place_ours_pixels_5d_s0"
    run.mkdir()
    lines = [{"kind": "detection_pretrain", "env_steps": 0, "det_err_object": 0.01, "first_det_err_object": 0.5},
             {"kind": "eval", "env_steps": 10000, "det_err_object": 0.03}]
    (run / "metrics.jsonl").write_text("".join(json.dumps(x) + "\n" for x in lines))
    (tmp_path / "no_metrics").mkdir()
    got = book.detection_pretrain_lines(str(tmp_path))
    assert list(got) == ["pick_and_place_ours_pixels_5d_s0"] and got[run.name]["det_err_object"] == 0.01
    assert book.detection_pretrain_lines(str(tmp_path / "absent")) == {}


def test_a_demo_whose_replay_drifts_on_this_machine_is_taken_whole(monkeypatch):
    from ddpgfd_core.run import demos as demo_module
    from ddpgfd_core.run.build import default_demo_path

    stored = book.demo_frames(0, 1)
    assert stored.source == "demos 0-0"  # replays as stored here: the file's positions
    monkeypatch.setattr(demo_module, "replay_drift", lambda demo, replayed: 1.0)  # as on a CPU that drifts
    taken = book.demo_frames(0, 1)
    assert taken.source == "demos 0-0 (replays of 0)"
    replayed = demo_module.replay_episode(demo_module.load_demos(str(default_demo_path("pick_and_place", 5))), 0, 64)
    assert np.array_equal(taken.targets, np.concatenate([replayed.obs[k] for k in
                                                         ("object_pos", "gripper_pos", "target_pos")], axis=-1))
    assert np.array_equal(taken.images, stored.images)


def test_the_perceived_state_prose_matches_the_probe_files():
    """Chapter 08's reading of the perceived-state probe, checked against the files it prints."""
    rows = book.perceived_state_rows()
    usual, with_scenes = rows[0], rows[-1]  # a pixel run's head; the one with demonstrator scenes
    assert with_scenes["demonstrator_scenes"] > 0 == usual["demonstrator_scenes"]
    for k in ("object", "goal"):  # "several times those on its last training batches"
        assert usual["errors_cm"]["all"][k] >= 2.0 * usual["train_errors_cm"][k]
        # "the two come close" and "fall by about half"
        assert with_scenes["errors_cm"]["all"][k] <= 2.0 * with_scenes["train_errors_cm"][k]
        assert 0.35 <= with_scenes["errors_cm"]["all"][k] / usual["errors_cm"]["all"][k] <= 0.65
    for r in (usual, with_scenes):  # "keeps less than half of its successes ... very few when told both"
        rate = r["success_rate"]
        assert rate["perceived object"] < 0.5 * rate["true state"] and rate["perceived goal"] < 0.5 * rate["true state"]
        assert rate["perceived object and goal"] <= 0.1


def test_the_pixel_run_prose_matches_the_runs_file():
    """Chapter 08's reading of the three pixel runs, checked against data/results/pixel_runs.json."""
    rows = {(r["actor_inputs"], r["encoder"]): r for r in book.pixel_run_rows()}
    c_frozen, b_frozen, b_e2e = rows["robot_goal", "frozen"], rows["full_state", "frozen"], rows["full_state", "end_to_end"]
    probe = book.perceived_state_rows()[0]  # the head a pixel run's pre-training gives, as these runs used
    # "does better than the state policy told the head's positions did"
    assert c_frozen["final_test"] > probe["success_rate"]["perceived object"]
    assert b_frozen["final_test"] >= 1.8 * c_frozen["final_test"]  # "the full state still doubles its final test"
    assert 1.6 <= b_frozen["env_steps"] / b_e2e["env_steps"] <= 2.5  # "about twice the env steps"
    assert b_frozen["final_test"] >= b_e2e["final_test"] + 0.15  # "ends well above it"
    assert all(b_e2e["det_errors_cm"][k] < b_frozen["det_errors_cm"][k] for k in ("object", "gripper", "goal"))
    assert max(r["final_test"] for r in rows.values()) < 0.95  # "the paper's 95 % is not reached"


def test_the_seed_groups_and_the_pixel_table_agree_with_their_files():
    """Chapter 08's three-seed reading: each group's mean is the mean of its seeds' final tests, the seeds are the
    runs of the file, and the side-by-side table takes the paper's numbers and the state runs' means unchanged."""
    from ddpgfd_core.analysis.results import PAPER_TABLE1

    d = book.read_json(book.PIXEL_SEEDS_JSON)
    groups = book.pixel_seed_groups()
    keys = ("method", "actor_inputs", "encoder", "bf16_encoder")
    for g in groups:
        members = [r for r in d["runs"] if all(r[k] == g[k] for k in keys)]
        assert sorted(g["seeds"]) == sorted(r["seed"] for r in members) and len(g["seeds"]) >= 2
        assert g["final_test_mean"] == pytest.approx(np.mean(g["final_test"]))
        assert len(set(g["seeds"])) == len(g["seeds"]) and all(n == 100 for n in g["final_test_episodes"])
    grouped = {tuple(g[k] for k in keys) for g in groups}
    alone = [r for r in d["runs"] if tuple(r[k] for k in keys) not in grouped]
    assert all(sum(tuple(s[k] for k in keys) == tuple(r[k] for k in keys) for s in d["runs"]) == 1 for r in alone)
    summary = book.read_json(f"{book.FIDELITY_DIR}/summary.json")["entries"]
    rows = {r["method"]: r for r in book.pixel_table1_rows(groups)}
    for method, r in rows.items():
        assert r["paper"] == (None if ("pick_and_place", method) not in PAPER_TABLE1
                              else PAPER_TABLE1["pick_and_place", method] / 100)
        state = [e for e in summary if (e["task"], e["method"], e["obs"], e["action_dims"])
                 == ("pick_and_place", method, "state", 5)]
        assert r["state"] == (state[0]["test_mean"] if state else None)
        pixels = [g for g in groups if g["method"] == (r["pixels_same_as"] or method)]
        assert r["pixel_seeds"] == max((len(g["seeds"]) for g in pixels), default=0)
        if r["pixels_same_as"]:  # shown only for a method with no pixel runs whose pixel preset is the other's
            assert not [g for g in groups if g["method"] == method] and book.same_pixel_agent(method, r["pixels_same_as"])


def test_her_and_aac_with_pixels_are_one_agent():
    assert book.same_pixel_agent("her", "aac") and not book.same_pixel_agent("ours", "rainbow_ddpg")
    groups = [{"method": "aac", "seeds": [0, 1], "final_test_mean": 0.0}]
    rows = {r["method"]: r for r in book.pixel_table1_rows(groups)}
    assert rows["her"]["pixels_same_as"] == "aac" and rows["her"]["pixel_seeds"] == 2
    assert rows["aac"]["pixels_same_as"] is None and rows["ours"]["pixels"] is None


def test_the_seeds_prose_matches_the_seeds_file():
    """Chapter 08's reading of the pixel seeds: "within a few points of each other", "`ours` within a few points of
    the paper's 95 %", "the interval of their difference over seeds includes zero", and the run listed apart
    "ended far below the same seed rerun"."""
    groups = {g["method"]: g for g in book.pixel_seed_groups()}
    ours, rainbow = groups["ours"], groups["rainbow_ddpg"]
    assert len(ours["seeds"]) >= 3 and len(rainbow["seeds"]) >= 3
    assert abs(ours["final_test_mean"] - rainbow["final_test_mean"]) <= 0.05
    assert abs(ours["final_test_mean"] - 0.95) <= 0.05
    low, high = book.compare_methods(ours["final_test"], rainbow["final_test"], seed=0)["difference_ci"]
    assert low < 0 < high
    runs = book.read_json(book.PIXEL_SEEDS_JSON)["runs"]
    apart = [r for r in runs if r["method"] == "ours" and not r["bf16_encoder"]]
    assert len(apart) == 1 and apart[0]["seed"] == 0
    rerun = [r for r in runs if r["method"] == "ours" and r["bf16_encoder"] and r["seed"] == 0][0]
    assert apart[0]["final_test"] + 0.2 < rerun["final_test"]


def test_the_aac_prose_matches_its_runs():
    """Chapter 08's AAC section: the same inputs, encoder and detection pre-training as ours' pixel runs, the same
    165,000 env steps, "no success on its own training episodes at any evaluation, while its critic's mean value
    rose towards the bound 1/(1 - gamma)"; and the table's aac cell is their mean final test."""
    from ddpgfd_core.presets import RunConfig
    from ddpgfd_core.run.runs import eval_lines, read_config, read_metrics

    d = book.read_json(book.PIXEL_SEEDS_JSON)
    aac = [r for r in d["runs"] if r["method"] == "aac"]
    ours = [r for r in d["runs"] if r["method"] == "ours" and r["bf16_encoder"]]
    assert len(aac) >= 3 and len({r["seed"] for r in aac}) == len(aac)
    mine = {r["run"]: RunConfig.from_dict(read_config(f"{book.ROOT}/{r['run']}")) for r in aac + ours[:1]}
    reference = mine[ours[0]["run"]]
    for r in aac:
        cfg = mine[r["run"]]
        assert (cfg.agent.actor_inputs, cfg.agent.encoder, cfg.agent.bf16_encoder) == (
            reference.agent.actor_inputs, reference.agent.encoder, reference.agent.bf16_encoder)
        assert cfg.train.detection_pretrain_steps == reference.train.detection_pretrain_steps
        assert cfg.train.detection_scenes == reference.train.detection_scenes
        assert cfg.train.demo_episodes == 0 and cfg.train.detection_demonstrator_scenes == reference.train.demo_episodes
        assert r["env_steps"] == 165_000 and r["final_test_episodes"] == 100
        evals = eval_lines(read_metrics(f"{book.ROOT}/{r['run']}"))
        assert all(e["train_success_rate"] == 0 and e["success_rate"] <= 0.05 for e in evals)  # one episode of 20 at most
        assert evals[-1]["q_mean"] > 0.7 / (1 - cfg.agent.gamma)
    rows = {row["method"]: row for row in book.pixel_table1_rows(book.pixel_seed_groups())}
    assert rows["aac"]["pixels"] == pytest.approx(np.mean([r["final_test"] for r in aac]))
    assert rows["her"]["pixels_same_as"] == "aac"
