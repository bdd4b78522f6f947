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
from pavrl.agents.arbitration import (
    arbitration_weight,
    chi_mf_after,
    hybrid_q,
    p_mb_after,
    reliability_mb,
    spe_counts_after,
)
from pavrl.agents.model_based import model_based_q, model_successors, predict
from pavrl.agents.pavlovian import NUM_CUES, bias_term, pavlovian_bias, successor_values
from pavrl.models.networks import ObservationEncoder
from pavrl.models.per_run import use_per_run_forward


def stack_networks(modules: list[torch.nn.Module], part: str = "all") -> TensorDict:
    """The tensors of ``modules`` (same architecture) stacked on a leading run dim: all of
    them, or only their ``"parameters"`` or ``"buffers"``."""
    return torch.stack([module_tensors(m, part).detach() for m in modules]).clone()


def module_tensors(module: torch.nn.Module, part: str = "all") -> TensorDict:
    """``module``'s parameters and buffers as a TensorDict (tensordict's ``from_module``), or
    only its ``"parameters"`` or ``"buffers"``."""
    tensors = TensorDict.from_module(module)
    if part == "all":
        return tensors
    names = [tuple(name.split(".")) for name, _ in module.named_parameters()]
    return tensors.select(*names) if part == "parameters" else tensors.exclude(*names)


@contextlib.contextmanager
def swapped_in(pairs: list[tuple[TensorDict, torch.nn.Module]]):
    """Each TensorDict's tensors swapped into its module for the block (tensordict's
    ``to_module``), restored after. Plain with-statements: contextlib.ExitStack would take the
    truth value of the TensorDict that to_module's context returns on exit, which it refuses."""
    if not pairs:
        yield
        return
    (tensors, module), rest = pairs[0], pairs[1:]
    with tensors.to_module(module):
        with swapped_in(rest):
            yield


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
        # Each leaf's step count per run: row i is leaf keys[i]'s (all in one tensor, so that a
        # step's bias corrections are one op).
        self.keys = list(lr)
        self._row = {key: i for i, key in enumerate(self.keys)}
        # Each leaf's (parameter, first moment, second moment): fixed tensors, written in place.
        self._leaves = {
            key: (params.get(key), self.exp_avg.get(key), self.exp_avg_sq.get(key)) for key in self.keys
        }
        self.steps = torch.zeros(len(self.keys), runs, dtype=torch.float64, device=params.device)

    def restart(self, runs: torch.Tensor) -> None:
        """Fresh moments and step counts for the runs in bool mask ``runs`` [K]."""
        self.steps[:, runs] = 0.0
        self.exp_avg[runs] = 0.0
        self.exp_avg_sq[runs] = 0.0

    @torch.no_grad()
    def step(
        self,
        grads: dict,
        active: torch.Tensor,
        masks: dict | None = None,
        lr_scale: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """One Adam step of the runs in bool mask ``active`` [K] on the parameters in ``grads``
        (leaf key -> gradient [K, ...]); the other runs and parameters do not move. ``masks``:
        leaf key -> the runs [K] that step that leaf (a subset of ``active``; default all of
        it). ``lr_scale``: each run's factor of every learning rate [K] (None: 1). Returns
        each run's gradient norm before clipping [K]."""
        masks = masks or {}
        runs = active.numel()
        keys = list(grads)
        shapes = [(runs, *([1] * (grads[key].dim() - 1))) for key in keys]
        norms = torch.stack([torch.linalg.vector_norm(grads[key].reshape(runs, -1), dim=1) for key in keys])
        norms = norms.norm(dim=0)
        gradients = [grads[key] for key in keys]
        if self.grad_clip > 0:
            # As torch.nn.utils.clip_grad_norm_, per run.
            scale = (self.grad_clip / (norms + 1e-6)).clamp(max=1.0)
            gradients = torch._foreach_mul(gradients, [scale.view(shape) for shape in shapes])
        # Every leaf's step count and bias corrections at once: rows [L] of the leaves stepped.
        stepping = torch.stack([masks.get(key, active) for key in keys])  # [L, K]
        rows = torch.tensor([self._row[key] for key in keys], device=stepping.device)
        steps = self.steps[rows] + stepping.double()
        self.steps[rows] = steps
        beta1, beta2 = self.betas
        counted = steps.clamp(min=1.0)
        correction2_sqrt = (1.0 - beta2**counted).sqrt().float()
        step_size = (
            torch.tensor([self.lr[key] for key in keys], dtype=torch.float64, device=steps.device)[:, None]
            / (1.0 - beta1**counted)
        ).float()
        if lr_scale is not None:
            step_size = step_size * lr_scale
        everyone = stepping.all(dim=1).tolist()
        # Leaves that every run steps: in place, one foreach op per stage (the masked path
        # below is the same update, its ops rounded in another order, with copies).
        whole = [i for i, on in enumerate(everyone) if on]
        if whole:
            params, exp_avg, exp_avg_sq = (
                list(part) for part in zip(*(self._leaves[keys[i]] for i in whole), strict=True)
            )
            grad = [gradients[i] for i in whole]
            torch._foreach_lerp_(exp_avg, grad, 1.0 - beta1)
            torch._foreach_mul_(exp_avg_sq, beta2)
            torch._foreach_addcmul_(exp_avg_sq, grad, grad, value=1.0 - beta2)
            denom = torch._foreach_sqrt(exp_avg_sq)
            torch._foreach_div_(denom, [correction2_sqrt[i].view(shapes[i]) for i in whole])
            torch._foreach_add_(denom, self.eps)
            update = torch._foreach_div(exp_avg, denom)
            torch._foreach_mul_(update, [step_size[i].view(shapes[i]) for i in whole])
            torch._foreach_sub_(params, update)
        for i, on in enumerate(everyone):
            if on or not bool(stepping[i].any()):
                continue
            key, grad, shape = keys[i], gradients[i], shapes[i]
            param, exp_avg, exp_avg_sq = self._leaves[key]
            new_avg = torch.lerp(exp_avg, grad, 1.0 - beta1)
            new_sq = exp_avg_sq * beta2 + (1.0 - beta2) * grad * grad
            denom = new_sq.sqrt() / correction2_sqrt[i].view(shape) + self.eps
            update = new_avg / denom * step_size[i].view(shape)
            on = stepping[i].view(shape)
            exp_avg.copy_(torch.where(on, new_avg, exp_avg))
            exp_avg_sq.copy_(torch.where(on, new_sq, exp_avg_sq))
            param.copy_(torch.where(on, param - update, param))
        return norms

    def state_dict(self) -> dict:
        return {
            "exp_avg": self.exp_avg.to_dict(),
            "exp_avg_sq": self.exp_avg_sq.to_dict(),
            "steps": TensorDict({key: self.steps[i].clone() for i, key in enumerate(self.keys)}).to_dict(),
        }

    def load_state_dict(self, state: dict) -> None:
        self.exp_avg.update_(TensorDict(state["exp_avg"], batch_size=self.exp_avg.batch_size))
        self.exp_avg_sq.update_(TensorDict(state["exp_avg_sq"], batch_size=self.exp_avg_sq.batch_size))
        steps = TensorDict(state["steps"])
        for i, key in enumerate(self.keys):
            self.steps[i] = steps.get(key)


def _one_run(value):
    """Run 0's slice of ``value`` (a tensor or TensorDict [1, ...], a dict of them, or None)."""
    if isinstance(value, dict):
        return {key: _one_run(item) for key, item in value.items()}
    return None if value is None else value[0]


def _with_run_axis(value):
    """``value`` (a tensor, TensorDict, or a dict or tuple of them) with a run dim of 1 in front."""
    if isinstance(value, dict):
        return {key: _with_run_axis(item) for key, item in value.items()}
    if isinstance(value, tuple):
        return tuple(_with_run_axis(item) for item in value)
    return value.unsqueeze(0)


def default_per_run_encoder(encoder: str, device: torch.device) -> bool:
    """Whether a stack evaluates encoder ``encoder`` (agent.network.encoder) one run at a
    time inside vmap by default: a convolutional one on the CPU (faster there than
    torch.vmap's batched convolution, BENCHMARKS.md)."""
    return device.type == "cpu" and encoder != "mlp"


class StackedAgents:
    """The networks (and transition models) of K runs of one agent architecture, with their
    target networks.

    ``template`` supplies the architecture and the update rule; its own weights are never
    used (each call swaps run k's in). The agents' options must agree except w_P, which
    is per run. ``per_run_encoder``: evaluate the encoder one run at a time inside vmap
    (faster on CPU) instead of torch.vmap's batched convolution. :attr:`params` holds
    ``network`` and, with a model, ``model`` and, with arbitration, ``arbitrator`` (kappa and
    b): one optimizer step moves them all, as the agent's one Adam does. :attr:`arbitration`
    holds each run's arbitration state (the arbitrator's buffers: chi_MF, the SPE counts,
    P_MB, whether the model-based system is in). ``trainable`` False: a stack that only
    acts (an evaluation's), without optimizer state.
    """

    def __init__(
        self,
        template: PavlovianAgent,
        agents: list[PavlovianAgent],
        per_run_encoder: bool = True,
        trainable: bool = True,
    ) -> None:
        self.template = template
        self.single_run = len(agents) == 1  # the fast path: see _hold_in_template
        config = template.config
        self.has_model = template.model is not None
        self.has_arbitrator = template.arbitrator is not None
        if self.single_run:
            self._hold_in_template(agents[0])
        else:
            if per_run_encoder:  # the encoders one run at a time under vmap (models/per_run.py)
                use_per_run_forward(template, ObservationEncoder)
            self.params = TensorDict(
                {
                    name: stack_networks([module(a) for a in agents], "parameters")
                    for name, module in self._trained_modules().items()
                },
                batch_size=[len(agents)],
            )
            if trainable:
                self.params.apply_(lambda p: p.requires_grad_())
            self.arbitration = (
                stack_networks([a.arbitrator for a in agents], "buffers") if self.has_arbitrator else None
            )
            self.target = stack_networks([a.target_network for a in agents])
        self.updates = torch.zeros(len(agents), dtype=torch.long, device=self.params.device)
        if not trainable:
            return
        self._target_pairs: tuple[list, list] | None = None  # (see _target_leaves)
        # Each run's learning-rate factor of the motivational gate (agent.motivation).
        self.learning_scale = torch.ones(len(agents), device=self.params.device)
        pavlovian_keys = {
            ("network", "pavlovian", *k)
            for k in TensorDict.from_module(template.network.pavlovian).keys(True, True)
        }

        def lr(key: tuple[str, ...]) -> float:
            if key[0] == "model":
                return config.model.lr
            if key[0] == "arbitrator":
                return config.arbitration.lr
            return config.pavlovian.lr if key in pavlovian_keys else config.dqn.lr

        self.lr = {key: lr(key) for key in self.params.keys(True, True)}
        self.optimizer = RunAdam(self.params, self.lr, grad_clip=config.dqn.grad_clip)

    def _hold_in_template(self, agent: PavlovianAgent) -> None:
        """The fast path of one run: the template's own tensors hold the run's state, and
        :attr:`params`, :attr:`target` and :attr:`arbitration` are views [1, ...] of them, so
        that every function runs on the template as it stands (no vmap, no swapping): the
        same kernels as an unstacked agent."""
        template = self.template
        with torch.no_grad():
            if agent is not template:
                module_tensors(agent).to_module(template, inplace=True)
            parts = {
                name: module_tensors(module(template), "parameters")
                for name, module in self._trained_modules().items()
            }
            self._leaves = dict(TensorDict(parts).items(True, True))  # what gradients are taken of
            # Views of the detached tensors (the same storage): a view of a parameter itself,
            # made in no_grad, could not be read after the optimizer's in-place steps.
            self.params = TensorDict(parts).detach().unsqueeze(0)
            self.target = TensorDict.from_module(template.target_network).detach().unsqueeze(0)
            self.arbitration = (
                module_tensors(template.arbitrator, "buffers").unsqueeze(0) if self.has_arbitrator else None
            )

    def _of_runs(self, tensors: TensorDict | None, runs: torch.Tensor | None = None) -> TensorDict | None:
        """``tensors`` [K] of the runs ``runs`` (indices [R]; None: all K) for
        :meth:`_over_runs`; None on the fast path, whose functions read the template."""
        if self.single_run or tensors is None:
            return None
        return tensors if runs is None else tensors[runs]

    def _over_runs(self, function, *args):
        """``function`` of one run's arguments, over the leading run dim of ``args``
        (tensors, TensorDicts, dicts of them, or None): vmapped, or with :attr:`single_run`
        called once on the one run's slices (the same functions without the run axis: at
        K = 1 vmap's batching costs more than the arithmetic, BENCHMARKS.md)."""
        if self.single_run:
            return _with_run_axis(function(*(_one_run(arg) for arg in args)))
        return vmap(function, in_dims=tuple(None if arg is None else 0 for arg in args))(*args)

    @property
    def num_runs(self) -> int:
        return self.params.batch_size[0]

    def _trained_modules(self) -> dict:
        """The parts of :attr:`params`, each with the getter of its module in an agent."""
        modules = {"network": lambda a: a.network}
        if self.has_model:
            modules["model"] = lambda a: a.model
        if self.has_arbitrator:
            modules["arbitrator"] = lambda a: a.arbitrator
        return modules

    def _pairs(self, agent: PavlovianAgent, params: TensorDict, target=None, arbitration=None) -> list:
        """(tensors, module) pairs that put one run's ``params`` (and ``target`` network and
        ``arbitration`` state) into ``agent``."""
        pairs = [(params[name], module(agent)) for name, module in self._trained_modules().items()]
        if target is not None:
            pairs.append((target, agent.target_network))
        if arbitration is not None:
            pairs.append((arbitration, agent.arbitrator))
        return pairs

    def assign(self, slot: int, agent: PavlovianAgent) -> None:
        """Put a fresh run's networks (and arbitration state) into ``slot`` (moments and
        counters restart)."""
        with torch.no_grad():
            for name, module in self._trained_modules().items():
                self.params[name][slot] = module_tensors(module(agent), "parameters").detach()
            self.target[slot] = TensorDict.from_module(agent.target_network).detach()
            if self.has_arbitrator:
                self.arbitration[slot] = module_tensors(agent.arbitrator, "buffers")
        mask = torch.zeros(self.num_runs, dtype=torch.bool, device=self.params.device)
        mask[slot] = True
        self.optimizer.restart(mask)
        self.updates[slot] = 0

    def export(self, slot: int, agent: PavlovianAgent) -> None:
        """Copy ``slot``'s networks (and arbitration state) into ``agent`` (for evaluation and
        checkpoints)."""
        arbitration = self.arbitration[slot] if self.has_arbitrator else None
        with torch.no_grad():
            for tensors, module in self._pairs(
                agent, self.params[slot].detach(), self.target[slot], arbitration
            ):
                tensors.to_module(module, inplace=True)

    @contextlib.contextmanager
    def _swapped_in(self, params: TensorDict, target: TensorDict | None = None, arbitration=None):
        """The template with one run's ``params`` (and ``target`` network and ``arbitration``
        state) swapped in."""
        if self.single_run:  # the template holds the one run's state
            yield self.template
            return
        with swapped_in(self._pairs(self.template, params, target, arbitration)):
            yield self.template

    # ------------------------------------------------------------------ acting
    def _q_and_latent(self, params, patch, vector):
        with self._swapped_in(params) as agent:
            latent = agent.network.encoder(patch, vector)
            return agent.network.q_values(latent), latent

    def _pavlovian_values(self, params, patch, vector):
        with self._swapped_in(params) as agent:
            return agent.network.pavlovian_channel_values(agent.network.encoder(patch, vector))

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
        return self._over_runs(
            self._q_and_latent,
            self._of_runs(self.params.detach(), runs),
            observation["patch"],
            observation["vector"],
        )

    @torch.no_grad()
    def pavlovian_values(self, observation: TensorDict, runs: torch.Tensor) -> torch.Tensor:
        """The Pavlovian channels' values [R, ..., C] of observations [R, ...] under the
        networks of ``runs`` (indices [R])."""
        params = self._of_runs(self.params.detach(), runs)
        return self._over_runs(self._pavlovian_values, params, observation["patch"], observation["vector"])

    @torch.no_grad()
    def predict(
        self, observation: TensorDict, action: torch.Tensor, latent: torch.Tensor, runs: torch.Tensor
    ) -> dict[str, torch.Tensor]:
        """The transition models' predictions (:func:`~pavrl.agents.model_based.predict`)
        [R, M, ...] for ``action`` [R, N, A] in observations [R, N] with their latents, under
        the models of ``runs`` (indices [R])."""
        return self._over_runs(
            self._predict, self._of_runs(self.params.detach(), runs), observation, action, latent
        )

    def _state_prediction_error(self, params, observation, action, next_vector, latent, reward, outcome):
        with self._swapped_in(params) as agent:
            return agent.state_prediction_error(observation, action, next_vector, latent, reward, outcome)

    @torch.no_grad()
    def state_prediction_error(
        self,
        observation: TensorDict,
        action: torch.Tensor,
        next_vector: torch.Tensor,
        latent: torch.Tensor,
        reward: torch.Tensor,
        outcome: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """SPE [K, E, A] of the real transitions of observations [K, E] (with their latents,
        instrumental rewards [K, E, A] and the moves made, ``outcome`` [K, E, A]) under each
        run's model (:meth:`PavlovianAgent.state_prediction_error`)."""
        return self._over_runs(
            self._state_prediction_error,
            self._of_runs(self.params.detach()),
            observation,
            action,
            next_vector,
            latent,
            reward,
            outcome,
        )

    # ------------------------------------------------------------------ arbitration
    def arbitration_weights(self) -> torch.Tensor:
        """w [K, A] of every run (:func:`~pavrl.agents.arbitration.arbitration_weight`)."""
        state, params = self.arbitration, self.params["arbitrator"].detach()
        return arbitration_weight(
            self.template.config.arbitration,
            params["kappa"],
            params["bias"],
            state["chi_mf"],
            reliability_mb(state["spe_counts"]),
            state["p_mb"],
            state["active"],
        )

    def _model_based_q(self, params, target, observation):
        arbitration = self.template.config.arbitration
        with self._swapped_in(params, target) as agent:
            return model_based_q(agent, observation, agent.config.dqn.gamma, arbitration.lookahead_steps)[0]

    @torch.no_grad()
    def model_based_q(self, observation: TensorDict, runs: torch.Tensor) -> torch.Tensor:
        """Q_MB [R, E, A, 5] of observations [R, E] under the models and target networks of
        ``runs`` (indices [R]; :func:`~pavrl.agents.model_based.model_based_q`)."""
        return self._over_runs(
            self._model_based_q,
            self._of_runs(self.params.detach(), runs),
            self._of_runs(self.target, runs),
            observation,
        )

    def _model_successors(self, params, observation):
        with self._swapped_in(params) as agent:
            return model_successors(agent, observation)

    @torch.no_grad()
    def model_successors(self, observation: TensorDict, runs: torch.Tensor) -> TensorDict:
        """The learned models' successor observations [R, E, 5, A] of observations [R, E]
        under the models of ``runs`` (:func:`~pavrl.agents.model_based.model_successors`)."""
        return self._over_runs(self._model_successors, self._of_runs(self.params.detach(), runs), observation)

    @torch.no_grad()
    def policy_preferences(
        self,
        observation: TensorDict,
        live: torch.Tensor,
        pavlovian_weight: torch.Tensor,
        cue_values: torch.Tensor,
        successors,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """What each run's policy ranks: Q (Q_hyb with arbitration) + w_P B_P [K, E, A, 5]
        of observations [K, E], with Q_MF [K, E, A, 5] and the encoder's latent
        [K, E, A, L] (which a training step reuses). The one acting path of the deep agent:
        training's softmax and every evaluation's argmax rank these.

        ``live`` [K] bool: the runs acted for (the others' Q_MB and B_P are not computed);
        ``pavlovian_weight`` [K], [K, A] per agent or [K, E, A] per env and agent: each
        run's w_P now (faded and gated where they are; 0: no bias);
        ``cue_values`` [K, 3]: each run's cue values; ``successors``: a function returning
        the engine's successor observations [K x E, 5, A] (called only when some run is
        biased): V_P is read at the learned model's successors instead once a run's
        arbitration trusts it (w > 0.5 on average)."""
        k, e = observation.batch_size
        pav = self.template.config.pavlovian
        q_mf, latent = self.q_and_latent(observation)
        q = q_mf
        w = self.arbitration_weights() if self.has_arbitrator else None
        if w is not None:  # Q_MB only for the runs whose w is above 0
            mixing = (live & (w > 0).any(dim=-1)).nonzero().squeeze(-1)
            if mixing.numel() == k:  # every run (one run's case): no selection
                q = hybrid_q(self.model_based_q(observation, mixing), q, w.unsqueeze(1))
            elif mixing.numel():
                q_mb = self.model_based_q(observation[mixing], mixing)
                q = q.index_copy(0, mixing, hybrid_q(q_mb, q[mixing], w[mixing].unsqueeze(1)))
        preference = q
        # V_P at the 5 x A successors of every env (most of acting's cost), only for the
        # runs whose w_P is not 0.
        # w_P as [K, 1 or E, 1 or A]: per run, per agent, or per env and agent.
        pavlovian_weight = (
            pavlovian_weight.reshape(k, 1, -1) if pavlovian_weight.dim() < 3 else pavlovian_weight
        )
        biased = (live & (pavlovian_weight != 0).flatten(1).any(dim=-1)).nonzero().squeeze(-1)
        if biased.numel():
            every = biased.numel() == k  # every run biased (one run's case): no selection
            engine_successors = successors()
            engine_successors = engine_successors.reshape(k, e, *engine_successors.batch_size[1:])
            successors = engine_successors if every else engine_successors[biased]
            if w is not None:
                trusting = w[biased].mean(dim=-1) > 0.5
                if bool(trusting.any()):
                    modelled = biased[trusting]
                    successors[trusting] = self.model_successors(observation[modelled], modelled)
            values = self.pavlovian_values(successors, biased)  # [R, E, 5, A, C]
            values = successor_values(
                pav, values, successors["vector"], cue_values[biased].view(-1, 1, 1, 1, NUM_CUES)
            )
            # The motivational gate: more reflexive (Pavlovian) as each agent's battery runs out.
            vector = observation["vector"] if every else observation["vector"][biased]
            weight = pavlovian_weight[biased].unsqueeze(-1) * self.template.gate.pavlovian_gain(vector)
            bias = bias_term(pavlovian_bias(values), q if every else q[biased], weight, pav.bias_limit)
            preference = preference + bias if every else preference.index_add(0, biased, bias)
        return preference, q_mf, latent

    @torch.no_grad()
    def observe_step(self, spe: torch.Tensor, env_steps: torch.Tensor, runs: torch.Tensor) -> None:
        """The arbitration's one call per real step (:meth:`Arbitrator.observe_step`) for the
        runs in bool mask ``runs`` [K]: SPE [K, E, A] counted, the model-based system in after
        each run's warm-up (``env_steps`` [K] real steps), Lee's dynamics advanced."""
        config, state = self.template.config.arbitration, self.arbitration
        counts = spe_counts_after(config, state["spe_counts"], spe)
        entering = runs & ~state["active"] & (env_steps >= config.warmup_steps)
        active = state["active"] | entering
        p_mb = torch.where(entering.unsqueeze(-1), torch.full_like(state["p_mb"], 0.5), state["p_mb"])
        p_mb = p_mb_after(config, p_mb, state["chi_mf"], reliability_mb(counts), active & runs)
        # In place: on the fast path these are the template's own buffers.
        state["spe_counts"].copy_(torch.where(runs.view(-1, 1, 1), counts, state["spe_counts"]))
        state["active"].copy_(active)
        state["p_mb"].copy_(p_mb)

    @torch.no_grad()
    def observe_episodes(self, surprise: torch.Tensor, runs: torch.Tensor) -> None:
        """chi_MF of the runs in bool mask ``runs`` [K] after the mean surprise [K, A] of
        their episodes that just ended (:meth:`Arbitrator.observe_episodes`)."""
        config, state = self.template.config.arbitration, self.arbitration
        moved = chi_mf_after(config, state["chi_mf"], surprise)
        state["chi_mf"].copy_(torch.where(runs.unsqueeze(-1), moved, state["chi_mf"]))

    # ------------------------------------------------------------------ learning
    def _losses(self, params, target, batch, cue_values, extra, arbitration):
        with self._swapped_in(params, target, arbitration) as agent:
            losses = agent.losses(
                batch,
                cue_values,
                imagined=extra.get("imagined"),
                alpha=extra.get("alpha"),
                imagined_weight=extra.get("imagined_weight"),
                arbitrate=self._arbitrate,
                updates=extra["updates"],
            )
            if agent.arbitrator is not None:  # chi_MF after this batch's RPE
                losses["chi_mf"] = agent.arbitrator.next_chi_mf(losses["rpe"])
        kept = (
            "instrumental",
            "pavlovian",
            "model",
            "model_accuracy",
            "arbitration",
            "chi_mf",
            "td_error",
            "rpe_surprise",
        )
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
        extra["updates"] = self.updates  # each run's own count (the arbitration's KL anneal)
        arbitration = self.arbitration
        # The learned arbitration's loss, where any run's model-based system is in (it counts
        # in those runs alone; the others' kappa and b get no step, as alone).
        self._arbitrate = arbitration is not None and bool(arbitration["active"].any())
        losses = self._over_runs(
            self._losses,
            self._of_runs(self.params),
            self._of_runs(self.target),
            batch,
            cue_values,
            extra,
            self._of_runs(arbitration),
        )
        total = losses["instrumental"] + losses["pavlovian"]
        total = total + losses.get("model", 0.0) + losses.get("arbitration", 0.0)
        masks = {}
        if "arbitration" in losses:
            masks = {key: active & arbitration["active"] for key in self.lr if key[0] == "arbitrator"}
        gate = self.template.gate
        if gate.enabled:
            # The motivational gate scales each run's learning rates with its batch's battery
            # level (planning backups keep the last update's scale, as the agent's Adam does).
            low = gate.config.min_learning_scale
            battery = gate.battery(batch["observation", "vector"]).flatten(1).mean(1)
            self.learning_scale = torch.where(active, low + (1.0 - low) * battery, self.learning_scale)
        self._gradient_step(total, active, losses, masks)
        if arbitration is not None:  # chi_MF follows each updating run's RPE
            moved = torch.where(active.unsqueeze(-1), losses["chi_mf"].detach(), arbitration["chi_mf"])
            arbitration["chi_mf"].copy_(moved)
        return {key: value.detach() for key, value in losses.items()}

    def planning_update(
        self, imagined: TensorDict, active: torch.Tensor, alpha: torch.Tensor | None = None
    ) -> torch.Tensor:
        """One Dyna-Q planning backup (:meth:`PavlovianAgent.planning_loss`) of the runs in
        bool mask ``active`` [K] on their imagined batches [K, B], then their target-network
        updates. Returns the per-run losses [K]."""
        extra = {} if alpha is None else {"alpha": alpha}
        losses = self._over_runs(
            self._planning_loss, self._of_runs(self.params), self._of_runs(self.target), imagined, extra
        )
        self._gradient_step(losses["planning"], active, losses)
        return losses["planning"].detach()

    def _gradient_step(
        self, total: torch.Tensor, active: torch.Tensor, losses: dict, masks: dict | None = None
    ) -> None:
        """Gradients of ``total`` [K] for the runs in ``active`` and their Adam step (``masks``:
        narrower run masks of some leaves)."""
        bad = active & ~torch.isfinite(total)
        if bool(bad.any()):
            run = int(bad.nonzero()[0])
            parts = ", ".join(
                f"{key} {float(value[run])}" for key, value in losses.items() if value.dim() == 1
            )
            raise FloatingPointError(
                f"non-finite loss in run slot {run} at update {int(self.updates[run])}: {parts}"
            )
        keys = list(self.params.keys(True, True))
        leaves = [self._leaves[key] if self.single_run else self.params.get(key) for key in keys]
        grads = torch.autograd.grad(torch.where(active, total, 0.0).sum(), leaves, allow_unused=True)
        grads = {key: g for key, g in zip(keys, grads, strict=True) if g is not None}
        if self.single_run:  # gradients of the template's own tensors, given their run dim
            grads = {key: g.unsqueeze(0) for key, g in grads.items()}
        self.optimizer.step(grads, active, masks, self.learning_scale if self.template.gate.enabled else None)
        self.updates += active.long()
        self._update_target(active)

    @torch.no_grad()
    def _update_target(self, active: torch.Tensor) -> None:
        dqn = self.template.config.dqn
        if dqn.target_update == "soft":
            if bool(active.all()):  # every run moves by tau: one scalar weight
                torch._foreach_lerp_(*self._target_leaves(), dqn.tau)
                return
            weight = dqn.tau * active.float()
        else:
            due = active & (self.updates % dqn.target_period == 0)
            if not bool(due.any()):
                return
            weight = due.float()
        targets, online = self._target_leaves()
        torch._foreach_lerp_(targets, online, [weight.view(-1, *([1] * (t.dim() - 1))) for t in targets])

    def _target_leaves(self) -> tuple[list[torch.Tensor], list[torch.Tensor]]:
        """The target network's leaves and the online network's (detached), in one order:
        fixed tensors (every write to them is in place), so listed once."""
        if self._target_pairs is None:
            keys = list(self.target.keys(True, True))
            self._target_pairs = (
                [self.target.get(key) for key in keys],
                [self.params["network"].get(key).detach() for key in keys],
            )
        return self._target_pairs

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict:
        return {
            "params": self.params.detach().to_dict(),
            "target": self.target.to_dict(),
            "optimizer": self.optimizer.state_dict(),
            "updates": self.updates,
            "learning_scale": self.learning_scale,
        } | ({"arbitration": self.arbitration.to_dict()} if self.has_arbitrator else {})

    def load_state_dict(self, state: dict) -> None:
        with torch.no_grad():
            self.params.update_(TensorDict(state["params"], batch_size=self.params.batch_size))
        self.target.update_(TensorDict(state["target"], batch_size=self.target.batch_size))
        self.optimizer.load_state_dict(state["optimizer"])
        self.updates.copy_(state["updates"])
        if "learning_scale" in state:  # (shards of pavrl before the gate was stacked: 1)
            self.learning_scale.copy_(state["learning_scale"])
        if self.has_arbitrator:
            self.arbitration.update_(TensorDict(state["arbitration"], batch_size=self.arbitration.batch_size))
