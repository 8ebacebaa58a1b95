"""Chapter 08's figures, its widget and the experiment the widget runs; the computations are in
``ch08_detection_loss`` (the book re-exports both modules)."""

from __future__ import annotations

import time
from typing import Any, Callable, Sequence

import numpy as np

from ddpgfd_core.book.ch08_detection_loss import (COLORS, NAMES, DetectionCurve, Frames, _check_lr, join, project,
                                                  scene_frames, train_detection)
from ddpgfd_core.book.runtime import by_size, check_int


def _log_cm_axis(ax: Any, ticks: Sequence[float]) -> None:
    """A log-scale y axis labelled in plain centimetres at ``ticks`` (errors span 0.5-100 cm)."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter

    ax.set_yscale("log")
    ax.yaxis.set_major_locator(FixedLocator(list(ticks)))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda y, _: f"{y:g}"))
    ax.yaxis.set_minor_formatter(NullFormatter())


def plot_detection_curves(runs: Sequence[tuple[str, DetectionCurve]], probe: dict[str, np.ndarray] | None = None,
                          tolerance_m: float | None = None, baseline_m: np.ndarray | None = None,
                          colors: Sequence[str] | None = None, title: str | None = None):
    """Held-out error (cm) of object, gripper and target against detection updates, one panel each: every run of
    ``runs`` (the last drawn bold, earlier ones faded), the probe's curve (grey, dashed), the demonstrator's
    tolerance (dotted line) and ``baseline_m`` (3,), the error of always predicting the mean position (dash-dot).
    Returns the figure."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(10.0, 3.0), dpi=100, sharey=True)
    for k, (ax, name) in enumerate(zip(axes, NAMES)):
        if probe is not None:
            ax.plot(probe["detection_updates"], 100 * probe[name], "--", color="0.45", lw=1.2,
                    label="probe (full size)")
        for j, (label, curve) in enumerate(runs):
            last = j == len(runs) - 1
            color = colors[j] if colors is not None else COLORS[name]
            ax.plot(curve.updates, 100 * curve.as_array()[:, k], "-o", ms=2.5, color=color, lw=2.0 if last else 1.0,
                    alpha=1.0 if last else 0.4, label=label)
        if tolerance_m is not None:
            ax.axhline(100 * tolerance_m, color="k", ls=":", lw=1.0, label="demonstrator tolerance")
        if baseline_m is not None:
            ax.axhline(100 * baseline_m[k], color="0.3", ls="-.", lw=1.0, label="predicting the mean")
        _log_cm_axis(ax, (1, 2, 5, 10, 20, 50, 100))
        ax.set(title=name, xlabel="detection updates (batch 64)")
    axes[0].set_ylabel("held-out mean error (cm)")
    axes[-1].legend(fontsize=7, loc="upper right")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def plot_logged_detection(curves: dict[str, dict[str, np.ndarray]], tolerance_m: float | None = None):
    """The book's Fig. 4(b) from a pixel run: ``logged_detection_curves``' errors (cm, log scale; training
    batches) of the object, gripper and target against env steps, one panel per run, with the run's evaluation
    success rate on a second axis and the demonstrator's tolerance (dotted). Returns the figure. (The aggregated
    ``detection_<task>.png`` of ``results.plot_detection_curves`` has one panel per position and a line per run, for
    comparing runs; this one sets one run's errors beside its success, the chapter's question.)"""
    import matplotlib.pyplot as plt

    if not curves:
        raise ValueError("no pixel run has logged detection errors; archive and aggregate one first (chapter 08).")
    fig, axes = plt.subplots(1, len(curves), figsize=(5.0 * len(curves), 3.2), dpi=100, squeeze=False)
    for ax, (label, c) in zip(axes[0], curves.items()):
        for name in NAMES:
            ax.plot(c["env_steps"], 100 * c[f"det_err_{name}"], "-o", ms=3, color=COLORS[name], label=name)
        if tolerance_m is not None:
            ax.axhline(100 * tolerance_m, color="k", ls=":", lw=1.0, label="demonstrator tolerance")
        _log_cm_axis(ax, (0.5, 1, 1.5, 2, 3, 5, 10, 20, 50))
        ax.set(title=label, xlabel="env steps", ylabel="mean error on training batches (cm)")
        twin = ax.twinx()
        twin.plot(c["env_steps"], 100 * c["success_rate"], "s--", ms=3, color="0.5", lw=1.0, label="success")
        twin.set(ylim=(0, 100), ylabel="evaluation success (%)")
        lines = ax.get_legend_handles_labels()
        more = twin.get_legend_handles_labels()
        ax.legend(lines[0] + more[0], lines[1] + more[1], fontsize=7, loc="upper right")
    fig.tight_layout()
    return fig


def plot_predictions(frames: Frames, pred: np.ndarray | None, indices: Sequence[int], camera: Any = None,
                     width: float = 2.2):
    """The frames at ``indices`` with each position's true place (open circle) and, given ``pred`` (N, 9), the
    predicted one (cross) joined to it by a line, all projected with the camera. Returns the figure."""
    import matplotlib.pyplot as plt

    n = len(indices)
    size = frames.images.shape[1]
    fig, axes = plt.subplots(1, n, figsize=(width * n, width + 0.45), dpi=100, squeeze=False)
    for ax, i in zip(axes[0], indices):
        ax.imshow(frames.images[i])
        for k, name in enumerate(NAMES):
            true = project(frames.targets[i, 3 * k : 3 * k + 3], camera, size, size)
            ax.plot(*true, "o", mfc="none", mec=COLORS[name], ms=7, mew=1.5)
            if pred is not None:
                guess = project(pred[i, 3 * k : 3 * k + 3], camera, size, size)
                ax.plot(*guess, "x", color=COLORS[name], ms=6, mew=1.5)
                ax.plot([true[0], guess[0]], [true[1], guess[1]], "-", color=COLORS[name], lw=0.8)
        if pred is not None:
            err = np.linalg.norm((pred[i] - frames.targets[i]).reshape(3, 3), axis=-1)
            ax.set_title(f"frame {i}: " + " / ".join(f"{100 * e:.1f}" for e in err) + " cm", fontsize=7)
        else:
            ax.set_title(f"frame {i} ({frames.source})", fontsize=7)
        ax.set(xlim=(-0.5, size - 0.5), ylim=(size - 0.5, -0.5))
        ax.axis("off")
    handles = [plt.Line2D([], [], color=COLORS[n], marker="o", ls="", mfc="none", label=n) for n in NAMES]
    if pred is not None:
        handles += [plt.Line2D([], [], color="k", marker="o", ls="", mfc="none", label="true"),
                    plt.Line2D([], [], color="k", marker="x", ls="", label="predicted")]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    return fig


def plot_tolerance(tolerance: dict[str, dict[str, np.ndarray]], marks: dict[str, tuple[float, float]]):
    """The demonstrator's success against the error of the position it is given (object, goal), with vertical
    marks at measured detection errors: ``marks`` = {label: (object error m, target error m)}. Returns the figure."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.1), dpi=100, sharey=True)
    styles = ["-", "--", "-.", ":"]
    for ax, (what, k) in zip(axes, (("object", 0), ("goal", 1))):
        t = tolerance[what]
        ax.plot(100 * t["error_m"], 100 * t["success_rate"], "-o", color="k", ms=3, label="scripted demonstrator")
        for j, (label, errs) in enumerate(marks.items()):
            ax.axvline(100 * errs[k], color=f"C{j}", ls=styles[j % 4], lw=1.3, label=label)
        ax.set(title=f"demonstrator given the {what} position this far off", xlabel="error (cm)", ylim=(-3, 103))
        ax.title.set_fontsize(9)
    axes[0].set_ylabel("success (%)")
    handles, labels = axes[1].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    return fig


_SCENE_CACHE: dict[tuple[int, int, int], Frames] = {}


def cached_scene_frames(scenes: int, scene_steps: int, seed: int) -> Frames:
    """``scene_frames`` remembered for the session (the widget renders each (scenes, steps, seed) once)."""
    key = (int(scenes), int(scene_steps), int(seed))
    if key not in _SCENE_CACHE:
        if len(_SCENE_CACHE) >= 6:
            _SCENE_CACHE.pop(next(iter(_SCENE_CACHE)))
        _SCENE_CACHE[key] = scene_frames(scenes, scene_steps, seed)
    return _SCENE_CACHE[key]


def detection_experiment(demos: Frames, held: Frames, detection_lr: float = 1e-3, updates: int = 300,
                         scenes: int = 100, seed: int = 0, scene_steps: int = 2,
                         live: Callable[[DetectionCurve], None] | None = None) -> DetectionCurve:
    """The widget's run: the detection head trained on ``demos`` plus ``scenes`` fresh scenes (``scene_steps``
    random actions each, seed ``seed``) for ``updates`` steps at ``detection_lr``; held-out errors on ``held``."""
    check_int("updates", updates, 1)
    check_int("scenes", scenes, 0)
    check_int("seed", seed, 0)
    _check_lr("detection_lr", detection_lr)
    train = join(demos, cached_scene_frames(scenes, scene_steps, seed)) if scenes else demos
    curve = train_detection(train, held, updates, detection_lr, seed, every=max(updates // 8, 1), live=live)
    curve.settings.update(scenes=scenes)
    return curve


def detection_widget(demos: Frames, held: Frames):
    """The chapter's widget: detection learning rate, updates, fresh scenes and seed -> the held-out error curves;
    each press adds a run, earlier ones stay, faded. Nothing runs until **Train** is pressed."""
    import ipywidgets as W
    import matplotlib.pyplot as plt
    from IPython.display import clear_output, display

    from ddpgfd_core.book.widgets import STYLE, RunHistory, manual

    controls = dict(
        detection_lr=W.FloatText(value=1e-3, description="detection learning rate", style=STYLE),
        updates=W.IntText(value=by_size(30, 300), description="updates", style=STYLE),
        scenes=W.IntText(value=by_size(10, 100), description="fresh scenes", style=STYLE),
        seed=W.IntText(value=0, description="seed", style=STYLE),
    )
    history = RunHistory({name: c.value for name, c in controls.items()})

    def run(detection_lr: float, updates: int, scenes: int, seed: int) -> DetectionCurve:
        settings = dict(detection_lr=detection_lr, updates=updates, scenes=scenes, seed=seed)
        check_int("updates", updates, 1)
        check_int("scenes", scenes, 0)
        check_int("seed", seed, 0)
        _check_lr("detection_lr", detection_lr)
        out = W.Output()
        display(out)

        def draw(curve: DetectionCurve, final: bool = False) -> None:
            runs = history.labelled(settings, curve)
            state = "done" if final else f"live: {curve.updates[-1]} of {updates} updates"
            fig = plot_detection_curves([(label, r) for _, label, r in runs],
                                        colors=[f"C{(n - 1) % 10}" for n, _, _ in runs],
                                        title=f"held-out error of the detection head ({state})")
            with out:
                clear_output(wait=True)
                display(fig)
            plt.close(fig)

        start = time.perf_counter()
        curve = detection_experiment(demos, held, detection_lr, updates, scenes, seed, live=draw)
        draw(curve, final=True)
        number = history.add(settings, curve)
        e = 100 * curve.final()
        print(f"run {number}: held-out error after {updates} updates: object {e[0]:.1f} cm, gripper {e[1]:.1f} cm, "
              f"target {e[2]:.1f} cm ({curve.settings['frames']} training frames, {time.perf_counter() - start:.0f} s)")
        return curve

    return manual(run, "Train", history, "Clear curves", **controls)


__all__ = ["cached_scene_frames", "detection_experiment", "detection_widget", "plot_detection_curves", "plot_logged_detection", "plot_predictions", "plot_tolerance"]
