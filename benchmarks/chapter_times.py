"""Time every chapter, cell by cell, executed top to bottom at one run size; write ``data/results/chapter_times_<size>.json``.

    python -m benchmarks.chapter_times [--size class] [--chapters notebooks/00_setup_and_tour.ipynb ...]

The committed chapters carry no timings (``book.execute_notebooks`` runs nbclient with ``record_timing=False`` so
that re-executed copies diff cleanly), so the teacher's guide (``notebooks/TEACHING.md``) reads them from here.
Each chapter runs in a fresh kernel with nbclient's ``record_timing=True``; the executed copy stays in memory and is
not written anywhere (``notebooks/`` is never touched). A cell's time is from its ``iopub.execute_input`` to its
``shell.execute_reply``; a chapter's total (monotonic clock) also counts the kernel start. A chapter whose cells add
up to more than its total saw the wall clock step, and is timed once more. The machine's load average (1 min) is
recorded before and after each chapter: other processes on the machine slow every cell.
"""

from __future__ import annotations

import argparse
import json
import os
from datetime import datetime

os.environ.setdefault("OMP_NUM_THREADS", "1")

from benchmarks.record import provenance, write_json  # noqa: E402
from ddpgfd_core.book import execute_notebook, notebook_paths  # noqa: E402
from ddpgfd_core.run.runs import git_commit  # noqa: E402


def _stamp(text: str) -> datetime:
    return datetime.fromisoformat(text.replace("Z", "+00:00"))


def time_chapter(path: str, size: str, timeout: int = 1800) -> dict:
    """Execute one chapter at ``size`` in a fresh kernel; its total seconds, status and per-cell seconds."""
    load_before = os.getloadavg()[0]
    nb, status, total = execute_notebook(path, size, timeout, record_timing=True)
    cells = []
    for i, cell in enumerate(c for c in nb.cells if c.cell_type == "code"):
        t = cell.metadata.get("execution", {})
        if "iopub.execute_input" in t and "shell.execute_reply" in t:
            seconds = (_stamp(t["shell.execute_reply"]) - _stamp(t["iopub.execute_input"])).total_seconds()
            first = next((line for line in cell.source.splitlines() if not line.startswith("#")), "")
            cells.append({"code_cell": i + 1, "seconds": round(seconds, 2), "first_line": first[:90]})
    # the cells' stamps are wall-clock times: a clock step during the chapter (a VM's clock being corrected) shows
    # up as cells adding up to more than the chapter took on the monotonic clock
    clock_ok = sum(c["seconds"] for c in cells) <= total + 1.0
    return {"notebook": os.path.basename(path), "size": size, "status": status, "seconds": round(total, 1),
            "load_before": round(load_before, 2), "load_after": round(os.getloadavg()[0], 2), "clock_ok": clock_ok,
            "cells": cells}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="class", choices=("quick", "class", "full"))
    parser.add_argument("--chapters", nargs="*", default=None, help="notebook paths (default: every chapter)")
    parser.add_argument("--out", default=None, help="default: data/results/chapter_times_<size>.json")
    parser.add_argument("--update", action="store_true",
                        help="keep the other chapters' rows of an existing --out file, replace those timed now")
    args = parser.parse_args()
    args.out = args.out or os.path.join("data", "results", f"chapter_times_{args.size}.json")
    chapters = args.chapters or notebook_paths()
    commit = git_commit()
    rows = []
    for path in chapters:
        rows.append(time_chapter(path, args.size))
        r = rows[-1]
        if not r["clock_ok"]:  # once more: the cell times of this attempt are not trustworthy
            rows[-1] = r = time_chapter(path, args.size)
        r["commit"] = commit
        print(f"{r['notebook']}: {r['status']}, {r['seconds']} s (load {r['load_before']} -> {r['load_after']})"
              + ("" if r["clock_ok"] else ", the wall clock stepped: cell times unreliable"), flush=True)
    if args.update and os.path.exists(args.out):
        with open(args.out) as f:
            old = json.load(f)
        if old.get("size") != args.size:
            raise SystemExit(f"{args.out!r} holds {old.get('size')!r}-size times; this run is {args.size!r}.")
        timed = {r["notebook"] for r in rows}
        rows += [{**r, "commit": r.get("commit", old["commit"])} for r in old["chapters"] if r["notebook"] not in timed]
    rows.sort(key=lambda r: r["notebook"])
    table = ["| chapter | status | whole chapter (s) | slowest cell (s) | that cell starts with | load (1 min) | commit |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        slow = max(r["cells"], key=lambda c: c["seconds"]) if r["cells"] else {"seconds": 0, "first_line": ""}
        table.append(f"| {r['notebook']} | {r['status']} | {r['seconds']:.0f} | {slow['seconds']:.0f} | "
                     f"`{slow['first_line'].strip()}` | {r['load_before']:.1f} | `{r['commit'][:7]}` |")
    total = sum(r["seconds"] for r in rows)
    table.append(f"| all {len(rows)} chapters | | {total:.0f} | | | | |")
    write_json(args.out, provenance("chapter_times.py", commit, size=args.size, chapters=rows,
                                    markdown="\n".join(table)))
    print("\n".join(table))


if __name__ == "__main__":
    main()
