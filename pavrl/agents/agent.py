"""The Pavlovian-instrumental agent: the paper's modules composed on one network.

Each module lives in its own place, and this class wires them together:

* model-free values (Dueling Double DQN): :mod:`pavrl.agents.model_free`;
* the Pavlovian system (cue values, V_P and its target, the bias):
  :mod:`pavrl.agents.pavlovian`;
* model-based values (the transition ensemble's use, Q_MB, Dyna): :mod:`pavrl.agents.model_based`,
  the ensemble itself :mod:`pavrl.models.world_model`;
* arbitration (reliabilities, Lee's dynamics, w): :mod:`pavrl.agents.arbitration`;
* the internal state (battery, motivational gate): :mod:`pavrl.agents.motivation`;
* the shared encoder with its dueling Q head and Pavlovian head: :mod:`pavrl.models.networks`.

Policy (per agent, softmax over the 5 actions):

    pi(a | s) ∝ exp((Q(s, a) + w_P * B_P(s, a)) / tau),
    B_P(s, a) = U(s'_a) - U(s'_hover),   U(s') = V_P(s')  (or r_P(s') + gamma_P V_P(s')),

where s'_a is the successor under action a given by a one-step model (the engine's known
kinematics, :meth:`BatchedLocalization.successor_observations`), and Q is Q_hyb = w Q_MB +
(1 - w) Q_MF with arbitration. Hover and blocked moves have s'_a = s'_hover, hence zero
bias; a state-only term would cancel in the softmax. The policy is computed, for one run
or K, by :meth:`pavrl.agents.stacked.StackedAgents.policy_preferences`.

Learning, from n-step team transitions (see :mod:`pavrl.agents.nstep`): the instrumental
Huber TD loss on Double DQN targets, the Pavlovian TD loss on y_P, the transition model's
loss and (learned arbitration) the arbitration loss, in one gradient step, which the
stacked learner takes (:mod:`pavrl.training.stacked_learner`, one run or K).
"""

from __future__ import annotations

import copy

import torch
from tensordict import TensorDict
from torch import nn

from pavrl.agents.arbitration import Arbitrator, hybrid_q, kl_weight_after, rpe_surprise
from pavrl.agents.model_based import model_based_q, model_based_q_taken
from pavrl.agents.model_free import double_dqn_targets, td_loss
from pavrl.agents.motivation import MotivationalGate
from pavrl.agents.pavlovian import NUM_CUES, cue_values_of, pavlovian_target
from pavrl.config.agent import AgentConfig
from pavrl.envs.engine import PATCH_CHANNELS, BatchedLocalization
from pavrl.envs.geometry import NUM_ACTIONS
from pavrl.models.networks import AgentNetwork
from pavrl.models.world_model import TransitionEnsemble, model_inputs


def temperature(episode: int | torch.Tensor, start: float, decay: float, floor: float):
    """Softmax temperature after ``episode`` finished episodes: max(floor, start * decay**episode)."""
    if isinstance(episode, torch.Tensor):
        return (start * decay ** episode.float()).clamp(min=floor)
    return max(floor, start * decay**episode)


class PavlovianAgent(nn.Module):
    """The networks of one learning team and the functions of its update rule.

    What trains it is the stacked learner (:mod:`pavrl.training.stacked_learner`): it holds
    the optimizer and steps the losses of :meth:`losses` and :meth:`planning_loss`, one run
    or K on a run axis. It acts through
    :meth:`~pavrl.agents.stacked.StackedAgents.policy_preferences` (training, evaluation
    and inference alike: one acting path).

    Args:
        num_agents, patch_size, num_vector_features: observation layout of the engine.
        config: the agent's options.
        patch_channels: the patch's channel count (``engine.num_patch_channels``).
    """

    def __init__(
        self,
        num_agents: int,
        patch_size: int,
        num_vector_features: int,
        config: AgentConfig,
        patch_channels: int = len(PATCH_CHANNELS),
    ) -> None:
        super().__init__()
        self.config = config
        self.network = AgentNetwork(
            num_agents,
            patch_size,
            num_vector_features,
            NUM_ACTIONS,
            config.network,
            detach_pavlovian=config.pavlovian.detach_encoder,
            patch_channels=patch_channels,
            pavlovian_channels=2 if config.pavlovian.channels == "two" else 1,
        )
        self.target_network = copy.deepcopy(self.network).requires_grad_(False)
        self.model: TransitionEnsemble | None = None
        if config.model.enabled:
            self.model = TransitionEnsemble(
                config.network.latent,
                num_vector_features,
                config.model.hidden,
                config.model.members,
                patch_channels=patch_channels,
            )
        self.arbitrator: Arbitrator | None = None
        if config.arbitration.mode != "none":
            self.arbitrator = Arbitrator(config.arbitration, num_agents)
        self.gate = MotivationalGate(config.motivation)
        #: w_P now: ``pavlovian.weight``, faded by the training loop as episodes pass
        #: (:func:`~pavrl.agents.pavlovian.faded_weight`).
        self.pavlovian_weight = config.pavlovian.weight
        #: The cue values [3] the bias's cue rewards use (agent.pavlovian.successor_value
        #: "cue_and_value"): the learner's, a checkpoint's for inference; until they are
        #: set, those a cue learner starts from (the innate ones, or no association yet).
        self.cue_values = cue_values_of(config.pavlovian.cues, torch.zeros(NUM_CUES))
        #: Each agent's model-free reliability [A] that gates w_P (agent.pavlovian.gate): the
        #: learner's, a checkpoint's for inference; 0 until it is set.
        self.pavlovian_reliability = torch.zeros(num_agents)
        #: Gradient updates so far (the learner's count, as of the last export).
        self.updates = 0

    @classmethod
    def for_engine(cls, engine: BatchedLocalization, config: AgentConfig) -> PavlovianAgent:
        """The agent of ``engine``'s observation layout (agents, patch, vector)."""
        return cls(
            engine.num_agents,
            engine.patch_size,
            engine.num_vector_features,
            config,
            patch_channels=engine.num_patch_channels,
        )

    # ------------------------------------------------------------------ learning
    def q_targets(
        self, batch: TensorDict, alpha: float | torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Double DQN targets y [B, A] (:func:`~pavrl.agents.model_free.double_dqn_targets`,
        with this agent's shaping option) and the Pavlovian channels' Vbar_P(s') [B, A, C].
        ``alpha``: advantage learning's alpha now (a tensor under vmap); None:
        ``dqn.advantage_learning``."""
        if alpha is None:
            alpha = self.config.dqn.advantage_learning
        shaping = self.config.pavlovian.shaping
        return double_dqn_targets(self.network, self.target_network, batch, alpha, shaping)

    @torch.no_grad()
    def targets(
        self, batch: TensorDict, cue_values: torch.Tensor, alpha: float | torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Double DQN targets y (advantage learning at ``alpha``, as in :meth:`q_targets`) and
        each Pavlovian channel's TD target y_P = cue_counts . v + gamma_P^K Vbar_P(s') [B, A, C]."""
        target, v_next_target = self.q_targets(batch, alpha)
        return target, pavlovian_target(batch, cue_values, v_next_target)

    def _q_loss(
        self, q: torch.Tensor, batch: TensorDict, target: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-sample Huber loss [B] (mean over agents) and |TD error| [B, A]."""
        return td_loss(q, batch, target, self.config.dqn.huber_delta)

    def losses(
        self,
        batch: TensorDict,
        cue_values: torch.Tensor,
        imagined: TensorDict | None = None,
        alpha: float | torch.Tensor | None = None,
        imagined_weight: torch.Tensor | None = None,
        arbitrate: bool | None = None,
        updates: int | torch.Tensor | None = None,
    ) -> dict[str, torch.Tensor]:
        """Losses of a batch of real n-step team transitions [B] (and imagined ones [B'] for Q),
        with advantage learning at ``alpha`` (None: ``dqn.advantage_learning``).
        ``imagined_weight``: 1 or 0, whether the imagined batch counts (under vmap, a run
        with no imagined data yet gets a placeholder batch that weighs 0). ``arbitrate``:
        compute the learned arbitration's loss (it counts where the arbitrator is active);
        None: when it is active (under vmap a run's activity is a tensor, not a bool).
        ``updates``: the gradient updates so far, which anneal the arbitration's KL weight
        (None: this agent's own count; under vmap each run's, a tensor)."""
        obs = batch["observation"]
        latent = self.network.encoder(obs["patch"], obs["vector"])
        q, v_pavlovian = self.network.q_values(latent), self.network.pavlovian_channel_values(latent)
        target, pavlovian_target = self.targets(batch, cue_values, alpha)
        instrumental, td_error = self._q_loss(q, batch, target)
        weights = batch.get("_weight", None)  # importance weights of prioritized replay
        if weights is not None:
            instrumental = instrumental * weights
        if imagined is not None:
            q_imagined, _ = self.network(imagined["observation", "patch"], imagined["observation", "vector"])
            imagined_target, _ = self.q_targets(imagined, alpha)
            imagined_loss = self._q_loss(q_imagined, imagined, imagined_target)[0]
            if imagined_weight is None:
                instrumental = torch.cat([instrumental, imagined_loss])
            else:  # the mean over the real and the counted imagined transitions
                count = instrumental.numel() + imagined_weight * imagined_loss.numel()
                instrumental = (instrumental.sum() + imagined_weight * imagined_loss.sum()) / count
        pavlovian = nn.functional.huber_loss(v_pavlovian, pavlovian_target, delta=self.config.dqn.huber_delta)
        losses = {
            "instrumental": instrumental.mean(),
            "pavlovian": pavlovian,
            "td_error": td_error.amax(dim=-1),
            "rpe": td_error,  # [B, A], the model-free reliability's evidence (chi_MF's)
        }
        if self.config.pavlovian.gate != "none":  # the gate's evidence, [A]
            losses["rpe_surprise"] = rpe_surprise(td_error, self.config.pavlovian.gate_rpe_max)
        arbitrator = self.arbitrator
        if arbitrate is None:
            arbitrate = arbitrator is not None and bool(arbitrator.active)
        if arbitrate and self.config.arbitration.mode == "learned":
            # w as it will be once this batch's RPE is observed (the learner keeps it).
            arbitration = self.config.arbitration
            q_taken = q.gather(-1, batch["action"].unsqueeze(-1)).squeeze(-1)
            gamma, lookahead = self.config.dqn.gamma, arbitration.lookahead_steps
            q_mb = model_based_q_taken(self, obs, batch["action"], gamma, lookahead)
            kl_weight = kl_weight_after(arbitration, self.updates if updates is None else updates)
            chi_mf = arbitrator.next_chi_mf(td_error)
            returns = target if arbitration.target == "model_free" else self.hybrid_target(batch, chi_mf)
            arbitration_loss = arbitrator.loss(q_mb, q_taken, returns, kl_weight, chi_mf)
            losses["arbitration"] = arbitrator.active * arbitration_loss
        if self.model is not None:
            done = batch["step_terminated"][:, None].expand_as(batch["action"])
            inputs = model_inputs(latent, obs["patch"], obs["vector"])
            model_loss, diagnostics = self.model.loss(
                inputs,
                obs["vector"],
                batch["action"],
                batch["step_reward"],
                batch["step_next_vector"],
                done,
                outcome=batch.get("step_executed_move", None),  # the move made (a slip's)
            )
            losses["model"] = model_loss
            losses["model_accuracy"] = diagnostics["accuracy"]
        return losses

    @torch.no_grad()
    def hybrid_target(self, batch: TensorDict, chi_mf: torch.Tensor | None = None) -> torch.Tensor:
        """The learned w's return target with ``arbitration.target`` "hybrid" [B, A]: the
        n-step reward plus the bootstrap discount times max_a of the hybrid target values
        w Q_MB(s', a) + (1 - w) Qbar_MF(s', a) (w at ``chi_mf``). Q_MB(s') here is the one-step
        one whatever ``lookahead_steps`` acting uses: a longer lookahead over every next state
        of every batch multiplied the full agent's cost (experiments/claims/README.md)."""
        nxt = batch["next_observation"]
        q_mb, _ = model_based_q(self, nxt, self.config.dqn.gamma, steps=1)
        q_mf, _ = self.target_network(nxt["patch"], nxt["vector"])
        q_hyb = hybrid_q(q_mb, q_mf, self.arbitrator.weight(chi_mf))
        return batch["reward"] + batch["bootstrap_discount"][:, None] * q_hyb.amax(dim=-1)

    @torch.no_grad()
    def state_prediction_error(
        self,
        observation: TensorDict,
        action: torch.Tensor,
        next_vector: torch.Tensor,
        latent: torch.Tensor | None = None,
        reward: torch.Tensor | None = None,
        outcome: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """SPE [E, A] of real transitions under the current model (1 - p(observed move), and
        the reward's miss with ``arbitration.spe_reward_scale`` > 0: reward [E, A], the step's
        instrumental reward); ``latent``: the encoder's output for ``observation`` when the
        caller has it; ``outcome`` [E, A]: the moves made (the engine's executed moves)."""
        if latent is None:
            latent = self.network.encoder(observation["patch"], observation["vector"])
        inputs = model_inputs(latent, observation["patch"], observation["vector"])
        scale = self.config.arbitration.spe_reward_scale
        return self.model.state_prediction_error(inputs, action, next_vector, reward, scale, outcome)

    def planning_loss(self, imagined: TensorDict, alpha: float | torch.Tensor | None = None) -> torch.Tensor:
        """The Q loss of a Dyna-Q planning backup on imagined transitions alone (no Pavlovian
        or model loss: imagined data carry no cue counts; advantage learning at ``alpha``, as
        in :meth:`losses`)."""
        q, _ = self.network(imagined["observation", "patch"], imagined["observation", "vector"])
        target, _ = self.q_targets(imagined, alpha)
        return self._q_loss(q, imagined, target)[0].mean()
