import pytest
import torch

from pavrl.agents.arbitration import Arbitrator
from pavrl.config.agent import ArbitrationConfig, NetworkConfig
from pavrl.envs import BatchedLocalization
from pavrl.models.networks import AgentNetwork
from pavrl.models.world_model import TransitionEnsemble, displacement_class, model_inputs


def collect(engine, steps, generator):
    obs, actions, next_vectors, rewards, dones = [], [], [], [], []
    observation = engine.reset()["observation"]
    for _ in range(steps):
        action = torch.randint(0, 5, (engine.num_envs, engine.num_agents), generator=generator)
        out = engine.step(action)
        obs.append(observation)
        actions.append(action)
        next_vectors.append(out["next", "observation", "vector"])
        rewards.append(out["next", "reward", "instrumental"])
        dones.append(out["next", "terminated"][:, None].expand(-1, engine.num_agents))
        observation = out["observation"]
    stack = torch.cat
    return (
        torch.cat([o["patch"] for o in obs]),
        torch.cat([o["vector"] for o in obs]),
        stack(actions),
        stack(next_vectors),
        stack(rewards),
        stack(dones),
    )


def test_displacement_class_reads_the_collision_flag():
    action = torch.tensor([0, 1, 3, 4])
    next_vector = torch.zeros(4, 20)
    next_vector[1, 8] = 1.0  # agent 1 collided
    assert displacement_class(action, next_vector).tolist() == [0, 4, 3, 4]


@pytest.fixture(scope="module")
def trained_model(paper_map):
    """A transition ensemble trained on random-walk transitions of the paper map, and test data."""
    torch.manual_seed(0)
    generator = torch.Generator().manual_seed(0)
    engine = BatchedLocalization(paper_map, num_envs=16, seed=0)
    encoder = AgentNetwork(4, 11, 20, 5, NetworkConfig()).encoder.requires_grad_(False)
    train = collect(engine, 300, generator)
    test = collect(BatchedLocalization(paper_map, num_envs=16, seed=1), 60, generator)

    def inputs(patch, vector):
        return model_inputs(encoder(patch, vector), patch, vector)

    model = TransitionEnsemble(64, 20, hidden=128, members=5)
    optimizer = torch.optim.Adam(model.parameters(), lr=2e-3)
    train_inputs = inputs(train[0], train[1])
    n = train_inputs.shape[0]
    # 800 updates: on an AMD EPYC the test accuracy is 1.0 from update 200 on and the mean
    # SPE under 0.025 from 300 (0.003 at 800), against the tests' 0.99 and 0.05.
    for _ in range(800):
        i = torch.randint(0, n, (256,), generator=generator)
        loss, _ = model.loss(train_inputs[i], train[1][i], train[2][i], train[4][i], train[3][i], train[5][i])
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return model, inputs(test[0], test[1]), test


def test_model_learns_move_outcomes_to_99_percent(trained_model):
    model, test_inputs, test = trained_model
    _, diagnostics = model.loss(test_inputs, test[1], test[2], test[4], test[3], test[5])
    assert float(diagnostics["accuracy"]) >= 0.99
    spe = model.state_prediction_error(test_inputs, test[2], test[3])
    assert spe.shape == test[2].shape and float(spe.mean()) < 0.05


def test_arbitration_weight_falls_when_the_model_is_corrupted(trained_model):
    model, test_inputs, test = trained_model
    clean = model.state_prediction_error(test_inputs, test[2], test[3])

    def corrupt(module, args, out):
        # Replace the move logits by noise: the model now guesses the outcome.
        return torch.cat([5.0 * torch.randn_like(out[..., :5]), out[..., 5:]], dim=-1)

    handle = model.layers[-1].register_forward_hook(corrupt)
    try:
        noisy = model.state_prediction_error(test_inputs, test[2], test[3])
    finally:
        handle.remove()
    assert float(noisy.mean()) > float(clean.mean()) + 0.2
    trusting, doubting = (Arbitrator(ArbitrationConfig(mode="learned"), 4) for _ in range(2))
    for arbitrator, spe in ((trusting, clean), (doubting, noisy)):
        arbitrator.activate()
        arbitrator.observe_rpe(torch.full((64, 4), 2.0))
        for rows in spe.split(16):
            arbitrator.observe_spe(rows)
            arbitrator.step_dynamics()
    w_trusting, w_doubting = trusting.weight(), doubting.weight()
    print(f"w with the trained model {w_trusting.mean():.3f}, corrupted {w_doubting.mean():.3f}")
    assert (w_doubting < w_trusting - 0.2).all()
    assert (doubting.p_mb < trusting.p_mb).all()


def test_the_spe_counts_a_missed_reward_as_a_missed_move_where_asked():
    """spe_reward_scale > 0: a reward the model predicts leaves the SPE of the move alone; a
    reward off by the scale or more makes it 1, as a move the model ruled out does."""
    torch.manual_seed(0)
    model = TransitionEnsemble(8, 20, hidden=16, members=3)
    inputs, action = torch.randn(6, 4, 8 + 36 + 20), torch.randint(0, 5, (6, 4))
    next_vector = torch.zeros(6, 4, 20)
    move_only = model.state_prediction_error(inputs, action, next_vector)
    predicted = model(inputs, action)["reward_mean"].mean(dim=0)
    assert torch.equal(model.state_prediction_error(inputs, action, next_vector, predicted, 0.0), move_only)
    exact = model.state_prediction_error(inputs, action, next_vector, predicted, 2.0)
    torch.testing.assert_close(exact, move_only)
    half = model.state_prediction_error(inputs, action, next_vector, predicted + 1.0, 2.0)
    torch.testing.assert_close(half, 1.0 - (1.0 - move_only) * 0.5)
    missed = model.state_prediction_error(inputs, action, next_vector, predicted - 5.0, 2.0)
    assert torch.equal(missed, torch.ones_like(missed))
