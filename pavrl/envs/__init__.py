"""The UAV localization world: maps, radio model, batched engine and its front ends.

``TorchRLLocalization`` is imported on first use, since ``import torchrl`` is slow.
"""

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
