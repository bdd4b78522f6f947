import pytest
import torch

from pavrl.cli import main as pavrl_main
from pavrl.cli import train_main
from pavrl.envs import load_map
from pavrl.envs.geometry import HOVER, NUM_ACTIONS


#: Overrides that switch the smoke config to the full model-based agent with short warm-ups.
def single_moves(engine, state):
    """(agent k, action, the engine's simulated outcome) of every agent's every action from
    ``state``, the other agents hovering."""
    for k in range(engine.num_agents):
        for action in range(NUM_ACTIONS):
            actions = torch.full((state.batch_size[0], engine.num_agents), HOVER)
            actions[:, k] = action
            yield k, action, engine.simulate(state, actions)


#: The nonstationary regime in small: the target moves every 4 episodes among 3 sites,
#: slipping in odd blocks.
NONSTATIONARY = [
    "env.task.target_sites=[[30, 21], [30, 4]]",
    "env.target_switch_episodes=4",
    "env.task.slip_probability=0.2",
    "env.slip_in_alternate_blocks=true",
]

MODEL_BASED_OVERRIDES = (
    "agent.model.enabled=true",
    "agent.dyna.enabled=true",
    "agent.dyna.warmup_steps=5",
    "agent.dyna.min_accuracy=0.0",
    "agent.arbitration.mode=learned",
    "agent.arbitration.warmup_steps=5",
)


@pytest.fixture(scope="session")
def paper_map():
    return load_map("paper")


@pytest.fixture(autouse=True)
def _single_thread():
    # Tests are small; one intra-op thread avoids oversubscribing CI's two cores.
    torch.set_num_threads(1)


@pytest.fixture
def cli(capsys):
    """train.py's command line in this process: ``cli(*args)`` -> (exit code, stderr), its
    stdout in ``cli.out``; ``cli(*args, pavrl=True)`` runs ``pavrl SUBCOMMAND ...`` instead.
    An exception it lets through (a traceback) fails the test."""

    def run(*args, pavrl: bool = False):
        try:
            code = (pavrl_main if pavrl else train_main)([str(a) for a in args])
        except SystemExit as exit:  # argparse's usage errors and --help
            code = exit.code
        captured = capsys.readouterr()
        run.out = captured.out
        return code, captured.err

    return run
