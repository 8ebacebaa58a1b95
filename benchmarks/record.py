"""What every benchmark writes beside its numbers: the command, the commit, the machine and the time.

The implementation lives in ``ddpgfd_core.run.record`` (the sweep's ``summary.json`` uses it too); this module keeps
the benchmarks' ``provenance(script, commit, **fields)`` and ``write_json(path, record)``.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from ddpgfd_core.run.record import provenance_record, write_json
from ddpgfd_core.machine import machine_info
from ddpgfd_core.run.runs import has_checkpoint


def provenance(script: str, commit: str, **fields: Any) -> dict[str, Any]:
    """The header of a results record: command line, commit, machine, UTC time, plus ``fields``. ``script`` names
    the benchmark (``"env_speed.py"`` or ``"-m benchmarks.env_speed"``); the command is recorded as it is run,
    from the repository root: ``python -m benchmarks.<name> <arguments>``."""
    name = script[len("-m "):] if script.startswith("-m ") else f"benchmarks.{Path(script).stem}"
    return provenance_record(f"python -m {name} " + " ".join(sys.argv[1:]), commit, **fields)


def finished_runs(runs: list[str]) -> list[Path]:
    """The run folders ``runs`` as paths, each checked to hold a ``checkpoint.pt`` (else one sentence, exit)."""
    for run in runs:
        if not has_checkpoint(run):
            raise SystemExit(f"{run!r} holds no checkpoint.pt; pass finished run folders.")
    return [Path(run) for run in runs]


__all__ = ["finished_runs", "machine_info", "provenance", "write_json"]
