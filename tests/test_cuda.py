"""Training on a CUDA device gives what it gives on the CPU (skipped without one).

Run on a machine with a GPU: ``pytest -q tests/test_cuda.py`` (bench/device_check.sh does).
"""

import pytest
import torch
from tensordict import TensorDict
from test_agent import A, F, P, observations

from pavrl.agents.agent import PavlovianAgent
from pavrl.agents.stacked import StackedAgents
from pavrl.config.agent import AgentConfig
from pavrl.envs.maps import map_from_spec
from pavrl.training.config import load_config
from pavrl.training.evaluate import evaluate_greedy, load_agent
from pavrl.training.lockstep import LockstepRun, LockstepTrainer
from pavrl.training.trainer import Trainer

pytestmark = pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")

SETTINGS = [
    "train.episodes=4",
    "train.learning_starts=30",
    "train.checkpoint_every=4",
    "train.eval_episodes=2",
    "env.task.max_steps=60",
    "train.device=cuda",
]


@pytest.mark.parametrize(
    "extra",
    [
        [],
        ["agent.exploration.count_bonus=0.5"],
        ["agent.model.enabled=true", "agent.dyna.enabled=true"],
        ["env.task.observe_visits=true", "env.task.new_cell_reward=0.1"],
    ],
    ids=["pavlovian", "count bonus", "dyna", "visit memory"],
)
def test_a_run_trains_on_cuda_and_its_checkpoint_loads_on_the_cpu(tmp_path, extra):
    config = load_config("configs/smoke.yaml", [*SETTINGS, f"train.runs_dir={tmp_path}", *extra])
    Trainer(config).train()
    agent = load_agent(tmp_path / config.train.name, device="cpu")
    report = evaluate_greedy(agent, map_from_spec(config.env.map), config.env.task, episodes=2)
    assert 0.0 <= report["success_rate"] <= 1.0


@pytest.mark.parametrize("encoder", ["per_run", "vmap"])
def test_lockstep_trains_on_cuda_with_either_encoder(tmp_path, encoder):
    options = [*SETTINGS, f"train.lockstep_encoder={encoder}"]
    runs = [
        LockstepRun(load_config("configs/smoke.yaml", [*options, f"train.seed={s}"]), tmp_path / f"seed{s}")
        for s in range(3)
    ]
    LockstepTrainer(runs, slots=2).train()  # the third run refills a slot
    for run in runs:
        assert (run.run_dir / "checkpoints" / "last.pt").exists()


def test_stacked_q_values_on_cuda_equal_the_cpu_ones():
    torch.manual_seed(0)
    agents = [PavlovianAgent(A, P, F, AgentConfig()) for _ in range(3)]
    obs = torch.stack([observations(5, seed=k) for k in range(2)])
    cpu = StackedAgents(agents[0], agents[1:]).q_values(obs)
    for per_run in (True, False):
        on_gpu = [PavlovianAgent(A, P, F, AgentConfig()) for _ in range(3)]
        for mine, theirs in zip(on_gpu, agents, strict=True):
            TensorDict.from_module(mine).data.copy_(TensorDict.from_module(theirs).data)
            mine.cuda()
        q = StackedAgents(on_gpu[0], on_gpu[1:], per_run_encoder=per_run).q_values(obs.cuda())
        torch.testing.assert_close(q.cpu(), cpu, rtol=1e-4, atol=1e-5)
