import pytest
import torch

from pavrl.envs import load_map


@pytest.fixture(scope="session")
def paper_map():
    return load_map("paper")


@pytest.fixture(autouse=True)
def _single_thread():
    # Tests are small; one intra-op thread avoids oversubscribing CI's two cores.
    torch.set_num_threads(1)
