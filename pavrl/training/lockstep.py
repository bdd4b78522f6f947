"""Lockstep shards: K runs (seeds, and conditions that differ in w_P) in one process.

A shard trains its runs through the one loop (:func:`~pavrl.training.loop.train_loop`),
with :class:`LockstepTrainer` as the run book of K slots and a
:class:`~pavrl.training.stacked_learner.StackedLearner` as the learner (K networks on a run
axis, each run's own replay, streams, model, planner and arbitration: see there). All slots
step together: one engine holds the K x E envs, whose position noise each env draws from a
counter-based stream keyed by its run's seed. A slot whose run has finished its budget is
refilled with the next run of the shard, which starts fresh there (its envs reset, its
window and buffers empty).

A run trained here writes the usual run folder (config.yaml, metrics.csv,
evaluations.csv, checkpoints/ with evaluations, best.pt, last.pt and snapshots), so
``--evaluate``, :func:`load_agent`, the study aggregation and the plots read it as any
other. Its checkpoints hold the networks, not the optimizer: the shard's own checkpoint
(``<shard_dir>/shard.pt``, the loop's state in the schema of
:func:`~pavrl.training.loop.loop_state`) is what resumes it.

Lockstep trains every deep config (not the paper's tables: :func:`lockstep_unsupported`).
Runs of a shard must agree on every option except those in :data:`PER_RUN_KEYS`.
"""

from __future__ import annotations

import collections
import copy
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import torch
from tensordict import TensorDict

from pavrl.agents.novelty import make_visit_counts
from pavrl.agents.pavlovian import CueAssociation, cue_phase_episodes
from pavrl.envs.engine import BatchedLocalization
from pavrl.envs.maps import map_from_spec, map_identity
from pavrl.files import atomic_write_text
from pavrl.streams import CounterStreams
from pavrl.training.checkpoint import (
    CheckpointError,
    CheckpointManager,
    held_by_run,
    load_checkpoint,
    save_checkpoint,
)
from pavrl.training.config import (
    Config,
    ConfigError,
    flat_options,
    save_config,
    to_dict,
    with_fixed_schedules,
)
from pavrl.training.episodes import (
    CheckpointEvaluation,
    LoopClock,
    checkpoint_evaluations,
    end_progress,
    episode_accumulators,
    format_duration,
    say_progress,
    scheduled_regime,
)
from pavrl.training.loop import RunBook, loop_state, restore_loop_state, train_loop
from pavrl.training.metrics import MetricsLogger
from pavrl.training.runlock import RunLock
from pavrl.training.stacked_learner import StackedLearner, run_noise_keys
from pavrl.training.trainer import training_maps

#: Options that may differ between the runs of one shard.
PER_RUN_KEYS = (
    "train.name",
    "train.runs_dir",
    "train.seed",
    "train.episodes",
    "train.schedule_episodes",
    "train.max_env_steps",
    "train.snapshot_episodes",
    "train.progress_seconds",
    "agent.pavlovian.weight",
)

#: The most checkpoints of one run a shard queues before it evaluates its queue (a run
#: whose episodes are short runs ahead of the others: its checkpoints wait no longer).
MAX_QUEUED = 4


def lockstep_unsupported(config: Config) -> str | None:
    """Why ``config`` cannot train in lockstep, or None when it can."""
    if config.agent.kind != "deep":
        return f"agent.kind is {config.agent.kind!r} (lockstep trains the deep agent)"
    return None


def lockstep_signature(config: Config) -> tuple:
    """What runs of one shard must share: every option but :data:`PER_RUN_KEYS`."""
    flat = flat_options(config)
    return tuple(sorted((k, repr(v)) for k, v in flat.items() if k not in PER_RUN_KEYS))


@dataclass
class LockstepRun:
    """One run of a shard: its config and its run folder."""

    config: Config
    run_dir: Path


class SlotRun:
    """One run while it holds a slot: its folder, lock, metrics, checkpoints and clock, and
    its own copy of the networks (for greedy evaluation and checkpoints). A
    :class:`~pavrl.training.episodes.CheckpointedRun` for :class:`LoopClock`."""

    def __init__(self, shard: LockstepTrainer, slot: int, run: LockstepRun) -> None:
        self.shard, self.slot, self.run = shard, slot, run
        self.config = run.config
        self.run_dir = run.run_dir
        self.started = time.perf_counter()
        self.checkpoints = CheckpointManager(run.run_dir / "checkpoints", run.config.train.keep_checkpoints)
        self.cue_learning_episodes = cue_phase_episodes(
            run.config.agent.pavlovian.cues, run.config.train.schedule_episodes
        )
        self.agent = shard.learner.fresh_agent(run.config)
        self.logger: MetricsLogger | None = None
        self.clock: LoopClock | None = None
        self.lock = RunLock(run.run_dir)

    @property
    def episodes(self) -> int:
        """Finished episodes of this run."""
        return int(self.shard.episodes[self.slot])

    @property
    def env_steps(self) -> int:
        """Batched env steps of this run."""
        return int(self.shard.env_steps[self.slot])

    @property
    def finished(self) -> bool:
        train = self.config.train
        return self.episodes >= train.episodes or (
            train.max_env_steps > 0 and self.env_steps >= train.max_env_steps
        )

    def open(self, resumed: bool) -> None:
        """Hold the run folder's lock and open its metrics (appending to a resumed run's)."""
        self.lock.acquire()
        try:
            if not resumed:
                _check_fresh(self.run)
                self.run_dir.mkdir(parents=True, exist_ok=True)
                save_config(self.config, self.run_dir / "config.yaml")
            self.logger = MetricsLogger(self.run_dir, resume_rows=self.episodes if resumed else 0)
        except BaseException:
            self.lock.release()
            raise
        self.clock = LoopClock(self, progress=False)

    def save(self, logger: MetricsLogger | None = None, snapshots: list[int] = ()) -> None:
        """Queue the checkpoint of the run's networks as they are now (for evaluation and
        serving): the shard evaluates the queued checkpoints of its runs in one batched
        rollout, then writes them (:meth:`LockstepTrainer.flush_checkpoints`). The shard's
        checkpoint is what resumes the run."""
        shard = self.shard
        agent_state = shard.learner.export_run(self.slot, self.agent)
        shard.pending.append(
            PendingCheckpoint(
                self,
                CheckpointEvaluation(
                    copy.deepcopy(self.agent), self.config, self.episodes, self.env_steps, logger
                ),
                agent_state,
                shard.cues.values()[self.slot].clone(),
                list(snapshots),
            )
        )

    def write(self, pending: PendingCheckpoint, score: float | None, served_network: str) -> None:
        """Write checkpoint ``pending`` of this run, scored ``score`` by its evaluation."""
        payload = {
            "config": to_dict(self.config),
            "served_network": served_network,
            "observation_shapes": self.shard.engine.observation_shapes,
            "agent": pending.agent_state,
            "cues": {"values": pending.cue_values},
            "counters": {"episodes": pending.evaluation.episodes, "env_steps": pending.evaluation.env_steps},
            "lockstep": {"shard": str(self.shard.shard_dir), "slot": self.slot},
        }
        path = self.checkpoints.save(payload, pending.evaluation.episodes, score)
        for episodes in pending.snapshots:
            self.checkpoints.snapshot(path, episodes)


@dataclass
class PendingCheckpoint:
    """A run's checkpoint queued for the shard's next batched evaluation: its evaluation
    (a copy of the networks as they checkpointed, its counters then), the run checkpoint's
    ``agent`` part and cue values, and the snapshot episodes it is kept as."""

    run: SlotRun
    evaluation: CheckpointEvaluation
    agent_state: dict
    cue_values: torch.Tensor
    snapshots: list[int]


class LockstepTrainer(RunBook):
    """Train ``runs`` in ``slots`` lockstep slots (default: all at once) into their folders:
    the run book of :func:`~pavrl.training.loop.train_loop` for K runs, whose learner is a
    :class:`~pavrl.training.stacked_learner.StackedLearner`.

    Args:
        runs: the shard's runs, in the order they enter slots.
        slots: K, runs trained at once (at most len(runs)).
        shard_dir: folder of the shard's own checkpoint and log.
        checkpoint_seconds: write the shard checkpoint at least this often (and whenever a
            run finishes).
    """

    def __init__(
        self,
        runs: list[LockstepRun],
        slots: int | None = None,
        shard_dir: str | Path | None = None,
        checkpoint_seconds: float = 300.0,
    ) -> None:
        if not runs:
            raise ConfigError("a lockstep shard needs at least one run")
        runs = [LockstepRun(with_fixed_schedules(run.config), run.run_dir) for run in runs]
        base = runs[0].config
        for run in runs:
            why = lockstep_unsupported(run.config)
            if why:
                raise ConfigError(f"{run.run_dir}: cannot train in lockstep: {why}")
            if lockstep_signature(run.config) != lockstep_signature(base):
                differ = sorted(set(lockstep_signature(run.config)) ^ set(lockstep_signature(base)))
                key = differ[0][0]
                raise ConfigError(
                    f"{run.run_dir}: runs of one lockstep shard must share every option but "
                    f"{', '.join(PER_RUN_KEYS)}; {key} differs from {runs[0].run_dir}'s"
                )
        self.runs = runs
        self.config = base
        self.num_runs = self.num_slots = min(slots or len(runs), len(runs))
        self.shard_dir = Path(shard_dir) if shard_dir else runs[0].run_dir.parent / "shard"
        self.checkpoint_seconds = checkpoint_seconds
        if base.train.threads:
            torch.set_num_threads(base.train.threads)
        self.device = torch.device(base.train.device)
        k, e = self.num_slots, base.env.num_envs
        self.envs_per_run = e
        self.grid_map = map_from_spec(base.env.map)
        self.map_identity = map_identity(base.env.map, self.grid_map)
        self.noise = CounterStreams(torch.zeros(k * e, dtype=torch.long, device=self.device))
        self.engine = BatchedLocalization(
            training_maps(base, self.grid_map),
            num_envs=k * e,
            device=self.device,
            config=base.env.task,
            noise_streams=self.noise,
        )
        dqn, pav = base.agent.dqn, base.agent.pavlovian
        self.cues = CueAssociation(
            pav.cues, k * e, self.engine.num_agents, dqn.gamma, self.device, num_runs=k
        )
        self.visits = make_visit_counts(base, self.engine, runs=k)
        self.learner = StackedLearner(base, self.engine, self.cues, self.device, k)
        self.slots: list[SlotRun | None] = [None] * k
        self.pending: list[PendingCheckpoint] = []  # checkpoints queued for one batched evaluation
        self.next_run = 0
        self.env_steps = torch.zeros(k, dtype=torch.long, device=self.device)
        self.episodes = torch.zeros(k, dtype=torch.long, device=self.device)
        self.cue_learning_episodes = torch.zeros(k, dtype=torch.long, device=self.device)
        self.episode_sums = episode_accumulators(k * e, self.device)
        self.observation: TensorDict | None = None
        # Wall-clock of each run: before this session (resumed) and in total once finished.
        self.resumed_seconds = [0.0] * len(runs)
        self.finished_seconds: list[float | None] = [None] * len(runs)
        self._step_limits = any(run.config.train.max_env_steps for run in runs)

    # ------------------------------------------------------------------ slots
    def _env_rows(self, slot: int) -> torch.Tensor:
        e = self.envs_per_run
        return torch.arange(slot * e, (slot + 1) * e, device=self.device)

    def _assign(self, slot: int) -> None:
        """Start the next run of the shard in ``slot`` (or leave it idle when none is left)."""
        if self.next_run >= len(self.runs):
            self.slots[slot] = None
            self.learner.stop_run(slot)
            return
        run = self.runs[self.next_run]
        self.next_run += 1
        state = SlotRun(self, slot, run)
        self.env_steps[slot] = 0
        self.episodes[slot] = 0
        state.open(resumed=False)
        self.learner.start_run(slot, run.config, state.agent)
        rows = self._env_rows(slot)
        self.noise.assign(rows, run_noise_keys(run.config.train.seed, len(rows)))
        if self.visits is not None:
            self.visits.restart(slot)
        self.cue_learning_episodes[slot] = state.cue_learning_episodes
        for value in self.episode_sums.values():
            value[rows] = 0.0
        self.slots[slot] = state
        if self.observation is not None:
            site, slipping = scheduled_regime(run.config, 0)
            self.engine.set_site(site, slipping, rows)  # a fresh run starts where runs start
            self.observation[rows] = self.engine.reset_rows(rows)

    def _finish(self, slot: int) -> int:
        """Close the run in ``slot`` and start the next one there; return the run's index."""
        state = self.slots[slot]
        state.logger.close()
        state.lock.release()
        index = self.runs.index(state.run)
        self.finished_seconds[index] = self.resumed_seconds[index] + time.perf_counter() - state.started
        self._assign(slot)
        return index

    def _mark_finished(self, indices: list[int]) -> None:
        """``wall_clock.json`` (what a study reads as "done") of finished runs, once the shard's
        checkpoint knows them finished."""
        for index in indices:
            run = self.runs[index]
            seconds = self.finished_seconds[index]
            atomic_write_text(
                run.run_dir / "wall_clock.json",
                json.dumps(
                    {"seconds": seconds, "lockstep_slots": self.num_slots, "shard": str(self.shard_dir)}
                ),
            )

    # ------------------------------------------------------------------ the shard's checkpoint
    def save_shard(self) -> Path:
        """Write everything the shard needs to continue exactly (the replay when
        train.save_buffer) to ``<shard_dir>/shard.pt``: the loop's state
        (:func:`~pavrl.training.loop.loop_state`) and which run is in which slot."""
        self.flush_checkpoints()  # (a resumed shard re-queues what it trains again)
        slot_runs = [self.runs.index(s.run) if s is not None else -1 for s in self.slots]
        now = time.perf_counter()
        payload = loop_state(self, self.config.train.save_buffer)
        payload["counters"]["cue_learning_episodes"] = self.cue_learning_episodes
        payload["shard"] = {
            "runs": [str(run.run_dir) for run in self.runs],
            "slot_runs": slot_runs,
            "next_run": self.next_run,
            "finished_seconds": [-1.0 if s is None else s for s in self.finished_seconds],
            "elapsed_seconds": [
                -1.0 if s is None else self.resumed_seconds[self.runs.index(s.run)] + now - s.started
                for s in self.slots
            ],
            "best_scores": [
                -math.inf if s is None or s.checkpoints.best_score is None else s.checkpoints.best_score
                for s in self.slots
            ],
        }
        return save_checkpoint(payload, self.shard_dir / "shard.pt")

    @classmethod
    def resume(cls, runs: list[LockstepRun], shard_dir: str | Path, **kwargs) -> LockstepTrainer:
        """The shard of ``runs`` continued from ``<shard_dir>/shard.pt`` (the same runs, in
        the same order, as when it started)."""
        shard_dir = Path(shard_dir)
        state = load_checkpoint(shard_dir / "shard.pt")
        if "slots" in state:
            raise CheckpointError(
                f"{shard_dir / 'shard.pt'}: written by an earlier pavrl in another layout; "
                "remove the shard folder and its runs' folders to retrain them"
            )
        saved = state["shard"]
        if saved["runs"] != [str(run.run_dir) for run in runs]:
            wanted = [str(run.run_dir) for run in runs]
            raise CheckpointError(
                f"{shard_dir}: the shard was started with runs {saved['runs']}, not {wanted}"
            )
        trainer = cls(runs, slots=len(saved["slot_runs"]), shard_dir=shard_dir, **kwargs)
        restore_loop_state(trainer, state, shard_dir / "shard.pt")
        trainer.cue_learning_episodes.copy_(state["counters"]["cue_learning_episodes"])
        trainer.next_run = int(saved["next_run"])
        trainer.finished_seconds = [None if s < 0 else s for s in saved["finished_seconds"]]
        # Runs the checkpoint knows finished but the kill left unmarked.
        trainer._mark_finished(
            [
                i
                for i, s in enumerate(trainer.finished_seconds)
                if s is not None and not (runs[i].run_dir / "wall_clock.json").exists()
            ]
        )
        for slot, index in enumerate(saved["slot_runs"]):
            if index < 0:
                continue
            trainer.resumed_seconds[index] = saved["elapsed_seconds"][slot]
            run_state = SlotRun(trainer, slot, trainer.runs[index])
            best = saved["best_scores"][slot]
            run_state.checkpoints.best_score = None if best == -math.inf else best
            trainer.slots[slot] = run_state
            run_state.open(resumed=True)
        return trainer

    # ------------------------------------------------------------------ the loop
    def train(self) -> list[Path]:
        """Train every run of the shard; return their run folders. The shard folder's lock,
        and each run folder's while the run has a slot, are held meanwhile. The loop is
        :func:`~pavrl.training.loop.train_loop`."""
        shard_lock = RunLock(self.shard_dir, "lockstep shard").acquire()
        try:
            if self.observation is None:  # a fresh shard (a resumed one has its slots filled)
                for slot in range(self.num_slots):
                    self._assign(slot)
                self.engine.set_site(*scheduled_regime(self.config, 0))  # where the first episodes play
                self.observation = self.engine.reset()["observation"]
                self.save_shard()  # from now on a killed shard resumes
            self._started = self._last_print = self._last_save = time.perf_counter()
            self._steps_done = 0
            self._episodes_at_start = self.episodes_done()[0]
            train_loop(self)
            if self.config.train.progress_seconds:
                end_progress()
        finally:
            for state in self.slots:
                if state is not None:
                    state.lock.release()
            shard_lock.release()
        return [run.run_dir for run in self.runs]

    # The run book's part (pavrl.training.loop.RunBook): K runs, one per slot.
    def running(self) -> bool:
        return bool(self.learner.live.any())

    def count_step(self) -> None:
        self.env_steps += 1
        self._steps_done += 1

    def visit_bonus(self, nxt: TensorDict) -> torch.Tensor | None:
        if self.visits is None:
            return None
        return self.visits.observe(
            nxt["info"], self.episodes, self.learner.live.repeat_interleave(self.envs_per_run)
        )

    def cue_phase(self) -> torch.Tensor:
        return self.episodes < self.cue_learning_episodes

    def logger(self, run: int) -> MetricsLogger | None:
        state = self.slots[run]
        return state.logger if state is not None else None

    def tick(self, tau: torch.Tensor, ended: set[int]) -> None:
        """Checkpoints and evaluations of the runs whose episodes ended (every run's, with
        step budgets); finished runs hand their slot on; the shard's own checkpoint whenever
        a run finished (before the run is marked finished, so that a kill in between never
        loses it) and every ``checkpoint_seconds``; the shard's progress line."""
        if self._step_limits:
            ended = ended | {s for s, state in enumerate(self.slots) if state is not None}
        for slot in sorted(ended):
            state = self.slots[slot]
            state.clock.tick(state.logger, float(tau[slot]))
        finishing = [slot for slot in sorted(ended) if self.slots[slot].finished]
        if finishing or self._evaluations_due():
            self.flush_checkpoints()
        finished = [self._finish(slot) for slot in finishing]
        now = time.perf_counter()
        if finished or now - self._last_save >= self.checkpoint_seconds:
            self.save_shard()
            self._last_save = now
        self._mark_finished(finished)
        progress = self.config.train.progress_seconds
        if progress and now - self._last_print >= progress:
            say_progress(self.status(now))
            self._last_print = now

    def _evaluations_due(self) -> bool:
        """Whether the queued checkpoints are to be evaluated now: every run in a slot has
        one queued (what batches best), or one run has :data:`MAX_QUEUED` (a run far ahead
        of the others waits no longer)."""
        if not self.pending:
            return False
        queued = collections.Counter(p.run.slot for p in self.pending)
        live = [slot for slot, state in enumerate(self.slots) if state is not None]
        return all(queued[slot] for slot in live) or max(queued.values()) >= MAX_QUEUED

    def flush_checkpoints(self) -> None:
        """Evaluate every queued checkpoint in one batched rollout
        (:func:`~pavrl.training.episodes.checkpoint_evaluations`), then write them."""
        if not self.pending:
            return
        pending, self.pending = self.pending, []
        results = checkpoint_evaluations([p.evaluation for p in pending], self.grid_map, self.device)
        for entry, (score, served) in zip(pending, results, strict=True):
            entry.run.write(entry, score, served)

    def episodes_done(self) -> tuple[int, int]:
        """(finished episodes of the shard's runs, the episodes they are to train in all)."""
        planned = sum(run.config.train.episodes for run in self.runs)
        done = sum(
            run.config.train.episodes
            for run, s in zip(self.runs, self.finished_seconds, strict=True)
            if s is not None
        )
        done += sum(min(s.episodes, s.config.train.episodes) for s in self.slots if s is not None)
        return done, planned

    def status(self, now: float) -> str:
        """The shard's progress line: runs, episodes of all its runs, recent success of the
        live ones, env-steps/s, elapsed time and ETA (from this session's episode rate)."""
        finished = sum(s is not None for s in self.finished_seconds)
        live = [s for s in self.slots if s is not None and s.logger is not None and s.logger.recent_count()]
        success = (
            f"success {sum(s.logger.recent_success() for s in live) / len(live):.0%} of the live runs' "
            "last episodes"
            if live
            else "no episode finished yet"
        )
        done, planned = self.episodes_done()
        elapsed = now - self._started
        rate = self._steps_done * self.num_slots * self.envs_per_run / max(elapsed, 1e-9)
        gained = done - self._episodes_at_start
        eta = format_duration((planned - done) * elapsed / gained) if gained > 0 else "?"
        return (
            f"[lockstep {self.num_slots} slots, {self.shard_dir.name}] runs {finished} finished, "
            f"{int(self.learner.live.sum())} live of {len(self.runs)}  episodes {done}/{planned}  {success}  "
            f"{rate:,.0f} env-steps/s  elapsed {format_duration(elapsed)}  ETA {eta}"
        )


def _check_fresh(run: LockstepRun) -> None:
    held = held_by_run(run.run_dir)
    if held:
        raise ConfigError(
            f"{run.run_dir} already holds a run ({'; '.join(held)}; nothing was overwritten); "
            "choose another folder"
        )
