import csv
import dataclasses
import math

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from pavrl.agents.agent import PavlovianAgent, temperature
from pavrl.agents.nstep import NStepWindow
from pavrl.agents.pavlovian import CueAssociation, bias_term, fade_factor, faded_weight, pavlovian_bias
from pavrl.agents.stacked import StackedAgents
from pavrl.config.agent import AgentConfig, CueConfig, NetworkConfig, PavlovianConfig
from pavrl.envs import BatchedLocalization
from pavrl.models.networks import POSITION_COLUMNS, AgentNetwork, position_fourier_features
from pavrl.training.config import load_config
from pavrl.training.evaluate import StackedPolicy

A, P, F = 4, 11, 20


def observations(batch, seed=0):
    g = torch.Generator().manual_seed(seed)
    return TensorDict(
        {
            "patch": torch.randint(0, 2, (batch, A, 4, P, P), dtype=torch.uint8, generator=g),
            "vector": torch.randn(batch, A, F, generator=g),
        },
        batch_size=[batch],
    )


def preferences(agent, observation, successors):
    """(Q, w_P B_P) [E, A, 5] of ``agent`` at its own w_P, through the deep agent's one
    acting path (one run); Q as the policy ranks it."""
    policy = StackedPolicy([agent])
    with_bias = policy.preferences(observation, [agent.pavlovian_weight], lambda: successors)
    q = policy.preferences(observation, [0.0], lambda: successors)
    return q, with_bias - q


def test_network_shapes_and_gradients():
    net = AgentNetwork(A, P, F, 5, NetworkConfig(), detach_pavlovian=True)
    obs = observations(6)
    q, v = net(obs["patch"], obs["vector"])
    assert q.shape == (6, A, 5) and v.shape == (6, A)
    q2, v2 = net(obs["patch"][:2, None].expand(2, 5, A, 4, P, P), obs["vector"][:2, None].expand(2, 5, A, F))
    assert q2.shape == (2, 5, A, 5)
    v.sum().backward()
    assert all(p.grad is None for p in net.encoder.parameters()), "V_P is detached from the encoder"
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in net.pavlovian.parameters())
    net.zero_grad()
    attached = AgentNetwork(A, P, F, 5, NetworkConfig(), detach_pavlovian=False)
    attached(obs["patch"], obs["vector"])[1].sum().backward()
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in attached.encoder.parameters())
    q.sum().backward()
    assert all(p.grad is not None for p in net.advantage.parameters())


def test_dueling_identity():
    net = AgentNetwork(A, P, F, 5, NetworkConfig())
    obs = observations(5)
    latent = net.encoder(obs["patch"], obs["vector"])
    q = net.q_values(latent)
    value, advantage = net.value(latent), net.advantage(latent)
    assert torch.allclose(q.mean(-1, keepdim=True), value, atol=1e-6)
    assert torch.allclose(
        q - q.mean(-1, keepdim=True), advantage - advantage.mean(-1, keepdim=True), atol=1e-6
    )


def test_separate_parameters_per_agent():
    shared = AgentNetwork(A, P, F, 5, NetworkConfig(share_parameters=True))
    own = AgentNetwork(A, P, F, 5, NetworkConfig(share_parameters=False))
    count = lambda m: sum(p.numel() for p in m.parameters())  # noqa: E731
    assert count(own) == A * count(shared)
    obs = observations(1)
    same = TensorDict(
        {"patch": obs["patch"][:, :1].expand(1, A, 4, P, P), "vector": obs["vector"][:, :1].expand(1, A, F)},
        batch_size=[1],
    )
    q_shared, _ = shared(same["patch"], same["vector"])
    q_own, _ = own(same["patch"], same["vector"])
    assert torch.allclose(q_shared[0, 0], q_shared[0, 1])
    assert not torch.allclose(q_own[0, 0], q_own[0, 1])


def test_position_fourier_features_by_hand_and_they_tell_neighbouring_cells_apart():
    vector = torch.zeros(2, 1, F)
    vector[0, 0, POSITION_COLUMNS] = torch.tensor([0.25, 0.5])
    features = position_fourier_features(vector, 2)
    s = math.sqrt(0.5)
    # sin(pi x), sin(2 pi x), sin(pi y), sin(2 pi y), then the cosines.
    expected = torch.tensor([s, 1.0, 1.0, 0.0, s, 0.0, 0.0, -1.0])
    assert torch.allclose(features[0, 0], expected, atol=1e-6)
    assert torch.allclose(features[1, 0], torch.tensor([0.0] * 4 + [1.0] * 4))
    # Cells 1/64 apart: the raw position moves by 1/64, six octaves' features by ~pi/2.
    x = torch.zeros(64, 1, F)
    x[:, 0, 0] = (torch.arange(64) + 0.5) / 64
    step = (position_fourier_features(x[1:], 6) - position_fourier_features(x[:-1], 6)).norm(dim=-1)
    assert step.min() > 1.0 and step.max() < 2.0

    net = AgentNetwork(A, P, F, 5, NetworkConfig(encoder="conv", position_octaves=6))
    assert net.encoder.mlp[0].in_features == 16 * 6 * 6 + F + 24  # a 6 x 6 map after stride 2
    obs = observations(3)
    moved = obs.clone()
    moved["vector"][..., 0] += 0.5
    assert not torch.allclose(net(obs["patch"], obs["vector"])[0], net(moved["patch"], moved["vector"])[0])


def batch_of(n, seed=0):
    g = torch.Generator().manual_seed(seed)
    return TensorDict(
        {
            "observation": observations(n, seed),
            "next_observation": observations(n, seed + 1),
            "action": torch.randint(0, 5, (n, A), generator=g),
            "reward": torch.randn(n, A, generator=g),
            "bootstrap_discount": torch.tensor([0.9, 0.0, 0.81] * (n // 3) + [0.9] * (n % 3)),
            "cue_counts": torch.rand(n, A, 3, generator=g),
            "pavlovian_discount": torch.full((n,), 0.7),
        },
        batch_size=[n],
    )


def test_double_dqn_and_pavlovian_targets_by_hand():
    agent = PavlovianAgent(A, P, F, AgentConfig())
    with torch.no_grad():  # make the target network differ from the online one
        for p in agent.target_network.parameters():
            p.add_(0.1 * torch.randn_like(p))
    batch = batch_of(6)
    cue_values = torch.tensor([5.0, -5.0, -2.0])
    target, pavlovian_target = agent.targets(batch, cue_values)
    nxt = batch["next_observation"]
    for b in range(6):
        q_online, _ = agent.network(nxt["patch"][b : b + 1], nxt["vector"][b : b + 1])
        q_target, v_target = agent.target_network(nxt["patch"][b : b + 1], nxt["vector"][b : b + 1])
        for k in range(A):
            best = int(q_online[0, k].argmax())
            y = batch["reward"][b, k] + batch["bootstrap_discount"][b] * q_target[0, k, best]
            assert float(target[b, k]) == pytest.approx(float(y), abs=1e-5)
            y_p = (batch["cue_counts"][b, k] * cue_values).sum() + 0.7 * v_target[0, k]
            assert float(pavlovian_target[b, k]) == pytest.approx(float(y_p), abs=1e-5)
    # Double DQN differs from the max of the target network when they disagree.
    q_target, _ = agent.target_network(nxt["patch"], nxt["vector"])
    greedy_target = batch["reward"] + batch["bootstrap_discount"][:, None] * q_target.max(-1).values
    assert (greedy_target >= target - 1e-6).all()


def test_two_pavlovian_channels_learn_approach_and_withdrawal_apart_and_weigh_their_biases(paper_map):
    """channels=two: the appetitive channel's TD target counts the positive cue outcomes,
    the aversive one's the negative ones, each bootstrapped on its own channel; V_P is their
    sum; the bias is approach_weight B_P+ + withdrawal_weight B_P-."""
    pav = PavlovianConfig(channels="two", approach_weight=2.0, withdrawal_weight=0.5, successor_value="value")
    agent = PavlovianAgent(A, P, F, AgentConfig(pavlovian=pav))
    batch = batch_of(6)
    cue_values = torch.tensor([5.0, -5.0, -2.0])
    _, y = agent.targets(batch, cue_values)
    assert y.shape == (6, A, 2)
    nxt = batch["next_observation"]
    with torch.no_grad():
        latent = agent.target_network.encoder(nxt["patch"], nxt["vector"])
        v_next = agent.target_network.pavlovian_channel_values(latent)  # [B, A, 2]
    counts, discount = batch["cue_counts"], batch["pavlovian_discount"][:, None]
    approach = counts[..., 0] * 5.0 + discount * v_next[..., 0]
    withdrawal = counts[..., 1] * -5.0 + counts[..., 2] * -2.0 + discount * v_next[..., 1]
    torch.testing.assert_close(y[..., 0], approach)
    torch.testing.assert_close(y[..., 1], withdrawal)
    with torch.no_grad():
        channels = agent.network.pavlovian_channel_values(latent)
        torch.testing.assert_close(agent.network.pavlovian_value(latent), channels.sum(dim=-1))
    # The bias from the weighted channels at the engine's successors.
    engine = BatchedLocalization(paper_map, num_envs=2, seed=0)
    obs = engine.reset()["observation"]
    successors = engine.successor_observations()
    agent = PavlovianAgent.for_engine(engine, AgentConfig(pavlovian=pav))
    _, bias = preferences(agent, obs, successors)
    with torch.no_grad():
        values = agent.network.pavlovian_channel_values(
            agent.network.encoder(successors["patch"], successors["vector"])
        )  # [E, 5, A, 2]
    expected = 2.0 * pavlovian_bias(values[..., 0]) + 0.5 * pavlovian_bias(values[..., 1])
    torch.testing.assert_close(bias, expected)
    assert not torch.allclose(bias, pavlovian_bias(values.sum(dim=-1)))  # the weights matter


def test_advantage_learning_target_by_hand():
    """alpha widens the gaps: the target of a non-greedy action (under the target network at s)
    loses alpha times its gap to the greedy one, and the greedy action's target is Double DQN's."""
    plain = PavlovianAgent(A, P, F, AgentConfig())
    config = AgentConfig(dqn=dataclasses.replace(AgentConfig().dqn, advantage_learning=0.9))
    gapped = PavlovianAgent(A, P, F, config)
    gapped.load_state_dict(plain.state_dict())
    batch = batch_of(6)
    double_dqn, _ = plain.q_targets(batch)
    target, _ = gapped.q_targets(batch)
    obs = batch["observation"]
    q_now, _ = plain.target_network(obs["patch"], obs["vector"])
    taken = q_now.gather(-1, batch["action"].unsqueeze(-1)).squeeze(-1)
    gap = q_now.amax(-1) - taken
    assert torch.allclose(target, double_dqn - 0.9 * gap, atol=1e-6)
    greedy = batch["action"] == q_now.argmax(-1)
    assert bool(greedy.any()) and bool((~greedy).any())
    assert torch.equal(target[greedy], double_dqn[greedy]) and bool((gap[~greedy] > 0).all())
    # alpha given per call (advantage_learning_start's switch; a tensor per run under vmap).
    assert torch.equal(gapped.q_targets(batch, 0.0)[0], double_dqn)
    assert torch.equal(gapped.q_targets(batch, torch.tensor(0.0))[0], double_dqn)
    assert torch.allclose(plain.q_targets(batch, 0.5)[0], double_dqn - 0.5 * gap, atol=1e-6)


def test_update_changes_parameters_and_soft_target():
    agent = PavlovianAgent(A, P, F, AgentConfig())
    learner = StackedAgents(agent, [agent])  # the learner of one run: the agent holds its tensors
    before = [p.clone() for p in agent.network.parameters()]
    target_before = [p.clone() for p in agent.target_network.parameters()]
    losses = learner.update(batch_of(6).unsqueeze(0), torch.tensor([[5.0, -5.0, -2.0]]), torch.tensor([True]))
    assert torch.isfinite(losses["instrumental"]).all() and torch.isfinite(losses["pavlovian"]).all()
    assert any(not torch.equal(a, b) for a, b in zip(before, agent.network.parameters(), strict=True))
    tau = agent.config.dqn.tau
    for old, new, online in zip(
        target_before, agent.target_network.parameters(), agent.network.parameters(), strict=True
    ):
        assert torch.allclose(new, old + tau * (online - old), atol=1e-6)


def test_pavlovian_bias_is_zero_for_hover_and_blocked_and_moves_probabilities(paper_map):
    engine = BatchedLocalization(paper_map, num_envs=2, seed=0)
    engine.reset()
    # Agent 2 steps left to (1, 16), next to the west wall: its "left" is blocked.
    obs = engine.step(torch.tensor([[4, 2, 4, 4], [4, 2, 4, 4]]))["observation"]
    successors = engine.successor_observations()
    agent = PavlovianAgent.for_engine(engine, AgentConfig(pavlovian=PavlovianConfig(weight=1.0)))
    q, bias = preferences(agent, obs, successors)
    assert torch.equal(bias[..., 4], torch.zeros_like(bias[..., 4]))
    blocked = engine._blocked.view(-1, 5)[engine.cell]  # [E, A, 5]
    assert blocked.any()
    assert torch.equal(bias[blocked], torch.zeros_like(bias[blocked]))
    assert bias.abs().sum() > 0
    tau = 0.5
    with_bias = torch.softmax((q + bias) / tau, -1)
    without = torch.softmax(q / tau, -1)
    assert not torch.allclose(with_bias, without)
    # A state-only term (the same for every action) cancels in the softmax.
    assert torch.allclose(torch.softmax((q + 3.0) / tau, -1), without, atol=1e-6)


def test_bias_reads_successor_values():
    values = torch.tensor([[1.0, 2.0, 3.0, 4.0, 10.0]]).T[None].expand(1, 5, 2)  # [E, 5, A]
    bias = pavlovian_bias(values)
    assert bias.shape == (1, 2, 5)
    assert bias[0, 0].tolist() == [-9.0, -8.0, -7.0, -6.0, 0.0]


def test_the_bias_can_rank_successors_by_their_cue_reward_plus_discounted_value(paper_map):
    """successor_value=cue_and_value: B_P from r_P(s') + gamma_P V_P(s') of each successor,
    r_P its arrival's cue events times the cue values; the value map ranked the same way."""
    from pavrl.envs.engine import CUE_COLUMNS
    from pavrl.training.evaluate import pavlovian_values

    engine = BatchedLocalization(paper_map, num_envs=3, seed=0)
    obs = engine.reset()["observation"]
    for _ in range(6):  # up towards the gates, some successors enter one
        obs = engine.step(torch.full((3, 4), 0))["observation"]
    successors = engine.successor_observations()
    pav = PavlovianConfig(weight=1.0, gamma=0.9, successor_value="cue_and_value")
    torch.manual_seed(0)
    agent = PavlovianAgent.for_engine(engine, AgentConfig(pavlovian=pav))
    agent.cue_values = torch.tensor([5.0, -5.0, -2.0])
    _, bias = preferences(agent, obs, successors)
    with torch.no_grad():
        _, v = agent.network(successors["patch"], successors["vector"])  # [E, 5, A]
    events = successors["vector"][..., CUE_COLUMNS]
    assert events.any(), "the test needs a successor with a cue event"
    ranked = events @ agent.cue_values + 0.9 * v
    torch.testing.assert_close(bias, pavlovian_bias(ranked))
    by_value = dataclasses.replace(pav, successor_value="value")
    agent.config = dataclasses.replace(agent.config, pavlovian=by_value)
    _, plain = preferences(agent, obs, successors)
    torch.testing.assert_close(plain, pavlovian_bias(v))
    # The map: a gate cell's value holds the gate cue, a GPS-denied cell's the GPS-denied one.
    agent.config = dataclasses.replace(agent.config, pavlovian=pav)
    state_values = pavlovian_values(agent, paper_map, engine.config)
    arriving = pavlovian_values(agent, paper_map, engine.config, ranked=True)
    for mask, cue in ((paper_map.gates, 5.0), (paper_map.gps_denied, -5.0)):
        cells = mask & paper_map.free
        difference = arriving[:, cells] - 0.9 * state_values[:, cells]
        # float32 sums of magnitude < 16: within a few ulps (1e-6 each) of the cue, or of
        # the cue plus NLOS's where the cell has no line of sight.
        near = np.isclose(difference, cue, atol=1e-5) | np.isclose(difference, cue - 2.0, atol=1e-5)
        assert near.all(), difference


def test_a_checkpoints_cue_values_read_from_either_format():
    """A run's cue learner state and a lockstep run's saved values give the same cue values."""
    from pavrl.agents.pavlovian import checkpoint_cue_values

    config = CueConfig(mode="learned")
    cues = CueAssociation(config, num_envs=2, num_agents=1, gamma=0.9, device="cpu")
    cues.weights += torch.tensor([[1.0, -2.0, 50.0]])
    assert torch.equal(checkpoint_cue_values(config, cues.state_dict()), cues.values())
    assert torch.equal(checkpoint_cue_values(config, {"values": cues.values()}), cues.values())
    fixed = CueConfig(mode="innate")
    assert checkpoint_cue_values(fixed, cues.state_dict()).tolist() == list(fixed.innate_values)


def test_temperature_schedule_matches_the_paper():
    assert temperature(0, 1.0, 0.999, 0.08) == 1.0
    assert temperature(2400, 1.0, 0.999, 0.08) == pytest.approx(0.999**2400)
    assert temperature(2400, 1.0, 0.999, 0.08) == pytest.approx(0.0907, abs=1e-4)
    assert temperature(10_000, 1.0, 0.999, 0.08) == 0.08


def _obs(batch, cues, value):
    vector = torch.zeros(batch, 1, F)
    vector[..., 5:8] = torch.tensor(cues, dtype=torch.float32)
    vector[..., 0] = value
    return TensorDict(
        {"patch": torch.zeros(batch, 1, 4, P, P, dtype=torch.uint8), "vector": vector}, batch_size=[batch]
    )


def test_nstep_window_returns_by_hand():
    window = NStepWindow(n=3, gamma=0.5, pavlovian_gamma=0.25)
    f = torch.tensor([False])
    steps = [  # (obs cues, reward, next obs cues, terminated, done)
        ([0, 0, 1], 1.0, [1, 0, 0], False, False),
        ([1, 0, 0], 2.0, [0, 0, 0], False, False),
        ([0, 0, 0], 4.0, [0, 1, 1], True, True),
        ([0, 0, 0], 8.0, [0, 0, 1], False, False),  # next episode
    ]
    out = []
    for t, (cues, reward, next_cues, term, done) in enumerate(steps):
        result = window.push(
            _obs(1, cues, t),
            torch.zeros(1, 1, dtype=torch.long),
            torch.tensor([[reward]]),
            _obs(1, next_cues, t + 1),
            torch.tensor([term]),
            torch.tensor([done]) | f,
        )
        out.append(result)
    assert out[0] is None and out[1] is None
    first = out[2]  # starts at step 0: three steps, terminated at the third
    assert float(first["reward"][0, 0]) == pytest.approx(1 + 0.5 * 2 + 0.25 * 4)
    assert float(first["bootstrap_discount"][0]) == 0.0
    assert float(first["next_observation", "vector"][0, 0, 0]) == 3  # the terminal observation
    # Cues of the arrivals o1, o2, o3 (the terminal one) discounted by 0.25^k; not o0's.
    expected = torch.tensor([1, 0, 0]) + 0.25 * torch.tensor([0, 0, 0]) + 0.25**2 * torch.tensor([0, 1, 1])
    assert torch.allclose(first["cue_counts"][0, 0], expected.float())
    assert float(first["pavlovian_discount"][0]) == 0.0
    # Its first step's own data, unchanged by the push that reused its slot of the window.
    assert float(first["observation", "vector"][0, 0, 0]) == 0
    assert float(first["step_next_vector"][0, 0, 0]) == 1
    assert float(first["step_reward"][0, 0]) == 1.0
    second = out[3]  # starts at step 1: cut at the episode end after two steps
    assert float(second["reward"][0, 0]) == pytest.approx(2 + 0.5 * 4)
    assert float(second["bootstrap_discount"][0]) == 0.0
    assert float(second["observation", "vector"][0, 0, 0]) == 1
    assert float(second["next_observation", "vector"][0, 0, 0]) == 3  # the episode's terminal one
    assert float(second["step_next_vector"][0, 0, 0]) == 2
    assert torch.allclose(second["cue_counts"][0, 0], 0.25 * torch.tensor([0.0, 1.0, 1.0]))


def test_nstep_window_bootstraps_when_not_terminal():
    window = NStepWindow(n=2, gamma=0.9, pavlovian_gamma=0.5)
    for t in range(3):
        result = window.push(
            _obs(1, [0, 0, 0], t),
            torch.zeros(1, 1, dtype=torch.long),
            torch.tensor([[1.0]]),
            _obs(1, [0, 0, 0], t + 1),
            torch.tensor([False]),
            torch.tensor([t == 2]),
        )
    assert float(result["reward"][0, 0]) == pytest.approx(1.9)
    assert float(result["bootstrap_discount"][0]) == pytest.approx(0.81)  # truncation still bootstraps
    assert float(result["next_observation", "vector"][0, 0, 0]) == 3


def test_cue_values_converge_on_a_synthetic_stream():
    torch.manual_seed(0)
    config = CueConfig(mode="learned", horizon=1, learning_rate=0.05, baseline_rate=0.05)
    learner = CueAssociation(config, num_envs=64, num_agents=2, gamma=0.9, device=torch.device("cpu"))
    outcome_of = torch.tensor([3.0, -2.0, 0.0])
    for _ in range(3000):
        kind = torch.multinomial(torch.tensor([0.3, 0.3, 0.4]), 128, replacement=True).view(64, 2)
        cues = torch.zeros(64, 2, 3)
        cues[kind == 0, 0] = 1.0  # gate
        cues[kind == 1, 1] = 1.0  # GPS-denied; kind 2: no cue
        reward = outcome_of[kind] + 0.5 * torch.randn(64, 2)
        learner.observe(cues, reward, torch.zeros(64, dtype=torch.bool))
    mean = 0.3 * 3.0 + 0.3 * -2.0
    values = learner.values()
    assert float(values[0]) == pytest.approx(3.0 - mean, abs=0.15)
    assert float(values[1]) == pytest.approx(-2.0 - mean, abs=0.15)
    assert float(values[2]) == 0.0
    assert float(learner.baseline) == pytest.approx(mean, abs=0.15)


def test_cue_outcomes_are_discounted_returns_cut_at_episode_end():
    config = CueConfig(mode="learned", horizon=3, learning_rate=1.0, baseline_rate=1e-8)
    learner = CueAssociation(config, num_envs=1, num_agents=1, gamma=0.5, device=torch.device("cpu"))
    no = torch.zeros(1, 1, 3)
    gate = torch.tensor([[[1.0, 0.0, 0.0]]])
    learner.observe(gate, torch.tensor([[1.0]]), torch.tensor([False]))
    learner.observe(no, torch.tensor([[2.0]]), torch.tensor([False]))
    assert float(learner.weights[0, 0]) == 0.0  # the outcome is not complete yet
    learner.observe(no, torch.tensor([[4.0]]), torch.tensor([False]))
    assert float(learner.weights[0, 0]) == pytest.approx(1 + 0.5 * 2 + 0.25 * 4)
    fresh = CueAssociation(config, num_envs=1, num_agents=1, gamma=0.5, device=torch.device("cpu"))
    fresh.observe(gate, torch.tensor([[1.0]]), torch.tensor([False]))
    fresh.observe(no, torch.tensor([[2.0]]), torch.tensor([True]))  # cut by the episode's end
    assert float(fresh.weights[0, 0]) == pytest.approx(2.0)


@pytest.mark.parametrize("baseline", ["running_mean", "state_value"])
def test_cue_learner_of_several_runs_equals_one_learner_per_run(baseline):
    config = CueConfig(mode="learned", horizon=2, learning_rate=0.1, baseline_rate=0.1, baseline=baseline)
    cpu = torch.device("cpu")
    together = CueAssociation(config, num_envs=6, num_agents=2, gamma=0.9, device=cpu, num_runs=3)
    alone = [CueAssociation(config, num_envs=2, num_agents=2, gamma=0.9, device=cpu) for _ in range(3)]
    generator = torch.Generator().manual_seed(0)
    for step in range(40):
        cues = (torch.rand(6, 2, 3, generator=generator) < 0.3).float()
        reward = torch.randn(6, 2, generator=generator)
        done = torch.rand(6, generator=generator) < 0.2
        values = torch.randn(6, 2, generator=generator) if baseline == "state_value" else None
        if step == 20:  # run 1 leaves its cue phase; run 2 starts afresh
            together.freeze(torch.tensor([False, True, False]))
            alone[1].freeze()
            together.restart(torch.tensor([False, False, True]))
            alone[2] = CueAssociation(config, num_envs=2, num_agents=2, gamma=0.9, device=cpu)
            alone[2].slot = together.slot
        together.observe(cues, reward, done, values)
        for run, learner in enumerate(alone):
            rows = slice(2 * run, 2 * run + 2)
            learner.observe(cues[rows], reward[rows], done[rows], None if values is None else values[rows])
    expected = torch.stack([learner.values() for learner in alone])
    assert torch.allclose(together.values(), expected, atol=1e-6)
    assert expected.abs().sum() > 0


def test_fixed_cue_values_are_the_papers():
    learner = CueAssociation(CueConfig(mode="innate"), 2, 2, 0.99, torch.device("cpu"))
    assert learner.values().tolist() == [5.0, -5.0, -2.0]
    learner.observe(torch.ones(2, 2, 3), torch.ones(2, 2), torch.zeros(2, dtype=torch.bool))
    assert learner.values().tolist() == [5.0, -5.0, -2.0]
    assert math.isclose(float(learner.weights.abs().sum()), 0.0)


def test_potential_based_shaping_adds_discounted_potential_difference():
    plain = PavlovianAgent(A, P, F, AgentConfig())
    shaped = PavlovianAgent(A, P, F, AgentConfig(pavlovian=PavlovianConfig(shaping=True)))
    shaped.load_state_dict(plain.state_dict())
    batch = batch_of(6)
    cue_values = torch.tensor([5.0, -5.0, -2.0])
    y_plain, _ = plain.targets(batch, cue_values)
    y_shaped, _ = shaped.targets(batch, cue_values)
    _, v_next = plain.target_network(batch["next_observation", "patch"], batch["next_observation", "vector"])
    _, v_now = plain.target_network(batch["observation", "patch"], batch["observation", "vector"])
    shaping = batch["bootstrap_discount"][:, None] * v_next - v_now
    assert torch.allclose(y_shaped - y_plain, shaping, atol=1e-5)
    # At termination (bootstrap discount 0) the potential of the terminal state is 0.
    terminal = batch["bootstrap_discount"] == 0
    assert torch.allclose((y_shaped - y_plain)[terminal], -v_now[terminal], atol=1e-5)


def test_motivational_gate_scales_bias_and_learning_rate():
    from pavrl.config.agent import MotivationConfig

    gated = AgentConfig(
        pavlovian=PavlovianConfig(weight=1.0), motivation=MotivationConfig(enabled=True, pavlovian_gain=1.0)
    )
    agent = PavlovianAgent(A, P, F + 1, gated)
    plain = PavlovianAgent(A, P, F + 1, AgentConfig(pavlovian=PavlovianConfig(weight=1.0)))
    plain.load_state_dict(agent.state_dict())
    obs = observations(2)
    obs = TensorDict(
        {"patch": obs["patch"], "vector": torch.cat([obs["vector"], torch.zeros(2, A, 1)], -1)},
        batch_size=[2],
    )  # empty batteries
    successors = TensorDict(
        {
            "patch": obs["patch"][:, None].expand(2, 5, A, 4, P, P),
            "vector": obs["vector"][:, None].expand(2, 5, A, F + 1) + torch.randn(2, 5, A, F + 1),
        },
        batch_size=[2, 5, A],
    )
    _, bias_gated = preferences(agent, obs, successors)
    _, bias_plain = preferences(plain, obs, successors)
    assert torch.allclose(bias_gated, 2.0 * bias_plain, atol=1e-6)
    batch = batch_of(6)
    batch["observation", "vector"] = torch.cat([batch["observation", "vector"], torch.zeros(6, A, 1)], -1)
    batch["next_observation", "vector"] = torch.cat(
        [batch["next_observation", "vector"], torch.zeros(6, A, 1)], -1
    )
    # The learning rates scale with the batch's battery (empty: min_learning_scale 0.2): Adam's
    # first step moves each weight by lr x scale x g / (|g| + eps), at most lr x scale.
    learner = StackedAgents(agent, [agent])
    before = [p.clone() for p in agent.network.parameters()]
    learner.update(batch.unsqueeze(0), torch.tensor([[5.0, -5.0, -2.0]]), torch.tensor([True]))
    assert float(learner.learning_scale[0]) == pytest.approx(0.2)
    moved = zip(agent.network.parameters(), before, strict=True)
    step = max(float((p.detach() - b).abs().max()) for p, b in moved)
    assert step == pytest.approx(0.2 * agent.config.dqn.lr, rel=1e-3)


def test_the_state_value_cue_baseline_is_the_advantage_that_follows_the_cue():
    """O + gamma^H V(s_(t+H)) - V(s_t), bootstrapped on the state acted on H steps later,
    and cut without a bootstrap where the episode ends first."""
    config = CueConfig(mode="learned", horizon=2, learning_rate=1.0, baseline="state_value")
    cpu = torch.device("cpu")
    no, gate = torch.zeros(1, 1, 3), torch.tensor([[[1.0, 0.0, 0.0]]])
    going = torch.tensor([False])
    learner = CueAssociation(config, num_envs=1, num_agents=1, gamma=0.5, device=cpu)
    learner.observe(gate, torch.tensor([[1.0]]), going, torch.tensor([[3.0]]))  # V(s_t) = 3
    learner.observe(no, torch.tensor([[2.0]]), going, torch.tensor([[4.0]]))
    assert float(learner.weights[0, 0]) == 0.0  # two rewards in, its end state not yet valued
    learner.observe(no, torch.tensor([[8.0]]), going, torch.tensor([[6.0]]))  # V(s_(t+2)) = 6
    assert float(learner.weights[0, 0]) == pytest.approx(1 + 0.5 * 2 + 0.25 * 6 - 3)
    assert float(learner.baseline) == 0.0
    cut = CueAssociation(config, num_envs=1, num_agents=1, gamma=0.5, device=cpu)
    cut.observe(gate, torch.tensor([[1.0]]), going, torch.tensor([[3.0]]))
    cut.observe(no, torch.tensor([[2.0]]), torch.tensor([True]), torch.tensor([[4.0]]))
    assert float(cut.weights[0, 0]) == pytest.approx(1 + 0.5 * 2 - 3)
    with pytest.raises(ValueError, match="state values"):
        cut.observe(no, torch.tensor([[2.0]]), going)


def test_the_bias_limited_to_the_q_spread_reorders_no_further_than_q():
    bias = torch.tensor([[0.0, 4.0, -2.0, 1.0, 0.0], [0.0, 0.5, -0.5, 0.0, 0.0]])
    q = torch.tensor([[1.0, 2.0, 3.0, 1.0, 1.0], [0.0, 1.0, 2.0, 0.0, 0.0]])
    limited = bias_term(bias, q, 2.0, "q_spread")
    # Row 0: |B_P| up to 4 against a spread of 2, halved; row 1: within its spread, kept.
    assert limited.tolist() == [[0.0, 4.0, -2.0, 1.0, 0.0], [0.0, 1.0, -1.0, 0.0, 0.0]]
    assert torch.equal(bias_term(bias, q, 2.0), 2.0 * bias)


def test_the_gated_bias_is_strong_while_q_is_unreliable_and_fades_as_it_predicts(paper_map, tmp_path):
    """gate=mf_reliability: w_P (1 - chi), chi a Pearce-Hall estimate from the updates' RPEs,
    from 0; by hand, then in training (the logged gate falls as Q learns), in a checkpoint
    and in inference (a fully reliable Q acts as w_P = 0)."""
    from pavrl.agents.arbitration import pearce_hall_after, rpe_surprise
    from pavrl.agents.pavlovian import gated_weight
    from pavrl.training.evaluate import InferenceAgent, load_agent
    from pavrl.training.trainer import Trainer

    pav = PavlovianConfig(gate="mf_reliability", gate_rate=0.5, gate_rpe_max=2.0)
    rpe = torch.tensor([[1.0, -4.0], [0.0, 1.0]])
    surprise = rpe_surprise(rpe, pav.gate_rpe_max)  # |RPE| clipped at 2, over 2: [0.25, 0.75]
    torch.testing.assert_close(surprise, torch.tensor([0.25, 0.75]))
    chi = pearce_hall_after(torch.zeros(2), surprise, pav.gate_rate)  # 0 + 0.5 (1 - s - 0)
    torch.testing.assert_close(chi, torch.tensor([0.375, 0.125]))
    torch.testing.assert_close(gated_weight(pav, 2.0, chi), torch.tensor([1.25, 1.75]))
    torch.testing.assert_close(gated_weight(PavlovianConfig(), 2.0, chi), torch.tensor([2.0, 2.0]))
    # Training: the gate's factor starts at 1 and falls as the updates' RPEs stay small.
    config = load_config(
        "configs/smoke.yaml",
        [f"train.runs_dir={tmp_path}", "agent.pavlovian.gate=mf_reliability", "train.episodes=8"],
    )
    trainer = Trainer(config)
    run_dir = trainer.train()
    with (run_dir / "metrics.csv").open() as handle:
        gate = [float(r["pavlovian_gate"]) for r in csv.DictReader(handle)]
    assert gate[0] <= 1.0 and gate[-1] < gate[0] and all(0.0 <= g <= 1.0 for g in gate)
    agent = load_agent(run_dir / "checkpoints" / "last.pt")
    served = trainer.agent.pavlovian_reliability
    assert served.shape == (4,) and bool((served > 0).all())
    assert torch.equal(agent.agent.pavlovian_reliability, served)
    engine = BatchedLocalization(paper_map, num_envs=2, seed=0)
    obs = engine.reset()["observation"]
    agent.agent.pavlovian_reliability = torch.ones(4)  # Q fully reliable: no bias
    gated = InferenceAgent(agent.agent).act(obs, env=engine)
    torch.testing.assert_close(gated, agent.act(obs, pavlovian_weight=0.0))


def test_the_pavlovian_weight_fades_linearly_over_its_fraction_of_training():
    config = PavlovianConfig(weight=2.0, fade_fraction=0.5)
    episodes = [0, 25, 50, 80]
    assert [faded_weight(config, e, 100) for e in episodes] == [2.0, 1.0, 0.0, 0.0]
    per_run = fade_factor(config, torch.tensor(episodes), torch.tensor([100, 100, 100, 200]))
    assert per_run.tolist() == pytest.approx([1.0, 0.5, 0.0, 0.2])
    assert faded_weight(PavlovianConfig(weight=2.0), 80, 100) == 2.0
