"""Every config key reaches what it configures.

Each key that no shipped config or study sets is changed here to another valid value, in a
setting where its module is active, and must change what that module produces: the env's
observations, rewards and PEB for task keys, a short training run's logged metrics and
learned parameters for agent keys. A key that is read nowhere fails its case. The last test
checks that the list below covers every such key.
"""

import csv
import dataclasses
import re
import typing
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from pavrl.envs.config import LocalizationConfig
from pavrl.envs.engine import BatchedLocalization
from pavrl.envs.maps import load_map
from pavrl.envs.policies import ShortestPathPolicy
from pavrl.training.checkpoint import load_checkpoint
from pavrl.training.config import Config, load_config
from pavrl.training.trainer import Trainer

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "configs" / "smoke.yaml"

#: Task keys and a value that must change the env's outputs on the paper map.
TASK_KEYS = {
    "no_fix_step_cost": 0.5,
    "contribution_weight": 2.0,
    "contribution_clip": 0.01,
    "success_bonus": 3.0,
    "snr_norm_db": 30.0,
    "radio.tx_power_dbm": 0.0,
    "radio.tx_gain_dbi": 8.0,
    "radio.rx_gain_dbi": 8.0,
    "radio.carrier_hz": 5.8e9,
    "radio.noise_figure_db": 3.0,
    "radio.path_loss_exponent_los": 2.5,
    "radio.path_loss_exponent_nlos": 3.0,
    "radio.min_distance_m": 30.0,
    "radio.min_snr_db": 20.0,
    "radio.max_range_std_m": 0.5,
    "radio.gps_position_var_m2": 4.0,
    "radio.max_peb_m": 50.0,
}

#: Modules switched on for the agent keys' runs: the full agent with learned cues and
#: arbitration, planning from the first step.
FULL = (
    "agent.pavlovian.weight=1.0",
    "agent.pavlovian.cues.mode=learned",
    "agent.model.enabled=true",
    "agent.dyna.enabled=true",
    "agent.dyna.warmup_steps=0",
    "agent.dyna.min_accuracy=0.0",
    "agent.arbitration.mode=learned",
    "agent.arbitration.warmup_steps=0",
)
LEE = (*FULL[:-2], "agent.arbitration.mode=lee", "agent.arbitration.warmup_steps=0")
FIXED_CUES = ("agent.pavlovian.weight=1.0", "agent.pavlovian.cues.mode=innate")
TWO_CHANNELS = (*FIXED_CUES, "agent.pavlovian.channels=two", "agent.pavlovian.weight=30.0")
GATED = (*TWO_CHANNELS, "agent.pavlovian.gate=mf_reliability")
HARD_TARGET = ("agent.dqn.target_update=hard", "agent.dqn.target_period=5")
MOTIVATION = ("env.task.battery_capacity=20", "agent.motivation.enabled=true", "agent.pavlovian.weight=1.0")

#: Agent keys: (the setting that makes the key matter, the changed value).
AGENT_KEYS = {
    "agent.network.conv_channels": (("agent.network.encoder=conv",), "[8, 8]"),
    "agent.dqn.grad_clip": ((), "0.001"),
    "agent.dqn.tau": ((), "0.5"),
    "agent.dqn.target_update": (("agent.dqn.target_period=5",), "hard"),
    "agent.dqn.target_period": (HARD_TARGET, "3"),
    "agent.pavlovian.detach_encoder": (FULL, "false"),
    "agent.pavlovian.cues.innate_values": (FIXED_CUES, "[1.0, -1.0, -0.5]"),
    "agent.pavlovian.cues.learning_fraction": ((*FULL, "train.episodes=6"), "1.0"),
    "agent.pavlovian.cues.scale": (FULL, "4.0"),
    "agent.pavlovian.cues.max_abs": (FULL, "0.001"),
    "agent.dyna.imagined_fraction": (FULL, "0.9"),
    "agent.dyna.max_disagreement": (FULL, "0.0"),
    "agent.arbitration.lookahead_steps": (FULL, "2"),
    "agent.arbitration.pearce_hall_rate": (FULL, "0.5"),
    "agent.arbitration.rpe_source": (FULL, "episode"),
    "agent.pavlovian.successor_value": (FIXED_CUES, "cue_and_value"),  # learned ones start at 0
    "agent.pavlovian.channels": (FIXED_CUES, "two"),
    # An untrained channel's bias is small: w_P large enough that its weight moves actions.
    "agent.pavlovian.approach_weight": (TWO_CHANNELS, "3.0"),
    "agent.pavlovian.withdrawal_weight": (TWO_CHANNELS, "3.0"),
    "agent.pavlovian.gate": (TWO_CHANNELS, "mf_reliability"),
    "agent.pavlovian.gate_rate": (GATED, "0.9"),
    "agent.pavlovian.gate_rpe_max": (GATED, "0.01"),
    "agent.arbitration.rpe_max": (FULL, "0.1"),
    "agent.arbitration.spe_bins": (FULL, "[5.0, 10.0]"),  # an untrained model's errors are large
    "agent.arbitration.spe_window": (FULL, "5.0"),
    "agent.arbitration.mf_to_mb_amplitude": (LEE, "5.0"),
    "agent.arbitration.mf_to_mb_at_one": (LEE, "0.5"),
    "agent.arbitration.mb_to_mf_amplitude": (LEE, "3.0"),
    "agent.arbitration.mb_to_mf_at_one": (LEE, "0.3"),
    "agent.arbitration.dt": (LEE, "1.0"),
    "agent.arbitration.kappa_init": (FULL, "-5.0"),
    "agent.arbitration.bias_init": (FULL, "3.0"),
    "agent.motivation.min_learning_scale": (MOTIVATION, "1.0"),
}


#: Task keys that matter only where the team goes into GPS-denied cells, which its
#: shortest paths to the target avoid: their walk goes to GPS-denied cells instead.
INTO_GPS_DENIED = {"no_fix_step_cost"}


def _env_outputs(options: dict, into_gps_denied: bool = False) -> list[torch.Tensor]:
    """Observations, rewards and PEB of 40 shortest-path steps on the paper map (to the
    target's line of sight, or ``into_gps_denied``, each agent to its own GPS-denied cell)."""
    grid_map = load_map("paper")
    engine = BatchedLocalization(grid_map, 2, seed=0, config=LocalizationConfig.from_options(options))
    goals = None
    if into_gps_denied:
        ys, xs = np.nonzero(grid_map.gps_denied)
        goals = [(int(xs[k]), int(ys[k])) for k in range(0, 4 * 7, 7)]
    walk = ShortestPathPolicy(grid_map, goals=goals)
    outputs = [engine.reset()["observation", "vector"]]
    for _ in range(40):
        out = engine.step(walk(engine.cell))["next"]
        outputs += [out["observation", "vector"], out["reward", "instrumental"], out["info", "peb"]]
    return outputs


def _nested(dotted: str, value) -> dict:
    head, _, rest = dotted.partition(".")
    return {head: _nested(rest, value) if rest else value}


@pytest.mark.parametrize("key", sorted(TASK_KEYS))
def test_every_task_key_changes_the_env(key):
    into = key in INTO_GPS_DENIED
    base, changed = _env_outputs({}, into), _env_outputs(_nested(key, TASK_KEYS[key]), into)
    assert any(not torch.equal(a, b) for a, b in zip(base, changed, strict=True)), key


def _run_outputs(tmp_path: Path, overrides: tuple[str, ...]) -> tuple[list, dict]:
    """A 2-episode run's logged metrics (timings dropped) and its final agent state."""
    budget = (
        f"train.runs_dir={tmp_path}",
        "train.episodes=2",
        "env.num_envs=2",
        "env.task.max_steps=24",
        "train.learning_starts=8",
        "train.batch_size=8",
        "train.checkpoint_every=2",
        "train.eval_episodes=1",
    )
    run_dir = Trainer(load_config(SMOKE, [*budget, *overrides])).train()
    with (run_dir / "metrics.csv").open() as handle:
        rows = [
            {k: v for k, v in row.items() if "second" not in k and "time" not in k}
            for row in csv.DictReader(handle)
        ]
    state = load_checkpoint(run_dir / "checkpoints" / "last.pt")
    return rows, {"agent": state["agent"], "cues": state.get("cues")}


def _differ(a, b) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() != b.keys() or any(_differ(a[k], b[k]) for k in a)
    if isinstance(a, torch.Tensor) and isinstance(b, torch.Tensor):
        return a.shape != b.shape or not torch.equal(a, b)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) != len(b) or any(_differ(x, y) for x, y in zip(a, b, strict=True))
    return a != b


@pytest.fixture(scope="module")
def baselines(tmp_path_factory):
    """The runs of each setting with every key at its default, computed once."""
    cache = {}

    def of(setting: tuple[str, ...]):
        if setting not in cache:
            cache[setting] = _run_outputs(tmp_path_factory.mktemp("base"), setting)
        return cache[setting]

    return of


@pytest.mark.parametrize("key", sorted(AGENT_KEYS))
def test_every_agent_key_changes_training(key, baselines, tmp_path):
    setting, value = AGENT_KEYS[key]
    rows, state = _run_outputs(tmp_path, (*setting, f"{key}={value}"))
    base_rows, base_state = baselines(setting)
    assert _differ(rows, base_rows) or _differ(state, base_state), f"{key}={value} changed nothing"


def _leaf_keys(cls, prefix=""):
    hints = typing.get_type_hints(cls)
    for field in dataclasses.fields(cls):
        if dataclasses.is_dataclass(hints[field.name]):
            yield from _leaf_keys(hints[field.name], f"{prefix}{field.name}.")
        else:
            yield prefix + field.name


def _set_keys(tree, prefix=""):
    if isinstance(tree, dict):
        for key, value in tree.items():
            yield from _set_keys(value, f"{prefix}{key}.")
    else:
        yield prefix[:-1]


def test_every_key_is_set_by_a_shipped_config_a_test_or_a_case_above():
    shipped = set()
    for path in [*ROOT.glob("configs/*.yaml"), *ROOT.glob("experiments/*/*.yaml")]:
        if path.name == "default.yaml":
            continue
        loaded = yaml.safe_load(path.read_text())
        shipped |= set(_set_keys(loaded))
        for condition in (loaded.get("study") or {}).get("conditions", []):
            shipped |= {o.split("=", 1)[0] for o in condition.get("overrides", [])}
    tests = "\n".join(p.read_text() for p in ROOT.glob("tests/*.py") if p.name != Path(__file__).name)
    covered = {f"env.task.{k}" for k in TASK_KEYS} | set(AGENT_KEYS)

    def set_by_a_test(key: str) -> bool:  # an override "key=...", a keyword leaf=... or a {"leaf": ...}
        leaf = re.escape(key.rsplit(".", 1)[-1])
        return (
            f"{key}=" in tests
            or f'"{key}":' in tests
            or re.search(rf'\b{leaf}=|"{leaf}":', tests) is not None
        )

    missing = [k for k in _leaf_keys(Config) if k not in shipped | covered and not set_by_a_test(k)]
    assert not missing, f"keys no config, no test and no case here sets: {missing}"
