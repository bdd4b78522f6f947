"""The training loop of the paper's tabular agent (``agent.kind: tabular``), top to bottom.

The same world, cue learner, metrics, greedy evaluations, checkpoints and resume as the
deep :class:`~pavrl.training.trainer.Trainer` (this class reuses them); only the learner
differs: per-agent tables updated on every real step, with Dyna-Q planning, instead of
networks trained from replay.
"""

from __future__ import annotations

from pathlib import Path

from pavrl.agents.agent import temperature
from pavrl.agents.nstep import CUE_COLUMNS
from pavrl.agents.tabular import TabularAgent, check_table_size, learning_rate
from pavrl.training.config import ConfigError
from pavrl.training.trainer import LoopClock, Trainer, accumulate


class TabularTrainer(Trainer):
    """One training run of the tabular agent."""

    def _check_memory(self) -> None:
        """Refuse tables larger than ``agent.tabular.max_table_bytes``, before allocating them."""
        num_cells = self.grid_map.height * self.grid_map.width
        try:
            check_table_size(
                self.engine.num_agents,
                num_cells,
                self.config.agent.tabular.max_table_bytes,
                f"map {self.config.env.map!r}",
            )
        except ValueError as error:
            raise ConfigError(str(error)) from None

    def _build_learner(self) -> None:
        """Tables per agent over its own cell; no replay, n-step window or networks."""
        engine = self.engine
        num_cells = self.grid_map.height * self.grid_map.width
        self.agent = TabularAgent(engine.num_agents, num_cells, engine.successor_table, self.config.agent).to(
            self.device
        )
        self.replay = self.window = self.planner = None

    def train(self) -> Path:
        """Train until ``train.episodes`` episodes have finished; return the run folder."""
        cfg = self.config
        logger = self._open_run()
        exploration, tabular = cfg.agent.exploration, cfg.agent.tabular
        width = self.grid_map.width
        clock = LoopClock(self)
        try:
            step_limit = cfg.train.max_env_steps or float("inf")
            while self.episodes < cfg.train.episodes and self.env_steps < step_limit:
                # 1. Act on the true cells: softmax over Q + w_P B_P at this episode's temperature.
                tau = temperature(self.episodes, exploration.start, exploration.decay, exploration.floor)
                state = self.engine.state()
                actions = self.agent.act(None, state, tau, self.generator)
                # 2. Step every env; finished envs restart on their own.
                out = self.engine.step(actions)
                nxt = out["next"]
                self.env_steps += 1
                # 3. Learn from the step: Q, the Pavlovian critic, the model, Dyna-Q planning.
                position = nxt["info", "position"]  # where the step ended, before any reset
                next_cell = position[..., 1] * width + position[..., 0]
                cues = nxt["observation", "vector"][..., CUE_COLUMNS]
                alpha = learning_rate(self.episodes, tabular.lr_start, tabular.lr_decay, tabular.lr_floor)
                self.agent.learn(
                    state["cell"],
                    actions,
                    nxt["reward", "instrumental"],
                    next_cell,
                    nxt["terminated"],
                    cues @ self.cues.values(),
                    alpha,
                    self.generator,
                )
                # 4. Associate cues with what follows them, during the cue phase.
                if self.episodes < self.cue_learning_episodes:
                    self.cues.observe(cues, nxt["reward", "instrumental"], nxt["done"])
                else:
                    self.cues.freeze()
                # 5. Bookkeeping of finished episodes.
                accumulate(self._episode, nxt)
                for row in self._finished_episodes(nxt, tau):
                    logger.log_episode(row)
                self.observation = out["observation"]
                # 6. Checkpoint (and evaluate) every checkpoint_every episodes and at snapshots;
                # print progress.
                clock.tick(logger, tau)
        finally:
            self._close_run(logger, clock)
        return self.run_dir
