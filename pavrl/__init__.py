"""pavrl: deep RL for human-inspired autonomous agents (Pavlovian, model-free and
model-based learning with arbitration), on the paper's UAV radio-localization task."""

from pavrl.envs.gym_env import register as _register_gymnasium

__version__ = "0.1.0"

_register_gymnasium()
