"""The book's plumbing: run sizes, the list of chapters, executing them headless, opening JupyterLab.

Every training cell of the book reads one run size from the environment variable ``DDPGFD_SIZE``:

* ``quick``: seconds; what CI and the tests use;
* ``class``: about a minute per training cell on a laptop CPU (the default);
* ``full``: reads shipped results from ``data/`` (or tells you which CLI command makes them).
"""

from __future__ import annotations

import glob
import os
import subprocess
import sys
import time
from typing import Any

SIZES: tuple[str, ...] = ("quick", "class", "full")
ENV_VAR = "DDPGFD_SIZE"
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def run_size() -> str:
    """The run size chosen by ``DDPGFD_SIZE`` (``class`` when unset)."""
    size = os.environ.get(ENV_VAR, "class").strip().lower() or "class"
    if size not in SIZES:
        raise ValueError(f"{ENV_VAR}={size!r} is not a run size; choose one of {SIZES}.")
    return size


def notebook_paths(folder: str | None = None) -> list[str]:
    """The chapters, in reading order (file names start with their two-digit number)."""
    folder = folder or os.path.join(ROOT, "notebooks")
    return sorted(glob.glob(os.path.join(folder, "[0-9][0-9]_*.ipynb")))


def execute_notebooks(paths: list[str], out_dir: str, size: str | None = None, timeout: int = 1800) -> list[dict[str, Any]]:
    """Execute each notebook top to bottom in a fresh kernel; write the executed copy to ``out_dir``."""
    import nbformat
    from nbclient import NotebookClient
    from nbclient.exceptions import CellExecutionError

    if size is not None:
        if size not in SIZES:
            raise ValueError(f"size must be one of {SIZES}, got {size!r}.")
        os.environ[ENV_VAR] = size
    os.makedirs(out_dir, exist_ok=True)
    results = []
    for path in paths:
        nb = nbformat.read(path, as_version=4)
        client = NotebookClient(nb, timeout=timeout, kernel_name="python3", resources={"metadata": {"path": os.path.dirname(path)}})
        start = time.perf_counter()
        status = "ok"
        try:
            client.execute()
        except CellExecutionError as exc:
            status = f"error: {str(exc).strip().splitlines()[-1][:200]}"
        nbformat.write(nb, os.path.join(out_dir, os.path.basename(path)))
        results.append({"notebook": os.path.basename(path), "status": status, "seconds": time.perf_counter() - start})
    return results


def open_jupyterlab() -> int:
    """Start JupyterLab on the notebooks folder (blocks until it is stopped with Ctrl-C)."""
    return subprocess.call([sys.executable, "-m", "jupyter", "lab", os.path.join(ROOT, "notebooks")])
