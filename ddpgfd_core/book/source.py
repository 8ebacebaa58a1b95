"""Showing the library's own code in the page: the function beside the equation it implements.

``show_source(losses.td_target)`` displays the function as highlighted Python (``IPython.display.Code``) under a
first comment line naming its file and lines in the repository, e.g. ``# ddpgfd_core/algo/losses.py, lines 63-66``;
``start`` and ``end`` cut an excerpt out of a longer function (``Trainer.run``'s loop). Outside Jupyter the same
text is printed. What is shown is read from the installed module at the moment the cell runs, so the page never
drifts from the code it explains.
"""

from __future__ import annotations

import inspect
import os
import textwrap
from dataclasses import dataclass
from typing import Any

from ddpgfd_core.book.runtime import ROOT


@dataclass(frozen=True)
class Source:
    """An excerpt of the library's code: ``text`` (dedented), the file relative to the repository, its lines."""

    name: str
    path: str
    first: int
    last: int
    text: str

    @property
    def header(self) -> str:
        """``# <path>, lines a-b: <name>``."""
        return f"# {self.path}, lines {self.first}-{self.last}: {self.name}"

    def __str__(self) -> str:
        return f"{self.header}\n{self.text}"


def _name(obj: Any) -> str:
    module = getattr(obj, "__module__", "") or ""
    qual = getattr(obj, "__qualname__", getattr(obj, "__name__", repr(obj)))
    return f"{module.removeprefix('ddpgfd_core.')}.{qual}" if module else qual


def source_of(obj: Any, start: str | None = None, end: str | None = None) -> Source:
    """The code of a function, method or class of the library, or the excerpt from the first line containing
    ``start`` to the first line after it containing ``end`` (both included; ``None``: the first / last line)."""
    obj = inspect.unwrap(obj)
    try:
        lines, first = inspect.getsourcelines(obj)
        path = inspect.getsourcefile(obj) or ""
    except (TypeError, OSError):
        raise ValueError(f"{obj!r} has no Python source to show; pass a function, method or class.") from None
    lo, hi = 0, len(lines) - 1
    if start is not None:
        found = [i for i, line in enumerate(lines) if start in line]
        if not found:
            raise ValueError(f"start={start!r} is not in the source of {_name(obj)}.")
        lo = found[0]
    if end is not None:
        found = [i for i, line in enumerate(lines) if i >= lo and end in line]
        if not found:
            raise ValueError(f"end={end!r} is not in the source of {_name(obj)} after start={start!r}.")
        hi = found[0]
    text = textwrap.dedent("".join(lines[lo: hi + 1])).rstrip("\n")
    rel = os.path.relpath(os.path.abspath(path), ROOT)
    if rel.startswith(".."):  # not in this repository (another installed package): name the file only
        rel = os.path.basename(path)
    return Source(name=_name(obj), path=rel.replace(os.sep, "/"), first=first + lo, last=first + hi, text=text)


def show_source(obj: Any, start: str | None = None, end: str | None = None) -> None:
    """Display :func:`source_of` highlighted in a notebook (printed elsewhere). Returns nothing, so that a cell
    ending with it shows the code once."""
    src = source_of(obj, start, end)
    try:
        from IPython import get_ipython
        from IPython.display import Code, display

        if get_ipython() is None:
            raise ImportError
        display(Code(str(src), language="python"))
    except ImportError:
        print(src)


__all__ = ["show_source", "Source", "source_of"]
