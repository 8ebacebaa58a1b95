"""Shared test setup: one thread per process, so tests behave the same on a laptop and in CI."""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

try:
    import torch

    torch.set_num_threads(1)
except ImportError:  # the env tests do not need torch
    pass
