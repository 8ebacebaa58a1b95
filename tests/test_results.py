"""Aggregation of run folders: statistics, summary.json, learning curves and the paper's tables, on hand-made runs."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from ddpgfd_core.analysis.results import (aggregate, find_runs, group_runs, learning_curve,
                                 read_metrics, summarize, table1, table2)


def write_run(root: Path, task: str, method: str, obs: str, dims: int, seed: int, steps: int,
              evals: list[tuple[int, float]], cut_last_line: bool = False) -> Path:
    """A run folder as ``train`` leaves it: config.json (the fields aggregation reads) and metrics.jsonl with a
    pretrain line and one eval line per (env_steps, success_rate)."""
    folder = root / f"{task}_{method}_{obs}_{dims}d_s{seed}"
    folder.mkdir(parents=True)
    config = {"method": method, "env": {"task": task, "obs": obs, "action_dims": dims},
              "agent": {}, "replay": {}, "train": {"seed": seed, "steps": steps}}
    (folder / "config.json").write_text(json.dumps(config))
    lines = [{"kind": "pretrain", "env_steps": 0, "success_rate": 0.5}]
    lines += [{"kind": "eval", "env_steps": s, "wall_s": 1.0 * s, "success_rate": r, "return_mean": r}
              for s, r in evals]
    text = "".join(json.dumps(x) + "\n" for x in lines)
    if cut_last_line:
        text += '{"kind": "eval", "env_st'  # a kill in the middle of a write
    (folder / "metrics.jsonl").write_text(text)
    return folder


@pytest.fixture()
def runs_root(tmp_path: Path) -> Path:
    root = tmp_path / "runs"
    # pick_and_place / ours / state / 5-D: finals 0.6, 0.8, 1.0 (seed 1 is evaluated at other steps too)
    write_run(root, "pick_and_place", "ours", "state", 5, 0, 300, [(100, 0.2), (200, 0.4), (300, 0.6)])
    write_run(root, "pick_and_place", "ours", "state", 5, 1, 300, [(100, 0.0), (150, 0.5), (200, 0.6), (300, 0.8)],
              cut_last_line=True)
    write_run(root, "pick_and_place", "ours", "state", 5, 2, 300, [(100, 0.4), (200, 0.9), (300, 1.0)])
    # stack / her: seed 1 is unfinished (200 of 300 steps)
    write_run(root, "stack", "her", "state", 5, 0, 300, [(100, 0.0), (200, 0.0), (300, 0.1)])
    write_run(root, "stack", "her", "state", 5, 1, 300, [(100, 0.0), (200, 0.3)])
    # irregular / ours / 4-D only
    write_run(root, "irregular", "ours", "pixels", 4, 0, 200, [(100, 0.3), (200, 0.5)])
    # a run without any evaluation yet, and a folder that is not a run
    write_run(root, "stack", "ours", "state", 5, 0, 300, [])
    (root / "notes").mkdir()
    (root / "notes" / "config.json").write_text('{"something": "else"}')
    return root


def test_runs_summaries_and_curves(runs_root: Path) -> None:
    assert len(read_metrics(runs_root / "pick_and_place_ours_state_5d_s1" / "metrics.jsonl")) == 5  # cut line skipped
    runs = find_runs(runs_root)
    assert len(runs) == 7  # the "notes" folder is no run
    groups = group_runs(runs)
    assert ("stack", "ours", "state", 5) not in groups  # no evaluation yet
    entries = {(e["task"], e["method"]): e for e in summarize(runs)}
    pp = entries[("pick_and_place", "ours")]
    assert pp["seeds"] == [0, 1, 2] and pp["final_success"] == [0.6, 0.8, 1.0]
    assert pp["mean"] == pytest.approx(0.8) and pp["iqm"] == pytest.approx(0.8)
    assert 0.6 <= pp["ci_low"] < 0.8 < pp["ci_high"] <= 1.0
    assert pp["n_seeds"] == 3 and pp["n_finished"] == 3 and pp["env_steps"] == [300, 300, 300]
    her = entries[("stack", "her")]
    assert her["finished"] == [True, False] and her["n_finished"] == 1 and her["mean"] == pytest.approx(0.2)
    last2 = {(e["task"], e["method"]): e for e in summarize(runs, last_k=2)}
    assert last2[("pick_and_place", "ours")]["mean"] == pytest.approx((0.5 + 0.7 + 0.95) / 3)
    assert summarize(runs) == summarize(runs)  # bootstrap seeded
    curve = learning_curve(groups[("pick_and_place", "ours", "state", 5)])
    assert curve["env_steps"].tolist() == [100, 200, 300]  # 150 is not evaluated by every seed
    assert curve["mean"].tolist() == pytest.approx([0.2, (0.4 + 0.6 + 0.9) / 3, 0.8])
    assert all(lo <= m <= hi for lo, m, hi in zip(curve["low"], curve["mean"], curve["high"]))


def test_tables_hold_paper_numbers_and_not_run(runs_root: Path) -> None:
    entries = summarize(find_runs(runs_root))
    md1, rows1 = table1(entries)
    for number in ("95 %", "87 %", "50 %", "86 %", "72 %", "38 %"):
        assert number in md1
    by_cell = {(r["task"], r["method"]): r for r in rows1}
    assert by_cell[("pick_and_place", "ours")]["success_pct"] == pytest.approx(80.0)
    assert by_cell[("pick_and_place", "ours")]["paper_pct"] == 95.0
    assert by_cell[("pick_and_place", "rainbow_ddpg")]["status"] == "not run"
    assert by_cell[("stack", "her")]["status"] == "unfinished" and by_cell[("stack", "her")]["paper_pct"] == 0.0
    assert by_cell[("stack", "ddpg")]["paper_pct"] == ""
    # AAC in state mode is HER: with a her state run its state row points there; without one it is "not run"
    assert by_cell[("stack", "aac")]["status"] == "same agent as her" and by_cell[("stack", "aac")]["obs"] == "state"
    assert by_cell[("pick_and_place", "aac")]["status"] == "not run"
    assert len(rows1) == 10
    md_lines = {tuple(c.strip() for c in line.split("|")[1:3]): line for line in md1.splitlines()
                if line.startswith("| ") and not line.startswith("| task")}
    assert "| 80 % [" in md_lines[("pick_and_place", "ours")] and "| 95 % |" in md_lines[("pick_and_place", "ours")]
    assert "| not run | 87 % |" in md_lines[("pick_and_place", "rainbow_ddpg")]
    assert "| not run | - |" in md_lines[("stack", "ddpg")]
    assert "| 2 (1) |" in md_lines[("stack", "her")]
    assert "| same agent as her (see its row) | 38 % |" in md_lines[("stack", "aac")]
    md2, rows2 = table2(entries)
    assert [(r["task"], r["action_dims"], r["status"], r["paper_pct"]) for r in rows2] == [
        ("irregular", 4, "finished", 54.0), ("irregular", 5, "not run", 72.0),
        ("elongated", 4, "not run", ""), ("elongated", 5, "not run", "")]  # the controlled set: no paper number
    # one seed: a zero-width bootstrap interval would read as certainty, so the cell says there is none
    assert "| 50 % (1 seed: no CI) | 54 % |" in md2 and "| not run | 72 % |" in md2 and "[50, 50]" not in md2


def test_mean_ci_cell_gives_an_interval_only_over_several_seeds() -> None:
    from ddpgfd_core.analysis.tables import mean_ci_cell

    assert mean_ci_cell(95.2, 91.0, 97.4, 3) == "95 % [91, 97]"
    assert mean_ci_cell(95.2, 91.0, 97.4, 3, show_n=True) == "95 % [91, 97] (3)"
    assert mean_ci_cell(1.0, 1.0, 1.0, 1) == mean_ci_cell(1.0, 1.0, 1.0, 1, show_n=True) == "1 % (1 seed: no CI)"


def test_aggregate_writes_summary_curves_and_tables(runs_root: Path, tmp_path: Path) -> None:
    out = tmp_path / "results"
    record = aggregate(runs_root, out, command="test", commit="abc123")
    names = sorted(p.name for p in out.iterdir())
    assert names == ["curves.csv", "curves_irregular.png", "curves_pick_and_place.png", "curves_stack.png", "summary.json",
                     "table1.csv", "table1.md", "table2.csv", "table2.md", "time_to_95.csv", "time_to_95.md"]
    for png in out.glob("*.png"):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["command"] == "test" and summary["commit"] == "abc123"
    assert {"platform", "cpus", "python", "torch"} <= summary["machine"].keys() and summary["created"]
    assert summary["runs_without_evaluation"] == [str(runs_root / "stack_ours_state_5d_s0")]
    assert len(summary["entries"]) == 3
    for entry in summary["entries"]:
        assert {"task", "method", "obs", "action_dims", "seeds", "env_steps", "final_success", "mean", "ci_low",
                "ci_high", "iqm", "n_seeds", "finished", "n_finished"} <= entry.keys()
    assert summary["entries"] == json.loads(json.dumps(record["entries"]))
    with open(out / "table1.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert rows[0]["task"] == "pick_and_place" and rows[0]["paper_pct"] == "95.0" and rows[0]["success_pct"] == "80.0"
    assert "not run" in (out / "table2.md").read_text()
    again = aggregate(runs_root, tmp_path / "again", command="test", commit="abc123")
    assert again["entries"] == record["entries"]
    empty = aggregate(tmp_path / "nothing", tmp_path / "empty", commit="x")
    assert empty["entries"] == [] and (tmp_path / "empty" / "table1.md").read_text().count("| not run |") == 10


def test_aac_in_state_mode_is_the_her_agent() -> None:
    # what SAME_AGENT_IN_STATE_MODE claims: every field but the method name is equal
    from ddpgfd_core.presets import make_config
    from ddpgfd_core.analysis.tables import SAME_AGENT_IN_STATE_MODE

    for method, same in SAME_AGENT_IN_STATE_MODE.items():
        for task in ("pick_and_place", "stack"):
            a = make_config(method, task=task, obs="state").to_dict()
            b = make_config(same, task=task, obs="state").to_dict()
            a.pop("method"), b.pop("method")
            assert a == b


def test_a_run_stopped_by_its_wall_clock_budget_is_finished_and_says_so(tmp_path: Path) -> None:
    folder = write_run(tmp_path, "pick_and_place", "ours", "pixels", 5, 0, 400, [(100, 0.1), (150, 0.3)])
    with open(folder / "metrics.jsonl", "a") as f:
        f.write(json.dumps({"kind": "budget_stop", "env_steps": 150, "wall_s": 10800.5, "max_wall_s": 10800.0}) + "\n")
    (record,) = find_runs(tmp_path)
    assert record.finished and record.env_steps == 150 < record.target_steps
    md, rows = table1(summarize([record]))
    (row,) = [r for r in rows if r["obs"] == "pixels"]
    assert row["status"] == "finished" and row["env_steps"] == "150 (3 h budget)"
    assert "| 1 (1) | 150 (3 h budget) |" in md


def test_ablation_table_and_curves_csv(runs_root: Path, tmp_path: Path) -> None:
    """An ``ours+no_bc`` run gets its row beside ``ours`` in the ablation table; every evaluation is a CSV row."""
    from ddpgfd_core.analysis.ablations import ablation_table
    from ddpgfd_core.analysis.results import write_curves_csv

    folder = write_run(runs_root, "pick_and_place", "ours", "state", 5, 7, 300, [(300, 0.3)])
    config = json.loads((folder / "config.json").read_text())
    (folder / "config.json").write_text(json.dumps({**config, "ablations": ["no_bc"]}))
    runs = find_runs(runs_root)
    md, rows = ablation_table(summarize(runs))
    assert [(r["method"], r["success_pct"]) for r in rows] == [("ours", pytest.approx(80.0)),
                                                               ("ours+no_bc", pytest.approx(30.0))]
    assert "**Ablations.**" in md and "| ours+no_bc |" in md
    path = write_curves_csv(runs, tmp_path / "curves.csv")
    with open(path, newline="") as f:
        table = list(csv.DictReader(f))
    assert len(table) == sum(len(r.evals) for r in runs)
    assert {"demo_fraction", "is_ess", "det_err_target"} <= set(table[0])
    assert any(row["method"] == "ours+no_bc" and row["success_rate"] == "0.3" for row in table)


def _with_switches(folder: Path, *switches: str) -> Path:
    config = json.loads((folder / "config.json").read_text())
    (folder / "config.json").write_text(json.dumps({**config, "ablations": list(switches)}))
    return folder


def test_demo_counts_are_a_sensitivity_not_an_ablation(tmp_path: Path) -> None:
    """``+demos_N`` labels make the demo-count table and figure (20 / 50 / 100 per method); they never enter the
    ablation table, and ablations get their figure; one command (``aggregate``) writes all of it."""
    from ddpgfd_core.analysis.ablations import demo_count, demo_count_rows, is_ablation, is_candidate

    assert demo_count("ours") == 20 and demo_count("rainbow_ddpg+demos_100") == 100
    assert is_ablation("ours+no_bc") and not is_ablation("ours+demos_50") and not is_ablation("ours")
    assert not is_ablation("rainbow_ddpg+no_bc") and not is_ablation("ours+batch_256")
    assert is_candidate("ours+demos_100+her4") and not is_candidate("ours+demos_100")
    assert not is_candidate("ours+her4+no_bc") and is_candidate("rainbow_ddpg+big_buffer")
    assert not is_candidate("her+big_buffer")
    root = tmp_path / "runs"
    for seed, (a, b, c) in enumerate([(0.5, 0.7, 0.9), (0.6, 0.8, 1.0)]):
        write_run(root / "d20", "pick_and_place", "ours", "state", 5, seed, 300, [(300, a)])
        _with_switches(write_run(root / "d50", "pick_and_place", "ours", "state", 5, seed, 300, [(300, b)]),
                       "demos_50")
        _with_switches(write_run(root / "d100", "pick_and_place", "ours", "state", 5, seed, 300, [(300, c)]),
                       "demos_100")
        _with_switches(write_run(root / "d100", "pick_and_place", "rainbow_ddpg", "state", 5, seed, 300,
                                 [(300, a)]), "demos_100")
    _with_switches(write_run(root / "abl", "pick_and_place", "ours", "state", 5, 0, 300, [(150, 0.1)]), "no_per")
    _with_switches(write_run(root / "cand", "pick_and_place", "ours", "state", 5, 0, 300, [(300, 0.9)]),
                   "avg_policy")
    _with_switches(write_run(root / "cand", "stack", "ours", "state", 5, 0, 300, [(300, 0.8)]), "big_buffer")
    write_run(root / "cand", "stack", "ours", "state", 5, 1, 300, [(300, 0.4)])
    _with_switches(write_run(root / "cand", "stack", "rainbow_ddpg", "state", 5, 0, 300, [(300, 0.7)]),
                   "big_buffer")
    rows = demo_count_rows(summarize(find_runs(root)))
    assert [(r["method"], r["demos"], r["success_pct"]) for r in rows] == [
        ("ours", 20, pytest.approx(55.0)), ("ours", 50, pytest.approx(75.0)), ("ours", 100, pytest.approx(95.0)),
        ("rainbow_ddpg", 100, pytest.approx(55.0))]
    record = aggregate(root, tmp_path / "out", final_episodes=0, n_boot=200)
    names = {Path(p).name for p in record["files"]}
    assert {"demo_count.csv", "demo_count.md", "demo_count.png", "table_ablations.csv", "ablations.png"} <= names
    ablations = (tmp_path / "out" / "table_ablations.md").read_text()
    assert "| ours+no_per |" in ablations and "demos_" not in ablations and "avg_policy" not in ablations
    candidates = (tmp_path / "out" / "table_candidates.md").read_text()
    assert "| pick_and_place | ours+avg_policy |" in candidates and "| stack | ours+big_buffer |" in candidates
    assert "| stack | ours | state | 5-D | 40 % (1 seed: no CI) |" in candidates and "| stack | ours+avg_policy" not in candidates
    assert "| stack | rainbow_ddpg | - | 5-D | not run |" in candidates and "| stack | rainbow_ddpg+big_buffer |" in candidates
    assert "| ours | 100 | state |" in (tmp_path / "out" / "demo_count.md").read_text()
    with open(tmp_path / "out" / "demo_count.csv", newline="") as f:
        assert [r["label"] for r in csv.DictReader(f)] == ["ours", "ours+demos_50", "ours+demos_100",
                                                           "rainbow_ddpg+demos_100"]
    for png in ("demo_count.png", "ablations.png"):
        assert (tmp_path / "out" / png).stat().st_size > 10_000


def test_detection_curves_for_pixel_runs(tmp_path: Path) -> None:
    from ddpgfd_core.analysis.results import plot_detection_curves

    folder = write_run(tmp_path / "runs", "pick_and_place", "ours", "pixels", 5, 0, 200, [(100, 0.0), (200, 0.1)])
    rows = [json.loads(x) for x in (folder / "metrics.jsonl").read_text().splitlines()]
    for r in rows[1:]:
        r.update(det_err_object=0.05, det_err_gripper=0.02, det_err_target=0.08)
    (folder / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    write_run(tmp_path / "runs", "pick_and_place", "ours", "state", 5, 0, 200, [(200, 0.5)])  # no head: no figure
    paths = plot_detection_curves(find_runs(tmp_path / "runs"), tmp_path / "out")
    assert [p.name for p in paths] == ["detection_pick_and_place.png"] and paths[0].stat().st_size > 10_000


def test_time_to_95_counts_minutes_to_the_first_evaluation_at_95_and_says_never(tmp_path: Path) -> None:
    from ddpgfd_core.analysis.results import aggregate
    from ddpgfd_core.analysis.wallclock import time_to_success

    root = tmp_path / "runs"
    first = write_run(root, "pick_and_place", "ours", "state", 5, 0, 300, [(100, 0.5), (200, 0.95), (300, 0.9)])
    write_run(root, "pick_and_place", "rainbow_ddpg", "state", 5, 0, 300, [(100, 0.5), (300, 0.9)])
    write_run(root, "pick_and_place", "ours", "state", 5, 1, 300, [(100, 1.0)])  # unfinished: left out
    write_run(root, "pick_and_place", "ours", "pixels", 5, 0, 300, [(300, 1.0)])  # not state: left out
    (first / "provenance.json").write_text(json.dumps({"commit": "x", "machine": {"cpu_model": "Test CPU 9000"}}))
    record = aggregate(root, tmp_path / "out", commit="x", final_episodes=0)
    rows = list(csv.DictReader(open(tmp_path / "out" / "time_to_95.csv")))
    assert [(r["method"], r["seed"], r["env_steps_to"], r["minutes_to"], r["cpu"]) for r in rows] == [
        ("ours", "0", "200", str(round(200 / 60, 1)), "Test CPU 9000"), ("rainbow_ddpg", "0", "", "", "not recorded")]
    assert "| pick_and_place | rainbow_ddpg | 0 | never | never | 300 |" in (tmp_path / "out" / "time_to_95.md").read_text()
    assert str(tmp_path / "out" / "time_to_95.md") in record["files"]
    with pytest.raises(ValueError, match="threshold=0 is not allowed"):
        time_to_success([], threshold=0)


def test_the_shipped_fidelity_tables_regenerate_from_the_committed_archive(tmp_path: Path) -> None:
    """``data/results/fidelity/`` is aggregated from ``data/runs/fidelity/`` (archived runs, no checkpoints): a
    fresh clone holds the archive and regenerates the same entries, final tests included."""
    from ddpgfd_core.analysis.results import aggregate

    root = Path(__file__).resolve().parents[1]
    archive = root / "data" / "runs" / "fidelity"
    assert len(list(archive.glob("*/final_test.json"))) >= 8, "the archived runs are missing (ignored by git?)"
    shipped = json.loads((root / "data" / "results" / "fidelity" / "summary.json").read_text())
    record = aggregate(archive, tmp_path, commit="x", final_episodes=shipped["final_test_episodes"])
    again = json.loads(json.dumps(record["entries"], default=float).replace("NaN", "null"))
    assert [(e["task"], e["method"], e["seeds"], e["final_test"]) for e in again] == \
        [(e["task"], e["method"], e["seeds"], e["final_test"]) for e in shipped["entries"]]
    assert (tmp_path / "time_to_95.md").read_text() == \
        (root / "data" / "results" / "fidelity" / "time_to_95.md").read_text()


def test_every_shipped_policy_matches_its_manifest_and_loads_without_running_code():
    import glob

    from ddpgfd_core.run.evaluation import load_agent
    from ddpgfd_core.run.runs import file_sha256

    paths = sorted(glob.glob("data/checkpoints/*.pt"))
    assert len(paths) >= 2
    for path in paths:
        manifest = json.load(open(path + ".manifest.json"))
        assert manifest["sha256"] == file_sha256(path), path
        assert manifest["command"].startswith("python -m ddpgfd_core export") and manifest["commit"], path
        assert manifest["training_run"]["commit"] and isinstance(manifest["seed"], int), path
        agent, config = load_agent(path)  # torch.load(weights_only=True) inside
        assert (config.env.task, config.env.action_dims, config.train.seed) == (
            manifest["task"], manifest["action_dims"], manifest["seed"]), path


def test_table2_sets_each_variant_run_on_its_task_below_the_preset_with_both_action_spaces(tmp_path: Path) -> None:
    write_run(tmp_path / "plain", "elongated", "ours", "state", 5, 0, 300, [(300, 0.05)])
    write_run(tmp_path / "plain", "elongated", "ours", "state", 4, 0, 300, [(300, 0.10)])
    _with_switches(write_run(tmp_path / "d100", "elongated", "ours", "state", 5, 0, 300, [(300, 0.6)]), "demos_100")
    _with_switches(write_run(tmp_path / "abl", "pick_and_place", "ours", "state", 5, 0, 300, [(300, 0.7)]), "no_bc")
    _md, rows = table2(summarize(find_runs(tmp_path)))
    assert [(r["task"], r["method"], r["action_dims"], r["status"]) for r in rows] == [
        ("irregular", "ours", 4, "not run"), ("irregular", "ours", 5, "not run"),
        ("elongated", "ours", 4, "finished"), ("elongated", "ours", 5, "finished"),
        ("elongated", "ours+demos_100", 4, "not run"), ("elongated", "ours+demos_100", 5, "finished")]
    assert rows[-1]["success_pct"] == pytest.approx(60.0) and rows[-1]["paper_pct"] == ""


def test_variants_get_a_figure_of_their_own_where_a_task_has_plain_methods_too(tmp_path: Path) -> None:
    from ddpgfd_core.analysis.results import plot_curves

    root = tmp_path / "runs"
    write_run(root, "pick_and_place", "ours", "state", 5, 0, 200, [(100, 0.2), (200, 0.6)])
    for task, switch in (("pick_and_place", "no_bc"), ("pick_and_place", "no_per"), ("irregular", "demos_100")):
        folder = write_run(root, task, f"ours_{switch}", "state", 5, 0, 200, [(100, 0.1), (200, 0.3)])
        config = json.loads((folder / "config.json").read_text())
        (folder / "config.json").write_text(json.dumps({**config, "method": "ours", "ablations": [switch]}))
    assert {r.method for r in find_runs(root)} == {"ours", "ours+no_bc", "ours+no_per", "ours+demos_100"}
    written = plot_curves(find_runs(root), tmp_path / "out", n_boot=100)
    # irregular has only a variant: it keeps the task's one figure
    assert sorted(p.name for p in written) == ["curves_irregular.png", "curves_pick_and_place.png",
                                               "curves_pick_and_place_variants.png"]
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in written)
