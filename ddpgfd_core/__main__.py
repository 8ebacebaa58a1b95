"""``python -m ddpgfd_core <command>``: see ``ddpgfd_core.cli``."""

from ddpgfd_core.cli import main

raise SystemExit(main())
