"""The book's exercises keep their answers hidden: every exercise cell calls one named checker of its chapter
module (``book.check_*``), never ``check_answer`` / ``check_function`` with the expected value or the reference in
the cell; no exercise cell, and no hint a wrong try prints, contains its expected value; an answer that is not a
whole number is not printed anywhere in its chapter before the exercise; and a function exercise refuses the
library's own function."""

from __future__ import annotations

import ast
import glob
import json
import os
import re

import numpy as np
import pytest

from ddpgfd_core import book
from ddpgfd_core.book.checks import AnswerCheck, FunctionCheck

NOTEBOOKS = sorted(glob.glob(os.path.join(book.ROOT, "notebooks", "[0-9][0-9]_*.ipynb")))
EXERCISE_CELL = re.compile(r"#\s*exercise\b", re.IGNORECASE)


def _cells(path: str) -> list[dict]:
    with open(path) as f:
        return json.load(f)["cells"]


def _text(cell: dict) -> str:
    parts = ["".join(cell["source"])]
    for out in cell.get("outputs", []):
        parts.append("".join(out.get("text", "")))
        parts.append("".join(out.get("data", {}).get("text/plain", "")))
    return "\n".join(parts)


def _book_checks_called(source: str) -> list[tuple[str, list[str]]]:
    """(name, [argument source]) of every ``book.check_*(...)`` call in a cell."""
    calls = []
    for node in ast.walk(ast.parse(source)):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr.startswith("check_")
                and isinstance(node.func.value, ast.Name) and node.func.value.id == "book"):
            calls.append((node.func.attr, [ast.unparse(a) for a in node.args]))
    return calls


def _exercise_cells() -> list[tuple[str, int, dict]]:
    found = []
    for path in NOTEBOOKS:
        for i, cell in enumerate(_cells(path)):
            if cell["cell_type"] == "code" and EXERCISE_CELL.search("".join(cell["source"])):
                found.append((path, i, cell))
    return found


def _spellings(value: float) -> set[str]:
    """How a printed or typed answer would look: whole numbers as digits; others at 3 to 5 significant digits."""
    if abs(value - round(value)) <= 1e-6 * max(1.0, abs(value)):
        return {str(int(round(value)))}
    out = {f"{value:.{k}g}" for k in (3, 4, 5)} | {f"{value:.{d}f}" for d in (2, 3, 4)}
    return {s for s in out if len(re.sub(r"[^0-9]", "", s).lstrip("0")) >= 3}


def _contains_number(text: str, spelling: str) -> bool:
    return re.search(rf"(?<![0-9.]){re.escape(spelling)}(?![0-9])", text) is not None


def _data_free_expected(check: AnswerCheck) -> float | None:
    """The expected value where it needs no data of a class run (None where it does: it is computed from the
    episodes or curves the chapter has just produced, which a test does not have)."""
    import inspect

    if not inspect.signature(check._expected).parameters:
        return check.expected()
    if check is book.check_final_test_gap:
        return check.expected(book.fidelity_runs())
    if check is book.check_sb3_steps:
        return check.expected(book.sb3_reference())
    return None


def test_every_exercise_cell_calls_one_named_checker_and_no_raw_checker():
    cells = _exercise_cells()
    assert len(cells) >= 30, f"only {len(cells)} exercise cells found"
    for path in NOTEBOOKS:
        for i, cell in enumerate(_cells(path)):
            source = "".join(cell["source"])
            assert "check_answer(" not in source and "check_function(" not in source, \
                f"{os.path.basename(path)} cell {i} calls a raw checker (its expected value or reference is visible)"
    for path, i, cell in cells:
        calls = _book_checks_called("".join(cell["source"]))
        assert calls, f"{os.path.basename(path)} cell {i} is an exercise cell without a book.check_* call"
        for name, _ in calls:
            assert isinstance(getattr(book, name), (AnswerCheck, FunctionCheck)) or callable(getattr(book, name))


def test_every_named_checker_is_used_by_a_chapter():
    used = {name for _, _, cell in _exercise_cells() for name, _ in _book_checks_called("".join(cell["source"]))}
    defined = {name for name in dir(book) if isinstance(getattr(book, name), (AnswerCheck, FunctionCheck))}
    assert defined and defined <= used, f"checkers no chapter calls: {sorted(defined - used)}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[os.path.basename(p)[:2] for p in NOTEBOOKS])
def test_no_exercise_shows_its_expected_value(path):
    cells = _cells(path)
    for i, cell in enumerate(cells):
        if cell["cell_type"] != "code" or not EXERCISE_CELL.search("".join(cell["source"])):
            continue
        for name, _ in _book_checks_called("".join(cell["source"])):
            check = getattr(book, name)
            if not isinstance(check, AnswerCheck):
                continue
            value = _data_free_expected(check)
            if value is None:
                continue
            for spelling in _spellings(value):
                where = f"{os.path.basename(path)} cell {i} ({name}, expected {spelling})"
                own = re.sub(r"exercise \d+", "exercise", "".join(cell["source"]), flags=re.IGNORECASE)  # its number
                assert not _contains_number(own, spelling), f"{where}: in the cell"
                assert not _contains_number(check.hint, spelling), f"{where}: in the hint a wrong try prints"
                if len(spelling) >= 3 and "." in spelling:  # a value that is not a whole number: not shown before
                    for j, earlier in enumerate(cells[:i]):
                        assert not _contains_number(_text(earlier), spelling), f"{where}: already in cell {j}"


def test_a_wrong_answer_gets_the_hint_a_right_one_the_explanation(capsys):
    check = book.check_standard_error
    value = check.expected()
    assert check(value * 1.5) is False
    wrong = capsys.readouterr().out
    assert check.hint in wrong and check.explain not in wrong and all(s not in wrong for s in _spellings(value))
    assert check(value) is True
    right = capsys.readouterr().out
    assert right.startswith("Correct.") and check.explain in right
    assert check(None) is None and "No answer yet" in capsys.readouterr().out


def _data_free_function_checks() -> list[str]:
    import inspect

    return sorted(n for n in dir(book) if isinstance(getattr(book, n), FunctionCheck)
                  and not inspect.signature(getattr(book, n).cases).parameters)


@pytest.mark.parametrize("name", _data_free_function_checks())
def test_a_function_exercise_refuses_the_library_function_and_accepts_a_copy_of_its_work(name, capsys):
    import functools

    check = getattr(book, name)
    ref = check.reference
    for given in (ref, functools.partial(ref)):
        assert check(given) is False
        out = capsys.readouterr().out
        assert "the library's own" in out and "hidden case" not in out
    # a reader's own function that computes the same thing passes (defined here, not in the library)
    mine = (lambda *args: ref(*args))  # noqa: E731
    assert check(mine) is True, capsys.readouterr().out
    # and a wrong one is told which hidden case failed, never the case itself
    assert check(lambda *args: np.asarray(ref(*args), float) + 1.0) is False
    assert "hidden case 1 of" in capsys.readouterr().out


def test_the_older_named_checkers_refuse_the_library_too(capsys):
    """The chapter checkers written as functions (chapters 00-04, 09) go through ``check_function`` as well."""
    for check, ref in ((book.check_return, book.discounted_return), (book.check_corridor_q, book.corridor_q),
                       (book.check_probabilities, book.sampling_probabilities),
                       (book.check_n_step_target, book.n_step_target),
                       (book.check_relabel_episode, book.relabel_episode)):
        assert check(ref) is False and "the library's own" in capsys.readouterr().out
    assert book.check_relabel_episode(lambda *args: book.relabel_episode(*args)) is True
