"""The book's helpers, one module per chapter: what a chapter needs but a reader should not have to read as
notebook code. The notebooks call ``book.<name>``; every name is re-exported here.

- ``runtime``: run sizes (``DDPGFD_SIZE``: quick, class, full), executing the chapters, the first cell of every
  chapter (``setup``), and training a chapter's configuration with the library's ``Trainer`` (``run_config``,
  whose ``live`` callback is fed by the Trainer's ``on_log`` hook);
- ``figures``: pictures shared by chapters (frame strips, a scripted demo with its stages, a trained policy's
  episode as an animation, a run's curves);
- ``source``: the library's own code shown in the page (``show_source``), beside the equation it implements;
- ``checks``: the exercise checkers;
- ``statistics``: not a book module but the library's one home of statistics (``ddpgfd_core.analysis.statistics``),
  re-exported so that a chapter's ``book.bootstrap_ci`` is the interval the tables print;
- ``ch00_setup_and_tour`` ... ``ch10_reading_results``: one module per notebook, named after it (chapters 08, 09
  and 10 keep their figures and widget in ``<module>_figures``, so that no module grows past about 600 lines).

None of it is core code: the agent, the replay buffer and the losses live in their own modules and are only called
from here. Every function that draws random numbers takes a ``seed``. The simulator, torch and matplotlib's pyplot
are imported inside the functions that use them, so that ``book.setup()`` can quiet pybullet before it is first
imported. The modules themselves load on the first ``book.<name>`` (or ``from ddpgfd_core.book import ...``), so
that importing one of them alone, as the command line imports ``runtime``, loads no chapter. A new chapter gets its
own module here, named after its notebook, lists its public names in its ``__all__``, and is named in ``MODULES``
below.
"""

from __future__ import annotations

import importlib
from typing import Any

MODULES: tuple[str, ...] = (
    "runtime", "source", "figures", "checks", "ddpgfd_core.analysis.statistics", "shipped", "ch00_setup_and_tour", "ch01_mdp_and_sparse_reward", "ch02_ddpg_basics",
    "ch03_demonstrations_and_prioritized_replay", "ch04_demo_reward_relabelling", "ch05_bc_loss_and_q_filter", "ch05_bc_loss_and_q_filter_exercises",
    "ch06_pick_and_place_and_stacking", "ch06_pick_and_place_and_stacking_ablations", "ch07_4d_vs_5d_grasping", "ch08_detection_loss", "ch08_detection_loss_results", "ch08_detection_loss_figures",
    "ch09_baselines_her_aac_rainbow", "ch09_baselines_her_aac_rainbow_figures", "ch09_baselines_her_aac_rainbow_sb3", "ch10_reading_results",
    "ch10_reading_results_figures")
"""The book's modules in the order their names are re-exported (a later module's name wins; ``tests/book/
test_book.py`` checks that no two modules export different objects under one name)."""

_loaded = False


def _load() -> None:
    """Import every module of ``MODULES`` and re-export its ``__all__`` here (once)."""
    global _loaded, __all__
    if _loaded:
        return
    names: set[str] = set()
    for name in MODULES:
        module = importlib.import_module(name if "." in name else f"{__name__}.{name}")
        globals()[name.rpartition(".")[2]] = module
        for public in module.__all__:
            globals()[public] = getattr(module, public)
        names.update(module.__all__)
    __all__ = sorted(names)
    _loaded = True


def __getattr__(name: str) -> Any:
    if name.startswith("__") and name != "__all__":
        raise AttributeError(name)
    _load()
    if name in globals():
        return globals()[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    _load()
    return sorted(globals())
