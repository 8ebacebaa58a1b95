"""The exercise checkers: compare a reader's answer or function with the reference, print one verdict line.

A wrong attempt gets a *hint* (what to look at again), never the worked solution: the solutions live apart, in
``notebooks/solutions/`` and the teacher's guide. The explanation (``explain``) is printed only after a correct
answer, as a short "why it is right".

Each exercise of a chapter is one named checker in its chapter module (``book.check_td_label(answer)``), built
from ``AnswerCheck`` (a number) or ``FunctionCheck`` (a function): the expected value, the reference and the cases
live there, computed when the check runs, so the cell the reader edits holds only the answer (and the data of the
chapter the question is about). A function check refuses the library's own function passed as the answer.
"""

from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np


def verdict(ok: bool, good: str, bad: str) -> bool:
    """Print one line: "Correct. " + ``good`` or "Not yet. " + ``bad``; return ``ok``."""
    print(("Correct. " + good) if ok else ("Not yet. " + bad))
    return ok


def check_answer(answer: Any, expected: float, rtol: float = 1e-3, *, hint: str = "", explain: str = "") -> bool | None:
    """Compare a number the reader computed with the expected one; ``None`` means not answered yet.

    ``hint`` is printed after a wrong answer (where to look, not the answer); ``explain`` after a right one.
    """
    if answer is None:
        print("No answer yet: replace None with your number and run the cell again.")
        return None
    try:
        value = float(answer)
    except (TypeError, ValueError):
        print(f"Not yet. The answer should be a number, got {answer!r}.")
        return False
    return verdict(bool(np.isclose(value, expected, rtol=rtol, atol=1e-9)), explain,
                    f"{value:g} is not right. {hint or 'Read the section above again and retry.'}")


def library_origin(fn: Any, reference: Callable[..., Any] | None = None) -> str | None:
    """Where ``fn`` comes from if it is the library's own code (the reference itself, the same code object, a
    ``functools.partial`` of either, or any function of ``ddpgfd_core``), else None."""
    target = getattr(fn, "func", fn)  # functools.partial
    if reference is not None and (target is reference or getattr(target, "__code__", None) is not None
                                  and getattr(target, "__code__", None) is getattr(reference, "__code__", False)):
        return f"{getattr(reference, '__module__', '?')}.{getattr(reference, '__qualname__', '?')}"
    module = getattr(target, "__module__", None) or ""
    if module == "ddpgfd_core" or module.startswith("ddpgfd_core."):
        return f"{module}.{getattr(target, '__qualname__', '?')}"
    return None


def check_function(fn: Callable[..., Any] | None, reference: Callable[..., Any], cases: Sequence[tuple],
                   name: str = "your function", *, hint: str = "", show_case: bool = True,
                   adapt: Callable[[Any], Any] | None = None) -> bool | None:
    """Run ``fn`` and ``reference`` on every argument tuple in ``cases`` and report the first difference.

    With ``show_case=False`` the cases are hidden: a wrong function is told only how many cases it got right and
    the ``hint``, so that it cannot be fitted to the printed expectation. ``adapt`` turns ``fn``'s result into the
    reference's form before comparing (for example a tuple of arrays into one array). The library's own function
    (``library_origin``) is refused: the exercise is to write it.
    """
    if fn is None:
        print(f"No answer yet: define {name} and pass it here.")
        return None
    origin = library_origin(fn, reference)
    if origin is not None:
        return verdict(False, "", f"{name} is the library's own {origin}; write your own function and pass that.")
    tail = f" {hint}" if hint else ""
    for i, args in enumerate(cases):
        where = f"{name}{args}" if show_case else f"{name} on hidden case {i + 1} of {len(cases)}"
        try:
            got = fn(*args)
            if adapt is not None:
                got = adapt(got)
        except Exception as exc:  # noqa: BLE001 - the reader's code may raise anything
            return verdict(False, "", f"{where} raised {type(exc).__name__}: {exc}.{tail}")
        want = reference(*args)
        try:
            got_a, want_a = np.asarray(got, float), np.asarray(want, float)
            same = got_a.shape == want_a.shape and np.allclose(got_a, want_a, rtol=1e-5, atol=1e-8)
        except (TypeError, ValueError):
            same = False
        if not same:
            told = f" gave {got!r}, expected {want!r}." if show_case else f" differs from the reference ({i} passed)."
            return verdict(False, "", f"{where}{told}{tail}")
    return verdict(True, f"{name} agrees with the reference on {len(cases)} cases.", "")


class AnswerCheck:
    """An exercise whose answer is one number: ``check(answer, *data)`` prints one verdict line.

    ``expected(*data)`` computes the right value when the check runs, from the chapter's data the cell passes (for
    example the episodes a class run just simulated) or from the shipped files, so the value never stands in the
    reader's cell; ``hint`` is printed after a wrong answer, ``explain`` after a right one.
    """

    def __init__(self, expected: Callable[..., float], *, rtol: float = 1e-3, hint: str = "", explain: str = "",
                 doc: str = "") -> None:
        self._expected, self.rtol, self.hint, self.explain = expected, rtol, hint, explain
        self.__doc__ = doc or self.__class__.__doc__

    def expected(self, *data: Any) -> float:
        """The right answer for ``data`` (for tests and teachers; a reader who calls it skips the exercise)."""
        return float(self._expected(*data))

    def __call__(self, answer: Any, *data: Any) -> bool | None:
        if answer is None:
            return check_answer(None, 0.0)
        return check_answer(answer, self.expected(*data), self.rtol, hint=self.hint, explain=self.explain)

    def __repr__(self) -> str:
        return f"AnswerCheck({self.__doc__.splitlines()[0]!r})"


class FunctionCheck:
    """An exercise whose answer is a function: ``check(fn, *data)`` runs it and ``reference`` on hidden cases.

    ``cases(*data)`` builds the argument tuples when the check runs (from the cell's data where the exercise is about
    it); the cases are never printed, and the library's own function is refused (``check_function``).
    """

    def __init__(self, reference: Callable[..., Any], cases: Callable[..., Sequence[tuple]], name: str, *,
                 hint: str = "", adapt: Callable[[Any], Any] | None = None, doc: str = "") -> None:
        self.reference, self.cases, self.name, self.hint, self.adapt = reference, cases, name, hint, adapt
        self.__doc__ = doc or self.__class__.__doc__

    def __call__(self, fn: Callable[..., Any] | None, *data: Any) -> bool | None:
        if fn is None:
            return check_function(None, self.reference, (), self.name)
        return check_function(fn, self.reference, self.cases(*data), self.name, hint=self.hint, show_case=False,
                              adapt=self.adapt)

    def __repr__(self) -> str:
        return f"FunctionCheck({self.name!r})"


__all__ = ["AnswerCheck", "check_answer", "check_function", "FunctionCheck", "library_origin", "verdict"]
