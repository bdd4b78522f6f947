"""Lockstep training: K runs (seeds, and conditions that differ in w_P) in one process.

Every run of a shard lives in a slot. All slots step together: one engine holds the K x E
envs, the K networks are one stacked TensorDict evaluated with ``vmap``
(:class:`pavrl.agents.stacked.StackedAgents`), and replay, cue learning, updates and
target updates are batched over the run axis. What keeps the runs independent:

* every random draw (position noise per env, action sampling and replay indices per run)
  comes from counter-based streams keyed by the run's seed (:mod:`pavrl.streams`), so a
  run draws the same numbers alone and in any slot of any shard;
* each run has its own replay ring, cue association, Adam moments and step counts,
  gradient-norm clip, target network, temperature schedule and update schedule;
* a slot whose run has finished its budget is refilled with the next run of the shard,
  which starts fresh there (its envs reset, its window and buffer empty).

A run trained here writes the usual run folder (config.yaml, metrics.csv,
evaluations.csv, checkpoints/ with evaluations, best.pt, last.pt and snapshots), so
``--evaluate``, :func:`load_agent`, the study aggregation and the plots read it as any
other. Its checkpoints hold the networks, not the optimizer: the shard's own checkpoint
(``<shard_dir>/shard.pt``) is what resumes it.

Lockstep covers every deep condition of the paper, (i) to (iv): the transition model and
Dyna planning (each run imagines from its own replay through its own model, into its own
imagined ring, with its own planning stream, accuracy gate and counters) and arbitration
(each run's reliabilities, P_MB, kappa and b, and its Q_MB in acting). Not the motivational
gate or prioritized replay (:func:`lockstep_unsupported` says why a config is refused).
Runs of a shard must agree on every option except those in :data:`PER_RUN_KEYS`.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import torch
from tensordict import TensorDict

from pavrl.agents.agent import PavlovianAgent, temperature
from pavrl.agents.arbitration import hybrid_q, reliability_mb
from pavrl.agents.model_based import imagined_step
from pavrl.agents.model_free import advantage_alpha
from pavrl.agents.novelty import make_visit_counts
from pavrl.agents.nstep import NStepWindow
from pavrl.agents.pavlovian import CueAssociation, bias_term, cue_phase_episodes, fade_factor, pavlovian_bias
from pavrl.agents.stacked import StackedAgents
from pavrl.envs.engine import CUE_COLUMNS, BatchedLocalization
from pavrl.envs.maps import map_from_spec
from pavrl.files import atomic_write_text
from pavrl.streams import CounterStreams, sample_categorical, stream_key
from pavrl.training.checkpoint import CheckpointError, CheckpointManager, load_checkpoint, save_checkpoint
from pavrl.training.config import Config, ConfigError, flat_options, save_config, to_dict
from pavrl.training.episodes import (
    LoopClock,
    accumulate,
    checkpoint_evaluation,
    end_progress,
    episode_accumulators,
    episode_row,
    format_duration,
    restore_visit_counts,
    say_progress,
    scheduled_regime,
)
from pavrl.training.memory import check_deep_run_memory
from pavrl.training.metrics import MetricsLogger
from pavrl.training.runlock import RunLock
from pavrl.training.trainer import training_maps

#: Options that may differ between the runs of one shard.
PER_RUN_KEYS = (
    "train.name",
    "train.runs_dir",
    "train.seed",
    "train.episodes",
    "train.max_env_steps",
    "train.snapshot_episodes",
    "train.progress_seconds",
    "agent.pavlovian.weight",
)

# Stream purposes (the second part of every stream key).
_ACTIONS, _REPLAY, _NOISE, _PLANNING = 1, 2, 3, 4


def lockstep_unsupported(config: Config) -> str | None:
    """Why ``config`` cannot train in lockstep, or None when it can."""
    agent, train = config.agent, config.train
    reasons = [
        (agent.kind != "deep", f"agent.kind is {agent.kind!r} (lockstep trains the deep agent)"),
        (
            agent.dyna.enabled and agent.dyna.model == "oracle",
            "agent.dyna.model is 'oracle' (the exact simulator needs each env's true state in replay)",
        ),
        (
            agent.dyna.enabled and agent.dyna.buffer_size < agent.dyna.planning_steps * config.env.num_envs,
            "agent.dyna.buffer_size is below agent.dyna.planning_steps x env.num_envs",
        ),
        (agent.motivation.enabled, "agent.motivation.enabled"),
        (train.prioritized, "train.prioritized (per-run priority trees are not batched)"),
        (train.buffer_size < config.env.num_envs, "train.buffer_size is below env.num_envs"),
    ]
    found = [why for bad, why in reasons if bad]
    return "; ".join(found) if found else None


def per_run_encoder(config: Config, device: torch.device) -> bool:
    """Whether lockstep evaluates the encoders one run at a time (``train.lockstep_encoder``;
    "auto": a convolutional encoder on the CPU)."""
    train = config.train
    if train.lockstep_encoder == "auto":
        return device.type == "cpu" and config.agent.network.encoder == "conv"
    return train.lockstep_encoder == "per_run"


def lockstep_signature(config: Config) -> tuple:
    """What runs of one shard must share: every option but :data:`PER_RUN_KEYS`."""
    flat = flat_options(config)
    return tuple(sorted((k, repr(v)) for k, v in flat.items() if k not in PER_RUN_KEYS))


@dataclass
class LockstepRun:
    """One run of a shard: its config and its run folder."""

    config: Config
    run_dir: Path


class RunReplay:
    """One uniform replay ring per run: TensorDict [K, capacity], each run's own length.

    torchrl's samplers draw from torch's one global stream over the whole storage; here
    run k samples only its own transitions, with indices from its own stream.
    """

    def __init__(self, runs: int, capacity: int, device: torch.device) -> None:
        self.capacity = capacity
        self.device = device
        self.storage: TensorDict | None = None
        self.length = torch.zeros(runs, dtype=torch.long, device=device)
        self.cursor = torch.zeros(runs, dtype=torch.long, device=device)

    def extend(self, transitions: TensorDict, valid: torch.Tensor, runs: torch.Tensor | None = None) -> None:
        """Write the ``transitions`` [R, N] of ``runs`` (indices [R]; None: all K) that bool mask
        ``valid`` marks, in order: all of a run's where ``valid`` [R] is true, or each one
        marked in ``valid`` [R, N] (at most ``capacity`` a run at once)."""
        count = transitions.batch_size[1]
        if self.storage is None:
            first = torch.zeros_like(transitions[:1, :1])
            self.storage = first.expand(self.length.numel(), self.capacity).clone()
        if runs is None:
            runs = torch.arange(self.length.numel(), device=self.device)
        valid = valid.view(len(runs), -1).expand(len(runs), count)
        rows, columns = valid.nonzero(as_tuple=True)
        if rows.numel():
            order = valid.long().cumsum(1) - 1  # each kept transition's place in its run's batch
            positions = (self.cursor[runs[rows]] + order[rows, columns]) % self.capacity
            self.storage[runs[rows], positions] = transitions[rows, columns]
        step = valid.long().sum(1)
        self.cursor[runs] = (self.cursor[runs] + step) % self.capacity
        self.length[runs] = (self.length[runs] + step).clamp(max=self.capacity)

    def sample(self, uniform: torch.Tensor, runs: torch.Tensor | None = None) -> TensorDict:
        """Batches [R, B] at indices floor(uniform [R, B] * length) of the rings of ``runs``
        (indices [R]; None: all K)."""
        if runs is None:
            runs = torch.arange(self.length.numel(), device=self.device)
        index = (uniform * self.length[runs, None]).long().clamp_(max=self.capacity - 1)
        return self.storage[runs[:, None], index]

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
            self.storage = TensorDict(storage, batch_size=self.length.shape + (self.capacity,))
        self.length.copy_(state["length"])
        self.cursor.copy_(state["cursor"])


class _SlotRun:
    """What LoopClock and the checkpoint code need of one run in a slot."""

    def __init__(self, shard: LockstepTrainer, slot: int, run: LockstepRun) -> None:
        self.shard, self.slot, self.run = shard, slot, run
        self.config = run.config
        self.run_dir = run.run_dir
        self.started = time.perf_counter()
        self.checkpoints = CheckpointManager(run.run_dir / "checkpoints", run.config.train.keep_checkpoints)
        self.cue_learning_episodes = cue_phase_episodes(
            run.config.agent.pavlovian.cues, run.config.train.episodes
        )
        # The run's own copy of the networks, for greedy evaluation and checkpoints.
        self.agent = shard.fresh_agent(run.config)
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
        return int(self.shard.slot_steps[self.slot])

    @property
    def finished(self) -> bool:
        train = self.config.train
        return self.episodes >= train.episodes or (
            train.max_env_steps > 0 and self.env_steps >= train.max_env_steps
        )

    def save(self, logger: MetricsLogger | None = None) -> Path:
        shard = self.shard
        shard.stacked.export(self.slot, self.agent)
        score, served_network = checkpoint_evaluation(
            self.agent, self.config, shard.grid_map, self.episodes, self.env_steps, shard.device, logger
        )
        payload = {
            "config": to_dict(self.config),
            "served_network": served_network,
            "observation_shapes": shard.observation_shapes,
            "agent": {
                "network": self.agent.network.state_dict(),
                "target_network": self.agent.target_network.state_dict(),
                "updates": int(shard.stacked.updates[self.slot]),
            }
            | ({"model": self.agent.model.state_dict()} if self.agent.model is not None else {})
            | (
                {"arbitrator": self.agent.arbitrator.state_dict()}
                if self.agent.arbitrator is not None
                else {}
            ),
            "cues": {"values": shard.cues.values()[self.slot].clone()},
            "counters": {"episodes": self.episodes, "env_steps": self.env_steps},
            "lockstep": {"shard": str(shard.shard_dir), "slot": self.slot},
        }
        return self.checkpoints.save(payload, self.episodes, score)


class LockstepTrainer:
    """Train ``runs`` in ``slots`` lockstep slots (default: all at once) into their folders.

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
        self.num_slots = min(slots or len(runs), len(runs))
        self.shard_dir = Path(shard_dir) if shard_dir else runs[0].run_dir.parent / "shard"
        self.checkpoint_seconds = checkpoint_seconds
        if base.train.threads:
            torch.set_num_threads(base.train.threads)
        self.device = torch.device(base.train.device)
        k, e = self.num_slots, base.env.num_envs
        self.envs_per_run = e
        self.grid_map = map_from_spec(base.env.map)
        self.noise = CounterStreams(torch.zeros(k * e, dtype=torch.long, device=self.device))
        self.engine = BatchedLocalization(
            training_maps(base, self.grid_map),
            num_envs=k * e,
            device=self.device,
            config=base.env.task,
            noise_streams=self.noise,
        )
        self.observation_shapes = self.engine.observation_shapes
        check_deep_run_memory(base, self.engine, runs=k)
        self.action_streams = CounterStreams(torch.zeros(k, dtype=torch.long, device=self.device))
        self.replay_streams = CounterStreams(torch.zeros(k, dtype=torch.long, device=self.device))
        dqn, pav = base.agent.dqn, base.agent.pavlovian
        self.cues = CueAssociation(
            pav.cues, k * e, self.engine.num_agents, dqn.gamma, self.device, num_runs=k
        )
        self.window = NStepWindow(dqn.n_step, dqn.gamma, pav.gamma)
        self.replay = RunReplay(k, base.train.buffer_size, self.device)
        self.visits = make_visit_counts(base, self.engine, runs=k)
        dyna = base.agent.dyna
        self.has_model = base.agent.model.enabled
        self.imagined = RunReplay(k, dyna.buffer_size, self.device) if dyna.enabled else None
        self.planning_streams = CounterStreams(torch.zeros(k, dtype=torch.long, device=self.device))
        self.imagined_batch = round(
            base.train.batch_size * dyna.imagined_fraction / (1.0 - dyna.imagined_fraction)
        )
        # The template carries the architecture and the update rule; slots get their runs'
        # own initial networks when the runs start.
        self.template = self.fresh_agent(base)
        self.stacked = StackedAgents(
            self.template, [self.template] * k, per_run_encoder=per_run_encoder(base, self.device)
        )
        self.slots: list[_SlotRun | None] = [None] * k
        self.next_run = 0
        zeros = lambda dtype=torch.float32: torch.zeros(k, dtype=dtype, device=self.device)  # noqa: E731
        self.pavlovian_weight = zeros()
        self.episode_budget = zeros(torch.long)  # each run's train.episodes
        self.slot_steps = zeros(torch.long)
        self.episodes = zeros(torch.long)
        self.cue_learning_episodes = zeros(torch.long)
        self.update_credit = zeros(torch.float64)
        self.live = zeros(torch.bool)
        # Dyna's, per run: the model's running move-outcome accuracy (the planning gate), the
        # planning-backup credit and the imagined transitions kept and dropped.
        self.model_accuracy = zeros(torch.float64)
        self.planning_credit = zeros(torch.float64)
        self.imagined_generated = zeros(torch.long)
        self.imagined_dropped = zeros(torch.long)
        self.loss_sums = {
            "instrumental": zeros(),
            "pavlovian": zeros(),
            "model": zeros(),
            "model_accuracy": zeros(),
            "count": zeros(),
        }
        self._episode = episode_accumulators(k * e, self.device)
        self.observation: TensorDict | None = None
        # Wall-clock of each run: before this session (resumed) and in total once finished.
        self.resumed_seconds = [0.0] * len(runs)
        self.finished_seconds: list[float | None] = [None] * len(runs)

    def fresh_agent(self, config: Config) -> PavlovianAgent:
        """A run's initial networks (seeded by its train.seed), without optimizer."""
        torch.manual_seed(config.train.seed)
        return PavlovianAgent.for_engine(self.engine, config.agent, for_inference=True).to(self.device)

    # ------------------------------------------------------------------ slots
    def _env_rows(self, slot: int) -> torch.Tensor:
        e = self.envs_per_run
        return torch.arange(slot * e, (slot + 1) * e, device=self.device)

    def _assign(self, slot: int) -> None:
        """Start the next run of the shard in ``slot`` (or leave it idle when none is left)."""
        if self.next_run >= len(self.runs):
            self.slots[slot] = None
            self.live[slot] = False
            return
        run = self.runs[self.next_run]
        self.next_run += 1
        state = _SlotRun(self, slot, run)
        state.lock.acquire()
        try:
            _check_fresh(run)
        except ConfigError:
            state.lock.release()
            raise
        self.stacked.assign(slot, state.agent)
        seed = run.config.train.seed
        self.action_streams.assign(torch.tensor([slot]), torch.tensor([stream_key(seed, _ACTIONS)]))
        self.replay_streams.assign(torch.tensor([slot]), torch.tensor([stream_key(seed, _REPLAY)]))
        self.planning_streams.assign(torch.tensor([slot]), torch.tensor([stream_key(seed, _PLANNING)]))
        rows = self._env_rows(slot)
        self.noise.assign(rows, torch.tensor([stream_key(seed, _NOISE, e) for e in range(len(rows))]))
        mask = torch.zeros(self.num_slots, dtype=torch.bool, device=self.device)
        mask[slot] = True
        self.cues.restart(mask)
        self.replay.clear(slot)
        if self.imagined is not None:
            self.imagined.clear(slot)
        if self.visits is not None:
            self.visits.restart(slot)
        self.pavlovian_weight[slot] = run.config.agent.pavlovian.weight
        self.episode_budget[slot] = run.config.train.episodes
        self.slot_steps[slot] = 0
        self.episodes[slot] = 0
        self.cue_learning_episodes[slot] = state.cue_learning_episodes
        self.update_credit[slot] = 0.0
        for value in (
            self.model_accuracy,
            self.planning_credit,
            self.imagined_generated,
            self.imagined_dropped,
        ):
            value[slot] = 0
        self.live[slot] = True
        for value in self.loss_sums.values():
            value[slot] = 0.0
        for value in self._episode.values():
            value[rows] = 0.0
        run.run_dir.mkdir(parents=True, exist_ok=True)
        save_config(run.config, run.run_dir / "config.yaml")
        state.logger = MetricsLogger(run.run_dir)
        state.clock = LoopClock(state, progress=False)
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
        train.save_buffer) to ``<shard_dir>/shard.pt``."""
        slot_runs = [self.runs.index(s.run) if s is not None else -1 for s in self.slots]
        now = time.perf_counter()
        payload = {
            "config": to_dict(self.config),
            "observation_shapes": self.observation_shapes,
            "agent": self.stacked.state_dict(),
            "shard": {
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
            },
            "slots": {
                "pavlovian_weight": self.pavlovian_weight,
                "episode_budget": self.episode_budget,
                "slot_steps": self.slot_steps,
                "episodes": self.episodes,
                "cue_learning_episodes": self.cue_learning_episodes,
                "update_credit": self.update_credit,
                "model_accuracy": self.model_accuracy,
                "planning_credit": self.planning_credit,
                "imagined_generated": self.imagined_generated,
                "imagined_dropped": self.imagined_dropped,
                "live": self.live,
                "loss_sums": dict(self.loss_sums),
                "episode": dict(self._episode),
            },
            "cues": self.cues.state_dict(),
            "engine": self.engine.state_dict(),
            "visits": self.visits.state_dict() if self.visits is not None else None,
            "streams": {
                "actions": self.action_streams.state_dict(),
                "replay": self.replay_streams.state_dict(),
                "planning": self.planning_streams.state_dict(),
            },
            "collector": {"observation": self.observation.to_dict(), "window": self.window.state_dict()},
        }
        if self.config.train.save_buffer:
            payload["replay"] = self.replay.state_dict()
            if self.imagined is not None:
                payload["imagined_replay"] = self.imagined.state_dict()
        return save_checkpoint(payload, self.shard_dir / "shard.pt")

    @classmethod
    def resume(cls, runs: list[LockstepRun], shard_dir: str | Path, **kwargs) -> LockstepTrainer:
        """The shard of ``runs`` continued from ``<shard_dir>/shard.pt`` (the same runs, in
        the same order, as when it started)."""
        shard_dir = Path(shard_dir)
        state = load_checkpoint(shard_dir / "shard.pt")
        saved = state["shard"]
        if saved["runs"] != [str(run.run_dir) for run in runs]:
            wanted = [str(run.run_dir) for run in runs]
            raise CheckpointError(
                f"{shard_dir}: the shard was started with runs {saved['runs']}, not {wanted}"
            )
        trainer = cls(runs, slots=len(saved["slot_runs"]), shard_dir=shard_dir, **kwargs)
        trainer.stacked.load_state_dict(state["agent"])
        for key, value in state["slots"].items():
            target = getattr(trainer, key if key not in ("episode",) else "_episode")
            if isinstance(target, dict):
                for name, tensor in value.items():
                    target[name].copy_(tensor)
            else:
                target.copy_(value)
        trainer.cues.load_state_dict(state["cues"])
        trainer.engine.load_state_dict(state["engine"])
        restore_visit_counts(trainer.visits, state, shard_dir)
        trainer.action_streams.load_state_dict(state["streams"]["actions"])
        trainer.replay_streams.load_state_dict(state["streams"]["replay"])
        trainer.planning_streams.load_state_dict(state["streams"]["planning"])
        observation = state["collector"]["observation"]
        trainer.observation = TensorDict(observation, batch_size=[trainer.engine.num_envs]).to(trainer.device)
        trainer.window.load_state_dict(state["collector"]["window"])
        if "replay" in state:
            trainer.replay.load_state_dict(state["replay"])
        if "imagined_replay" in state:
            trainer.imagined.load_state_dict(state["imagined_replay"])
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
            run_state = _SlotRun(trainer, slot, runs[index])
            run_state.lock.acquire()
            best = saved["best_scores"][slot]
            run_state.checkpoints.best_score = None if best == -math.inf else best
            run_state.logger = MetricsLogger(run_state.run_dir, resume_rows=run_state.episodes)
            run_state.clock = LoopClock(run_state, progress=False)
            trainer.slots[slot] = run_state
        return trainer

    # ------------------------------------------------------------------ the loop
    def train(self) -> list[Path]:
        """Train every run of the shard; return their run folders. The shard folder's lock,
        and each run folder's while the run has a slot, are held meanwhile."""
        shard_lock = RunLock(self.shard_dir, "lockstep shard").acquire()
        try:
            return self._train()
        finally:
            for state in self.slots:
                if state is not None:
                    state.lock.release()
            shard_lock.release()

    def _train(self) -> list[Path]:
        cfg = self.config
        k, e = self.num_slots, self.envs_per_run
        exploration, pav = cfg.agent.exploration, cfg.agent.pavlovian
        n_step = cfg.agent.dqn.n_step
        step_limits = any(run.config.train.max_env_steps for run in self.runs)
        if self.observation is None:  # a fresh shard (a resumed one has its slots filled)
            for slot in range(k):
                self._assign(slot)
            self.engine.set_site(*scheduled_regime(cfg, 0))  # where the first episodes play
            self.observation = self.engine.reset()["observation"]
            self.save_shard()  # from now on a killed shard resumes
        started = last_print = last_save = time.perf_counter()
        steps_done = 0
        while bool(self.live.any()):
            # 1. Act: each run's softmax over Q (Q_hyb with arbitration) + w_P B_P at its own
            # temperature.
            tau = temperature(self.episodes, exploration.start, exploration.decay, exploration.floor)
            observation = self.observation.reshape(k, e)
            q_mf, latent = self.stacked.q_and_latent(observation)
            q = q_mf
            w = self.stacked.arbitration_weights() if self.stacked.has_arbitrator else None
            if w is not None:  # Q_MB only for the runs whose w is above 0
                mixing = (self.live & (w > 0).any(dim=-1)).nonzero().squeeze(-1)
                if mixing.numel():
                    q_mb = self.stacked.model_based_q(observation[mixing], mixing)
                    q = q.index_copy(0, mixing, hybrid_q(q_mb, q[mixing], w[mixing].unsqueeze(1)))
            preference = q
            # V_P at the 5 x A successors of every env (most of acting's cost), only for the
            # runs whose w_P is not 0: the learned model's once a run's arbitration trusts it
            # (w > 0.5 on average), the engine's known kinematics before.
            biased = (self.live & (self.pavlovian_weight > 0)).nonzero().squeeze(-1)
            if biased.numel():
                successors = self.engine.successor_observations()
                successors = successors.reshape(k, e, *successors.batch_size[1:])[biased]
                if w is not None:
                    trusting = w[biased].mean(dim=-1) > 0.5
                    if bool(trusting.any()):
                        modelled = biased[trusting]
                        successors[trusting] = self.stacked.model_successors(observation[modelled], modelled)
                values = self.stacked.pavlovian_values(successors, biased)  # [R, E, 5, A]
                fade = fade_factor(pav, self.episodes[biased], self.episode_budget[biased])
                weight = self.pavlovian_weight[biased] * fade
                bias = bias_term(pavlovian_bias(values), q[biased], weight.view(-1, 1, 1, 1), pav.bias_limit)
                preference = preference.index_add(0, biased, bias)
            probs = torch.softmax(preference / tau.view(k, 1, 1, 1), dim=-1)
            uniform = self.action_streams.uniform((e, self.engine.num_agents))
            actions = sample_categorical(probs, uniform).view(k * e, -1)
            # 2. Step every env of every run.
            out = self.engine.step(actions)
            nxt = out["next"]
            self.slot_steps += 1
            steps_done += 1
            # 3. Store n-step transitions of the runs whose window holds only their own steps
            # (their reward with each run's count bonus when it is on).
            bonus = (
                self.visits.observe(nxt["info"], self.episodes, self.live.repeat_interleave(e))
                if self.visits is not None
                else None
            )
            transitions = self.window.push_outcome(self.observation, actions, nxt, reward_bonus=bonus)
            if transitions is not None:
                self.replay.extend(transitions.reshape(k, e), self.live & (self.slot_steps >= n_step))
            # Dyna: the runs whose model is accurate enough imagine from their own replay.
            if self.imagined is not None:
                self._plan(tau)
            if self.has_model:  # the model's SPE of the real step (metrics' spe), on the acting latent
                next_vector = nxt["observation", "vector"].reshape(
                    k, e, *nxt["observation", "vector"].shape[1:]
                )
                spe = self.stacked.state_prediction_error(
                    observation, actions.view(k, e, -1), next_vector, latent
                )
                self._episode["spe"] += spe.mean(dim=-1).view(k * e)
                if self.stacked.has_arbitrator:  # reliabilities follow the prediction errors
                    self.stacked.observe_step(spe, self.slot_steps, self.live)
            # 4. Cue association, in each run's cue phase.
            self.cues.freeze(~(self.live & (self.episodes < self.cue_learning_episodes)))
            cues = nxt["observation", "vector"][..., CUE_COLUMNS]
            values = q_mf.amax(-1).view(k * e, -1) if self.cues.state_baseline else None  # V(s) acted on
            self.cues.observe(cues, nxt["reward", "instrumental"], nxt["done"], values)
            # 5. Episode bookkeeping, per run.
            accumulate(self._episode, nxt, bonus)
            ended = self._log_finished_episodes(nxt, tau)
            if cfg.env.target_switch_episodes:  # the nonstationary regime, each run's own
                site, slipping = scheduled_regime(cfg, self.episodes)
                self.engine.set_site(site.repeat_interleave(e), slipping.repeat_interleave(e))
            self.observation = out["observation"]
            # 6. Gradient updates of the runs due one.
            eligible = (
                self.live
                & (self.slot_steps >= cfg.train.learning_starts)
                & (self.replay.length >= cfg.train.batch_size)
            )
            _spend(self.update_credit, eligible.double() * cfg.train.updates_per_step, self._update)
            # Dyna-Q's planning backups on imagined batches alone (agent.dyna.planning_updates).
            if self.imagined is not None and cfg.agent.dyna.planning_updates > 0:
                ready = eligible & (self.imagined.length >= cfg.train.batch_size)
                earned = ready.double() * cfg.agent.dyna.planning_updates
                _spend(self.planning_credit, earned, self._planning_update)
            # 7. Checkpoints and evaluations per run; finished runs hand their slot on.
            if step_limits:
                ended |= {s for s, state in enumerate(self.slots) if state is not None}
            finished = []
            for slot in sorted(ended):
                state = self.slots[slot]
                state.clock.tick(state.logger, float(tau[slot]))
                if state.finished:
                    finished.append(self._finish(slot))
            # 8. The shard's own checkpoint: whenever a run finished (before the run is marked
            # finished, so that a kill in between never loses it), and every so often.
            now = time.perf_counter()
            if finished or now - last_save >= self.checkpoint_seconds:
                self.save_shard()
                last_save = now
            self._mark_finished(finished)
            progress = cfg.train.progress_seconds
            if progress and now - last_print >= progress:
                done = sum(s is not None for s in self.finished_seconds)
                rate = steps_done * k * e / (now - started)
                say_progress(
                    f"[lockstep {k} slots, {self.shard_dir.name}] runs started {self.next_run}/"
                    f"{len(self.runs)}  live {int(self.live.sum())}  finished {done}  "
                    f"{rate:,.0f} env-steps/s  elapsed {format_duration(now - started)}"
                )
                last_print = now
        if cfg.train.progress_seconds:
            end_progress()
        return [run.run_dir for run in self.runs]

    def _advantage_alpha(self) -> torch.Tensor | None:
        """Each run's advantage-learning alpha [K] by its own episode count (runs of a shard
        start at different times); None without advantage learning."""
        dqn = self.config.agent.dqn
        if dqn.advantage_learning <= 0:
            return None
        return advantage_alpha(dqn.advantage_learning, dqn.advantage_learning_start, self.episodes)

    def _draw(self, ring: RunReplay, runs: torch.Tensor, size: int) -> TensorDict:
        """Batches [K, size] from ``ring``: the draws of the bool mask ``runs`` [K] from their
        replay streams (a run's stream advances with its own draws alone), index 0 elsewhere."""
        due = runs.nonzero().squeeze(-1)
        uniform = torch.zeros(self.num_slots, size, dtype=torch.float64, device=self.device)
        uniform[due] = self.replay_streams.uniform((size,), due)
        return ring.sample(uniform)

    def _update(self, active: torch.Tensor) -> None:
        batch_size = self.config.train.batch_size
        batch = self._draw(self.replay, active, batch_size)
        imagined = weight = None
        if self.imagined is not None and self.imagined_batch:
            has = self.imagined.length >= self.imagined_batch
            if bool((active & has).any()):  # runs without imagined data yet get a placeholder
                imagined = self._draw(self.imagined, active & has, self.imagined_batch)
                weight = has.float()
        losses = self.stacked.update(
            batch, self.cues.values(), active, self._advantage_alpha(), imagined, weight
        )
        on = active.float()
        for key, value in losses.items():
            if key in self.loss_sums:
                self.loss_sums[key] += value * on
        self.loss_sums["count"] += on
        if "model_accuracy" in losses:  # the planning gate's running mean, over each run's updates
            self.model_accuracy += (
                0.05 * (losses["model_accuracy"].double() - self.model_accuracy) * active.double()
            )

    def _planning_update(self, active: torch.Tensor) -> None:
        imagined = self._draw(self.imagined, active, self.config.train.batch_size)
        self.stacked.planning_update(imagined, active, self._advantage_alpha())

    @torch.no_grad()
    def _plan(self, tau: torch.Tensor) -> None:
        """Dyna's imagined rollouts (agent.dyna.planning_steps x env.num_envs of
        agent.dyna.depth steps per real step) of the runs due them: live, past the warm-up,
        with an accurate enough model and a batch of real data. Each branches from its own
        replay, acts with its own model-free softmax at its temperature, steps through one
        member of its own ensemble (drawn per step) and keeps what its members agree on."""
        cfg, dyna = self.config, self.config.agent.dyna
        due = (
            self.live
            & (self.slot_steps >= dyna.warmup_steps)
            & (self.model_accuracy >= dyna.min_accuracy)
            & (self.replay.length >= cfg.train.batch_size)
        )
        runs = due.nonzero().squeeze(-1)
        if not runs.numel():
            return
        count, agents = dyna.planning_steps * self.envs_per_run, self.engine.num_agents
        starts = self.replay.sample(self.planning_streams.uniform((count,), runs), runs)
        observation = starts["observation"]  # [R, N]
        alive = torch.ones(len(runs), count, dtype=torch.bool, device=self.device)
        members = cfg.agent.model.members
        for _ in range(dyna.depth):
            q, latent = self.stacked.q_and_latent(observation, runs)
            probs = torch.softmax(q / tau[runs].view(-1, 1, 1, 1), dim=-1)
            action = sample_categorical(probs, self.planning_streams.uniform((count, agents), runs))
            member = (self.planning_streams.uniform((1,), runs)[:, 0] * members).long()
            outcome = self.stacked.predict(observation, action, latent, runs)  # [R, M, N, ...]
            reward, next_observation, terminated, keep = imagined_step(
                outcome,
                (torch.arange(len(runs), device=self.device), member),
                observation["patch"],
                dyna.max_disagreement,
            )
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
            # Rollouts go on where they have not terminated; a run whose rollouts all have
            # stops drawing (its streams advance as they would alone).
            alive = alive & ~terminated
            going = alive.any(dim=1)
            if not bool(going.any()):
                break
            runs, alive, observation = runs[going], alive[going], next_observation[going]

    def _arbitration_columns(self) -> list[dict]:
        """Each slot's metrics.csv arbitration columns: w, chi_MF, chi_MB and P_MB, means over
        agents (none without arbitration)."""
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

    def _log_finished_episodes(self, nxt: TensorDict, tau: torch.Tensor) -> set[int]:
        """Write the metrics rows of the episodes that just ended; return their slots."""
        done = nxt["done"]
        if not bool(done.any()):
            return set()
        e = self.envs_per_run
        cue_values = self.cues.values().tolist()
        sums = {key: value.tolist() for key, value in self.loss_sums.items()}
        generated = self.imagined_generated.tolist()
        arbitration = self._arbitration_columns()
        ended_slots = set()
        for env in done.nonzero().squeeze(-1).tolist():
            slot = env // e
            state = self.slots[slot]
            if state is None:
                continue
            self.episodes[slot] += 1
            count = sums["count"][slot]
            acc = {key: float(value[env]) for key, value in self._episode.items()}
            row = episode_row(
                state.episodes,
                state.env_steps * e,
                nxt,
                env,
                acc,
                float(tau[slot]),
                cue_values[slot],
            )
            row["loss_instrumental"] = sums["instrumental"][slot] / count if count else ""
            row["loss_pavlovian"] = sums["pavlovian"][slot] / count if count else ""
            if self.has_model:
                row["loss_model"] = sums["model"][slot] / count if count else ""
                row["model_accuracy"] = sums["model_accuracy"][slot] / count if count else ""
                row["spe"] = acc["spe"] / row["episode_steps"]
            if self.imagined is not None:
                row["imagined_transitions"] = generated[slot]
            row.update(arbitration[slot])
            state.logger.log_episode(row)
            ended_slots.add(slot)
        for value in self._episode.values():
            value[done] = 0.0
        for slot in ended_slots:
            for value in self.loss_sums.values():
                value[slot] = 0.0
        return ended_slots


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


def _check_fresh(run: LockstepRun) -> None:
    if (run.run_dir / "checkpoints" / "last.pt").exists():
        raise ConfigError(
            f"{run.run_dir} already holds a run (nothing was overwritten); choose another folder"
        )
