"""Chapter 10's helpers: reading the shipped results, the statistics beside scipy and the library, the
simulations, the exercises' references and the widget."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from ddpgfd_core import book
from ddpgfd_core.analysis import results


# ------------------------------------------------------------------------------------------------ the data files
def test_the_fidelity_rerun_is_read_at_full_size():
    fidelity = book.read_summary()
    assert set(fidelity.runs) == {"ours", "rainbow_ddpg"}
    assert np.allclose(fidelity.runs["ours"].final_test, [0.71, 0.82, 0.72])
    assert np.allclose(fidelity.runs["rainbow_ddpg"].final_test, [0.59, 0.71, 0.87, 0.84, 0.67])
    assert fidelity.runs["ours"].seeds == (0, 1, 2) and fidelity.runs["rainbow_ddpg"].seeds == (0, 1, 2, 3, 4)
    assert fidelity.runs["ours"].test_episodes == 100 and fidelity.provenance["commit"]
    # every entry still in progress is listed, not read
    import json

    entries = json.load(open(fidelity.path))["entries"]
    assert len(fidelity.unfinished) == sum(not book.entry_finished(e) for e in entries)
    curves = book.read_curves()
    assert sorted(curves) == [("ours", s) for s in (0, 1, 2)] + [("rainbow_ddpg", s) for s in range(5)]
    for c in curves.values():
        assert c["env_steps"][-1] == 200_000 and len(c["env_steps"]) == 20 and set(c["eval_episodes"]) == {20.0}
    # the last row of each curve is the summary's "last evaluation"
    for method, runs in fidelity.runs.items():
        assert [curves[(method, s)]["success_rate"][-1] for s in runs.seeds] == pytest.approx(runs.last_eval)


def test_reading_bad_files_fails_in_one_sentence(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        book.read_summary(str(tmp_path / "summary.json"))
    (tmp_path / "summary.json").write_text(json.dumps({"entries": []}))
    with pytest.raises(ValueError, match="no final-tested entry for task='pick_and_place', method='ours'"):
        book.read_summary(str(tmp_path / "summary.json"))
    (tmp_path / "curves.csv").write_text("task,method,obs,seed,env_steps,success_rate,eval_episodes,wall_s\n")
    with pytest.raises(ValueError, match="has no rows"):
        book.read_curves(str(tmp_path / "curves.csv"))


def _entry(task, method, seeds, finished, final_test, steps=200_000, target=200_000):
    return {"task": task, "method": method, "obs": "state", "action_dims": 5, "seeds": seeds,
            "folders": [f"{task}_{method}_s{s}" for s in seeds], "env_steps": [steps] * len(seeds),
            "target_steps": [target] * len(seeds), "finished": finished, "final_test": final_test,
            "final_success": [0.5] * len(seeds), "n_seeds": len(seeds), "n_finished": sum(finished)}


def test_runs_in_progress_are_listed_and_never_compared(tmp_path):
    entries = [_entry("pick_and_place", "ours", [0, 1, 2], [True] * 3, [0.7, 0.8, 0.75]),
               _entry("pick_and_place", "rainbow_ddpg", [0, 1, 2, 3, 4], [True] * 5, [0.6, 0.7, 0.9, 0.8, 0.7]),
               _entry("stack", "rainbow_ddpg", [0], [False], [None], steps=10_000, target=500_000),
               _entry("stack", "ours", [0, 1], [True, False], [0.3, None], steps=20_000, target=500_000)]
    path = tmp_path / "summary.json"
    path.write_text(json.dumps({"entries": entries, "final_test_episodes": 100}))
    rs = book.read_summary(str(path))
    assert [r.final_test.size for r in rs.runs.values()] == [3, 5]
    assert rs.unfinished == ("stack, rainbow_ddpg, state, 5-D: 1 seed, 0 finished; seed 0 at 10,000 of 500,000 "
                             "env steps",
                             "stack, ours, state, 5-D: 2 seeds, 1 finished; seed 0 at 20,000 of 500,000 env steps; "
                             "seed 1 at 20,000 of 500,000 env steps")
    # a cell in progress, even one with a finished seed, is refused by name
    with pytest.raises(ValueError, match=r"method='ours', obs='state' is still in progress \(stack, ours"):
        book.read_summary(str(path), task="stack")
    with pytest.raises(ValueError, match="rainbow_ddpg.*still in progress"):
        book.read_summary(str(path), task="stack", methods=("rainbow_ddpg",))
    # a curve of a seed still training is in curves.csv too; with runs= only the finished seeds are read
    header = "task,method,obs,action_dims,seed,env_steps,success_rate,eval_episodes,wall_s\n"
    lines = [f"pick_and_place,{m},state,5,{s},10,0.5,20,1.0\n" for m, n in (("ours", 4), ("rainbow_ddpg", 5))
             for s in range(n)]
    (tmp_path / "curves.csv").write_text(header + "".join(lines) + "pick_and_place,ours,state,4,0,10,0.9,20,1.0\n")
    everything = book.read_curves(str(tmp_path / "curves.csv"))
    assert ("ours", 3) in everything and everything[("ours", 0)]["success_rate"].tolist() == [0.5]  # 5-D only
    finished = book.read_curves(str(tmp_path / "curves.csv"), runs=rs)
    assert sorted(finished) == [("ours", s) for s in range(3)] + [("rainbow_ddpg", s) for s in range(5)]
    assert book.entry_finished(entries[0]) and not book.entry_finished(entries[3])
    assert not book.entry_finished({**entries[0], "final_test": [0.7, None, 0.75]})  # finished, one untested
    assert not book.entry_finished({**entries[0], "seeds": []})


def test_the_older_summary_is_the_one_before_the_fixes():
    before = book.read_summary(book.RESULTS_DIR + "/summary.json")
    assert np.allclose(before.runs["rainbow_ddpg"].final_test, [0.36, 0.19, 0.45])
    assert before.provenance["created"] < book.read_summary().provenance["created"]


def test_policy_rechecks_pair_each_policy_with_its_own_final_test():
    rows = {r["file"]: r for r in book.policy_rechecks()}
    fixes = rows["pick_and_place_ours_state_fixes_s0.pt"]
    assert fixes["recheck"] == (32, 50) and fixes["final_test"] == (71, 100) and fixes["matched_by"] == "run folder"
    whole = rows["pick_and_place_ours_state_wholebuffer_s0.pt"]  # an archived run (data/runs/), by its sha256
    assert whole["final_test"] == (91, 100) and whole["matched_by"] == "checkpoint sha256"
    assert whole["source"].startswith("data/runs/fidelity/")
    assert rows["pick_and_place_rainbow_ddpg_state_fixes_s0.pt"]["final_test"] == (59, 100)
    her = rows["pick_and_place_ours_d100_her4_state_s0.pt"]
    assert her["matched_by"] == "checkpoint sha256" and her["final_test"] == (95, 100)
    assert all(r["recheck"][1] == 50 and r["recheck_seed"] == 7 for r in rows.values())


# ---------------------------------------------------------------------------------------------------- statistics
def test_three_seeds_give_the_range_however_it_is_computed():
    for x in ([0.71, 0.82, 0.72], [0.59, 0.71, 0.87], [0.1, 0.5, 0.2]):
        assert book.bootstrap_ci(x) == pytest.approx((min(x), max(x)))
        assert book.exact_percentile_ci(x) == pytest.approx((min(x), max(x)))
        assert results.bootstrap_ci(x) == pytest.approx((min(x), max(x)))
    dist = book.exact_bootstrap([0.71, 0.82, 0.72])
    assert sum(p for _, p in dist) == pytest.approx(1.0) and dist[0] == pytest.approx((0.71, 1 / 27))
    # four seeds: all-min has probability 1/256 < 2.5 %, so the interval lies strictly inside the range
    low, high = book.exact_percentile_ci([0.1, 0.2, 0.3, 0.9])
    assert 0.1 < low and high < 0.9
    assert book.bootstrap_ci([0.4, 0.4, 0.4]) == (0.4, 0.4)
    # five seeds (rainbow_ddpg's): all-min has probability 1/3125, the exact interval lies inside the range and is
    # what 10,000 random resamples give to two decimals
    five = [0.59, 0.71, 0.87, 0.84, 0.67]
    dist = book.exact_bootstrap(five)
    assert dist[0] == pytest.approx((0.59, 1 / 3125)) and sum(p for _, p in dist) == pytest.approx(1.0)
    low, high = book.exact_percentile_ci(five)
    assert 0.59 < low < high < 0.87
    assert book.bootstrap_ci(five) == pytest.approx((low, high), abs=0.01)
    import matplotlib.pyplot as plt

    fig = book.plot_exact_bootstraps({"three": [0.71, 0.82, 0.72], "five": five})
    assert len(fig.axes) == 2 and "3,125" in fig.axes[1].get_title()
    plt.close(fig)
    with pytest.raises(ValueError, match="at most 7"):
        book.exact_bootstrap(np.zeros(8))
    with pytest.raises(ValueError, match="confidence=1.5 is not allowed"):
        book.bootstrap_ci([0.1, 0.2], confidence=1.5)


def test_scipy_and_the_library_agree_where_the_chapter_says():
    rows = book.library_agreement(seed=0)
    for r in rows:
        assert r["results.bootstrap_ci"] == pytest.approx(r["scipy percentile"], abs=1e-12)
        n = int(r["sample"].split(", ")[-1].split()[0])
        if n % 4 == 0:
            assert r["results.iqm"] == pytest.approx(r["scipy trim_mean(0.25)"])
    three, five = rows[0], rows[1]
    assert three["sample"] == "ours, 3 final tests" and five["sample"] == "rainbow_ddpg, 5 final tests"
    assert three["scipy trim_mean(0.25)"] == pytest.approx(0.75)  # n = 3: scipy trims nothing
    assert three["results.iqm"] == pytest.approx((0.71 + 4 * 0.72 + 0.82) / 6)
    assert five["scipy trim_mean(0.25)"] == pytest.approx((0.67 + 0.71 + 0.84) / 3)  # n = 5: one off each end
    assert five["results.iqm"] != pytest.approx(five["scipy trim_mean(0.25)"], abs=1e-3)


def test_probability_of_improvement_is_mann_whitney_over_nm():
    from scipy import stats

    x, y = [0.71, 0.82, 0.72], [0.59, 0.71, 0.87]
    assert book.probability_of_improvement(x, y) == pytest.approx(5.5 / 9)
    assert book.probability_of_improvement(x, y) == pytest.approx(stats.mannwhitneyu(x, y).statistic / 9)
    batch = book.probability_of_improvement(np.array([x, y]), np.array([y, x]))
    assert batch == pytest.approx([5.5 / 9, 3.5 / 9])


def test_the_comparison_of_the_fidelity_rerun_is_a_tie():
    fidelity = book.read_summary()
    cmp = book.compare_methods(fidelity.runs["ours"].final_test, fidelity.runs["rainbow_ddpg"].final_test)
    low, high = cmp["difference_ci"]
    assert low < 0 < high and cmp["welch_p"] > 0.5 and cmp["p_improvement_ci"][0] < 0.5 < cmp["p_improvement_ci"][1]
    assert "paired_differences" not in cmp  # 3 seeds against 5: nothing is paired by position
    seeds, x, y = book.paired_scores(fidelity)
    assert seeds == (0, 1, 2) and x == pytest.approx([0.71, 0.82, 0.72]) and y == pytest.approx([0.59, 0.71, 0.87])
    paired = book.compare_methods(x, y)
    assert paired["paired_differences"] == pytest.approx([0.12, 0.11, -0.15])
    assert paired["paired_ci"][0] < 0 < paired["paired_ci"][1]
    # the two extra seeds of rainbow_ddpg narrow the interval of the difference, which still straddles zero
    assert high - low < paired["difference_ci"][1] - paired["difference_ci"][0]


def test_paired_scores_match_seeds_not_positions():
    runs = {m: book.MethodRuns(m, seeds, tuple(f"f{s}" for s in seeds), np.array(scores), np.array(scores), 100)
            for m, seeds, scores in (("a", (0, 2, 5), [0.1, 0.2, 0.5]), ("b", (5, 0, 1, 2), [0.9, 0.6, 0.7, 0.8]))}
    rs = book.ResultSet(path="x", task="t", obs="state", runs=runs)
    seeds, x, y = book.paired_scores(rs, "a", "b")
    assert seeds == (0, 2, 5) and x.tolist() == [0.1, 0.2, 0.5] and y.tolist() == [0.6, 0.8, 0.9]
    runs["c"] = book.MethodRuns("c", (7,), ("f7",), np.array([0.3]), np.array([0.3]), 100)
    with pytest.raises(ValueError, match="share no seed to pair"):
        book.paired_scores(rs, "a", "c")


def test_binomial_errors_and_intervals():
    assert book.binomial_se(0.75, 100) == pytest.approx(np.sqrt(0.75 * 0.25 / 100))
    assert book.binomial_se(0.5, np.array([25, 100])) == pytest.approx([0.1, 0.05])
    low, high = book.success_ci(71, 100)
    assert low < 0.71 < high and 0.6 < low and high < 0.8
    with pytest.raises(ValueError, match="successes=101 is not allowed"):
        book.success_ci(101, 100)
    assert book.same_policy_test((31, 50), (71, 100)) > 0.05
    assert book.same_policy_test((5, 50), (90, 100)) < 1e-6


def test_seed_spread_removes_the_binomial_part():
    x = np.array([0.2, 0.8])
    var = x.var(ddof=1) - np.mean(x * (1 - x)) / 100
    assert book.seed_spread([x], episodes=100) == pytest.approx(np.sqrt(var))
    assert book.seed_spread([[0.5, 0.51]], episodes=10) == 0.0  # the episodes explain all of it
    # pooled over methods with weights n - 1: five seeds count twice as much as three
    a, b = np.array([0.71, 0.82, 0.72]), np.array([0.59, 0.71, 0.87, 0.84, 0.67])
    part = lambda v: v.var(ddof=1) - np.mean(v * (1 - v)) / 100  # noqa: E731
    assert book.seed_spread([a, b], episodes=100) == pytest.approx(np.sqrt((2 * part(a) + 4 * part(b)) / 6))
    assert book.seed_spread([a, a + 0.01], episodes=100) == pytest.approx(
        np.sqrt((part(a) + part(a + 0.01)) / 2))  # equal counts: the plain average
    with pytest.raises(ValueError, match="at least two seeds"):
        book.seed_spread([[0.5]], episodes=100)


def test_evaluation_swing_and_mean_se():
    curves = {("m", 0): {"env_steps": np.arange(1, 7), "success_rate": np.array([0, 0, 0.5, 0.7, 0.5, 0.7]),
                         "eval_episodes": np.full(6, 20.0), "wall_s": np.arange(6.0)}}
    (row,) = book.evaluation_swing(curves, last=4)
    assert row["mean"] == pytest.approx(0.6) and row["range"] == pytest.approx(0.2)
    assert row["binomial_se"] == pytest.approx(np.sqrt(0.24 / 20)) and row["steps"] == (3, 6)
    assert book.mean_se(0.0, 0.5, 100, 1) == pytest.approx(0.05)
    assert book.mean_se(0.1, 0.5, 1e9, 4) == pytest.approx(0.05)


# --------------------------------------------------------------------------------------------------- simulations
def test_simulated_scores_and_their_true_mean():
    x = book.simulate_scores(0.7, 0.1, n_seeds=5, episodes=100, trials=2000, rng=np.random.default_rng(0))
    assert x.shape == (2000, 5) and x.min() >= 0 and x.max() <= 1
    assert x.mean() == pytest.approx(book.true_mean(0.7, 0.1), abs=0.005)
    assert book.true_mean(0.95, 0.2) < 0.95  # clipping at 1 pulls the mean down
    assert book.true_mean(1.2, 0.0) == 1.0


def test_claims_grow_with_seeds_and_gap_and_false_claims_stay_rare_with_many_seeds():
    big = book.claim_rates(n_seeds=20, gap=0.2, spread=0.1, episodes=100, trials=200, n_resamples=300, seed=1)
    small = book.claim_rates(n_seeds=3, gap=0.2, spread=0.1, episodes=100, trials=200, n_resamples=300, seed=1)
    none = book.claim_rates(n_seeds=20, gap=0.0, spread=0.1, episodes=100, trials=200, n_resamples=300, seed=1)
    assert big["difference"] > 0.95 and big["difference"] > small["difference"]
    assert none["difference"] < 0.15 and none["cis_apart"] < 0.05
    assert big["cis_apart"] <= big["difference"]
    again = book.claim_rates(n_seeds=3, gap=0.2, spread=0.1, episodes=100, trials=200, n_resamples=300, seed=1)
    assert again["difference"] == small["difference"]  # seeded
    with pytest.raises(ValueError, match="n_seeds=1 is not allowed"):
        book.claim_rates(n_seeds=1)
    with pytest.raises(ValueError, match="gap=2.0 is not allowed"):
        book.claim_rates(gap=2.0)


def test_seeds_needed_and_coverage():
    assert book.seeds_needed(gap=0.3, base=0.5, spread=0.05, episodes=100, trials=100, n_resamples=200) == 3
    assert book.seeds_needed(gap=0.01, base=0.5, spread=0.2, episodes=10, candidates=(3, 5), trials=100,
                             n_resamples=200) is None
    with pytest.raises(ValueError, match="rule='x' is not allowed"):
        book.seeds_needed(0.1, 0.5, 0.1, 100, rule="x")
    cov = book.ci_coverage(ns=(3, 20), mean=0.7, spread=0.1, episodes=100, trials=400, n_resamples=300, seed=0)
    boot, t, pooled = (cov["coverage"][k] for k in cov["coverage"])
    assert 0.6 < boot[0] < 0.88  # three seeds: the range, about 75 %
    assert boot[1] > boot[0] and min(t) > 0.9 and max(pooled) < 0.8


def test_pooled_episode_ci_is_narrower_than_the_seed_ci_when_seeds_disagree():
    x = [0.59, 0.71, 0.87]
    pooled, seeds = book.pooled_episode_ci(x, episodes=100), book.bootstrap_ci(x)
    assert pooled[1] - pooled[0] < 0.5 * (seeds[1] - seeds[0])


# --------------------------------------------------------------------------------------------------- exercises
def test_exercise_references():
    assert book.iqm_trimmed([0.71, 0.82, 0.72]) == pytest.approx(0.75)
    assert book.iqm_trimmed([5, 1, 4, 2, 3]) == pytest.approx(3.0)
    assert book.iqm_trimmed([0.0, 1.0, 0.2, 0.4]) == pytest.approx(0.3)
    curves_by_seed = [[0.1, 0.9, 0.3], [0.2, 0.4, 0.6]]
    assert book.reported_success_row(curves_by_seed)[0] == pytest.approx(0.75)  # the silent bug: the best point
    assert book.final_success_row(curves_by_seed)[0] == pytest.approx(0.45)
    fidelity, curves = book.read_summary(), book.read_curves()
    by_seed = [curves[("ours", s)]["success_rate"] for s in fidelity.runs["ours"].seeds]
    assert book.final_success_row(by_seed)[0] == pytest.approx(fidelity.runs["ours"].last_eval.mean())


def test_a_right_and_a_wrong_iqm_against_the_checker(capsys):
    from scipy import stats

    cases = [([0.9, 0.1, 0.5, 0.3],), ([5.0, 1.0, 4.0, 2.0, 3.0],)]
    right = lambda v: stats.trim_mean(v, 0.25)  # noqa: E731
    assert book.check_function(right, book.iqm_trimmed, cases, "my_iqm", show_case=False) is True
    assert book.check_function(np.mean, book.iqm_trimmed, cases, "my_iqm", show_case=False, hint="Sort.") is False
    out = capsys.readouterr().out
    assert "hidden case" in out and "0.5" not in out.split("Not yet.")[1]  # a wrong answer is not told the value


# ------------------------------------------------------------------------------------------------------- widget
def test_the_widget_runs_nothing_until_pressed_and_reports_bad_values(capsys):
    w = book.claim_widget()
    assert w.last is None and w.manual_button.description == "Simulate"
    w.f(n_seeds=3, gap=0.1, spread=0.1, episodes=0, trials=10, seed=0)
    w.f(n_seeds=3, gap=0.1, spread=0.1, episodes=100, trials=-1, seed=0)
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines == ["Not run: test episodes per seed = 0 is not allowed; use an integer >= 1.",
                     "Not run: simulated experiments = -1 is not allowed; use an integer >= 1."]
    assert w.last is None
    w.f(n_seeds=3, gap=0.1, spread=0.1, episodes=100, trials=20, seed=0)
    assert w.last is not None and w.last["trials"] == 20


def test_each_press_adds_bars_a_second_keeps_the_first_and_clear_forgets(capsys):
    import matplotlib.pyplot as plt

    w = book.claim_widget()
    assert w.clear_button.description == "Clear bars" and any(w.clear_button in getattr(c, "children", ())
                                                               for c in w.children)
    w.f(n_seeds=3, gap=0.1, spread=0.1, episodes=100, trials=20, seed=0)
    first = w.last
    w.f(n_seeds=10, gap=0.1, spread=0.1, episodes=100, trials=20, seed=0)
    w.f(n_seeds=10, gap=0.1, spread=0.1, episodes=0, trials=20, seed=0)  # rejected: not added
    assert [label for _, label, _ in w.history.labelled()] == ["run 1: n_seeds=3", "run 2: n_seeds=10"]
    assert w.history.runs[0][2] is first and w.history.runs[1][2]["n_seeds"] == 10
    lines = capsys.readouterr().out.strip().splitlines()
    assert [line[:6] for line in lines if line.startswith("run ")] == ["run 1:", "run 2:"]
    assert lines[-1] == "Not run: test episodes per seed = 0 is not allowed; use an integer >= 1."
    fig = book.plot_claim_history(w.history.labelled())  # one pair of bars per run, labelled on the y axis
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_yticklabels()] == ["run 2: n_seeds=10", "run 1: n_seeds=3"]
    assert len(ax.patches) == 4 and [round(p.get_width(), 6) for p in ax.patches[:2]] == \
        [round(100 * first["cis_apart"], 6), round(100 * first["difference"], 6)]
    plt.close("all")
    w.clear_button.click()
    assert len(w.history) == 0
    assert "Cleared 2 earlier runs" in capsys.readouterr().out
    with pytest.raises(ValueError, match=r"runs=\[\] is not allowed"):
        book.plot_claim_history([])


def test_comparing_identical_scores_reads_the_bootstrap_without_scipys_precision_warning():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # a page would print it under the table
        cmp = book.compare_methods([0.02, 0.02], [0.03, 0.01])
    assert cmp["difference"] == pytest.approx(0.0) and cmp["difference_ci"][0] <= 0 <= cmp["difference_ci"][1]
    assert "paired_t_p" in cmp and "welch_p" in cmp


def test_holm_adjusted_p_values_by_hand_and_the_chapters_reading_of_many_tests():
    # sorted 0.005, 0.01, 0.03, 0.04 times 4, 3, 2, 1 = 0.02, 0.03, 0.06, 0.04; the running maximum keeps the order
    np.testing.assert_allclose(book.holm_adjusted([0.01, 0.04, 0.03, 0.005]), [0.03, 0.06, 0.06, 0.02])
    np.testing.assert_allclose(book.holm_adjusted([0.3]), [0.3])
    assert book.holm_adjusted([0.5, 0.6])[0] == 1.0  # capped at 1
    with pytest.raises(ValueError, match="is not allowed; give one or more p-values in"):
        book.holm_adjusted([1.2])
    tests = book.many_tests([book.same_policy_test(r["recheck"], r["final_test"]) for r in book.policy_rechecks()])
    # the prose after the cell: "a p below 0.05 somewhere in the list is about what chance alone is expected to
    # produce" and "after it no line's difference is surprising"
    assert tests["below"] <= max(1, round(2 * tests["expected_by_chance"]))
    assert tests["below_adjusted"] == 0 and tests["m"] >= 10


def test_the_policy_rechecks_are_policies_json_and_their_runs_final_tests():
    """Chapter 10 prints these rows without nbval comparing them (a re-evaluation rewrites policies.json)."""
    with open(os.path.join(book.RESULTS_DIR, "policies.json")) as f:
        shipped = {p["file"]: p for p in json.load(f)["policies"]}
    rows = book.policy_rechecks()
    assert rows and {r["file"] for r in rows} <= set(shipped)
    for r in rows:
        p = shipped[r["file"]]
        assert r["recheck"] == (round(p["success_rate"] * p["episodes"]), p["episodes"])
        k, n = r["final_test"]
        assert n == 100 and 0 <= k <= n and r["matched_by"] in ("checkpoint sha256", "run folder")
