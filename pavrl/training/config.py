"""The run configuration: frozen dataclasses, loaded strictly from YAML plus overrides.

Every key is documented here, where it is defined, and again in ``configs/default.yaml``.
``load_config("configs/x.yaml", ["agent.lr=1e-3"])`` reads a file (unknown keys are
errors naming the file, the dotted key and the closest valid one), applies ``a.b=value``
overrides (values parsed as YAML) and validates ranges.
"""

from __future__ import annotations

import copy
import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import yaml

from pavrl.config import DuplicateKeyError, build_dataclass, load_yaml, out_of_range, ranged
from pavrl.config.agent import AgentConfig
from pavrl.envs.config import LocalizationConfig
from pavrl.envs.engine import MAX_SEED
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
    num_envs: int = ranged(16, 1, 65536)
    #: Options of the task (rewards, episode length, radio model...).
    task: LocalizationConfig = field(default_factory=LocalizationConfig)
    #: The nonstationary regime (with env.task.target_sites): the target moves on to the
    #: next site every this many training episodes of a run, and the greedy evaluations
    #: follow it (0: it stays at the map's own target).
    target_switch_episodes: int = ranged(0, 0, 10**9)
    #: With env.task.slip_probability and target_switch_episodes: moves slip only in every
    #: other block of target_switch_episodes episodes (blocks 1, 3, ...), so that blocks
    #: with and without transition noise alternate (false: they always slip).
    slip_in_alternate_blocks: bool = False


@dataclass(frozen=True)
class TrainConfig:
    """Budgets, replay and bookkeeping."""

    #: Run name: results go to ``<runs_dir>/<name>``.
    name: str = "default"
    #: Folder of run folders.
    runs_dir: str = "runs"
    #: Seed of everything (networks, engine, sampling); the run also uses seed + 1 to + 3.
    seed: int = ranged(0, 0, MAX_SEED)
    #: Torch device ("cpu", "cuda", "cuda:1", ...).
    device: str = "cpu"
    #: Finished episodes to train for (over all envs).
    episodes: int = ranged(200, 1, 10**9)
    #: Episodes the schedules set by a share of training span: the cue-learning phase
    #: (agent.pavlovian.cues.learning_fraction) and w_P's fade (agent.pavlovian.fade_fraction).
    #: 0: ``episodes`` as the run starts. A run records the value it started with (its
    #: config.yaml and checkpoints), so a resume with a new ``episodes`` continues the same
    #: schedules rather than stretching them.
    schedule_episodes: int = ranged(0, 0, 10**9)
    #: Stop after this many batched env steps as well (0: no step limit).
    max_env_steps: int = ranged(0, 0, 10**12)
    #: Replay capacity, in team transitions (one env step of all agents).
    buffer_size: int = ranged(50_000, 1, 10**9)
    #: Prioritized replay (alpha 0.6, beta 0.4) instead of uniform.
    prioritized: bool = False
    #: Team transitions per gradient update.
    batch_size: int = ranged(64, 1, 10**7)
    #: Gradient updates per env step (of all envs).
    updates_per_step: float = ranged(0.5, 0.0, 1000.0)
    #: Env steps collected before the first update.
    learning_starts: int = ranged(500, 0, 10**12)
    #: Checkpoint every this many finished episodes (and at the end).
    checkpoint_every: int = ranged(50, 1, 10**9)
    #: Keep this many latest checkpoints (the best by evaluation success is kept apart).
    keep_checkpoints: int = ranged(3, 1, 1000)
    #: Also checkpoint at the first moment these many episodes have finished, kept apart from
    #: the rotation as checkpoints/snapshot_<episodes>.pt (e.g. for the Pavlovian value maps).
    snapshot_episodes: tuple[int, ...] = ()
    #: Save the replay buffer in checkpoints (large; resume then continues exactly).
    save_buffer: bool = False
    #: Evaluation episodes at each checkpoint (the policy of ``eval_network`` at
    #: ``eval_temperature``), for choosing the best (0: none).
    eval_episodes: int = ranged(8, 0, 10**6)
    #: Softmax temperature of the evaluation policy (checkpoint evaluations, ``--evaluate``,
    #: generalization); 0: the argmax. In a deterministic env an argmax policy repeats any
    #: loop of its values forever, where a little randomness steps off it; DQN's own
    #: protocol evaluates with epsilon = 0.05 for this reason (Mnih et al. 2015).
    eval_temperature: float = ranged(0.0, 0.0, 1e6)
    #: The network whose policy evaluations measure and ``load_agent`` serves: "online", the
    #: network being trained, or "target", its Polyak average (agent.dqn.target_update soft),
    #: which moves slower than the online network's policy does between updates; "better":
    #: each checkpoint evaluates both and serves the one that scores higher (twice the
    #: evaluation episodes; which one acts better differs between maps, RESULTS.md). Deep
    #: agent only.
    eval_network: Literal["online", "target", "better"] = "online"
    #: Print a progress line every this many seconds (0: never).
    progress_seconds: float = ranged(5.0, 0.0, 1e9)
    #: Torch intra-op threads (0: torch's default).
    threads: int = ranged(0, 0, 1024)
    #: How lockstep training (many runs in one process) evaluates its K runs' observation
    #: encoders: "per_run", one run after another inside torch.vmap (on CPU 1.7x faster at
    #: K = 64 than "vmap", BENCHMARKS.md); "vmap", torch.vmap's own rule, one grouped
    #: convolution for the K runs (few kernel launches, meant for GPUs); "auto": "per_run"
    #: for a convolutional encoder on CPU, else "vmap" (agent.network.encoder "mlp" is
    #: batched matmuls under vmap). Both compute the same values.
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


def validate(config: Config, where: str) -> Config:
    """Check value ranges; raise ConfigError showing the value and the allowed range."""
    outside = out_of_range(config)
    if outside:
        key, value, lo, hi = outside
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
    env = config.env
    if env.target_switch_episodes and not env.task.target_sites:
        raise ConfigError(
            f"{where}: env.target_switch_episodes = {env.target_switch_episodes} moves the target "
            "among env.task.target_sites, which is empty"
        )
    if env.task.target_sites and config.agent.kind == "tabular":
        raise ConfigError(
            f"{where}: env.task.target_sites needs the deep agent: the tabular agent's tables "
            "index the cells of one map"
        )
    if env.slip_in_alternate_blocks and not (env.target_switch_episodes and env.task.slip_probability > 0):
        raise ConfigError(
            f"{where}: env.slip_in_alternate_blocks needs env.target_switch_episodes > 0 (the blocks) "
            "and env.task.slip_probability > 0 (the slips)"
        )
    if config.agent.kind == "tabular" and config.agent.pavlovian.cues.baseline == "state_value":
        raise ConfigError(
            f"{where}: agent.pavlovian.cues.baseline = state_value needs the deep agent's Q "
            "network; the tabular agent's cues use the running mean (set it to running_mean)"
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
    arbitration = config.agent.arbitration
    for rate in ("mf_to_mb", "mb_to_mf"):
        amplitude, at_one = getattr(arbitration, f"{rate}_amplitude"), getattr(arbitration, f"{rate}_at_one")
        if not 0 < at_one < amplitude:
            # Lee's rate A / (1 + exp(log(A / a - 1) chi)) equals a at chi = 1 only for 0 < a < A.
            raise ConfigError(
                f"{where}: agent.arbitration.{rate}_at_one = {at_one} must lie in (0, "
                f"agent.arbitration.{rate}_amplitude = {amplitude})"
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
    if config.agent.kind == "deep" and config.train.buffer_size < env.num_envs:
        raise ConfigError(
            f"{where}: train.buffer_size = {config.train.buffer_size} is below env.num_envs = "
            f"{env.num_envs}: the replay must hold one step's transitions"
        )
    if dyna.enabled and dyna.buffer_size < dyna.planning_steps * env.num_envs:
        raise ConfigError(
            f"{where}: agent.dyna.buffer_size = {dyna.buffer_size} is below agent.dyna.planning_steps "
            f"x env.num_envs = {dyna.planning_steps * env.num_envs}: the imagined replay must hold "
            "one step's imagined transitions"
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


def with_fixed_schedules(config: Config) -> Config:
    """``config`` with ``train.schedule_episodes`` fixed: 0 (not yet fixed) made
    ``train.episodes``, as a run does when it starts (:data:`TrainConfig.schedule_episodes`)."""
    if config.train.schedule_episodes:
        return config
    train = dataclasses.replace(config.train, schedule_episodes=config.train.episodes)
    return dataclasses.replace(config, train=train)


def stored_config(tree: dict[str, Any], where: str) -> Config:
    """The Config a run stored (a checkpoint's ``config`` or a run folder's config.yaml).

    A config stored before ``agent.network.encoder`` had to be named says "auto": the run
    trained the convolutional encoder (a lockstep shard stored the encoder it resolved), so
    it loads as "conv"; one stored before the innate cue values had their name says
    ``cues.mode`` "fixed" and ``cues.fixed_values``, which load as "innate" and
    ``innate_values``; one stored before ``train.schedule_episodes`` spanned its schedules
    over its ``train.episodes``. Everything else is validated as :func:`config_from_dict` does.
    """
    network = (tree.get("agent") or {}).get("network") or {}
    if network.get("encoder") == "auto":
        tree = copy.deepcopy(tree)
        tree["agent"]["network"]["encoder"] = "conv"
    cues = ((tree.get("agent") or {}).get("pavlovian") or {}).get("cues") or {}
    if cues.get("mode") == "fixed" or "fixed_values" in cues:  # the innate values' older names
        tree = copy.deepcopy(tree)
        renamed = tree["agent"]["pavlovian"]["cues"]
        if renamed.get("mode") == "fixed":
            renamed["mode"] = "innate"
        if "fixed_values" in renamed:
            renamed["innate_values"] = renamed.pop("fixed_values")
    # (One stored before train.schedule_episodes: its schedules spanned its train.episodes.)
    return with_fixed_schedules(config_from_dict(tree, where))


def read_run_config(path: str | Path) -> Config:
    """The Config of a run folder's config.yaml (``path``), as :func:`stored_config` reads it."""
    path = Path(path)
    try:
        tree = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as error:
        raise ConfigError(f"{path}: cannot read the run's config ({error})") from None
    if not isinstance(tree, dict):
        raise ConfigError(f"{path}: the run's config is not a mapping of sections")
    return stored_config(tree, str(path))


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
            loaded = load_yaml(path.read_text())
        except DuplicateKeyError as error:
            raise ConfigError(f"{path}, {error}") from None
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
    # libyaml's emitter where PyYAML has it: the same text, a quarter of the time (a shard
    # writes one per run it starts).
    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
    atomic_write_text(path, yaml.dump(to_dict(config), Dumper=dumper, sort_keys=False))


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
        if "range" in f.metadata:
            low, high = f.metadata["range"]
            doc += f" Allowed: [{low:g}, {high:g}]."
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
