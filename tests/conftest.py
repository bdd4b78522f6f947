import pytest
import torch

from pavrl.envs import load_map

#: Overrides that switch the smoke config to the full model-based agent with short warm-ups.
MODEL_BASED_OVERRIDES = (
    "agent.model.enabled=true",
    "agent.dyna.enabled=true",
    "agent.dyna.warmup_steps=5",
    "agent.dyna.min_accuracy=0.0",
    "agent.arbitration.mode=learned",
    "agent.arbitration.warmup_steps=5",
)


@pytest.fixture(scope="session")
def paper_map():
    return load_map("paper")


@pytest.fixture(autouse=True)
def _single_thread():
    # Tests are small; one intra-op thread avoids oversubscribing CI's two cores.
    torch.set_num_threads(1)
