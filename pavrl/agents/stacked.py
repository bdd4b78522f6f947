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

import contextlib

import torch
from tensordict import TensorDict
from torch.func import vmap

from pavrl.agents.agent import PavlovianAgent
from pavrl.agents.model_based import predict
from pavrl.models.networks import ObservationEncoder
from pavrl.models.per_run import use_per_run_forward


def stack_networks(modules: list[torch.nn.Module]) -> TensorDict:
    """The parameters of ``modules`` (same architecture) stacked on a leading run dim."""
    return torch.stack([TensorDict.from_module(m).detach() for m in modules]).clone()


class RunAdam:
    """Adam (torch's defaults: no weight decay, no amsgrad) over stacked parameters, per run.

    As torch.optim.Adam, each parameter keeps its own step count, and a step moves only the
    parameters that have a gradient (a Dyna-Q planning backup leaves the Pavlovian head and
    the model alone).

    Args:
        params: TensorDict [K] of parameters (leaves requiring grad).
        lr: per-leaf learning rates (floats), keyed as ``params``' leaves.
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
        self.steps = TensorDict(
            {key: torch.zeros(runs, dtype=torch.float64, device=params.device) for key in lr},
            batch_size=[runs],
        )

    def restart(self, runs: torch.Tensor) -> None:
        """Fresh moments and step counts for the runs in bool mask ``runs`` [K]."""
        self.steps[runs] = 0.0
        self.exp_avg[runs] = 0.0
        self.exp_avg_sq[runs] = 0.0

    @torch.no_grad()
    def step(self, grads: dict, active: torch.Tensor) -> torch.Tensor:
        """One Adam step of the runs in bool mask ``active`` [K] on the parameters in ``grads``
        (leaf key -> gradient [K, ...]); the other runs and parameters do not move. Returns
        each run's gradient norm before clipping [K]."""
        runs = active.numel()
        norms = torch.stack([g.pow(2).flatten(1).sum(1) for g in grads.values()]).sum(0).sqrt()
        if self.grad_clip > 0:
            # As torch.nn.utils.clip_grad_norm_, per run.
            scale = (self.grad_clip / (norms + 1e-6)).clamp(max=1.0)
            grads = {key: g * scale.view(runs, *([1] * (g.dim() - 1))) for key, g in grads.items()}
        beta1, beta2 = self.betas
        for key, grad in grads.items():
            param = self.params.get(key)
            shape = (runs, *([1] * (param.dim() - 1)))
            on = active.view(shape)
            steps = self.steps.get(key)
            steps += active.double()
            counted = steps.clamp(min=1.0)
            correction1 = (1.0 - beta1**counted).float()
            correction2_sqrt = (1.0 - beta2**counted).sqrt().float()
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
            "steps": self.steps.to_dict(),
        }

    def load_state_dict(self, state: dict) -> None:
        self.exp_avg.update_(TensorDict(state["exp_avg"], batch_size=self.exp_avg.batch_size))
        self.exp_avg_sq.update_(TensorDict(state["exp_avg_sq"], batch_size=self.exp_avg_sq.batch_size))
        self.steps.update_(TensorDict(state["steps"], batch_size=self.steps.batch_size))


class StackedAgents:
    """The networks (and transition models) of K runs of one agent architecture, with their
    target networks.

    ``template`` supplies the architecture and the update rule; its own weights are never
    used (each call swaps run k's in). The agents' options must agree except w_P, which
    is per run. ``per_run_encoder``: evaluate the encoder one run at a time inside vmap
    (faster on CPU) instead of torch.vmap's batched convolution. :attr:`params` holds
    ``network`` and, with a model, ``model``: one optimizer step moves both, as the agent's
    one Adam does.
    """

    def __init__(
        self, template: PavlovianAgent, agents: list[PavlovianAgent], per_run_encoder: bool = True
    ) -> None:
        self.template = template
        if per_run_encoder:  # the encoders one run at a time under vmap (models/per_run.py)
            use_per_run_forward(template, ObservationEncoder)
        config = template.config
        self.has_model = template.model is not None
        self.params = TensorDict(
            {"network": stack_networks([a.network for a in agents])}
            | ({"model": stack_networks([a.model for a in agents])} if self.has_model else {}),
            batch_size=[len(agents)],
        )
        self.params.apply_(lambda p: p.requires_grad_())
        self.target = stack_networks([a.target_network for a in agents])
        self.updates = torch.zeros(len(agents), dtype=torch.long, device=self.params.device)
        pavlovian_keys = {
            ("network", "pavlovian", *k)
            for k in TensorDict.from_module(template.network.pavlovian).keys(True, True)
        }

        def lr(key: tuple[str, ...]) -> float:
            if key[0] == "model":
                return config.model.lr
            return config.pavlovian.lr if key in pavlovian_keys else config.dqn.lr

        self.lr = {key: lr(key) for key in self.params.keys(True, True)}
        self.optimizer = RunAdam(self.params, self.lr, grad_clip=config.dqn.grad_clip)

    @property
    def num_runs(self) -> int:
        return self.params.batch_size[0]

    def _modules(self, agent: PavlovianAgent) -> dict[str, torch.nn.Module]:
        return {"network": agent.network} | ({"model": agent.model} if self.has_model else {})

    def assign(self, slot: int, agent: PavlovianAgent) -> None:
        """Put a fresh run's networks into ``slot`` (moments and counters restart)."""
        with torch.no_grad():
            for name, module in self._modules(agent).items():
                self.params[name][slot] = TensorDict.from_module(module).detach()
            self.target[slot] = TensorDict.from_module(agent.target_network).detach()
        mask = torch.zeros(self.num_runs, dtype=torch.bool, device=self.params.device)
        mask[slot] = True
        self.optimizer.restart(mask)
        self.updates[slot] = 0

    def export(self, slot: int, agent: PavlovianAgent) -> None:
        """Copy ``slot``'s networks into ``agent`` (for evaluation and checkpoints)."""
        with torch.no_grad():
            for name, module in self._modules(agent).items():
                TensorDict.from_module(module).data.copy_(self.params[name][slot].detach())
            TensorDict.from_module(agent.target_network).data.copy_(self.target[slot])

    @contextlib.contextmanager
    def _swapped_in(self, params: TensorDict, target: TensorDict | None = None):
        """The template with one run's ``params`` (and ``target`` network) swapped in."""
        # Plain with-statements: ExitStack would take the truth value of the TensorDict that
        # tensordict's to_module context returns on exit, which it refuses.
        agent = self.template
        no_model = contextlib.nullcontext()
        with params["network"].to_module(agent.network):
            with params["model"].to_module(agent.model) if self.has_model else no_model:
                with target.to_module(agent.target_network) if target is not None else no_model:
                    yield agent

    # ------------------------------------------------------------------ acting
    def _q_and_latent(self, params, patch, vector):
        with self._swapped_in(params) as agent:
            latent = agent.network.encoder(patch, vector)
            return agent.network.q_values(latent), latent

    def _pavlovian_values(self, params, patch, vector):
        with self._swapped_in(params) as agent:
            return agent.network.pavlovian_value(agent.network.encoder(patch, vector))

    def _predict(self, params, observation, action, latent):
        with self._swapped_in(params) as agent:
            return predict(agent, observation, action, latent)

    @torch.no_grad()
    def q_values(self, observation: TensorDict, runs: torch.Tensor | None = None) -> torch.Tensor:
        """Q [K, E, A, 5] of observations [K, E] (or [R, N] under the networks of ``runs``,
        indices [R])."""
        return self.q_and_latent(observation, runs)[0]

    @torch.no_grad()
    def q_and_latent(
        self, observation: TensorDict, runs: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Q [R, N, A, 5] and the encoder's latent [R, N, A, L] of observations [R, N] under
        the networks of ``runs`` (indices [R]; None: all K)."""
        params = self.params.detach() if runs is None else self.params.detach()[runs]
        return vmap(self._q_and_latent)(params, observation["patch"], observation["vector"])

    @torch.no_grad()
    def pavlovian_values(self, observation: TensorDict, runs: torch.Tensor) -> torch.Tensor:
        """V_P [R, ...] of observations [R, ...] under the networks of ``runs`` (indices [R])."""
        params = self.params.detach()[runs]
        return vmap(self._pavlovian_values)(params, observation["patch"], observation["vector"])

    @torch.no_grad()
    def predict(
        self, observation: TensorDict, action: torch.Tensor, latent: torch.Tensor, runs: torch.Tensor
    ) -> dict[str, torch.Tensor]:
        """The transition models' predictions (:func:`~pavrl.agents.model_based.predict`)
        [R, M, ...] for ``action`` [R, N, A] in observations [R, N] with their latents, under
        the models of ``runs`` (indices [R])."""
        params = self.params.detach()[runs]
        return vmap(self._predict)(params, observation, action, latent)

    def _state_prediction_error(self, params, observation, action, next_vector, latent):
        with self._swapped_in(params) as agent:
            return agent.state_prediction_error(observation, action, next_vector, latent)

    @torch.no_grad()
    def state_prediction_error(
        self, observation: TensorDict, action: torch.Tensor, next_vector: torch.Tensor, latent: torch.Tensor
    ) -> torch.Tensor:
        """SPE [K, E, A] of the real transitions of observations [K, E] (with their latents)
        under each run's model (:meth:`PavlovianAgent.state_prediction_error`)."""
        return vmap(self._state_prediction_error)(
            self.params.detach(), observation, action, next_vector, latent
        )

    # ------------------------------------------------------------------ learning
    def _losses(self, params, target, batch, cue_values, extra):
        with self._swapped_in(params, target) as agent:
            losses = agent.losses(
                batch,
                cue_values,
                imagined=extra.get("imagined"),
                alpha=extra.get("alpha"),
                imagined_weight=extra.get("imagined_weight"),
            )
        kept = ("instrumental", "pavlovian", "model", "model_accuracy")
        return {key: losses[key] for key in kept if key in losses}

    def _planning_loss(self, params, target, imagined, extra):
        with self._swapped_in(params, target) as agent:
            return {"planning": agent.planning_loss(imagined, alpha=extra.get("alpha"))}

    def update(
        self,
        batch: TensorDict,
        cue_values: torch.Tensor,
        active: torch.Tensor,
        alpha: torch.Tensor | None = None,
        imagined: TensorDict | None = None,
        imagined_weight: torch.Tensor | None = None,
    ) -> dict[str, torch.Tensor]:
        """One gradient step of the runs in bool mask ``active`` [K] on their batches [K, B]
        (cue values [K, 3]; advantage learning's alpha [K], None: ``dqn.advantage_learning``
        for all; imagined batches [K, B'] that count in the runs whose ``imagined_weight``
        [K] is 1), then their target-network updates. Returns per-run losses [K]."""
        extra = {"alpha": alpha, "imagined": imagined, "imagined_weight": imagined_weight}
        extra = {key: value for key, value in extra.items() if value is not None}
        losses = vmap(self._losses)(self.params, self.target, batch, cue_values, extra)
        total = losses["instrumental"] + losses["pavlovian"] + losses.get("model", 0.0)
        self._gradient_step(total, active, losses)
        return {key: value.detach() for key, value in losses.items()}

    def planning_update(
        self, imagined: TensorDict, active: torch.Tensor, alpha: torch.Tensor | None = None
    ) -> torch.Tensor:
        """One Dyna-Q planning backup (:meth:`PavlovianAgent.planning_loss`) of the runs in
        bool mask ``active`` [K] on their imagined batches [K, B], then their target-network
        updates. Returns the per-run losses [K]."""
        extra = {} if alpha is None else {"alpha": alpha}
        losses = vmap(self._planning_loss)(self.params, self.target, imagined, extra)
        self._gradient_step(losses["planning"], active, losses)
        return losses["planning"].detach()

    def _gradient_step(self, total: torch.Tensor, active: torch.Tensor, losses: dict) -> None:
        bad = active & ~torch.isfinite(total)
        if bool(bad.any()):
            run = int(bad.nonzero()[0])
            parts = ", ".join(f"{key} {float(value[run])}" for key, value in losses.items())
            raise FloatingPointError(
                f"non-finite loss in run slot {run} at update {int(self.updates[run])}: {parts}"
            )
        keys = list(self.params.keys(True, True))
        leaves = [self.params.get(key) for key in keys]
        grads = torch.autograd.grad(torch.where(active, total, 0.0).sum(), leaves, allow_unused=True)
        grads = {key: g for key, g in zip(keys, grads, strict=True) if g is not None}
        self.optimizer.step(grads, active)
        self.updates += active.long()
        self._update_target(active)

    @torch.no_grad()
    def _update_target(self, active: torch.Tensor) -> None:
        dqn = self.template.config.dqn
        if dqn.target_update == "soft":
            weight = dqn.tau * active.float()
        else:
            weight = (active & (self.updates % dqn.target_period == 0)).float()
        for key, target in self.target.items(True, True):
            online = self.params["network"].get(key).detach()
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
