"""The Pavlovian system: learned cue values, the Pavlovian value V_P, its target, the bias.

The paper's Pavlovian system assigns values to radio cues and lets them bias action
selection regardless of the instrumental values (algorithm_notes sections 2-3). Here:

* **cue values** v (entered gate, entered GPS-denied, NLOS): learned by
  :class:`CueAssociation` (below), or the paper's innate ones;
* **V_P**, the Pavlovian state value: the network's Pavlovian head
  (:meth:`pavrl.models.networks.AgentNetwork.pavlovian_value`), trained by TD on the cue
  reward x . v to :func:`pavlovian_target` y_P = cue_counts . v + gamma_P^K Vbar_P(s'),
  cue_counts those of the arrivals after s (V_P(s) predicts what follows s); one value, or
  an appetitive and an aversive channel (``channels`` "two");
* **the bias** B_P(s, a) = U(s'_a) - U(s'_hover) over the successors s'_a, U(s') =
  r_P(s') + gamma_P V_P(s') or V_P(s') (:func:`successor_values`, :func:`pavlovian_bias`;
  channels weighted apart), weighted by w_P (and the motivational gate,
  :mod:`pavrl.agents.motivation`) in the policy's preferences
  (:meth:`pavrl.agents.stacked.StackedAgents.policy_preferences`).

Cue learning: Rescorla-Wagner association on the benefit of each cue (algorithm_notes
section 3). Each time an agent arrives in a cell, its cue events x in {0, 1}^3 (entered
gate, entered GPS-denied, NLOS) are an exposure; its outcome is the discounted instrumental
return O = sum_(k<H) gamma^k r_(t+k), starting with the reward of the arriving step and cut
at the episode's end. With b a running mean of all outcomes, the association w moves by

    w_c += lr * mean over exposures with x_c = 1 of (O - b - w . x)

so w_c tends to the average benefit E[O - b | cue c]: positive for a cue that predicts
better localization than usual, negative for one that predicts worse. The Pavlovian cue
values are v_c = clip(scale * w_c, -max_abs, max_abs). With the state-value baseline
(``cues.baseline`` "state_value") the comparison is per exposure instead:
O + gamma^H V(s_(t+H)) - V(s_t), the advantage that followed the cue, with V = max_a Q of
the instrumental values (not bootstrapped where the episode ended first).

The fading prior (options of :class:`~pavrl.config.agent.PavlovianConfig`): w_P may fade
to 0 over training (:func:`faded_weight`), and B_P may be limited to the spread of Q
(:func:`bias_term`).
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDict

from pavrl.config.agent import CueConfig, PavlovianConfig
from pavrl.envs.engine import CUE_COLUMNS
from pavrl.envs.geometry import HOVER

NUM_CUES = 3


def cue_phase_episodes(config: CueConfig, episodes: int) -> int:
    """Episodes of the cue phase (cue values learned, then frozen) of a ``episodes`` budget."""
    return math.ceil(config.learning_fraction * episodes)


def fade_factor(
    config: PavlovianConfig, episodes: int | torch.Tensor, total: int | torch.Tensor
) -> float | torch.Tensor:
    """What w_P is multiplied by after ``episodes`` of ``total`` training episodes: 1, or
    falling linearly to 0 over the first ``fade_fraction`` of them when that is > 0
    (tensors [R]: per run)."""
    tensor = isinstance(episodes, torch.Tensor)
    if config.fade_fraction == 0:
        return torch.ones_like(episodes, dtype=torch.float32) if tensor else 1.0
    span = config.fade_fraction * total
    if tensor:
        return (1.0 - episodes.float() / span).clamp(min=0.0)
    return max(0.0, 1.0 - episodes / span)


def faded_weight(config: PavlovianConfig, episodes: int, total: int) -> float:
    """w_P after ``episodes`` of ``total`` training episodes (:func:`fade_factor`)."""
    return config.weight * fade_factor(config, episodes, total)


def gated_weight(config: PavlovianConfig, weight, reliability: torch.Tensor) -> torch.Tensor:
    """Each agent's w_P [..., A] of w_P ``weight`` (a number or [...]) and the model-free
    reliability ``reliability`` [..., A] (``config.gate``): weight (1 - reliability), or
    the weight itself without the gate."""
    weight = torch.as_tensor(weight, dtype=reliability.dtype, device=reliability.device)
    weight = weight.unsqueeze(-1) if weight.dim() else weight
    if config.gate == "mf_reliability":
        return weight * (1.0 - reliability)
    return weight.expand_as(reliability)


def bias_term(bias: torch.Tensor, q: torch.Tensor, weight, limit: str = "none") -> torch.Tensor:
    """w_P B_P [..., A, 5] from ``bias`` B_P and the instrumental values ``q`` [..., A, 5];
    ``limit`` "q_spread" scales B_P down, per agent and state, where its largest |B_P|
    exceeds max_a Q - min_a Q (``weight``: a number or a tensor that broadcasts)."""
    if limit == "q_spread":
        spread = q.amax(-1, keepdim=True) - q.amin(-1, keepdim=True)
        largest = bias.abs().amax(-1, keepdim=True)
        bias = bias * torch.where(largest > spread, spread / largest.clamp(min=1e-30), 1.0)
    return weight * bias


def cue_values_of(config: CueConfig, weights: torch.Tensor) -> torch.Tensor:
    """Cue values [..., 3] of association ``weights`` [..., 3]: the innate ones, or the
    scaled and clipped weights."""
    if config.mode == "innate":
        return torch.tensor(config.innate_values, device=weights.device).expand_as(weights)
    return (config.scale * weights).clamp(-config.max_abs, config.max_abs)


def checkpoint_cue_values(config: CueConfig, state: dict) -> torch.Tensor:
    """The cue values [3] a checkpoint's ``cues`` entry holds: a lockstep run's ``values``,
    or a run's :meth:`CueAssociation.state_dict`."""
    if "values" in state:
        return torch.as_tensor(state["values"]).float().view(NUM_CUES)
    return cue_values_of(config, torch.as_tensor(state["weights"]).float().view(-1, NUM_CUES)[0])


class CueAssociation:
    """Batched Rescorla-Wagner cue learner over E envs x A agents, with an H-step window.

    With ``num_runs`` = R, the envs are R independent runs of E / R envs each (run-major, as
    in lockstep training): every run has its own association, baseline and freeze flag.
    With ``config.baseline`` "state_value", :meth:`observe` takes the state values too.
    """

    def __init__(
        self,
        config: CueConfig,
        num_envs: int,
        num_agents: int,
        gamma: float,
        device: torch.device,
        num_runs: int | None = None,
    ) -> None:
        self.config = config
        self.gamma = gamma
        self.num_runs = num_runs
        runs = num_runs or 1
        if num_envs % runs:
            raise ValueError(f"num_envs ({num_envs}) must be a multiple of num_runs ({runs})")
        h = config.horizon
        self.weights = torch.zeros(runs, NUM_CUES, device=device)
        self.baseline = torch.zeros(runs, device=device)
        self.exposure = torch.zeros(h, num_envs, num_agents, NUM_CUES, device=device)
        self.outcome = torch.zeros(h, num_envs, num_agents, device=device)
        self.count = torch.zeros(h, num_envs, dtype=torch.long, device=device)  # rewards summed
        self.open = torch.zeros(h, num_envs, dtype=torch.bool, device=device)
        #: With the state-value baseline: V(s_t) of the state each exposure's move left.
        self.state_baseline = config.baseline == "state_value"
        self.start_value = (
            torch.zeros(h, num_envs, num_agents, device=device) if self.state_baseline else None
        )
        self.slot = 0
        self.frozen = torch.full((runs,), config.mode == "innate", device=device)

    def values(self) -> torch.Tensor:
        """Cue values v [3] ([R, 3] with ``num_runs``) used for the Pavlovian reward."""
        values = cue_values_of(self.config, self.weights)
        return values if self.num_runs else values[0]

    def freeze(self, runs: torch.Tensor | None = None) -> None:
        """Stop learning, in every run or in the runs of bool mask ``runs`` [R]."""
        self.frozen |= True if runs is None else runs

    def restart(self, runs: torch.Tensor) -> None:
        """Forget everything of the runs in bool mask ``runs`` [R] (a new run in a lockstep slot)."""
        self.weights[runs] = 0.0
        self.baseline[runs] = 0.0
        self.frozen[runs] = self.config.mode == "innate"
        envs = runs.repeat_interleave(self.open.shape[1] // runs.numel())
        self.open[:, envs] = False

    def observe(
        self,
        cues: torch.Tensor,
        reward: torch.Tensor,
        done: torch.Tensor,
        values: torch.Tensor | None = None,
    ) -> None:
        """One batched step: ``cues`` [E, A, 3] of the arrival, its ``reward`` [E, A], ``done``
        [E]; with the state-value baseline, ``values`` [E, A]: V of the state acted on."""
        if bool(self.frozen.all()):
            return
        if self.state_baseline and values is None:
            raise ValueError("the state-value cue baseline needs the state values of each step")
        h = self.config.horizon
        discount = (self.gamma ** self.count.float())[..., None]
        if self.state_baseline:
            # Exposures that hold H rewards end in the state acted on now: bootstrap on its value.
            complete = self.open & (self.count >= h)
            self.outcome += complete[..., None] * discount * values
            self._close(complete)
        # Open exposures collect this reward, discounted by how many they already hold.
        self.outcome += self.open[..., None] * discount * reward
        self.count += self.open.long()
        if not self.state_baseline:
            self._close(self.open & (self.count >= h))
        # This arrival is a new exposure; its outcome starts with the arriving step's reward.
        # Exposures close after at most H steps, so the slot written H steps ago is free.
        self.slot = (self.slot + 1) % h
        self.exposure[self.slot] = cues
        self.outcome[self.slot] = reward
        self.count[self.slot] = 1
        self.open[self.slot] = True
        if self.state_baseline:
            self.start_value[self.slot] = values
            # At an episode's end, every exposure of that env, truncated (nothing to bootstrap).
            self._close(self.open & done[None, :])
            return
        # Complete ones (H = 1) and, at an episode's end, every exposure of that env, truncated.
        self._close(self.open & ((self.count >= h) | done[None, :]))

    def _close(self, closing: torch.Tensor) -> None:
        self._learn(closing)
        self.open &= ~closing

    def _learn(self, closing: torch.Tensor) -> None:
        if not bool(closing.any()):
            return
        runs = self.weights.shape[0]
        h, num_envs, num_agents = self.outcome.shape
        # Per run: exposures [H, E/R, A] of that run's envs; closing ones weigh 1, others 0.
        mask = closing[..., None].expand(h, num_envs, num_agents).reshape(h, runs, -1).float()
        outcome = self.outcome.reshape(h, runs, -1)
        exposure = self.exposure.reshape(h, runs, -1, NUM_CUES)
        if self.state_baseline:
            advantage = outcome - self.start_value.reshape(h, runs, -1)
        else:
            advantage = outcome - self.baseline[:, None]
        error = (advantage - (exposure * self.weights[:, None, :]).sum(-1)) * mask
        counts = (exposure * mask[..., None]).sum(dim=(0, 2))  # [R, 3]
        step = (exposure * error[..., None]).sum(dim=(0, 2)) / counts.clamp(min=1.0)
        learning = (~self.frozen).float()
        self.weights += (self.config.learning_rate * learning)[:, None] * step
        closed = mask.sum(dim=(0, 2))
        mean_outcome = (outcome * mask).sum(dim=(0, 2)) / closed.clamp(min=1.0)
        if not self.state_baseline:
            moves = learning * (closed > 0).float()
            self.baseline += self.config.baseline_rate * moves * (mean_outcome - self.baseline)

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
            **({"start_value": self.start_value} if self.state_baseline else {}),
        }

    def load_state_dict(self, state: dict) -> None:
        keys = ("weights", "baseline", "exposure", "outcome", "count", "open", "frozen")
        for key in keys + (("start_value",) if self.state_baseline else ()):
            getattr(self, key).copy_(torch.as_tensor(state[key]).view_as(getattr(self, key)))
        self.slot = int(state["slot"])


def channel_cue_values(cue_values: torch.Tensor, channels: int) -> torch.Tensor:
    """The cue values each Pavlovian channel learns from, [..., 3, C] of ``cue_values``
    [..., 3]: all of them (one channel), or the positive ones (the appetitive channel) and
    the negative ones (the aversive channel)."""
    if channels == 1:
        return cue_values.unsqueeze(-1)
    return torch.stack([cue_values.clamp(min=0.0), cue_values.clamp(max=0.0)], dim=-1)


def channel_weights(config: PavlovianConfig) -> tuple[float, ...]:
    """Each Pavlovian channel's weight in the bias (``channels``): 1 for the one value, or
    (``approach_weight``, ``withdrawal_weight``)."""
    return (config.approach_weight, config.withdrawal_weight) if config.channels == "two" else (1.0,)


def pavlovian_target(batch: TensorDict, cue_values: torch.Tensor, next_value: torch.Tensor) -> torch.Tensor:
    """y_P [B, A, C] = cue_counts . v_c + gamma_P^K Vbar_P,c(s') of n-step transitions
    ``batch`` [B] for each channel c, with cue values ``cue_values`` [3] (split by
    :func:`channel_cue_values`) and the target network's channel values at s',
    ``next_value`` [B, A, C]."""
    values = channel_cue_values(cue_values, next_value.shape[-1])
    return batch["cue_counts"] @ values + batch["pavlovian_discount"][:, None, None] * next_value


def pavlovian_bias(successor_values: torch.Tensor) -> torch.Tensor:
    """B_P [..., A, 5] from V_P of the successors [..., 5, A]: each relative to hovering."""
    values = successor_values.transpose(-1, -2)  # [..., A, 5]
    return values - values[..., HOVER : HOVER + 1]


def successor_values(
    config: PavlovianConfig, values: torch.Tensor, vector: torch.Tensor, cue_values: torch.Tensor
) -> torch.Tensor:
    """What the bias ranks the successors by [..., 5, A]: the channels' values ``values``
    [..., 5, A, C] weighted by :func:`channel_weights` and summed, each channel's value
    being (``config.successor_value``) its V_P, or r_P(s') + gamma_P V_P(s'), r_P the cue
    events of the successors' observation vectors [..., 5, A, F] times the channel's cue
    values (``cue_values`` broadcast against [..., 5, A, 3])."""
    if config.successor_value != "value":
        channel_values = channel_cue_values(cue_values.to(values.device), values.shape[-1])  # [..., 3, C]
        cue_reward = (vector[..., CUE_COLUMNS].unsqueeze(-1) * channel_values).sum(dim=-2)
        values = cue_reward + config.gamma * values
    weights = torch.tensor(channel_weights(config), dtype=values.dtype, device=values.device)
    return (values * weights).sum(dim=-1)
