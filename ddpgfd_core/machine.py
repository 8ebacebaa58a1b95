"""What machine this is: its CPU model, whether it multiplies bf16 in hardware (which decides a default of
``config.AgentConfig``), and the versions every timing and results file records beside its numbers."""

from __future__ import annotations

import importlib.metadata
import os
import platform
from typing import Any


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


__all__ = ["cpu_model", "machine_info", "native_bf16"]
