"""Repository-wide pytest setup, loaded before anything is collected.

The README's test command runs the notebooks with nbval (see ``[tool.pytest.ini_options]`` in pyproject.toml).
nbval starts one Jupyter kernel per notebook as a child of this process, and a kernel inherits the environment it
is started with, so setting ``DDPGFD_SIZE`` here makes every chapter's ``book.run_size()`` return ``quick`` under
pytest (``tests/test_notebooks.py`` starts a kernel the way nbval does and checks it). Set ``DDPGFD_NBVAL_SIZE``
to test the notebooks at another size.
"""

import os

ROOT = os.path.dirname(os.path.abspath(__file__))

os.environ["DDPGFD_SIZE"] = os.environ.get("DDPGFD_NBVAL_SIZE", "quick")
os.environ.setdefault("OMP_NUM_THREADS", "1")


def pytest_configure(config):
    # nbval reads this when a notebook starts; an absolute path works from any working directory
    if getattr(config.option, "nbval_sanitize_with", "absent") is None:
        config.option.nbval_sanitize_with = os.path.join(ROOT, "notebooks", "nbval_sanitize.cfg")
