"""The sweep: a PointReach grid that runs, skips, resumes and survives a failing run; the Ray backend; bad input."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
import torch

from ddpgfd_core.cli import main
from ddpgfd_core.presets import RunConfig
from ddpgfd_core.analysis.results import aggregate, eval_lines, read_metrics
from ddpgfd_core.run.grid import Grid, parse_seeds
from ddpgfd_core.run.sweep import _run_lock, run_one, run_status, run_sweep
from ddpgfd_core.run.train import Trainer, load_checkpoint, train

torch.set_num_threads(1)
SMALL = dict(actor_hidden=(16,), critic_hidden=(16,), batch_size=16, eval_every=50, eval_episodes=2,
             learning_starts=20)
"""Tiny PointReach runs: about 0.3 s of training per 100 env steps (plus about 2 s to start a worker)."""


def into(results_dir: Path, grid: Grid | None) -> object:
    """What ``cli sweep`` passes to ``run_sweep``: aggregate the sweep's folder into ``results_dir``."""
    return lambda out: aggregate(out, results_dir, final_episodes=(grid or Grid).final_episodes)


def toy_grid(out: Path, methods=("her", "ddpg"), seeds=(0,), steps: int = 100, **overrides) -> Grid:
    return Grid(tasks=["point_reach"], methods=list(methods), seeds=list(seeds), steps=steps, out=out,
                action_dims=[2], overrides={**SMALL, **overrides})


def spec_named(grid: Grid, name: str):
    return next(s for s in grid.runs() if s.name == name)


def evals_of(folder: Path | str) -> list[dict]:
    return eval_lines(read_metrics(Path(folder) / "metrics.jsonl"))


def test_sweep_runs_skips_resumes_and_survives_a_failing_run(tmp_path: Path, capsys) -> None:
    out = tmp_path / "runs"
    grid = toy_grid(out, seeds=(0, 1))
    names = [s.name for s in grid.runs()]
    assert names == ["point_reach_her_state_2d_s0", "point_reach_ddpg_state_2d_s0", "point_reach_her_state_2d_s1",
                     "point_reach_ddpg_state_2d_s1"]
    # ddpg s0 was cut off at 50 of 100 env steps (its checkpoint and metrics stop there)
    cut = spec_named(grid, "point_reach_ddpg_state_2d_s0")
    config = RunConfig.from_dict(cut.config_dict())
    Path(cut.folder).mkdir(parents=True)
    (Path(cut.folder) / "config.json").write_text(json.dumps(config.to_dict()))
    Trainer(config, cut.folder).run(stop_at=50)
    assert run_status(cut) == "interrupted" and [e["env_steps"] for e in evals_of(cut.folder)] == [50]
    # her s1 has an unreadable checkpoint: resuming it fails, the other runs go on
    broken = spec_named(grid, "point_reach_her_state_2d_s1")
    Path(broken.folder).mkdir(parents=True)
    (Path(broken.folder) / "config.json").write_text(json.dumps(broken.config_dict()))
    (Path(broken.folder) / "checkpoint.pt").write_bytes(b"not a checkpoint")

    report = run_sweep(grid, workers=2, aggregate=into(tmp_path / "results", grid), echo=None)
    actions = {r["name"]: r["action"] for r in report["runs"]}
    assert actions == {"point_reach_her_state_2d_s0": "started", "point_reach_ddpg_state_2d_s0": "resumed",
                       "point_reach_her_state_2d_s1": "failed", "point_reach_ddpg_state_2d_s1": "started"}
    assert report["failed"] == ["point_reach_her_state_2d_s1"]
    failure = next(r for r in report["runs"] if not r["ok"])
    assert failure["error"].startswith("CheckpointError:") and "not a readable checkpoint" in failure["error"]
    for name in ("point_reach_her_state_2d_s0", "point_reach_ddpg_state_2d_s0", "point_reach_ddpg_state_2d_s1"):
        assert [e["env_steps"] for e in evals_of(out / name)] == [50, 100]
        assert load_checkpoint(out / name)["loop"]["env_steps"] == 100
    # resumed, not restarted: the same evaluations as the run trained straight through
    train("point_reach", "ddpg", obs="state", steps=100, seed=0, out=tmp_path / "straight", action_dims=2,
          progress=False, **SMALL)
    keys = ("env_steps", "updates", "success_rate", "return_mean")
    assert [{k: e[k] for k in keys} for e in evals_of(cut.folder)] == \
        [{k: e[k] for k in keys} for e in evals_of(tmp_path / "straight")]
    # aggregated: both methods, with the unevaluated broken run left out
    summary = json.loads((tmp_path / "results" / "summary.json").read_text())
    seeds = {e["method"]: e["seeds"] for e in summary["entries"]}
    assert seeds == {"ddpg": [0, 1], "her": [0]}
    assert (tmp_path / "results" / "curves_point_reach.png").exists()
    log = [json.loads(x) for x in (out / "sweep_log.jsonl").read_text().splitlines()]
    assert len(log) == 4 and {x["action"] for x in log} == {"started", "resumed", "failed"}

    # a second call (the CLI) skips the finished runs without touching them, and fails again on the broken one
    mtimes = {n: (out / n / "checkpoint.pt").stat().st_mtime_ns for n in actions if n != broken.name}
    capsys.readouterr()
    code = main(["sweep", "--tasks", "point_reach", "--methods", "her", "ddpg", "--seeds", "0-1", "--steps", "100",
                 "--out", str(out), "--action-dims", "2", "--results", str(tmp_path / "results2")]
                + [f"--set={k}={json.dumps(v)}" for k, v in SMALL.items()])
    captured = capsys.readouterr()
    assert code == 1
    assert mtimes == {n: (out / n / "checkpoint.pt").stat().st_mtime_ns for n in mtimes}
    assert captured.out.count(": skipped, 100 env steps") == 3
    assert f"failed: {broken.name}: CheckpointError:" in captured.err
    final = json.loads(captured.out.strip().splitlines()[-1])
    assert final["counts"] == {"skipped": 3, "failed": 1} and final["failed"] == [broken.name]

    # the same folders with another step budget are refused before anything starts
    with pytest.raises(ValueError, match=r"holds a run configured otherwise than this sweep \(train.steps is 100, "
                                         r"the sweep's 200\)"):
        run_sweep(toy_grid(out, seeds=(0, 1), steps=200), echo=None)
    assert len((out / "sweep_log.jsonl").read_text().splitlines()) == 8
    # how often a run saves is not a setting that splits runs: the finished ones are still found finished
    saving = toy_grid(out, seeds=(0, 1), checkpoint_every=7, checkpoint_minutes=1.5)
    assert {run_status(s) for s in saving.runs() if s.name != broken.name} == {"finished"}


def test_an_ablation_variant_is_its_own_run_and_row(tmp_path: Path) -> None:
    grid = toy_grid(tmp_path / "runs", methods=("ours", "ours+no_bc"), steps=60, demo_episodes=2, pretrain_steps=5)
    names = sorted(s.name for s in grid.runs())
    assert names == ["point_reach_ours+no_bc_state_2d_s0", "point_reach_ours_state_2d_s0"]
    report = run_sweep(grid, workers=1, aggregate=into(tmp_path / "results", None), echo=None)
    assert report["failed"] == []
    stored = json.loads((tmp_path / "runs" / names[0] / "config.json").read_text())
    assert stored["ablations"] == ["no_bc"] and stored["agent"]["lambda_bc"] == 0.0
    summary = json.loads((tmp_path / "results" / "summary.json").read_text())
    assert sorted(e["method"] for e in summary["entries"]) == ["ours", "ours+no_bc"]


def test_a_wall_clock_budget_ends_a_run_and_counts_as_finished(tmp_path: Path) -> None:
    from ddpgfd_core.analysis.results import find_runs, summarize

    grid = Grid(tasks=["point_reach"], methods=["her"], seeds=[0], steps=10**6, out=tmp_path / "runs",
                action_dims=[2], overrides=SMALL, hours=2.0 / 3600)  # 2 s: far from a million steps
    spec = grid.runs()[0]
    result = run_one(spec)
    assert result["ok"] and result["action"] == "started" and result["env_steps"] < 10**6
    rows = read_metrics(Path(spec.folder) / "metrics.jsonl")
    assert rows[-1]["kind"] == "budget_stop" and rows[-1]["env_steps"] == rows[-2]["env_steps"] == result["env_steps"]
    assert run_status(spec) == "finished" and run_one(spec)["action"] == "skipped"
    (record,) = find_runs(tmp_path / "runs")
    assert record.finished and record.budget_s == pytest.approx(2.0)
    # a larger budget resumes it
    longer = Grid(tasks=["point_reach"], methods=["her"], seeds=[0], steps=10**6, out=tmp_path / "runs",
                  action_dims=[2], overrides=SMALL, hours=4.0 / 3600).runs()[0]
    assert run_status(longer) == "interrupted"
    assert summarize([record])[0]["budget_hours"] == [pytest.approx(2.0 / 3600)]
    with pytest.raises(ValueError, match="hours=0 is not allowed"):
        Grid(tasks=["point_reach"], methods=["her"], seeds=[0], steps=10, out=tmp_path, hours=0)


def test_a_finished_run_gets_a_final_test_that_is_cached(tmp_path: Path, monkeypatch) -> None:
    from ddpgfd_core.run import train as training
    from ddpgfd_core.analysis.results import FINAL_TEST_SEED_OFFSET, aggregate, final_test

    grid = Grid(tasks=["point_reach"], methods=["her"], seeds=[3], steps=100, out=tmp_path / "runs",
                action_dims=[2], overrides=SMALL, final_episodes=7)
    spec = grid.runs()[0]
    result = run_one(spec)
    cache = json.loads((Path(spec.folder) / "final_test.json").read_text())
    assert result["ok"] and cache["episodes"] == 7 and result["final_test"] == cache["success_rate"]
    assert cache["seeds"][0] == training.EVAL_SEED_BASE + 100_000 * (FINAL_TEST_SEED_OFFSET + 3)  # not the evals'
    assert cache["checkpoint_sha256"] and cache["sim_version"] >= 2

    def evaluated_again(*args, **kwargs):
        raise AssertionError("the final test was run again for the same checkpoint")

    monkeypatch.setattr(training, "evaluate", evaluated_again)
    assert final_test(spec.folder, 3, 7) == cache
    record = aggregate(tmp_path / "runs", tmp_path / "results", commit="x", final_episodes=7)
    (entry,) = record["entries"]
    assert entry["final_test"] == [cache["success_rate"]] and entry["n_tested"] == 1
    assert entry["test_mean"] == entry["test_ci_low"] == entry["test_ci_high"] == cache["success_rate"]
    assert record["final_test_episodes"] == 7
    monkeypatch.undo()
    assert final_test(spec.folder, 3, 9)["episodes"] == 9  # another episode count is a new test
    assert aggregate(tmp_path / "runs", tmp_path / "none", commit="x", final_episodes=0)["entries"][0]["n_tested"] == 0
    with pytest.raises(ValueError, match="final_episodes=-1 is not allowed"):
        Grid(tasks=["point_reach"], methods=["her"], seeds=[0], steps=10, out=tmp_path, final_episodes=-1)


def test_final_tests_keep_each_episode_and_an_archived_test_gets_them_from_its_exported_policy(tmp_path: Path,
                                                                                                capsys) -> None:
    from ddpgfd_core.run.evaluation import add_test_outcomes, export_policy, final_test
    from ddpgfd_core.run.runs import archive_runs, file_sha256

    spec = Grid(tasks=["point_reach"], methods=["her"], seeds=[2], steps=100, out=tmp_path / "runs",
                action_dims=[2], overrides=SMALL, final_episodes=6).runs()[0]
    run_one(spec)
    cache_path = Path(spec.folder) / "final_test.json"
    cache = json.loads(cache_path.read_text())
    assert len(cache["successes"]) == 6 and sum(cache["successes"]) / 6 == cache["success_rate"]
    old = {k: v for k, v in cache.items() if k != "successes"}  # a cache from before outcomes were kept
    cache_path.write_text(json.dumps(old))
    assert final_test(spec.folder, 2, 6)["successes"] == cache["successes"]  # tested again: the checkpoint is there

    manifest = export_policy(spec.folder, tmp_path / "policy.pt")
    other = Grid(tasks=["point_reach"], methods=["her"], seeds=[3], steps=100, out=tmp_path / "runs",
                 action_dims=[2], overrides=SMALL, final_episodes=6).runs()[0]
    run_one(other)
    export_policy(other.folder, tmp_path / "other.pt")
    archive_runs(tmp_path / "runs", tmp_path / "archive")
    archived = tmp_path / "archive" / Path(spec.folder).name
    (archived / "final_test.json").write_text(json.dumps(old))
    with pytest.raises(ValueError, match="was not exported from the checkpoint"):
        add_test_outcomes(archived, tmp_path / "other.pt")
    (archived / "final_test.json").write_text(json.dumps({**old, "success_rate": old["success_rate"] + 0.5}))
    with pytest.raises(ValueError, match="the physics or the acting code changed"):
        add_test_outcomes(archived, tmp_path / "policy.pt")
    (archived / "final_test.json").write_text(json.dumps(old))
    done = add_test_outcomes(archived, tmp_path / "policy.pt", command="test")
    assert done["successes"] == cache["successes"] and done["successes_from"]["policy_sha256"] == manifest["sha256"]
    assert json.loads((archived / "archive.json").read_text())["sha256"]["final_test.json"] == file_sha256(
        archived / "final_test.json")
    assert add_test_outcomes(archived, tmp_path / "other.pt") == done  # has its outcomes: left as it is
    # a run folder still holding its checkpoint gets its outcomes when archived (a test from older code kept none)
    other_cache = Path(other.folder) / "final_test.json"
    kept = json.loads(other_cache.read_text())
    other_cache.write_text(json.dumps({k: v for k, v in kept.items() if k != "successes"}))
    assert main(["archive", "--out", str(tmp_path / "runs"), "--to", str(tmp_path / "archive")]) == 0
    assert f"{other.folder}: {kept['success_rate']} as recorded" in capsys.readouterr().out
    copied = json.loads((tmp_path / "archive" / Path(other.folder).name / "final_test.json").read_text())
    assert copied["successes"] == kept["successes"]


def test_an_archived_run_aggregates_to_the_same_tables_without_its_checkpoint(tmp_path: Path, monkeypatch, capsys) -> None:
    from ddpgfd_core.run import train as training
    from ddpgfd_core.cli import main
    from ddpgfd_core.analysis.results import aggregate
    from ddpgfd_core.run.runs import ARCHIVE_FILES, archive_runs, file_sha256

    grid = Grid(tasks=["point_reach"], methods=["her"], seeds=[0, 1], steps=100, out=tmp_path / "runs",
                action_dims=[2], overrides=SMALL, final_episodes=5)
    finished, unfinished = grid.runs()
    run_one(finished)
    before = aggregate(tmp_path / "runs", tmp_path / "results", commit="x", final_episodes=5)
    Path(unfinished.folder).mkdir(parents=True)
    (Path(unfinished.folder) / "config.json").write_text("{}")  # no final test: not archived
    assert main(["archive", "--out", str(tmp_path / "runs"), "--to", str(tmp_path / "archive")]) == 0
    (folder,) = archive_runs(tmp_path / "runs", tmp_path / "archive")
    assert sorted(p.name for p in folder.iterdir()) == sorted([*ARCHIVE_FILES, "archive.json"])
    manifest = json.loads((folder / "archive.json").read_text())
    assert manifest["sha256"] == {name: file_sha256(folder / name) for name in ARCHIVE_FILES}
    # archiving the same runs again leaves an unchanged copy as it is (no diff to commit) ...
    (folder / "archive.json").write_text(json.dumps({**manifest, "archived": "first time"}))
    assert archive_runs(tmp_path / "runs", tmp_path / "archive") == [folder]
    assert archive_runs(tmp_path / "runs", tmp_path / "archive", only_changed=True) == []
    assert json.loads((folder / "archive.json").read_text())["archived"] == "first time"
    capsys.readouterr()
    main(["archive", "--out", str(tmp_path / "runs"), "--to", str(tmp_path / "archive")])
    assert "archived:" not in capsys.readouterr().out  # the command names only the copies it wrote
    # ... and copies a run whose files changed again
    (folder / "final_test.json").write_text("{}")
    assert archive_runs(tmp_path / "runs", tmp_path / "archive", only_changed=True) == [folder]
    assert json.loads((folder / "archive.json").read_text())["archived"] != "first time"
    assert file_sha256(folder / "final_test.json") == manifest["sha256"]["final_test.json"]

    def evaluated_again(*args, **kwargs):
        raise AssertionError("an archived run's final test was run again")

    monkeypatch.setattr(training, "evaluate", evaluated_again)
    after = aggregate(tmp_path / "archive", tmp_path / "results2", commit="x", final_episodes=5)
    assert after["entries"] == before["entries"] and after["entries"][0]["n_tested"] == 1
    assert aggregate(tmp_path / "archive", tmp_path / "r3", commit="x", final_episodes=9)["entries"][0]["n_tested"] == 0
    with pytest.raises(ValueError, match="is not a folder of runs"):
        archive_runs(tmp_path / "nowhere", tmp_path / "archive")


def test_a_run_locked_by_another_sweep_is_reported_busy(tmp_path: Path) -> None:
    import subprocess

    spec = toy_grid(tmp_path / "runs", methods=("her",)).runs()[0]
    hold = ("import sys, time\nfrom ddpgfd_core.run.sweep import _run_lock\nwith _run_lock(sys.argv[1]) as mine:\n"
            "    print(mine, flush=True)\n    time.sleep(60)\n")
    holder = subprocess.Popen([sys.executable, "-c", hold, spec.folder], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "True"  # another process holds it (within one it is reentrant)
        result = run_one(spec)
    finally:
        holder.kill()
        holder.wait()
    assert result["action"] == "busy" and not result["ok"] and "another process holds" in result["error"]
    assert not (Path(spec.folder) / "checkpoint.pt").exists()
    with _run_lock(Path(spec.folder)) as locked, _run_lock(Path(spec.folder)) as again:
        assert locked and again


def test_ray_backend_runs_a_two_run_grid(tmp_path: Path) -> None:
    ray = pytest.importorskip("ray")
    from ddpgfd_core.run.sweep import RAY_SYSTEM_CONFIG

    # started as the sweep starts its own (workers at the caller's niceness, not Ray's default 15)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, _system_config=RAY_SYSTEM_CONFIG)
    try:
        report = run_sweep(toy_grid(tmp_path / "runs", methods=("her",), seeds=(0, 1), steps=60), backend="ray",
                           aggregate=into(tmp_path / "results", None), echo=None)
        assert ray.is_initialized()  # an instance the caller started is left to the caller
    finally:
        ray.shutdown()
    assert not ray.is_initialized()
    assert report["counts"] == {"started": 2} and report["failed"] == []
    for r in report["runs"]:
        assert r["ok"] and r["env_steps"] == 60
    summary = json.loads((tmp_path / "results" / "summary.json").read_text())
    assert [(e["method"], e["seeds"]) for e in summary["entries"]] == [("her", [0, 1])]


def test_bad_input_is_one_sentence(tmp_path: Path, capsys, monkeypatch) -> None:
    assert parse_seeds(["0-4"]) == [0, 1, 2, 3, 4] and parse_seeds(["3", "0", "2-4"]) == [3, 0, 2, 4]
    for bad in ("4-1", "-1", "a", "1-", "1-2-3", ""):
        with pytest.raises(ValueError, match=f"seed '{bad}' is not allowed; use a seed N or an inclusive range"):
            parse_seeds([bad])
    cases = [
        (dict(methods=["nope"]), r"method 'nope' is not known; use one of 'ours', 'rainbow_ddpg'"),
        (dict(methods=["her+no_such"]), r"ablation 'no_such' is not known; use one of 'no_relabel'"),
        (dict(tasks=["mars"]), r"task 'mars' is not known"),
        (dict(tasks="point_reach"), r"a sweep needs a list of at least one task"),
        (dict(seeds=[-1]), r"seeds=\[-1\] is not allowed; use a non-empty list of integers >= 0"),
        (dict(steps=0), r"steps=0 is not allowed"),
        (dict(obs=["pixels"], overrides={"actor_inputs": "robot"}),
         r"run point_reach_her_pixels_2d_s0: her_k=4 is not allowed"),
        (dict(overrides={"steps": 5}), r"override 'steps' is set by the grid itself"),
        (dict(overrides={"no_such_field": 1}), r"override no_such_field=1 is not allowed"),
    ]
    base = dict(tasks=["point_reach"], methods=["her"], seeds=[0], steps=10, out=tmp_path, action_dims=[2])
    for kwargs, message in cases:
        with pytest.raises(ValueError, match=message):
            Grid(**{**base, **kwargs})
    grid = Grid(**base)
    with pytest.raises(ValueError, match=r"workers=0 is not allowed; use an integer >= 1"):
        run_sweep(grid, workers=0)
    with pytest.raises(ValueError, match=r"backend 'slurm' is not known"):
        run_sweep(grid, backend="slurm")
    monkeypatch.setitem(sys.modules, "ray", None)  # as if Ray were not installed
    with pytest.raises(ValueError, match=r"the Ray backend needs Ray, which is not installed; install it with "
                                         r"pip install -e '\.\[ray\]'"):
        run_sweep(grid, backend="ray")
    assert not any(tmp_path.iterdir())  # nothing was started

    sweep = ["sweep", "--out", str(tmp_path / "cli"), "--steps", "10", "--tasks", "point_reach"]
    for argv, message in ((["--methods", "nope", "--seeds", "0"], "error: method 'nope' is not known"),
                          (["--methods", "her", "--seeds", "3-1"], "error: seed '3-1' is not allowed"),
                          (["--seeds", "0"], "error: sweep needs --methods (only --aggregate-only runs")):
        capsys.readouterr()
        assert main(sweep + argv) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith(message) and len(err.splitlines()) == 1 and err.endswith(".")
    assert main(["sweep", "--out", str(tmp_path / "none"), "--aggregate-only", "--results",
                 str(tmp_path / "agg")]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["entries"] == 0
    assert (tmp_path / "agg" / "table1.md").exists()


def test_the_final_test_refuses_a_checkpoint_copied_in_from_another_run(tmp_path: Path) -> None:
    import shutil

    from ddpgfd_core.analysis.results import final_test
    from ddpgfd_core.run.train import CheckpointError

    grid = Grid(tasks=["point_reach"], methods=["her", "ddpg"], seeds=[0], steps=60, out=tmp_path / "runs",
                action_dims=[2], overrides=SMALL, final_episodes=0)
    her, ddpg = grid.runs()
    assert run_one(her)["ok"] and run_one(ddpg)["ok"]
    her_prov = (Path(her.folder) / "provenance.json").read_text()
    shutil.copy(Path(her.folder) / "checkpoint.pt", tmp_path / "her.pt")
    shutil.copy(Path(ddpg.folder) / "checkpoint.pt", Path(her.folder) / "checkpoint.pt")
    with pytest.raises(CheckpointError, match="belongs to another run .* put the run's own checkpoint back"):
        final_test(her.folder, 0, 3)
    assert not (Path(her.folder) / "final_test.json").exists()
    # the same run id but another configuration (a config.json edited after the run) is refused too
    prov = json.loads((Path(ddpg.folder) / "provenance.json").read_text())
    (Path(her.folder) / "provenance.json").write_text(json.dumps(prov))
    with pytest.raises(CheckpointError, match="was saved with another configuration"):
        final_test(her.folder, 0, 3)
    assert final_test(ddpg.folder, 0, 3)["episodes"] == 3  # its own folder: tested

    # after the final test: a checkpoint copied over is refused by the aggregation (which tests again) and the archive
    from ddpgfd_core.analysis.results import aggregate
    from ddpgfd_core.run.runs import archive_runs

    (Path(her.folder) / "provenance.json").write_text(her_prov)
    shutil.copy(tmp_path / "her.pt", Path(her.folder) / "checkpoint.pt")
    assert final_test(her.folder, 0, 3)["episodes"] == 3
    shutil.copy(Path(ddpg.folder) / "checkpoint.pt", Path(her.folder) / "checkpoint.pt")
    with pytest.raises(CheckpointError, match="belongs to another run"):
        aggregate(tmp_path / "runs", tmp_path / "results", final_episodes=3)
    with pytest.raises(ValueError, match="is not of the checkpoint now in that folder"):
        archive_runs(tmp_path / "runs", tmp_path / "archive")  # her's own test, ddpg's checkpoint
    (Path(her.folder) / "final_test.json").write_text((Path(ddpg.folder) / "final_test.json").read_text())
    with pytest.raises(ValueError, match="is of another run"):
        archive_runs(tmp_path / "runs", tmp_path / "archive")  # ddpg's test copied in with ddpg's checkpoint
    with pytest.raises(CheckpointError, match="belongs to another run"):
        final_test(her.folder, 0, 3)  # and the cached test is not taken as this run's
    assert not (tmp_path / "archive" / Path(her.folder).relative_to(tmp_path / "runs")).exists()
    shutil.copy(tmp_path / "her.pt", Path(her.folder) / "checkpoint.pt")
    (Path(her.folder) / "final_test.json").unlink()
    assert final_test(her.folder, 0, 3)["run_id"] == json.loads(her_prov)["run_id"]
    assert len(archive_runs(tmp_path / "runs", tmp_path / "archive")) == 2  # both its own again: archived


def test_a_resumed_sweep_compares_every_field_including_those_an_old_run_lacks(tmp_path: Path) -> None:
    """A field newer than the stored run compares as the value that reproduces that run: where that is today's
    default the run counts as the sweep's; where it is not (``demo_fraction``: 0 before the field existed), or where
    the sweep sets the field otherwise, the sweep refuses before anything starts."""
    from ddpgfd_core.run.runs import config_sha256

    grid = toy_grid(tmp_path / "runs", methods=("her",), seeds=(0,), steps=60)
    (spec,) = grid.runs()
    assert run_one(spec)["ok"]
    folder = Path(spec.folder)

    def store_without(*fields: tuple[str, str]) -> None:
        stored = json.loads((folder / "config.json").read_text())
        for section, name in fields:
            stored[section].pop(name, None)
        (folder / "config.json").write_text(json.dumps(stored))
        prov = json.loads((folder / "provenance.json").read_text())
        prov["config_sha256"] = config_sha256(stored)
        (folder / "provenance.json").write_text(json.dumps(prov))

    store_without(("train", "detection_demonstrator_scenes"))  # legacy value 0 = today's default
    assert run_status(spec) == "finished"
    changed = toy_grid(tmp_path / "runs", methods=("her",), seeds=(0,), steps=60, detection_demonstrator_scenes=0,
                       learning_starts=25)
    with pytest.raises(ValueError, match="train.learning_starts is 20, the sweep's 25"):
        run_sweep(changed, workers=1, echo=None)
    store_without(("replay", "demo_fraction"))  # an old run sampled without a demo share
    with pytest.raises(ValueError, match="replay.demo_fraction is 0.0, the sweep's 0.25"):
        run_sweep(grid, workers=1, echo=None)
