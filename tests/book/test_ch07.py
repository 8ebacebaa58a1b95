"""Chapter 07's helpers: the grasp-width formula against the env's own grasp code, the live demonstrator trials,
the learned rows read from data/results (labelled by run, none typed), the exercise's bug and the widget's
one-line rejections."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from ddpgfd_core import book
from ddpgfd_core.envs import demonstrators
from ddpgfd_core.envs.tasks.elongated import box_points, capsule_points


def test_open_fingers_is_the_demonstrators():
    assert book.OPEN_FINGERS == demonstrators.OPEN_GAP


@pytest.mark.parametrize("shape", ["box", "capsule"])
def test_grasp_width_is_the_projection_of_the_objects_points(shape):
    """The formula against projecting the env's own object points onto the closing direction."""
    long_side, short_side = 0.15, 0.07
    if shape == "box":
        pts = box_points(np.array([long_side, short_side, 0.04]) / 2)[:, :2]
    else:  # capsule_points lies along z: turn it onto x
        pts = capsule_points(short_side / 2, long_side - short_side)[:, [2, 0]]
    for a in np.linspace(-3.0, 3.0, 13):
        along = pts @ np.array([np.cos(a), np.sin(a)])
        tol = 1e-9 if shape == "box" else 0.004  # the capsule's points are 26 directions on a sphere
        assert abs(book.grasp_width(long_side, short_side, a, shape) - np.ptp(along)) < tol


def test_grasp_width_limits_and_errors():
    assert book.grasp_width(0.15, 0.07, 0.0) == pytest.approx(0.15)
    assert book.grasp_width(0.15, 0.07, np.pi / 2) == pytest.approx(0.07)
    assert book.grasp_width(0.15, 0.07, 0.0, "capsule") == pytest.approx(0.15)
    assert book.grasp_width(0.15, 0.07, np.pi) == pytest.approx(0.15)  # period pi
    with pytest.raises(ValueError, match="short_side"):
        book.grasp_width(0.05, 0.07, 0.0)
    with pytest.raises(ValueError, match="long_side"):
        book.grasp_width(-0.1, 0.07, 0.0)
    with pytest.raises(ValueError, match="shape"):
        book.grasp_width(0.15, 0.07, 0.0, "sphere")


def test_fits_fraction_is_the_share_of_yaws_below_the_fingers():
    assert book.fits_fraction(0.07, 0.05) == 1.0  # its diagonal (8.6 cm) fits
    assert book.fits_fraction(0.09, 0.05) < 1.0  # its diagonal (10.3 cm) does not
    assert 0.05 < book.fits_fraction(0.15, 0.07) < 0.25
    assert book.fits_fraction(0.15, 0.07, "capsule") > book.fits_fraction(0.15, 0.07, "box")


def test_the_buggy_width_differs_where_the_exercise_says():
    assert book.buggy_grasp_width(0.15, 0.07, 0.0) == pytest.approx(0.15)  # agrees at 0, the silent part
    assert book.buggy_grasp_width(0.15, 0.07, np.pi / 2) > 0.14  # 1.57 degrees, not a right angle
    cases = book.grasp_exercise_cases()
    assert book.check_function(lambda *a: book.buggy_grasp_width(*a), book.grasp_width, cases, show_case=False) is False
    assert book.check_function(lambda *a: book.grasp_width(*a), book.grasp_width, cases, show_case=False) is True


def test_hidden_cases_include_yaws_beyond_a_half_turn_and_both_shapes():
    cases = book.grasp_exercise_cases(seed=0)
    assert {c[3] for c in cases} == {"box", "capsule"}
    assert any(abs(c[2]) > np.pi for c in cases)
    assert all(c[1] <= c[0] for c in cases)


def test_live_trials_agree_with_the_formula_and_pair_up():
    four = book.grasp_trials("elongated", 4, episodes=3, seed=31337)
    five = book.grasp_trials("elongated", 5, episodes=3, seed=31337)
    assert [t.seed for t in four] == [t.seed for t in five]
    for a, b in zip(four, five):
        assert a.shape == b.shape and a.long_side == pytest.approx(b.long_side)
        assert 0.13 - 0.01 < a.long_side < 0.17 + 0.01 and a.short_side < 0.085
        assert b.width <= book.OPEN_FINGERS  # 5-D closes across the short side
    err = book.formula_against_env(four)
    assert err["boxes"] == 0 or err["max_error_mm"] < 5.0
    s = book.trial_summary(four)
    assert s["episodes"] == 3 and s["successes_when_wider"] + s["successes_when_fits"] == s["successes"]
    with pytest.raises(ValueError, match="action_dims"):
        book.grasp_trials("elongated", 6, episodes=1)


def test_learned_rows_are_read_and_labelled(tmp_path):
    results, fidelity = tmp_path / "results", tmp_path / "fidelity"
    (results / "irregular_d100_her4").mkdir(parents=True)
    fidelity.mkdir()
    entry = {"task": "elongated", "method": "ours", "action_dims": 5, "seeds": [0, 1], "env_steps": [10, 10],
             "final_test": [0.5, 0.7], "test_mean": 0.6}
    (results / "summary.json").write_text(json.dumps({"entries": [{**entry, "task": "stack"}], "commit": "x"}))
    variant = {**entry, "method": "ours+demos_100+her4", "final_test": [0.9, 0.95]}
    four = {**entry, "action_dims": 4, "final_test": [0.1, 0.2]}
    (fidelity / "summary.json").write_text(json.dumps({"entries": [entry, variant, four], "commit": "y", "created": "z"}))
    rows = book.learned_grasping_rows(str(results), str(fidelity))
    assert [r["label"] for r in rows] == ["with the fidelity fixes", "with the fidelity fixes + demos_100 + her4",
                                          "with the fidelity fixes"]
    assert rows[0]["paper"] is None  # the elongated set is the book's own: no paper number beside it
    gap = book.action_space_gap(rows, "elongated")  # the plain preset's seeds only, never the variant's
    assert gap["final_test"] == {4: [0.1, 0.2], 5: [0.5, 0.7]}


def test_action_space_gap_waits_for_two_seeds_each_and_tells_apart_from_overlapping():
    def row(dims, finals, task="elongated", label="with the fidelity fixes"):
        return {"task": task, "label": label, "actions": dims, "final_test": finals}

    assert book.action_space_gap([row(4, [0.3, 0.4]), row(5, [0.9])], "elongated") is None
    assert book.action_space_gap([row(4, [0.3, 0.4]), row(5, [0.9, 0.8], label="other")], "elongated") is None
    gap = book.action_space_gap([row(4, [0.30, 0.35, 0.40]), row(5, [0.85, 0.90, 0.95]), row(5, [0.0, 0.0], "irregular")],
                                "elongated")
    assert gap["apart"] and gap["compare"]["difference"] == pytest.approx(0.55)
    assert gap["ci"][4][1] < gap["ci"][5][0] and gap["final_test"][5] == [0.85, 0.90, 0.95]
    close = book.action_space_gap([row(4, [0.5, 0.9]), row(5, [0.6, 0.95])], "elongated")
    assert not close["apart"] and close["compare"]["difference"] == pytest.approx(0.075)


def test_shipped_rows_are_the_files():
    rows = book.learned_grasping_rows()
    assert rows and all("before the fidelity fixes" in r["label"] for r in rows if "fidelity" not in r["source"])
    shipped = {(r["task"], r["action_dims"], tuple(r["env_kwargs"].items())): r for r in book.shipped_demonstrators()}
    assert shipped["elongated", 4, ()]["episodes"] == 200
    assert book.demo_scenario_rows(task="irregular")


@pytest.mark.parametrize("task", ["elongated", "irregular"])
def test_grasp_yaw_rows_are_the_benchmarks_counts_per_run_and_player(task):
    record = json.loads(open(f"data/results/grasp_yaw_{task}.json").read())
    rows = book.grasp_yaw_rows(task=task)
    assert {r["task"] for r in record["runs"]} == {task}
    assert [(r["run"], r["who"]) for r in rows] == [(r["run"], r["who"]) for r in record["runs"]]
    for row, raw in zip(rows, record["runs"]):
        assert row["lifted"] == raw["aligned"]["lifted"] + raw["not_aligned"]["lifted"]
        assert row["aligned"]["episodes"] + row["not_aligned"]["episodes"] == row["grasped_near"] <= row["episodes"]
        assert row["median_yaw_error_deg"] == pytest.approx(np.degrees(raw["median_yaw_error_rad"]))
        assert row["commit"] == raw.get("commit", record["commit"]) and row["file_commit"] == record["commit"]
        assert row["lifted"] <= row["lifted_all"] == raw["lifted_and_lost"]["episodes"] + raw["lifted_and_won"]["episodes"]
        assert row["lifted_and_won"]["episodes"] <= round(row["success_rate"] * row["episodes"])
        assert row["wide"]["episodes"] + row["fits"]["episodes"] == row["episodes"]
        assert row["wide"]["successes"] + row["fits"]["successes"] == round(row["success_rate"] * row["episodes"])
        assert row["run"] in row["for_runs"] if row["who"] == "policy" else all(
            run.endswith(f"_{row['actions']}d_s{row['seed']}") for run in row["for_runs"])
    scripted = [(r["actions"], r["seed"]) for r in rows if r["who"] == "scripted"]
    assert len(scripted) == len(set(scripted))  # one scripted row per action space and seed
    scripted_5d = [r for r in rows if r["who"] == "scripted" and r["actions"] == 5]
    assert scripted_5d and all(r["median_yaw_error_deg"] < r["aligned_deg"] for r in scripted_5d)


def test_commits_of_counts_rows_per_commit_in_order():
    rows = [{"commit": "b" * 40}, {"commit": "a" * 40}, {"commit": "b" * 40}]
    assert book.commits_of(rows) == f"{'b' * 12} (2 rows), {'a' * 12} (1 row)"


def test_contrast_seed_finds_a_paired_failure():
    def trial(dims, success, width):
        return book.GraspTrial("elongated", dims, 7, "box", 0.15, 0.07, 0.0, 0.0, width, success, np.zeros((1, dims)), ())
    assert book.contrast_seed([trial(4, False, 0.15)], [trial(5, True, 0.07)]) == 0
    assert book.contrast_seed([trial(4, False, 0.09)], [trial(5, True, 0.07)]) is None


def test_widget_function_and_rejections(capsys):
    fit = book.grasp_fit(15.0, 7.0, 90.0)
    assert fit["fits"] and fit["width"] == pytest.approx(0.07)
    w = book.grasp_fit_widget()
    assert w.last is None and w.manual_button.description == "Measure" and w.clear_button.description == "Clear points"
    w.f(long_side_cm=-1.0, short_side_cm=7.0, yaw_deg=0.0, shape="box")
    w.f(long_side_cm=5.0, short_side_cm=7.0, yaw_deg=0.0, shape="box")
    assert capsys.readouterr().out.strip().splitlines() == [
        "Not run: long side (cm) = -1.0 is not allowed; use a positive length in cm.",
        "Not run: short side (cm) = 7.0 is not allowed; use at most the long side, 5.0.",
    ]
    assert w.last is None and len(w.history) == 0


def test_each_press_adds_a_point_and_clear_forgets_them(capsys):
    w = book.grasp_fit_widget()
    w.f(long_side_cm=15.0, short_side_cm=7.0, yaw_deg=30.0, shape="box")
    w.f(long_side_cm=15.0, short_side_cm=7.0, yaw_deg=90.0, shape="capsule")
    out = capsys.readouterr().out
    assert "run 1: width across the fingers 16.5 cm (wider than" in out and "run 2: width across the fingers 7.0 cm (fits" in out
    assert len(w.history) == 2
    w.clear_button.click()
    assert len(w.history) == 0


def test_paired_action_spaces_pairs_twins_on_their_shared_episodes(tmp_path):
    def run(name, dims, wins, seeds=None):
        seeds = seeds or list(range(len(wins)))
        return {"run": name, "who": "policy", "seed": 0, "action_dims": dims, "success_rate": sum(wins) / len(wins),
                "per_episode": [{"seed": s, "success": w} for s, w in zip(seeds, wins)]}

    five = [True] * 8 + [False] * 2
    four = [True, False] * 5
    record = {"runs": [run("e_m_state_4d_s0", 4, four), run("e_m_state_5d_s0", 5, five),
                       run("e_lonely_state_5d_s0", 5, five), {"run": "e_4d_s0 episodes", "who": "scripted"}]}
    path = tmp_path / "yaw.json"
    path.write_text(json.dumps(record))
    (row,) = book.paired_action_spaces(str(path))
    assert row["run"] == "e_m_state_{4,5}d_s0"
    assert (row["both"], row["only 5-D"], row["only 4-D"], row["neither"]) == (4, 4, 1, 1)
    assert row["mcnemar_p"] == pytest.approx(0.375)  # 5 discordant pairs, 4 to 1: 2 * (1 + 5) / 2 ** 5
    record["runs"][0] = run("e_m_state_4d_s0", 4, four, seeds=list(range(1, 11)))
    path.write_text(json.dumps(record))
    with pytest.raises(ValueError, match="different episodes"):
        book.paired_action_spaces(str(path))
    with pytest.raises(ValueError, match="task='stack' is not allowed"):
        book.paired_action_spaces(task="stack")


def test_the_learned_rows_are_the_shipped_summaries_entries():
    """Chapter 07 prints these rows without nbval comparing them (a new run rewrites the summary): each row is
    checked here against the summary it was read from."""
    rows = book.learned_grasping_rows()
    for name in ("summary.json", "irregular_d100_her4/summary.json", "fidelity/summary.json"):
        with open(os.path.join(book.RESULTS_DIR, name)) as f:
            entries = [e for e in json.load(f)["entries"] if e["task"] in ("irregular", "elongated")]
        mine = [r for r in rows if r["source"] == name]
        assert len(mine) == len(entries) > 0, name
        for r, e in zip(mine, entries):
            assert (r["task"], r["method"], r["actions"], r["seeds"], r["final_test"]) == (
                e["task"], e["method"], e["action_dims"], e["seeds"], e["final_test"])
