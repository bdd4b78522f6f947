"""The run configuration: frozen dataclasses, loaded strictly from YAML plus overrides.

Every key is documented here, where it is defined, and again in ``configs/default.yaml``.
``load_config("configs/x.yaml", ["agent.lr=1e-3"])`` reads a file (unknown keys are
errors naming the file, the dotted key and the closest valid one), applies ``a.b=value``
overrides (values parsed as YAML) and validates ranges.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import yaml

from pavrl.config import build_dataclass
from pavrl.envs.config import LocalizationConfig
from pavrl.envs.maps import expand_map_specs
from pavrl.files import atomic_write_text


class ConfigError(ValueError):
    """A configuration that cannot be used; the message says what and where."""


@dataclass(frozen=True)
class EnvConfig:
    """The world the agents train in."""

    #: Map name (configs/maps/NAME.txt), map file path, or "generated:WxH:SEED".
    map: str = "paper"
    #: Train on a distribution of maps instead of env.map: map specs, where
    #: "generated:WxH:FIRST-LAST" stands for the generated maps of seeds FIRST..LAST. Every
    #: env draws one of them at each reset (a new map every episode); sizes may differ
    #: (the engine pads smaller maps with obstacles). env.map stays the map of the greedy
    #: evaluations (keep it out of this list to measure generalization). Empty: env.map.
    train_maps: tuple[str, ...] = ()
    #: Envs stepped together by the batched engine.
    num_envs: int = 16
    #: Options of the task (rewards, episode length, radio model...).
    task: LocalizationConfig = field(default_factory=LocalizationConfig)


@dataclass(frozen=True)
class NetworkConfig:
    """The shared observation encoder and the heads on its latent."""

    #: Output channels of the two 3x3 convolutions over the patch (the second has stride 2).
    conv_channels: tuple[int, int] = (8, 16)
    #: Width of the encoder's MLP over [patch features, vector] and of every head's hidden layer.
    hidden: int = 64
    #: Size of the latent shared by the instrumental and Pavlovian heads.
    latent: int = 64
    #: One set of parameters for all agents (the agent id is in the observation), or one each.
    share_parameters: bool = True
    #: Octaves of Fourier features of the observed position: sin and cos of 2^k * pi * u
    #: for k < this, u = x / width and y / height, added to the encoder's input (0: the
    #: position as its two numbers only). A network reads cells 1 / side apart as nearly the
    #: same input; with k octaves, cells down to about 2^-k of a side apart look different
    #: (Tancik et al. 2020). The size of the input does not depend on the map's.
    position_octaves: int = 0


@dataclass(frozen=True)
class DQNConfig:
    """Dueling Double DQN on the instrumental reward."""

    #: Discount of the instrumental return.
    gamma: float = 0.99
    #: n-step returns (1: one-step TD).
    n_step: int = 3
    #: Adam learning rate.
    lr: float = 5e-4
    #: Gradient-norm clip of each update (0: no clipping).
    grad_clip: float = 10.0
    #: Huber loss threshold.
    huber_delta: float = 1.0
    #: "soft": Polyak averaging after every update with ``tau``; "hard": copy every ``target_period`` updates.
    target_update: Literal["soft", "hard"] = "soft"
    #: Polyak rate of soft target updates.
    tau: float = 0.005
    #: Updates between hard target copies.
    target_period: int = 1000
    #: Advantage learning's alpha (Bellemare et al. 2016, "Increasing the action gap"): the
    #: target of Q(s, a) loses alpha * (max_b Qbar(s, b) - Qbar(s, a)), which leaves the
    #: greedy action's value as it is and widens each other action's gap to it by up to
    #: 1 / (1 - alpha), so that an argmax policy is less at the mercy of approximation error
    #: where the true gaps are small. 0: Double DQN's own target; 0.9 in the paper's Atari runs.
    advantage_learning: float = 0.0
    #: Finished training episodes before advantage learning applies (0: from the first update);
    #: until then the targets are Double DQN's. Switched on once the softmax has found the
    #: target, the widening cannot lock the policy onto an untrained network's arbitrary gaps.
    advantage_learning_start: int = 0


@dataclass(frozen=True)
class CueConfig:
    """How the Pavlovian system values the radio cues (entered gate, entered GPS-denied, NLOS)."""

    #: "learned": Rescorla-Wagner association of each cue with the instrumental outcome that
    #: follows it (algorithm_notes section 3); "fixed": the paper's values below.
    mode: Literal["learned", "fixed"] = "learned"
    #: The paper's cue values (entered gate, entered GPS-denied, NLOS step) for mode "fixed".
    fixed_values: tuple[float, float, float] = (5.0, -5.0, -2.0)
    #: Fraction of the training episodes during which cue values are learned (then frozen).
    learning_fraction: float = 0.1
    #: Outcome horizon H: an exposure's outcome is the discounted instrumental return of the next H steps.
    horizon: int = 20
    #: Rescorla-Wagner learning rate.
    learning_rate: float = 0.05
    #: Rate of the running mean of outcomes over all steps, the baseline outcomes are compared with.
    baseline_rate: float = 0.05
    #: Cue value = clip(scale * association, -max_abs, max_abs).
    scale: float = 1.0
    #: Bound on a learned cue value's magnitude.
    max_abs: float = 5.0


@dataclass(frozen=True)
class PavlovianConfig:
    """The Pavlovian value network V_P and its bias on action selection."""

    #: Weight w_P of the bias B_P(s, a) in the policy; 0 is the instrumental-only condition.
    weight: float = 1.0
    #: Discount of the Pavlovian value (short: the system is reflexive).
    gamma: float = 0.7
    #: Adam learning rate of the Pavlovian head (it shares the optimizer's parameter groups).
    lr: float = 5e-4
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
    start: float = 1.0
    #: Multiplicative decay per finished episode (the paper: 0.999).
    decay: float = 0.99
    #: Lowest temperature (the paper: 0.08).
    floor: float = 0.08
    #: Count-based bonus beta (reward per agent-step): each agent's instrumental reward in
    #: replay gains beta / sqrt(N), N the visits so far of the cell it arrived in (by the
    #: whole team, over the run, per training map), so that unvisited cells look worth
    #: visiting (pavrl.agents.novelty). Metrics and cue learning see the env's reward alone.
    #: Deep agent only; 0: no bonus.
    count_bonus: float = 0.0
    #: Multiplicative decay of count_bonus per finished episode (1: none): beta * decay**e,
    #: so that the pull towards unvisited cells fades as the temperature does.
    count_bonus_decay: float = 1.0


@dataclass(frozen=True)
class ModelConfig:
    """The learned transition model (an ensemble on the encoder's latent and the action)."""

    #: Learn the model (from real one-step transitions, alongside the Q updates).
    enabled: bool = False
    #: Ensemble members.
    members: int = 5
    #: Hidden width of each member's two hidden layers.
    hidden: int = 128
    #: Adam learning rate of the model.
    lr: float = 1e-3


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
    planning_steps: int = 4
    #: Model steps per rollout, branched from replayed real states.
    depth: int = 1
    #: Fraction of each Q batch that is imagined (the real part keeps train.batch_size).
    imagined_fraction: float = 0.5
    #: Extra Q updates per real env step on imagined batches alone (Dyna-Q's planning
    #: backups, on top of train.updates_per_step; batches of train.batch_size).
    planning_updates: float = 0.0
    #: Capacity of the imagined buffer (kept apart from the real one), team transitions.
    buffer_size: int = 50_000
    #: Real env steps before planning starts.
    warmup_steps: int = 2000
    #: Planning also waits until the model's running move-outcome accuracy reaches this.
    min_accuracy: float = 0.95
    #: Drop imagined transitions whose members' move predictions disagree more than this
    #: (Jensen-Shannon divergence, nats).
    max_disagreement: float = 0.1


@dataclass(frozen=True)
class ArbitrationConfig:
    """How much the model-based values count: Q_hyb = w Q_MB + (1 - w) Q_MF (algorithm_notes 1)."""

    #: "none": model-free only (w = 0); "lee": w = Lee's P_MB, no learning; "learned": a learned w.
    mode: Literal["none", "lee", "learned"] = "none"
    #: Real env steps before the model-based system enters (then P_MB starts at 0.5).
    warmup_steps: int = 2000
    #: Model steps of the Q_MB lookahead (1: one model step plus the target network's tail;
    #: H > 1 follows the target network's greedy actions through the model, MVE-style).
    lookahead_steps: int = 1
    #: Pearce-Hall rate of the model-free reliability.
    pearce_hall_rate: float = 0.05
    #: |RPE| at which the model-free system counts as fully surprised.
    rpe_max: float = 10.0
    #: Bin edges of the state prediction errors (small, medium, large).
    spe_bins: tuple[float, float] = (0.3, 0.7)
    #: Window of the SPE bin counts, in agent transitions (exponential discounting).
    spe_window: float = 320.0
    #: Lee dynamics: amplitude of the MF -> MB rate alpha.
    mf_to_mb_amplitude: float = 1.0
    #: alpha at chi_MF = 1.
    mf_to_mb_at_one: float = 0.01
    #: Lee dynamics: amplitude of the MB -> MF rate beta.
    mb_to_mf_amplitude: float = 0.5
    #: beta at chi_MB = 1.
    mb_to_mf_at_one: float = 0.1
    #: Time step of the dynamics per env step.
    dt: float = 0.1
    #: Learned weight w = sigmoid(kappa (chi_MB - chi_MF) + bias): initial kappa.
    kappa_init: float = 5.0
    #: Initial bias.
    bias_init: float = 0.0
    #: Adam learning rate of kappa and bias.
    lr: float = 1e-2
    #: Weight of KL(Bern(w) || Bern(P_MB)) in the arbitration loss.
    kl_weight: float = 0.1


@dataclass(frozen=True)
class MotivationConfig:
    """The motivational gate: the internal state (the battery, env.task.battery_capacity > 0)
    scales the Pavlovian weight and the learning rates."""

    #: Use the gate.
    enabled: bool = False
    #: w_P is multiplied by 1 + pavlovian_gain * (1 - battery): more reflexive as energy runs out.
    pavlovian_gain: float = 1.0
    #: Learning rates are multiplied by min_learning_scale + (1 - min_learning_scale) * battery
    #: (the batch's mean level).
    min_learning_scale: float = 0.2


@dataclass(frozen=True)
class TabularConfig:
    """The paper's tabular agent (agent.kind = tabular): tables over each agent's true cell."""

    #: Learning rate of Q and of the Pavlovian critic at episode 0 (the paper: 0.55).
    lr_start: float = 0.55
    #: Its decay per finished episode (the paper: 0.999).
    lr_decay: float = 0.999
    #: Its floor (the paper: 0.08).
    lr_floor: float = 0.08
    #: Dyna-Q planning updates per real step, env and agent (the paper: 4; 0: Q-learning).
    planning_steps: int = 4
    #: Refuse maps whose tables would need more memory than this, bytes.
    max_table_bytes: int = 2**30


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


@dataclass(frozen=True)
class TrainConfig:
    """Budgets, replay and bookkeeping."""

    #: Run name: results go to ``<runs_dir>/<name>``.
    name: str = "default"
    #: Folder of run folders.
    runs_dir: str = "runs"
    #: Seed of everything (networks, engine, sampling).
    seed: int = 0
    #: Torch device ("cpu", "cuda", "cuda:1", ...).
    device: str = "cpu"
    #: Finished episodes to train for (over all envs).
    episodes: int = 200
    #: Stop after this many batched env steps as well (0: no step limit).
    max_env_steps: int = 0
    #: Replay capacity, in team transitions (one env step of all agents).
    buffer_size: int = 50_000
    #: Prioritized replay (alpha 0.6, beta 0.4) instead of uniform.
    prioritized: bool = False
    #: Team transitions per gradient update.
    batch_size: int = 64
    #: Gradient updates per env step (of all envs).
    updates_per_step: float = 0.5
    #: Env steps collected before the first update.
    learning_starts: int = 500
    #: Checkpoint every this many finished episodes (and at the end).
    checkpoint_every: int = 50
    #: Keep this many latest checkpoints (the best by evaluation success is kept apart).
    keep_checkpoints: int = 3
    #: Also checkpoint at the first moment these many episodes have finished, kept apart from
    #: the rotation as checkpoints/snapshot_<episodes>.pt (e.g. for the Pavlovian value maps).
    snapshot_episodes: tuple[int, ...] = ()
    #: Save the replay buffer in checkpoints (large; resume then continues exactly).
    save_buffer: bool = False
    #: Evaluation episodes at each checkpoint (the policy of ``eval_network`` at
    #: ``eval_temperature``), for choosing the best (0: none).
    eval_episodes: int = 8
    #: Softmax temperature of the evaluation policy (checkpoint evaluations, ``--evaluate``,
    #: generalization); 0: the argmax. In a deterministic env an argmax policy repeats any
    #: loop of its values forever, where a little randomness steps off it; DQN's own
    #: protocol evaluates with epsilon = 0.05 for this reason (Mnih et al. 2015).
    eval_temperature: float = 0.0
    #: The network whose policy evaluations measure and ``load_agent`` serves: "online", the
    #: network being trained, or "target", its Polyak average (agent.dqn.target_update soft),
    #: which moves slower than the online network's policy does between updates; "better":
    #: each checkpoint evaluates both and serves the one that scores higher (twice the
    #: evaluation episodes; which one acts better differs between maps, RESULTS.md). Deep
    #: agent only.
    eval_network: Literal["online", "target", "better"] = "online"
    #: Print a progress line every this many seconds (0: never).
    progress_seconds: float = 5.0
    #: Torch intra-op threads (0: torch's default).
    threads: int = 0
    #: How lockstep training (many runs in one process) evaluates its K runs' observation
    #: encoders: "per_run", one run after another inside torch.vmap (on CPU 1.7x faster at
    #: K = 64 than "vmap", BENCHMARKS.md); "vmap", torch.vmap's own rule, one grouped
    #: convolution for the K runs (few kernel launches, meant for GPUs); "auto": "per_run"
    #: on CPU, "vmap" on other devices. Both compute the same values.
    lockstep_encoder: Literal["auto", "per_run", "vmap"] = "auto"


@dataclass(frozen=True)
class Config:
    """A whole run."""

    env: EnvConfig = field(default_factory=EnvConfig)
    agent: AgentConfig = field(default_factory=AgentConfig)
    train: TrainConfig = field(default_factory=TrainConfig)


#: The options a resume may change (``--resume RUN k=v``): budgets, checkpointing,
#: evaluation, logging and threads. Every other option shapes the saved state (map, env
#: count, networks, agent kind, learning rules, seeds...) and is refused on resume.
RESUMABLE_KEYS: tuple[str, ...] = (
    "train.episodes",
    "train.max_env_steps",
    "train.checkpoint_every",
    "train.keep_checkpoints",
    "train.snapshot_episodes",
    "train.save_buffer",
    "train.eval_episodes",
    "train.eval_temperature",
    "train.eval_network",
    "train.progress_seconds",
    "train.threads",
)

_RANGES: dict[str, tuple[float, float]] = {
    "env.num_envs": (1, 65536),
    "agent.dqn.gamma": (0.0, 1.0),
    "agent.dqn.n_step": (1, 100),
    "agent.dqn.lr": (1e-8, 1.0),
    "agent.dqn.grad_clip": (0.0, 1e9),
    "agent.dqn.huber_delta": (1e-6, 1e9),
    "agent.dqn.tau": (1e-6, 1.0),
    "agent.dqn.target_period": (1, 10**9),
    # alpha = 1 would drop the Bellman backup's contraction (Bellemare et al. 2016 need alpha < 1).
    "agent.dqn.advantage_learning": (0.0, 0.99),
    "agent.dqn.advantage_learning_start": (0, 10**9),
    "agent.pavlovian.gamma": (0.0, 1.0),
    "agent.pavlovian.lr": (1e-8, 1.0),
    "agent.pavlovian.weight": (0.0, 1e6),
    "agent.pavlovian.cues.learning_fraction": (0.0, 1.0),
    "agent.pavlovian.cues.horizon": (1, 10_000),
    "agent.pavlovian.cues.learning_rate": (1e-8, 1.0),
    "agent.pavlovian.cues.baseline_rate": (1e-8, 1.0),
    "agent.pavlovian.cues.max_abs": (0.0, 1e6),
    "agent.exploration.start": (1e-6, 1e6),
    "agent.exploration.decay": (1e-6, 1.0),
    "agent.exploration.floor": (1e-6, 1e6),
    "agent.exploration.count_bonus": (0.0, 1e6),
    "agent.exploration.count_bonus_decay": (1e-6, 1.0),
    "agent.network.hidden": (1, 65536),
    "agent.model.members": (1, 64),
    "agent.model.hidden": (1, 65536),
    "agent.model.lr": (1e-8, 1.0),
    "agent.motivation.pavlovian_gain": (0.0, 1e6),
    "agent.motivation.min_learning_scale": (0.0, 1.0),
    "agent.arbitration.warmup_steps": (0, 10**12),
    "agent.arbitration.pearce_hall_rate": (1e-8, 1.0),
    "agent.arbitration.lookahead_steps": (1, 20),
    "agent.arbitration.rpe_max": (1e-8, 1e9),
    "agent.arbitration.spe_window": (1.0, 1e12),
    "agent.arbitration.dt": (1e-8, 1.0),
    "agent.arbitration.lr": (0.0, 1.0),
    "agent.arbitration.kl_weight": (0.0, 1e6),
    "agent.dyna.planning_steps": (1, 1000),
    "agent.tabular.lr_start": (0.0, 1.0),
    "agent.tabular.lr_decay": (0.0, 1.0),
    "agent.tabular.lr_floor": (0.0, 1.0),
    "agent.tabular.planning_steps": (0, 1000),
    "agent.tabular.max_table_bytes": (1, 2**50),
    "agent.dyna.depth": (1, 100),
    "agent.dyna.imagined_fraction": (0.0, 0.95),
    "agent.dyna.planning_updates": (0.0, 100.0),
    "agent.dyna.buffer_size": (1, 10**9),
    "agent.dyna.warmup_steps": (0, 10**12),
    "agent.dyna.min_accuracy": (0.0, 1.0),
    "agent.dyna.max_disagreement": (0.0, 10.0),
    "agent.network.latent": (1, 65536),
    # Past 2^16 cells per side a float32 position has no finer digits to encode.
    "agent.network.position_octaves": (0, 16),
    "train.episodes": (1, 10**9),
    "train.max_env_steps": (0, 10**12),
    "train.buffer_size": (1, 10**9),
    "train.batch_size": (1, 10**7),
    "train.updates_per_step": (0.0, 1000.0),
    "train.learning_starts": (0, 10**12),
    "train.checkpoint_every": (1, 10**9),
    "train.keep_checkpoints": (1, 1000),
    "train.eval_episodes": (0, 10**6),
    "train.eval_temperature": (0.0, 1e6),
    "train.progress_seconds": (0.0, 1e9),
    "train.threads": (0, 1024),
}


def _get(config: Any, dotted: str) -> Any:
    for part in dotted.split("."):
        config = getattr(config, part)
    return config


def validate(config: Config, where: str) -> Config:
    """Check value ranges; raise ConfigError showing the value and the allowed range."""
    for key, (lo, hi) in _RANGES.items():
        value = _get(config, key)
        if not lo <= value <= hi:
            raise ConfigError(f"{where}: {key} = {value!r} is outside the allowed range [{lo}, {hi}]")
    for channels in config.agent.network.conv_channels:
        if channels < 1:
            raise ConfigError(
                f"{where}: agent.network.conv_channels = "
                f"{list(config.agent.network.conv_channels)}: channels must be >= 1"
            )
    if config.agent.exploration.floor > config.agent.exploration.start:
        raise ConfigError(
            f"{where}: agent.exploration.floor = {config.agent.exploration.floor} is above "
            f"agent.exploration.start = {config.agent.exploration.start}"
        )
    if config.agent.kind == "tabular" and config.agent.exploration.count_bonus > 0:
        raise ConfigError(
            f"{where}: agent.exploration.count_bonus = {config.agent.exploration.count_bonus} "
            "applies to the deep agent; the tabular agent explores by its zero-initialized "
            "tables (set it to 0)"
        )
    if config.agent.motivation.enabled and not config.env.task.battery_capacity > 0:
        raise ConfigError(
            f"{where}: agent.motivation.enabled = true needs env.task.battery_capacity > 0 "
            "(the gate reads the battery)"
        )
    if config.agent.arbitration.mode != "none" and not config.agent.model.enabled:
        raise ConfigError(
            f"{where}: agent.arbitration.mode = {config.agent.arbitration.mode!r} needs "
            "agent.model.enabled = true (Q_MB looks ahead through the learned model)"
        )
    dqn = config.agent.dqn
    if dqn.advantage_learning_start > 0 and not dqn.advantage_learning > 0:
        raise ConfigError(
            f"{where}: agent.dqn.advantage_learning_start = {dqn.advantage_learning_start} needs "
            "agent.dqn.advantage_learning > 0 (it says when advantage learning's alpha applies)"
        )
    dyna = config.agent.dyna
    if dyna.planning_updates > 0 and not dyna.enabled:
        raise ConfigError(
            f"{where}: agent.dyna.planning_updates = {dyna.planning_updates} needs agent.dyna.enabled = true "
            "(the backups train on imagined transitions)"
        )
    if dyna.enabled and dyna.model == "learned" and not config.agent.model.enabled:
        raise ConfigError(
            f"{where}: agent.dyna.enabled = true needs agent.model.enabled = true "
            "(planning uses the learned model; agent.dyna.model = oracle plans with the exact simulator)"
        )
    if config.agent.kind == "tabular" and (
        config.agent.model.enabled or config.agent.dyna.enabled or config.agent.arbitration.mode != "none"
    ):
        raise ConfigError(
            f"{where}: agent.kind = tabular plans with its own Dyna-Q tables (agent.tabular.planning_steps); "
            "agent.model, agent.dyna and agent.arbitration are for the deep agent"
        )
    if config.env.train_maps:
        try:
            specs = expand_map_specs(config.env.train_maps)
        except ValueError as error:
            raise ConfigError(f"{where}: env.train_maps: {error}") from None
        if config.agent.kind == "tabular":
            raise ConfigError(
                f"{where}: env.train_maps ({len(specs)} maps) needs the deep agent: the tabular agent's "
                "tables are over one map's cells"
            )
    if config.agent.kind == "tabular" and config.train.eval_network != "online":
        raise ConfigError(
            f"{where}: train.eval_network = {config.train.eval_network!r} needs the deep agent "
            "(the tabular agent has no target network)"
        )
    if config.train.eval_network == "better" and not config.train.eval_episodes:
        raise ConfigError(
            f"{where}: train.eval_network = 'better' chooses by the checkpoint evaluations; "
            "train.eval_episodes = 0 runs none"
        )
    if any(e < 1 for e in config.train.snapshot_episodes):
        raise ConfigError(
            f"{where}: train.snapshot_episodes = {list(config.train.snapshot_episodes)} must be >= 1"
        )
    name = config.train.name
    if name in ("", ".", "..") or any(sep in name for sep in ("/", "\\", os.sep)) or "\0" in name:
        raise ConfigError(
            f"{where}: train.name = {name!r} must be a plain folder name (no path separators, "
            "not '.' or '..'): the run goes to <train.runs_dir>/<train.name>"
        )
    return config


def set_dotted(tree: dict[str, Any], dotted: str, value: Any) -> None:
    """Set ``tree[a][b]... = value`` for ``dotted`` "a.b...", making missing sections."""
    parts = dotted.split(".")
    node = tree
    for part in parts[:-1]:
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        if not isinstance(child, dict):
            raise ConfigError(f"override {dotted}: {part!r} is a value, not a section")
        node = child
    node[parts[-1]] = value


def parse_override(text: str) -> tuple[str, Any]:
    """``"a.b=value"`` -> ("a.b", value parsed as YAML)."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key or any(not part.isidentifier() for part in key.split(".")):
        raise ConfigError(f"malformed override {text!r}: expected dotted.key=value")
    try:
        value = yaml.safe_load(raw) if raw.strip() else None
    except yaml.YAMLError as error:
        raise ConfigError(f"override {text!r}: the value is not valid YAML ({error})") from None
    return key, value


def config_from_dict(tree: dict[str, Any] | None, where: str) -> Config:
    """Build and validate a Config from a nested mapping."""
    try:
        config = build_dataclass(Config, tree or {}, where)
    except (ValueError, TypeError) as error:
        raise ConfigError(str(error)) from None
    return validate(config, where)


def load_config(path: str | Path | None = None, overrides: list[str] | tuple[str, ...] = ()) -> Config:
    """Read a YAML config (None: all defaults) and apply ``dotted.key=value`` overrides."""
    tree: dict[str, Any] = {}
    where = "defaults"
    if path is not None:
        path = Path(path)
        where = str(path)
        if not path.is_file():
            raise ConfigError(f"config file not found: {path}")
        try:
            loaded = yaml.safe_load(path.read_text())
        except yaml.YAMLError as error:
            raise ConfigError(f"{path}: not valid YAML ({error})") from None
        if loaded is not None and not isinstance(loaded, dict):
            raise ConfigError(f"{path}: the top level must be a mapping of sections")
        tree = loaded or {}
    for text in overrides:
        key, value = parse_override(text)
        set_dotted(tree, key, value)
    if overrides:
        where = f"{where} with overrides {' '.join(overrides)}"
    return config_from_dict(tree, where)


def to_dict(config: Any) -> Any:
    """Plain data (dicts, lists, numbers, strings) of a config dataclass."""
    if dataclasses.is_dataclass(config):
        return {f.name: to_dict(getattr(config, f.name)) for f in dataclasses.fields(config)}
    if isinstance(config, tuple):
        return [to_dict(v) for v in config]
    return config


def flat_options(config: Any) -> dict[str, Any]:
    """Every option of a config dataclass as {"dotted.key": plain value}."""
    flat: dict[str, Any] = {}

    def walk(tree: dict, prefix: str) -> None:
        for key, value in tree.items():
            if isinstance(value, dict):
                walk(value, f"{prefix}{key}.")
            else:
                flat[f"{prefix}{key}"] = value

    walk(to_dict(config), "")
    return flat


def save_config(config: Config, path: str | Path) -> None:
    """Write the resolved config as YAML (atomically)."""
    atomic_write_text(path, yaml.safe_dump(to_dict(config), sort_keys=False))


def _field_comments(cls: type) -> dict[str, str]:
    """The ``#:`` comment lines above each field of a dataclass, from its source."""
    import inspect

    comments: dict[str, str] = {}
    pending: list[str] = []
    for line in inspect.getsource(cls).splitlines():
        text = line.strip()
        if text.startswith("#:"):
            pending.append(text[2:].strip())
        elif ":" in text and not text.startswith(("#", '"', "def", "class", "@")) and pending:
            comments[text.split(":")[0].strip()] = " ".join(pending)
            pending = []
        elif not text.startswith("#:"):
            pending = []
    return comments


DEFAULT_YAML_HEADER = """\
# pavrl: every config key at its default, with its meaning. Generated from
# pavrl/training/config.py by `python -m pavrl.training.config > configs/default.yaml`
# (a test keeps the two equal). Other configs set only what differs from this.
"""


def render_defaults(cls: type = Config, indent: int = 0) -> str:
    """YAML of every key of ``cls`` at its default, each with its documentation as a comment."""
    import typing

    lines: list[str] = []
    comments = _field_comments(cls)
    hints = typing.get_type_hints(cls)
    instance = cls()
    pad = " " * indent
    for f in dataclasses.fields(cls):
        doc = comments.get(f.name) or (hints[f.name].__doc__ or "").strip().splitlines()[0]
        for chunk in _wrap(doc, 100 - indent):
            lines.append(f"{pad}# {chunk}")
        value = getattr(instance, f.name)
        if dataclasses.is_dataclass(value):
            lines.append(f"{pad}{f.name}:")
            lines.append(render_defaults(type(value), indent + 2))
        else:
            dumped = yaml.safe_dump(to_dict(value), default_flow_style=True).strip()
            if dumped.endswith("\n..."):
                dumped = dumped[:-4].strip()
            lines.append(f"{pad}{f.name}: {dumped.removesuffix('...').strip()}")
    return "\n".join(lines)


def _wrap(text: str, width: int) -> list[str]:
    import textwrap

    return textwrap.wrap(text, width) or [""]


if __name__ == "__main__":
    print(DEFAULT_YAML_HEADER + render_defaults())
