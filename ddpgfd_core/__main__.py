"""``python -m ddpgfd_core <command>``: see ``ddpgfd_core.cli``."""

from ddpgfd_core.cli import main, outlive_closed_terminal

outlive_closed_terminal()
raise SystemExit(main())
