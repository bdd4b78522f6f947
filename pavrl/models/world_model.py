"""The learned transition model: an ensemble predicting the outcome of one agent's step.

Input per agent: the shared encoder's latent (detached: the model does not shape the
representation), the observation vector, the 3 x 3 centre of the patch (what is in the
cells next door decides whether a move is blocked) and the one-hot action. Each of ``members``
networks (stacked weights, one batched matmul per layer) predicts:

* ``displacement``: logits over the 5 move outcomes (up, down, left, right, stay; a
  blocked move is "stay"), trained on the move each agent made (the engine's
  ``info["executed_move"]``, which real transitions carry as ``step_executed_move``: where
  a move slipped, the direction it slipped into), so the ensemble learns a distribution
  over outcomes that includes the slips;
* ``reward``: mean and log-variance of the instrumental reward;
* ``cues``: logits of the next cue events (entered gate, entered GPS-denied, NLOS);
* ``done``: logit of the team's termination;
* ``next_vector``: the change of the observation vector.

The state prediction error of a real transition is SPE = 1 - p(the move made), with p the
ensemble mean (algorithm_notes sections 1.4 A and 4; Glascher et al. 2010). Without the
executed move (transitions of pavrl before it) the label is read from the observation
(:func:`displacement_class`: the action unless the agent collided), which is blind to slips.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from pavrl.envs.engine import COLLIDED_COLUMN, CUE_COLUMNS, PATCH_CHANNELS
from pavrl.envs.geometry import HOVER, NUM_ACTIONS


class EnsembleLinear(nn.Module):
    """``members`` independent linear layers applied at once: [M, N, in] -> [M, N, out]."""

    def __init__(self, members: int, inputs: int, outputs: int) -> None:
        super().__init__()
        bound = 1.0 / math.sqrt(inputs)
        self.weight = nn.Parameter(torch.empty(members, inputs, outputs).uniform_(-bound, bound))
        self.bias = nn.Parameter(torch.empty(members, 1, outputs).uniform_(-bound, bound))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.baddbmm(self.bias, x, self.weight)


def displacement_class(action: torch.Tensor, next_vector: torch.Tensor) -> torch.Tensor:
    """Observed move outcome: the action if the agent moved, else "stay" (index 4)."""
    collided = next_vector[..., COLLIDED_COLUMN] > 0.5
    return torch.where(collided | (action == HOVER), torch.full_like(action, HOVER), action)


def model_inputs(latent: torch.Tensor, patch: torch.Tensor, vector: torch.Tensor) -> torch.Tensor:
    """Per-agent model input [..., latent + 9 C + F]: detached latent, the 3 x 3 centre of the
    patch's C channels, vector."""
    r = patch.shape[-1] // 2
    centre = patch[..., r - 1 : r + 2, r - 1 : r + 2].flatten(-3).float()
    return torch.cat([latent.detach(), centre, vector], dim=-1)


class TransitionEnsemble(nn.Module):
    """Ensemble transition model over per-agent inputs (see :func:`model_inputs`) and actions."""

    def __init__(
        self,
        latent: int,
        num_vector_features: int,
        hidden: int,
        members: int,
        patch_channels: int = len(PATCH_CHANNELS),
    ) -> None:
        super().__init__()
        self.members = members
        self.num_vector_features = num_vector_features
        inputs = latent + 9 * patch_channels + num_vector_features + NUM_ACTIONS
        self.outputs = NUM_ACTIONS + 2 + 3 + 1 + num_vector_features
        self.layers = nn.ModuleList(
            [
                EnsembleLinear(members, inputs, hidden),
                EnsembleLinear(members, hidden, hidden),
                EnsembleLinear(members, hidden, self.outputs),
            ]
        )

    def forward(
        self, inputs: torch.Tensor, action: torch.Tensor, per_member: bool = False
    ) -> dict[str, torch.Tensor]:
        """Predictions [M, ..., k] for ``inputs`` [..., d] and ``action`` [...] (one entry per
        agent), every member on every input; ``per_member``: ``inputs`` [M, ..., d] and
        ``action`` [M, ...] hold one branch per member, and each member predicts its own."""
        one_hot = nn.functional.one_hot(action, NUM_ACTIONS).float()
        x = torch.cat([inputs, one_hot], dim=-1)
        if per_member:
            lead = action.shape[1:]
            x = x.reshape(self.members, -1, x.shape[-1])
        else:
            lead = action.shape
            x = x.reshape(1, -1, x.shape[-1]).expand(self.members, -1, -1)
        for layer in self.layers[:-1]:
            x = torch.relu(layer(x))
        out = self.layers[-1](x).view(self.members, *lead, self.outputs)
        n = NUM_ACTIONS
        return {
            "displacement": out[..., :n],
            "reward_mean": out[..., n],
            "reward_log_var": out[..., n + 1].clamp(-8.0, 6.0),
            "cues": out[..., n + 2 : n + 5],
            "done": out[..., n + 5],
            "next_vector_delta": out[..., n + 6 :],
        }

    def loss(
        self,
        inputs: torch.Tensor,
        vector: torch.Tensor,
        action: torch.Tensor,
        reward: torch.Tensor,
        next_vector: torch.Tensor,
        done: torch.Tensor,
        outcome: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """Supervised loss on real one-step transitions, and diagnostics (SPE, accuracy).
        ``outcome``: the move each agent made (the engine's executed move, a slip's where it
        slipped), the label of the move head; None: read from the observation
        (:func:`displacement_class`, blind to slips)."""
        pred = self(inputs, action)
        target = displacement_class(action, next_vector) if outcome is None else outcome
        m = self.members
        logits = pred["displacement"]
        displacement = nn.functional.cross_entropy(
            logits.reshape(-1, NUM_ACTIONS), target.expand(m, *target.shape).reshape(-1)
        )
        reward_nll = (
            0.5
            * (
                pred["reward_log_var"]
                + (reward - pred["reward_mean"]) ** 2 * torch.exp(-pred["reward_log_var"])
            )
        ).mean()
        cues = nn.functional.binary_cross_entropy_with_logits(
            pred["cues"], next_vector[..., CUE_COLUMNS].expand(m, *next_vector.shape[:-1], 3)
        )
        done_target = done.float().expand(m, *done.shape)
        terminal = nn.functional.binary_cross_entropy_with_logits(pred["done"], done_target)
        delta = next_vector - vector
        vector_loss = nn.functional.mse_loss(pred["next_vector_delta"], delta.expand(m, *delta.shape))
        total = displacement + reward_nll + cues + terminal + vector_loss
        with torch.no_grad():
            probs = torch.softmax(logits, dim=-1).mean(dim=0)
            p_observed = probs.gather(-1, target.unsqueeze(-1)).squeeze(-1)
            diagnostics = {
                "spe": (1.0 - p_observed).mean(),
                "accuracy": (probs.argmax(dim=-1) == target).float().mean(),
                "displacement_loss": displacement.detach(),
            }
        return total, diagnostics

    @torch.no_grad()
    def state_prediction_error(
        self,
        inputs: torch.Tensor,
        action: torch.Tensor,
        next_vector: torch.Tensor,
        reward: torch.Tensor | None = None,
        reward_scale: float = 0.0,
        outcome: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """SPE = 1 - p(observed displacement) per agent-transition, ensemble mean (the move
        made: ``outcome``, the engine's executed move, else :func:`displacement_class`). With
        ``reward`` (the step's, per agent) and ``reward_scale`` > 0 the outcome's reward
        counts too: SPE = 1 - p(move) (1 - min(|r - r_hat| / reward_scale, 1)), r_hat the
        ensemble's mean reward, so a reward off by ``reward_scale`` or more is as surprising
        as a move the model ruled out."""
        prediction = self(inputs, action)
        probs = torch.softmax(prediction["displacement"], dim=-1).mean(dim=0)
        target = displacement_class(action, next_vector) if outcome is None else outcome
        predicted_move = probs.gather(-1, target.unsqueeze(-1)).squeeze(-1)
        if reward is None or reward_scale <= 0:
            return 1.0 - predicted_move
        miss = (reward - prediction["reward_mean"].mean(dim=0)).abs() / reward_scale
        return 1.0 - predicted_move * (1.0 - miss.clamp(max=1.0))
