"""The book's widget machinery: thin ``interact_manual`` wrappers that every chapter's widget is built from.

Every widget here runs nothing until its button is pressed (``ipywidgets.interactive`` with ``manual=True``), so
opening or executing a chapter never starts a training run by accident, and nbval executes the cell in
milliseconds. The function behind each button is an ordinary function of its chapter's module (``book.ddpg_widget`` in chapter
02's, ``book.detection_widget`` in chapter 08's); the cell after each widget calls that same function with small
arguments and checks the result, so the logic is tested headless. This module imports no chapter.

- A value the library rejects (a negative learning rate, an unknown rule) is reported in the widget's output area
  as one sentence starting with ``Not run:`` that names the control by the label shown on screen, never as a
  traceback.
- Each press adds a run to the widget's :class:`RunHistory`: training widgets draw every earlier run's curves,
  faded, under the new one (live, after every evaluation, in an ``Output`` widget), with a legend naming the
  settings in which the runs differ; a "Clear curves" button starts a new comparison.
- A saved chapter that has not been run in this session (a fresh clone is untrusted, so Jupyter shows a widget's
  text form) shows :data:`NOTE` instead of ``interactive(children=(FloatText(...``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import ipywidgets as W
from IPython.display import clear_output, display

from ddpgfd_core.book.figures import plot_run, plot_runs
from ddpgfd_core.book.runtime import RunResult

STYLE = {"description_width": "initial"}

NOTE = "Interactive widget: run the cells above, then this cell, to use it."
"""The text form of every book widget (what a notebook shows before the widget's cell has run)."""

MAX_RUNS = 8
"""How many presses a widget's history keeps (the oldest is dropped first)."""


class BookWidget(W.interactive):
    """An ``interactive`` whose text form is :data:`NOTE`; its widget view is unchanged."""

    def _repr_mimebundle_(self, **kwargs: Any) -> dict[str, Any] | None:
        data = super()._repr_mimebundle_(**kwargs)
        if data is not None:
            data["text/plain"] = NOTE
        return data


# ------------------------------------------------------------------------------------------------ run history
def format_value(value: Any) -> str:
    """A setting as a legend shows it: ``0.001``, ``1e-05``, ``3000``, ``on``/``off``, ``all_ones``."""
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def differing_labels(settings: Sequence[Mapping[str, Any]], defaults: Mapping[str, Any]) -> list[str]:
    """One label per run: the settings in which the runs differ (``"lr_actor=0.001, tau=0.05"``).

    Where all runs have the same settings (or there is one run), a run is labelled by the settings in which it
    differs from ``defaults``, or ``"default settings"``.
    """
    text = [{k: format_value(v) for k, v in s.items()} for s in settings]
    keys = [k for k in text[0] if len({t.get(k) for t in text}) > 1] if len(text) > 1 else []
    labels = []
    for t in text:
        shown = keys or [k for k, v in t.items() if k not in defaults or v != format_value(defaults[k])]
        labels.append(", ".join(f"{k}={t[k]}" for k in shown) or "default settings")
    return labels


@dataclass
class RunHistory:
    """The runs a widget has made, press after press, so that their curves can be drawn together.

    Runs are numbered from 1 (``clear`` starts again at 1); at most ``max_runs`` are kept, the oldest dropped first.
    """

    defaults: dict[str, Any]
    max_runs: int = MAX_RUNS
    runs: list[tuple[int, dict[str, Any], Any]] = field(default_factory=list)
    count: int = 0

    def __len__(self) -> int:
        return len(self.runs)

    def add(self, settings: Mapping[str, Any], result: Any) -> int:
        """Keep a finished run; returns its number."""
        self.count += 1
        self.runs.append((self.count, dict(settings), result))
        del self.runs[: max(len(self.runs) - self.max_runs, 0)]
        return self.count

    def clear(self) -> int:
        """Forget every run; returns how many were kept."""
        n = len(self.runs)
        self.runs.clear()
        self.count = 0
        return n

    def labelled(self, settings: Mapping[str, Any] | None = None, result: Any = None) -> list[tuple[int, str, Any]]:
        """(number, label, result) of every kept run, plus the run in progress (``settings``, ``result``) if given,
        labelled ``"run N: <settings that differ>"``."""
        runs = list(self.runs)
        if settings is not None:
            runs = runs[-(self.max_runs - 1):] if self.max_runs > 1 else []
            runs.append((self.count + 1, dict(settings), result))
        labels = differing_labels([s for _, s, _ in runs], self.defaults) if runs else []
        return [(n, f"run {n}: {label}", r) for (n, _, r), label in zip(runs, labels)]


def _color(number: int) -> str:
    return f"C{(number - 1) % 10}"


class LiveCurve:
    """A figure redrawn in its own ``Output`` widget each time it is called with a :class:`RunResult`.

    With a ``history``, the figure shows the history's runs (faded) and this run (``settings``) on top.
    """

    def __init__(self, keys: Sequence[str] = ("success_rate",), title: str = "", history: RunHistory | None = None,
                 settings: Mapping[str, Any] | None = None) -> None:
        self.keys, self.title = tuple(keys), title
        self.history, self.settings = history, dict(settings or {})
        self.out = W.Output()

    def show(self) -> LiveCurve:
        display(self.out)
        return self

    def __call__(self, result: RunResult, final: bool = False) -> None:
        import matplotlib.pyplot as plt

        step = result.metrics[-1].get("env_steps", 0) if result.metrics else 0
        state = "done" if final else "live"
        title = f"{self.title} ({state}: {step} env steps, {result.seconds:.0f} s)"
        if self.history is None:
            fig = plot_run(result, self.keys, title=title)
        else:
            runs = self.history.labelled(self.settings, result)
            fig = plot_runs([(label, r) for _, label, r in runs], self.keys, title=title,
                                 colors=[_color(n) for n, _, _ in runs])
        with self.out:
            clear_output(wait=True)
            display(fig)
        plt.close(fig)


# ------------------------------------------------------------------------------------------------ the wrapper
def train_live(train: Callable[[LiveCurve], RunResult], keys: Sequence[str], title: str, history: RunHistory,
               settings: Mapping[str, Any]) -> tuple[int, RunResult]:
    """One press of a training widget: ``train(live)`` with a :class:`LiveCurve` of ``keys`` redrawn after every
    evaluation over the history's earlier runs, then the final curves; the run is added to ``history``. Returns
    (its number, the result)."""
    live = LiveCurve(keys, title, history, settings).show()
    result = train(live)
    live(result, final=True)
    return history.add(settings, result), result


def run_line(number: int, result: RunResult, history: RunHistory, what: str = "") -> str:
    """The line a training widget prints after a press: "run N: <what>final success rate 0.85 after 12 s (2 curves
    drawn)"."""
    n = len(history)
    return (f"run {number}: {what}final success rate {result.metrics[-1]['success_rate']:.2f} after "
            f"{result.seconds:.0f} s ({n} curve{'s' if n > 1 else ''} drawn)")


def in_label_words(message: str, labels: Mapping[str, str]) -> str:
    """``message`` with every ``name=`` of a control replaced by the control's label: ``"lr_actor=-1.0 is not
    allowed"`` becomes ``"actor learning rate = -1.0 is not allowed"``."""
    names = sorted((n for n in labels if labels[n]), key=len, reverse=True)
    if not names:
        return message
    pattern = re.compile(r"(?<![\w.])(" + "|".join(map(re.escape, names)) + r")=")
    return pattern.sub(lambda m: f"{labels[m.group(1)]} = ", message)


def manual(fn: Callable[..., Any], description: str = "Run", history: RunHistory | None = None,
           clear_name: str = "Clear curves", **controls: Any) -> BookWidget:
    """``interact_manual(fn, **controls)`` as a widget to display; bad values give one line, not a traceback.

    The line names a control by its label (its ``description``), as the reader sees it. ``fn``'s return value is
    kept in ``widget.last`` (it is not displayed: ``fn`` shows what it wants itself). With a ``history``, a second
    button (``clear_name``) empties it; ``widget.clear_button`` is that button.
    """
    labels = {name: getattr(c, "description", "") for name, c in controls.items() if isinstance(c, W.Widget)}

    def guarded(**kwargs: Any) -> None:
        try:
            widget.last = fn(**kwargs)
        except ValueError as exc:  # ddpgfd_core's bad-input errors are one sentence each
            print(f"Not run: {in_label_words(str(exc), labels)}")
        except TypeError as exc:  # a value of the wrong kind that no check named
            print(f"Not run: a value has the wrong type ({in_label_words(str(exc), labels)}).")

    guarded.__name__ = getattr(fn, "__name__", "run")
    guarded.__doc__ = fn.__doc__
    widget = BookWidget(guarded, {"manual": True, "manual_name": description}, **controls)
    widget.last = None
    widget.history = history
    widget.clear_button = None
    if history is not None:
        def clear(_: Any = None) -> None:
            n = history.clear()
            with widget.out:
                clear_output()
                print(f"Cleared {n} earlier run{'' if n == 1 else 's'}; the next press starts a new comparison.")

        widget.clear_button = W.Button(description=clear_name, tooltip="forget the earlier runs drawn here")
        widget.clear_button.on_click(clear)
        *inputs, button, out = widget.children
        widget.children = (*inputs, W.HBox([button, widget.clear_button]), out)
    return widget


def float_box(value: float, description: str) -> W.FloatText:
    """A number field labelled ``description`` (the label a ``Not run:`` line names)."""
    return W.FloatText(value=value, description=description, style=STYLE)


def int_box(value: int, description: str) -> W.IntText:
    """A whole-number field labelled ``description``."""
    return W.IntText(value=value, description=description, style=STYLE)


def defaults(controls: Mapping[str, Any]) -> dict[str, Any]:
    """The controls' starting values, {name: value}: what a ``RunHistory`` compares each run's settings with."""
    return {name: c.value for name, c in controls.items()}


__all__ = ["BookWidget", "defaults", "differing_labels", "float_box", "format_value", "in_label_words", "int_box",
           "LiveCurve", "manual", "run_line", "train_live", "MAX_RUNS", "NOTE", "RunHistory", "STYLE"]
