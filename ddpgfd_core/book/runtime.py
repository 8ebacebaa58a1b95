"""The book's plumbing: run sizes, executing the chapters, the first cell of every chapter, and running the
library's ``Trainer`` with a chapter's settings.

Every training cell of the book reads one run size from the environment variable ``DDPGFD_SIZE``:

* ``quick``: seconds; what CI and the tests use;
* ``class``: about a minute per training cell on a laptop CPU (the default);
* ``full``: ``by_size(quick, class_, full)`` gives a chapter's ``full`` value where it has one, else the class one.
  The full-length runs themselves are made from the command line (hours) and ship in ``data/``; the cells that
  show them (tagged ``shipped-data``) read those files at every size, so in chapters 00-04, which give no ``full``
  values, ``full`` runs every other cell as ``class`` does.
"""

from __future__ import annotations

import glob
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable

if TYPE_CHECKING:  # numpy is imported where it is used: the command line reads SIZES from here
    import numpy as np


SIZES: tuple[str, ...] = ("quick", "class", "full")
ENV_VAR = "DDPGFD_SIZE"
ROOT_ENV_VAR = "DDPGFD_BOOK_ROOT"


def _find_root() -> str:
    """The first of ``$DDPGFD_BOOK_ROOT``, the folder above the package (a clone, or an editable install) and the
    current folder that holds ``notebooks/`` and ``data/``; else the folder above the package (a ``pip install``
    without a clone: ``check_book_files`` then says so)."""
    above = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    for candidate in (os.environ.get(ROOT_ENV_VAR), above, os.getcwd()):
        if candidate and all(os.path.isdir(os.path.join(candidate, sub)) for sub in ("notebooks", "data")):
            return os.path.abspath(candidate)
    return above


ROOT = _find_root()
"""The repository whose ``notebooks/`` and ``data/`` the book reads (``_find_root``)."""
RESULTS_DIR = os.path.join(ROOT, "data", "results")
FIDELITY_DIR = os.path.join(RESULTS_DIR, "fidelity")
"""The Table 1 rerun with the fidelity fixes and the whole-run replay buffer (``bash benchmarks/fidelity_runs.sh
aggregate``: the archived runs of ``data/runs/fidelity/``)."""
BUFFER_5E4_DIR = os.path.join(RESULTS_DIR, "fidelity_5e4_buffer")
"""The earlier rerun with the fidelity fixes and a 5e4-slot replay buffer (commit ``da72678`` and the ``big_buffer``
candidate from ``9ae608f``), aggregated before its run folders were lost with their checkout: kept as shipped."""


def run_size() -> str:
    """The run size chosen by ``DDPGFD_SIZE`` (``class`` when unset)."""
    size = os.environ.get(ENV_VAR, "class").strip().lower() or "class"
    if size not in SIZES:
        raise ValueError(f"{ENV_VAR}={size!r} is not a run size; choose one of {SIZES}.")
    return size


def by_size(quick: Any, class_: Any, full: Any = None, size: str | None = None) -> Any:
    """The value for the current run size (``full`` falls back to ``class_`` when not given: the shipped full runs
    are read from ``data/`` by the cells that show them, whatever the size)."""
    size = size or run_size()
    if size not in SIZES:
        raise ValueError(f"size must be one of {SIZES}, got {size!r}.")
    return {"quick": quick, "class": class_, "full": class_ if full is None else full}[size]


def check_book_files() -> None:
    """Raise ``ValueError`` (one sentence) when the chapters and their data are not found: the package installs
    the library alone, and the book lives in the repository."""
    if not os.path.isdir(os.path.join(ROOT, "notebooks")):
        raise ValueError(f"the book's chapters and data are not part of the installed package; clone the "
                         f"repository and run this from inside it (or set {ROOT_ENV_VAR} to the clone).")


def check_book_extras(headless: bool) -> None:
    """Raise ``ValueError`` (one sentence) when the packages the book command needs are not installed."""
    import importlib.util

    needed = ("nbformat", "nbclient", "ipykernel") if headless else ("jupyterlab", "ipywidgets", "ipykernel")
    missing = [name for name in needed if importlib.util.find_spec(name) is None]
    if missing:
        raise ValueError(f"the book needs {', '.join(missing)}, which {'is' if len(missing) == 1 else 'are'} not "
                         f"installed; install the book's extras with pip install 'ddpgfd-core[book]' (or pip "
                         f"install -r environment.txt in a clone).")


def notebook_paths(folder: str | None = None) -> list[str]:
    """The chapters, in reading order (file names start with their two-digit number)."""
    folder = folder or os.path.join(ROOT, "notebooks")
    return sorted(glob.glob(os.path.join(folder, "[0-9][0-9]_*.ipynb")))


def execute_notebook(path: str, size: str | None = None, timeout: int = 1800,
                     record_timing: bool = False) -> tuple[Any, str, float]:
    """Execute one notebook top to bottom in a fresh kernel (at ``size``, which the kernel inherits through
    ``DDPGFD_SIZE``; the variable is restored afterwards): (the executed notebook, "ok" or "error: <last line>",
    seconds on the monotonic clock, kernel start included). ``record_timing``: nbclient's per-cell timestamps in
    the cells' metadata (off for committed copies, so that re-executed copies diff cleanly)."""
    import nbformat
    from nbclient import NotebookClient
    from nbclient.exceptions import CellExecutionError

    if size is not None and size not in SIZES:
        raise ValueError(f"size must be one of {SIZES}, got {size!r}.")
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(nb, timeout=timeout, kernel_name="python3", record_timing=record_timing,
                            resources={"metadata": {"path": os.path.dirname(os.path.abspath(path))}})
    previous = os.environ.get(ENV_VAR)
    if size is not None:
        os.environ[ENV_VAR] = size
    start = time.perf_counter()
    status = "ok"
    try:
        client.execute()
    except CellExecutionError as exc:
        plain = re.sub(r"\x1b\[[0-9;]*[A-Za-z]", "", str(exc))  # the kernel's traceback comes in ANSI colours
        status = f"error: {plain.strip().splitlines()[-1][:200]}"
    finally:
        seconds = time.perf_counter() - start
        if previous is None:
            os.environ.pop(ENV_VAR, None)
        else:
            os.environ[ENV_VAR] = previous
    return nb, status, seconds


def execute_notebooks(paths: list[str], out_dir: str, size: str | None = None, timeout: int = 1800) -> list[dict[str, Any]]:
    """Execute each notebook top to bottom in a fresh kernel (``execute_notebook``); write the executed copy to
    ``out_dir``."""
    import nbformat

    os.makedirs(out_dir, exist_ok=True)
    results = []
    for path in paths:
        nb, status, seconds = execute_notebook(path, size, timeout)
        nbformat.write(nb, os.path.join(out_dir, os.path.basename(path)))
        results.append({"notebook": os.path.basename(path), "status": status, "seconds": seconds})
    return results


def open_jupyterlab() -> int:
    """Start JupyterLab on the notebooks folder (blocks until it is stopped with Ctrl-C)."""
    return subprocess.call([sys.executable, "-m", "jupyter", "lab", os.path.join(ROOT, "notebooks")])


def _silence_c_stdout() -> None:
    """Send C-level writes to file descriptor 1 to /dev/null (Python's ``print`` is unaffected).

    pybullet prints ``argv[0]=`` from C every time it connects, and Jupyter copies such output into the notebook.
    Only called inside a Jupyter kernel, where ``sys.stdout`` is not file descriptor 1.
    """
    try:
        sys.stdout.flush()
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.close(devnull)
    except OSError:
        pass


FIGURE_STYLE: dict[str, Any] = {
    "figure.dpi": 100, "savefig.dpi": 100, "figure.figsize": (7.5, 3.2), "font.size": 10, "axes.titlesize": 10,
    "axes.labelsize": 10, "xtick.labelsize": 9, "ytick.labelsize": 9, "legend.fontsize": 9,
    "figure.titlesize": 11, "axes.grid": True, "grid.alpha": 0.3, "axes.spines.top": False,
    "axes.spines.right": False,
}
"""The book's matplotlib settings (``setup`` applies them): 100 dpi, labels of 9-10 points."""
PICTURE_COLOURS = 256
"""Figures that hold pictures (``imshow``: frames from the simulator) are shown as PNGs of this many colours."""


def figure_png(fig: Any, colours: int = PICTURE_COLOURS) -> bytes:
    """The PNG a chapter shows for ``fig`` (``setup`` makes Jupyter use it): the figure at ``savefig.dpi``, cropped
    to its content; a figure with pictures in it (``imshow``) reduced to ``colours`` colours, which keeps a strip of
    simulator frames to about half its bytes (slight banding on the table), while plots keep every colour."""
    import io

    from PIL import Image

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", bbox_inches="tight", facecolor="white")
    if not any(ax.images for ax in fig.axes):
        return buffer.getvalue()
    picture = Image.open(io.BytesIO(buffer.getvalue())).convert("RGB").quantize(colours)
    out = io.BytesIO()
    picture.save(out, format="png", optimize=True)
    return out.getvalue()


def _use_figure_png() -> None:
    """In a Jupyter kernel: show every matplotlib figure with :func:`figure_png` (after the inline backend's own
    formatter, which importing pyplot has just installed)."""
    try:
        from IPython import get_ipython
        from matplotlib.figure import Figure
    except ImportError:
        return
    shell = get_ipython()
    if shell is not None and hasattr(shell, "display_formatter"):
        shell.display_formatter.formatters["image/png"].for_type(Figure, figure_png)


def setup(threads: int | None = None) -> str:
    """The first cell of every chapter: figures at 100 dpi with readable labels (``FIGURE_STYLE``, shown through
    :func:`figure_png`), one torch thread, quiet pybullet; prints the run size.

    ``threads`` (default ``DDPGFD_THREADS`` or 1): torch threads. The book's networks are small, so one thread is
    about as fast as several and leaves the other cores to the simulator. Returns the run size.
    """
    import matplotlib.pyplot as plt
    import torch

    plt.rcParams.update(FIGURE_STYLE)
    plt.close(plt.figure())  # loads the inline backend now, which installs its own PNG formatter, then ours
    _use_figure_png()
    n = int(threads or os.environ.get("DDPGFD_THREADS", "1"))
    torch.set_num_threads(max(1, n))
    if "ipykernel" in sys.modules:
        stderr = os.dup(2)  # importing pybullet prints its build time on C stderr: hide that line only
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 2)
        try:
            import pybullet  # noqa: F401
        finally:
            os.dup2(stderr, 2)
            os.close(stderr)
            os.close(devnull)
        _silence_c_stdout()
    size = run_size()
    note = {"full": "   cells with a full-length run read it from data/; the others run at the class size"}.get(size, "")
    print(f"run size: {size}   (change it with {ENV_VAR}=quick|class|full before starting Jupyter){note}")
    return size


@dataclass
class RunResult:
    """What a notebook gets back from a training recipe."""

    config: Any
    """The ``RunConfig`` the run used."""
    metrics: list[dict[str, Any]]
    """The lines of ``metrics.jsonl``: one per evaluation (plus one after pre-training)."""
    trainer: Any
    """The ``Trainer``: ``trainer.agent``, ``trainer.replay``, ``trainer.env``."""
    seconds: float
    summary: dict[str, Any] = field(default_factory=dict)

    def curve(self, key: str, kind: str = "eval") -> tuple[np.ndarray, np.ndarray]:
        """(env_steps, values) of one metric over the evaluation lines (NaN where the line lacks it)."""
        lines = [m for m in self.metrics if m.get("kind") == kind]
        import numpy as np

        return (np.array([m["env_steps"] for m in lines]),
                np.array([m.get(key, np.nan) for m in lines], dtype=float))


class _Live:
    """Calls ``live(result_so_far)`` after every line a run logs (the ``Trainer``'s ``on_log`` hook), for a live
    curve in a widget; keeps the lines, which are the run's ``metrics.jsonl``."""

    def __init__(self, live: Callable[[RunResult], None] | None, config: Any, start: float) -> None:
        self.live, self.config, self.start = live, config, start
        self.lines: list[dict[str, Any]] = []
        self.trainer: Any = None

    def __call__(self, record: dict[str, Any]) -> None:
        self.lines.append(record)
        if self.live is not None:
            self.live(RunResult(self.config, list(self.lines), self.trainer, time.perf_counter() - self.start))


def run_config(config: Any, live: Callable[[RunResult], None] | None = None, *, parts: Any = None) -> RunResult:
    """Train ``config`` with :class:`ddpgfd_core.run.trainer.Trainer` in a temporary folder (removed afterwards);
    ``live(result_so_far)`` is called after each line the run logs. ``parts``: the run's parts
    (``build.build_run``) when a chapter built or changed them itself (e.g. other demos); None: built here."""
    from ddpgfd_core.run.trainer import Trainer

    out = tempfile.mkdtemp(prefix="ddpgfd-book-")
    try:
        start = time.perf_counter()
        log = _Live(live, config, start)
        trainer = log.trainer = Trainer(config, out, parts=parts, on_log=log)
        summary = trainer.run()
        seconds = time.perf_counter() - start
    finally:
        shutil.rmtree(out, ignore_errors=True)
    return RunResult(config=config, metrics=log.lines, trainer=trainer, seconds=seconds, summary=summary)


#: PointReach settings shared by chapters 02 and 04: small networks and a goal radius of 0.2 (an "easy goal").
POINT_REACH = dict(task="point_reach", obs="state", action_dims=2, actor_hidden=(64, 64), critic_hidden=(64, 64),
                   batch_size=64, updates_per_step=0.5, eval_episodes=20, progress=False, capacity=20_000,
                   env_kwargs={"goal_threshold": 0.2})


def check_int(name: str, value: Any, low: int) -> None:
    """``value`` is an integer >= ``low`` (a widget's text box may hold anything)."""
    import numpy as np

    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ValueError(f"{name}={value!r} is not allowed; use an integer >= {low}.")


# ------------------------------------------------------------------------ entries of a summary.json, finished or not
def entry_finished(entry: dict[str, Any]) -> bool:
    """Whether an entry of a ``summary.json`` (``results.summarize``: one task, method, obs and action size) is a
    *finished* cell: it has seeds, every one reached its step budget, and every one has a final test. The results
    module counts such a row as ``finished`` in its tables; anything else is a run in progress, which the chapters
    never mix into a comparison of finished runs."""
    seeds = entry.get("seeds") or []
    finished = entry.get("finished") or []
    tests = entry.get("final_test") or []
    return (len(seeds) > 0 and len(finished) == len(seeds) and all(bool(f) for f in finished)
            and len(tests) == len(seeds) and all(t is not None for t in tests))


def entry_progress(entry: dict[str, Any]) -> str:
    """One line saying how far an entry of a ``summary.json`` is, e.g. ``stack, rainbow_ddpg, state, 5-D: 1 seed,
    0 finished; seed 0 at 10,000 of 500,000 env steps``."""
    seeds = list(entry.get("seeds") or [])
    steps = list(entry.get("env_steps") or [None] * len(seeds))
    targets = list(entry.get("target_steps") or [None] * len(seeds))
    done = sum(bool(f) for f in entry.get("finished") or [])
    at = "; ".join(f"seed {s} at {'?' if n is None else f'{int(n):,}'}"
                   + ("" if t is None else f" of {int(t):,}") + " env steps"
                   for s, n, t in zip(seeds, steps, targets))
    return (f"{entry.get('task')}, {entry.get('method')}, {entry.get('obs')}, {entry.get('action_dims')}-D: "
            f"{len(seeds)} seed{'' if len(seeds) == 1 else 's'}, {done} finished" + (f"; {at}" if at else ""))


__all__ = ["by_size", "BUFFER_5E4_DIR", "check_int", "entry_finished", "entry_progress", "ENV_VAR", "FIDELITY_DIR",
           "FIGURE_STYLE",
           "figure_png", "execute_notebook", "execute_notebooks", "notebook_paths", "open_jupyterlab", "POINT_REACH",
           "RESULTS_DIR", "ROOT", "run_config", "run_size", "RunResult", "setup", "SIZES", "check_book_files",
           "check_book_extras"]
