"""K agents' networks stacked on a run axis compute what each agent computes alone."""

import pytest
import torch
from tensordict import TensorDict
from test_agent import A, F, P, batch_of, observations

from pavrl.agents.agent import PavlovianAgent
from pavrl.agents.stacked import StackedAgents
from pavrl.config.agent import AgentConfig, ModelConfig, NetworkConfig
from pavrl.models.networks import ObservationEncoder
from pavrl.models.per_run import use_per_run_forward
from pavrl.training.config import Config, TrainConfig
from pavrl.training.stacked_learner import per_run_encoder

RUNS = 3


class Reference:
    """One agent trained alone by the update rule written out plainly: its losses, one
    torch.optim.Adam step on their sum (learning rates per part as the agent's config
    gives them, the gradient norm clipped), the soft or periodic target update. What the
    stacked learner must reproduce run by run."""

    def __init__(self, agent: PavlovianAgent) -> None:
        self.agent, config = agent, agent.config
        pavlovian = {id(p) for p in agent.network.pavlovian.parameters()}
        groups = [
            {
                "params": [p for p in agent.network.parameters() if id(p) not in pavlovian],
                "lr": config.dqn.lr,
            },
            {"params": list(agent.network.pavlovian.parameters()), "lr": config.pavlovian.lr},
        ]
        if agent.model is not None:
            groups.append({"params": list(agent.model.parameters()), "lr": config.model.lr})
        if agent.arbitrator is not None:
            groups.append({"params": list(agent.arbitrator.parameters()), "lr": config.arbitration.lr})
        self.optimizer = torch.optim.Adam(groups)
        self.updates = 0

    def update(self, batch, cue_values, imagined=None, alpha=None) -> dict:
        losses = self.agent.losses(batch, cue_values, imagined, alpha)
        total = losses["instrumental"] + losses["pavlovian"] + losses.get("model", 0.0)
        self._step(total + losses.get("arbitration", 0.0))
        return losses

    def planning_update(self, imagined, alpha=None) -> torch.Tensor:
        loss = self.agent.planning_loss(imagined, alpha)
        self._step(loss)
        return loss

    def _step(self, loss: torch.Tensor) -> None:
        agent, dqn = self.agent, self.agent.config.dqn
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if dqn.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(agent.parameters(), dqn.grad_clip)
        self.optimizer.step()
        self.updates += 1
        with torch.no_grad():
            online, target = list(agent.network.parameters()), list(agent.target_network.parameters())
            if dqn.target_update == "soft":
                torch._foreach_lerp_(target, online, dqn.tau)
            elif self.updates % dqn.target_period == 0:
                torch._foreach_copy_(target, online)


def agents(config: AgentConfig):
    out = []
    for seed in range(RUNS + 1):  # the first is the template, whose weights are never used
        torch.manual_seed(seed)
        out.append(PavlovianAgent(A, P, F, config))
    return out[0], out[1:]


@pytest.mark.parametrize(
    ("per_run_encoder", "encoder"),
    [(True, "conv"), (False, "conv"), (False, "mlp")],
    ids=["per_run", "vmap", "mlp encoder"],
)
def test_stacked_acting_equals_each_agent_alone(per_run_encoder, encoder):
    template, alone = agents(AgentConfig(network=NetworkConfig(encoder=encoder)))
    stacked = StackedAgents(template, alone, per_run_encoder=per_run_encoder)
    obs = torch.stack([observations(5, seed=k) for k in range(RUNS)])  # [K, 5]
    q = stacked.q_values(obs)
    for k, agent in enumerate(alone):
        expected, _ = agent.network(obs[k]["patch"], obs[k]["vector"])
        torch.testing.assert_close(q[k], expected, rtol=1e-5, atol=1e-6)
    runs = torch.tensor([2, 0])
    values = stacked.pavlovian_values(obs[runs], runs).sum(dim=-1)  # the channels summed
    for row, k in enumerate(runs.tolist()):
        _, expected = alone[k].network(obs[k]["patch"], obs[k]["vector"])
        torch.testing.assert_close(values[row], expected, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize(
    ("per_run_encoder", "encoder"),
    [(True, "conv"), (False, "conv"), (False, "mlp")],
    ids=["per_run", "vmap", "mlp encoder"],
)
def test_stacked_updates_equal_each_agents_own_and_skip_inactive_runs(per_run_encoder, encoder):
    template, alone = agents(AgentConfig(network=NetworkConfig(hidden=32, latent=16, encoder=encoder)))
    stacked = StackedAgents(template, alone, per_run_encoder=per_run_encoder)
    cue_values = torch.tensor([[5.0, -5.0, -2.0], [1.0, 0.0, -1.0], [2.0, -3.0, 0.5]])
    schedule = [torch.tensor([True, False, True]), torch.tensor([True, True, True])]
    refs = [Reference(agent) for agent in alone]
    for step, active in enumerate(schedule):
        batches = [batch_of(9, seed=10 * step + k) for k in range(RUNS)]
        losses = stacked.update(torch.stack(batches), cue_values, active)
        for k, agent in enumerate(alone):
            if bool(active[k]):
                own = refs[k].update(batches[k], cue_values[k])
                torch.testing.assert_close(
                    losses["instrumental"][k], own["instrumental"].detach(), rtol=1e-5, atol=1e-6
                )
    for k, agent in enumerate(alone):
        mine = TensorDict.from_module(agent.network).detach()
        theirs = stacked.params["network"][k].detach()
        for key, value in mine.items(True, True):
            torch.testing.assert_close(theirs.get(key), value, rtol=1e-4, atol=1e-6)
        target = TensorDict.from_module(agent.target_network)
        for key, value in target.items(True, True):
            torch.testing.assert_close(stacked.target[k].get(key), value, rtol=1e-4, atol=1e-6)
    assert stacked.updates.tolist() == [2, 1, 2] == [r.updates for r in refs]


def test_stacked_updates_take_each_runs_own_advantage_learning_alpha():
    template, alone = agents(AgentConfig(network=NetworkConfig(hidden=32, latent=16)))
    stacked = StackedAgents(template, alone, per_run_encoder=True)
    cue_values = torch.tensor([[5.0, -5.0, -2.0]]).expand(RUNS, 3)
    alpha = torch.tensor([0.0, 0.9, 0.5])
    batches = [batch_of(9, seed=k) for k in range(RUNS)]
    # The alphas reach the losses: without its alpha run 1's loss is another.
    plain = alone[1].losses(batches[1], cue_values[1], alpha=0.0)["instrumental"].detach()
    losses = stacked.update(torch.stack(batches), cue_values, torch.ones(RUNS, dtype=torch.bool), alpha)
    assert not torch.isclose(plain, losses["instrumental"][1], rtol=1e-3)
    for k, agent in enumerate(alone):
        own = Reference(agent).update(batches[k], cue_values[k], alpha=float(alpha[k]))
        torch.testing.assert_close(
            losses["instrumental"][k], own["instrumental"].detach(), rtol=1e-5, atol=1e-6
        )


def test_a_per_run_forward_outside_vmap_is_the_module_with_its_gradients():
    torch.manual_seed(0)
    plain = ObservationEncoder(A, P, F, NetworkConfig())
    wrapped = ObservationEncoder(A, P, F, NetworkConfig())
    wrapped.load_state_dict(plain.state_dict())
    use_per_run_forward(wrapped, ObservationEncoder)
    obs = observations(4)
    vector = obs["vector"].clone().requires_grad_()
    expected, got = plain(obs["patch"], vector), wrapped(obs["patch"], vector)
    torch.testing.assert_close(got, expected)
    weights = torch.randn_like(expected)
    grads = torch.autograd.grad((expected * weights).sum(), [vector, *plain.parameters()])
    wrapped_grads = torch.autograd.grad((got * weights).sum(), [vector, *wrapped.parameters()])
    for a, b in zip(grads, wrapped_grads, strict=True):
        torch.testing.assert_close(b, a)


def test_lockstep_encoder_auto_is_per_run_for_convolutions_on_cpu_and_vmap_elsewhere():
    cpu, cuda = torch.device("cpu"), torch.device("cuda")

    def config(encoder="conv", **train):
        return Config(train=TrainConfig(**train), agent=AgentConfig(network=NetworkConfig(encoder=encoder)))

    assert per_run_encoder(config(), cpu) and not per_run_encoder(config(), cuda)
    assert not per_run_encoder(config("mlp"), cpu)
    assert per_run_encoder(config(lockstep_encoder="per_run"), cuda)
    assert not per_run_encoder(config(lockstep_encoder="vmap"), cpu)


def model_batch_of(n, seed):
    """A real batch with the first-step fields the transition model learns from."""
    batch = batch_of(n, seed)
    g = torch.Generator().manual_seed(seed + 7)
    batch["step_reward"] = torch.randn(n, A, generator=g)
    batch["step_next_vector"] = torch.randn(n, A, F, generator=g)
    batch["step_terminated"] = torch.rand(n, generator=g) < 0.2
    return batch


def test_stacked_model_imagined_and_planning_updates_equal_each_agents_own():
    """The model's loss, imagined batches that count only where their weight is 1, and Dyna-Q
    planning backups: each run's step is the agent's own."""
    config = AgentConfig(
        network=NetworkConfig(hidden=32, latent=16), model=ModelConfig(enabled=True, hidden=16)
    )
    template, alone = agents(config)
    stacked = StackedAgents(template, alone, per_run_encoder=True)
    cue_values = torch.tensor([[5.0, -5.0, -2.0]]).expand(RUNS, 3)
    active = torch.tensor([True, True, False])
    weight = torch.tensor([1.0, 0.0, 1.0])  # run 1 has no imagined data yet
    batches = [model_batch_of(9, seed=k) for k in range(RUNS)]
    imagined = [batch_of(6, seed=20 + k).exclude("cue_counts", "pavlovian_discount") for k in range(RUNS)]
    losses = stacked.update(
        torch.stack(batches), cue_values, active, imagined=torch.stack(imagined), imagined_weight=weight
    )
    planning = stacked.planning_update(torch.stack(imagined), torch.tensor([False, True, True]))
    refs = [Reference(agent) for agent in alone]
    for k, agent in enumerate(alone):
        if bool(active[k]):
            own = refs[k].update(batches[k], cue_values[k], imagined[k] if weight[k] else None)
            for key in ("instrumental", "model"):
                torch.testing.assert_close(losses[key][k], own[key].detach(), rtol=1e-5, atol=1e-6)
        if k > 0:
            own_planning = refs[k].planning_update(imagined[k])
            torch.testing.assert_close(planning[k], own_planning.detach(), rtol=1e-5, atol=1e-6)
        for name, module in (("network", agent.network), ("model", agent.model)):
            for key, value in TensorDict.from_module(module).items(True, True):
                torch.testing.assert_close(
                    stacked.params[name][k].get(key).detach(), value, rtol=1e-4, atol=1e-6
                )
    assert stacked.updates.tolist() == [1, 2, 1] == [r.updates for r in refs]


def test_one_run_without_the_run_axis_equals_the_agent_alone():
    """The fast path of K = 1 (no vmap: the template holds the run's tensors, params are views
    [1, ...] of them) acts, updates (model, imagined batch, planning backup) and steps its
    target network as the agent does alone."""
    config = AgentConfig(
        network=NetworkConfig(hidden=32, latent=16), model=ModelConfig(enabled=True, hidden=16)
    )
    template, alone = agents(config)
    agent = alone[0]
    stacked = StackedAgents(template, [agent])
    assert stacked.single_run and stacked.num_runs == 1
    obs = observations(5, seed=3)
    q = stacked.q_values(obs.unsqueeze(0))
    expected, _ = agent.network(obs["patch"], obs["vector"])
    torch.testing.assert_close(q[0], expected, rtol=1e-5, atol=1e-6)
    cue_values = torch.tensor([[5.0, -5.0, -2.0]])
    on = torch.ones(1, dtype=torch.bool)
    reference = Reference(agent)
    for step in range(3):
        batch = model_batch_of(9, seed=step)
        imagined = batch_of(6, seed=20 + step).exclude("cue_counts", "pavlovian_discount")
        losses = stacked.update(batch.unsqueeze(0), cue_values, on, imagined=imagined.unsqueeze(0))
        planning = stacked.planning_update(imagined.unsqueeze(0), on)
        own = reference.update(batch, cue_values[0], imagined)
        own_planning = reference.planning_update(imagined)
        for key in ("instrumental", "pavlovian", "model"):
            torch.testing.assert_close(losses[key][0], own[key].detach(), rtol=1e-5, atol=1e-6)
        torch.testing.assert_close(planning[0], own_planning.detach(), rtol=1e-5, atol=1e-6)
    for name, module in (("network", agent.network), ("model", agent.model)):
        for key, value in TensorDict.from_module(module).items(True, True):
            torch.testing.assert_close(stacked.params[name][0].get(key).detach(), value, rtol=1e-4, atol=1e-6)
    for key, value in TensorDict.from_module(agent.target_network).items(True, True):
        torch.testing.assert_close(stacked.target[0].get(key), value, rtol=1e-4, atol=1e-6)
    assert stacked.updates.tolist() == [6] == [reference.updates]
    # A skipped step moves nothing.
    before = stacked.params.detach().clone()
    stacked.update(model_batch_of(9, seed=9).unsqueeze(0), cue_values, ~on)
    assert (stacked.params.detach() == before).all()
