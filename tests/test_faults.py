"""Faults and bad input, tried as a hostile user would: nothing lost, nothing silent.

Each test names the item of issue 19 it covers. CLI cases go through ``cli.main`` and check the exit status and a
single ``error: ...`` line on stderr without a traceback; kills, Ctrl-C and SIGTERM (in training and inside
checkpoint writes) must resume to the bit-identical result of an uninterrupted run.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ddpgfd_core import config as C
from ddpgfd_core.cli import main
from ddpgfd_core.presets import make_config
from ddpgfd_core.analysis.results import read_metrics
from ddpgfd_core.run.train import (CHECKPOINT_FORMAT, CHECKPOINT_VERSION, CheckpointError, Trainer, TrainingDiverged,
                               evaluate, export_policy, load_checkpoint, resume, save_checkpoint, train)

torch.set_num_threads(1)
ROOT = Path(__file__).resolve().parents[1]
TINY = dict(action_dims=2, actor_hidden=(16,), critic_hidden=(16,), batch_size=16, eval_episodes=2, progress=False,
            learning_starts=20, eval_every=30, checkpoint_every=25)
"""A PointReach HER run: about 0.3 s per 100 env steps."""
TINY_SET = ["action_dims=2", "actor_hidden=[16]", "critic_hidden=[16]", "batch_size=16", "eval_episodes=2",
            "progress=false", "learning_starts=20", "eval_every=30", "checkpoint_every=25"]


def tiny_train(out: Path, steps: int = 90, seed: int = 0, **kw: Any) -> dict[str, Any]:
    return train("point_reach", "her", obs="state", steps=steps, seed=seed, out=out, **{**TINY, **kw})


def train_argv(out: Path, *extra: str, steps: int = 60, seed: str = "0", task: str = "point_reach") -> list[str]:
    sets = [x for s in TINY_SET for x in ("--set", s)] if task == "point_reach" else []
    return ["train", "--task", task, "--method", "her", "--steps", str(steps), "--seed", seed, "--out", str(out),
            *sets, *extra]


def run_cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    capsys.readouterr()
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def one_sentence(err: str) -> str:
    """The single ``error: ...`` line of stderr (no traceback, nothing else)."""
    lines = [x for x in err.strip().splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in err, err
    assert lines[0].rstrip().endswith((".", ")")), lines[0]
    return lines[0]


def tensors_equal(a: Any, b: Any, where: str = "") -> None:
    """Two checkpoint payloads hold the same values everywhere (tensors bit for bit)."""
    if isinstance(a, torch.Tensor):
        assert isinstance(b, torch.Tensor) and a.dtype == b.dtype and torch.equal(a, b), where
    elif isinstance(a, dict):
        assert set(a) == set(b), where
        for k in a:
            tensors_equal(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            tensors_equal(x, y, f"{where}[{i}]")
    else:
        assert a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b)), f"{where}: {a!r} != {b!r}"


def assert_same_result(straight: Path, other: Path) -> None:
    """Same agent, replay, counters and evaluations (wall-clock times aside)."""
    a, b = load_checkpoint(straight), load_checkpoint(other)
    tensors_equal(a["agent"], b["agent"], "agent")
    tensors_equal(a["replay"], b["replay"], "replay")
    la, lb = ({k: v for k, v in p["loop"].items() if k != "wall_s"} for p in (a, b))
    tensors_equal(la, lb, "loop")
    keys = ("kind", "env_steps", "updates", "success_rate", "return_mean", "critic_loss")
    ma, mb = (read_metrics(p / "metrics.jsonl") for p in (straight, other))
    assert [tuple(r.get(k) for k in keys) for r in ma] == [tuple(r.get(k) for k in keys) for r in mb]


def no_temp_files(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".tmp" in p.name)


@pytest.fixture(scope="module")
def straight_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An uninterrupted 240-step run, the reference for every interrupted one."""
    out = tmp_path_factory.mktemp("straight") / "run"
    tiny_train(out, steps=240)
    return out


@pytest.fixture(scope="module")
def kuka_demos(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A one-episode pick-and-place demo file (with its manifest)."""
    from ddpgfd_core.run.demos import collect_demos, save_demos

    path = tmp_path_factory.mktemp("demos") / "pp.npz"
    save_demos(collect_demos("pick_and_place", 5, episodes=1, seed=1), str(path), command="test")
    return path


# ------------------------------------------------------------------------------------------------------------------
# 1. a torn last line of metrics.jsonl
# ------------------------------------------------------------------------------------------------------------------
def test_torn_last_metrics_line_does_not_block_resume(tmp_path: Path, straight_run: Path, capsys) -> None:
    early = tmp_path / "run"
    Trainer(make_config("her", task="point_reach", obs="state", steps=240, seed=0, **TINY), early).run(stop_at=100)
    with open(early / "metrics.jsonl", "a") as f:
        f.write('{"kind": "eval", "env_st')
    summary = resume(early)
    assert summary["env_steps"] == 240 and not summary["interrupted"]
    lines = (early / "metrics.jsonl").read_text().splitlines()
    assert all(json.loads(x) for x in lines)  # the torn line is gone, nothing else
    assert_same_result(straight_run, early)
    with open(early / "metrics.jsonl", "a") as f:  # and through the command line
        f.write('{"kind": "eval", "env_st')
    code, _, err = run_cli(["resume", str(early)], capsys)
    assert code == 0, err
    assert all(json.loads(x) for x in (early / "metrics.jsonl").read_text().splitlines())


# ------------------------------------------------------------------------------------------------------------------
# 2. corrupt checkpoints and policies
# ------------------------------------------------------------------------------------------------------------------
def flip_tensor_bytes(path: Path, tensor: torch.Tensor) -> None:
    """Flip one byte inside ``tensor``'s stored data in the file at ``path``."""
    raw = bytearray(path.read_bytes())
    data = tensor.contiguous().view(-1).view(torch.uint8).numpy().tobytes()
    at = raw.find(data[:64])
    assert at >= 0, "tensor bytes not found in the file"
    raw[at + len(data) // 2] ^= 0x5A
    path.write_bytes(bytes(raw))


@pytest.mark.parametrize("where", ["actor", "replay", "policy"])
def test_flipped_bytes_inside_a_tensor_are_refused(tmp_path: Path, where: str, capsys) -> None:
    out = tmp_path / "run"
    tiny_train(out, steps=60)
    path = out / "checkpoint.pt"
    payload = load_checkpoint(path)
    if where == "policy":
        export_policy(out, tmp_path / "policy.pt")
        path = tmp_path / "policy.pt"
        (tmp_path / "policy.pt.manifest.json").unlink()  # only the file's own checksum is left to catch it
        tensor = next(iter(load_checkpoint(path)["policy"]["actor"].values()))
    elif where == "actor":
        tensor = next(iter(payload["agent"]["actor"].values()))
    else:
        tensor = payload["replay"]["data"]["state"]
    flip_tensor_bytes(path, tensor)
    with pytest.raises(CheckpointError, match="fails its checksum"):
        load_checkpoint(path)
    code, _, err = run_cli(["eval", "--checkpoint", str(path), "--episodes", "1"], capsys)
    assert code != 0 and "fails its checksum" in one_sentence(err)
    if where != "policy":
        code, _, err = run_cli(["resume", str(out)], capsys)
        assert code != 0 and "fails its checksum" in one_sentence(err)


@pytest.fixture(scope="module")
def small_checkpoint(tmp_path_factory: pytest.TempPathFactory) -> tuple[bytes, dict[str, Any]]:
    out = tmp_path_factory.mktemp("small") / "run"
    tiny_train(out, steps=30, eval_every=30)
    return (out / "checkpoint.pt").read_bytes(), load_checkpoint(out)


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(where=st.integers(0, 2**40), mask=st.integers(1, 255))
def test_any_changed_byte_is_refused_or_changes_nothing(tmp_path: Path, small_checkpoint: tuple[bytes, dict],
                                                         where: int, mask: int) -> None:
    """A byte changed anywhere in a checkpoint file: refused in one sentence, or (zip padding, an unused header
    field) the very same payload. Never a different one."""
    data, original = small_checkpoint
    raw = bytearray(data)
    raw[where % len(raw)] ^= mask
    path = tmp_path / "changed.pt"
    path.write_bytes(bytes(raw))
    try:
        payload = load_checkpoint(path)
    except CheckpointError as exc:
        assert "\n" not in str(exc) and str(exc).endswith((".", ")"))
        return
    tensors_equal(payload, original, "payload")


def test_a_checkpoint_missing_a_part_is_one_sentence(tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    tiny_train(out, steps=30)
    payload = load_checkpoint(out)
    del payload["loop"]
    save_checkpoint(tmp_path / "noloop.pt", payload)
    uses = (lambda p: evaluate(p, episodes=1), Trainer.from_checkpoint, lambda p: export_policy(p, tmp_path / "x.pt"))
    for use in uses:
        with pytest.raises(CheckpointError, match="lacks 'loop'"):
            use(tmp_path / "noloop.pt")
    code, _, err = run_cli(["eval", "--checkpoint", str(tmp_path / "noloop.pt"), "--episodes", "1"], capsys)
    assert code == 2 and "lacks 'loop'" in one_sentence(err)


# ------------------------------------------------------------------------------------------------------------------
# 3. non-finite settings; a run that diverges
# ------------------------------------------------------------------------------------------------------------------
FLOAT_FIELDS = ["lambda_q", "lambda_bc", "grad_clip", "noise_sigma", "gamma", "tau", "lr_actor", "critic_l2",
                "lambda_n", "target_noise", "priority_eps", "alpha", "beta0", "updates_per_step",
                "checkpoint_minutes", "demo_reset_start"]


@settings(max_examples=40, deadline=None)
@given(name=st.sampled_from(FLOAT_FIELDS), value=st.sampled_from([math.inf, -math.inf, math.nan]))
def test_non_finite_settings_are_refused(name: str, value: float) -> None:
    with pytest.raises(ValueError, match=rf"^{name}=(inf|-inf|nan) is not allowed; use a finite number"):
        make_config("ours", task="point_reach", **{name: value})


json_values = st.recursive(st.none() | st.booleans() | st.integers(-10**30, 10**30) | st.floats(allow_subnormal=False)
                           | st.text(max_size=5),
                           lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=4), inner,
                                                                                       max_size=2), max_leaves=4)


CONFIG_FIELDS = sorted({f.name for c in (C.EnvConfig, C.AgentConfig, C.ReplayConfig, C.TrainConfig)
                        for f in dataclasses.fields(c)} - {"env_kwargs"})


@settings(max_examples=300, deadline=None)
@given(key=st.sampled_from(CONFIG_FIELDS),
       value=json_values)
def test_any_setting_is_accepted_or_refused_in_one_sentence(key: str, value: Any) -> None:
    """Whatever ``--set key=<JSON>`` holds, the configuration is made or refused with a ValueError naming it."""
    try:
        make_config("ours", **{"task": "point_reach", key: value})
    except ValueError as exc:
        assert str(exc).startswith(f"{key}=") and str(exc).endswith(".") and "\n" not in str(exc), str(exc)


@pytest.mark.parametrize("setting", ["lambda_q=Infinity", "lambda_bc=NaN", "grad_clip=Infinity",
                                     "noise_sigma=-Infinity"])
def test_non_finite_settings_on_the_command_line(tmp_path: Path, setting: str, capsys) -> None:
    code, _, err = run_cli(train_argv(tmp_path / "r", "--set", setting), capsys)
    assert code == 2 and setting.split("=")[0] in one_sentence(err) and "finite" in err
    assert not (tmp_path / "r").exists()  # nothing half-made


def test_a_diverging_run_stops_and_keeps_its_last_good_checkpoint(tmp_path: Path) -> None:
    out = tmp_path / "run"
    cfg = make_config("her", task="point_reach", obs="state", steps=200, seed=0, **TINY)
    trainer = Trainer(cfg, out)

    def poison(t: Trainer) -> None:
        if t.state.env_steps == 110:
            with torch.no_grad():
                next(t.agent.critic.parameters()).fill_(float("nan"))

    with pytest.raises(TrainingDiverged, match=r"diverged at env step 11\d \(update \d+\): critic_loss is nan; "
                                               r"the last good checkpoint, at env step 100, is kept"):
        trainer.run(callback=poison)
    payload = load_checkpoint(out)
    assert payload["loop"]["env_steps"] == 100
    assert all(torch.isfinite(v).all() for v in payload["agent"]["critic"].values())
    assert Trainer.from_checkpoint(out).run()["env_steps"] == 200  # the good checkpoint resumes

    # non-finite weights during pre-training on demos
    demo_cfg = make_config("ours", task="point_reach", obs="state", steps=50, seed=0, pretrain_steps=150,
                           demo_episodes=3, **TINY)
    fresh = Trainer(demo_cfg, tmp_path / "pre")
    with torch.no_grad():
        next(fresh.agent.actor.parameters()).fill_(float("inf"))
    with pytest.raises(TrainingDiverged, match=r"diverged in pre-training \(update 2\): actor_loss is nan; no "
                                               r"checkpoint was written yet"):
        fresh.run()
    assert not (tmp_path / "pre" / "checkpoint.pt").exists()


# ------------------------------------------------------------------------------------------------------------------
# 4. a folder and a checkpoint that do not belong together
# ------------------------------------------------------------------------------------------------------------------
def test_a_checkpoint_of_another_run_is_refused_and_no_metrics_line_is_lost(tmp_path: Path, capsys) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    tiny_train(a, steps=60, seed=1)
    tiny_train(b, steps=330)
    before = (b / "metrics.jsonl").read_bytes()
    assert len(before.splitlines()) == 11
    shutil.copy(a / "checkpoint.pt", b / "checkpoint.pt")
    with pytest.raises(CheckpointError, match="belongs to another run"):
        resume(b)
    code, _, err = run_cli(["resume", str(b)], capsys)
    assert code == 2 and "belongs to another run" in one_sentence(err)
    assert (b / "metrics.jsonl").read_bytes() == before

    # without provenance (a Trainer made directly): the metrics the checkpoint saw must be the folder's
    c, d = tmp_path / "c", tmp_path / "d"
    cfg = make_config("her", task="point_reach", obs="state", steps=330, seed=0, **TINY)
    Trainer(cfg, c).run(stop_at=100)
    Trainer(make_config("her", task="point_reach", obs="state", steps=330, seed=5, **TINY), d).run()
    before = (d / "metrics.jsonl").read_bytes()
    shutil.copy(c / "checkpoint.pt", d / "checkpoint.pt")
    with pytest.raises(CheckpointError, match="metrics.jsonl.* is not the one this checkpoint was saved with"):
        Trainer.from_checkpoint(d)
    assert (d / "metrics.jsonl").read_bytes() == before


def test_a_checkpoint_from_before_checksums_still_resumes_exactly(tmp_path: Path, straight_run: Path) -> None:
    """Runs in progress when checksums, run ids and metrics marks came in resume as before (lines after the
    checkpoint's env steps dropped, a torn one too)."""
    out = tmp_path / "run"
    Trainer(make_config("her", task="point_reach", obs="state", steps=240, seed=0, **TINY), out).run(stop_at=100)
    old = {k: v for k, v in load_checkpoint(out).items() if k not in ("payload_sha256", "run_id", "metrics")}
    torch.save(old, out / "checkpoint.pt")
    with open(out / "metrics.jsonl", "a") as f:
        f.write('{"kind": "eval", "env_steps": 120, "success_rate": 0.5}\n{"kind": "eval", "env_st')
    resume(out)
    assert_same_result(straight_run, out)


def test_a_hand_edited_config_json_is_refused_on_resume(tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    tiny_train(out, steps=60, checkpoint_every=30, eval_every=30)
    Trainer.from_checkpoint(out)  # unedited: fine
    cfg = json.loads((out / "config.json").read_text())
    cfg["train"]["batch_size"] = 99
    (out / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(CheckpointError, match=r"config.json.* differs from its checkpoint \(train.batch_size is 99"):
        resume(out)
    (out / "config.json").write_text("{not json")
    code, _, err = run_cli(["resume", str(out)], capsys)
    assert code == 2 and "config.json" in one_sentence(err)
    (out / "provenance.json").write_text("[]")
    code, _, err = run_cli(["resume", str(out)], capsys)
    assert code == 2 and "provenance.json' is not a JSON object" in one_sentence(err)


def test_aggregation_leaves_out_a_run_whose_config_json_was_edited(tmp_path: Path) -> None:
    from ddpgfd_core.analysis.results import find_runs

    tiny_train(tmp_path / "runs" / "a", steps=30, eval_every=30)
    tiny_train(tmp_path / "runs" / "b", steps=30, eval_every=30, seed=1)
    assert [r.seed for r in find_runs(tmp_path / "runs")] == [0, 1]
    cfg = json.loads((tmp_path / "runs" / "b" / "config.json").read_text())
    cfg["method"] = "ours"  # relabelled by hand: it would land in another row of the tables
    (tmp_path / "runs" / "b" / "config.json").write_text(json.dumps(cfg))
    with pytest.warns(UserWarning, match=r"b/config.json' was changed after its run started"):
        assert [r.seed for r in find_runs(tmp_path / "runs")] == [0]


def test_a_fresh_trainer_never_overwrites_another_runs_metrics(tmp_path: Path) -> None:
    out = tmp_path / "run"
    tiny_train(out, steps=60)
    before = (out / "metrics.jsonl").read_bytes()
    (out / "checkpoint.pt").unlink()
    with pytest.raises(ValueError, match="already holds metrics.jsonl"):
        Trainer(make_config("her", task="point_reach", obs="state", steps=60, **TINY), out).run()
    with pytest.raises(ValueError, match="already holds metrics.jsonl of another run but no checkpoint"):
        tiny_train(out, steps=60, seed=7)  # another configuration
    assert (out / "metrics.jsonl").read_bytes() == before
    # the same configuration (a run killed before its first checkpoint) starts again and writes the same lines
    tiny_train(out, steps=60, checkpoint_every=1000)
    keys = ("kind", "env_steps", "updates", "success_rate", "return_mean")
    assert [[r.get(k) for k in keys] for r in read_metrics(out / "metrics.jsonl")] == \
        [[r.get(k) for k in keys] for r in (json.loads(x) for x in before.decode().splitlines())]


# ------------------------------------------------------------------------------------------------------------------
# 5. one sentence for every error a user can cause
# ------------------------------------------------------------------------------------------------------------------
def test_cli_bad_input_is_one_sentence(tmp_path: Path, capsys, kuka_demos: Path) -> None:
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    run = tmp_path / "run"
    tiny_train(run, steps=30)
    list_manifest = tmp_path / "list.npz"
    shutil.copy(kuka_demos, list_manifest)
    Path(f"{list_manifest}.manifest.json").write_text("[1, 2]")
    bad_manifest = tmp_path / "bad.npz"
    shutil.copy(kuka_demos, bad_manifest)
    Path(f"{bad_manifest}.manifest.json").write_text('{"sha256": ')
    kuka = ["--set", "demo_episodes=1", "--set", "pretrain_steps=2", "--set", "progress=false",
            "--set", "eval_episodes=1", "--set", "actor_hidden=[8]", "--set", "critic_hidden=[8]"]
    cases: list[tuple[list[str], str]] = [
        (train_argv(a_file), "is a file"),
        (train_argv(a_file / "run"), "is a file"),
        (["export", "--checkpoint", str(run), "--out", str(tmp_path)], "is a folder"),
        (["demos", "--task", "pick_and_place", "--episodes", "1", "--seed", "0", "--out", str(tmp_path)],
         "is a folder"),
        (["demos", "--task", "pick_and_place", "--episodes", "1", "--seed", "0", "--split", "test", "--out",
          str(tmp_path / "d.npz")], "--split is only for the irregular task"),
        (["demos", "--task", "pick_and_place", "--episodes", "1", "--seed", "-1", "--out", str(tmp_path / "d.npz")],
         "seed=-1 is not allowed"),
        (["demos", "--task", "pick_and_place", "--episodes", "0", "--seed", "1", "--out", str(tmp_path / "d.npz")],
         "episodes=0 is not allowed"),
        (train_argv(tmp_path / "r1", "--set", "actor_hidden=5"), "actor_hidden=5 is not allowed"),
        (train_argv(tmp_path / "r2", "--set", 'env_kwargs={"bogus": 1}'), "env_kwargs={'bogus': 1} is not allowed"),
        (train_argv(tmp_path / "r3", "--set", "demo_path=/no/such.npz", *kuka, task="pick_and_place", steps=5),
         "does not exist"),
        (train_argv(tmp_path / "r4", "--set", f"demo_path={list_manifest}", *kuka, task="pick_and_place", steps=5),
         "is not a JSON object"),
        (train_argv(tmp_path / "r5", "--set", f"demo_path={bad_manifest}", *kuka, task="pick_and_place", steps=5),
         "bad.npz.manifest.json"),
        (train_argv(tmp_path / "r6", "--set", f"demo_path={kuka_demos}", *kuka, task="stack", steps=5),
         "holds pick_and_place demos; this run's task is stack"),
        (train_argv(tmp_path / "r7", seed=str(10**20)), "seed=100000000000000000000 is not allowed"),
        (train_argv(tmp_path / "r8", "--set", "batch_size=-3"), "batch_size=-3 is not allowed"),
        (train_argv(tmp_path / "r9", "--hours", "nan"), "max_hours=nan is not allowed"),
        (train_argv(tmp_path / "r9", "--set", "seed=3"), "--set seed=... is not allowed; use the option --seed"),
        (["resume", str(run), "--hours", "-1"], "max_hours=-1.0 is not allowed"),
        (["export", "--checkpoint", str(run), "--out", str(a_file / "p.pt")], "is a file, not a folder"),
        (["eval", "--checkpoint", str(tmp_path / "nothing"), "--episodes", "1"], "there is no checkpoint"),
        (["eval", "--checkpoint", str(run), "--episodes", "0"], "episodes=0 is not allowed"),
        (["resume", str(tmp_path / "nothing")], "there is no checkpoint"),
        (["train", "--task", "mars", "--steps", "1", "--seed", "0", "--out", str(tmp_path / "r9")],
         "argument --task: invalid choice"),
        (["train", "--task", "point_reach", "--steps", "x", "--seed", "0", "--out", str(tmp_path / "r9")],
         "argument --steps: invalid int value"),
    ]
    for argv, message in cases:
        try:
            code, _, err = run_cli(argv, capsys)
        except SystemExit as exc:  # argparse: must still be one line
            code, err = int(exc.code), capsys.readouterr().err
        line = one_sentence(err)
        assert code == 2 and message in line, (argv, line)
    for name in ("r1", "r2", "r3", "r4", "r5", "r6", "r7", "r8", "r9"):
        assert not (tmp_path / name).exists(), name  # no half-made run folder
    assert no_temp_files(tmp_path) == []


# ------------------------------------------------------------------------------------------------------------------
# 6. Ctrl-C and SIGTERM: checkpoint, stop, say so, exit non-zero
# ------------------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP])
def test_a_signal_checkpoints_stops_says_so_and_resumes_exactly(tmp_path: Path, straight_run: Path,
                                                                signum: int, capsys, monkeypatch) -> None:
    out = tmp_path / "run"
    original = Trainer._finish_episode
    handlers = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGHUP)}
    if handlers[signal.SIGHUP] is signal.SIG_IGN and signum == signal.SIGHUP:
        pytest.skip("SIGHUP is ignored in this process (nohup), and a run leaves it ignored")

    def signal_after_episode(self: Trainer, *args: Any) -> None:
        original(self, *args)
        if self.state.env_steps == 140:
            signal.raise_signal(signum)

    monkeypatch.setattr(Trainer, "_finish_episode", signal_after_episode)
    code, stdout, err = run_cli(train_argv(out, steps=240), capsys)
    name = signal.Signals(signum).name
    assert code == 128 + signum
    line = one_sentence(err)
    assert f"interrupted by {name} at env step 140" in line and str(out / "checkpoint.pt") in line
    assert json.loads(stdout.strip().splitlines()[-1])["interrupted"] is True
    assert {s: signal.getsignal(s) for s in handlers} == handlers  # handlers restored
    assert load_checkpoint(out)["loop"]["env_steps"] == 140
    monkeypatch.undo()
    code, stdout, _ = run_cli(["resume", str(out)], capsys)
    assert code == 0 and json.loads(stdout.strip().splitlines()[-1])["env_steps"] == 240
    assert_same_result(straight_run, out)


KILLABLE = """
    import os, sys, time
    from ddpgfd_core import cli
    from ddpgfd_core.run import train as T
    real_replace = os.replace
    def slow_replace(src, dst):  # widen the window in which the checkpoint's temporary file exists
        time.sleep(0.1)
        real_replace(src, dst)
    T.os.replace = slow_replace
    sys.exit(cli.main(sys.argv[1:]))
"""


def start(argv: list[str]) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", textwrap.dedent(KILLABLE), *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=ROOT,
                            env={**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)})


def wait_for(predicate, what: str, timeout: float = 90.0) -> None:
    deadline = time.time() + timeout
    while not predicate():
        assert time.time() < deadline, f"timed out waiting for {what}"
        time.sleep(0.005)


def temp_checkpoints(folder: Path) -> list[Path]:
    return [p for p in folder.iterdir() if p.name.startswith(".checkpoint.pt.tmp")] if folder.exists() else []


def saved_steps(out: Path) -> int:
    return int(load_checkpoint(out)["loop"]["env_steps"]) if (out / "checkpoint.pt").exists() else -1


def test_kills_in_writes_and_at_random_then_sigterm_resume_exactly(tmp_path: Path, straight_run: Path) -> None:
    """SIGKILL inside a checkpoint write, SIGKILL at a random moment, then SIGTERM inside a write:
    each time the last checkpoint loads, and the run resumed to the end equals the uninterrupted one bit for bit."""
    rng = np.random.default_rng(19)
    out = tmp_path / "run"
    proc, before = start(train_argv(out, steps=240)), -1
    for kill in ("in a write", "at random", "SIGTERM in a write"):
        in_write = kill.endswith("in a write")
        wait_for(lambda: (not in_write or bool(temp_checkpoints(out))) and saved_steps(out) > before, kill)
        if not in_write:
            time.sleep(float(rng.uniform(0.0, 0.4)))
        assert proc.poll() is None, "the run ended before it could be interrupted"
        leftover = temp_checkpoints(out)
        proc.send_signal(signal.SIGTERM if kill.startswith("SIGTERM") else signal.SIGKILL)
        _, err = proc.communicate(timeout=60)
        before = saved_steps(out)  # the checkpoint always loads
        assert 0 < before < 240
        if kill == "in a write" and leftover:
            assert temp_checkpoints(out)  # the killed write's temporary file is left behind ...
        if not kill.startswith("SIGTERM"):
            proc = start(["resume", str(out)])
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert f"interrupted by SIGTERM at env step {before}" in one_sentence(err)
    assert temp_checkpoints(out) == []  # ... and deleted when the next run starts
    resume(out)
    assert_same_result(straight_run, out)


def default_signal_handlers() -> None:
    """``preexec_fn`` of a subprocess: the default handler for every stop signal, whatever the test process ignores
    (``nohup`` leaves SIGHUP ignored, and a child would inherit that)."""
    for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(signum, signal.SIG_DFL)

def start_long_sweep(tmp_path: Path, *extra: str) -> tuple[subprocess.Popen, Path, Path]:
    """A sweep of one tiny PointReach run far longer than any test waits, in a subprocess with default signal
    handlers: (the process, its runs folder, the run's folder). ``extra``: more sweep arguments."""
    root = tmp_path / "runs"
    argv = ["sweep", "--tasks", "point_reach", "--methods", "her", "--seeds", "0", "--steps", "100000",
            "--action-dims", "2", "--out", str(root), "--final-episodes", "0", "--results", str(tmp_path / "res"),
            *[x for s in TINY_SET if not s.startswith("action_dims") for x in ("--set", s)], *extra]
    sweep = subprocess.Popen([sys.executable, "-m", "ddpgfd_core", *argv], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, cwd=ROOT,
                             env={**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)},
                             preexec_fn=default_signal_handlers)
    return sweep, root, root / "point_reach_her_state_2d_s0"



@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP])
def test_a_stop_signal_to_a_sweep_reaches_its_runs_which_checkpoint(tmp_path: Path, signum: int) -> None:
    """Sent to the sweep's process alone (as a supervisor or a closed terminal sends it), from a process whose
    handlers are the defaults: passed on once to the run, which checkpoints; logged as interrupted, not failed;
    exit status 128 + the signal."""
    sweep, root, run = start_long_sweep(tmp_path)
    wait_for(lambda: (run / "checkpoint.pt").exists(), "the run's first checkpoint")
    sweep.send_signal(signum)
    stdout, err = sweep.communicate(timeout=60)
    name = signal.Signals(signum).name
    assert sweep.returncode == 128 + signum and "Traceback" not in err, err
    assert f"error: interrupted by {name}; 1 run(s) checkpointed" in err and "failed" not in err
    assert json.loads(stdout.strip().splitlines()[-1])["failed"] == []
    log = [json.loads(x) for x in (root / "sweep_log.jsonl").read_text().splitlines()]
    assert [(r["action"], f"({name})" in r["error"]) for r in log] == [("interrupted", True)]
    assert load_checkpoint(run)["loop"]["env_steps"] == log[0]["env_steps"] < 100000


def test_a_closed_terminal_sighup_with_its_pipes_gone_still_checkpoints_and_logs(tmp_path: Path) -> None:
    """A terminal that closes sends SIGHUP and takes the sweep's stdout and stderr with it: every later write
    fails (EPIPE). The run still checkpoints, the sweep log still says interrupted, and no process is left."""
    from ddpgfd_core.run.runs import is_locked

    sweep, root, run = start_long_sweep(tmp_path)
    wait_for(lambda: (run / "checkpoint.pt").exists(), "the run's first checkpoint")
    sweep.stdout.close()
    sweep.stderr.close()
    sweep.send_signal(signal.SIGHUP)
    assert sweep.wait(timeout=60) == 128 + signal.SIGHUP
    wait_for(lambda: not is_locked(run), "the run to stop")
    log = [json.loads(x) for x in (root / "sweep_log.jsonl").read_text().splitlines()]
    assert [(r["action"], "(SIGHUP)" in r["error"]) for r in log] == [("interrupted", True)]
    assert load_checkpoint(run)["loop"]["env_steps"] == log[0]["env_steps"] < 100000
    # a run on its own: the same
    out = tmp_path / "alone"
    train_run = subprocess.Popen([sys.executable, "-m", "ddpgfd_core", *train_argv(out, steps=100000)],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT,
                                 env={**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)},
                                 preexec_fn=default_signal_handlers)
    wait_for(lambda: saved_steps(out) > 0, "the run's first checkpoint")
    train_run.stdout.close()
    train_run.stderr.close()
    train_run.send_signal(signal.SIGHUP)
    assert train_run.wait(timeout=60) == 128 + signal.SIGHUP
    assert 0 < saved_steps(out) < 100000


def test_a_stop_signal_to_a_ray_sweep_reaches_its_run_which_checkpoints(tmp_path: Path) -> None:
    """The Ray backend: the sweep cancels its tasks without force, Ray sends the running one SIGINT, the run
    checkpoints and the sweep says interrupted, not failed, with exit status 128 + the signal it got (SIGTERM
    here; SIGINT and SIGHUP take the same handler, tested with the local backend above). Ray's start-up makes this
    the slowest fault test (about 2.5 minutes on a loaded 2-core machine), so one signal only."""
    pytest.importorskip("ray")
    signum = signal.SIGTERM
    sweep, root, run = start_long_sweep(tmp_path, "--backend", "ray")
    wait_for(lambda: (run / "checkpoint.pt").exists(), "the run's first checkpoint", timeout=400)
    sweep.send_signal(signum)
    stdout, err = sweep.communicate(timeout=120)
    assert sweep.returncode == 128 + signum and "Traceback" not in err, err[-3000:]
    assert f"error: interrupted by {signal.Signals(signum).name}; 1 run(s) checkpointed" in err
    assert json.loads(stdout.strip().splitlines()[-1])["failed"] == []
    log = [json.loads(x) for x in (root / "sweep_log.jsonl").read_text().splitlines()]
    assert [r["action"] for r in log] == ["interrupted"], log
    assert load_checkpoint(run)["loop"]["env_steps"] == log[0]["env_steps"] < 100000


def test_a_sweep_killed_outright_leaves_no_orphan_run(tmp_path: Path) -> None:
    """SIGKILL to the sweep (no handler can run): the kernel sends its run SIGTERM, which checkpoints and stops."""
    sweep, root, run = start_long_sweep(tmp_path)
    wait_for(lambda: (run / "checkpoint.pt").exists(), "the run's first checkpoint")
    first = load_checkpoint(run)["loop"]["env_steps"]
    sweep.kill()
    sweep.communicate(timeout=60)
    from ddpgfd_core.run.runs import is_locked

    wait_for(lambda: not is_locked(run), "the orphaned run to stop")  # its lock goes with its process
    assert first < load_checkpoint(run)["loop"]["env_steps"] < 100000  # it saved once more as it stopped


# ------------------------------------------------------------------------------------------------------------------
# 7. two sweeps on one folder
# ------------------------------------------------------------------------------------------------------------------
def test_two_sweeps_at_once_report_busy_not_failed(tmp_path: Path) -> None:
    root = tmp_path / "runs"
    argv = ["sweep", "--tasks", "point_reach", "--methods", "her", "ddpg", "--seeds", "0", "--steps", "60",
            "--action-dims", "2", "--out", str(root), "--workers", "1", "--final-episodes", "0", "--results",
            str(tmp_path / "results"), "--set", "eval_every=30", "--set", "eval_episodes=2",
            "--set", "actor_hidden=[16]", "--set", "critic_hidden=[16]", "--set", "batch_size=16",
            "--set", "learning_starts=20"]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    sweeps = [subprocess.Popen([sys.executable, "-m", "ddpgfd_core", *argv], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, cwd=ROOT, env=env) for _ in range(2)]
    results = [p.communicate(timeout=180) for p in sweeps]
    for p, (stdout, err) in zip(sweeps, results):
        assert p.returncode == 0, err
        assert json.loads(stdout.strip().splitlines()[-1])["failed"] == [], stdout
        assert "failed" not in err and "Traceback" not in err
    log = [json.loads(x) for x in (root / "sweep_log.jsonl").read_text().splitlines()]
    trained = [r["name"] for r in log if r["action"] == "started"]
    assert sorted(trained) == ["point_reach_ddpg_state_2d_s0", "point_reach_her_state_2d_s0"]  # each once
    assert {r["action"] for r in log} <= {"started", "busy", "skipped"}


def test_a_run_held_by_another_process_is_busy_and_the_sweep_succeeds(tmp_path: Path, capsys) -> None:
    from ddpgfd_core.run.sweep import _run_lock

    root = tmp_path / "runs"
    argv = ["sweep", "--tasks", "point_reach", "--methods", "her", "--seeds", "0", "--steps", "30", "--action-dims",
            "2", "--out", str(root), "--final-episodes", "0", "--results", str(tmp_path / "results")]
    with _run_lock(root / "point_reach_her_state_2d_s0") as locked:
        assert locked
        code, stdout, err = run_cli(argv, capsys)
    assert code == 0
    final = json.loads(stdout.strip().splitlines()[-1])
    assert final["failed"] == [] and final["busy"] == ["point_reach_her_state_2d_s0"]
    assert err.startswith("busy: point_reach_her_state_2d_s0: another process holds") and "failed" not in err


# ------------------------------------------------------------------------------------------------------------------
# 8. temporary files
# ------------------------------------------------------------------------------------------------------------------
def test_failed_writes_leave_no_temporary_files(tmp_path: Path, monkeypatch) -> None:
    run = tmp_path / "run"
    tiny_train(run, steps=30)
    (run / ".checkpoint.pt.tmp-999999999").write_bytes(b"left by a killed writer")  # no such process
    live = run / f".checkpoint.pt.tmp-{os.getppid()}"  # a live process's write in progress: kept
    live.write_bytes(b"being written")
    Trainer.from_checkpoint(run)
    assert no_temp_files(run) == [live.name]
    live.unlink()

    def full_disk(*args: Any, **kwargs: Any) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("ddpgfd_core.run.train.torch.save", full_disk)
    with pytest.raises(OSError, match="No space left"):
        export_policy(run, tmp_path / "policy.pt")
    with pytest.raises(OSError, match="No space left"):
        Trainer.from_checkpoint(run).checkpoint()
    monkeypatch.undo()
    assert no_temp_files(run) == [] and no_temp_files(tmp_path) == []

    from ddpgfd_core.run import demos as D

    demo_set = D.DemoSet({"task": "pick_and_place", "action_dims": 4}, [D.DemoEpisode(
        seed=0, actions=np.zeros((1, 4), np.float32), obs={k: np.zeros((2, 3), np.float32) for k in D.OBS_KEYS},
        rewards=np.zeros(1, np.float32), success=False)])
    monkeypatch.setattr("ddpgfd_core.run.demos.os.fsync", lambda fd: full_disk())
    with pytest.raises(OSError, match="No space left"):
        D.save_demos(demo_set, str(tmp_path / "demos.npz"))
    assert no_temp_files(tmp_path) == []


# ------------------------------------------------------------------------------------------------------------------
# 9. environments
# ------------------------------------------------------------------------------------------------------------------
bad_numbers = st.sampled_from([math.nan, math.inf, -math.inf])


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(where=st.integers(0, 1), value=bad_numbers)
def test_point_reach_rejects_non_finite_actions_and_stays_finite(where: int, value: float) -> None:
    env = gym.make("ddpgfd/PointReach-v0", action_dims=2, disable_env_checker=True)
    env.reset(seed=0)
    action = np.zeros(2)
    action[where] = value
    with pytest.raises(ValueError, match="action must be 2 finite numbers in \\[-1, 1\\]"):
        env.step(action)
    obs, *_ = env.step(np.zeros(2))
    assert all(np.isfinite(v).all() for v in obs.values())


@pytest.mark.parametrize("env_id", ["ddpgfd/PointReach-v0", "ddpgfd/KukaPickAndPlace-v0"])
def test_complex_actions_are_rejected(env_id: str) -> None:
    env = gym.make(env_id, action_dims=4, disable_env_checker=True)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be 4 finite numbers"):
        env.step(np.array([0.1 + 0.5j, 0, 0, 0]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env.step(np.zeros(4))
    env.close()


def test_a_closed_kuka_env_says_so() -> None:
    env = gym.make("ddpgfd/KukaPickAndPlace-v0", action_dims=4, disable_env_checker=True)
    env.reset(seed=0)
    env.close()
    for call in (lambda: env.reset(seed=0), lambda: env.step(np.zeros(4))):
        with pytest.raises(RuntimeError, match="^this KukaGoalEnv is closed; make a new one"):
            call()
    env.close()  # closing twice is fine


# ------------------------------------------------------------------------------------------------------------------
# 10. widgets
# ------------------------------------------------------------------------------------------------------------------
def test_widgets_answer_a_string_with_one_sentence(capsys) -> None:
    from ddpgfd_core import book
    from ddpgfd_core.envs.toy import collect_demos
    from ddpgfd_core.algo.replay import episode_from_demo

    episodes = [episode_from_demo(d) for d in collect_demos(4, 0, {"action_dims": 2})]
    demos, agent_eps = episodes[:2], episodes[2:]
    # each control is named by the label the reader sees on screen (issue 17), not by its argument name
    cases = [(book.ddpg_widget(), "steps", "env steps"), (book.demo_reward_widget(), "steps", "env steps"),
             (book.sampling_widget(demos, agent_eps), "seed", "seed"),
             (book.ddpg_widget(), "lr_actor", "actor learning rate")]
    for widget, name, label in cases:
        kwargs = {c._kwarg: c.value for c in widget.kwargs_widgets}
        kwargs[name] = "ten"
        capsys.readouterr()
        widget.f(**kwargs)
        printed = capsys.readouterr().out.strip()
        assert printed.startswith(f"Not run: {label} = 'ten' is not allowed") and "\n" not in printed, printed


def test_a_batch_larger_than_the_buffer_warns_that_nothing_trained(tmp_path: Path) -> None:
    cfg = make_config("her", task="point_reach", obs="state", steps=40, seed=0, **{**TINY, "batch_size": 5000})
    with pytest.warns(UserWarning, match=r"batch_size=5000 is more than the \d+ transitions stored, so this run "
                                         r"made no gradient update"):
        summary = Trainer(cfg, tmp_path / "run").run()
    assert summary["updates"] == 0


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGHUP])
def test_a_stop_signal_while_recording_demos_keeps_the_episodes_so_far(tmp_path: Path, signum: int) -> None:
    from ddpgfd_core.run.demos import MAX_DEMO_EPISODES, load_demos

    out, log = tmp_path / "demos.npz", tmp_path / "stderr.txt"
    with open(log, "w") as err:
        proc = subprocess.Popen([sys.executable, "-m", "ddpgfd_core", "demos", "--task", "pick_and_place",
                                 "--episodes", "5000", "--seed", "0", "--out", str(out)], stdout=subprocess.PIPE,
                                stderr=err, text=True, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)},
                                preexec_fn=default_signal_handlers)
        wait_for(lambda: "episode 3/5000" in log.read_text(), "three recorded episodes")
        proc.send_signal(signum)
        stdout, _ = proc.communicate(timeout=60)
    name = signal.Signals(signum).name
    assert proc.returncode == 128 + signum
    assert f"error: interrupted by {name} after" in log.read_text() and "Traceback" not in log.read_text()
    demos = load_demos(str(out))
    assert 3 <= len(demos.episodes) < 5000 and demos.meta["requested_episodes"] == 5000
    assert json.loads(stdout)["episodes"] == len(demos.episodes)
    code = subprocess.run([sys.executable, "-m", "ddpgfd_core", "demos", "--task", "pick_and_place", "--episodes",
                           str(MAX_DEMO_EPISODES + 1), "--seed", "0", "--out", str(tmp_path / "big.npz")],
                          capture_output=True, text=True, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert code.returncode == 2 and f"at most {MAX_DEMO_EPISODES:,} episodes" in code.stderr
    assert "Traceback" not in code.stderr and not (tmp_path / "big.npz").exists()


def test_a_killed_demo_recording_keeps_a_valid_file_and_resumes_to_the_uninterrupted_one(tmp_path: Path) -> None:
    from ddpgfd_core.run.demos import content_sha256, load_demos

    def demos_argv(out: Path, *extra: str, seed: int = 4) -> list[str]:
        return [sys.executable, "-m", "ddpgfd_core", "demos", "--task", "pick_and_place", "--episodes", "6",
                "--seed", str(seed), "--out", str(out), *extra]

    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out, log = tmp_path / "killed.npz", tmp_path / "stderr.txt"
    with open(log, "w") as err:
        proc = subprocess.Popen(demos_argv(out, "--save-seconds", "0"), stdout=subprocess.DEVNULL, stderr=err,
                                cwd=ROOT, env=env)
        wait_for(lambda: "episode 3/6" in log.read_text() and out.exists(), "three recorded episodes")
        proc.kill()  # SIGKILL: no handler runs
        proc.wait(timeout=60)
    partial = load_demos(str(out))
    assert 1 <= len(partial.episodes) < 6 and partial.meta["requested_episodes"] == 6
    resumed = subprocess.run(demos_argv(out, "--resume", "--quiet"), capture_output=True, text=True, cwd=ROOT, env=env)
    assert resumed.returncode == 0, resumed.stderr
    whole = subprocess.run(demos_argv(tmp_path / "whole.npz", "--quiet"), capture_output=True, text=True, cwd=ROOT,
                           env=env)
    assert whole.returncode == 0, whole.stderr
    with np.load(out) as a, np.load(tmp_path / "whole.npz") as b:
        assert str(a["content_sha256"]) == str(b["content_sha256"])
    assert load_demos(str(out)).meta == {"seed": 4, "episodes": 6}
    other_seed = subprocess.run(demos_argv(out, "--resume", seed=5), capture_output=True, text=True, cwd=ROOT, env=env)
    assert other_seed.returncode == 2 and "recorded with seed 4, not 5" in other_seed.stderr
    assert "Traceback" not in other_seed.stderr
    missing = subprocess.run(demos_argv(tmp_path / "none.npz", "--resume"), capture_output=True, text=True, cwd=ROOT,
                             env=env)
    assert missing.returncode == 2 and "which does not exist" in missing.stderr


def test_the_demo_save_schedule_waits_ten_times_the_last_write() -> None:
    from ddpgfd_core.run.demos import SaveSchedule

    now = [0.0]
    schedule = SaveSchedule(60.0, clock=lambda: now[0])
    now[0] = 59.0
    assert not schedule.due()
    now[0] = 60.0
    assert schedule.due()
    schedule.wrote(started=52.0)  # a write of 8 s: the next is due 80 s later, not 60
    now[0] = 139.0
    assert not schedule.due()
    now[0] = 140.0
    assert schedule.due()
    with pytest.raises(ValueError, match="seconds=-1 is not allowed"):
        SaveSchedule(-1)


def test_a_sweep_stopped_while_its_worker_starts_logs_interrupted_not_failed(tmp_path: Path) -> None:
    sweep, root, run = start_long_sweep(tmp_path)
    wait_for(lambda: (run / ".sweep.lock").exists(), "the worker to take its run's lock")  # before any checkpoint
    sweep.send_signal(signal.SIGTERM)
    _, err = sweep.communicate(timeout=60)
    assert sweep.returncode == 128 + signal.SIGTERM and "Traceback" not in err, err
    log = [json.loads(x) for x in (root / "sweep_log.jsonl").read_text().splitlines()]
    assert [r["action"] for r in log] == ["interrupted"] and "failed" not in err
