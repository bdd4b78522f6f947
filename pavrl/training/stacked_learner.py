"""The deep learner: K runs on a run axis, a single run being K = 1.

:class:`StackedLearner` is what :func:`~pavrl.training.loop.train_loop` drives for the deep
agent, behind the learners' act / observe / learn_cues / update / state interface
(:mod:`pavrl.training.learners`): K runs of a lockstep shard, or ``train.py``'s one run.
The K networks (and transition ensembles and arbitrators) are one stacked TensorDict
evaluated with ``vmap`` (:class:`pavrl.agents.stacked.StackedAgents`; with K = 1 the same
functions without the run axis); replay (uniform or prioritized), cue learning, Dyna's
rollouts (through the learned model or the exact simulator), the updates and the target
updates are batched over the run axis. What keeps the runs independent:

* every random draw (action sampling, replay indices and Dyna's draws per run) comes from
  counter-based streams keyed by the run's seed (:mod:`pavrl.streams`), so a run draws the
  same numbers alone and in any slot of any shard;
* each run has its own replay ring (and imagined ring), cue association, Adam moments and
  step counts, gradient-norm clip, target network, temperature, update schedule, model
  accuracy gate and arbitration state;
* a slot is (re)started by :meth:`StackedLearner.start_run` with its run's own networks,
  which start fresh there (window and buffers empty).

Every tensor argument and result is batched: ``tau``, ``env_steps``, ``episodes`` are [K]
(one per slot; one run's book may pass numbers), observations [K x E] (slot-major).
"""

from __future__ import annotations

import torch
from tensordict import TensorDict

from pavrl.agents.agent import PavlovianAgent
from pavrl.agents.arbitration import EpisodeSurprise, pearce_hall_after, reliability_mb
from pavrl.agents.model_based import imagined_step
from pavrl.agents.model_free import advantage_alpha
from pavrl.agents.nstep import NStepWindow, stored_reward
from pavrl.agents.pavlovian import (
    CueAssociation,
    fade_factor,
    gated_weight,
)
from pavrl.agents.stacked import StackedAgents, default_per_run_encoder
from pavrl.envs.engine import CUE_COLUMNS, BatchedLocalization
from pavrl.streams import (
    ACTIONS,
    NOISE,
    PLANNING,
    REPLAY,
    CounterStreams,
    RunRowDraws,
    sample_categorical,
    stream_key,
)
from pavrl.training.config import Config
from pavrl.training.learners import Learner
from pavrl.training.memory import check_deep_run_memory


def per_run_encoder(config: Config, device: torch.device) -> bool:
    """Whether lockstep evaluates the encoders one run at a time (``train.lockstep_encoder``;
    "auto": a convolutional encoder on the CPU)."""
    train = config.train
    if train.lockstep_encoder == "auto":
        return default_per_run_encoder(config.agent.network.encoder, device)
    return train.lockstep_encoder == "per_run"


def episode_surprise(
    config: Config, engine: BatchedLocalization, device: torch.device, runs: int = 1
) -> EpisodeSurprise | None:
    """The model-free reliability's episode outcomes (``agent.arbitration.rpe_source``
    "episode", arbitration on), over the engine's envs of ``runs`` runs; else None."""
    arbitration = config.agent.arbitration
    if arbitration.mode == "none" or arbitration.rpe_source != "episode":
        return None
    gamma = config.agent.dqn.gamma
    return EpisodeSurprise(engine.num_envs, engine.num_agents, gamma, arbitration.rpe_max, device, runs)


def run_noise_keys(seed: int, envs: int) -> torch.Tensor:
    """The position-noise stream keys [E] of the ``envs`` envs of the run of ``seed`` (the
    engine's :class:`~pavrl.streams.CounterStreams`): a run's envs draw the same alone and in
    any slot of any shard."""
    return torch.tensor([stream_key(seed, NOISE, env) for env in range(envs)])


class RunReplay:
    """One uniform replay ring per run: TensorDict [K, capacity], each run's own length.

    torchrl's samplers draw from torch's one global stream over the whole storage; here
    run k samples only its own transitions, with indices from its own stream. Writes and
    draws go leaf by leaf through flat indices into each leaf's [K x capacity] view
    (``index_copy_`` / ``index_select``): TensorDict's advanced indexing with a tuple of
    index tensors cost about a quarter of a shard's step (cProfile, K = 32). A leaf of 1- or
    2-byte elements (the uint8 patches) is moved as rows of 4-byte words, the same bytes:
    torch's ``index_copy_`` is far slower on uint8 rows than on the same bytes as int32
    (BENCHMARKS.md).
    """

    def __init__(self, runs: int, capacity: int, device: torch.device) -> None:
        self.capacity = capacity
        self.device = device
        self.storage: TensorDict | None = None
        self._flat: dict = {}  # leaf key: the leaf's [K x capacity, ...] rows (:func:`_rows`), a view
        self._leaf_shapes: dict = {}  # leaf key: (dtype, shape of one transition's leaf)
        self.length = torch.zeros(runs, dtype=torch.long, device=device)
        self.cursor = torch.zeros(runs, dtype=torch.long, device=device)

    def _allocate(self, example: TensorDict) -> None:
        first = torch.zeros_like(example[:1, :1])
        self._set_storage(first.expand(self.length.numel(), self.capacity).clone())

    def _set_storage(self, storage: TensorDict) -> None:
        self.storage = storage
        self._flat, self._leaf_shapes = {}, {}
        for key, leaf in storage.items(include_nested=True, leaves_only=True):
            self._flat[key] = _rows(leaf.flatten(0, 1))
            self._leaf_shapes[key] = (leaf.dtype, leaf.shape[2:])

    def extend(
        self, transitions: TensorDict, valid: torch.Tensor, runs: torch.Tensor | None = None
    ) -> torch.Tensor | None:
        """Write the ``transitions`` [R, N] of ``runs`` (indices [R]; None: all K) that bool mask
        ``valid`` marks, in order: all of a run's where ``valid`` [R] is true, or each one
        marked in ``valid`` [R, N] (at most ``capacity`` a run at once). Returns the flat
        positions written (run * capacity + slot; None when none was)."""
        count = transitions.batch_size[1]
        if self.storage is None:
            self._allocate(transitions)
        if runs is None:
            runs = torch.arange(self.length.numel(), device=self.device)
        valid = valid.view(len(runs), -1).expand(len(runs), count)
        rows, columns = valid.nonzero(as_tuple=True)
        flat = None
        if rows.numel():
            order = valid.long().cumsum(1) - 1  # each kept transition's place in its run's batch
            positions = (self.cursor[runs[rows]] + order[rows, columns]) % self.capacity
            flat = runs[rows] * self.capacity + positions
            every = rows.numel() == valid.numel()  # (rows, columns) then is every transition in order
            for key, leaf in self._flat.items():
                value = transitions.get(key)
                value = value.flatten(0, 1) if every else value[rows, columns]
                leaf.index_copy_(0, flat, _rows(value))
        step = valid.long().sum(1)
        self.cursor[runs] = (self.cursor[runs] + step) % self.capacity
        self.length[runs] = (self.length[runs] + step).clamp(max=self.capacity)
        return flat

    def sample(self, uniform: torch.Tensor, runs: torch.Tensor | None = None) -> TensorDict:
        """Batches [R, B] at indices floor(uniform [R, B] * length) of the rings of ``runs``
        (indices [R]; None: all K)."""
        if runs is None:
            runs = torch.arange(self.length.numel(), device=self.device)
        index = (uniform * self.length[runs, None]).long().clamp_(max=self.capacity - 1)
        return self._gather(runs, index)

    def _gather(self, runs: torch.Tensor, index: torch.Tensor) -> TensorDict:
        """The transitions at ring positions ``index`` [R, B] of the rings of ``runs`` [R]."""
        flat = (runs[:, None] * self.capacity + index).view(-1)
        batch = TensorDict({}, batch_size=index.shape, device=self.storage.device)
        for key, leaf in self._flat.items():
            dtype, shape = self._leaf_shapes[key]
            batch.set(key, leaf.index_select(0, flat).view(dtype).view(*index.shape, *shape))
        return batch

    def __len__(self) -> int:
        """Transitions held, all runs together."""
        return int(self.length.sum())

    def clear(self, slot: int) -> None:
        self.length[slot] = 0
        self.cursor[slot] = 0

    def state_dict(self) -> dict:
        return {
            "storage": None if self.storage is None else self.storage.to_dict(),
            "length": self.length,
            "cursor": self.cursor,
        }

    def load_state_dict(self, state: dict) -> None:
        if state["storage"] is not None:
            storage = state["storage"]
            self._set_storage(TensorDict(storage, batch_size=self.length.shape + (self.capacity,)))
        self.length.copy_(state["length"])
        self.cursor.copy_(state["cursor"])


class PrioritizedRunReplay(RunReplay):
    """Proportional prioritized replay (Schaul et al. 2016, section 3.3), one ring per run:
    run k draws transition i with probability P(i) = p_i / sum_j p_j over its own ring, from
    its own stream; a new transition gets the largest priority the run has seen (1 at
    first), a replayed one p_i = (|delta_i| + eps)^alpha after its update (delta: its TD
    error, the largest over agents), and its loss weighs w_i = (P(i) / min_j P(j))^-beta,
    so that the largest weight is 1. alpha 0.6 and beta 0.4, as torchrl's
    TensorDictPrioritizedReplayBuffer that this replaces: its sum tree draws from one
    stream over one storage, not per run. Drawing scans the run's ring (a cumulative sum),
    O(capacity) per batch, against the tree's O(B log capacity): far below an update's cost
    at the capacities pavrl trains with."""

    def __init__(
        self,
        runs: int,
        capacity: int,
        device: torch.device,
        alpha: float = 0.6,
        beta: float = 0.4,
        eps: float = 1e-8,
    ) -> None:
        super().__init__(runs, capacity, device)
        self.alpha, self.beta, self.eps = alpha, beta, eps
        self.priority = torch.zeros(runs, capacity, dtype=torch.float64, device=device)  # p_i; 0: empty
        self.max_priority = torch.ones(runs, dtype=torch.float64, device=device)  # before ^alpha
        self._drawn: tuple[torch.Tensor, torch.Tensor] | None = None

    def extend(
        self, transitions: TensorDict, valid: torch.Tensor, runs: torch.Tensor | None = None
    ) -> torch.Tensor | None:
        flat = super().extend(transitions, valid, runs)
        if flat is not None:
            self.priority.view(-1)[flat] = self.max_priority[flat // self.capacity] ** self.alpha
        return flat

    def sample(self, uniform: torch.Tensor, runs: torch.Tensor | None = None) -> TensorDict:
        """Batches [R, B] drawn by priority with ``uniform`` [R, B], with their importance
        weights as ``_weight`` [R, B] (1 for a run with an empty ring)."""
        if runs is None:
            runs = torch.arange(self.length.numel(), device=self.device)
        priority = self.priority[runs]
        cumulative = priority.cumsum(1)
        index = torch.searchsorted(cumulative, uniform * cumulative[:, -1:], right=True)
        index = torch.minimum(index, (self.length[runs, None] - 1).clamp(min=0))
        batch = self._gather(runs, index)
        chosen = priority.gather(1, index)
        smallest = torch.where(priority > 0, priority, torch.inf).amin(1, keepdim=True)
        weight = torch.where(chosen > 0, (chosen / smallest).pow(-self.beta), 1.0)
        batch.set("_weight", weight.float())
        self._drawn = (runs, index)
        return batch

    def update_priorities(self, td_error: torch.Tensor, active: torch.Tensor) -> None:
        """The priorities of the last batch drawn, from its TD errors [R, B], in the runs of
        bool mask ``active`` [K] (the others keep theirs)."""
        runs, index = self._drawn
        error = td_error.detach().double().abs() + self.eps
        updating = active[runs]
        flat = (runs[:, None] * self.capacity + index).view(-1)
        current = self.priority.view(-1)[flat].view(index.shape)
        self.priority.view(-1)[flat] = torch.where(updating[:, None], error**self.alpha, current).view(-1)
        largest = torch.maximum(self.max_priority[runs], error.amax(1))
        self.max_priority[runs] = torch.where(updating, largest, self.max_priority[runs])

    def clear(self, slot: int) -> None:
        super().clear(slot)
        self.priority[slot] = 0.0
        self.max_priority[slot] = 1.0

    def state_dict(self) -> dict:
        return super().state_dict() | {"priority": self.priority, "max_priority": self.max_priority}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self.priority.copy_(state["priority"])
        self.max_priority.copy_(state["max_priority"])


def _rows(values: torch.Tensor) -> torch.Tensor:
    """``values`` [N, ...] as the rows :class:`RunReplay` moves: [N, ...] itself, or for 1- and
    2-byte elements whose row is a whole number of 4-byte words, those words [N, W] (int32,
    the same bytes; ``values`` contiguous)."""
    row_bytes = values[0].numel() * values.element_size()
    if values.element_size() >= 4 or values.dim() < 2 or row_bytes % 4:
        return values
    return values.view(values.shape[0], -1).view(torch.int32)


#: The per-slot counters of :class:`StackedLearner` a checkpoint holds.
_COUNTERS = (
    "live",
    "pavlovian_weight",
    "pavlovian_reliability",
    "episode_budget",
    "update_credit",
    "model_accuracy",
    "planning_credit",
    "imagined_generated",
    "imagined_dropped",
)


class StackedLearner(Learner):
    """K deep runs of one architecture and update rule in K slots (the module docstring).

    Args:
        config: the options every run of the shard shares (its architecture, update rule,
            budgets of replay and planning).
        engine: the shard's engine, K x E envs (slot k's envs are rows k*E to (k+1)*E - 1).
        cues: the shard's cue association, one per slot (``num_runs=K``).
        device: where the state lives.
        slots: K.
    """

    def __init__(
        self,
        config: Config,
        engine: BatchedLocalization,
        cues: CueAssociation,
        device: torch.device,
        slots: int,
    ) -> None:
        self.num_slots = slots
        self.envs_per_run = config.env.num_envs
        super().__init__(config, engine, cues, None, device)

    def check_memory(self) -> None:
        check_deep_run_memory(self.config, self.engine, runs=self.num_slots)

    def build(self) -> None:
        config, device, k = self.config, self.device, self.num_slots
        dqn, pav, dyna = config.agent.dqn, config.agent.pavlovian, config.agent.dyna
        streams = lambda: CounterStreams(torch.zeros(k, dtype=torch.long, device=device))  # noqa: E731
        self.action_streams, self.replay_streams, self.planning_streams = streams(), streams(), streams()
        self.window = NStepWindow(dqn.n_step, dqn.gamma, pav.gamma)
        replay = PrioritizedRunReplay if config.train.prioritized else RunReplay
        self.replay = replay(k, config.train.buffer_size, device)
        self.has_model = config.agent.model.enabled
        # Dyna through the exact simulator (agent.dyna.model "oracle"): the engine.
        self.oracle = dyna.enabled and dyna.model == "oracle"
        self.episode_surprise = episode_surprise(config, self.engine, device, k)
        self.imagined = RunReplay(k, dyna.buffer_size, device) if dyna.enabled else None
        self.imagined_batch = round(
            config.train.batch_size * dyna.imagined_fraction / (1.0 - dyna.imagined_fraction)
        )
        # The template carries the architecture and the update rule; slots get their runs'
        # own initial networks when the runs start.
        self.agent = self.fresh_agent(config)
        self.stacked = StackedAgents(
            self.agent, [self.agent] * k, per_run_encoder=per_run_encoder(config, device)
        )
        zeros = lambda dtype=torch.float32: torch.zeros(k, dtype=dtype, device=device)  # noqa: E731
        self.live = zeros(torch.bool)  # slots with a run
        self.pavlovian_weight = zeros()  # each run's agent.pavlovian.weight
        # Each run's agents' model-free reliability that gates w_P (agent.pavlovian.gate).
        self.pavlovian_reliability = torch.zeros(k, self.engine.num_agents, device=device)
        self.episode_budget = zeros(torch.long)  # each run's train.schedule_episodes
        self.update_credit = zeros(torch.float64)
        # Dyna's, per run: the model's running move-outcome accuracy (the planning gate), the
        # planning-backup credit and the imagined transitions kept and dropped.
        self.model_accuracy = zeros(torch.float64)
        self.planning_credit = zeros(torch.float64)
        self.imagined_generated = zeros(torch.long)
        self.imagined_dropped = zeros(torch.long)
        self.losses = {
            key: zeros() for key in ("instrumental", "pavlovian", "model", "model_accuracy", "count")
        }
        # What acting computed that the same step's SPE and cue baseline reuse.
        self._acting: dict[str, torch.Tensor | None] = {}

    def fresh_agent(self, config: Config) -> PavlovianAgent:
        """A run's initial networks (seeded by its train.seed), without optimizer."""
        torch.manual_seed(config.train.seed)
        return PavlovianAgent.for_engine(self.engine, config.agent).to(self.device)

    # ------------------------------------------------------------------ slots
    def export_run(self, slot: int, agent: PavlovianAgent) -> dict:
        """Copy ``slot``'s networks and cue values into ``agent`` (what evaluates and serves
        the run) and return the run checkpoint's ``agent`` part: network, target_network,
        updates, and the model and arbitrator where the agent has them."""
        self.stacked.export(slot, agent)
        agent.cue_values = self.cues.values()[slot].clone()
        agent.updates = int(self.stacked.updates[slot])
        agent.pavlovian_reliability = self.pavlovian_reliability[slot].clone()
        state = {
            "network": agent.network.state_dict(),
            "target_network": agent.target_network.state_dict(),
            "updates": int(self.stacked.updates[slot]),
            "pavlovian_reliability": agent.pavlovian_reliability,
        }
        if agent.model is not None:
            state["model"] = agent.model.state_dict()
        if agent.arbitrator is not None:
            state["arbitrator"] = agent.arbitrator.state_dict()
        return state

    def start_run(self, slot: int, config: Config, agent: PavlovianAgent) -> None:
        """Start the run of ``config`` in ``slot`` with its initial networks ``agent``: its
        streams keyed by its seed, its cues, rings and counters fresh."""
        self.stacked.assign(slot, agent)
        seed = config.train.seed
        index = torch.tensor([slot])
        self.action_streams.assign(index, torch.tensor([stream_key(seed, ACTIONS)]))
        self.replay_streams.assign(index, torch.tensor([stream_key(seed, REPLAY)]))
        self.planning_streams.assign(index, torch.tensor([stream_key(seed, PLANNING)]))
        mask = torch.zeros(self.num_slots, dtype=torch.bool, device=self.device)
        mask[slot] = True
        self.cues.restart(mask)
        if self.episode_surprise is not None:
            self.episode_surprise.restart(mask)
        self.replay.clear(slot)
        if self.imagined is not None:
            self.imagined.clear(slot)
        for name in _COUNTERS:
            getattr(self, name)[slot] = 0
        self.pavlovian_weight[slot] = config.agent.pavlovian.weight
        self.episode_budget[slot] = config.train.schedule_episodes
        self.live[slot] = True
        for value in self.losses.values():
            value[slot] = 0.0

    def stop_run(self, slot: int) -> None:
        """Leave ``slot`` idle (its envs step on, unlearned from)."""
        self.live[slot] = False

    def _per_slot(self, value: float | int | bool | torch.Tensor) -> torch.Tensor:
        """A counter or schedule value per slot [K]: a tensor as it is, or one run's number
        (a run book of one run keeps numbers)."""
        if isinstance(value, torch.Tensor):
            return value
        return torch.full((self.num_slots,), value, device=self.device)

    # ------------------------------------------------------------------ acting
    def act(
        self, observation: TensorDict, tau: torch.Tensor, episodes: torch.Tensor
    ) -> tuple[torch.Tensor, None]:
        """Each run's softmax over Q (Q_hyb with arbitration) plus w_P B_P at its temperature
        ``tau`` [K] (w_P faded by its ``episodes`` [K]); actions [K x E, A]."""
        pav = self.config.agent.pavlovian
        k, e = self.num_slots, self.envs_per_run
        tau, episodes = self._per_slot(tau), self._per_slot(episodes)
        weight = gated_weight(
            pav,
            self.pavlovian_weight * fade_factor(pav, episodes, self.episode_budget),
            self.pavlovian_reliability,
        )
        preference, q_mf, latent = self.stacked.policy_preferences(
            observation.reshape(k, e),
            self.live,
            weight,
            self.cues.values(),
            self.engine.successor_observations,
        )
        probs = torch.softmax(preference / tau.view(k, 1, 1, 1), dim=-1)
        uniform = self.action_streams.uniform((e, self.engine.num_agents))
        self._acting = {"q_mf": q_mf, "latent": latent}
        # The oracle planner branches from the true states acted on, which replay keeps.
        return sample_categorical(probs, uniform).view(
            k * e, -1
        ), self.engine.state() if self.oracle else None

    # ------------------------------------------------------------------ a real step
    def observe(
        self,
        observation: TensorDict,
        actions: torch.Tensor,
        nxt: TensorDict,
        acting_state: TensorDict | None,
        bonus: torch.Tensor | None,
        tau: torch.Tensor,
        env_steps: torch.Tensor,
        episodes: torch.Tensor,
    ) -> dict[str, torch.Tensor]:
        """Store the n-step transitions of the runs whose window holds only their own steps
        (the count bonus in their reward), let the runs due it imagine (Dyna), and drive each
        run's arbitration by its model's SPE on the acting latent. Returns {"spe": [K x E]}
        with a model, else {}."""
        k, e = self.num_slots, self.envs_per_run
        tau, env_steps = self._per_slot(tau), self._per_slot(env_steps)
        transitions = self.window.push_outcome(
            observation, actions, nxt, state=acting_state, reward_bonus=bonus
        )
        if transitions is not None:
            stored = self.live & (env_steps >= self.config.agent.dqn.n_step)
            self.replay.extend(transitions.reshape(k, e), stored)
        if self.imagined is not None:
            self._plan(tau, env_steps)
        if not self.has_model:
            return {}
        next_vector = nxt["observation", "vector"]
        reward = stored_reward(nxt, bonus)
        executed = nxt.get(("info", "executed_move"), None)  # the moves made (a slip's)
        spe = self.stacked.state_prediction_error(
            observation.reshape(k, e),
            actions.view(k, e, -1),
            next_vector.reshape(k, e, *next_vector.shape[1:]),
            self._acting["latent"],
            reward.view(k, e, -1),
            None if executed is None else executed.view(k, e, -1),
        )
        if self.stacked.has_arbitrator:  # reliabilities follow the prediction errors
            self.stacked.observe_step(spe, env_steps, self.live)
        if self.episode_surprise is not None:
            values = self._acting["q_mf"].amax(-1).flatten(0, 1)  # V_MF of the states acted on
            surprise, ended = self.episode_surprise.observe(values, reward, nxt["done"])
            self.stacked.observe_episodes(surprise, ended & self.live)
        return {"spe": spe.mean(dim=-1).view(k * e)}

    def learn_cues(self, observation: TensorDict, nxt: TensorDict, learning: torch.Tensor) -> None:
        """Cue association of the runs of bool mask ``learning`` [K] (the rest frozen), against
        the V(s) = max_a Q_MF acting computed."""
        self.cues.freeze(~(self.live & self._per_slot(learning)))
        values = self._acting["q_mf"].amax(-1).flatten(0, 1) if self.cues.state_baseline else None
        self.cues.observe(
            nxt["observation", "vector"][..., CUE_COLUMNS], nxt["reward", "instrumental"], nxt["done"], values
        )

    # ------------------------------------------------------------------ learning
    def update(self, env_steps: torch.Tensor, episodes: torch.Tensor) -> None:
        """Each run's gradient updates at ``train.updates_per_step`` on average once it
        learns, then its Dyna-Q planning backups on imagined batches alone
        (``agent.dyna.planning_updates``)."""
        cfg = self.config
        env_steps, episodes = self._per_slot(env_steps), self._per_slot(episodes)
        eligible = (
            self.live
            & (env_steps >= cfg.train.learning_starts)
            & (self.replay.length >= cfg.train.batch_size)
        )
        alpha = self._advantage_alpha(episodes)
        _spend(
            self.update_credit,
            eligible.double() * cfg.train.updates_per_step,
            lambda on: self._update(on, alpha),
        )
        if self.imagined is not None and cfg.agent.dyna.planning_updates > 0:
            ready = eligible & (self.imagined.length >= cfg.train.batch_size)
            _spend(
                self.planning_credit,
                ready.double() * cfg.agent.dyna.planning_updates,
                lambda on: self._planning_update(on, alpha),
            )

    def _advantage_alpha(self, episodes: torch.Tensor) -> torch.Tensor | None:
        """Each run's advantage-learning alpha [K] by its own episode count (runs of a shard
        start at different times); None without advantage learning."""
        dqn = self.config.agent.dqn
        if dqn.advantage_learning <= 0:
            return None
        return advantage_alpha(dqn.advantage_learning, dqn.advantage_learning_start, episodes)

    def _draw(self, ring: RunReplay, runs: torch.Tensor, size: int) -> TensorDict:
        """Batches [K, size] from ``ring``: the draws of the bool mask ``runs`` [K] from their
        replay streams (a run's stream advances with its own draws alone), index 0 elsewhere."""
        due = runs.nonzero().squeeze(-1)
        uniform = torch.zeros(self.num_slots, size, dtype=torch.float64, device=self.device)
        uniform[due] = self.replay_streams.uniform((size,), due)
        return ring.sample(uniform)

    def _update(self, active: torch.Tensor, alpha: torch.Tensor | None) -> None:
        batch = self._draw(self.replay, active, self.config.train.batch_size)
        imagined = weight = None
        if self.imagined is not None and self.imagined_batch:
            has = self.imagined.length >= self.imagined_batch
            if bool((active & has).any()):  # runs without imagined data yet get a placeholder
                imagined = self._draw(self.imagined, active & has, self.imagined_batch)
                weight = has.float()
        losses = self.stacked.update(batch, self.cues.values(), active, alpha, imagined, weight)
        if isinstance(self.replay, PrioritizedRunReplay):
            self.replay.update_priorities(losses["td_error"], active)
        on = active.float()
        for key, value in losses.items():
            if key in self.losses:
                self.losses[key] += value * on
        self.losses["count"] += on
        if "rpe_surprise" in losses:  # the Pavlovian gate's reliability follows each run's RPEs
            rate = self.config.agent.pavlovian.gate_rate
            moved = pearce_hall_after(self.pavlovian_reliability, losses["rpe_surprise"], rate)
            self.pavlovian_reliability = torch.where(active[:, None], moved, self.pavlovian_reliability)
        if "model_accuracy" in losses:  # the planning gate's running mean, over each run's updates
            self.model_accuracy += (
                0.05 * (losses["model_accuracy"].double() - self.model_accuracy) * active.double()
            )

    def _planning_update(self, active: torch.Tensor, alpha: torch.Tensor | None) -> None:
        imagined = self._draw(self.imagined, active, self.config.train.batch_size)
        self.stacked.planning_update(imagined, active, alpha)

    @torch.no_grad()
    def _plan(self, tau: torch.Tensor, env_steps: torch.Tensor) -> None:
        """Dyna's imagined rollouts (agent.dyna.planning_steps x env.num_envs of
        agent.dyna.depth steps per real step) of the runs due them: live, past the warm-up,
        with an accurate enough model and a batch of real data. Each branches from its own
        replay, acts with its own model-free softmax at its temperature, steps through one
        member of its own ensemble (drawn per step) and keeps what its members agree on."""
        cfg, dyna = self.config, self.config.agent.dyna
        due = (
            self.live
            & (env_steps >= dyna.warmup_steps)
            & (self.oracle or self.model_accuracy >= dyna.min_accuracy)
            & (self.replay.length >= cfg.train.batch_size)
        )
        runs = due.nonzero().squeeze(-1)
        if not runs.numel():
            return
        count, agents = dyna.planning_steps * self.envs_per_run, self.engine.num_agents
        starts = self.replay.sample(self.planning_streams.uniform((count,), runs), runs)
        observation = starts["observation"]  # [R, N]
        state = starts["state"] if self.oracle else None
        alive = torch.ones(len(runs), count, dtype=torch.bool, device=self.device)
        for _ in range(dyna.depth):
            q, latent = self.stacked.q_and_latent(observation, runs)
            probs = torch.softmax(q / tau[runs].view(-1, 1, 1, 1), dim=-1)
            action = sample_categorical(probs, self.planning_streams.uniform((count, agents), runs))
            if self.oracle:
                reward, next_observation, terminated, stop, state = self._simulate(state, action, runs)
                keep = torch.ones_like(terminated)
            else:
                reward, next_observation, terminated, keep = self._imagine(observation, action, latent, runs)
                stop = terminated
            transitions = TensorDict(
                {
                    "observation": observation,
                    "action": action,
                    "reward": reward,
                    "next_observation": next_observation,
                    "bootstrap_discount": cfg.agent.dqn.gamma * (~terminated).float(),
                },
                batch_size=observation.batch_size,
            )
            stored = alive & keep
            self.imagined.extend(transitions, stored, runs)
            self.imagined_generated[runs] += stored.sum(dim=1)
            self.imagined_dropped[runs] += (alive & ~keep).sum(dim=1)
            # Rollouts go on where they have not ended; a run whose rollouts all have stops
            # drawing (its streams advance as they would alone).
            alive = alive & ~stop
            going = alive.any(dim=1)
            if not bool(going.any()):
                break
            runs, alive, observation = runs[going], alive[going], next_observation[going]
            state = state[going] if state is not None else None

    def _imagine(
        self, observation: TensorDict, action: torch.Tensor, latent: torch.Tensor, runs: torch.Tensor
    ) -> tuple[torch.Tensor, TensorDict, torch.Tensor, torch.Tensor]:
        """One imagined step [R, N] of the runs ``runs`` through one member of each run's
        ensemble (drawn from its stream): reward, next observation, termination, and which
        to keep (the members agree)."""
        member = (self.planning_streams.uniform((1,), runs)[:, 0] * self.config.agent.model.members).long()
        outcome = self.stacked.predict(observation, action, latent, runs)  # [R, M, N, ...]
        return imagined_step(
            outcome,
            (torch.arange(len(runs), device=self.device), member),
            observation["patch"],
            self.config.agent.dyna.max_disagreement,
        )

    def _simulate(
        self, state: TensorDict, action: torch.Tensor, runs: torch.Tensor
    ) -> tuple[torch.Tensor, TensorDict, torch.Tensor, torch.Tensor, TensorDict]:
        """One exact step [R, N] of the runs ``runs`` from their true ``state`` [R, N] (the
        engine's simulator, its slips and noise from each run's planning stream): reward,
        next observation, termination, whether the rollout ends, and the next state."""
        r, n = state.batch_size
        draws = RunRowDraws(self.planning_streams, runs, n)
        outcome = self.engine.simulate(state.reshape(r * n), action.reshape(r * n, -1), draws).reshape(r, n)
        terminated = outcome["terminated"]
        return (
            outcome["reward", "instrumental"],
            outcome["observation"],
            terminated,
            terminated | outcome["truncated"],
            outcome["state"],
        )

    # ------------------------------------------------------------------ bookkeeping
    def episode_columns(self) -> list[dict]:
        """Each slot's metrics.csv columns for episodes ending now: mean losses since its
        previous rows (empty without an update since), the imagined count, w, chi_MF, chi_MB
        and P_MB (means over agents) with arbitration, and the Pavlovian gate's factor."""
        count = self.losses["count"].tolist()
        sums = {key: value.tolist() for key, value in self.losses.items()}
        arbitration = self._arbitration_columns()
        generated = self.imagined_generated.tolist()
        gated = self.config.agent.pavlovian.gate != "none"
        gate = (1.0 - self.pavlovian_reliability).mean(dim=-1).tolist()

        def mean(key: str, slot: int) -> float | str:
            return sums[key][slot] / count[slot] if count[slot] else ""

        columns = []
        for slot in range(self.num_slots):
            row = {"loss_instrumental": mean("instrumental", slot), "loss_pavlovian": mean("pavlovian", slot)}
            if self.has_model:
                row.update(loss_model=mean("model", slot), model_accuracy=mean("model_accuracy", slot))
            if self.imagined is not None:
                row["imagined_transitions"] = generated[slot]
            if gated:
                row["pavlovian_gate"] = gate[slot]
            columns.append(row | arbitration[slot])
        return columns

    def _arbitration_columns(self) -> list[dict]:
        if not self.stacked.has_arbitrator:
            return [{} for _ in range(self.num_slots)]
        state = self.stacked.arbitration
        columns = {
            "arbitration_weight": self.stacked.arbitration_weights(),
            "chi_mf": state["chi_mf"],
            "chi_mb": reliability_mb(state["spe_counts"]),
            "p_mb": state["p_mb"],
        }
        means = {key: value.mean(dim=-1).tolist() for key, value in columns.items()}
        return [{key: means[key][slot] for key in columns} for slot in range(self.num_slots)]

    def reset_losses(self, runs: set[int] | None = None) -> None:
        """Start the loss means of the next rows of the slots ``runs`` (None: all)."""
        for value in self.losses.values():
            if runs is None:
                value.zero_()
            else:
                value[list(runs)] = 0.0

    # ------------------------------------------------------------------ state
    def state_dict(self, save_buffer: bool) -> dict:
        """The learner's part of the shard's checkpoint: ``agent`` (the stacked networks,
        optimizer and arbitration), ``counters`` (per slot), ``window``, ``losses``,
        ``streams`` and, with ``save_buffer``, ``replay`` and ``imagined_replay``."""
        state = {
            "agent": self.stacked.state_dict(),
            "counters": {name: getattr(self, name) for name in _COUNTERS},
            "window": self.window.state_dict(),
            "losses": dict(self.losses),
            "streams": {
                "actions": self.action_streams.state_dict(),
                "replay": self.replay_streams.state_dict(),
                "planning": self.planning_streams.state_dict(),
            },
        }
        if self.episode_surprise is not None:
            state["episode_surprise"] = self.episode_surprise.state_dict()
        if save_buffer:
            state["replay"] = self.replay.state_dict()
            if self.imagined is not None:
                state["imagined_replay"] = self.imagined.state_dict()
        return state

    def load_state_dict(self, state: dict) -> None:
        self.stacked.load_state_dict(state["agent"])
        for name in _COUNTERS:  # (earlier checkpoints lack the newer ones: they start at 0)
            if name in state["counters"]:
                getattr(self, name).copy_(state["counters"][name])
        self.window.load_state_dict(state["window"])
        for key, value in state["losses"].items():
            self.losses[key].copy_(value)
        streams = state["streams"]
        self.action_streams.load_state_dict(streams["actions"])
        self.replay_streams.load_state_dict(streams["replay"])
        self.planning_streams.load_state_dict(streams["planning"])
        if "replay" in state:
            self.replay.load_state_dict(state["replay"])
        if "imagined_replay" in state:
            self.imagined.load_state_dict(state["imagined_replay"])
        if self.episode_surprise is not None and "episode_surprise" in state:
            self.episode_surprise.load_state_dict(state["episode_surprise"])


def _spend(credit: torch.Tensor, earned: torch.Tensor, update) -> None:
    """Add ``earned`` [K] to the runs' update ``credit`` [K] (in place) and call
    ``update(active)`` with the runs that hold a whole update, until none does."""
    credit += earned
    while True:
        active = credit >= 1.0
        if not bool(active.any()):
            return
        credit -= active.double()
        update(active)
