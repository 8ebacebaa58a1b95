"""Chapter 06's helpers: Table 1's rows with their status, the curves, the shipped policies' episodes and their
breakdown, the paired comparison, the success count of the silent-bug exercise and the widget."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from ddpgfd_core import book


def _entry(task, method, n_seeds, n_finished, tests):
    return {"task": task, "method": method, "obs": "state", "action_dims": 5, "n_seeds": n_seeds,
            "n_finished": n_finished, "env_steps": [200_000] * n_finished + [10_000] * (n_seeds - n_finished),
            "target_steps": [200_000] * n_seeds, "final_success": [0.5] * n_seeds, "final_test": tests,
            "mean": 0.5, "test_mean": None if None in tests else float(np.mean(tests)),
            "test_ci_low": None, "test_ci_high": None}


# ------------------------------------------------------------------------------------------------ Table 1
def test_table1_rows_keep_unfinished_groups_apart(tmp_path):
    path = tmp_path / "summary.json"
    path.write_text(json.dumps({"entries": [_entry("pick_and_place", "ours", 2, 2, [0.7, 0.8]),
                                            _entry("stack", "ours", 2, 1, [0.3, None]),
                                            _entry("pick_and_place", "her", 1, 1, [0.01])]}))
    rows = {(r.task, r.method): r for r in book.table1_status(str(path))}
    assert rows[("pick_and_place", "ours")].status == "finished" and rows[("pick_and_place", "ours")].paper == 0.95
    assert rows[("stack", "ours")].status == "unfinished" and rows[("stack", "rainbow_ddpg")].status == "not run"
    lines = book.table1_lines(list(rows.values()))
    stack = next(line for line in lines if "stacking" in line and "ours" in line)
    assert "UNFINISHED" in stack and "not compared" in stack and "10,000 of 200,000" in stack
    assert "30 %" not in stack  # the finished seed's final test is not reported as the row's
    assert "final test 75 %" in next(line for line in lines if "pick-and-place" in line and " ours " in line)
    her = next(line for line in lines if "pick-and-place" in line and " her " in line)
    assert "final test 1 % at 1 seed (no CI)" in her and "[" not in her.split("):")[1]
    with pytest.raises(ValueError, match="does not exist"):
        book.table1_status(str(tmp_path / "missing.json"))


def test_run_commits_name_each_archived_seeds_commit(tmp_path):
    commits = book.run_commits()
    her = commits[("pick_and_place", "her", "state", 5)]
    assert len(her) == 3 and all(c.startswith("d3d75eb") for c in her)  # the baselines' rerun with the fixes
    assert len(commits[("stack", "ours", "state", 5)]) == 5 and None not in commits[("stack", "ours", "state", 5)]
    gone = tmp_path / "summary.json"  # a summary whose run folders are not in the repository: no commits to read
    gone.write_text(json.dumps({"root": "runs/no_such_sweep", "entries": [_entry("stack", "ours", 1, 1, [0.5])]}))
    assert book.run_commits(str(gone)) == {}


def test_the_shipped_table1_and_curves_agree():
    rows = book.table1_status()
    pp = {r.method: r for r in rows if r.task == "pick_and_place"}
    assert pp["ours"].status == "finished" and pp["ours"].n_seeds >= 3 and len(pp["ours"].final_test) == pp["ours"].n_seeds
    assert pp["her"].status == "finished" and pp["her"].paper == 0.0 and pp["her"].test_mean <= 0.02  # rerun, 3 seeds
    for r in rows:  # finished means every seed at its budget, with a final test
        if r.status == "finished":
            assert all(s >= t for s, t in zip(r.env_steps, r.target_steps)) and None not in r.final_test
    curves = book.read_task_curves()
    for r in (r for r in rows if r.status != "not run"):
        seeds = [s for (t, m, s) in curves if (t, m) == (r.task, r.method)]
        assert len(seeds) == r.n_seeds
        assert sorted(curves[(r.task, r.method, s)]["success_rate"][-1] for s in seeds) == pytest.approx(sorted(r.last_eval))
    fig = book.plot_table1_curves(curves, rows)
    assert len(fig.axes) == 2


# ------------------------------------------------------------------------------------------------ episodes
def test_episode_outcome_is_the_evaluation_episode_and_the_benchmark_uses_it():
    from benchmarks.failure_modes import final_test_episode
    from ddpgfd_core.run.build import evaluation_seeds, make_env
    from ddpgfd_core.run.evaluation import load_agent, run_episode

    agent, config = load_agent(book.SHIPPED_FIXED_POLICIES["ours"])
    env = make_env(config)
    try:
        for seed in evaluation_seeds(book.FRESH_EVAL_SEED, 2):
            row = book.episode_outcome(agent, env, seed)
            success, total = run_episode(agent, env, seed)
            assert row["success"] == success and sum(row["rewards"]) == pytest.approx(total)
            assert book.success_rate_at_end([row["rewards"]]) == float(success)
            assert row["goal_on_table"] in (True, False) and row["closest_gripper_object_m"] < 1.0
            assert final_test_episode(agent, env, seed) == {k: v for k, v in row.items() if k != "rewards"}
    finally:
        env.close()


def test_breakdown_and_where_lost_count_the_right_episodes():
    rows = [{"success": True, "goal_on_table": True, "lifted": True},
            {"success": False, "goal_on_table": False, "lifted": True},
            {"success": False, "goal_on_table": True, "lifted": False},
            {"success": True, "goal_on_table": False, "lifted": True}]
    b = book.outcome_breakdown(rows)
    assert b["all"] == (2, 4) and b["goal in the air"] == (1, 2) and b["never lifted"] == (0, 1) and b["lifted"] == (2, 3)
    assert book.where_lost(rows) == {"never lifted": 1, "lifted, goal in the air": 1, "lifted, goal on the table": 0,
                                     "lost in all": 2}
    for r in book.read_failure_modes():  # the stored episodes give the stored rates
        assert r["breakdown"]["all"][0] == round(100 * r["success_rate"]) and r["breakdown"]["all"][1] == 100


# ------------------------------------------------------------------------------------------------ paired tests
def test_mcnemar_and_the_paired_bootstrap():
    a = [True] * 9 + [False] * 1 + [True] * 5
    b = [False] * 9 + [True] * 1 + [True] * 5
    assert book.paired_table(a, b) == {"both": 5, "only A": 9, "only B": 1, "neither": 0}
    assert book.mcnemar_exact_p(a, b) == pytest.approx(2 * 11 / 1024)
    assert book.mcnemar_exact_p([True, False], [True, False]) == 1.0
    assert book.paired_bootstrap_diff([True, False], [True, False]) == (0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="equally long"):
        book.paired_table([True], [True, False])
    # strongly correlated outcomes: pairing narrows the interval of the difference
    rng = np.random.default_rng(0)
    x = rng.random(200) < 0.6
    y = x.copy()
    y[rng.choice(200, 12, replace=False)] = False
    _, pl, ph = book.paired_bootstrap_diff(x, y, seed=1)
    _, ul, uh = book.unpaired_bootstrap_diff(x, y, seed=1)
    assert ph - pl < 0.5 * (uh - ul)


def test_success_counts_the_last_step_only():
    episodes = [[0, 1, 0], [0, 0, 1], [1, 1, 1], [0, 0]]
    assert book.success_rate_at_end(episodes) == 0.5
    assert book.success_rate_any_step(episodes) == 0.75
    with pytest.raises(ValueError, match="at least one episode"):
        book.success_rate_at_end([])


# ------------------------------------------------------------------------------------------------ the widget
def test_evaluation_spread_is_binomial_and_rejects_bad_values():
    s = book.evaluation_spread(episodes=20, true_rate=0.75, evaluations=4000, seed=0)
    assert s["se"] == pytest.approx(np.sqrt(0.75 * 0.25 / 20)) and abs(s["sd"] - s["se"]) < 0.05 * s["se"]
    assert set(np.unique(s["rates"] * 20)) <= set(range(21))
    assert book.evaluation_spread(100, 0.75, 4000, 0)["sd"] < 0.5 * s["sd"]
    with pytest.raises(ValueError, match="true_rate"):
        book.evaluation_spread(20, 1.5)
    with pytest.raises(ValueError, match="episodes"):
        book.evaluation_spread(0, 0.5)


def test_widget_reports_bad_values_in_one_line_and_keeps_its_history(capsys):
    w = book.evaluation_spread_widget()
    assert w.last is None and w.manual_button.description == "Simulate"
    labels = {c.description: c for c in w.children if hasattr(c, "value")}
    labels["true success rate"].value = 2.0
    w.manual_button.click()
    out = capsys.readouterr().out  # outside a kernel the Output widget's clear_output writes terminal codes
    assert out.count("Not run:") == 1 and "Traceback" not in out
    assert out.rstrip().endswith("Not run: true success rate = 2.0 is not allowed; use a success rate between 0 and 1.")
    labels["true success rate"].value = 0.75
    labels["simulated evaluations"].value = 200
    w.manual_button.click()
    w.manual_button.click()
    assert len(w.history) == 2 and "run 2: measured rates sd" in capsys.readouterr().out


def test_peak_and_end_reads_each_seeds_best_and_last_evaluations():
    curves = {("stack", "ours", 1): {"env_steps": np.array([1e4, 2e4, 3e4, 4e4, 5e4]),
                                     "success_rate": np.array([0.1, 0.9, 0.5, 0.4, 0.3])},
              ("stack", "her", 0): {"env_steps": np.array([1e4]), "success_rate": np.array([0.0])}}
    (r,) = book.peak_and_end(curves, methods=("ours",))
    assert (r["seed"], r["best"], r["best_at"], r["last_at"]) == (1, 0.9, 20_000, 50_000)
    assert r["last3"] == pytest.approx(0.4) and r["drop_points"] == pytest.approx(50.0)
    assert [x["method"] for x in book.peak_and_end(curves)] == ["her", "ours"]  # every method by default


def test_buffer_pairs_match_runs_by_task_method_and_seed_and_skip_unfinished(tmp_path):
    import json

    def summary(path, entries):
        path.write_text(json.dumps({"entries": [
            {"task": t, "method": m, "obs": "state", "action_dims": 5, "seeds": seeds, "final_test": tests,
             "finished": done} for t, m, seeds, tests, done in entries]}))
        return str(path)

    old = summary(tmp_path / "old.json", [("stack", "ours", [1, 2], [0.6, 0.5], [True, True]),
                                          ("pick_and_place", "rainbow_ddpg", [0, 1], [0.7, 0.8], [True, True])])
    new = summary(tmp_path / "new.json", [("stack", "ours", [0, 1, 2], [0.9, 0.95, None], [True, True, False]),
                                          ("pick_and_place", "rainbow_ddpg", [0], [0.9], [True])])
    rows = book.buffer_pairs(new, old)
    assert [(r["task"], r["method"], r["seed"]) for r in rows] == [("pick_and_place", "rainbow_ddpg", 0),
                                                                   ("stack", "ours", 1)]
    assert rows[1]["buffer_5e4"] == 0.6 and rows[1]["whole_run"] == 0.95
    assert rows[1]["change_points"] == pytest.approx(35.0)


def test_variant_results_are_none_until_run_and_read_when_written(tmp_path):
    found = book.variant_results(str(tmp_path))
    assert set(found) == {"ablations", "candidates", "demo_count"}
    assert all(v["markdown"] is None and "fidelity_runs.sh" in v["command"] for v in found.values())
    (tmp_path / "table_candidates.md").write_text("**Candidates.**\n")
    (tmp_path / "table_candidates.csv").write_text("method,n_seeds\nours,3\n")
    found = book.variant_results(str(tmp_path))
    assert found["candidates"]["markdown"] == "**Candidates.**\n" and found["candidates"]["rows"][0]["n_seeds"] == "3"
    assert found["candidates"]["png"] is None and found["ablations"]["markdown"] is None


def test_buffer_contents_reads_only_runs_that_logged_the_buffer(tmp_path):
    import matplotlib.pyplot as plt

    from ddpgfd_core.analysis.results import CURVE_FIELDS

    rows = [dict.fromkeys(CURVE_FIELDS, "") for _ in range(3)]
    for r, (method, steps, share, span) in zip(rows, [("ours", 1e4, 0.7, 9800), ("ours", 2e4, 0.5, 19600),
                                                      ("rainbow_ddpg", 1e4, "", "")]):
        r.update(task="stack", method=method, obs="state", action_dims=5, seed=0, env_steps=steps,
                 success_rate=0.5, buffer_demo_start=share, buffer_span=span)
    path = tmp_path / "curves.csv"
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CURVE_FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    contents = book.buffer_contents(str(path))
    assert list(contents) == [("stack", "ours", 0)]
    assert contents[("stack", "ours", 0)]["buffer_span"].tolist() == [9800, 19600]
    fig = book.plot_buffer_contents(contents)
    assert len(fig.axes) == 2 and len(fig.axes[1].lines) == 2
    plt.close(fig)


def _ablation_summary(tmp_path, groups):
    """A fidelity summary.json and archive under tmp_path: groups of (method, seeds, final tests)."""
    entries, archive = [], tmp_path / "archive"
    for method, seeds, tests in groups:
        folders = [f"pick_and_place_{method}_state_5d_s{s}" for s in seeds]
        for folder in folders:
            (archive / folder).mkdir(parents=True)
            (archive / folder / "final_test.json").write_text(json.dumps({"episodes": 100}))
        entries.append({"task": "pick_and_place", "method": method, "obs": "state", "action_dims": 5,
                        "seeds": list(seeds), "folders": folders, "final_test": list(tests)})
    entries.append({"task": "stack", "method": "ours+no_bc", "obs": "state", "action_dims": 5, "seeds": [0],
                    "folders": ["x"], "final_test": [0.0]})  # another task: not an ablation of the table
    path = tmp_path / "summary.json"
    path.write_text(json.dumps({"entries": entries}))
    return str(path), str(archive)


def test_ablation_effects_compare_each_switch_with_ours_seed_by_seed(tmp_path):
    summary, archive = _ablation_summary(tmp_path, [
        ("ours", [0, 1, 2], [0.95, 0.91, 0.97]), ("ours+no_bc", [0], [0.40]),
        ("ours+no_per", [0, 1], [0.96, 0.92]), ("ours+demos_50", [0], [0.98]), ("ours+no_nstep", [0], [None])])
    effects = book.ablation_effects(summary, archive)
    assert [r["switch"] for r in effects] == ["no_bc", "no_per"]  # largest loss first; sensitivity, untested left out
    no_bc, no_per = effects
    assert no_bc["diff"] == pytest.approx(0.40 - np.mean([0.95, 0.91, 0.97]))
    assert no_bc["shared"] == [0] and no_bc["shared_diff"] == pytest.approx(-0.55)
    half = 1.959964 * np.sqrt(0.4 * 0.6 / 100 + 0.95 * 0.05 / 100)  # the 97.5 % quantile of the normal
    assert no_bc["episode_ci"] == pytest.approx((-0.55 - half, -0.55 + half))
    assert no_bc["below_all"] and no_bc["compare"] is None  # one seed: no interval over seeds
    assert not no_per["below_all"] and no_per["compare"] is not None
    assert no_per["shared_diff"] == pytest.approx(np.mean([0.96 - 0.95, 0.92 - 0.91]))
    lines = book.ablation_lines(effects)
    assert lines[0].startswith("no_bc: 40 % (1 seed(s): 40), -54 points") and "every seed below" in lines[0]
    assert "over seeds [" in lines[1] and "every seed below" not in lines[1]


def test_ablation_effects_read_a_same_config_twins_runs(tmp_path):
    summary, archive = _ablation_summary(tmp_path, [("ours", [0, 1], [0.95, 0.91]),
                                                    ("rainbow_ddpg", [0, 1], [0.98, 0.96])])
    (effect,) = book.ablation_effects(summary, archive)
    assert effect["switch"] == "no_relabel" and effect["same_as"] == "rainbow_ddpg"
    assert effect["final_test"] == [0.98, 0.96] and effect["diff"] == pytest.approx(0.04)
    assert book.ablation_lines([effect])[0].startswith("no_relabel (= rainbow_ddpg's runs): 97 %")


def test_ablation_effects_are_empty_without_ours(tmp_path):
    summary, archive = _ablation_summary(tmp_path, [("ours+no_bc", [0], [0.40])])
    assert book.ablation_effects(summary, archive) == []


def test_demo_action_gap_reads_the_logged_q_values_of_each_run(tmp_path):
    import matplotlib.pyplot as plt

    folder = tmp_path / "pick_and_place_ours+no_bc_state_5d_s0"
    folder.mkdir()
    lines = [{"kind": "pretrain", "env_steps": 0},
             {"kind": "eval", "env_steps": 10_000, "success_rate": 0.0, "q_demo": 5.0, "q_pi_demo": 2.0,
              "q_filter_pass": 0.7},
             {"kind": "eval", "env_steps": 20_000, "success_rate": 0.1, "q_demo": 6.0, "q_pi_demo": 6.5,
              "q_filter_pass": 0.4},
             {"kind": "eval", "env_steps": 30_000, "success_rate": 0.2}]  # no actor update logged: left out
    (folder / "metrics.jsonl").write_text("".join(json.dumps(x) + "\n" for x in lines))
    gaps = book.demo_action_gap(("ours", "ours+no_bc"), archive=str(tmp_path))
    assert list(gaps) == ["ours+no_bc"]  # ours has no run here
    assert gaps["ours+no_bc"]["env_steps"].tolist() == [10_000, 20_000]
    assert gaps["ours+no_bc"]["gap"].tolist() == [3.0, -0.5]
    fig = book.plot_demo_action_gap(gaps)
    assert len(fig.axes) == 3
    plt.close(fig)


def test_ablation_effects_pair_the_episodes_where_both_tests_kept_their_outcomes(tmp_path):
    summary, archive = _ablation_summary(tmp_path, [("ours", [0, 1], [0.9, 0.8]), ("ours+no_per", [0, 1], [0.8, 0.8])])
    ours = [1] * 90 + [0] * 10  # seed 0: ours solves 90; the ablation loses 12 of those and wins 2 ours lost
    ablation = [1] * 78 + [0] * 12 + [1] * 2 + [0] * 8
    seeds = [1_100_000_000, 1_100_000_099]
    for folder, won in (("pick_and_place_ours_state_5d_s0", ours), ("pick_and_place_ours+no_per_state_5d_s0", ablation)):
        (Path(archive) / folder / "final_test.json").write_text(json.dumps(
            {"episodes": 100, "success_rate": sum(won) / 100, "seeds": seeds, "successes": won}))
    (effect,) = book.ablation_effects(summary, archive)
    assert list(effect["paired"]) == [0]  # seed 1 kept no outcomes: binomial there
    pair = effect["paired"][0]
    assert (pair["only_ablation"], pair["only_ours"], pair["episodes"]) == (2, 12, 100)
    assert pair["p"] == pytest.approx(book.mcnemar_exact_p(ablation, ours)) and pair["p"] < 0.05
    paired_var = (14 / 100 - (10 / 100) ** 2) / 100
    unpaired_var = 0.8 * 0.2 / 100 + 0.8 * 0.2 / 100
    half = 1.959964 * np.sqrt((paired_var + unpaired_var) / 4)
    assert effect["episode_ci"] == pytest.approx((-0.05 - half, -0.05 + half))
    assert paired_var < 0.8 * 0.2 / 100 + 0.9 * 0.1 / 100  # pairing narrows seed 0's part
    assert "seed 0, episode by episode: 2 solved only with it off, 12 only by ours" in book.ablation_lines([effect])[0]
