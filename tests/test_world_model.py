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


def test_the_model_learns_the_move_made_and_its_spe_sees_slips(paper_map):
    """Issue 50's world model: labelled with the engine's executed move, the move head learns
    where a slipping move goes (each agent's distribution of outcomes); labelled from the
    observation (blind to slips) it learns that the chosen action always happens."""
    from pavrl.envs.config import LocalizationConfig

    torch.manual_seed(0)
    envs = 256
    engine = BatchedLocalization(
        paper_map, num_envs=envs, seed=0, config=LocalizationConfig(slip_probability=0.5)
    )
    observation = engine.reset()["observation"]
    action = torch.zeros(envs, 4, dtype=torch.long)  # every agent tries "up", from the same start
    nxt = engine.step(action)["next"]
    executed = nxt["info", "executed_move"]
    frequency = torch.nn.functional.one_hot(executed, 5).float().mean(0)  # [A, 5] over the envs
    free = frequency[:, 0] > 0.3  # agents whose "up" is open: it happens in about half the envs
    assert bool(free.any())
    slipped = (executed != 0) & free
    encoder = AgentNetwork(4, 11, 20, 5, NetworkConfig()).encoder.requires_grad_(False)
    patch, vector = observation["patch"], observation["vector"]
    inputs = model_inputs(encoder(patch, vector), patch, vector)
    next_vector, reward = nxt["observation", "vector"], nxt["reward", "instrumental"]
    done = torch.zeros(envs, 4, dtype=torch.bool)
    probs, spe = {}, {}
    for label in ("executed", "observed"):
        torch.manual_seed(1)
        model = TransitionEnsemble(64, 20, hidden=64, members=2)
        optimizer = torch.optim.Adam(model.parameters(), lr=1e-2)
        outcome = executed if label == "executed" else None
        for _ in range(300):
            loss, _ = model.loss(inputs, vector, action, reward, next_vector, done, outcome=outcome)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        with torch.no_grad():
            probs[label] = torch.softmax(model(inputs, action)["displacement"], dim=-1).mean(0).mean(0)
        spe[label] = model.state_prediction_error(inputs, action, next_vector, outcome=executed)[
            slipped
        ].mean()
    # The cross-entropy's minimum is the outcomes' own frequencies (the inputs are the same in
    # every env): learned to within 0.05 of them, against a sure "up" from the observation.
    assert float((probs["executed"][free] - frequency[free]).abs().max()) < 0.05
    assert bool((probs["observed"][free, 0] > 0.95).all())
    # A slip is no surprise to the model that knows slips happen (1 - p of about 1/6).
    assert float(spe["executed"]) < 0.9 < 0.95 < float(spe["observed"])


def test_transitions_carry_the_executed_move_of_their_first_step():
    from tensordict import TensorDict

    from pavrl.agents.nstep import NStepWindow

    window = NStepWindow(2, 0.9, 0.9)
    moves = [torch.tensor([[2, 4]]), torch.tensor([[1, 0]])]
    out = None
    for move in moves:
        observation = TensorDict({"patch": torch.zeros(1, 2, 1, 3, 3), "vector": torch.zeros(1, 2, 20)}, [1])
        nxt = TensorDict(
            {
                "observation": observation.clone(),
                "reward": {"instrumental": torch.zeros(1, 2), "cue": torch.zeros(1, 2)},
                "terminated": torch.zeros(1, dtype=torch.bool),
                "done": torch.zeros(1, dtype=torch.bool),
                "info": {"executed_move": move},
            },
            [1],
        )
        out = window.push_outcome(observation, torch.zeros(1, 2, dtype=torch.long), nxt)
    assert torch.equal(out["step_executed_move"], moves[0])
