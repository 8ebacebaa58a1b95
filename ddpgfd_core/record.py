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


def native_bf16() -> bool:
    """True where this CPU multiplies bf16 matrices in hardware (x86 AVX512-bf16 or AMX tiles, as torch's CPU checks
    report them). Elsewhere bf16 autocast emulates the products: on this project's AVX2-only CPU a 256^3 matmul ran
    at 1.4 GFLOP/s in bf16 against 80 in float32, and a pixel update with bf16 convs took 511 ms against 60 ms
    (``benchmarks/update_speed.py``), where an AVX512-bf16 CPU had run it about 1.8x faster than float32."""
    import torch

    checks = [getattr(torch.cpu, name, None) for name in ("_is_avx512_bf16_supported", "_is_amx_tile_supported")]
    try:
        return any(bool(check()) for check in checks if check is not None)
    except RuntimeError:
        return False


def machine_info() -> dict[str, Any]:
    """Platform, processor, CPU model and count, whether it multiplies bf16 natively, and the Python, PyBullet and
    PyTorch versions of this machine."""
    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_model": cpu_model(),
        "cpus": os.cpu_count(),
        "native_bf16": native_bf16(),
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
