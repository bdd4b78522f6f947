import csv
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from pavrl.agents.agent import temperature
from pavrl.agents.tabular import learning_rate, table_bytes
from pavrl.envs import LocalizationConfig, parse_map
from pavrl.envs.oracle import oracle_bound
from pavrl.training.config import ConfigError, load_config
from pavrl.training.evaluate import check_fits, evaluate_greedy, load_agent
from pavrl.training.trainer import Trainer

ROOT = Path(__file__).resolve().parents[1]
TINY = """\
########
#1.....#
#..##..#
#2.#T..#
#..##..#
#3.....#
########
"""


def tiny_config(tmp_path, *overrides):
    (tmp_path / "tiny.txt").write_text(TINY)
    return load_config(
        ROOT / "configs" / "smoke.yaml",
        [
            "agent.kind=tabular",
            f"env.map={tmp_path / 'tiny.txt'}",
            "env.task.peb_threshold_m=0.6",
            "env.task.max_steps=50",
            "env.task.step_penalty=0.1",
            "agent.pavlovian.weight=0.0",
            "train.checkpoint_every=20",
            "train.eval_episodes=2",
            f"train.runs_dir={tmp_path / 'runs'}",
            *overrides,
        ],
    )


def test_schedules_match_the_paper():
    assert learning_rate(0, 0.55, 0.999, 0.08) == 0.55
    assert learning_rate(1000, 0.55, 0.999, 0.08) == pytest.approx(0.55 * 0.999**1000)
    assert learning_rate(1926, 0.55, 0.999, 0.08) > 0.08 and learning_rate(1928, 0.55, 0.999, 0.08) == 0.08
    assert temperature(0, 1.0, 0.999, 0.08) == 1.0
    assert temperature(2400, 1.0, 0.999, 0.08) == pytest.approx(0.0906, abs=1e-4)
    defaults = load_config(ROOT / "configs" / "paper_tabular.yaml").agent
    assert (defaults.tabular.lr_start, defaults.tabular.lr_decay, defaults.tabular.lr_floor) == (
        0.55,
        0.999,
        0.08,
    )
    assert defaults.tabular.planning_steps == 4 and defaults.dqn.gamma == 0.99
    assert (defaults.exploration.start, defaults.exploration.decay, defaults.exploration.floor) == (
        1.0,
        0.999,
        0.08,
    )


@pytest.mark.parametrize("seed", [0, 2])
def test_tabular_agent_learns_a_tiny_map(tmp_path, seed):
    config = tiny_config(tmp_path, "train.episodes=400", f"train.seed={seed}")
    run_dir = Trainer(config).train()
    bound = oracle_bound(parse_map(TINY), config.env.task)
    with (run_dir / "evaluations.csv").open() as handle:
        last = list(csv.DictReader(handle))[-1]
    assert float(last["success_rate"]) == 1.0
    assert bound.steps <= float(last["mean_steps"]) <= 2 * bound.steps
    # The checkpoint's greedy policy, loaded without training machinery, does the same.
    agent = load_agent(run_dir / "checkpoints" / "last.pt")
    report = evaluate_greedy(agent, parse_map(TINY), config.env.task, 2)
    assert report["success_rate"] == 1.0


def test_tabular_resume_continues_exactly(tmp_path):
    # Fixed cue values: the learned ones' exposure phase is a fraction of the budget.
    fixed = "agent.pavlovian.cues.mode=innate"
    straight = Trainer(tiny_config(tmp_path, "train.episodes=16", "train.name=straight", fixed))
    straight.train()
    first = Trainer(tiny_config(tmp_path, "train.episodes=8", "train.name=split", fixed))
    first.train()
    resumed = Trainer.resume(first.run_dir, {"train.episodes": 16})
    assert type(resumed.learner).__name__ == "TabularLearner"
    resumed.train()
    for name, table in straight.agent.state_dict().items():
        assert torch.equal(table, resumed.agent.state_dict()[name]), name
    assert resumed.episodes == straight.episodes


def test_tables_that_do_not_fit_are_refused_before_any_compute(tmp_path):
    config = tiny_config(tmp_path, "agent.tabular.max_table_bytes=1000")
    with pytest.raises(ConfigError, match=r"need .* MiB, over agent.tabular.max_table_bytes"):
        Trainer(config)
    assert not (tmp_path / "runs").exists()
    assert table_bytes(4, 100) == 4 * 100 * 5 * (4 + 8 + 4 + 1 + 1) + 4 * 100 * 4


def test_tabular_checkpoint_refuses_another_map(tmp_path):
    config = tiny_config(tmp_path, "train.episodes=4")
    run_dir = Trainer(config).train()
    from pavrl.envs import BatchedLocalization
    from pavrl.training.checkpoint import CheckpointError

    agent = load_agent(run_dir)
    other = BatchedLocalization(
        parse_map(TINY.replace("#..##..#\n#3", "#......#\n#3")), config=LocalizationConfig()
    )
    with pytest.raises(CheckpointError, match="tables are for another map"):
        check_fits(agent, other, "ckpt")
    result = subprocess.run(
        [sys.executable, "train.py", "--evaluate", str(run_dir), "--episodes", "2"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    assert '"success_rate"' in result.stdout


def test_tabular_value_map_is_the_critic_table(tmp_path):
    from pavrl.training.evaluate import pavlovian_values

    config = tiny_config(tmp_path, "train.episodes=8", "agent.pavlovian.weight=1.0")
    trainer = Trainer(config)
    trainer.train()
    grid_map = parse_map(TINY)
    values = pavlovian_values(load_agent(trainer.run_dir), grid_map, config.env.task)
    table = trainer.agent.v.view(-1, grid_map.height, grid_map.width)
    assert torch.equal(torch.from_numpy(values[:, grid_map.free]).float(), table[:, grid_map.free])
    assert (table[:, grid_map.free] != 0).any(), "the critic learned nothing"
