"""Learning the value of radio cues from the instrumental outcomes that follow them.

Rescorla-Wagner association on the benefit of each cue (algorithm_notes section 3). Each
time an agent arrives in a cell, its cue events x in {0, 1}^3 (entered gate, entered
GPS-denied, NLOS) are an exposure; its outcome is the discounted instrumental return
O = sum_(k<H) gamma^k r_(t+k), starting with the reward of the arriving step and cut at
the episode's end. With b a running mean of all outcomes, the association w moves by

    w_c += lr * mean over exposures with x_c = 1 of (O - b - w . x)

so w_c tends to the average benefit E[O - b | cue c]: positive for a cue that predicts
better localization than usual, negative for one that predicts worse. The Pavlovian cue
values are v_c = clip(scale * w_c, -max_abs, max_abs).
"""

from __future__ import annotations

import torch

from pavrl.training.config import CueConfig

NUM_CUES = 3


class CueAssociation:
    """Batched Rescorla-Wagner cue learner over E envs x A agents, with an H-step window."""

    def __init__(
        self, config: CueConfig, num_envs: int, num_agents: int, gamma: float, device: torch.device
    ) -> None:
        self.config = config
        self.gamma = gamma
        h = config.horizon
        self.weights = torch.zeros(NUM_CUES, device=device)
        self.baseline = torch.zeros((), device=device)
        self.exposure = torch.zeros(h, num_envs, num_agents, NUM_CUES, device=device)
        self.outcome = torch.zeros(h, num_envs, num_agents, device=device)
        self.count = torch.zeros(h, num_envs, dtype=torch.long, device=device)  # rewards summed
        self.open = torch.zeros(h, num_envs, dtype=torch.bool, device=device)
        self.slot = 0
        self.frozen = config.mode == "fixed"

    def values(self) -> torch.Tensor:
        """Cue values v [3] used for the Pavlovian reward."""
        if self.config.mode == "fixed":
            return torch.tensor(self.config.fixed_values, device=self.weights.device)
        return (self.config.scale * self.weights).clamp(-self.config.max_abs, self.config.max_abs)

    def observe(self, cues: torch.Tensor, reward: torch.Tensor, done: torch.Tensor) -> None:
        """One batched step: ``cues`` [E, A, 3] of the arrival, its ``reward`` [E, A], ``done`` [E]."""
        if self.frozen:
            return
        h = self.config.horizon
        # Open exposures collect this reward, discounted by how many they already hold.
        self.outcome += self.open[..., None] * (self.gamma ** self.count.float())[..., None] * reward
        self.count += self.open.long()
        self._close(self.open & (self.count >= h))
        # This arrival is a new exposure; its outcome starts with the arriving step's reward.
        # Exposures close after at most H steps, so the slot written H steps ago is free.
        self.slot = (self.slot + 1) % h
        self.exposure[self.slot] = cues
        self.outcome[self.slot] = reward
        self.count[self.slot] = 1
        self.open[self.slot] = True
        # Complete ones (H = 1) and, at an episode's end, every exposure of that env, truncated.
        self._close(self.open & ((self.count >= h) | done[None, :]))

    def _close(self, closing: torch.Tensor) -> None:
        self._learn(closing)
        self.open &= ~closing

    def _learn(self, closing: torch.Tensor) -> None:
        if not bool(closing.any()):
            return
        mask = closing[..., None].expand_as(self.outcome)  # [H, E, A]
        outcome = self.outcome[mask]
        exposure = self.exposure[mask]  # [N, 3]
        advantage = outcome - self.baseline
        error = advantage - exposure @ self.weights
        counts = exposure.sum(dim=0)
        step = (exposure * error[:, None]).sum(dim=0) / counts.clamp(min=1.0)
        self.weights += self.config.learning_rate * step
        self.baseline += self.config.baseline_rate * (outcome.mean() - self.baseline)

    def state_dict(self) -> dict:
        return {
            "weights": self.weights,
            "baseline": self.baseline,
            "exposure": self.exposure,
            "outcome": self.outcome,
            "count": self.count,
            "open": self.open,
            "slot": self.slot,
            "frozen": self.frozen,
        }

    def load_state_dict(self, state: dict) -> None:
        for key in ("weights", "baseline", "exposure", "outcome", "count", "open"):
            getattr(self, key).copy_(state[key])
        self.slot = int(state["slot"])
        self.frozen = bool(state["frozen"])
