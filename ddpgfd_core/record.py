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

from ddpgfd_core.runs import run_provenance  # noqa: F401  (re-exported: the run folder's own record)


def _version(package: str) -> str:
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def cpu_model() -> str:
    """The CPU's model name (Linux ``/proc/cpuinfo``; elsewhere ``platform.processor()``): wall-clock numbers and
    even contact-rich demo replays differ between CPUs that ``platform`` names alike."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_info() -> dict[str, Any]:
    """Platform, processor, CPU model and count, and the Python, PyBullet and PyTorch versions of this machine."""
    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_model": cpu_model(),
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "pybullet": _version("pybullet"),
        "torch": _version("torch"),
    }


def provenance_record(command: str, commit: str, **fields: Any) -> dict[str, Any]:
    """The header of a results record: ``command`` (the command line that made it), ``commit`` (see
    ``ddpgfd_core.runs.git_commit``), then ``fields``, the machine, and the UTC creation time."""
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


__all__ = ["machine_info", "provenance_record", "run_provenance", "write_json"]
