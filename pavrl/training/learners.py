"""Learners: what the training loop drives, behind one small interface.

The loop (:func:`~pavrl.training.loop.train_loop`) acts, steps the engine, and hands each
real step to its learner; the learner stores and learns from it as its kind does:

* :class:`~pavrl.training.stacked_learner.StackedLearner`: the deep agent, K runs on a run
  axis (one run is K = 1): networks, Double DQN and Pavlovian TD updates, replay and the
  n-step window, Dyna, the arbitration dynamics;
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

A run book of one run passes numbers for ``tau``, ``env_steps`` and ``episodes``, a
lockstep shard's tensors [K] (the stacked learner takes either).
"""

from __future__ import annotations

import abc

import torch
from tensordict import TensorDict

from pavrl.agents.pavlovian import CueAssociation, faded_weight
from pavrl.agents.tabular import TabularAgent, check_table_size, learning_rate
from pavrl.envs.engine import CUE_COLUMNS, BatchedLocalization
from pavrl.training.config import Config, ConfigError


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
        phase); freeze them after. (The running-mean baseline: the state-value one needs the
        deep agent's Q, whose learner has its own.)"""
        if not learning:
            self.cues.freeze()
            return
        cues = nxt["observation", "vector"][..., CUE_COLUMNS]
        self.cues.observe(cues, nxt["reward", "instrumental"], nxt["done"])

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
