"""Shared test setup: one thread per process, so tests behave the same on a laptop and in CI."""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

try:
    import torch

    torch.set_num_threads(1)
except ImportError:  # the env tests do not need torch
    pass


import numpy as np  # noqa: E402
import pytest  # noqa: E402


@pytest.fixture(scope="module")
def tiny_buffer_episodes():
    """(2 demo episodes, 6 agent episodes) of 4 zero steps each: enough for a replay buffer's sampling."""
    from ddpgfd_core.algo.replay import Episode

    def episode(t: int) -> Episode:
        return Episode(obs={"state": np.zeros((t + 1, 2), np.float32)}, actions=np.zeros((t, 2), np.float32),
                       rewards=np.zeros(t, np.float32))

    return [episode(4) for _ in range(2)], [episode(4) for _ in range(6)]
