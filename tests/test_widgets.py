"""The book's widgets without a browser: their text form, the history of presses, and errors in the label's words.

``tests/browser/test_widgets_in_browser.py`` drives the same widgets in JupyterLab in a real browser.
"""

from __future__ import annotations

import numpy as np
import pytest

from ddpgfd_core import book
from ddpgfd_core.book import widgets

VIEW = "application/vnd.jupyter.widget-view+json"


@pytest.fixture(scope="module")
def all_widgets(tiny_buffer_episodes):
    return {"ddpg": book.ddpg_widget(), "sampling": book.sampling_widget(*tiny_buffer_episodes),
            "demo_reward": book.demo_reward_widget()}


def fake_result(steps: int = 100, success: float = 0.5) -> book.RunResult:
    return book.RunResult(config=None, seconds=1.0, trainer=None, metrics=[
        {"kind": "eval", "env_steps": steps // 2, "success_rate": 0.0, "q_mean": -0.1},
        {"kind": "eval", "env_steps": steps, "success_rate": success, "q_mean": -0.2}])


# ------------------------------------------------------------------------------------- the text form of a widget
@pytest.mark.parametrize("name", ["ddpg", "sampling", "demo_reward"])
def test_text_form_is_the_note_and_the_view_is_kept(all_widgets, name):
    from IPython.core.formatters import DisplayFormatter

    w = all_widgets[name]
    data, _ = DisplayFormatter().format(w)  # what a cell ending in the widget stores as its execute_result
    assert data["text/plain"] == widgets.NOTE
    assert data[VIEW]["model_id"] == w.model_id and data[VIEW]["version_major"] == 2
    assert "interactive(" not in data["text/plain"]


def test_the_note_is_one_line_that_says_what_to_do():
    assert "\n" not in widgets.NOTE and "run the cells above" in widgets.NOTE


# ----------------------------------------------------------------------------------------- history of presses
def test_labels_name_the_settings_that_differ():
    defaults = {"lr_actor": 1e-3, "tau": 0.01, "q_filter": True, "seed": 0}
    runs = [dict(defaults), {**defaults, "tau": 0.05}, {**defaults, "lr_actor": 1e-4, "q_filter": False}]
    assert widgets.differing_labels(runs, defaults) == [
        "lr_actor=0.001, tau=0.01, q_filter=on", "lr_actor=0.001, tau=0.05, q_filter=on",
        "lr_actor=0.0001, tau=0.01, q_filter=off"]
    # one run, or runs that all agree: what differs from the defaults
    assert widgets.differing_labels([{**defaults, "seed": 3}], defaults) == ["seed=3"]
    assert widgets.differing_labels([defaults, defaults], defaults) == ["default settings"] * 2
    assert widgets.format_value(1e-5) == "1e-05" and widgets.format_value(3000) == "3000"


def test_history_keeps_numbers_drops_the_oldest_and_clears():
    h = widgets.RunHistory({"tau": 0.01}, max_runs=3)
    for i, tau in enumerate([0.01, 0.02, 0.03, 0.04], start=1):
        assert h.add({"tau": tau}, f"result {i}") == i
    assert len(h) == 3
    assert h.labelled() == [(2, "run 2: tau=0.02", "result 2"), (3, "run 3: tau=0.03", "result 3"),
                            (4, "run 4: tau=0.04", "result 4")]
    # a run in progress is drawn with the kept ones, and the total stays within max_runs
    live = h.labelled({"tau": 0.04}, "running")
    assert [n for n, _, _ in live] == [3, 4, 5] and live[-1][1:] == ("run 5: tau=0.04", "running")
    assert h.clear() == 3 and len(h) == 0 and h.labelled() == []
    assert h.add({"tau": 0.5}, "after clear") == 1
    assert h.labelled() == [(1, "run 1: tau=0.5", "after clear")]


def test_live_curve_overlays_the_history(monkeypatch):
    import matplotlib.pyplot as plt

    drawn = []

    def spy(runs, keys, title="", colors=None):
        drawn.append(([label for label, _ in runs], list(colors), title))
        return plt.figure()

    monkeypatch.setattr(widgets, "plot_runs", spy)
    h = widgets.RunHistory({"tau": 0.01, "seed": 0})
    h.add({"tau": 0.01, "seed": 0}, fake_result())
    h.add({"tau": 0.05, "seed": 0}, fake_result())
    live = widgets.LiveCurve(("success_rate", "q_mean"), "DDPG", h, {"tau": 0.05, "seed": 1})
    live(fake_result(60))
    live(fake_result(100), final=True)
    assert drawn[-1][0] == ["run 1: tau=0.01, seed=0", "run 2: tau=0.05, seed=0", "run 3: tau=0.05, seed=1"]
    assert drawn[-1][1] == ["C0", "C1", "C2"]
    assert "live: 60 env steps" in drawn[0][2] and "done: 100 env steps" in drawn[1][2]


def test_plot_runs_draws_one_legend_entry_per_run_with_earlier_ones_faded():
    import matplotlib.pyplot as plt

    fig = book.plot_runs([("run 1: tau=0.01", fake_result()), ("run 2: tau=0.05", fake_result(success=1.0))],
                         ("success_rate", "q_mean"), title="t")
    try:
        assert [t.get_text() for t in fig.legends[0].get_texts()] == ["run 1: tau=0.01", "run 2: tau=0.05"]
        first, last = fig.axes[0].get_lines()
        assert first.get_alpha() < last.get_alpha() == 1.0 and first.get_linewidth() < last.get_linewidth()
    finally:
        plt.close(fig)
    with pytest.raises(ValueError, match=r"runs=\[\] is not allowed"):
        book.plot_runs([])


def test_each_press_adds_a_run_and_the_clear_button_empties_the_history(all_widgets, capsys):
    w = all_widgets["sampling"]
    assert w.clear_button.description == "Clear bars" and any(w.clear_button in getattr(c, "children", ())
                                                               for c in w.children)
    w.clear_button.click()
    w.f(alpha=0.8, eps_demo=0.1, td_sq_demo=0.01, td_sq_agent=0.01, seed=0)
    w.f(alpha=0.2, eps_demo=0.1, td_sq_demo=0.01, td_sq_agent=0.01, seed=0)
    w.f(alpha=-1.0, eps_demo=0.1, td_sq_demo=0.01, td_sq_agent=0.01, seed=0)  # rejected: not added
    assert [label for _, label, _ in w.history.labelled()] == ["run 1: alpha=0.8", "run 2: alpha=0.2"]
    out = capsys.readouterr().out
    assert "run 1: demo share exact" in out and "run 2: demo share exact" in out
    w.clear_button.click()
    assert len(w.history) == 0
    assert "Cleared 2 earlier runs" in capsys.readouterr().out  # (in its output area, in a kernel)
    assert all_widgets["ddpg"].clear_button.description == "Clear curves"


def test_two_presses_of_the_training_widget_give_two_curves():
    import matplotlib.pyplot as plt

    w = book.ddpg_widget()
    for tau in (0.01, 0.05):
        w.f(lr_actor=1e-3, lr_critic=1e-3, tau=tau, noise_sigma=0.2, steps=100, seed=0)
        plt.close("all")
    assert isinstance(w.last, book.RunResult) and w.last.config.agent.tau == 0.05
    assert [label for _, label, _ in w.history.labelled()] == ["run 1: tau=0.01", "run 2: tau=0.05"]


# --------------------------------------------------------------------------------- errors in the label's words
BAD = [
    ("ddpg", "lr_actor", -1.0), ("ddpg", "lr_critic", 0.0), ("ddpg", "tau", 0.0), ("ddpg", "noise_sigma", -0.5),
    ("ddpg", "steps", 0), ("ddpg", "seed", -1),
    ("sampling", "alpha", 1.5), ("sampling", "eps_demo", -0.1), ("sampling", "td_sq_demo", -1.0),
    ("sampling", "td_sq_agent", -1.0), ("sampling", "seed", -1),
    ("demo_reward", "demo_reward", "last_only"), ("demo_reward", "lambda_bc", -1.0),
    ("demo_reward", "q_filter", "yes"), ("demo_reward", "steps", 0), ("demo_reward", "seed", -1),
]


@pytest.mark.parametrize("name,arg,value", BAD, ids=[f"{n}-{a}" for n, a, _ in BAD])
def test_a_bad_value_is_named_by_its_label_in_one_line(all_widgets, capsys, name, arg, value):
    w = all_widgets[name]
    kwargs = {c._kwarg: c.value for c in w.kwargs_widgets}  # the values on screen, then one bad one
    label = next(c.description for c in w.kwargs_widgets if c._kwarg == arg)
    kwargs[arg] = value
    runs = len(w.history)
    w.f(**kwargs)
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines == [f"Not run: {label} = {value!r} is not allowed; " + lines[0].split("is not allowed; ")[1]]
    assert f"{arg}=" not in lines[0] and len(w.history) == runs


def test_in_label_words_replaces_whole_names_only():
    labels = {"eps": "eps", "eps_demo": "eps_D (demo bonus)", "tau": "tau (target update rate)"}
    assert widgets.in_label_words("eps_demo=-0.1 is not allowed; use a number >= 0.", labels) == \
        "eps_D (demo bonus) = -0.1 is not allowed; use a number >= 0."
    assert widgets.in_label_words("agent.tau=2 and eps=0", labels) == "agent.tau=2 and eps = 0"
    assert widgets.in_label_words("no names here", {}) == "no names here"
