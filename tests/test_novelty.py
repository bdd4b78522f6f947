"""The count-based exploration bonus: visit counts per run, map and cell, and their reward."""

import math
from collections import Counter

import pytest
import torch
from tensordict import TensorDict

from pavrl.agents.novelty import VisitCounts
from pavrl.envs.engine import BatchedLocalization
from pavrl.envs.maps import map_from_spec
from pavrl.training.config import ConfigError, load_config
from pavrl.training.trainer import Trainer


def info(positions, maps):
    positions = torch.tensor(positions)
    return TensorDict(
        {"position": positions, "map_index": torch.tensor(maps)}, batch_size=[positions.shape[0]]
    )


def test_counts_are_kept_per_run_and_map_and_shared_by_a_runs_agents_and_envs():
    # 2 runs x 2 envs, 2 agents, 2 maps of 3 x 2 cells.
    visits = VisitCounts(runs=2, num_maps=2, width=3, height=2, envs_per_run=2, bonus=0.5, device="cpu")
    # Run 0: env 0's two agents in (1, 0) of map 0, env 1's first in it too but on map 1.
    # Run 1: both envs' first agents in (1, 0) of map 0.
    step = info(
        [[[1, 0], [1, 0]], [[1, 0], [2, 1]], [[1, 0], [0, 1]], [[1, 0], [0, 0]]],
        [0, 1, 0, 0],
    )
    bonus = visits.observe(step)
    expected = [[0.5 / math.sqrt(2)] * 2, [0.5, 0.5], [0.5 / math.sqrt(2), 0.5], [0.5 / math.sqrt(2), 0.5]]
    torch.testing.assert_close(bonus, torch.tensor(expected))
    run0 = visits.table(0)
    assert run0[0, 0, 1] == 2 and run0[1, 0, 1] == 1 and run0[1, 1, 2] == 1 and run0.sum() == 4
    # Counts go on over steps; a restarted run forgets its own visits only.
    again = visits.observe(step)
    assert again[0, 0] == pytest.approx(0.5 / 2.0)  # 4 visits
    visits.restart(0)
    assert visits.table(0).sum() == 0 and visits.table(1).sum() == 8
    # Envs left out (lockstep's idle slots) count nothing.
    visits.observe(step, counted=torch.tensor([True, False, False, False]))
    assert visits.table(0).sum() == 2 and visits.table(1).sum() == 8
    with pytest.raises(ValueError, match="do not fit"):
        visits.load_state_dict({"counts": torch.zeros(5)})


def test_the_bonus_decays_with_each_runs_own_episodes():
    visits = VisitCounts(
        runs=2, num_maps=1, width=3, height=2, envs_per_run=1, bonus=0.5, device="cpu", decay=0.5
    )
    step = info([[[0, 0]], [[0, 0]]], [0, 0])
    torch.testing.assert_close(visits.observe(step, torch.tensor([0, 2])), torch.tensor([[0.5], [0.125]]))
    # Both runs' second visit, after 1 episode each (an int: every run alike).
    torch.testing.assert_close(visits.observe(step, 1), torch.full((2, 1), 0.25 / math.sqrt(2)))


def test_the_step_info_names_the_map_an_ending_episode_played():
    maps = [map_from_spec("generated:16x16:0"), map_from_spec("generated:16x16:1")]
    engine = BatchedLocalization(maps, num_envs=8, seed=0, config=load_config("configs/smoke.yaml").env.task)
    engine.reset()
    generator = torch.Generator().manual_seed(0)
    redrawn = 0
    for _ in range(120):
        played = engine.env_map.clone()
        out = engine.step(torch.randint(0, 5, (8, engine.num_agents), generator=generator))
        # Recorded before the automatic reset draws the next map.
        assert torch.equal(out["next", "info", "map_index"], played)
        redrawn += int((engine.env_map != played)[out["next", "done"]].sum())
    assert redrawn > 0, "no ending episode was followed by the other map: the test shows nothing"


def test_the_trainer_adds_the_decaying_bonus_of_each_arrival_to_the_replayed_reward(tmp_path):
    beta, decay = 0.5, 0.9
    config = load_config(
        "configs/smoke.yaml",
        [
            f"train.runs_dir={tmp_path}",
            "train.episodes=6",
            "train.eval_episodes=0",
            "agent.dqn.n_step=1",
            f"agent.exploration.count_bonus={beta}",
            f"agent.exploration.count_bonus_decay={decay}",
            "env.train_maps=[generated:16x16:0-1]",
        ],
    )
    trainer = Trainer(config)
    width, height = trainer.engine.width, trainer.engine.height
    visits = Counter()  # counted here independently, one arrival at a time
    push = trainer.learner.window.push_outcome
    steps = {"n": 0}

    def checked_push(observation, action, nxt, state=None, reward_bonus=None):
        position, played = nxt["info", "position"], nxt["info", "map_index"]
        expected = torch.zeros_like(reward_bonus)
        for e in range(position.shape[0]):
            for a in range(position.shape[1]):
                visits[int(played[e]), int(position[e, a, 0]), int(position[e, a, 1])] += 1
        for e in range(position.shape[0]):
            for a in range(position.shape[1]):
                n = visits[int(played[e]), int(position[e, a, 0]), int(position[e, a, 1])]
                expected[e, a] = beta * decay**trainer.episodes / math.sqrt(n)
        torch.testing.assert_close(reward_bonus, expected)
        transitions = push(observation, action, nxt, state, reward_bonus)
        # One-step transitions: the replayed reward is the env's plus the bonus.
        torch.testing.assert_close(transitions["reward"], nxt["reward", "instrumental"] + expected)
        steps["n"] += 1
        return transitions

    trainer.learner.window.push_outcome = checked_push
    trainer.train()
    agent_steps = steps["n"] * config.env.num_envs * trainer.engine.num_agents
    assert trainer.visits.counts.sum() == agent_steps == sum(visits.values())
    assert set(m for m, _, _ in visits) == {0, 1}
    assert trainer.visits.table().shape == (2, height, width)
    metrics = (trainer.run_dir / "metrics.csv").read_text().splitlines()
    column = metrics[0].split(",").index("novelty_return")
    returns = [float(line.split(",")[column]) for line in metrics[1:]]
    assert all(0 < r <= beta * config.env.task.max_steps * trainer.engine.num_agents for r in returns)


def test_the_tabular_agent_refuses_a_count_bonus():
    with pytest.raises(ConfigError, match="count_bonus = 0.5 applies to the deep agent"):
        load_config("configs/paper_tabular.yaml", ["agent.exploration.count_bonus=0.5"])


def test_a_run_without_counts_cannot_resume_with_a_bonus(tmp_path):
    config = load_config(
        "configs/smoke.yaml", [f"train.runs_dir={tmp_path}", "train.episodes=4", "train.eval_episodes=0"]
    )
    run_dir = Trainer(config).train()
    saved = (run_dir / "metrics.csv").read_text()
    # The visit counts are part of the saved state: a bonus cannot be switched on on resume.
    with pytest.raises(ConfigError, match="agent.exploration.count_bonus cannot change on resume"):
        Trainer.resume(run_dir, {"agent.exploration.count_bonus": 0.5})
    assert (run_dir / "metrics.csv").read_text() == saved  # nothing lost
