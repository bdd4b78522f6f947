"""Model-free instrumental values: Double DQN targets (with advantage learning and shaping),
the Huber TD loss of the dueling Q head, and the softmax (or argmax) policy over values.

* Double DQN: y = R + gamma^K Qbar(s', argmax_a' Q(s', a')): the online network chooses
  the next action, the target network (its Polyak average) values it;
* potential-based shaping (``agent.pavlovian.shaping``): + gamma^K V_P(s') - V_P(s) under the
  target network (Phi(terminal) = 0 since the bootstrap discount is 0 there);
* advantage learning (``agent.dqn.advantage_learning``, Bellemare et al. 2016):
  - alpha (max_b Qbar(s, b) - Qbar(s, a)), widening the gap between the greedy action and
  the others, from episode ``advantage_learning_start`` on.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict
from torch import nn

from pavrl.envs.geometry import NUM_ACTIONS


def advantage_alpha(alpha: float, start: int, episode: int | torch.Tensor) -> float | torch.Tensor:
    """Advantage learning's alpha after ``episode`` finished training episodes (a tensor of
    episode counts gives one alpha per run): ``alpha`` from episode ``start`` on, else 0."""
    if isinstance(episode, torch.Tensor):
        return alpha * (episode >= start).float()
    return alpha if episode >= start else 0.0


@torch.no_grad()
def double_dqn_targets(
    network: nn.Module,
    target_network: nn.Module,
    batch: TensorDict,
    alpha: float | torch.Tensor,
    shaping: bool,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Targets y [B, A] of n-step team transitions ``batch`` [B] (see the module docstring),
    and the Pavlovian channels' Vbar_P(s') [B, A, C] from the same target-network pass.
    ``alpha``: advantage learning's alpha now (a tensor under vmap, where alpha = 0 leaves
    the target exact)."""
    obs, nxt = batch["observation"], batch["next_observation"]
    q_next_online, _ = network(nxt["patch"], nxt["vector"])
    latent_next = target_network.encoder(nxt["patch"], nxt["vector"])
    q_next_target = target_network.q_values(latent_next)
    v_next_target = target_network.pavlovian_channel_values(latent_next)
    best = q_next_online.argmax(dim=-1, keepdim=True)  # chosen online, valued by the target
    bootstrap = batch["bootstrap_discount"][:, None]
    target = batch["reward"] + bootstrap * q_next_target.gather(-1, best).squeeze(-1)
    # A tensor alpha (one per run under vmap) cannot be branched on: the term is computed.
    gapped = isinstance(alpha, torch.Tensor) or alpha > 0
    if shaping or gapped:
        q_now_target, v_now_target = target_network(obs["patch"], obs["vector"])
    if shaping:
        target = target + bootstrap * v_next_target.sum(dim=-1) - v_now_target
    if gapped:
        taken = q_now_target.gather(-1, batch["action"].unsqueeze(-1)).squeeze(-1)
        target = target - alpha * (q_now_target.amax(dim=-1) - taken)
    return target, v_next_target


def td_loss(
    q: torch.Tensor, batch: TensorDict, target: torch.Tensor, huber_delta: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-sample Huber loss [B] (mean over agents) of Q [B, A, 5] at the taken actions
    against ``target`` [B, A], and |TD error| [B, A] (the reward prediction error)."""
    q_taken = q.gather(-1, batch["action"].unsqueeze(-1)).squeeze(-1)  # [B, A]
    loss = nn.functional.huber_loss(q_taken, target, delta=huber_delta, reduction="none")
    return loss.mean(-1), (q_taken - target).detach().abs()


def select_actions(
    preference: torch.Tensor, tau: float | torch.Tensor | None, generator: torch.Generator | None = None
) -> torch.Tensor:
    """Actions [...] from preferences [..., 5]: their argmax when ``tau`` is None, else a
    draw from softmax(preference / tau) (``tau`` a number or one per leading index [E])."""
    if tau is None:
        return preference.argmax(dim=-1)
    if isinstance(tau, torch.Tensor):
        tau = tau.view(-1, *([1] * (preference.dim() - 1)))
    probs = torch.softmax(preference / tau, dim=-1)
    flat = probs.reshape(-1, NUM_ACTIONS)
    return torch.multinomial(flat, 1, generator=generator).view(probs.shape[:-1])
