"""Learners: what the training loop drives, behind one small interface.

The loop (:class:`~pavrl.training.trainer.Trainer`) acts, steps the engine, and hands each
real step to its learner; the learner stores and learns from it as its kind does:

* :class:`DeepLearner`: the deep agent (networks, Double DQN and Pavlovian TD updates),
  its replay buffer and n-step window, the Dyna planner, and the arbitration dynamics;
* :class:`TabularLearner`: the paper's tables, updated on every real step with Dyna-Q.

Interface (every method batched over envs and agents):

* ``act(observation, tau, episodes)`` -> (actions [E, A], the true state acted on or None);
* ``observe(observation, actions, nxt, acting_state, bonus, tau, env_steps, episodes)`` ->
  per-env sums to add to the running episode's (e.g. the model's SPE);
* ``learn_cues(observation, nxt, learning)``: the cue association of the step, where the
  cue phase is on;
* ``update(env_steps, episodes)``: the gradient updates due after this step;
* ``episode_columns()``: per run, the metrics.csv columns the learner fills (losses since
  the last rows, model and arbitration state); ``reset_losses(runs)``;
  ``state_dict(save_buffer)`` / ``load_state_dict()``.

One run's learners take numbers for ``tau``, ``env_steps`` and ``episodes``; the K-run
learner of a lockstep shard (:class:`~pavrl.training.stacked_learner.StackedLearner`) takes
tensors [K].
"""

from __future__ import annotations

import abc

import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, ReplayBuffer, TensorDictPrioritizedReplayBuffer

from pavrl.agents.agent import PavlovianAgent
from pavrl.agents.arbitration import EpisodeSurprise
from pavrl.agents.model_based import DynaPlanner
from pavrl.agents.model_free import advantage_alpha
from pavrl.agents.nstep import NStepWindow, stored_reward
from pavrl.agents.pavlovian import CueAssociation, faded_weight
from pavrl.agents.tabular import TabularAgent, check_table_size, learning_rate
from pavrl.envs.engine import CUE_COLUMNS, BatchedLocalization
from pavrl.training.config import Config, ConfigError
from pavrl.training.memory import check_deep_run_memory


def make_replay(
    config: Config, device: torch.device, generator: torch.Generator | None = None
) -> ReplayBuffer:
    """torchrl's replay over a LazyTensorStorage of ``train.buffer_size`` team transitions
    (prioritized, alpha 0.6 and beta 0.4, with ``train.prioritized``, drawing from
    ``generator``: without one torchrl's prioritized sampler draws from NumPy's unseeded
    global stream, and a run would not repeat)."""
    train = config.train
    storage = LazyTensorStorage(train.buffer_size, device=device)
    if train.prioritized:
        return TensorDictPrioritizedReplayBuffer(
            alpha=0.6,
            beta=0.4,
            priority_key="td_error",
            storage=storage,
            batch_size=train.batch_size,
            generator=generator,
        )
    return ReplayBuffer(storage=storage, batch_size=train.batch_size)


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


def _fresh_losses() -> dict[str, float]:
    return {"instrumental": 0.0, "pavlovian": 0.0, "model": 0.0, "model_accuracy": 0.0, "count": 0}


#: metrics.csv columns a learner without a model or arbitration leaves empty.
_NO_MODEL_COLUMNS = {
    "loss_model": "",
    "model_accuracy": "",
    "imagined_transitions": "",
    "arbitration_weight": "",
    "chi_mf": "",
    "chi_mb": "",
    "p_mb": "",
}


class Learner(abc.ABC):
    """What the training loop drives (the interface of the module docstring).

    ``cues``: the run's cue learner (its values are the Pavlovian cue values);
    ``generator``: the run's sampling stream (actions, Dyna's replayed starts)."""

    #: Whether the learner has a transition model (the episode rows' SPE column).
    has_model = False

    def __init__(
        self,
        config: Config,
        engine: BatchedLocalization,
        cues: CueAssociation,
        generator: torch.Generator,
        device: torch.device,
    ) -> None:
        self.config, self.engine, self.cues, self.generator, self.device = (
            config,
            engine,
            cues,
            generator,
            device,
        )
        self.check_memory()  # before anything is allocated
        self.build()

    @abc.abstractmethod
    def check_memory(self) -> None:
        """Raise ConfigError when the learner's state cannot fit, before it is allocated."""

    @abc.abstractmethod
    def build(self) -> None:
        """Allocate the agent and what it learns with."""

    @abc.abstractmethod
    def act(
        self, observation: TensorDict, tau: float, episodes: int
    ) -> tuple[torch.Tensor, TensorDict | None]:
        """Actions [E, A] at softmax temperature ``tau`` (w_P faded by the ``episodes``
        finished), and the true state acted on (or None)."""

    @abc.abstractmethod
    def observe(
        self,
        observation: TensorDict,
        actions: torch.Tensor,
        nxt: TensorDict,
        acting_state: TensorDict | None,
        bonus: torch.Tensor | None,
        tau: float,
        env_steps: int,
        episodes: int,
    ) -> dict[str, torch.Tensor]:
        """Store and learn from one real step; per-env sums [E] for the running episodes."""

    def learn_cues(self, observation: TensorDict, nxt: TensorDict, learning: bool) -> None:
        """Associate the step's cues with what follows them while ``learning`` (the cue
        phase); freeze them after. The state-value baseline's V is of the state acted on,
        ``observation``."""
        if not learning:
            self.cues.freeze()
            return
        values = self.agent.state_values(observation) if self.cues.state_baseline else None
        cues = nxt["observation", "vector"][..., CUE_COLUMNS]
        self.cues.observe(cues, nxt["reward", "instrumental"], nxt["done"], values)

    @abc.abstractmethod
    def update(self, env_steps: int, episodes: int) -> None:
        """The gradient updates due after this step."""

    @abc.abstractmethod
    def episode_columns(self) -> list[dict]:
        """Per run (one here), the metrics.csv columns the learner fills for episodes ending now."""

    def reset_losses(self, runs: set[int] | None = None) -> None:
        """Start the loss means of the next rows."""
        self.losses = _fresh_losses()

    def _fade_pavlovian_weight(self, episodes: int) -> None:
        """w_P after ``episodes`` finished episodes (fading where agent.pavlovian fades it)."""
        pav = self.config.agent.pavlovian
        self.agent.pavlovian_weight = faded_weight(pav, episodes, self.config.train.schedule_episodes)

    @abc.abstractmethod
    def state_dict(self, save_buffer: bool) -> dict:
        """The learner's part of a checkpoint (``agent``, ``counters``, ``window``, ``losses``, ...)."""

    @abc.abstractmethod
    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict`'s parts."""


class DeepLearner(Learner):
    """The deep agent with its replay, n-step window, Dyna planner and update schedule."""

    def check_memory(self) -> None:
        check_deep_run_memory(self.config, self.engine)

    def build(self) -> None:
        config, engine, device = self.config, self.engine, self.device
        train, dqn, pav, dyna = config.train, config.agent.dqn, config.agent.pavlovian, config.agent.dyna
        self.agent = PavlovianAgent.for_engine(engine, config.agent).to(device)
        # Uniform replay draws from torch's global stream (seeded, checkpointed); prioritized
        # replay from its own.
        self.replay_generator = (
            torch.Generator(device=device).manual_seed(train.seed + 3) if train.prioritized else None
        )
        self.replay = make_replay(config, device, self.replay_generator)
        self.window = NStepWindow(dqn.n_step, dqn.gamma, pav.gamma)
        self.planner = (
            DynaPlanner(
                dyna.buffer_size,
                device,
                dqn.gamma,
                dyna.max_disagreement,
                oracle=engine if dyna.model == "oracle" else None,
            )
            if dyna.enabled
            else None
        )
        self.imagined_batch = round(
            train.batch_size * dyna.imagined_fraction / (1.0 - dyna.imagined_fraction)
        )
        self.has_model = self.agent.model is not None
        self.episode_surprise = episode_surprise(config, engine, device)
        self.use_bias = pav.weight > 0
        self.model_accuracy = 0.0  # running mean over updates
        self.update_credit = 0.0
        self.planning_credit = 0.0
        self.losses = _fresh_losses()

    # ------------------------------------------------------------------ acting
    def act(
        self, observation: TensorDict, tau: float, episodes: int
    ) -> tuple[torch.Tensor, TensorDict | None]:
        """Softmax over Q (Q_hyb with arbitration) plus the Pavlovian bias at ``tau``; the true
        state acted on when the oracle planner needs it."""
        self._fade_pavlovian_weight(episodes)
        self.agent.cue_values = self.cues.values()
        successors = self.agent.successors(observation, self.engine) if self.use_bias else None
        actions = self.agent.act(observation, successors, tau, self.generator)
        oracle = self.planner is not None and self.planner.oracle is not None
        return actions, self.engine.state() if oracle else None

    # ------------------------------------------------------------------ a real step
    def observe(
        self,
        observation: TensorDict,
        actions: torch.Tensor,
        nxt: TensorDict,
        acting_state: TensorDict | None,
        bonus: torch.Tensor | None,
        tau: float,
        env_steps: int,
        episodes: int,
    ) -> dict[str, torch.Tensor]:
        """Store the step's n-step transitions (the count bonus in their reward), imagine
        Dyna's K transitions per real one, and drive the arbitration by the model's SPE.
        Returns {"spe": [E]} (the agents' mean SPE) with a model, else {}."""
        cfg = self.config
        transitions = self.window.push_outcome(
            observation, actions, nxt, state=acting_state, reward_bonus=bonus
        )
        if transitions is not None:
            self.replay.extend(transitions)
        if self._planning(env_steps):
            dyna = cfg.agent.dyna
            self.planner.plan(
                self.agent,
                self.replay,
                dyna.planning_steps * cfg.env.num_envs,
                dyna.depth,
                tau,
                self.generator,
            )
        if not self.has_model:
            return {}
        next_vector, reward = nxt["observation", "vector"], stored_reward(nxt, bonus)
        spe = self.agent.state_prediction_error(observation, actions, next_vector, reward=reward)
        if self.agent.arbitrator is not None:
            # Reliabilities follow the prediction errors; the MB system enters after warm-up.
            self.agent.arbitrator.observe_step(spe, env_steps)
        if self.episode_surprise is not None:
            starting = self.episode_surprise.needs_values()
            values = self.agent.state_values(observation) if starting else None
            surprise, ended = self.episode_surprise.observe(values, reward, nxt["done"])
            if bool(ended[0]):
                self.agent.arbitrator.observe_episodes(surprise[0])
        return {"spe": spe.mean(dim=-1)}

    def _planning(self, env_steps: int) -> bool:
        dyna = self.config.agent.dyna
        return (
            self.planner is not None
            and env_steps >= dyna.warmup_steps
            and (dyna.model == "oracle" or self.model_accuracy >= dyna.min_accuracy)
            and len(self.replay) >= self.config.train.batch_size
        )

    # ------------------------------------------------------------------ learning
    def update(self, env_steps: int, episodes: int) -> None:
        """Gradient updates at ``train.updates_per_step`` on average once learning starts, then
        Dyna-Q planning backups on imagined transitions alone (``agent.dyna.planning_updates``)."""
        train = self.config.train
        if env_steps < train.learning_starts or len(self.replay) < train.batch_size:
            return
        alpha = self._advantage_alpha(episodes)
        self.update_credit += train.updates_per_step
        while self.update_credit >= 1.0:
            self.update_credit -= 1.0
            self._update(alpha)
        if self.planner is not None and len(self.planner.buffer) >= train.batch_size:
            self.planning_credit += self.config.agent.dyna.planning_updates
            while self.planning_credit >= 1.0:
                self.planning_credit -= 1.0
                self.agent.planning_update(self.planner.buffer.sample(train.batch_size), alpha)

    def _advantage_alpha(self, episodes: int) -> float:
        dqn = self.config.agent.dqn
        return advantage_alpha(dqn.advantage_learning, dqn.advantage_learning_start, episodes)

    def _update(self, alpha: float) -> None:
        batch = self.replay.sample()
        imagined = None
        if (
            self.planner is not None
            and self.imagined_batch
            and len(self.planner.buffer) >= self.imagined_batch
        ):
            imagined = self.planner.buffer.sample(self.imagined_batch)
        losses = self.agent.update(batch, self.cues.values(), imagined, alpha)
        if "model_accuracy" in losses:
            self.model_accuracy += 0.05 * (losses["model_accuracy"].item() - self.model_accuracy)
        if self.config.train.prioritized:
            batch.set("td_error", losses["td_error"])
            self.replay.update_tensordict_priority(batch)
        self.losses["instrumental"] += losses["instrumental"].item()
        self.losses["pavlovian"] += losses["pavlovian"].item()
        if "model" in losses:
            self.losses["model"] += losses["model"].item()
            self.losses["model_accuracy"] += losses["model_accuracy"].item()
        self.losses["count"] += 1

    # ------------------------------------------------------------------ bookkeeping
    def episode_columns(self) -> list[dict]:
        """The metrics.csv columns of episodes that end at this step: mean losses since the
        previous rows (empty without an update since), the planner's count, w and the
        reliabilities. Call :meth:`reset_losses` after the rows are written."""
        count = self.losses["count"]
        mean = (lambda key: self.losses[key] / count) if count else (lambda key: "")
        columns = {
            **_NO_MODEL_COLUMNS,
            "loss_instrumental": mean("instrumental"),
            "loss_pavlovian": mean("pavlovian"),
        }
        if self.has_model:
            columns.update({"loss_model": mean("model"), "model_accuracy": mean("model_accuracy")})
        if self.planner is not None:
            columns["imagined_transitions"] = self.planner.generated
        arbitrator = self.agent.arbitrator
        if arbitrator is not None:
            with torch.no_grad():
                columns.update(
                    {
                        "arbitration_weight": float(arbitrator.weight().mean()),
                        "chi_mf": float(arbitrator.chi_mf.mean()),
                        "chi_mb": float(arbitrator.chi_mb().mean()),
                        "p_mb": float(arbitrator.p_mb.mean()),
                    }
                )
        return [columns]

    # ------------------------------------------------------------------ state
    def state_dict(self, save_buffer: bool) -> dict:
        """The learner's part of a checkpoint: ``agent``, ``planner``, ``counters``, ``window``,
        ``losses``, ``replay_rng`` (prioritized replay's stream) and, with ``save_buffer``,
        ``replay`` and ``imagined_replay``."""
        state = {
            "agent": self.agent.training_state(),
            "counters": {
                "update_credit": self.update_credit,
                "planning_credit": self.planning_credit,
                "model_accuracy": self.model_accuracy,
            },
            "window": self.window.state_dict(),
            "losses": dict(self.losses),
        }
        if self.planner is not None:
            state["planner"] = self.planner.state_dict()
        if self.replay_generator is not None:
            state["replay_rng"] = self.replay_generator.get_state()
        if self.episode_surprise is not None:
            state["episode_surprise"] = self.episode_surprise.state_dict()
        if save_buffer:
            state["replay"] = self.replay.state_dict()
            if self.planner is not None:
                state["imagined_replay"] = self.planner.buffer.state_dict()
        return state

    def load_state_dict(self, state: dict) -> None:
        self.agent.load_training_state(state["agent"])
        counters = state["counters"]
        self.update_credit = float(counters["update_credit"])
        self.planning_credit = float(counters.get("planning_credit", 0.0))
        self.model_accuracy = float(counters.get("model_accuracy", 0.0))
        if self.planner is not None and state.get("planner") is not None:
            self.planner.load_state_dict(state["planner"])
            if "imagined_replay" in state:
                self.planner.buffer.load_state_dict(state["imagined_replay"])
        self.window.load_state_dict(state["window"])
        self.losses = dict(state["losses"])
        if self.replay_generator is not None and "replay_rng" in state:
            self.replay_generator.set_state(state["replay_rng"])
        if "replay" in state:
            self.replay.load_state_dict(state["replay"])
        if self.episode_surprise is not None and "episode_surprise" in state:
            self.episode_surprise.load_state_dict(state["episode_surprise"])


class TabularLearner(Learner):
    """The paper's tabular agent: tables per agent over its own true cell, updated on every
    real step (Q-learning, the Pavlovian critic, Dyna-Q planning); no replay or networks."""

    def check_memory(self) -> None:
        grid = self.engine.map
        try:
            check_table_size(
                self.engine.num_agents,
                grid.height * grid.width,
                self.config.agent.tabular.max_table_bytes,
                f"map {self.config.env.map!r}",
            )
        except ValueError as error:
            raise ConfigError(str(error)) from None

    def build(self) -> None:
        grid, engine = self.engine.map, self.engine
        self.width = grid.width
        self.agent = TabularAgent(
            engine.num_agents, grid.height * grid.width, engine.successor_table, self.config.agent
        ).to(self.device)
        self.losses = _fresh_losses()

    def act(self, observation: TensorDict, tau: float, episodes: int) -> tuple[torch.Tensor, TensorDict]:
        """Softmax over Q + w_P B_P of the true cells at ``tau``; the state acted on."""
        self._fade_pavlovian_weight(episodes)
        state = self.engine.state()
        return self.agent.act(None, state, tau, self.generator), state

    def observe(
        self,
        observation: TensorDict,
        actions: torch.Tensor,
        nxt: TensorDict,
        acting_state: TensorDict,
        bonus: torch.Tensor | None,
        tau: float,
        env_steps: int,
        episodes: int,
    ) -> dict[str, torch.Tensor]:
        """Learn from the step: Q, the Pavlovian critic, the model and Dyna-Q planning."""
        tabular = self.config.agent.tabular
        position = nxt["info", "position"]  # where the step ended, before any reset
        next_cell = position[..., 1] * self.width + position[..., 0]
        cues = nxt["observation", "vector"][..., CUE_COLUMNS]
        alpha = learning_rate(episodes, tabular.lr_start, tabular.lr_decay, tabular.lr_floor)
        self.agent.learn(
            acting_state["cell"],
            actions,
            nxt["reward", "instrumental"],
            next_cell,
            nxt["terminated"],
            cues @ self.cues.values(),
            alpha,
            self.generator,
        )
        return {}

    def update(self, env_steps: int, episodes: int) -> None:
        """Nothing: the tables learn in :meth:`observe`."""

    def episode_columns(self) -> list[dict]:
        return [{**_NO_MODEL_COLUMNS, "loss_instrumental": "", "loss_pavlovian": ""}]

    def state_dict(self, save_buffer: bool) -> dict:
        zero = {"update_credit": 0.0, "planning_credit": 0.0, "model_accuracy": 0.0}
        return {
            "agent": self.agent.training_state(),
            "counters": zero,
            "window": None,
            "losses": dict(self.losses),
        }

    def load_state_dict(self, state: dict) -> None:
        self.agent.load_training_state(state["agent"])
