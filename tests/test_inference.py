"""``load_agent``'s policy on every front end's observations, and as a TensorDictModule."""

from pathlib import Path

import gymnasium
import numpy as np
import pytest
import torch

from pavrl.envs import TorchRLLocalization, parallel_env
from pavrl.training.config import load_config
from pavrl.training.evaluate import load_agent
from pavrl.training.trainer import Trainer

SMOKE = Path(__file__).resolve().parents[1] / "configs" / "smoke.yaml"


@pytest.fixture(scope="module")
def pavlovian_run(tmp_path_factory):
    """A finished smoke run of an agent whose policy has the Pavlovian bias (w_P = 1)."""
    config = load_config(
        SMOKE,
        [
            f"train.runs_dir={tmp_path_factory.mktemp('runs')}",
            "train.episodes=4",
            "agent.pavlovian.weight=1.0",
        ],
    )
    return Trainer(config).train()


def test_the_bias_is_never_dropped_silently(pavlovian_run):
    agent = load_agent(pavlovian_run)
    assert agent.pavlovian_weight == 1.0
    engine = parallel_env("paper", max_steps=40).engine
    observation = engine.reset()["observation"]
    with pytest.raises(ValueError, match="successor observations: pass successors= or env="):
        agent.act(observation)
    agent.act(observation, pavlovian_weight=0)  # the instrumental values alone need none


def test_the_policy_acts_on_engine_pettingzoo_and_torchrl_observations(pavlovian_run):
    agent = load_agent(pavlovian_run)
    # The engine: successors computed from the env's state equal the ones passed in.
    env = parallel_env("paper", max_steps=40)
    observations, _ = env.reset(seed=0)
    engine = env.engine
    expected = agent.act(engine.reset()["observation"], engine.successor_observations())
    assert torch.equal(agent.act(engine.reset()["observation"], env=engine), expected)
    # PettingZoo: a dict in, a dict of ints out, the same actions.
    observations, _ = env.reset(seed=0)
    actions = agent.act(observations, env=env)
    assert actions == {f"uav_{k}": int(expected[0, k]) for k in range(4)}
    env.step(actions)
    # torchrl: the TensorDictModule writes ("uav", "action") and drives a rollout.
    trl = TorchRLLocalization("paper", num_envs=2, seed=0, max_steps=40)
    policy = agent.policy_module(trl)
    td = policy(trl.reset())
    assert td["uav", "action"].shape == (2, 4) and td["uav", "action"].dtype == torch.int64
    assert torch.equal(td["uav", "action"], agent.act(td, trl.engine.successor_observations()))
    rollout = trl.rollout(5, policy)
    assert rollout["uav", "action"].shape == (2, 5, 4)


def test_a_single_agents_view_is_refused_with_the_reason(pavlovian_run):
    agent = load_agent(pavlovian_run)
    observation, _ = gymnasium.make("pavrl/UAVLocalization-v0").reset(seed=0)
    with pytest.raises(ValueError, match="single agent's view"):
        agent.act(observation, pavlovian_weight=0)
    with pytest.raises(ValueError, match="PettingZoo observation names agents"):
        agent.act({"drone": {"patch": np.zeros((4, 11, 11)), "vector": np.zeros(20)}}, pavlovian_weight=0)
