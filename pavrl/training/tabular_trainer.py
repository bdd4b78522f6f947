"""The training loop of the paper's tabular agent (``agent.kind: tabular``), top to bottom.

The same world, cue learner, metrics, greedy evaluations, checkpoints and resume as the
deep :class:`~pavrl.training.trainer.Trainer` (this class reuses them); only the learner
differs: per-agent tables updated on every real step, with Dyna-Q planning, instead of
networks trained from replay.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from pavrl.agents.agent import temperature
from pavrl.agents.nstep import CUE_COLUMNS
from pavrl.agents.tabular import TabularAgent, check_table_size, learning_rate
from pavrl.training.config import ConfigError, save_config
from pavrl.training.metrics import MetricsLogger
from pavrl.training.trainer import Trainer


class TabularTrainer(Trainer):
    """One training run of the tabular agent."""

    def _build_learner(self) -> None:
        """Tables per agent over its own cell; no replay, n-step window or networks."""
        engine, tabular = self.engine, self.config.agent.tabular
        num_cells = self.grid_map.height * self.grid_map.width
        try:
            check_table_size(
                engine.num_agents, num_cells, tabular.max_table_bytes, f"map {self.config.env.map!r}"
            )
        except ValueError as error:
            raise ConfigError(str(error)) from None
        self.agent = TabularAgent(engine.num_agents, num_cells, engine.successor_table, self.config.agent).to(
            self.device
        )
        self.replay = self.window = self.planner = None

    def train(self) -> Path:
        """Train until ``train.episodes`` episodes have finished; return the run folder."""
        cfg = self.config
        if self.observation is None:
            if (self.run_dir / "checkpoints" / "last.pt").exists():
                raise ConfigError(
                    f"{self.run_dir} already holds a run; continue it with --resume {self.run_dir} "
                    "or choose another train.name (nothing was overwritten)"
                )
            self.run_dir.mkdir(parents=True, exist_ok=True)
            save_config(cfg, self.run_dir / "config.yaml")
            self.observation = self.engine.reset()["observation"]
        logger = MetricsLogger(self.run_dir, resume_rows=self.episodes)
        exploration, tabular = cfg.agent.exploration, cfg.agent.tabular
        width = self.grid_map.width
        started, last_print, steps_at_start = time.perf_counter(), time.perf_counter(), self.env_steps
        next_checkpoint = (self.episodes // cfg.train.checkpoint_every + 1) * cfg.train.checkpoint_every
        snapshots = sorted(e for e in set(cfg.train.snapshot_episodes) if e > self.episodes)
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
                    self.cues.frozen = True
                # 5. Bookkeeping of finished episodes.
                self._accumulate(nxt)
                for row in self._finished_episodes(nxt, tau):
                    logger.log_episode(row)
                self.observation = out["observation"]
                # 6. Checkpoint (and evaluate) every checkpoint_every episodes, and at snapshots.
                due = [e for e in snapshots if e <= self.episodes]
                if self.episodes >= next_checkpoint or self.episodes >= cfg.train.episodes or due:
                    path = self.save(logger)
                    for episodes in due:
                        self.checkpoints.snapshot(path, episodes)
                        snapshots.remove(episodes)
                    while next_checkpoint <= self.episodes:
                        next_checkpoint += cfg.train.checkpoint_every
                now = time.perf_counter()
                if cfg.train.progress_seconds and now - last_print >= cfg.train.progress_seconds:
                    rate = (self.env_steps - steps_at_start) * cfg.env.num_envs / (now - started)
                    print(
                        f"\r[{cfg.train.name}] episode {self.episodes}/{cfg.train.episodes}  "
                        f"success(last 50) {logger.recent_success():.0%}  tau {tau:.3f}  "
                        f"{rate:,.0f} env-steps/s",
                        end="",
                        file=sys.stderr,
                        flush=True,
                    )
                    last_print = now
        finally:
            logger.close()
        if cfg.train.progress_seconds:
            print(file=sys.stderr)
        return self.run_dir
