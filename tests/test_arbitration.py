import pytest
import torch
from conftest import MODEL_BASED_OVERRIDES
from tensordict import TensorDict

from pavrl.agents.agent import PavlovianAgent
from pavrl.agents.arbitration import Arbitrator, EpisodeSurprise, hybrid_q, kl_weight_after
from pavrl.agents.model_based import model_based_q, shift_patch
from pavrl.config.agent import AgentConfig, ArbitrationConfig, ModelConfig
from pavrl.envs import BatchedLocalization
from pavrl.training.config import load_config
from pavrl.training.evaluate import StackedPolicy
from pavrl.training.trainer import Trainer


def test_hybrid_q_is_exactly_the_mix():
    q_mb, q_mf = torch.randn(3, 4, 5), torch.randn(3, 4, 5)
    w = torch.tensor([0.0, 0.25, 0.5, 1.0])
    mixed = hybrid_q(q_mb, q_mf, w)
    for k in range(4):
        assert torch.allclose(mixed[:, k], w[k] * q_mb[:, k] + (1 - w[k]) * q_mf[:, k])


def test_reliability_drives_the_weight():
    arbitrator = Arbitrator(ArbitrationConfig(mode="learned"), num_agents=2)
    assert torch.equal(arbitrator.weight(), torch.zeros(2)), "w = 0 before the warm-up ends"
    arbitrator.activate()
    arbitrator.observe_rpe(torch.full((64, 2), 3.0))
    for _ in range(50):
        arbitrator.observe_spe(torch.full((16, 2), 0.02))  # an accurate model
        arbitrator.step_dynamics()
    accurate = arbitrator.weight().clone()
    p_accurate = arbitrator.p_mb.clone()
    for _ in range(50):
        arbitrator.observe_spe(torch.rand(16, 2) * 0.3 + 0.7)  # a corrupted model
        arbitrator.step_dynamics()
    corrupted = arbitrator.weight()
    assert (corrupted < accurate - 0.2).all()
    assert (arbitrator.p_mb < p_accurate).all()
    assert (arbitrator.chi_mb() < 0.2).all()


def test_lee_mode_uses_p_and_learned_mode_learns_towards_the_better_system():
    arbitrator = Arbitrator(ArbitrationConfig(mode="learned", kl_weight=0.0), num_agents=1)
    arbitrator.activate()
    optimizer = torch.optim.Adam(arbitrator.parameters(), lr=0.05)
    target = torch.randn(256, 1)
    good, bad = target + 0.01 * torch.randn(256, 1), target + 3.0 * torch.randn(256, 1)
    before = float(arbitrator.weight().detach())
    for _ in range(200):
        loss = arbitrator.loss(q_mb=good, q_mf=bad, target=target, kl_weight=0.0)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    assert float(arbitrator.weight().detach()) > max(before, 0.9)
    lee = Arbitrator(ArbitrationConfig(mode="lee"), num_agents=1)
    lee.activate()
    assert torch.equal(lee.weight(), lee.p_mb)


def test_episode_surprise_is_each_episodes_return_against_its_first_states_value():
    """Two runs of two envs, one agent, gamma 0.5: each finished episode's |G - V_MF(s_0)|
    / rpe_max, averaged over the run's episodes that ended at that step."""
    surprise = EpisodeSurprise(num_envs=4, num_agents=1, gamma=0.5, rpe_max=10.0, device="cpu", num_runs=2)
    no = torch.zeros(4, dtype=torch.bool)
    assert surprise.needs_values()
    values = torch.tensor([[4.0], [1.0], [2.0], [30.0]])
    mean, ended = surprise.observe(values, torch.tensor([[1.0], [2.0], [0.0], [1.0]]), no)
    assert not ended.any() and not surprise.needs_values()
    # Values of later states are not predictions of the episode's return: ignored.
    done = torch.tensor([True, False, True, True])
    mean, ended = surprise.observe(None, torch.tensor([[2.0], [8.0], [4.0], [1.0]]), done)
    # env 0: G = 1 + 0.5 * 2 = 2 against 4; env 2: G = 0 + 0.5 * 4 = 2 against 2; env 3:
    # G = 1.5 against 30, clipped at rpe_max: surprise 1.
    assert ended.tolist() == [True, True]
    torch.testing.assert_close(mean, torch.tensor([[0.2], [(0.0 + 1.0) / 2]]))
    assert surprise.needs_values()
    values = torch.tensor([[5.0], [99.0], [0.0], [0.0]])  # env 1 goes on: its 99 is ignored
    done = torch.tensor([True, True, False, False])
    mean, ended = surprise.observe(values, torch.tensor([[5.0], [0.0], [0.0], [0.0]]), done)
    # env 0's new episode: G = 5 against 5; env 1: G = 2 + 0.5 * 8 + 0.25 * 0 = 6 against 1.
    assert ended.tolist() == [True, False]
    torch.testing.assert_close(mean[0], torch.tensor([(0.0 + 0.5) / 2]))


def test_the_episode_source_moves_chi_mf_per_episode_and_not_per_batch():
    arbitrator = Arbitrator(ArbitrationConfig(mode="learned", rpe_source="episode", pearce_hall_rate=0.5), 2)
    arbitrator.observe_rpe(torch.full((64, 2), 10.0))  # replayed batches are no evidence
    assert torch.equal(arbitrator.chi_mf, torch.full((2,), 0.5))
    arbitrator.observe_episodes(torch.tensor([1.0, 0.0]))
    torch.testing.assert_close(arbitrator.chi_mf, torch.tensor([0.25, 0.75]))
    replayed = Arbitrator(ArbitrationConfig(mode="learned", pearce_hall_rate=0.5), 2)
    replayed.observe_rpe(torch.full((64, 2), 10.0))
    torch.testing.assert_close(replayed.chi_mf, torch.full((2,), 0.25))


def test_the_kl_anchor_fades_linearly_to_zero_over_its_updates():
    constant = ArbitrationConfig(mode="learned", kl_weight=0.1)
    assert kl_weight_after(constant, 10**6) == 0.1
    annealed = ArbitrationConfig(mode="learned", kl_weight=0.1, kl_anneal_updates=200)
    weights = [kl_weight_after(annealed, u) for u in (0, 100, 200, 10**6)]
    assert weights == pytest.approx([0.1, 0.05, 0.0, 0.0])
    per_run = kl_weight_after(annealed, torch.tensor([0, 100, 400]))  # one count per lockstep run
    assert torch.allclose(per_run, torch.tensor([0.1, 0.05, 0.0]))
    # The agent's arbitration loss past the anneal is the MSE alone.
    arbitrator = Arbitrator(annealed, num_agents=2)
    arbitrator.activate()
    q_mb, q_mf, target = torch.randn(8, 2), torch.randn(8, 2), torch.randn(8, 2)
    anchored = arbitrator.loss(q_mb, q_mf, target, kl_weight_after(annealed, 0))
    free = arbitrator.loss(q_mb, q_mf, target, kl_weight_after(annealed, 200))
    assert torch.equal(free, arbitrator.loss(q_mb, q_mf, target, 0.0)) and not torch.equal(anchored, free)


def test_shift_patch_moves_the_view():
    patch = torch.zeros(1, 1, 5, 5)
    patch[0, 0, 1, 2] = 1  # one cell above the centre (row 0 is +y)
    up = shift_patch(patch, torch.tensor([0]))
    assert up[0, 0, 2, 2] == 1 and up[0, 0, 0].sum() == 0  # now at the centre; the new top row unknown
    right = shift_patch(patch, torch.tensor([3]))
    assert right[0, 0, 1, 1] == 1
    assert torch.equal(shift_patch(patch, torch.tensor([4])), patch)


def test_model_based_q_shapes_and_corrupted_model_lowers_w(paper_map):
    config = AgentConfig(model=ModelConfig(enabled=True), arbitration=ArbitrationConfig(mode="learned"))
    engine = BatchedLocalization(paper_map, num_envs=2, seed=0)
    agent = PavlovianAgent(4, 11, 20, config)
    obs = engine.reset()["observation"]
    q_mb, spread = model_based_q(agent, obs, 0.99)
    assert q_mb.shape == (2, 4, 5) and spread.shape == (2, 4, 5) and (spread >= 0).all()
    agent.arbitrator.activate()
    q_hyb = StackedPolicy([agent]).preferences(obs, [0.0], None)
    assert q_hyb.shape == (2, 4, 5)


def test_imagined_transitions_never_enter_the_real_buffer(tmp_path):
    config = load_config(
        "configs/smoke.yaml",
        [
            f"train.runs_dir={tmp_path}",
            "train.episodes=8",
            "train.eval_episodes=0",
            *MODEL_BASED_OVERRIDES,
        ],
    )
    trainer = Trainer(config)
    trainer.train()
    real_transitions = (trainer.env_steps - (config.agent.dqn.n_step - 1)) * config.env.num_envs
    assert len(trainer.learner.replay) == min(real_transitions, config.train.buffer_size)
    assert int(trainer.learner.imagined_generated[0]) > 0 and len(trainer.learner.imagined) > 0
    # Real transitions carry the one-step data only real steps have.
    assert "step_next_vector" in trainer.learner.replay.storage.keys()
    assert "step_next_vector" not in trainer.learner.imagined.storage.keys()


def test_model_successors_have_the_engines_layout(paper_map):
    from pavrl.agents.model_based import model_successors

    engine = BatchedLocalization(paper_map, num_envs=2, seed=0)
    obs = engine.reset()["observation"]
    agent = PavlovianAgent(4, 11, 20, AgentConfig(model=ModelConfig(enabled=True)))
    imagined = model_successors(agent, obs)
    real = engine.successor_observations()
    assert imagined.batch_size == real.batch_size
    assert imagined["patch"].shape == real["patch"].shape and imagined["vector"].shape == real["vector"].shape


def test_multi_step_lookahead_by_hand(paper_map):
    from pavrl.agents.model_based import imagine, model_based_q_taken

    torch.manual_seed(0)
    agent = PavlovianAgent(4, 11, 20, AgentConfig(model=ModelConfig(enabled=True, members=2)))
    engine = BatchedLocalization(paper_map, num_envs=2, seed=0)
    obs = engine.reset()["observation"]
    action = torch.tensor([[0, 1, 2, 3], [4, 3, 2, 1]])
    one, _ = model_based_q(agent, obs, 0.9, steps=1)
    assert torch.allclose(
        model_based_q_taken(agent, obs, action, 0.9, steps=1),
        one.gather(-1, action.unsqueeze(-1)).squeeze(-1),
        atol=1e-5,
    )
    two = model_based_q_taken(agent, obs, action, 0.9, steps=2)
    # By hand, member by member: reward, then the target's greedy action, then its tail.
    first = imagine(agent, obs, action)
    expected = []
    for m in range(2):
        state = TensorDict({"patch": first["patch"][m], "vector": first["vector"][m]}, batch_size=[2])
        q, _ = agent.target_network(state["patch"], state["vector"])
        second = imagine(agent, state, q.argmax(-1))
        q_end, _ = agent.target_network(second["patch"][m], second["vector"][m])
        value = first["reward"][m] + 0.9 * (1 - first["done"][m]) * (
            second["reward"][m] + 0.9 * (1 - second["done"][m]) * q_end.max(-1).values
        )
        expected.append(value)
    assert torch.allclose(two, torch.stack(expected).mean(0), atol=1e-5)
    q_two, _ = model_based_q(agent, obs, 0.9, steps=2)
    assert torch.allclose(q_two.gather(-1, action.unsqueeze(-1)).squeeze(-1), two, atol=1e-5)


def test_the_hybrid_target_bootstraps_on_the_mix_that_w_sets(paper_map):
    """arbitration.target = hybrid: y = r + discount max_a (w Q_MB + (1 - w) Qbar_MF)(s', a);
    w = 0 before the model-based system enters, and Lee's P_MB itself in "lee" mode."""
    torch.manual_seed(0)
    config = AgentConfig(
        model=ModelConfig(enabled=True, members=2), arbitration=ArbitrationConfig(mode="lee", target="hybrid")
    )
    agent = PavlovianAgent(4, 11, 20, config)
    engine = BatchedLocalization(paper_map, num_envs=3, seed=0)
    nxt = engine.step(torch.randint(0, 5, (3, 4)))["next", "observation"]
    discounts = torch.tensor([0.9, 0.5, 0.0])
    transitions = {"next_observation": nxt, "reward": torch.randn(3, 4), "bootstrap_discount": discounts}
    batch = TensorDict(transitions, batch_size=[3])
    q_mf, _ = agent.target_network(nxt["patch"], nxt["vector"])
    q_mb, _ = model_based_q(agent, nxt, config.dqn.gamma)
    discount = batch["bootstrap_discount"][:, None]
    torch.testing.assert_close(agent.hybrid_target(batch), batch["reward"] + discount * q_mf.amax(-1))
    agent.arbitrator.activate()
    agent.arbitrator.p_mb.fill_(1.0)  # w = P_MB = 1: the model-based values alone
    torch.testing.assert_close(agent.hybrid_target(batch), batch["reward"] + discount * q_mb.amax(-1))
    agent.arbitrator.p_mb.copy_(torch.tensor([0.0, 0.25, 0.5, 1.0]))
    mixed = hybrid_q(q_mb, q_mf, agent.arbitrator.p_mb)
    torch.testing.assert_close(agent.hybrid_target(batch), batch["reward"] + discount * mixed.amax(-1))


def test_oracle_planner_imagines_the_exact_env_transitions(tmp_path):
    """dyna.model = oracle: no learned model; imagined transitions are the simulator's own."""
    config = load_config(
        "configs/smoke.yaml",
        [
            f"train.runs_dir={tmp_path}",
            "train.episodes=4",
            "train.eval_episodes=0",
            "agent.dyna.enabled=true",
            "agent.dyna.model=oracle",
            "agent.dyna.warmup_steps=5",
            "agent.dyna.depth=2",
            "agent.dyna.planning_updates=2.0",
        ],
    )
    trainer = Trainer(config)
    backups = []
    real_backup = trainer.learner._planning_update
    trainer.learner._planning_update = lambda active, alpha: (
        backups.append(int(active.sum())) or real_backup(active, alpha)
    )
    trainer.train()
    # Two planning backups per real step once the imagined buffer holds a batch.
    assert backups and set(backups) == {1}
    real_updates = int(trainer.learner.stacked.updates[0]) - len(backups)
    assert len(backups) == pytest.approx(2 * real_updates, abs=2 * 20)
    assert trainer.agent.model is None and trainer.learner.oracle
    assert int(trainer.learner.imagined_generated[0]) > 0 and int(trainer.learner.imagined_dropped[0]) == 0
    real_transitions = (trainer.env_steps - (config.agent.dqn.n_step - 1)) * config.env.num_envs
    assert len(trainer.learner.replay) == min(real_transitions, config.train.buffer_size)
    # Replayed real states carry their true state; stepping them again gives the stored one-step data.
    real = trainer.learner.replay.sample(torch.rand(1, 32, dtype=torch.float64))[0]
    again = trainer.engine.simulate(real["state"], real["action"])
    assert torch.equal(again["reward", "instrumental"], real["step_reward"])
    assert torch.equal(again["terminated"], real["step_terminated"])
    # Position noise differs between draws; everything else of the next vector must agree.
    exact = [k for k in range(real["step_next_vector"].shape[-1]) if k not in (0, 1)]
    assert torch.equal(again["observation", "vector"][..., exact], real["step_next_vector"][..., exact])


def test_the_lookahead_runs_the_convolutions_once_per_shift_with_the_same_values(paper_map):
    from pavrl.agents.model_based import _target_q_of_shifted, shift_patch

    torch.manual_seed(0)
    agent = PavlovianAgent(4, 11, 20, AgentConfig(model=ModelConfig(enabled=True, members=3)))
    engine = BatchedLocalization(paper_map, num_envs=2, seed=0)
    obs = engine.reset()["observation"]
    members, actions = 3, 5
    displacement = torch.randint(0, 5, (members, actions, 2, 4))  # every shift occurs
    assert displacement.unique().numel() == 5
    vector = obs["vector"] + 0.1 * torch.randn(members, actions, 2, 4, 20)
    patch = shift_patch(obs["patch"].expand(members, actions, *obs["patch"].shape), displacement)
    each, _ = agent.target_network(patch, vector)  # one convolution per (member, action)
    shared = _target_q_of_shifted(agent, obs["patch"], displacement, vector)
    # The same arithmetic on fewer patches: only the kernels' batch, and so their summation
    # order, differs. A float32 dot product of n terms rounds by at most n * 2^-24 of the sum
    # of its terms' magnitudes; the longest here is the first MLP layer's (n < 1000).
    bound = 1000 * 2**-24
    assert torch.allclose(shared, each, rtol=bound, atol=bound * float(each.abs().max()))
