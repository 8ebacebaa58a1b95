"""What every results file records beside its numbers: the command, the commit, the machine and the time.

``benchmarks/record.py`` re-exports these for the benchmark scripts (with its own ``provenance(script, ...)``);
``ddpgfd_core.results`` uses them for ``summary.json``.
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import platform
import time
from typing import Any


def _version(package: str) -> str:
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def machine_info() -> dict[str, Any]:
    """Platform, processor, CPU count, and the Python, PyBullet and PyTorch versions of this machine."""
    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "pybullet": _version("pybullet"),
        "torch": _version("torch"),
    }


def provenance_record(command: str, commit: str, **fields: Any) -> dict[str, Any]:
    """The header of a results record: ``command`` (the command line that made it), ``commit`` (see
    ``ddpgfd_core.demos.git_commit``), then ``fields``, the machine, and the UTC creation time."""
    return {
        "command": command,
        "commit": commit,
        **fields,
        "machine": machine_info(),
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def write_json(path: str | os.PathLike[str], record: Any) -> None:
    """Write ``record`` to ``path`` as indented JSON with a final newline, creating the folder if needed."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w") as f:
        json.dump(record, f, indent=2)
        f.write("\n")


__all__ = ["machine_info", "provenance_record", "write_json"]


def run_provenance(folder: str | os.PathLike[str]) -> dict[str, Any]:
    """How a run folder was started: its ``provenance.json`` (commit, command line, start time, label), or, for a
    run started before that file existed, the last commit made before its ``config.json`` was written, marked
    ``inferred_from: config.json mtime``."""
    import subprocess

    folder = os.fspath(folder)
    path = os.path.join(folder, "provenance.json")
    if os.path.isfile(path):
        with open(path) as f:
            return json.load(f)
    when = time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(os.path.getmtime(os.path.join(folder, "config.json"))))
    sha = subprocess.run(["git", "log", "-1", "--format=%H", f"--before={when}"], capture_output=True, text=True,
                         cwd=os.path.dirname(os.path.abspath(__file__))).stdout.strip()
    return {"commit": sha or "unknown", "inferred_from": "config.json mtime"}
