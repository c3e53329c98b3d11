"""Shared fixtures: robot models are expensive to build, so they are module-scoped; every test
seeds its own numpy Generator (and torch where it samples)."""

import numpy as np
import pytest
import torch

from lpo_planner.robot import load_dual_panda, load_panda

# One torch thread: on a 2-core machine running other work, more threads are several times slower.
torch.set_num_threads(1)


@pytest.fixture(autouse=True)
def _seed_everything():
    np.random.seed(0)
    torch.manual_seed(0)


@pytest.fixture(scope="session")
def panda():
    return load_panda()


@pytest.fixture(scope="session")
def dual_panda():
    return load_dual_panda()
