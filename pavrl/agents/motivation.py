"""The internal state: the battery and the motivational gate it drives.

With ``env.task.battery_capacity > 0`` every agent's observation ends with its battery
level b in [0, 1] (:data:`~pavrl.envs.engine.BATTERY_COLUMN`). The gate
(``agent.motivation``) reads it twice:

* the Pavlovian weight is multiplied by 1 + pavlovian_gain (1 - b): the agent turns more
  reflexive (Pavlovian) as its energy runs out;
* the learning rates are multiplied by min_learning_scale + (1 - min_learning_scale) b̄,
  b̄ the batch's mean level: less plastic when tired.

Without the gate both factors are 1.
"""

from __future__ import annotations

import torch

from pavrl.config.agent import MotivationConfig
from pavrl.envs.engine import BATTERY_COLUMN


class MotivationalGate:
    """The gate of ``config`` (``enabled`` False: both factors 1)."""

    def __init__(self, config: MotivationConfig) -> None:
        self.config = config

    @property
    def enabled(self) -> bool:
        return self.config.enabled

    @staticmethod
    def battery(vector: torch.Tensor) -> torch.Tensor:
        """Battery levels [..., A] of observation vectors [..., A, F]."""
        return vector[..., BATTERY_COLUMN]

    def pavlovian_gain(self, vector: torch.Tensor) -> torch.Tensor | float:
        """The factor of w_P, [..., A, 1] for vectors [..., A, F] (1.0 without the gate)."""
        if not self.config.enabled:
            return 1.0
        battery = vector[..., BATTERY_COLUMN : BATTERY_COLUMN + 1]
        return 1.0 + self.config.pavlovian_gain * (1.0 - battery)

    def learning_scale(self, vector: torch.Tensor) -> float:
        """The factor of every learning rate for a batch of vectors [B, A, F] (1.0 without the gate)."""
        if not self.config.enabled:
            return 1.0
        low = self.config.min_learning_scale
        return low + (1.0 - low) * float(self.battery(vector).mean())
