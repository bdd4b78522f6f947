"""K independent agents' networks on a leading run axis, evaluated and trained as one.

The parameters of K :class:`PavlovianAgent` networks are stacked into one TensorDict with
a leading run dim (``tensordict``'s ``from_module`` / ``to_module``) and every forward
pass is ``torch.vmap``-ed over it: the heads are one batched call for the K runs, the
observation encoder one forward per run inside it (its convolutions are faster so on
CPU; :mod:`pavrl.models.per_run`). The loss is the agent's own
:meth:`PavlovianAgent.losses`, vmapped; each run's gradient is its own loss's.
:class:`RunAdam` is Adam with a step count, a gradient-norm clip and an on/off switch
per run: torch.optim.Adam keeps one step count per tensor, but a run that enters a
lockstep slot later must start with fresh bias corrections, and a run that is not due an
update must not move at all.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict
from torch.func import vmap

from pavrl.agents.agent import PavlovianAgent
from pavrl.models.networks import ObservationEncoder
from pavrl.models.per_run import use_per_run_forward


def stack_networks(modules: list[torch.nn.Module]) -> TensorDict:
    """The parameters of ``modules`` (same architecture) stacked on a leading run dim."""
    return torch.stack([TensorDict.from_module(m).detach() for m in modules]).clone()


class RunAdam:
    """Adam (torch's defaults: no weight decay, no amsgrad) over stacked parameters, per run.

    Args:
        params: TensorDict [K] of parameters (leaves requiring grad).
        lr: TensorDict [K]-less of per-leaf learning rates (floats), same keys as ``params``.
        betas, eps: Adam's coefficients.
        grad_clip: max global gradient norm of each run (0: no clipping).
    """

    def __init__(
        self,
        params: TensorDict,
        lr: dict,
        betas: tuple[float, float] = (0.9, 0.999),
        eps: float = 1e-8,
        grad_clip: float = 0.0,
    ) -> None:
        self.params = params
        self.lr = lr
        self.betas = betas
        self.eps = eps
        self.grad_clip = grad_clip
        runs = params.batch_size[0]
        self.exp_avg = torch.zeros_like(params.detach())
        self.exp_avg_sq = torch.zeros_like(params.detach())
        self.steps = torch.zeros(runs, dtype=torch.float64, device=params.device)

    def restart(self, runs: torch.Tensor) -> None:
        """Fresh moments and step counts for the runs in bool mask ``runs`` [K]."""
        self.steps[runs] = 0.0
        self.exp_avg[runs] = 0.0
        self.exp_avg_sq[runs] = 0.0

    @torch.no_grad()
    def step(self, grads: TensorDict, active: torch.Tensor) -> torch.Tensor:
        """One Adam step of the runs in bool mask ``active`` [K]; the others do not move.
        Returns each run's gradient norm before clipping [K]."""
        runs = active.numel()
        norms = torch.stack([g.pow(2).flatten(1).sum(1) for g in grads.values(True, True)]).sum(0).sqrt()
        if self.grad_clip > 0:
            # As torch.nn.utils.clip_grad_norm_, per run.
            scale = (self.grad_clip / (norms + 1e-6)).clamp(max=1.0)
            grads = grads.apply(lambda g: g * scale.view(runs, *([1] * (g.dim() - 1))))
        self.steps += active.double()
        beta1, beta2 = self.betas
        steps = self.steps.clamp(min=1.0)
        correction1 = (1.0 - beta1**steps).float()
        correction2_sqrt = (1.0 - beta2**steps).sqrt().float()
        for key, param in self.params.items(True, True):
            grad = grads.get(key)
            shape = (runs, *([1] * (param.dim() - 1)))
            on = active.view(shape)
            exp_avg, exp_avg_sq = self.exp_avg.get(key), self.exp_avg_sq.get(key)
            new_avg = torch.lerp(exp_avg, grad, 1.0 - beta1)
            new_sq = exp_avg_sq * beta2 + (1.0 - beta2) * grad * grad
            denom = new_sq.sqrt() / correction2_sqrt.view(shape) + self.eps
            update = new_avg / denom * (self.lr[key] / correction1).view(shape)
            exp_avg.copy_(torch.where(on, new_avg, exp_avg))
            exp_avg_sq.copy_(torch.where(on, new_sq, exp_avg_sq))
            param.copy_(torch.where(on, param - update, param))
        return norms

    def state_dict(self) -> dict:
        return {
            "exp_avg": self.exp_avg.to_dict(),
            "exp_avg_sq": self.exp_avg_sq.to_dict(),
            "steps": self.steps,
        }

    def load_state_dict(self, state: dict) -> None:
        self.exp_avg.update_(TensorDict(state["exp_avg"], batch_size=self.exp_avg.batch_size))
        self.exp_avg_sq.update_(TensorDict(state["exp_avg_sq"], batch_size=self.exp_avg_sq.batch_size))
        self.steps.copy_(state["steps"])


class StackedAgents:
    """The networks of K runs of one agent architecture, with their target networks.

    ``template`` supplies the architecture and the update rule; its own weights are never
    used (each call swaps run k's in). The agents' options must agree except w_P, which
    is per run (:attr:`pavlovian_weight`). ``per_run_encoder``: evaluate the encoder one run
    at a time inside vmap (faster on CPU) instead of torch.vmap's batched convolution.
    """

    def __init__(
        self, template: PavlovianAgent, agents: list[PavlovianAgent], per_run_encoder: bool = True
    ) -> None:
        self.template = template
        if per_run_encoder:  # the encoders one run at a time under vmap (models/per_run.py)
            use_per_run_forward(template, ObservationEncoder)
        config = template.config
        self.params = stack_networks([a.network for a in agents])
        self.params.apply_(lambda p: p.requires_grad_())
        self.target = stack_networks([a.target_network for a in agents])
        self.updates = torch.zeros(len(agents), dtype=torch.long, device=self.params.device)
        pavlovian_keys = {
            ("pavlovian", *k) for k in TensorDict.from_module(template.network.pavlovian).keys(True, True)
        }
        self.lr = {
            key: (config.pavlovian.lr if key in pavlovian_keys else config.dqn.lr)
            for key in self.params.keys(True, True)
        }
        self.optimizer = RunAdam(self.params, self.lr, grad_clip=config.dqn.grad_clip)

    @property
    def num_runs(self) -> int:
        return self.params.batch_size[0]

    def assign(self, slot: int, agent: PavlovianAgent) -> None:
        """Put a fresh run's networks into ``slot`` (moments and counters restart)."""
        with torch.no_grad():
            self.params[slot] = TensorDict.from_module(agent.network).detach()
            self.target[slot] = TensorDict.from_module(agent.target_network).detach()
        mask = torch.zeros(self.num_runs, dtype=torch.bool, device=self.params.device)
        mask[slot] = True
        self.optimizer.restart(mask)
        self.updates[slot] = 0

    def export(self, slot: int, agent: PavlovianAgent) -> None:
        """Copy ``slot``'s networks into ``agent`` (for evaluation and checkpoints)."""
        with torch.no_grad():
            TensorDict.from_module(agent.network).data.copy_(self.params[slot].detach())
            TensorDict.from_module(agent.target_network).data.copy_(self.target[slot])

    # ------------------------------------------------------------------ acting
    def _q_values(self, params, patch, vector):
        network = self.template.network
        with params.to_module(network):
            return network(patch, vector)[0]

    def _pavlovian_values(self, params, patch, vector):
        network = self.template.network
        with params.to_module(network):
            return network.pavlovian_value(network.encoder(patch, vector))

    @torch.no_grad()
    def q_values(self, observation: TensorDict) -> torch.Tensor:
        """Q [K, E, A, 5] of observations [K, E]."""
        return vmap(self._q_values)(self.params.detach(), observation["patch"], observation["vector"])

    @torch.no_grad()
    def pavlovian_values(self, observation: TensorDict, runs: torch.Tensor) -> torch.Tensor:
        """V_P [R, ...] of observations [R, ...] under the networks of ``runs`` (indices [R])."""
        params = self.params.detach()[runs]
        return vmap(self._pavlovian_values)(params, observation["patch"], observation["vector"])

    # ------------------------------------------------------------------ learning
    def _losses(self, params, target, batch, cue_values, alpha=None):
        agent = self.template
        with params.to_module(agent.network), target.to_module(agent.target_network):
            losses = agent.losses(batch, cue_values, alpha=alpha)
        return losses["instrumental"], losses["pavlovian"]

    def update(
        self,
        batch: TensorDict,
        cue_values: torch.Tensor,
        active: torch.Tensor,
        alpha: torch.Tensor | None = None,
    ) -> dict[str, torch.Tensor]:
        """One gradient step of the runs in bool mask ``active`` [K] on their batches [K, B]
        (cue values [K, 3]; advantage learning's alpha [K], None: ``dqn.advantage_learning``
        for all), then their target-network updates. Returns per-run losses [K]."""
        inputs = (self.params, self.target, batch, cue_values) + (() if alpha is None else (alpha,))
        instrumental, pavlovian = vmap(self._losses)(*inputs)
        total = instrumental + pavlovian
        bad = active & ~torch.isfinite(total)
        if bool(bad.any()):
            run = int(bad.nonzero()[0])
            raise FloatingPointError(
                f"non-finite loss in run slot {run} at update {int(self.updates[run])}: instrumental "
                f"{float(instrumental[run])}, pavlovian {float(pavlovian[run])}"
            )
        leaves = list(self.params.values(True, True))
        grads = torch.autograd.grad(torch.where(active, total, 0.0).sum(), leaves)
        grads = TensorDict(
            dict(zip(self.params.keys(True, True), grads, strict=True)), self.params.batch_size
        )
        self.optimizer.step(grads, active)
        self.updates += active.long()
        self._update_target(active)
        return {"instrumental": instrumental.detach(), "pavlovian": pavlovian.detach()}

    @torch.no_grad()
    def _update_target(self, active: torch.Tensor) -> None:
        dqn = self.template.config.dqn
        if dqn.target_update == "soft":
            weight = dqn.tau * active.float()
        else:
            weight = (active & (self.updates % dqn.target_period == 0)).float()
        for key, target in self.target.items(True, True):
            online = self.params.get(key).detach()
            target.lerp_(online, weight.view(-1, *([1] * (target.dim() - 1))))

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict:
        return {
            "params": self.params.detach().to_dict(),
            "target": self.target.to_dict(),
            "optimizer": self.optimizer.state_dict(),
            "updates": self.updates,
        }

    def load_state_dict(self, state: dict) -> None:
        with torch.no_grad():
            self.params.update_(TensorDict(state["params"], batch_size=self.params.batch_size))
        self.target.update_(TensorDict(state["target"], batch_size=self.target.batch_size))
        self.optimizer.load_state_dict(state["optimizer"])
        self.updates.copy_(state["updates"])
