"""The learner's options: the deep agent's networks, learning rules, Pavlovian system,
exploration, transition model, Dyna, arbitration and motivational gate, and the tabular agent.

They live below agents and models (which read them) and training (which composes them into
a run's :class:`~pavrl.training.config.Config`); every key is documented beside its field
and in ``configs/default.yaml``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from pavrl.config import ranged


@dataclass(frozen=True)
class NetworkConfig:
    """The shared observation encoder and the heads on its latent."""

    #: How the encoder reads the patch: "mlp", the patch flattened straight into the MLP;
    #: "conv", two 3x3 convolutions (the second of stride 2) before its MLP. Every entry
    #: point (train.py, a study shard of any size, Ray) trains the network named here, on any
    #: device. "mlp" is the default: on the paper task it learns as well as the convolutions
    #: (experiments/encoder/), and under lockstep's vmap its K runs are one batched matmul per
    #: layer, where a convolution's per-run weights cost as much as K separate runs on a CPU
    #: (BENCHMARKS.md). Configs stored before this choice was explicit said "auto", which
    #: trained "conv" (see :func:`pavrl.training.config.stored_config`).
    encoder: Literal["conv", "mlp"] = "mlp"
    #: Output channels of the two 3x3 convolutions over the patch (the second has stride 2;
    #: ``encoder`` "conv").
    conv_channels: tuple[int, int] = (8, 16)
    #: Width of the encoder's MLP over [patch features, vector] and of every head's hidden layer.
    hidden: int = ranged(64, 1, 65536)
    #: Size of the latent shared by the instrumental and Pavlovian heads.
    latent: int = ranged(64, 1, 65536)
    #: One set of parameters for all agents (the agent id is in the observation), or one each.
    share_parameters: bool = True
    #: Octaves of Fourier features of the observed position: sin and cos of 2^k * pi * u
    #: for k < this, u = x / width and y / height, added to the encoder's input (0: the
    #: position as its two numbers only). A network reads cells 1 / side apart as nearly the
    #: same input; with k octaves, cells down to about 2^-k of a side apart look different
    #: (Tancik et al. 2020). The size of the input does not depend on the map's.
    #: At most 16: past 2^16 cells per side a float32 position has no finer digits to encode.
    position_octaves: int = ranged(0, 0, 16)


@dataclass(frozen=True)
class DQNConfig:
    """Dueling Double DQN on the instrumental reward."""

    #: Discount of the instrumental return.
    gamma: float = ranged(0.99, 0.0, 1.0)
    #: n-step returns (1: one-step TD).
    n_step: int = ranged(3, 1, 100)
    #: Adam learning rate.
    lr: float = ranged(5e-4, 1e-8, 1.0)
    #: Gradient-norm clip of each update (0: no clipping).
    grad_clip: float = ranged(10.0, 0.0, 1e9)
    #: Huber loss threshold.
    huber_delta: float = ranged(1.0, 1e-6, 1e9)
    #: "soft": Polyak averaging after every update with ``tau``; "hard": copy every ``target_period`` updates.
    target_update: Literal["soft", "hard"] = "soft"
    #: Polyak rate of soft target updates.
    tau: float = ranged(0.005, 1e-6, 1.0)
    #: Updates between hard target copies.
    target_period: int = ranged(1000, 1, 10**9)
    #: Advantage learning's alpha (Bellemare et al. 2016, "Increasing the action gap"): the
    #: target of Q(s, a) loses alpha * (max_b Qbar(s, b) - Qbar(s, a)), which leaves the
    #: greedy action's value as it is and widens each other action's gap to it by up to
    #: 1 / (1 - alpha), so that an argmax policy is less at the mercy of approximation error
    #: where the true gaps are small. 0: Double DQN's own target; 0.9 in the paper's Atari runs.
    #: Below 1: alpha = 1 would drop the Bellman backup's contraction (Bellemare et al. 2016).
    advantage_learning: float = ranged(0.0, 0.0, 0.99)
    #: Finished training episodes before advantage learning applies (0: from the first update);
    #: until then the targets are Double DQN's. Switched on once the softmax has found the
    #: target, the widening cannot lock the policy onto an untrained network's arbitrary gaps.
    advantage_learning_start: int = ranged(0, 0, 10**9)


@dataclass(frozen=True)
class CueConfig:
    """How the Pavlovian system values the radio cues (entered gate, entered GPS-denied, NLOS)."""

    #: "learned": the paper's learned association, Rescorla-Wagner association of each cue
    #: with the instrumental outcome that follows it (algorithm_notes section 3); "innate":
    #: unconditioned values, the paper's cue outcomes below, which V_P's TD on the cue
    #: stream predicts from the start (configs stored before this name said "fixed").
    mode: Literal["learned", "innate"] = "learned"
    #: The innate cue values (entered gate, entered GPS-denied, NLOS step; the paper's) of
    #: mode "innate".
    innate_values: tuple[float, float, float] = (5.0, -5.0, -2.0)
    #: Fraction of the training episodes during which cue values are learned (then frozen).
    learning_fraction: float = ranged(0.1, 0.0, 1.0)
    #: Outcome horizon H: an exposure's outcome is the discounted instrumental return of the next H steps.
    horizon: int = ranged(20, 1, 10_000)
    #: Rescorla-Wagner learning rate.
    learning_rate: float = ranged(0.05, 1e-8, 1.0)
    #: What an exposure's outcome is compared with: "running_mean", a running mean of the
    #: outcomes of all steps (the paper's, algorithm_notes section 3); "state_value", the
    #: instrumental value of the state the agent moved from, max_a Q(s, a) of the online
    #: network, with the outcome bootstrapped on gamma^H max_a Q of the state H steps later:
    #: a cue's value is then the advantage that follows it, which fades as Q learns to expect it.
    baseline: Literal["running_mean", "state_value"] = "running_mean"
    #: Rate of the running mean of outcomes over all steps (``baseline`` "running_mean").
    baseline_rate: float = ranged(0.05, 1e-8, 1.0)
    #: Cue value = clip(scale * association, -max_abs, max_abs).
    scale: float = 1.0
    #: Bound on a learned cue value's magnitude.
    max_abs: float = ranged(5.0, 0.0, 1e6)


@dataclass(frozen=True)
class PavlovianConfig:
    """The Pavlovian value network V_P and its bias on action selection."""

    #: Weight w_P of the bias B_P(s, a) in the policy; 0 is the instrumental-only condition.
    weight: float = ranged(1.0, 0.0, 1e6)
    #: w_P fades linearly from ``weight`` to 0 over this fraction of the training episodes, a
    #: prior that the instrumental system outgrows (0: constant, the paper). The greedy
    #: evaluations during training, and a checkpoint's policy, act with the w_P of their episode.
    fade_fraction: float = ranged(0.0, 0.0, 1.0)
    #: "none": B_P as it is (the paper); "q_spread": where an agent's largest |B_P(s, .)|
    #: exceeds the spread max_a Q(s, a) - min_a Q(s, a) of its instrumental values, B_P is
    #: scaled down to that spread, so that w_P = 1 reorders the actions at most as far as Q
    #: separates them.
    bias_limit: Literal["none", "q_spread"] = "none"
    #: What the bias ranks an agent's successors s' by: "value", V_P(s') (algorithm_notes
    #: section 2: B_P = V_P(s') - V_P(s); V_P(s) predicts the cue outcomes after s, not
    #: those of arriving in s: pavrl/agents/nstep.py); "cue_and_value", r_P(s') + gamma_P
    #: V_P(s'), the cue reward of arriving at s' (its arrival's cue events times the cue
    #: values) plus the discounted value of what follows.
    successor_value: Literal["value", "cue_and_value"] = "value"
    #: "one": one Pavlovian value V_P of every cue outcome; "two": an appetitive value of the
    #: positive cue outcomes (approach) and an aversive one of the negative ones
    #: (withdrawal), each learned by its own TD on its part of the cue stream, with its own
    #: weight in the bias: B_P = approach_weight B_P+ + withdrawal_weight B_P- (both weights
    #: 1: the one-value bias, TD being linear in the cue outcomes), V_P their sum.
    channels: Literal["one", "two"] = "one"
    #: Weight of the appetitive channel's bias, a factor of w_P (``channels`` "two").
    approach_weight: float = ranged(1.0, 0.0, 1e6)
    #: Weight of the aversive channel's bias, a factor of w_P (``channels`` "two").
    withdrawal_weight: float = ranged(1.0, 0.0, 1e6)
    #: "none": w_P as it is (or faded, ``fade_fraction``); "mf_reliability": each agent's
    #: w_P times 1 - chi, chi the model-free system's reliability, a Pearce-Hall running
    #: estimate from the RPEs of its updates, chi <- chi + gate_rate (1 - min(|RPE|,
    #: gate_rpe_max) / gate_rpe_max - chi), from 0: the bias strong while Q is unreliable
    #: and again after surprises, weak once Q predicts its returns (uncertainty-gated
    #: Pavlovian control, Mahajan et al. 2025). Combines with the fade.
    gate: Literal["none", "mf_reliability"] = "none"
    #: Pearce-Hall rate of the gate's reliability (``gate`` "mf_reliability").
    gate_rate: float = ranged(0.05, 1e-8, 1.0)
    #: |RPE| (return units) at which an update counts as fully surprising (``gate``).
    gate_rpe_max: float = ranged(10.0, 1e-8, 1e9)
    #: Discount of the Pavlovian value (short: the system is reflexive).
    gamma: float = ranged(0.7, 0.0, 1.0)
    #: Adam learning rate of the Pavlovian head (it shares the optimizer's parameter groups).
    lr: float = ranged(5e-4, 1e-8, 1.0)
    #: Stop V_P's gradient at the shared encoder's latent.
    detach_encoder: bool = True
    #: Add potential-based shaping gamma * V_P(s') - V_P(s) to the instrumental reward.
    shaping: bool = False
    #: Cue values.
    cues: CueConfig = field(default_factory=CueConfig)


@dataclass(frozen=True)
class ExplorationConfig:
    """Exploration: softmax temperature max(floor, start * decay**e) after e episodes, and a count bonus."""

    #: Temperature at episode 0.
    start: float = ranged(1.0, 1e-6, 1e6)
    #: Multiplicative decay per finished episode (the paper: 0.999).
    decay: float = ranged(0.99, 1e-6, 1.0)
    #: Lowest temperature (the paper: 0.08).
    floor: float = ranged(0.08, 1e-6, 1e6)
    #: Count-based bonus beta (reward per agent-step): each agent's instrumental reward in
    #: replay gains beta / sqrt(N), N the visits so far of the cell it arrived in (by the
    #: whole team, over the run, per training map), so that unvisited cells look worth
    #: visiting (pavrl.agents.novelty). Metrics and cue learning see the env's reward alone.
    #: Deep agent only; 0: no bonus.
    count_bonus: float = ranged(0.0, 0.0, 1e6)
    #: Multiplicative decay of count_bonus per finished episode (1: none): beta * decay**e,
    #: so that the pull towards unvisited cells fades as the temperature does.
    count_bonus_decay: float = ranged(1.0, 1e-6, 1.0)


@dataclass(frozen=True)
class ModelConfig:
    """The learned transition model (an ensemble on the encoder's latent and the action)."""

    #: Learn the model (from real one-step transitions, alongside the Q updates).
    enabled: bool = False
    #: Ensemble members.
    members: int = ranged(5, 1, 64)
    #: Hidden width of each member's two hidden layers.
    hidden: int = ranged(128, 1, 65536)
    #: Adam learning rate of the model.
    lr: float = ranged(1e-3, 1e-8, 1.0)


@dataclass(frozen=True)
class DynaConfig:
    """Dyna-style planning: imagined transitions from the model, mixed into the Q updates."""

    #: Plan (needs agent.model.enabled, unless model is "oracle").
    enabled: bool = False
    #: What imagines: "learned" (the transition-model ensemble) or "oracle" (the env's exact
    #: simulator from the stored true state: a perfect model, for measuring what planning
    #: can give at best; no warm-up accuracy gate, nothing dropped).
    model: Literal["learned", "oracle"] = "learned"
    #: Imagined transitions per real one (the paper's 4 planning steps).
    planning_steps: int = ranged(4, 1, 1000)
    #: Model steps per rollout, branched from replayed real states.
    depth: int = ranged(1, 1, 100)
    #: Fraction of each Q batch that is imagined (the real part keeps train.batch_size).
    imagined_fraction: float = ranged(0.5, 0.0, 0.95)
    #: Extra Q updates per real env step on imagined batches alone (Dyna-Q's planning
    #: backups, on top of train.updates_per_step; batches of train.batch_size).
    planning_updates: float = ranged(0.0, 0.0, 100.0)
    #: Capacity of the imagined buffer (kept apart from the real one), team transitions.
    buffer_size: int = ranged(50_000, 1, 10**9)
    #: Real env steps before planning starts.
    warmup_steps: int = ranged(2000, 0, 10**12)
    #: Planning also waits until the model's running move-outcome accuracy reaches this.
    min_accuracy: float = ranged(0.95, 0.0, 1.0)
    #: Drop imagined transitions whose members' move predictions disagree more than this
    #: (Jensen-Shannon divergence, nats).
    max_disagreement: float = ranged(0.1, 0.0, 10.0)


@dataclass(frozen=True)
class ArbitrationConfig:
    """How much the model-based values count: Q_hyb = w Q_MB + (1 - w) Q_MF (algorithm_notes 1)."""

    #: "none": model-free only (w = 0); "lee": w = Lee's P_MB, no learning; "learned": a learned w.
    mode: Literal["none", "lee", "learned"] = "none"
    #: Real env steps before the model-based system enters (then P_MB starts at 0.5).
    warmup_steps: int = ranged(2000, 0, 10**12)
    #: Model steps of the Q_MB lookahead (1: one model step plus the target network's tail;
    #: H > 1 follows the target network's greedy actions through the model, MVE-style).
    lookahead_steps: int = ranged(1, 1, 20)
    #: Pearce-Hall rate of the model-free reliability (per gradient update with
    #: ``rpe_source`` "replay", per finished episode with "episode").
    pearce_hall_rate: float = ranged(0.05, 1e-8, 1.0)
    #: The model-free reliability's evidence: "replay", the RPEs of each replayed batch;
    #: "episode", at each finished episode its discounted return less max_a Q_MF of its first
    #: state (a moved goal shows at the first episode that misses it, where replayed batches,
    #: nearly all of older episodes, hardly change).
    rpe_source: Literal["replay", "episode"] = "replay"
    #: |RPE| at which the model-free system counts as fully surprised.
    rpe_max: float = ranged(10.0, 1e-8, 1e9)
    #: The SPE counts the outcome's reward too where this is > 0: SPE = 1 - p(move) (1 -
    #: min(|r - r_hat| / spe_reward_scale, 1)), r_hat the model's predicted reward, so a
    #: model that has not learned a moved goal's rewards loses reliability as one that
    #: mispredicts moves does; 0: the move alone (Lee's FORWARD learner).
    spe_reward_scale: float = ranged(0.0, 0.0, 1e9)
    #: Bin edges of the state prediction errors (small, medium, large).
    spe_bins: tuple[float, float] = (0.3, 0.7)
    #: Window of the SPE bin counts, in agent transitions (exponential discounting).
    spe_window: float = ranged(320.0, 1.0, 1e12)
    #: Lee dynamics: amplitude of the MF -> MB rate alpha.
    mf_to_mb_amplitude: float = 1.0
    #: alpha at chi_MF = 1.
    mf_to_mb_at_one: float = 0.01
    #: Lee dynamics: amplitude of the MB -> MF rate beta.
    mb_to_mf_amplitude: float = 0.5
    #: beta at chi_MB = 1.
    mb_to_mf_at_one: float = 0.1
    #: Time step of the dynamics per env step.
    dt: float = ranged(0.1, 1e-8, 1.0)
    #: Learned weight w = sigmoid(kappa (chi_MB - chi_MF) + bias): initial kappa.
    kappa_init: float = 5.0
    #: Initial bias.
    bias_init: float = 0.0
    #: Adam learning rate of kappa and bias.
    lr: float = ranged(1e-2, 0.0, 1.0)
    #: The return target y of the learned w's loss (the replay's n-step transitions):
    #: "model_free", the Double DQN target, bootstrapped on the model-free target network;
    #: "hybrid", bootstrapped on max_a of w Q_MB(s', a) + (1 - w) Qbar_MF(s', a) with the
    #: one-step Q_MB (algorithm_notes 1.4 B: a target of Q_MF's own pulls w toward the
    #: model-free system). "hybrid" costs a one-step lookahead over every next state of
    #: each batch.
    target: Literal["model_free", "hybrid"] = "model_free"
    #: Weight of KL(Bern(w) || Bern(P_MB)) in the arbitration loss.
    kl_weight: float = ranged(0.1, 0.0, 1e6)
    #: Gradient updates over which that weight falls linearly to 0 (algorithm_notes 1.4 B:
    #: "0.1, annealed to 0"), so that the learned w leaves Lee's fixed point once the loss
    #: has had time to say where it should go; 0: constant.
    kl_anneal_updates: int = ranged(0, 0, 10**12)


@dataclass(frozen=True)
class MotivationConfig:
    """The motivational gate: the internal state (the battery, env.task.battery_capacity > 0)
    scales the Pavlovian weight and the learning rates."""

    #: Use the gate.
    enabled: bool = False
    #: w_P is multiplied by 1 + pavlovian_gain * (1 - battery): more reflexive as energy runs out.
    pavlovian_gain: float = ranged(1.0, 0.0, 1e6)
    #: Learning rates are multiplied by min_learning_scale + (1 - min_learning_scale) * battery
    #: (the batch's mean level).
    min_learning_scale: float = ranged(0.2, 0.0, 1.0)


@dataclass(frozen=True)
class TabularConfig:
    """The paper's tabular agent (agent.kind = tabular): tables over each agent's true cell."""

    #: Learning rate of Q and of the Pavlovian critic at episode 0 (the paper: 0.55).
    lr_start: float = ranged(0.55, 0.0, 1.0)
    #: Its decay per finished episode (the paper: 0.999).
    lr_decay: float = ranged(0.999, 0.0, 1.0)
    #: Its floor (the paper: 0.08).
    lr_floor: float = ranged(0.08, 0.0, 1.0)
    #: Dyna-Q planning updates per real step, env and agent (the paper: 4; 0: Q-learning).
    planning_steps: int = ranged(4, 0, 1000)
    #: Refuse maps whose tables would need more memory than this, bytes.
    max_table_bytes: int = ranged(2**30, 1, 2**50)


@dataclass(frozen=True)
class AgentConfig:
    """The learning agent."""

    #: "deep": the networks below; "tabular": the paper's tables (agent.tabular; uses
    #: agent.dqn.gamma, agent.pavlovian weight / gamma / cues and agent.exploration).
    kind: Literal["deep", "tabular"] = "deep"
    tabular: TabularConfig = field(default_factory=TabularConfig)
    network: NetworkConfig = field(default_factory=NetworkConfig)
    dqn: DQNConfig = field(default_factory=DQNConfig)
    pavlovian: PavlovianConfig = field(default_factory=PavlovianConfig)
    exploration: ExplorationConfig = field(default_factory=ExplorationConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    dyna: DynaConfig = field(default_factory=DynaConfig)
    arbitration: ArbitrationConfig = field(default_factory=ArbitrationConfig)
    motivation: MotivationConfig = field(default_factory=MotivationConfig)
