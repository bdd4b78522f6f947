"""One training run: its folder, its run book for the loop, its checkpoints and resume.

``Trainer(config).train()`` runs a fresh run into ``<runs_dir>/<name>`` through
:func:`~pavrl.training.loop.train_loop`, driving the learner of ``agent.kind``
(:mod:`pavrl.training.learners`). ``Trainer.resume(run_dir)`` continues one from its last
checkpoint, exactly: networks, optimizer, cue values, counters, envs mid-episode, the
n-step window and the random streams are all restored (the replay buffer too when it was
saved).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import torch
from tensordict import TensorDict

from pavrl.agents.agent import PavlovianAgent
from pavrl.agents.novelty import make_visit_counts
from pavrl.agents.pavlovian import CueAssociation, cue_phase_episodes
from pavrl.agents.tabular import TabularAgent
from pavrl.envs.engine import BatchedLocalization
from pavrl.envs.maps import GridMap, expand_map_specs, map_from_spec, map_identity
from pavrl.streams import CounterStreams
from pavrl.training.checkpoint import (
    CheckpointError,
    CheckpointManager,
    held_by_run,
    held_rows,
    load_checkpoint,
)
from pavrl.training.config import (
    RESUMABLE_KEYS,
    Config,
    ConfigError,
    config_from_dict,
    flat_options,
    save_config,
    set_dotted,
    stored_config,
    to_dict,
    with_fixed_schedules,
)
from pavrl.training.episodes import (
    LoopClock,
    best_logged_score,
    checkpoint_evaluation,
    episode_accumulators,
    scheduled_regime,
)
from pavrl.training.evaluate import check_tables_fit
from pavrl.training.learners import TabularLearner
from pavrl.training.loop import RunBook, loop_state, restore_loop_state, train_loop
from pavrl.training.metrics import MetricsLogger
from pavrl.training.runlock import RunLock
from pavrl.training.stacked_learner import StackedLearner, run_noise_keys


def training_maps(config: Config, evaluation_map: GridMap) -> GridMap | list[GridMap]:
    """The maps the training envs play: env.train_maps (one drawn per episode), else env.map."""
    if not config.env.train_maps:
        return evaluation_map
    return [map_from_spec(spec) for spec in expand_map_specs(config.env.train_maps)]


class Trainer(RunBook):
    """One training run: the run book of :func:`~pavrl.training.loop.train_loop` for one run."""

    def __init__(self, config: Config, run_dir: str | Path | None = None) -> None:
        config = with_fixed_schedules(config)  # (a fresh run fixes its schedules here)
        self.config = config
        train = config.train
        if train.threads:
            torch.set_num_threads(train.threads)
        self.device = torch.device(train.device)
        self.run_dir = Path(run_dir) if run_dir else Path(train.runs_dir) / train.name
        torch.manual_seed(train.seed)
        self.grid_map = map_from_spec(config.env.map)
        self.map_identity = map_identity(config.env.map, self.grid_map)
        # The deep agent's run is the stacked learner's with one slot (K = 1): its random
        # draws come from the counter-based streams of its seed, the envs' position noise
        # too, so that it trains exactly as it would in a lockstep slot. The paper's tables
        # keep torch's seeded generators.
        self.deep = config.agent.kind == "deep"
        envs = config.env.num_envs
        self.engine = BatchedLocalization(
            training_maps(config, self.grid_map),
            num_envs=envs,
            device=self.device,
            seed=train.seed,
            config=config.env.task,
            noise_streams=CounterStreams(run_noise_keys(train.seed, envs).to(self.device))
            if self.deep
            else None,
        )
        # The tables' sampling stream (the deep learner draws from its counter-based streams).
        self.generator = (
            None if self.deep else torch.Generator(device=self.device).manual_seed(train.seed + 1)
        )
        dqn, pav = config.agent.dqn, config.agent.pavlovian
        self.cues = CueAssociation(
            pav.cues,
            envs,
            self.engine.num_agents,
            dqn.gamma,
            self.device,
            num_runs=1 if self.deep else None,
        )
        self.cue_learning_episodes = cue_phase_episodes(pav.cues, train.schedule_episodes)
        self.visits = make_visit_counts(config, self.engine)
        if self.deep:
            self.learner = StackedLearner(config, self.engine, self.cues, self.device, slots=1)
            self.served = self.learner.fresh_agent(config)  # what evaluates and serves the run
            self.learner.start_run(0, config, self.served)
        else:
            self.learner = TabularLearner(config, self.engine, self.cues, self.generator, self.device)
        self.checkpoints = CheckpointManager(self.run_dir / "checkpoints", train.keep_checkpoints)
        self.lock = RunLock(self.run_dir)
        # Counters.
        self.episodes = 0
        self.env_steps = 0
        self.wall_clock_s = 0.0  # training seconds of earlier sessions, up to their last checkpoint
        self._session_started = time.perf_counter()
        self.observation: TensorDict | None = None
        self.episode_sums = episode_accumulators(config.env.num_envs, self.device)
        self.num_runs, self.envs_per_run = 1, config.env.num_envs

    @property
    def agent(self) -> PavlovianAgent | TabularAgent:
        """The run's agent: what is evaluated and checkpointed (for the deep agent, a copy of
        the stacked learner's networks, current as of the last checkpoint)."""
        return self.served if self.deep else self.learner.agent

    # ------------------------------------------------------------------ the loop
    def train(self) -> Path:
        """Train until ``train.episodes`` episodes have finished (or ``train.max_env_steps``
        batched steps); return the run folder. The loop is :func:`~pavrl.training.loop.train_loop`."""
        self._logger = self._open_run()
        self._clock = LoopClock(self)
        try:
            train_loop(self)
        finally:
            self._close_run(self._logger, self._clock)
        return self.run_dir

    # The run book's part (pavrl.training.loop.RunBook): one run.
    def running(self) -> bool:
        train = self.config.train
        return self.episodes < train.episodes and self.env_steps < (train.max_env_steps or float("inf"))

    def visit_bonus(self, nxt: TensorDict) -> torch.Tensor | None:
        return self.visits.observe(nxt["info"], self.episodes) if self.visits is not None else None

    def cue_phase(self) -> bool:
        return self.episodes < self.cue_learning_episodes

    def logger(self, run: int) -> MetricsLogger:
        return self._logger

    def tick(self, tau: float, ended: set[int]) -> None:
        """Checkpoint (and evaluate) every checkpoint_every episodes and at snapshots; print
        progress."""
        self._clock.tick(self._logger, tau)

    def _open_run(self) -> MetricsLogger:
        """Lock the run folder; create it for a fresh run (never over an existing one); open
        the metrics."""
        self._lock_run()
        if self.observation is None:
            held = held_by_run(self.run_dir)
            if held:
                self.lock.release()
                raise ConfigError(
                    f"{self.run_dir} already holds a run ({'; '.join(held)}); continue it with "
                    f"--resume {self.run_dir} or choose another train.name (nothing was overwritten)"
                )
            self.run_dir.mkdir(parents=True, exist_ok=True)
            save_config(self.config, self.run_dir / "config.yaml")
            self.engine.set_site(*scheduled_regime(self.config, 0))  # where the first episodes play
            self.observation = self.engine.reset()["observation"]
        self._session_started = time.perf_counter()
        try:
            return MetricsLogger(self.run_dir, resume_rows=self.episodes, hparams=flat_options(self.config))
        except BaseException:
            self.lock.release()
            raise

    def _lock_run(self) -> None:
        """Hold the run folder's lock (RunLockedError when another process has it)."""
        if not self.lock.held:
            self.lock.acquire()
            self._report_takeover()

    def _report_takeover(self) -> None:
        if self.lock.took_over:
            print(
                f"{self.run_dir}: took over the lock left by {self.lock.took_over}, which has ended",
                file=sys.stderr,
            )

    def _close_run(self, logger: MetricsLogger, clock: LoopClock) -> None:
        try:
            logger.close()
            clock.close()
        finally:
            self.lock.release()

    def training_seconds(self) -> float:
        """Wall-clock seconds this run has trained, over all its sessions (earlier ones up to
        their last checkpoint, the current one so far)."""
        return self.wall_clock_s + time.perf_counter() - self._session_started

    # ------------------------------------------------------------------ checkpoints
    def save(self, logger: MetricsLogger | None = None, snapshots: list[int] = ()) -> Path:
        """Checkpoint the whole run, after the evaluation that scores it (logged to
        evaluations.csv), also as the snapshots of episodes ``snapshots``.

        The deep agent's checkpoint is a run checkpoint as a lockstep slot writes it (its
        ``agent`` the networks that evaluate and serve) with the loop's state besides, the
        stacked learner's own under ``stacked``: what resumes it."""
        agent_state = self.learner.export_run(0, self.served) if self.deep else None
        score, served_network = checkpoint_evaluation(
            self.agent, self.config, self.grid_map, self.episodes, self.env_steps, self.device, logger
        )
        payload = loop_state(self, self.config.train.save_buffer)
        payload["counters"]["wall_clock_s"] = self.training_seconds()
        payload["served_network"] = served_network
        if self.deep:
            payload["stacked"], payload["agent"] = payload["agent"], agent_state
        else:
            payload["rng"] = {"torch": torch.get_rng_state(), "agent": self.generator.get_state()}
        path = self.checkpoints.save(payload, self.episodes, score)
        for episodes in snapshots:
            self.checkpoints.snapshot(path, episodes)
        return path

    @classmethod
    def resume(cls, run_dir: str | Path, overrides: dict | None = None) -> Trainer:
        """Continue the run in ``run_dir`` from its last checkpoint.

        ``overrides`` ({dotted key: value}) may change only :data:`RESUMABLE_KEYS` (budgets,
        checkpointing, evaluation, logging); any other key that differs from the run's is
        refused with ConfigError naming it and both values. The run folder's lock is held from
        here until training ends."""
        run_dir = Path(run_dir)
        lock = RunLock(run_dir).acquire()
        try:
            trainer = cls._restore(run_dir, overrides or {})
        except BaseException:
            lock.release()
            raise
        trainer.lock = lock
        trainer._report_takeover()
        return trainer

    @classmethod
    def _restore(cls, run_dir: Path, overrides: dict) -> Trainer:
        """A trainer in the state of ``run_dir``'s last checkpoint, its config with ``overrides``."""
        state = load_checkpoint(run_dir)
        if "lockstep" in state:
            raise CheckpointError(
                f"{state['path']}: this run was trained in lockstep (shard {state['lockstep']['shard']}); "
                "its checkpoints hold the networks for evaluation, not the optimizer: continue it by "
                "rerunning its study, which resumes the shard"
            )
        missing = [part for part in RESUMED_PARTS if part not in state]
        deep = state["config"].get("agent", {}).get("kind", "deep") == "deep"
        if deep and "stacked" not in state:
            raise CheckpointError(
                f"{state['path']}: cannot resume: checkpoint version {state['version']} holds the "
                "single-run learner's state of pavrl before its one learner (version 4); its networks "
                "still evaluate (--evaluate), but the run cannot continue: train it anew"
            )
        if missing:
            raise CheckpointError(
                f"{state['path']}: cannot resume: the checkpoint lacks {', '.join(map(repr, missing))}"
            )
        where = f"{state['path']} (resumed)"
        try:
            saved = stored_config(state["config"], f"{state['path']} (stored config)")
        except ConfigError as error:
            raise CheckpointError(f"{state['path']}: its stored config does not load: {error}") from None
        tree = to_dict(saved)
        for dotted, value in overrides.items():
            set_dotted(tree, dotted, value)
        config = config_from_dict(tree, where)
        check_resumable(saved, config, where)
        trainer = cls(config, run_dir=run_dir)
        shapes = {k: [int(v) for v in value] for k, value in state["observation_shapes"].items()}
        if shapes != trainer.engine.observation_shapes:
            raise CheckpointError(
                f"{state['path']}: the checkpoint's observations {shapes} do not fit map "
                f"'{trainer.engine.map.name}' {trainer.engine.observation_shapes} (was the map file changed?)"
            )
        check_tables_fit(state["agent"].get("tables", {}).get("successor"), trainer.engine, state["path"])
        episodes = state["counters"].get("episodes")
        rows = held_rows(run_dir / "metrics.csv")
        if isinstance(episodes, int) and rows is not None and rows < episodes:
            raise CheckpointError(
                f"{state['path']}: the checkpoint counts {episodes} episodes, but "
                f"{run_dir / 'metrics.csv'} holds {rows} rows: they are not this run's"
            )
        try:
            trainer._load_state(state)
        except CheckpointError:
            raise
        except (RuntimeError, KeyError, ValueError, TypeError, IndexError) as error:
            # Wrong shapes or missing entries: state of another network, map or version.
            message = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
            raise CheckpointError(
                f"{state['path']}: cannot resume: the saved state does not fit ({message})"
            ) from None
        save_config(config, run_dir / "config.yaml")
        return trainer

    def _load_state(self, state: dict) -> None:
        """Everything of checkpoint ``state`` into this trainer (its config already matches)."""
        served = state["agent"]
        if self.deep:  # the loop's state holds the stacked learner's as its agent
            state = {**state, "agent": state["stacked"]}
        restore_loop_state(self, state, state["path"])
        # best.pt stays until a checkpoint scores at least as high (older checkpoints lack
        # the score: their evaluations.csv has it).
        if "best_score" in state:
            self.checkpoints.best_score = state["best_score"]
        else:
            self.checkpoints.best_score = best_logged_score(self.run_dir, state)
        self.wall_clock_s = float(state["counters"].get("wall_clock_s", 0.0))
        if "rng" in state and self.generator is not None:
            torch.set_rng_state(state["rng"]["torch"])
            self.generator.set_state(state["rng"]["agent"])
        if self.deep:
            # The serving copy as the checkpoint holds it (refused where it does not fit).
            self.served.network.load_state_dict(served["network"])
            self.served.target_network.load_state_dict(served["target_network"])
            self.learner.export_run(0, self.served)


#: The parts of a checkpoint a resume restores (besides config and agent, which every
#: checkpoint has).
RESUMED_PARTS = ("cues", "counters", "engine", "collector")


def check_resumable(saved: Config, config: Config, where: str) -> None:
    """Raise ConfigError when ``config`` differs from the run's ``saved`` one in a key outside
    :data:`~pavrl.training.config.RESUMABLE_KEYS` (the saved state depends on those)."""
    before, after = flat_options(saved), flat_options(config)
    changed = sorted(k for k in after if k not in RESUMABLE_KEYS and before.get(k) != after[k])
    if changed:
        key = changed[0]
        raise ConfigError(
            f"{where}: {key} cannot change on resume (the run has {before.get(key)!r}, the "
            f"override {after[key]!r}): the saved state depends on it; options that may change: "
            f"{', '.join(RESUMABLE_KEYS)}"
        )
