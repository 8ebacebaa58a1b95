"""The book's chapters: committed outputs, structure, the quick size under nbval, widgets and book helpers.

The chapters themselves are executed by nbval in the same pytest run (``testpaths`` includes ``notebooks/``,
``addopts`` has ``--nbval-lax``); the tests here check what nbval cannot: that the committed copies are clean
class-size runs executed top to bottom, that the kernels nbval starts really run the quick size, and that the
widgets behind the training cells report bad values in one sentence.
"""

from __future__ import annotations

import os
import re
import sys
import tomllib
from queue import Empty

import nbformat
import numpy as np
import pytest

from ddpgfd_core import book

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NOTEBOOKS = os.path.join(ROOT, "notebooks")
CHAPTERS = [
    "00_setup_and_tour",
    "01_mdp_and_sparse_reward",
    "02_ddpg_basics",
    "03_demonstrations_and_prioritized_replay",
    "04_demo_reward_relabelling",
    "05_bc_loss_and_q_filter",
    "06_pick_and_place_and_stacking",
    "07_4d_vs_5d_grasping",
    "08_detection_loss",
    "09_baselines_her_aac_rainbow",
    "10_reading_results",  # 05-09 are listed before it as they are written (the book's order is the numbers')
]
MAX_BYTES = 1_500_000
ENDINGS = ("You should now be able to explain", "Exercises", "Where the book differs from the paper")


def load(name: str) -> nbformat.NotebookNode:
    return nbformat.read(os.path.join(NOTEBOOKS, f"{name}.ipynb"), as_version=4)


def code_cells(nb: nbformat.NotebookNode) -> list[nbformat.NotebookNode]:
    return [c for c in nb.cells if c.cell_type == "code"]


def tags(cell: nbformat.NotebookNode) -> list[str]:
    return list(cell.get("metadata", {}).get("tags", []))


def stream_text(cell: nbformat.NotebookNode, name: str = "stdout") -> str:
    return "".join(o.get("text", "") for o in cell.outputs if o.output_type == "stream" and o.name == name)


def test_the_chapters_are_the_ones_the_book_lists():
    names = [os.path.splitext(os.path.basename(p))[0] for p in book.notebook_paths()]
    assert names[: len(CHAPTERS)] == CHAPTERS


@pytest.mark.parametrize("name", CHAPTERS)
def test_committed_copy_is_a_clean_class_run_top_to_bottom(name):
    path = os.path.join(NOTEBOOKS, f"{name}.ipynb")
    nb = load(name)
    nbformat.validate(nb)
    cells = code_cells(nb)
    # one kernel, every cell once, in order: execution counts 1, 2, ..., n
    assert [c.execution_count for c in cells] == list(range(1, len(cells) + 1))
    errors = [(i, o.get("ename"), o.get("evalue")) for i, c in enumerate(cells) for o in c.outputs
              if o.output_type == "error"]
    assert not errors, f"error outputs in {name}: {errors}"
    for i, c in enumerate(cells):
        assert "Traceback" not in stream_text(c, "stderr"), f"a traceback on stderr in code cell {i} of {name}"
        assert "Not run:" not in stream_text(c), f"a rejected value in code cell {i} of {name}"
    size_cell = next(c for c in cells if "run-size" in tags(c))
    assert "run size: class" in stream_text(size_cell), "the committed copy must be a class-size run"
    assert os.path.getsize(path) < MAX_BYTES, f"{name} is {os.path.getsize(path)} bytes; keep figures small"
    for c in cells:
        for o in c.outputs:
            kinds = set(o.get("data", {}))
            assert not kinds & {"image/svg+xml", "application/pdf"}, "figures are committed as PNG only"
            if "application/vnd.jupyter.widget-view+json" in kinds:  # what an untrusted clone shows before it runs
                from ddpgfd_core.book import widgets

                assert "".join(o["data"]["text/plain"]) == widgets.NOTE, f"a stored widget of {name} shows raw text"


@pytest.mark.parametrize("name", CHAPTERS)
def test_chapter_structure(name):
    nb = load(name)
    cells = code_cells(nb)
    assert "run-size" in tags(cells[0]) and "book.setup()" in cells[0].source, "the first cell is the setup cell"
    checked = [c for c in cells if "# NBVAL_CHECK_OUTPUT" in c.source]
    assert checked, f"{name} has no cell whose output nbval compares"
    assert all(c.outputs for c in checked), "a checked cell must have a committed output to compare with"
    for i, c in enumerate(cells):
        if re.search(r"\b(widgets|book)\.\w+_widget\(", c.source):  # chapters from 05 build theirs in book
            assert "nbval-ignore-output" in tags(c), f"widget cell {i} of {name} must be tagged nbval-ignore-output"
            follower = cells[i + 1].source
            assert "book." in follower, f"the cell after widget cell {i} of {name} must call the same function"
        if "exercise" not in tags(c):
            assert not re.search(r"^\s*(def|class)\s", c.source, re.M), \
                f"code cell {i} of {name} defines a function or class: core code belongs in ddpgfd_core"
        assert "/work/" not in c.source and "/home/" not in c.source, "no machine-specific paths in a chapter"
    text = "\n".join(c.source for c in nb.cells if c.cell_type == "markdown")
    positions = [text.find(e) for e in ENDINGS]
    assert all(p >= 0 for p in positions), f"{name} lacks one of the closing sections {ENDINGS}"
    assert positions == sorted(positions), "closing sections: explain, then exercises, then the differences"
    assert any("exercise" in tags(c) for c in cells), f"{name} has no exercise cell"


def test_pytest_runs_the_notebooks_under_nbval_in_quick_size():
    with open(os.path.join(ROOT, "pyproject.toml"), "rb") as f:
        options = tomllib.load(f)["tool"]["pytest"]["ini_options"]
    assert "notebooks" in options["testpaths"]
    assert "--nbval-lax" in options["addopts"] and "--nbval-current-env" in options["addopts"]
    assert os.environ.get(book.ENV_VAR) == os.environ.get("DDPGFD_NBVAL_SIZE", "quick")  # set by conftest.py


def test_kernels_started_like_nbval_run_the_quick_size():
    """nbval's own kernel class, started the way nbval starts it, sees DDPGFD_SIZE=quick."""
    from nbval.kernel import CURRENT_ENV_KERNEL_NAME, RunningKernel

    kernel = RunningKernel(CURRENT_ENV_KERNEL_NAME, cwd=NOTEBOOKS)
    try:
        msg_id = kernel.execute_cell_input("from ddpgfd_core.book import run_size; print(run_size())")
        text = ""
        while True:
            try:
                msg = kernel.get_message(stream="iopub", timeout=60)
            except Empty:
                break
            if msg["parent_header"].get("msg_id") != msg_id:
                continue
            if msg["msg_type"] == "stream":
                text += msg["content"]["text"]
            if msg["msg_type"] == "error":
                pytest.fail(f"the kernel raised {msg['content']['ename']}: {msg['content']['evalue']}")
            if msg["msg_type"] == "status" and msg["content"]["execution_state"] == "idle":
                break
    finally:
        kernel.stop()
    assert text.strip() == os.environ.get("DDPGFD_NBVAL_SIZE", "quick")


# ---------------------------------------------------------------------------------------------------- widgets
def test_widgets_run_nothing_until_pressed_and_report_bad_values_in_one_line(capsys):
    from ddpgfd_core.book import widgets

    w = book.ddpg_widget()
    assert w.last is None and w.manual_button.description == "Train"
    w.f(lr_actor=-1.0, lr_critic=1e-3, tau=0.01, noise_sigma=0.2, steps=100, seed=0)
    w.f(lr_actor=1e-3, lr_critic=1e-3, tau=0.0, noise_sigma=0.2, steps=100, seed=0)
    w4 = book.demo_reward_widget()
    w4.f(demo_reward="last_only", lambda_bc=5.0, q_filter=True, steps=100, seed=0)
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines == [
        "Not run: actor learning rate = -1.0 is not allowed; use a number in (0.0, 1.0).",
        "Not run: tau (target update rate) = 0.0 is not allowed; use a number in (0.0, 1.0].",
        "Not run: demo reward = 'last_only' is not allowed; use one of 'all_ones', 'sparse_last', 'env', "
        "'sparse_cut'.",
    ]
    assert w.last is None and w4.last is None


def test_sampling_widget_rejects_bad_values(capsys, tiny_buffer_episodes):
    from ddpgfd_core.book import widgets

    demos, agent = tiny_buffer_episodes
    w = book.sampling_widget(demos, agent)
    w.f(alpha=0.5, eps_demo=-0.1, td_sq_demo=0.01, td_sq_agent=0.01, seed=0)
    assert capsys.readouterr().out.strip() == "Not run: eps_D (demo bonus) = -0.1 is not allowed; use a number >= 0."


def test_live_curve_draws_a_run_result():
    from ddpgfd_core.book import widgets

    result = book.RunResult(config=book.ddpg_config(steps=100), seconds=1.0, trainer=None, metrics=[
        {"kind": "eval", "env_steps": 50, "success_rate": 0.0},
        {"kind": "eval", "env_steps": 100, "success_rate": 0.5, "q_mean": 0.1}])
    live = widgets.LiveCurve(("success_rate", "q_mean"))
    live(result)  # draws into its Output widget without raising
    x, y = result.curve("q_mean")
    assert x.tolist() == [50, 100] and np.isnan(y[0]) and y[1] == 0.1


# ---------------------------------------------------------------------------------------------- book helpers


def test_sampling_shares_match_the_formula(tiny_buffer_episodes):
    demos, agent = tiny_buffer_episodes  # 8 demo and 24 agent transitions
    uniform = book.sampling_shares(demos, agent, alpha=0.0, eps_demo=1.0, batches=100, seed=0)
    assert uniform["uniform"] == uniform["exact"] == 0.25
    # every delta^2 = 0 (means 0): p = eps (+ eps_D); exact share = 8 (eps + eps_D) / (8 (eps + eps_D) + 24 eps)
    share = book.sampling_shares(demos, agent, alpha=1.0, eps_demo=0.02, td_sq_demo=0.0, td_sq_agent=0.0,
                                 eps=0.01, batches=400, seed=1)
    assert share["exact"] == pytest.approx(8 * 0.03 / (8 * 0.03 + 24 * 0.01))
    assert share["measured"] == pytest.approx(share["exact"], abs=0.02)
    with pytest.raises(ValueError, match=r"alpha=1.5 is not allowed; use a number in \[0, 1\]"):
        book.sampling_shares(demos, agent, alpha=1.5, eps_demo=0.1)


def test_visits_in_order_and_fraction_within():
    reach = lambda ag, g: (np.linalg.norm(ag - g, axis=-1) < 0.1).astype(np.float32)  # noqa: E731
    path = np.array([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [0.5, 0.0]])
    assert book.visits_in_order(path, np.array([[1.0, 0.0]]), reach) == 2
    assert book.visits_in_order(path, np.array([[1.0, 0.0], [0.5, 0.0]]), reach) == 3  # in order: 1.0, then 0.5
    assert book.visits_in_order(path, np.array([[0.5, 1.0]]), reach) == np.inf
    first = np.array([1.0, 3.0, np.inf, 10.0])
    assert book.fraction_within(first, np.array([0, 3, 10])).tolist() == [0.0, 0.5, 0.75]


def test_sizes_and_values():
    assert book.by_size(1, 2, size="quick") == 1 and book.by_size(1, 2, size="full") == 2
    with pytest.raises(ValueError, match="size must be one of"):
        book.by_size(1, 2, size="huge")
    np.testing.assert_allclose(book.demo_value_if_terminal("sparse_last", 3, 0.5), [0.25, 0.5, 1.0])
    np.testing.assert_allclose(book.demo_value_if_terminal("all_ones", 3, 0.5), [1.75, 1.5, 1.0])
    assert book.discounted_return([0, 1, 1, 1], 0.9) == pytest.approx(2.439)
    np.testing.assert_allclose(book.sampling_probabilities([1, 3], 1.0), [0.25, 0.75])


def test_exercise_checkers(capsys):
    assert book.check_answer(None, 1.0) is None
    assert book.check_answer(2.45, 2.45) is True
    assert book.check_answer("two", 2.0) is False
    assert book.check_function(lambda r, g: 0.0, book.discounted_return, [([1], 0.9)], "f") is False
    assert book.check_function(lambda *a: book.discounted_return(*a), book.discounted_return, [([1, 0], 0.9)]) is True
    out = capsys.readouterr().out
    assert "No answer yet" in out and "Correct." in out and "Not yet." in out


def test_demo_reward_configs_are_the_presets():
    cfg = book.demo_reward_config("sparse_last", steps=100, seed=3)
    assert cfg.method == "ours" and cfg.replay.demo_reward == "sparse_last" and cfg.train.seed == 3
    ddpg = book.ddpg_config(steps=100)
    assert ddpg.method == "ddpg" and not ddpg.agent.twin_critics and ddpg.train.demo_episodes == 0
    with pytest.raises(ValueError, match="demo_reward='x' is not allowed"):
        book.demo_reward_config("x", steps=100)


def test_full_run_curves_read_the_learning_benchmark_files(tmp_path):
    import json

    assert book.full_run_curves(folder=str(tmp_path)) == []
    record = {"command": "python benchmarks/learning.py --task pick_and_place --method ours", "task": "pick_and_place",
              "method": "ours", "obs": "state", "final": {"0": {"env_steps": 20, "success_rate": 0.5, "finished": True}}}
    (tmp_path / "learning_pick_and_place_ours_state.json").write_text(json.dumps(record))
    (tmp_path / "learning_pick_and_place_ours_state.csv").write_text(
        "seed,env_steps,updates,wall_s,success_rate,return_mean,q_filter_pass,critic_loss\n"
        "0,10,5,1.0,0.0,0.0,,0.1\n0,20,10,2.0,0.5,3.0,0.4,0.2\n")
    runs = book.full_run_curves(methods=("ours", "rainbow_ddpg"), folder=str(tmp_path))
    assert [r["name"] for r in runs] == ["learning_pick_and_place_ours_state"]
    assert runs[0]["rows"][1]["success_rate"] == 0.5 and np.isnan(runs[0]["rows"][0]["q_filter_pass"])
    assert book.full_run_curves(methods=("her",), folder=str(tmp_path)) == []
    book.plot_full_runs(runs)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(pytest.main([__file__, "-q"]))
