"""Benchmarks whose logic can be wrong in ways a number would hide: checked on a few episodes."""

import time
import types

import numpy as np
import pytest

from benchmarks.failure_modes import final_test_episode
from benchmarks.grasp_precision import MislocatingDemonstrator
from ddpgfd_core.run.demos import make_env, record_episode
from ddpgfd_core.envs.demonstrators import make_demonstrator

SEED = 123


@pytest.mark.parametrize("what", ["object", "goal"])
def test_no_error_is_the_scripted_demonstrator(what: str) -> None:
    env = make_env({"task": "pick_and_place", "action_dims": 5})
    plain = record_episode(env, make_demonstrator(env), SEED)
    misinformed = record_episode(env, MislocatingDemonstrator(env, what, 0.0, np.random.default_rng(0)), SEED)
    env.close()
    assert plain.success
    np.testing.assert_array_equal(plain.actions, misinformed.actions)


def test_a_wrong_goal_makes_it_miss() -> None:
    env = make_env({"task": "pick_and_place", "action_dims": 5})
    episode = record_episode(env, MislocatingDemonstrator(env, "goal", 0.08, np.random.default_rng(0)), SEED)
    env.close()
    assert not episode.success  # placed 8 cm from the goal, outside its 3 cm
    final = episode.obs["achieved_goal"][-1, :3] - episode.obs["desired_goal"][-1, :3]
    assert np.linalg.norm(final) > 0.03


def test_bad_kind_of_error_is_refused() -> None:
    env = make_env({"task": "pick_and_place", "action_dims": 5})
    with pytest.raises(ValueError, match="is not one of"):
        MislocatingDemonstrator(env, "gripper", 0.01, np.random.default_rng(0))
    env.close()


@pytest.mark.parametrize("task", ["pick_and_place", "stack"])
def test_failure_modes_sees_a_demonstrator_lift_and_succeed(task: str) -> None:
    env = make_env({"task": task, "action_dims": 5})
    row = final_test_episode(make_demonstrator(env), env, SEED)
    env.close()
    assert row["success"] and row["lifted"]
    assert row["closest_gripper_object_m"] < 0.03
    assert (row["goal_on_table"] is None) == (task == "stack")


def test_failure_modes_sees_an_idle_policy_never_lift() -> None:
    class Idle:
        def act(self, obs, explore: bool = False):
            return np.zeros(5, np.float32)

    env = make_env({"task": "pick_and_place", "action_dims": 5})
    row = final_test_episode(Idle(), env, SEED)
    env.close()
    assert not row["success"] and not row["lifted"]
    assert row["closest_gripper_object_m"] > 0.05


def test_readme_tables_name_the_earlier_command_of_a_record_written_with_update() -> None:
    from benchmarks.readme_tables import render

    record = {"command": "python -m benchmarks.grasp_yaw --runs b --update", "commit": "2" * 40, "markdown": "| t |",
              "updated_from": [{"command": "python -m benchmarks.grasp_yaw --runs a", "commit": "1" * 40}]}
    header = render("grasp_yaw_elongated", record).splitlines()[1]
    assert "`python -m benchmarks.grasp_yaw --runs b --update`" in header
    assert "added to the rows of `python -m benchmarks.grasp_yaw --runs a` at commit `111111111111`" in header
    assert "added to" not in render("grasp_yaw_elongated", {**record, "updated_from": []}).splitlines()[1]


def test_readme_tables_keep_only_the_tables_of_a_sweep_folder_that_hold_runs(tmp_path) -> None:
    from benchmarks.readme_tables import _tables_with_runs

    header = "| task | method | reproduced |\n|---|---|---|\n"
    (tmp_path / "table1.md").write_text("**Table 1.**\n\n" + header + "| stack | ours | not run |\n")
    (tmp_path / "table1.csv").write_text("task,method,status,n_seeds\nstack,ours,not run,0\n")
    (tmp_path / "table2.md").write_text("**Table 2.**\n\n" + header + "| irregular | ours | 70 % [70, 70] |\n"
                                        "| irregular | ours | not run |\n")
    (tmp_path / "table2.csv").write_text("task,method,status,n_seeds\nirregular,ours,finished,1\n"
                                         "irregular,ours,not run,0\n")
    (tmp_path / "notes.md").write_text("| irregular | ours | 1 % |\n")
    kept = _tables_with_runs(str(tmp_path))
    assert "Table 2" in kept and "70 %" in kept
    assert "Table 1" not in kept and "notes" not in kept


def test_chapter_times_times_each_cell_and_leaves_the_notebook_alone(tmp_path) -> None:
    import os

    import nbformat

    from benchmarks.chapter_times import time_chapter

    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("import time; time.sleep(0.3)"),
                                         nbformat.v4.new_markdown_cell("text"),
                                         nbformat.v4.new_code_cell("# a comment\nx = 1")])
    path = tmp_path / "00_tiny.ipynb"
    nbformat.write(nb, path)
    before = path.read_bytes()
    size = os.environ.get("DDPGFD_SIZE")
    row = time_chapter(str(path), "class")
    assert os.environ.get("DDPGFD_SIZE") == size  # the test process's size is restored
    assert row["status"] == "ok" and row["clock_ok"] and [c["code_cell"] for c in row["cells"]] == [1, 2]
    assert row["cells"][0]["seconds"] >= 0.3 and row["cells"][1]["first_line"] == "x = 1"
    assert row["seconds"] >= sum(c["seconds"] for c in row["cells"])
    assert path.read_bytes() == before


def test_same_behaviour_compare_tells_a_changed_tensor_or_metric(tmp_path):
    import json

    import torch

    from benchmarks.same_behaviour import NETWORKS, RUNS, compare
    from ddpgfd_core.run.checkpoints import CHECKPOINT_FORMAT, CHECKPOINT_VERSION, save_checkpoint

    def make(root, w=0.0, success=0.5, wall=1.0):
        for name in RUNS:
            (root / name).mkdir(parents=True)
            (root / name / "metrics.jsonl").write_text(json.dumps({"success_rate": success, "wall_s": wall}) + "\n")
            save_checkpoint(root / name / "checkpoint.pt", {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION,
                                                            "agent": {n: {"w": torch.full((2,), w)} for n in NETWORKS}})
        (root / "eval.txt").write_text('{"success_rate": 0.8}\n')

    make(tmp_path / "a")
    make(tmp_path / "b", wall=2.0)
    make(tmp_path / "c", w=1e-7)
    make(tmp_path / "d", success=0.55)
    assert compare(tmp_path / "a", tmp_path / "b")  # wall-clock fields differ but are not compared
    assert not compare(tmp_path / "a", tmp_path / "c")
    assert not compare(tmp_path / "a", tmp_path / "d")
    make(tmp_path / "f")
    for name in RUNS:  # a field only the newer commit logs is not a change
        (tmp_path / "f" / name / "metrics.jsonl").write_text(json.dumps({"success_rate": 0.5, "new": 1}) + "\n")
    assert compare(tmp_path / "a", tmp_path / "f")
    make(tmp_path / "e")
    (tmp_path / "e" / "eval.txt").write_text('{"success_rate": 0.8, "successes": [1, 1, 0]}\n')
    assert compare(tmp_path / "a", tmp_path / "e")  # a field only the newer commit prints is not a change
    (tmp_path / "e" / "eval.txt").write_text('{"success_rate": 0.6, "successes": [1, 1, 0]}\n')
    assert not compare(tmp_path / "a", tmp_path / "e")


def test_demo_replay_counts_the_episode_whose_stored_states_were_shifted(tmp_path) -> None:
    from benchmarks.demo_replay import file_replay, markdown
    from ddpgfd_core.run.demos import collect_demos, save_demos

    demos = collect_demos("pick_and_place", 5, episodes=3, seed=1)
    demos.episodes[2].obs["state"] = demos.episodes[2].obs["state"] - 0.2
    demos.episodes[2].obs["object_pos"] = demos.episodes[2].obs["object_pos"] + np.array([0.03, 0.04, 0.0], np.float32)
    path = str(tmp_path / "shifted.npz")
    save_demos(demos, path, command="test")
    f = file_replay(path, run_demos=2)
    assert (f["episodes"], f["exact"], f["drifting"], f["first_used_drifting"]) == (3, 2, 1, 0)
    assert f["max_drift"] == pytest.approx(0.2, abs=1e-4) and f["max_object_drift_m"] == pytest.approx(0.05, abs=1e-4)
    assert f["drifting_stored_successes"] == f["drifting_replay_successes"] == int(demos.episodes[2].success)
    assert "| shifted.npz | 3 | 2 | 1 | 0 | 0.050 |" in markdown([f])


def test_yaw_error_treats_a_half_turn_as_the_same_grasp() -> None:
    from benchmarks.grasp_yaw import yaw_error

    assert yaw_error(0.1, 0.1 + np.pi) == pytest.approx(0.0, abs=1e-9)
    assert yaw_error(0.0, 0.5 * np.pi) == pytest.approx(0.5 * np.pi)
    assert yaw_error(0.2, -0.2) == pytest.approx(0.4)
    assert yaw_error(1.4, -1.4) == pytest.approx(np.pi - 2.8)


@pytest.mark.parametrize("action_dims", [4, 5])
def test_grasp_yaw_sees_the_5d_demonstrator_turn_and_the_4d_one_keep_its_yaw(action_dims: int) -> None:
    from benchmarks.grasp_yaw import ALIGNED_RAD, grasp_episode, yaw_error

    env = make_env({"task": "elongated", "action_dims": action_dims})
    try:
        obs, info = env.reset(seed=SEED)
        fixed_yaw_error = yaw_error(0.0, env.unwrapped.task.grasp_point(env.unwrapped.sim).yaw)
        row = grasp_episode(make_demonstrator(env), env, SEED)
    finally:
        env.close()
    assert row["yaw_error_rad"] is not None
    if action_dims == 5:
        assert row["yaw_error_rad"] < ALIGNED_RAD and row["lifted"]
    else:  # the 4-D gripper closes at yaw 0: its error is the object's grasp yaw (the object may have moved a little)
        assert row["yaw_error_rad"] == pytest.approx(fixed_yaw_error, abs=0.1)


def test_grasp_yaw_measures_an_archived_run_by_the_shipped_policy_exported_from_its_tested_checkpoint(tmp_path) -> None:
    from pathlib import Path

    from benchmarks.grasp_yaw import policy_file

    shipped = sorted(Path("data/checkpoints").glob("*.pt"))
    for dims in (4, 5):
        run = Path(f"data/runs/fidelity/elongated_ours_state_{dims}d_s0")
        assert policy_file(run, shipped) == Path(f"data/checkpoints/elongated_ours_state_{dims}d_wholebuffer_s0.pt")
    with pytest.raises(SystemExit, match="none of --policies"):
        policy_file(Path("data/runs/fidelity/stack_ours_state_5d_s0"), shipped[:1])
    with pytest.raises(SystemExit, match="no checkpoint.pt"):
        policy_file(tmp_path, shipped)


def test_grasp_yaw_follows_a_5d_demo_to_its_goal_holding_the_object_near_its_centre() -> None:
    from benchmarks.grasp_yaw import grasp_episode

    env = make_env({"task": "elongated", "action_dims": 5})
    try:
        row = grasp_episode(make_demonstrator(env), env, 0)  # a seed the 5-D demonstrator solves
    finally:
        env.close()
    assert row["lifted"] and row["success"]
    assert row["closest_object_goal_m"] <= row["object_goal_m"] < 0.03  # success: it ends within 3 cm
    assert row["carry_offset_m"] is not None and row["carry_offset_m"] < 0.02  # grasped at its centre


def test_grasp_yaw_summary_reads_the_lifted_and_lost_episodes_apart_from_the_won_ones() -> None:
    from benchmarks.grasp_yaw import summarize

    def row(lifted, success, closest, end, offset, up):
        return {"seed": 0, "yaw_error_rad": 0.1, "lifted": lifted, "success": success, "closest_object_goal_m": closest,
                "object_goal_m": end, "carry_offset_m": offset, "up_at_end": up}

    rows = [row(True, False, 0.05, 0.08, 0.02, True), row(True, False, 0.07, 0.10, 0.04, False),
            row(True, True, 0.01, 0.02, 0.01, False), row(False, False, 0.2, 0.2, None, False)]
    out = summarize(rows)
    assert out["lifted_and_lost"] == {"episodes": 2, "median_closest_object_goal_m": pytest.approx(0.06),
                                      "median_object_goal_m": pytest.approx(0.09),
                                      "median_carry_offset_m": pytest.approx(0.03), "up_at_end": 1}
    assert out["lifted_and_won"] == {"episodes": 1, "median_carry_offset_m": pytest.approx(0.01)}


def test_grasp_yaw_measures_the_scripted_demonstrator_once_for_runs_that_share_their_episodes(tmp_path, monkeypatch) -> None:
    import json
    import sys

    from benchmarks import grasp_yaw

    runs = ["data/runs/fidelity/elongated_ours_state_5d_s0", "data/runs/fidelity/elongated_ours+demos_100+her4_state_5d_s0"]
    out = tmp_path / "yaw.json"
    monkeypatch.setattr(sys, "argv", ["grasp_yaw", "--runs", *runs, "--episodes", "2", "--out", str(out), "--policies",
                                      "data/checkpoints/elongated_ours_state_5d_wholebuffer_s0.pt",
                                      "data/checkpoints/elongated_ours_d100_her4_state_5d_s0.pt"])
    grasp_yaw.main()
    rows = json.loads(out.read_text())["runs"]
    assert [(r["run"], r["who"]) for r in rows] == [
        ("elongated_ours_state_5d_s0", "policy"), ("elongated_5d_s0 episodes", "scripted"),
        ("elongated_ours+demos_100+her4_state_5d_s0", "policy")]
    assert rows[1]["for_runs"] == [r.split("/")[-1] for r in runs]
    assert [e["seed"] for e in rows[0]["per_episode"]] == [e["seed"] for e in rows[1]["per_episode"]] == \
        [e["seed"] for e in rows[2]["per_episode"]]

    # --update: measure one run again; the other's rows stay as measured, stamped with the first file's command
    first = json.loads(out.read_text())
    monkeypatch.setattr(sys, "argv", ["grasp_yaw", "--runs", runs[1], "--episodes", "2", "--out", str(out), "--update",
                                      "--policies", "data/checkpoints/elongated_ours_d100_her4_state_5d_s0.pt"])
    grasp_yaw.main()
    updated = json.loads(out.read_text())
    rows = updated["runs"]
    assert [(r["run"], r["who"]) for r in rows] == [
        ("elongated_ours_state_5d_s0", "policy"), ("elongated_5d_s0 episodes", "scripted"),
        ("elongated_ours+demos_100+her4_state_5d_s0", "policy")]
    assert rows[0]["command"] == first["command"] and rows[0]["per_episode"] == first["runs"][0]["per_episode"]
    assert "--update" in rows[2]["command"] and rows[1]["for_runs"] == [r.split("/")[-1] for r in runs]
    assert updated["updated_from"] == [{k: first[k] for k in ("command", "commit", "created")}]
    monkeypatch.setattr(sys, "argv", ["grasp_yaw", "--runs", runs[1], "--episodes", "3", "--out", str(out), "--update",
                                      "--policies", "data/checkpoints/elongated_ours_d100_her4_state_5d_s0.pt"])
    with pytest.raises(SystemExit, match="measured on 2 episodes per run, this run on 3"):
        grasp_yaw.main()


def test_grasp_yaw_reads_the_objects_width_at_the_fixed_yaw_from_the_start_state() -> None:
    from benchmarks.grasp_yaw import grasp_episode, summarize
    from ddpgfd_core.envs.demonstrators import OPEN_GAP

    env = make_env({"task": "elongated", "action_dims": 4})
    try:
        rows = []
        for seed in range(6):
            env.reset(seed=seed)
            width = env.unwrapped.task.grasp_point(env.unwrapped.sim, yaw=0.0).width
            rows.append(grasp_episode(make_demonstrator(env), env, seed))
            assert rows[-1]["fixed_yaw_width_m"] == pytest.approx(width, abs=1e-9)
            assert rows[-1]["wide"] == (width > OPEN_GAP)
    finally:
        env.close()
    out = summarize(rows)
    assert out["wide"]["episodes"] + out["fits"]["episodes"] == 6
    assert out["wide"]["successes"] + out["fits"]["successes"] == sum(r["success"] for r in rows)
    assert 0 < out["wide"]["episodes"] < 6  # the set mixes both (demonstrators_elongated: most are wide)


def test_update_speed_counts_a_linear_layers_forward_and_backward_as_three_matrix_products() -> None:
    import torch

    from benchmarks.update_speed import flops_per_call

    layer, x = torch.nn.Linear(40, 256), torch.randn(64, 40, requires_grad=True)
    flops = flops_per_call(lambda: layer(x).sum().backward())
    assert flops == 3 * 2 * 64 * 40 * 256  # y = x W^T, dL/dx = g W, dL/dW = g^T x


def test_update_speed_sees_the_papers_update_do_more_arithmetic_than_the_td3_equivalent() -> None:
    from benchmarks.update_speed import flops_per_call, ours_update_step
    from ddpgfd_core.config import AgentConfig

    td3_like = AgentConfig(actor_hidden=(256,) * 3, critic_hidden=(256,) * 3, lambda_n=0.0, priority_lambda=0.0,
                           lambda_bc=0.0, q_filter=False, critic_l2=0.0, lambda_det=0.0, policy_delay=2)
    td3 = flops_per_call(ours_update_step(td3_like))
    ours = flops_per_call(ours_update_step(AgentConfig(), demo_fraction=0.25))
    # 10-step targets on a second set of next states, a fourth critic layer, the |grad_a Q1|^2 term, BC rows
    assert 1.5 * td3 < ours < 2.5 * td3


def test_update_speed_writes_no_loop_rate_for_a_run_a_signal_stopped() -> None:
    """``Trainer.run`` returns early on SIGTERM; dividing the requested steps by its time once gave a pixel loop
    of 218 env steps/s where the uninterrupted loop makes 2-15."""
    from benchmarks.update_speed import loop_rate

    marks = {100: 10.0, 300: 12.0}
    assert loop_rate({"interrupted": False, "env_steps": 300, "signal": None}, marks, 100, 300) == 100.0
    with pytest.raises(SystemExit, match="SIGTERM after 120 env steps"):
        loop_rate({"interrupted": True, "env_steps": 120, "signal": "SIGTERM"}, marks, 100, 300)


def test_update_speed_loop_times_steps_not_the_end_of_budget_evaluation(monkeypatch) -> None:
    """A run evaluates when it reaches its budget and saves when it stops; the loop rate must time neither (a
    1500-step pixel measurement once carried 1000 more env steps of evaluation). The benchmark's clock jumps 1000 s
    whenever the run evaluates or saves: timed, they would put 200 steps under 0.2 steps/s, whatever the load."""
    from benchmarks import update_speed
    from ddpgfd_core.presets import make_config
    from ddpgfd_core.run.trainer import Trainer

    jump = [0.0]
    monkeypatch.setattr(update_speed, "time", types.SimpleNamespace(perf_counter=lambda: time.perf_counter() + jump[0]))

    def evaluate(*args, **kwargs):
        jump[0] += 1000.0
        return {"success_rate": 0.0}

    def save(self):
        jump[0] += 1000.0
        return self.out

    monkeypatch.setattr(Trainer, "_evaluate_and_log", evaluate)
    monkeypatch.setattr(Trainer, "checkpoint", save)
    cfg = make_config("ours", task="point_reach", obs="state", steps=301, pretrain_steps=0, demo_episodes=2,
                      eval_every=10**9, checkpoint_every=10**9, progress=False, batch_size=16, action_dims=2)
    rate, trainer = update_speed.timed_loop(cfg, 300)
    assert trainer.state.env_steps == 300
    assert jump[0] >= 1000.0  # the run did save at its stop, outside the timed steps
    assert rate > 1.0
    with pytest.raises(ValueError, match="steps \\+ 1 = 301"):
        update_speed.timed_loop(make_config("ours", task="point_reach", steps=300), 300)


def test_perceived_state_probe_replaces_only_the_positions_it_is_told() -> None:
    from benchmarks.perceived_state_probe import parse_head, perceived
    from ddpgfd_core.envs.robot import ROBOT_OBS

    assert parse_head("2000:0") == (2000, 0) and parse_head("1:200") == (1, 200)
    for bad in ("2000", "0:5", "10:-1", "a:b"):
        with pytest.raises(SystemExit, match=f"--heads '{bad}' is not allowed; use STEPS:SCENES"):
            parse_head(bad)
    state = np.arange(34, dtype=np.float32)
    det = np.array([100, 101, 102, 200, 201, 202, 300, 301, 302], np.float32)
    goal = slice(-3, None)
    assert np.array_equal(perceived(state, det, "true state", goal), state)
    obj = perceived(state, det, "perceived object", goal)
    tcp = state[ROBOT_OBS["tcp_pos"]]
    assert np.array_equal(obj[15:18], det[:3]) and np.array_equal(obj[28:31], det[:3] - tcp)
    assert np.array_equal(obj[18:28], state[18:28]) and np.array_equal(obj[goal], state[goal])
    both = perceived(state, det, "perceived object and goal", goal)
    assert np.array_equal(both[goal], det[6:]) and np.array_equal(both[15:18], det[:3])
    assert np.array_equal(perceived(state, det, "perceived goal", goal)[:31], state[:31])


def test_pixel_runs_reports_every_config_difference_beyond_the_compared_fields() -> None:
    from benchmarks.pixel_runs import markdown, other_differences

    def row(inputs: str, encoder: str, seed: int, **agent: object) -> dict:
        return {"method": "ours", "actor_inputs": inputs, "encoder": encoder, "seed": seed, "env_steps": 1000,
                "bf16_encoder": bool(agent.pop("bf16_encoder", False)),
                "env_steps_per_s": 50.0,
                "best_eval": 0.5, "last_eval": 0.25, "final_test": 0.3, "final_test_episodes": 100,
                "det_errors_cm": {"object": 2.0, "gripper": 1.0, "goal": 4.0},
                "config": {"env": {"obs": "pixels"}, "agent": {"actor_inputs": inputs, "encoder": encoder, **agent},
                           "replay": {}, "train": {"seed": seed}}}

    same = [row("robot_goal", "frozen", 0), row("full_state", "end_to_end", 1)]
    assert other_differences(same) == []
    assert "none." in markdown(same, [])
    changed = same + [row("full_state", "frozen", 0, lr_actor=1e-3)]
    assert other_differences(changed) == ["agent.lr_actor"]
    table = markdown(changed, other_differences(changed))
    assert "`agent.lr_actor`" in table and \
        "| ours | full_state | frozen | float32 | 0 | 1,000 | 50.0 | 50 % | 25 % | 30 % of 100 |" in table
    assert "Over seeds" not in table  # one seed per reading: no group line
    seeds = [row("full_state", "frozen", 0), row("full_state", "frozen", 1), row("full_state", "frozen", 2)]
    seeds[1]["final_test"], seeds[2]["final_test"] = 0.6, 0.9
    assert "Over seeds 0, 1, 2 of ours, full_state, frozen, float32 convs: final test 60 % on average (from 30 to " \
           "90 %)" in markdown(seeds, [])
    # a seed whose encoder ran in bf16 (another CPU) is a group of its own, never averaged with the float32 ones
    mixed = seeds + [row("full_state", "frozen", 0, bf16_encoder=True), row("full_state", "frozen", 1, bf16_encoder=True)]
    mixed[3]["final_test"], mixed[4]["final_test"] = 1.0, 0.8
    table = markdown(mixed, other_differences(mixed))
    assert "Over seeds 0, 1, 2 of ours, full_state, frozen, float32 convs: final test 60 %" in table
    assert "Over seeds 0, 1 of ours, full_state, frozen, bf16 convs: final test 90 %" in table
    assert "bf16_encoder" not in table.split("Other configuration fields")[1]
    # another method's preset is not a difference; a field it changed by hand is
    other = {**row("full_state", "frozen", 0), "method": "rainbow_ddpg"}
    other["config"] = {**other["config"], "replay": {"demo_reward": "env"}}
    assert other_differences(seeds + [other]) == []
    other["config"]["agent"] = {**other["config"]["agent"], "lr_actor": 5e-4}
    assert other_differences(seeds + [other]) == ["agent.lr_actor"]


def test_eval_policies_on_a_few_files_keeps_policies_json_for_every_shipped_policy(monkeypatch) -> None:
    import sys

    from benchmarks import eval_policies

    monkeypatch.setattr(sys, "argv", ["eval_policies", "--files", "data/checkpoints/x.pt"])
    with pytest.raises(SystemExit, match="give it its own --out, so that policies.json keeps every shipped policy"):
        eval_policies.main()


def test_preset_diagnostics_averages_the_seeds_at_the_steps_every_seed_reached(tmp_path) -> None:
    import json

    from benchmarks.preset_diagnostics import at_steps, group_runs
    from ddpgfd_core.presets import make_config

    for seed, (q, bc) in enumerate(((10.0, 0.1), (20.0, 0.3))):
        folder = tmp_path / f"run{seed}"
        folder.mkdir()
        cfg = make_config("ours+her4", task="irregular", seed=seed, steps=20_000)
        (folder / "config.json").write_text(json.dumps(cfg.to_dict()))
        lines = [{"kind": "eval", "env_steps": s, "success_rate": 0.5 * seed, "q_mean": q, "actor_bc": bc}
                 for s in ((10_000, 20_000) if seed else (10_000,))]
        (folder / "metrics.jsonl").write_text("".join(json.dumps(x) + "\n" for x in lines))
    groups = group_runs([tmp_path])
    assert list(groups) == [("irregular", "ours+her4", 5)]
    rows = at_steps(groups[("irregular", "ours+her4", 5)])
    assert [r["env_steps"] for r in rows] == [10_000]  # 20,000 is reached by one seed only
    assert rows[0]["q_mean"] == 15.0 and rows[0]["actor_bc"] == pytest.approx(0.2) and rows[0]["success_rate"] == 0.25
    assert rows[0]["q_filter_pass"] is None  # not logged by these runs
