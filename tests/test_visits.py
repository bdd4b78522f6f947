"""The episodic visit memory: ``env.task.observe_visits`` and ``env.task.new_cell_reward``."""

import pytest
import torch
from conftest import single_moves

from pavrl.envs import BatchedLocalization, LocalizationConfig
from pavrl.envs.maps import map_from_spec
from pavrl.training.config import ConfigError, config_from_dict

MAPS = ["generated:16x16:1", "generated:24x20:2", "paper"]


def visit_engine(num_envs=6, **options):
    config = LocalizationConfig(observe_visits=True, max_steps=30, **options)
    return BatchedLocalization([map_from_spec(s) for s in MAPS], num_envs=num_envs, seed=0, config=config)


def test_the_visited_channel_is_every_cell_the_team_stood_on_this_episode():
    """Brute force over every patch cell, across resets and maps of three sizes."""
    engine = visit_engine()
    out = engine.reset()
    position = out["info", "position"]
    visited = [{tuple(p) for p in position[e].tolist()} for e in range(engine.num_envs)]
    draw = torch.Generator().manual_seed(0)
    r = engine.patch_size // 2
    checked = 0
    for _ in range(70):  # two resets of every env (30 steps per episode)
        out = engine.step(torch.randint(0, 5, (engine.num_envs, engine.num_agents), generator=draw))
        done = out["next", "done"]
        # The acting observation: a finished env's first observation of its next episode.
        acting_position = engine.positions
        for e in range(engine.num_envs):
            visited[e] = set() if bool(done[e]) else visited[e]
            visited[e] |= {tuple(p) for p in acting_position[e].tolist()}
        patch = out["observation", "patch"][:, :, 4]
        for e in range(engine.num_envs):
            for k in range(engine.num_agents):
                x, y = acting_position[e, k].tolist()
                expected = torch.tensor(
                    [
                        [(x + j - r, y + r - i) in visited[e] for j in range(2 * r + 1)]
                        for i in range(2 * r + 1)
                    ]
                )
                assert torch.equal(patch[e, k].bool(), expected)
                checked += 1
    assert checked == 70 * engine.num_envs * engine.num_agents
    assert engine.observation_shapes["patch"] == [engine.num_agents, 5, engine.patch_size, engine.patch_size]


def test_new_cells_pay_their_reward_once_per_episode():
    plain = visit_engine()
    paid = visit_engine(new_cell_reward=0.25)
    draw = torch.Generator().manual_seed(1)
    firsts = 0
    for _ in range(40):
        before = plain.visited.clone()
        actions = torch.randint(0, 5, (plain.num_envs, plain.num_agents), generator=draw)
        a, b = plain.step(actions)["next"], paid.step(actions)["next"]
        x, y = a["info", "position"].unbind(-1)
        cells = a["info", "map_index"][:, None] * plain.cells_per_map + y * plain.width + x
        new = before.gather(1, plain._visit_cell[cells]) == 0
        firsts += int(new.sum())
        torch.testing.assert_close(
            b["reward", "instrumental"] - a["reward", "instrumental"], 0.25 * new.float()
        )
    assert firsts > 0


def test_a_successor_observation_sees_the_arrival_as_visited():
    """The one-step model's visited channel equals what the move really gives."""
    engine = visit_engine(num_envs=3)
    draw = torch.Generator().manual_seed(2)
    for _ in range(6):
        engine.step(torch.randint(0, 5, (3, engine.num_agents), generator=draw))
    successors = engine.successor_observations()
    state = engine.state().clone()
    for k, action, outcome in single_moves(engine, state):
        torch.testing.assert_close(successors["patch"][:, action, k], outcome["observation", "patch"][:, k])


def test_engine_state_round_trips_the_visits():
    engine = visit_engine(num_envs=2)
    for _ in range(5):
        engine.step(torch.randint(0, 5, (2, engine.num_agents)))
    copy = visit_engine(num_envs=2)
    copy.load_state_dict(engine.state_dict())
    assert torch.equal(copy.visited, engine.visited)
    plain = BatchedLocalization("paper", num_envs=2)
    with pytest.raises(ValueError, match="observe_visits"):
        visit_engine(num_envs=2).load_state_dict(plain.state_dict())


def test_a_new_cell_reward_without_the_visits_is_refused_before_training():
    with pytest.raises(ConfigError, match=r"run.yaml: env.task: new_cell_reward = 0.1 needs observe_visits"):
        config_from_dict({"env": {"task": {"new_cell_reward": 0.1}}}, "run.yaml")


def test_a_state_without_visits_is_observed_as_a_fresh_episode_there():
    engine = visit_engine(num_envs=2)
    first = engine.reset()["observation", "patch"]
    state = engine.state().exclude("visited")
    assert torch.equal(engine.observe(state)["patch"], first)
    assert torch.equal(engine.observe(engine.state())["patch"], first)


def test_the_pavlovian_value_map_renders_with_the_visit_memory():
    from pavrl.agents.agent import PavlovianAgent
    from pavrl.config.agent import AgentConfig
    from pavrl.training.evaluate import pavlovian_values

    engine = visit_engine(num_envs=1)
    agent = PavlovianAgent.for_engine(engine, AgentConfig())
    values = pavlovian_values(agent, map_from_spec("paper"), engine.config)
    assert values.shape[0] == engine.num_agents and (values == values).any()
