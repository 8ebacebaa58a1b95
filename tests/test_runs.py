"""The run folder (``ddpgfd_core.run.runs``): status, torn metrics lines, atomic JSON; the Trainer's ``on_log`` hook and
``build_run`` on a tiny PointReach run."""

from __future__ import annotations

import json
from pathlib import Path

import torch

from ddpgfd_core.run import runs
from ddpgfd_core.run.build import build_run
from ddpgfd_core.presets import make_config
from ddpgfd_core.run.trainer import Trainer

torch.set_num_threads(1)


def write_lines(folder: Path, rows: list[dict], torn: str = "") -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / runs.METRICS_NAME).write_text("".join(json.dumps(r) + "\n" for r in rows) + torn)


def test_status_of_a_folder(tmp_path: Path) -> None:
    folder = tmp_path / "run"
    assert runs.run_status(folder, steps=100) == runs.NEW
    write_lines(folder, [{"kind": "eval", "env_steps": 50, "wall_s": 10.0, "success_rate": 0.0}],
                torn='{"kind": "eval", "env_st')
    assert [r["env_steps"] for r in runs.read_evals(folder)] == [50]  # the torn last line is skipped
    assert runs.run_status(folder, steps=100) == runs.NEW
    (folder / runs.CHECKPOINT_NAME).write_bytes(b"x")
    assert runs.run_status(folder, steps=100) == runs.INTERRUPTED
    assert runs.run_status(folder, steps=100, hours=10.0 / 3600) == runs.BUDGET_STOPPED
    write_lines(folder, [{"kind": "eval", "env_steps": 50, "wall_s": 10.0},
                         {"kind": "budget_stop", "env_steps": 50, "wall_s": 10.0, "max_wall_s": 9.0}])
    assert runs.run_status(folder, steps=100) == runs.BUDGET_STOPPED
    write_lines(folder, [{"kind": "eval", "env_steps": 100, "wall_s": 20.0}])
    assert runs.run_status(folder, steps=100) == runs.FINISHED
    with runs.run_lock(folder) as mine:
        assert mine and runs.run_status(folder, steps=100, check_lock=False) == runs.FINISHED


def test_write_json_atomic_leaves_no_temporary_file(tmp_path: Path) -> None:
    path = tmp_path / "x.json"
    runs.write_json_atomic(path, {"a": 1})
    runs.write_json_atomic(path, {"a": 2})
    assert json.loads(path.read_text()) == {"a": 2} and [p.name for p in tmp_path.iterdir()] == ["x.json"]


def test_on_log_sees_every_metrics_line_and_build_run_gives_the_parts(tmp_path: Path) -> None:
    cfg = make_config("ours", task="point_reach", obs="state", action_dims=2, steps=200, seed=0, eval_every=100,
                      eval_episodes=2, pretrain_steps=20, demo_episodes=2, batch_size=16, progress=False,
                      actor_hidden=(16,), critic_hidden=(16,))
    seen: list[dict] = []
    Trainer(cfg, tmp_path / "run", on_log=seen.append).run()
    assert json.dumps(seen) == json.dumps(runs.read_metrics(tmp_path / "run"))  # (NaN != NaN, so as text)
    assert [r["kind"] for r in seen] == ["pretrain", "eval", "eval"]
    parts = build_run(cfg)
    try:
        assert len(parts.demos) == 2 and parts.replay.demo_transitions == sum(len(d) for d in parts.demos)
        assert parts.agent.learn_step(parts.replay, 16, 0.4, demo_only=True)["critic_loss"] >= 0.0
    finally:
        parts.close()


def test_read_final_test_checks_an_archived_copy_against_its_manifest(tmp_path: Path) -> None:
    import hashlib

    import pytest

    folder = tmp_path / "run"
    folder.mkdir()
    assert runs.read_final_test(folder) is None  # not final-tested yet
    data = json.dumps({"success_rate": 0.9, "episodes": 100}).encode()
    (folder / runs.FINAL_TEST_NAME).write_bytes(data)
    assert runs.read_final_test(folder)["success_rate"] == 0.9  # a run folder: no manifest to check against
    (folder / runs.ARCHIVE_MANIFEST).write_text(json.dumps(
        {"source": "x", "sha256": {runs.FINAL_TEST_NAME: hashlib.sha256(data).hexdigest()}}))
    assert runs.read_final_test(folder)["episodes"] == 100
    (folder / runs.FINAL_TEST_NAME).write_text(json.dumps({"success_rate": 1.0, "episodes": 100}))
    with pytest.raises(ValueError, match="differs from the sha256 its archive.json recorded"):
        runs.read_final_test(folder)
