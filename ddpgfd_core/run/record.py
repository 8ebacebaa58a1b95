"""What every results file records beside its numbers: the command, the commit, the machine and the time.

``benchmarks/record.py`` re-exports these for the benchmark scripts (with its own ``provenance(script, ...)``);
``ddpgfd_core.analysis.results`` uses them for ``summary.json``.
"""

from __future__ import annotations

import json
import os
import time
from typing import Any

from ddpgfd_core.machine import machine_info
from ddpgfd_core.run.runs import run_provenance  # noqa: F401  (re-exported: the run folder's own record)


def provenance_record(command: str, commit: str, **fields: Any) -> dict[str, Any]:
    """The header of a results record: ``command`` (the command line that made it), ``commit`` (see
    ``ddpgfd_core.run.runs.git_commit``), then ``fields``, the machine, and the UTC creation time."""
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


__all__ = ["provenance_record", "run_provenance", "write_json"]
