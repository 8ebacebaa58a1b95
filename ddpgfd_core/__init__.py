"""ddpgfd_core: the library behind the ddpgfd-book.

Importing the package registers the Gymnasium environments (``ddpgfd/KukaPickAndPlace-v0``,
``ddpgfd/KukaStack-v0``, ``ddpgfd/KukaIrregularPickAndPlace-v0``).
"""

from ddpgfd_core.envs import register_envs as _register_envs

__version__ = "0.1.0"

_register_envs()

__all__ = ["__version__"]
