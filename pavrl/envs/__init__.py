"""The UAV localization world: maps, radio model, batched engine and its front ends.

``TorchRLLocalization`` is imported on first use, since ``import torchrl`` is slow.
"""

import os

import torch

from pavrl.envs.config import LocalizationConfig
from pavrl.envs.engine import (
    CUE_EVENTS,
    PATCH_CHANNELS,
    VECTOR_FEATURES,
    BatchedLocalization,
    patch_channels,
    vector_features,
)
from pavrl.envs.gym_env import UAVLocalizationEnv
from pavrl.envs.maps import GridMap, generate_map, load_map, parse_map
from pavrl.envs.pettingzoo_env import LocalizationParallelEnv, parallel_env
from pavrl.envs.radio import RadioConfig, team_peb

# A process forked after torch's intra-op thread pool has run (gymnasium's AsyncVectorEnv
# with the default start method builds one env in the parent first) hangs in its first
# parallel kernel: the pool does not survive a fork. Forked children compute on one thread.
os.register_at_fork(after_in_child=lambda: torch.set_num_threads(1))

__all__ = [
    "CUE_EVENTS",
    "PATCH_CHANNELS",
    "VECTOR_FEATURES",
    "BatchedLocalization",
    "GridMap",
    "LocalizationConfig",
    "LocalizationParallelEnv",
    "RadioConfig",
    "TorchRLLocalization",
    "UAVLocalizationEnv",
    "generate_map",
    "load_map",
    "parallel_env",
    "parse_map",
    "patch_channels",
    "team_peb",
    "vector_features",
]


def __getattr__(name: str):
    if name == "TorchRLLocalization":
        from pavrl.envs.torchrl_env import TorchRLLocalization

        return TorchRLLocalization
    raise AttributeError(f"module 'pavrl.envs' has no attribute {name!r}")
