"""Showing the library's own code in the page: the function beside the equation it implements.

``show_source(losses.td_target)`` displays the function as highlighted Python (``IPython.display.Code``) under a
first comment line naming its file and lines in the repository, e.g. ``# ddpgfd_core/algo/losses.py, lines 63-66``;
``start`` and ``end`` cut an excerpt out of a longer function (``Trainer.run``'s loop). Outside Jupyter the same
text is printed. What is shown is read from the installed module at the moment the cell runs; the copies stored
in the committed notebooks are kept current by ``stale_listings`` (which ``tests/book/test_sources.py`` runs) and
``refresh_listings`` (which rewrites them without executing anything else), so a change to the library never leaves
a chapter showing code that is no longer there.
"""

from __future__ import annotations

import ast
import glob
import inspect
import json
import os
import textwrap
from dataclasses import dataclass
from typing import Any, Iterator, Sequence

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


def _listings(path: str, nb: dict[str, Any]) -> Iterator[tuple[int, dict[str, Any], Source]]:
    """(cell index, stored display output, the Source it shows today) for every top-level ``book.show_source(...)``
    call of the notebook ``nb`` (read from ``path``), the k-th call of a cell matched with its k-th display output.
    The calls' arguments are evaluated after the notebook's import statements (up to that cell); nothing else runs."""
    namespace: dict[str, Any] = {}
    exec("from ddpgfd_core import book\nimport numpy as np", namespace)
    for i, cell in enumerate(nb["cells"]):
        if cell["cell_type"] != "code":
            continue
        tree = ast.parse("".join(cell["source"]))
        for node in tree.body:
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                exec(compile(ast.Module([node], []), path, "exec"), namespace)
        calls = [n.value for n in tree.body if isinstance(n, ast.Expr) and isinstance(n.value, ast.Call)
                 and ast.unparse(n.value.func) == "book.show_source"]
        if not calls:
            continue
        displays = [o for o in cell.get("outputs", []) if o["output_type"] == "display_data"]
        if len(displays) != len(calls):
            raise ValueError(f"{path} cell {i} has {len(calls)} show_source calls but {len(displays)} displayed "
                             f"outputs; execute the chapter once.")
        for call, out in zip(calls, displays):
            args = [eval(compile(ast.Expression(a), path, "eval"), namespace) for a in call.args]
            kwargs = {k.arg: eval(compile(ast.Expression(k.value), path, "eval"), namespace) for k in call.keywords}
            yield i, out, source_of(*args, **kwargs)


def _notebooks(paths: Sequence[str] | None) -> list[str]:
    return list(paths) if paths else sorted(glob.glob(os.path.join(ROOT, "notebooks", "[0-9][0-9]_*.ipynb")))


def _read(path: str) -> dict[str, Any]:
    with open(path) as f:
        return json.load(f)


def stale_listings(paths: Sequence[str] | None = None) -> list[str]:
    """``"<notebook> cell <i>: <header>"`` for every stored ``show_source`` output whose text differs from what the
    call shows today (all chapters by default): code that changed, moved or was renamed since the chapter ran."""
    return [f"{os.path.basename(path)} cell {i}: {src.header}" for path in _notebooks(paths)
            for i, out, src in _listings(path, _read(path))
            if "".join(out["data"].get("text/plain", [])).rstrip("\n") != str(src)]


def refresh_listings(paths: Sequence[str] | None = None) -> list[str]:
    """Rewrite every stored ``show_source`` output with today's rendering (text, HTML and LaTeX, as Jupyter shows
    ``IPython.display.Code``), in place, executing nothing else; returns what changed. Run ``python -c "from
    ddpgfd_core.book.source import refresh_listings; print(refresh_listings())"`` after changing shown code."""
    from IPython.core.interactiveshell import InteractiveShell
    from IPython.display import Code

    formatter = InteractiveShell.instance().display_formatter
    done = []
    for path in _notebooks(paths):
        nb = _read(path)
        before = len(done)
        for i, out, src in _listings(path, nb):
            data, _ = formatter.format(Code(str(src), language="python"))
            fresh = {k: data[k].splitlines(keepends=True) for k in out["data"]}
            if fresh != out["data"]:
                out["data"] = fresh
                done.append(f"{os.path.basename(path)} cell {i}: {src.header}")
        if len(done) > before:
            with open(path, "w") as f:
                json.dump(nb, f, indent=1, ensure_ascii=False)
                f.write("\n")
    return done


__all__ = ["refresh_listings", "show_source", "Source", "source_of", "stale_listings"]
