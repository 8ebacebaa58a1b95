"""ddpgfd_core: the library behind the ddpgfd-book.

Importing the package registers the Gymnasium environments (``ddpgfd/KukaPickAndPlace-v0``,
``ddpgfd/KukaStack-v0``, ``ddpgfd/KukaIrregularPickAndPlace-v0``, ``ddpgfd/KukaElongatedPickAndPlace-v0``,
``ddpgfd/PointReach-v0``): at once if Gymnasium is already imported (as in ``gym.make("ddpgfd_core:ddpgfd/
KukaPickAndPlace-v0")``, which imports this package itself), else as soon as Gymnasium is, so that ``ddpgfd --help``
loads neither Gymnasium nor NumPy.

The package is in layers, lowest first; a module imports its own folder and the layers before it, never after
(``tests/test_layers.py`` keeps it so):

=====================  ============================================================================================
``machine``, ``envs``  what machine this is; the simulator, robot, tasks, Gymnasium envs, demonstrators, episodes
``config``             the four documented parts of a configuration
``migrate``            reading what older versions stored: old configurations, agents and buffers made current
``algo``               the paper's agent: networks, replay, losses, the agent's act and update
``presets``            a whole run's configuration, the method presets and ablation switches (``make_config``)
``run``                running it: build, demos, the training loop, evaluation, checkpoints, run folders, sweeps
``analysis``           reading finished runs: summaries, curves, Tables 1 and 2, ablation and wall-clock tables
``book``               the chapters' helpers and their support modules
``cli``                ``python -m ddpgfd_core ...``
=====================  ============================================================================================
"""

from __future__ import annotations

import sys
from typing import Any

from ddpgfd_core.envs import register_envs as _register_envs


def __getattr__(name: str) -> Any:
    """``__version__``: the installed distribution's version (pyproject.toml's, its one home), read on first use."""
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            return version("ddpgfd-core")
        except PackageNotFoundError:  # a clone on sys.path without pip install
            return "0+unknown"
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class _RegisterAfterGymnasium:
    """A ``sys.meta_path`` finder that finds nothing itself: when Gymnasium is first imported, wraps its loader so that the book's environments are
    registered right after Gymnasium's own module has run, then takes itself off ``sys.meta_path``."""

    def find_spec(self, name: str, path: Any = None, target: Any = None) -> Any:
        if name != "gymnasium":
            return None
        import importlib.util

        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        if spec is None or spec.loader is None:
            return spec
        run_module = spec.loader.exec_module

        def exec_module(module: Any) -> None:
            run_module(module)
            _register_envs()

        spec.loader.exec_module = exec_module  # type: ignore[method-assign]
        return spec


if "gymnasium" in sys.modules:
    _register_envs()
elif not any(isinstance(finder, _RegisterAfterGymnasium) for finder in sys.meta_path):
    sys.meta_path.insert(0, _RegisterAfterGymnasium())

__all__ = ["__version__"]
