"""Command-line parsing that needs no simulator, and what a command prints on stdout."""

import json

import pytest

from ddpgfd_core.cli import build_parser, parse_overrides


def test_overrides_are_read_as_json_or_strings() -> None:
    assert parse_overrides(["batch_size=128", "demo_reward=sparse_last", "bf16=true", "lr_actor=1e-4"]) == {
        "batch_size": 128, "demo_reward": "sparse_last", "bf16": True, "lr_actor": 1e-4}
    with pytest.raises(ValueError, match="--set takes key=value, got 'batch_size'"):
        parse_overrides(["batch_size"])


def test_train_parser_collects_repeated_sets() -> None:
    args = build_parser().parse_args(["train", "--task", "point_reach", "--steps", "10", "--seed", "0", "--out", "x",
                                      "--set", "batch_size=8", "--set", "obs_hidden=16"])
    assert args.set == ["batch_size=8", "obs_hidden=16"] and args.method == "ours"


def test_bad_override_name_is_one_sentence(tmp_path) -> None:
    from ddpgfd_core.cli import main

    code = main(["train", "--task", "point_reach", "--steps", "10", "--seed", "0", "--out", str(tmp_path / "r"),
                 "--set", "no_such_field=1"])
    assert code == 2


def test_one_default_for_obs_and_action_dims(tmp_path):
    """``train`` without ``--obs`` builds what ``make_config`` builds, and a bare Kuka env has the configs' 5-D
    actions (issue 16: the defaults used to disagree)."""
    import gymnasium as gym
    import json

    from ddpgfd_core.cli import main
    from ddpgfd_core.presets import make_config
    from ddpgfd_core.envs import KUKA_ENV_IDS

    out = tmp_path / "run"
    assert main(["train", "--task", "point_reach", "--method", "ours", "--steps", "20", "--seed", "0", "--out",
                 str(out), "--set", "action_dims=2", "--set", "progress=false", "--set", "pretrain_steps=2",
                 "--set", "demo_episodes=2", "--set", "eval_every=20", "--set", "eval_episodes=1",
                 "--set", "actor_hidden=[8]", "--set", "critic_hidden=[8]"]) == 0
    assert json.loads((out / "config.json").read_text())["env"]["obs"] == make_config("ours").env.obs == "state"
    env = gym.make(KUKA_ENV_IDS["pick_and_place"])
    assert env.action_space.shape == (make_config("ours").env.action_dims,) == (5,)
    env.close()


def test_a_commands_json_is_the_whole_of_its_stdout():
    """pybullet's connect line goes to stderr, so ``eval ... | jq`` reads one JSON object."""
    import subprocess
    import sys

    policy = "data/checkpoints/pick_and_place_ours_state_wholebuffer_s0.pt"
    out = subprocess.run([sys.executable, "-m", "ddpgfd_core", "eval", "--checkpoint", policy, "--episodes", "1",
                          "--seed", "0"], capture_output=True, text=True, check=True,
                         cwd=__import__("pathlib").Path(__file__).resolve().parents[1])
    record = json.loads(out.stdout)
    assert record["episodes"] == 1 and "argv[0]=" in out.stderr


def test_the_book_command_checks_its_size_and_folder_before_any_kernel(tmp_path, monkeypatch, capsys):
    import os
    import time

    from ddpgfd_core import book
    from ddpgfd_core.cli import main

    started = []
    monkeypatch.setattr(book, "execute_notebooks", lambda *a, **k: started.append(a) or [])
    monkeypatch.setenv("DDPGFD_SIZE", "nonsense")
    t = time.perf_counter()
    assert main(["book", "--headless", "--out", str(tmp_path / "out")]) == 2
    assert time.perf_counter() - t < 5 and not started
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "DDPGFD_SIZE='nonsense' is not a run size" in err[0] and "\x1b[" not in err[0]
    monkeypatch.delenv("DDPGFD_SIZE")
    locked = tmp_path / "locked"
    locked.mkdir()
    os.chmod(locked, 0o500)
    try:
        if os.access(locked, os.W_OK):  # root writes anywhere: a file where a folder should be instead
            locked = tmp_path / "a_file"
            locked.write_text("x")
        assert main(["book", "--headless", "--out", str(locked)]) == 2 and not started
        assert "cannot be written" in capsys.readouterr().err
    finally:
        os.chmod(tmp_path / "locked", 0o700)


def test_the_book_command_executes_only_the_chapters_named(tmp_path, monkeypatch, capsys):
    import os

    from ddpgfd_core.book import runtime
    from ddpgfd_core.cli import main

    ran = []
    monkeypatch.setattr(runtime, "execute_notebooks", lambda paths, out_dir, size: ran.append(
        [os.path.basename(p) for p in paths]) or [{"notebook": os.path.basename(p), "status": "ok", "seconds": 0.0}
                                                  for p in paths])
    assert main(["book", "--headless", "--size", "quick", "--out", str(tmp_path), "--chapters", "10", "08"]) == 0
    assert ran == [["08_detection_loss.ipynb", "10_reading_results.ipynb"]]  # book order, whatever the order given
    assert "10_reading_results.ipynb: ok" in capsys.readouterr().out
    assert main(["book", "--headless", "--size", "quick", "--out", str(tmp_path), "--chapters", "08", "99"]) == 2
    assert len(ran) == 1 and "--chapters 99 is not allowed; use chapter numbers or names" in capsys.readouterr().err


def test_the_demos_help_states_the_episode_bound_the_library_enforces():
    from ddpgfd_core.run.demos import MAX_DEMO_EPISODES

    sub = next(a for a in build_parser()._actions if a.dest == "command" or a.__class__.__name__ == "_SubParsersAction")
    demos = sub.choices["demos"]
    help_text = next(a.help for a in demos._actions if a.dest == "episodes")
    assert f"at most {MAX_DEMO_EPISODES:,}" in help_text


# ------------------------------------------------------------------------------------------------------------------
# the command as an installed program: light to start, versioned, and honest outside a clone
# ------------------------------------------------------------------------------------------------------------------
def _python(code: str, cwd=None) -> str:
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=cwd or root,
                          env={**os.environ, "PYTHONPATH": str(root)})
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_help_builds_every_parser_without_torch_numpy_or_gymnasium() -> None:
    """``ddpgfd --help`` must start in a fraction of a second: it imports none of the heavy libraries."""
    out = _python("import sys\nfrom ddpgfd_core.cli import build_parser\nbuild_parser().format_help()\n"
                  "print(sorted(m for m in ('torch', 'numpy', 'gymnasium', 'pybullet', 'scipy', 'matplotlib') "
                  "if m in sys.modules))")
    assert out.strip() == "[]"


def test_version_is_the_installed_distributions_and_help_names_methods_and_tasks(capsys) -> None:
    import tomllib
    from importlib.metadata import version
    from pathlib import Path

    from ddpgfd_core.cli import main
    from ddpgfd_core.presets import METHODS
    from ddpgfd_core.envs import KUKA_ENV_IDS

    pyproject = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"ddpgfd-core {pyproject['project']['version']}" == \
        f"ddpgfd-core {version('ddpgfd-core')}"
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert all(m in text for m in METHODS) and all(t in text for t in KUKA_ENV_IDS) and "+ABLATION" in text


def test_gymnasium_finds_the_envs_with_or_without_our_import_first() -> None:
    out = _python("import gymnasium as gym\nprint(gym.make('ddpgfd_core:ddpgfd/PointReach-v0').spec.id)\n"
                  "import ddpgfd_core\nprint('ddpgfd/KukaStack-v0' in gym.registry)")
    assert out.split() == ["ddpgfd/PointReach-v0", "True"]
    out = _python("import ddpgfd_core, sys\nprint('gymnasium' in sys.modules)\nimport gymnasium as gym\n"
                  "print(gym.make('ddpgfd/PointReach-v0').spec.id, 'ddpgfd/KukaPickAndPlace-v0' in gym.registry)")
    assert out.split() == ["False", "ddpgfd/PointReach-v0", "True"]


def test_the_book_outside_a_clone_or_without_its_extras_is_one_sentence(tmp_path, monkeypatch, capsys) -> None:
    import importlib.util

    from ddpgfd_core.book import runtime
    from ddpgfd_core.cli import main

    monkeypatch.setattr(runtime, "ROOT", str(tmp_path))  # as in site-packages: no notebooks/ beside the package
    assert main(["book", "--headless", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: the book's chapters and data are not part of the installed package; clone") and \
        err.count("\n") == 0 and not (tmp_path / "out").exists()
    monkeypatch.undo()
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "nbclient" else real(name, *a))
    assert main(["book", "--headless", "--out", str(tmp_path / "out")]) == 2
    assert "the book needs nbclient, which is not installed; install the book's extras with pip install " \
           "'ddpgfd-core[book]'" in capsys.readouterr().err


def test_a_run_without_the_shipped_demos_says_how_to_get_them(tmp_path, monkeypatch) -> None:
    from ddpgfd_core.run import build
    from ddpgfd_core.presets import make_config
    from ddpgfd_core.run.demos import DemoFileError

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(build, "default_demo_path", lambda task, dims: build.Path("data/demos") / f"{task}_{dims}d.npz")
    with pytest.raises(DemoFileError, match=r"the shipped demo file 'data/demos/stack_5d\.npz' is not in the current "
                                            r"folder or beside the package; run from a clone .* ddpgfd demos --task "
                                            r"stack --action-dims 5"):
        build.load_demo_episodes(make_config("ours", task="stack", obs="state"))


def test_a_stream_whose_reader_is_gone_swallows_the_write_and_goes_to_dev_null() -> None:
    import errno
    import io
    import os

    from ddpgfd_core.cli import _OutlivesItsReader

    read_end, write_end = os.pipe()
    os.close(read_end)  # the terminal closed
    raw = io.TextIOWrapper(os.fdopen(write_end, "wb", buffering=0), write_through=True)
    stream = _OutlivesItsReader(raw)
    assert stream.write("interrupted by SIGHUP\n") == len("interrupted by SIGHUP\n")  # EPIPE: swallowed
    stream.flush()
    assert os.path.samestat(os.fstat(raw.fileno()), os.stat(os.devnull))  # the descriptor now points at /dev/null
    assert stream.write("more\n") == 5 and stream.fileno() == raw.fileno()

    class Full(io.StringIO):
        def write(self, text: str) -> int:
            raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(OSError, match="No space left"):  # other write errors are not hidden
        _OutlivesItsReader(Full()).write("x")
    raw.close()
