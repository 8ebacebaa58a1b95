"""What every benchmark writes beside its numbers: the command, the commit, the machine and the time."""

from __future__ import annotations

import importlib.metadata
import json
import os
import platform
import sys
import time
from typing import Any


def provenance(script: str, commit: str, **fields: Any) -> dict[str, Any]:
    """The header of a results record: command line, commit, machine, UTC time, plus ``fields``."""
    return {
        "command": f"python benchmarks/{script} " + " ".join(sys.argv[1:]),
        "commit": commit,
        **fields,
        "machine": {
            "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "pybullet": importlib.metadata.version("pybullet"),
            "torch": importlib.metadata.version("torch"),
        },
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def write_json(path: str, record: dict[str, Any]) -> None:
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w") as f:
        json.dump(record, f, indent=2)
        f.write("\n")
