"""What every benchmark writes beside its numbers: the command, the commit, the machine and the time.

The implementation lives in ``ddpgfd_core.record`` (the sweep's ``summary.json`` uses it too); this module keeps
the benchmarks' ``provenance(script, commit, **fields)`` and ``write_json(path, record)``.
"""

from __future__ import annotations

import sys
from typing import Any

from ddpgfd_core.record import machine_info, provenance_record, write_json


def provenance(script: str, commit: str, **fields: Any) -> dict[str, Any]:
    """The header of a results record: command line, commit, machine, UTC time, plus ``fields``."""
    return provenance_record(f"python benchmarks/{script} " + " ".join(sys.argv[1:]), commit, **fields)


__all__ = ["machine_info", "provenance", "write_json"]
