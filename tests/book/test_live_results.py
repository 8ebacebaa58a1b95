"""Results that change without breaking the book: a cell whose output comes from files that adding a run and
re-aggregating rewrites (the fidelity rerun's summary and curves, the archived run folders, the pixel-run tables,
the shipped policies' re-evaluation) is not compared with its stored output by nbval (no ``# NBVAL_CHECK_OUTPUT``);
what such a cell prints is checked by the tests of its reader against the file itself (``tests/book/test_ch*.py``).
So a new run and a re-aggregation leave CI green without re-executing any chapter."""

from __future__ import annotations

import ast
import glob
import json
import os

import pytest

from ddpgfd_core import book

NOTEBOOKS = sorted(glob.glob(os.path.join(book.ROOT, "notebooks", "[0-9][0-9]_*.ipynb")))
LIVE_READERS = frozenset({
    "table1_status", "buffer_pairs", "buffer_contents", "variant_results", "ablation_effects", "run_commits",
    "read_task_curves", "learned_grasping_rows", "pixel_table1_rows", "pixel_run_rows", "pixel_seed_groups",
    "policy_rechecks", "shipped_policy",
})
"""The book's readers of re-aggregated files (``FIDELITY_DIR``, ``data/runs/fidelity``, ``pixel_runs*.json``,
``policies.json``); a reader with a frozen generation (the 5e4-slot rerun, the runs before the fixes) is not here."""


def _calls_and_names(tree: ast.AST) -> tuple[set[str], set[str]]:
    calls = {n.func.attr for n in ast.walk(tree) if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute)
             and isinstance(n.func.value, ast.Name) and n.func.value.id == "book"}
    loads = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Load)}
    return calls, loads


def live_checked_cells(path: str) -> list[str]:
    """The ``# NBVAL_CHECK_OUTPUT`` cells of a notebook that read a live file: they call a live reader, or use a
    notebook-level name that an earlier statement computed from one (a top-level assignment whose value calls a
    live reader or uses such a name; reassigning a name from anything else clears it)."""
    with open(path) as f:
        cells = json.load(f)["cells"]
    tainted: set[str] = set()
    found = []
    for i, cell in enumerate(cells):
        if cell["cell_type"] != "code":
            continue
        source = "".join(cell["source"])
        tree = ast.parse(source)
        calls, loads = _calls_and_names(tree)
        own = {n.id for node in tree.body if isinstance(node, (ast.Assign, ast.AnnAssign))
               for t in (node.targets if isinstance(node, ast.Assign) else [node.target])
               for n in ast.walk(t) if isinstance(n, ast.Name)}  # a name the cell binds itself is its own
        reads = sorted((calls & LIVE_READERS) | (loads & tainted - own))
        if "NBVAL_CHECK_OUTPUT" in source and reads:
            found.append(f"{os.path.basename(path)} cell {i} (reads {', '.join(reads)})")
        for node in tree.body:
            if isinstance(node, (ast.Assign, ast.AnnAssign)) and node.value is not None:
                c, names = _calls_and_names(node.value)
                targets = {n.id for t in (node.targets if isinstance(node, ast.Assign) else [node.target])
                           for n in ast.walk(t) if isinstance(n, ast.Name)}
                if c & LIVE_READERS or names & tainted:
                    tainted |= targets
                else:
                    tainted -= targets
    return found


def test_the_taint_follows_assignments_and_is_cleared_by_a_new_value(tmp_path):
    cells = [{"cell_type": "code", "source": ["rows = book.table1_status()\n", "first = [r['task'] for r in rows]"]},
             {"cell_type": "code", "source": ["# NBVAL_CHECK_OUTPUT\n", "for r in first:\n", "    print(r)"]},
             {"cell_type": "code", "source": ["# NBVAL_CHECK_OUTPUT\n", "print(book.by_size(1, 2))"]},
             {"cell_type": "code", "source": ["first = [1, 2]"]},
             {"cell_type": "code", "source": ["# NBVAL_CHECK_OUTPUT\n", "print(first, book.run_commits())"]}]
    path = tmp_path / "99_x.ipynb"
    path.write_text(json.dumps({"cells": cells}))
    assert live_checked_cells(str(path)) == ["99_x.ipynb cell 1 (reads first)", "99_x.ipynb cell 4 (reads run_commits)"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[os.path.basename(p)[:2] for p in NOTEBOOKS])
def test_no_checked_cell_prints_a_file_that_reaggregation_rewrites(path):
    found = live_checked_cells(path)
    assert not found, ("these cells read files that a new run rewrites, so nbval must not compare their stored "
                       "output (drop # NBVAL_CHECK_OUTPUT and test the reader against the file): " + "; ".join(found))


def test_every_live_reader_exists():
    assert all(callable(getattr(book, name)) for name in LIVE_READERS)
