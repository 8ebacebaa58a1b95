"""Chapter 09's helpers: the preset matrix and diffs computed from presets.py, the demo labels under each rule,
AAC-with-state = HER, the hindsight statistics on the library's own replay buffer, the exercises' references
(against the replay buffer's HER), the PointReach configurations, the shipped Table 1 and SB3 records, and the
widget's one-line rejections."""

from __future__ import annotations

import numpy as np
import pytest

from ddpgfd_core import book
from ddpgfd_core.presets import METHODS, make_config


# ------------------------------------------------------------------------------------------------- the presets
def test_every_field_in_which_the_presets_differ_is_shown_by_a_row():
    differing = {name for name, _ in book.preset_fields()}
    read = {f for comp in book.COMPONENTS for f in comp.fields}
    assert differing and differing <= read, f"no matrix row shows {sorted(differing - read)}"
    matrix = book.preset_matrix()
    assert matrix["methods"] == list(METHODS) and matrix["fields"] == []
    rows = dict(matrix["rows"])
    assert rows["HER k (future)"] == ["off", "off", "4", "4", "off"]
    assert rows["demo reward rule"][:2] == ["all_ones", "env"]
    assert rows["actor input"][2].startswith("pixels")


def test_a_changed_preset_changes_the_matrix():
    """The table is computed, not typed: an override shows up in its row (and as a differing field)."""
    plain = dict(book.preset_matrix(("ours", "her"))["rows"])
    changed = dict(book.preset_matrix(("ours", "her"), n_step=5)["rows"])
    assert plain["returns"][0] == "1 + 10-step (x 0.5)" and changed["returns"][0] == "1 + 5-step (x 0.5)"
    assert changed["returns"][1] == "1-step"  # lambda_n = 0 for her: the n-step term is off whatever n is


def test_rainbow_ddpg_differs_from_ours_only_in_the_demo_reward():
    diff = book.config_diff(make_config("ours"), make_config("rainbow_ddpg"))
    assert diff == [("method", "ours", "rainbow_ddpg"), ("replay.demo_reward", "all_ones", "env")]
    for task in ("stack", "irregular"):
        acting = [d for d in book.config_diff(make_config("ours", task=task), make_config("rainbow_ddpg", task=task))
                  if d[0] not in book.NAME_FIELDS]
        assert acting == [("replay.demo_reward", "all_ones", "env")]


def test_aac_with_state_observations_is_her():
    diff = book.config_diff(make_config("aac", obs="state"), make_config("her"))
    assert diff == [("method", "aac", "her")]
    same = book.agents_identical(make_config("aac", obs="state"), make_config("her"))
    assert same["spec_equal"] and same["equal"] and same["tensors"] > 0
    other = book.agents_identical(make_config("her", seed=1), make_config("her"))
    assert other["spec_equal"] and not other["equal"]  # the comparison can fail: another seed, other weights


def test_aac_and_her_train_to_the_same_numbers_on_point_reach():
    a, b = book.baseline_config("aac", steps=120, seed=0), book.baseline_config("her", steps=120, seed=0)
    assert a.env.obs == "state"
    check = book.same_training(a, b)
    assert check["identical"] and check["lines"] >= 2
    c = book.same_training(b, book.baseline_config("ddpg", steps=120, seed=0))
    assert not c["identical"] and c["differences"]


def test_print_diff_counts_the_configuration_fields(capsys):
    book.print_diff(make_config("ours"), make_config("rainbow_ddpg"))
    out = capsys.readouterr().out
    n = len(book.flat_config(make_config("ours"))) - 2
    assert f"(1 of {n} configuration fields differ, besides the name)" in out and "replay.demo_reward" in out


# ----------------------------------------------------------------------------------------------- the labels
def test_demo_labels_under_each_rule_against_the_env():
    counts = book.demo_label_conflicts(("all_ones", "env", "sparse_last", "sparse_cut"))
    env, ones, last, cut = (counts[r] for r in ("env", "all_ones", "sparse_last", "sparse_cut"))
    assert env["one_where_env_zero"] == env["zero_where_env_one"] == 0
    assert ones["zero_where_env_one"] == 0 and ones["one_where_env_zero"] > 0
    assert last["one_where_env_zero"] == 0 and last["zero_where_env_one"] > 0
    # the env pays 1 on a step iff the demo is at its goal: all_ones adds the rest, sparse_last removes all but one
    # at-goal step per demo, and sparse_cut keeps each demo up to its first success
    paid = ones["transitions"] - ones["one_where_env_zero"]
    assert last["zero_where_env_one"] == paid - last["demos"]
    assert cut["transitions"] == ones["one_where_env_zero"] + cut["demos"]


def test_the_results_files_the_chapter_reads():
    after = book.read_summary()
    assert np.allclose(after.runs["ours"].final_test, [0.71, 0.82, 0.72])
    assert np.allclose(after.runs["rainbow_ddpg"].final_test, [0.59, 0.71, 0.87, 0.84, 0.67])
    zeros = {(r["task"], r["method"], r["obs"]): r for r in book.zero_rows()}
    assert set(zeros) == {("pick_and_place", "her", "state"), ("pick_and_place", "ddpg", "state"),
                          ("stack", "her", "state"), ("stack", "ddpg", "state"), ("pick_and_place", "aac", "pixels")}
    for r in zeros.values():
        assert r["final_test"] and all(x == 0.0 for x in r["final_test"])
        assert r["provenance"]["created"] < after.provenance["created"]  # older than the fidelity rerun
    rerun = {(r["task"], r["method"]): r for r in book.zero_rows(book.FIDELITY_DIR + "/summary.json",
                                                                 methods=("her", "ddpg"))}
    assert set(rerun) == {(t, m) for t in ("pick_and_place", "stack") for m in ("her", "ddpg")}
    for r in rerun.values():  # with the fixes, three seeds: at most one evaluation episode and two test successes
        assert sorted(r["seeds"]) == [0, 1, 2]
        assert all(x <= 0.05 for x in r["best_success"]) and all(x <= 0.02 for x in r["final_test"])
    assert sum(x > 0 for r in rerun.values() for x in r["final_test"]) == 2  # her on pick-and-place, seeds 0 and 2
    modes = {m["run"]: m["breakdown"] for m in book.read_failure_modes(book.RESULTS_DIR + "/failure_modes_baselines.json")}
    assert len(modes) == 12 and sum(b["all"][0] for b in modes.values()) == 3
    for b in modes.values():  # every success a push: a goal on the table, the cube never lifted 2 cm
        assert b["all"][0] == b["goal on the table"][0] == b["never lifted"][0] and b["lifted"][0] == 0
    push = modes["pick_and_place_her_state_5d_s0"]
    assert push["all"] == (1, 100) and push["goal on the table"] == (1, 50) and push["lifted"] == (0, 0)
    sb3 = book.sb3_reference()
    assert sb3["steps"] == 200_000 and sb3["seed"] == 0 and sb3["final"]["success_rate"] == 0.0
    assert len(sb3["rows"]) == 20 and max(r["success_rate"] for r in sb3["rows"]) == 0.0
    rows = {name: (ours, theirs) for name, ours, theirs in book.her_against_sb3(sb3)}
    assert rows["transitions sampled in the budget"] == ("6,400,000", "50,944,000")
    assert rows["HER"] == ("future, k = 4", "future, k = 4")
    with pytest.raises(ValueError, match="does not exist"):
        book.sb3_reference("/nonexistent/sb3")
    with pytest.raises(ValueError, match="does not exist"):
        book.zero_rows("/nonexistent/summary.json")


def test_zero_rows_and_the_before_after_figure_take_finished_runs_of_any_count(tmp_path):
    import json

    import matplotlib.pyplot as plt

    done = {"task": "stack", "method": "her", "obs": "state", "action_dims": 5, "seeds": [0, 1], "env_steps": [10, 10],
            "target_steps": [10, 10], "finished": [True, True], "final_test": [0.0, 0.0], "final_success": [0.0, 0.0],
            "budget_hours": [None, None]}
    running = {**done, "task": "pick_and_place", "finished": [True, False], "final_test": [0.0, None]}
    (tmp_path / "summary.json").write_text(json.dumps({"entries": [done, running], "commit": "0" * 40}))
    assert [r["task"] for r in book.zero_rows(str(tmp_path / "summary.json"))] == ["stack"]  # no zero yet in progress
    before, after = book.read_summary(book.RESULTS_DIR + "/summary.json"), book.read_summary()
    fig = book.plot_before_after(before, after)
    labels = [t.get_text() for t in fig.axes[0].get_xticklabels()]
    assert labels[0].endswith("seeds: ours 3, rainbow_ddpg 3") and labels[1].endswith("seeds: ours 3, rainbow_ddpg 5")
    plt.close(fig)


def test_zero_rows_of_an_archived_summary_carry_each_seeds_best_evaluation_and_run_commit(tmp_path):
    import json

    archive = tmp_path / "archive"
    (archive / "pick_and_place_her_state_5d_s0").mkdir(parents=True)
    (archive / "pick_and_place_her_state_5d_s0" / "provenance.json").write_text(json.dumps({"commit": "abc"}))
    entry = {"task": "pick_and_place", "method": "her", "obs": "state", "action_dims": 5, "seeds": [0, 1],
             "folders": ["pick_and_place_her_state_5d_s0", "pick_and_place_her_state_5d_s1"], "env_steps": [10, 10],
             "target_steps": [10, 10], "finished": [True, True], "final_test": [0.0, 0.0],
             "final_success": [0.0, 0.0], "budget_hours": [None, None]}
    results = tmp_path / "results"
    results.mkdir()
    (results / "summary.json").write_text(json.dumps({"entries": [entry], "root": str(archive)}))
    lines = ["task,method,obs,action_dims,seed,env_steps,success_rate"]
    lines += [f"pick_and_place,her,state,{dims},{seed},{step},{rate}" for dims, seed, step, rate in
              [(5, 0, 10, 0.0), (5, 0, 20, 0.05), (5, 1, 10, 0.0), (4, 1, 10, 0.5)]]  # the 4-D row is another run
    (results / "curves.csv").write_text("\n".join(lines) + "\n")
    (row,) = book.zero_rows(str(results / "summary.json"), methods=("her",))
    assert row["best_success"] == [0.05, 0.0] and row["commits"] == ["abc", None]
    (results / "summary.json").write_text(json.dumps({"entries": [entry]}))  # no archive named: nothing to read
    (row,) = book.zero_rows(str(results / "summary.json"), methods=("her",))
    assert row["best_success"] is None and row["commits"] is None


# ------------------------------------------------------------------------------------------------------ HER
def test_her_code_is_the_replay_buffers():
    text = book.her_code()
    assert "def _her_goals" in text and "self.compute_reward(ag_next" in text
    assert "v[relabel, self.state_goal_slice] = goals[relabel]" in text


def _episode(achieved: np.ndarray, goal: np.ndarray):
    from ddpgfd_core.algo.replay import Episode

    t = achieved.shape[0] - 1
    desired = np.repeat(goal[None], t + 1, axis=0).astype(np.float32)
    state = np.concatenate([achieved, desired], axis=1).astype(np.float32)
    return Episode(obs={"state": state, "achieved_goal": achieved.astype(np.float32), "desired_goal": desired},
                   actions=np.zeros((t, 2), np.float32), rewards=np.zeros(t, np.float32))


def test_the_reference_relabelling_matches_the_replay_buffer():
    """Every relabelled row the library's buffer produces for transition t is one of relabel_future's outcomes
    (a goal achieved in s_{t+1} .. s_T, the reward of reaching it from s_{t+1}), and all of them occur."""
    from ddpgfd_core.envs.toy import PointReachEnv
    from ddpgfd_core.algo.replay import PrioritizedReplay

    rng = np.random.default_rng(0)
    achieved = np.vstack([[0.0, 0.0], np.cumsum(rng.normal(0, 0.08, (6, 2)), axis=0)])
    env = PointReachEnv(goal_threshold=0.1)
    replay = PrioritizedReplay(20, 0.98, np.random.default_rng(1), ("state",), n_step=1, prioritized=False, her_k=4,
                               compute_reward=env.compute_reward, state_goal_slice=env.state_goal_slice)
    replay.add_episode(_episode(achieved, np.array([0.9, 0.9])))
    horizon = achieved.shape[0] - 1
    for t in (0, 3, horizon - 1):
        expected = {tuple(np.round(book.relabel_future(achieved, t, (j - t - 1 + 0.5) / (horizon - t), 0.1), 5))
                    for j in range(t + 1, horizon + 1)}
        seen = set()
        for _ in range(40):
            batch = replay.get(np.full(64, t))
            goals = batch.obs["state"].numpy()[:, 2:]
            relabelled = np.any(goals != np.float32(0.9), axis=1)
            rows = np.column_stack([goals, batch.reward.numpy()])[relabelled]
            seen |= {tuple(np.round(r.astype(float), 5)) for r in rows}
        assert seen == expected, (t, seen ^ expected)


def test_relabel_future_edges_and_bad_input():
    achieved = np.arange(8, dtype=float).reshape(4, 2)  # T = 3
    np.testing.assert_allclose(book.relabel_future(achieved, 0, 0.0, 0.5), [2.0, 3.0, 1.0])  # j = 1: reached
    np.testing.assert_allclose(book.relabel_future(achieved, 0, 0.999, 0.5), [6.0, 7.0, 0.0])  # j = T
    np.testing.assert_allclose(book.relabel_future(achieved, 2, 0.5, 0.5), [6.0, 7.0, 1.0])  # last transition
    with pytest.raises(ValueError, match="t=3 is not allowed"):
        book.relabel_future(achieved, 3, 0.5, 0.5)


def test_the_exercise_checkers_tell_the_bug_from_the_fix(capsys):
    cases = book.exercise_cases(seed=0)
    mine = lambda *a: book.relabel_future(*a)  # noqa: E731
    assert book.check_function(mine, book.relabel_future, cases["one"], show_case=False) is True
    past = lambda a, t, u, th: book.relabel_future(a, max(t - 1, 0), u, th)  # noqa: E731
    assert book.check_function(past, book.relabel_future, cases["one"], show_case=False) is False
    assert book.check_relabel_episode(lambda *a: book.relabel_episode(*a)) is True
    assert book.check_relabel_episode(lambda *a: book.buggy_relabel_episode(*a)) is False
    assert book.check_relabel_episode(None) is None
    out = capsys.readouterr().out
    assert "hidden case" in out and "Correct." in out and "No answer yet" in out
    assert "expected" not in out  # a wrong attempt is told neither the case nor the answer
    # the bug is the reward's goal: same goals as the fix, other rewards
    w, desired, u, th = cases["episode"][1]
    g1, r1 = book.buggy_relabel_episode(w, desired, u, th)
    g2, r2 = book.relabel_episode(w, desired, u, th)
    assert np.allclose(g1, g2) and not np.allclose(r1, r2)


def test_hindsight_statistics_on_point_reach_and_a_cube_that_never_moves():
    pr = book.point_reach_episodes(8, seed=0)
    s = book.hindsight_statistics(pr, task="point_reach", samples=2048, seed=0)
    assert s["relabelled"] == pytest.approx(0.8, abs=0.04)
    assert s["goal_at_start"] < 0.2 and 0.0 < s["rewarded_relabelled"] < 0.9
    # a Kuka-like episode in which the object never moves: every hindsight goal is its start, always "reached"
    still = [_episode(np.repeat(np.array([[0.3, -0.2]]), 11, axis=0), np.array([0.9, 0.9])) for _ in range(3)]
    s2 = book.hindsight_statistics(still, task="point_reach", samples=1024, seed=0)
    assert s2["goal_at_start"] == 1.0 and s2["rewarded_relabelled"] == 1.0 and s2["rewarded_kept"] == 0.0
    assert book.object_displacement(still).tolist() == [0.0, 0.0, 0.0]
    assert np.all(book.object_displacement(pr) > 0)


def test_kuka_episodes_random_and_untrained():
    eps = book.kuka_episodes("untrained", 2, seed=0)
    assert len(eps) == 2 and all(len(e) == 50 for e in eps)
    assert {"state", "achieved_goal", "desired_goal"} <= set(eps[0].obs)
    s = book.hindsight_statistics(eps, task="pick_and_place", samples=512, seed=0)
    assert 0.0 <= s["goal_at_start"] <= 1.0 and s["relabelled_rows"] > 0
    with pytest.raises(ValueError, match="policy='scripted' is not allowed"):
        book.kuka_episodes("scripted", 1)


# ------------------------------------------------------------------------------------- PointReach and widget
def test_baseline_configs_share_everything_but_the_preset():
    cfgs = {m: book.baseline_config(m, steps=1000, seed=2) for m in ("ddpg", "her", "ours", "rainbow_ddpg")}
    for m, c in cfgs.items():
        assert c.env.task == "point_reach" and c.env.env_kwargs == {"goal_threshold": book.GOAL_RADIUS}
        assert c.agent.lr_actor == 1e-3 and c.train.steps == 1000 and c.train.seed == 2
    assert cfgs["ours"].train.demo_episodes == 10 and cfgs["her"].train.demo_episodes == 0
    assert cfgs["her"].replay.her_k == 4 and cfgs["ddpg"].replay.her_k == 0
    with pytest.raises(ValueError, match="goal_threshold=-1.0 is not allowed"):
        book.baseline_config("her", goal_threshold=-1.0)
    with pytest.raises(ValueError, match="steps=0 is not allowed"):
        book.baseline_config("her", steps=0)
    with pytest.raises(ValueError, match="method='sac' is not allowed"):
        book.baseline_config("sac")


def test_train_and_summarize_baselines():
    results = book.train_baselines(("ddpg", "her"), seeds=(0,), steps=90)
    rows = {r["method"]: r for r in book.summarize_baselines(results, threshold=0.0)}
    assert set(rows) == {"ddpg", "her"} and rows["her"]["steps"] == 90
    assert rows["her"]["first_at"][0] is not None  # a threshold of 0 is met at the first evaluation
    book.plot_baselines(results)


def test_the_widget_runs_nothing_until_pressed_and_rejects_bad_values(capsys):
    w = book.baseline_widget()
    assert w.last is None and w.manual_button.description == "Train" and w.clear_button is not None
    w.f(method="her", goal_threshold=-1.0, steps=100, seed=0)
    w.f(method="her", goal_threshold=0.1, steps=-1, seed=0)
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines == ["Not run: goal radius = -1.0 is not allowed; use a positive number.",
                     "Not run: env steps = -1 is not allowed; use an integer >= 1."]
    assert w.last is None
    w.f(method="ddpg", goal_threshold=0.1, steps=200, seed=0)  # a good press draws and keeps the run
    assert w.last is not None and len(w.history) == 1
    assert "run 1: ddpg, final success rate" in capsys.readouterr().out
