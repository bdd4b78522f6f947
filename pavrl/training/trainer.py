"""The training loop, readable top to bottom: act, step, store, learn cues, update, log, save.

``Trainer(config).train()`` runs a fresh run into ``<runs_dir>/<name>``;
``Trainer.resume(run_dir)`` continues one from its last checkpoint, exactly: networks,
optimizer, cue values, counters, envs mid-episode, the n-step window and the random
streams are all restored (the replay buffer too when it was saved).
"""

from __future__ import annotations

import csv
import sys
import time
from pathlib import Path

import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, ReplayBuffer, TensorDictPrioritizedReplayBuffer

from pavrl.agents.agent import PavlovianAgent, advantage_alpha, temperature
from pavrl.agents.cues import CueAssociation, cue_phase_episodes
from pavrl.agents.novelty import VisitCounts, make_visit_counts
from pavrl.agents.nstep import CUE_COLUMNS, NStepWindow
from pavrl.agents.planning import DynaPlanner
from pavrl.envs.engine import BatchedLocalization
from pavrl.envs.maps import GridMap, expand_map_specs, map_from_spec
from pavrl.training.checkpoint import CheckpointError, CheckpointManager, load_checkpoint
from pavrl.training.config import (
    RESUMABLE_KEYS,
    Config,
    ConfigError,
    config_from_dict,
    flat_options,
    save_config,
    set_dotted,
    to_dict,
)
from pavrl.training.evaluate import check_tables_fit, evaluate_greedy, policy_of
from pavrl.training.memory import check_deep_run_memory
from pavrl.training.metrics import EPISODE_COLUMNS, MetricsLogger
from pavrl.training.runlock import RunLock


def training_maps(config: Config, evaluation_map: GridMap) -> GridMap | list[GridMap]:
    """The maps the training envs play: env.train_maps (one drawn per episode), else env.map."""
    if not config.env.train_maps:
        return evaluation_map
    return [map_from_spec(spec) for spec in expand_map_specs(config.env.train_maps)]


def make_replay(config: Config, device: torch.device) -> ReplayBuffer:
    train = config.train
    storage = LazyTensorStorage(train.buffer_size, device=device)
    if train.prioritized:
        return TensorDictPrioritizedReplayBuffer(
            alpha=0.6, beta=0.4, priority_key="td_error", storage=storage, batch_size=train.batch_size
        )
    return ReplayBuffer(storage=storage, batch_size=train.batch_size)


class Trainer:
    """One training run."""

    def __init__(self, config: Config, run_dir: str | Path | None = None) -> None:
        self.config = config
        train = config.train
        if train.threads:
            torch.set_num_threads(train.threads)
        self.device = torch.device(train.device)
        self.run_dir = Path(run_dir) if run_dir else Path(train.runs_dir) / train.name
        torch.manual_seed(train.seed)
        self.grid_map = map_from_spec(config.env.map)
        self.engine = BatchedLocalization(
            training_maps(config, self.grid_map),
            num_envs=config.env.num_envs,
            device=self.device,
            seed=train.seed,
            config=config.env.task,
        )
        self.generator = torch.Generator(device=self.device).manual_seed(train.seed + 1)
        dqn, pav = config.agent.dqn, config.agent.pavlovian
        self.cues = CueAssociation(
            pav.cues, config.env.num_envs, self.engine.num_agents, dqn.gamma, self.device
        )
        self.cue_learning_episodes = cue_phase_episodes(pav.cues, train.episodes)
        self.visits = make_visit_counts(config, self.engine)
        self._check_memory()
        self._build_learner()
        self.model_accuracy = 0.0  # running mean over updates
        self.checkpoints = CheckpointManager(self.run_dir / "checkpoints", train.keep_checkpoints)
        self.lock = RunLock(self.run_dir)
        # Counters.
        self.episodes = 0
        self.env_steps = 0
        self.wall_clock_s = 0.0  # training seconds of earlier sessions, up to their last checkpoint
        self._session_started = time.perf_counter()
        self.update_credit = 0.0
        self.planning_credit = 0.0
        self.observation: TensorDict | None = None
        self._episode = self._fresh_accumulators()
        self._losses = self._fresh_losses()

    def _check_memory(self) -> None:
        """Refuse a config whose replay buffers and networks cannot fit, before allocating them."""
        check_deep_run_memory(self.config, self.engine)

    def _build_learner(self) -> None:
        """The deep agent, its replay, n-step window and Dyna planner."""
        config, train = self.config, self.config.train
        self.agent = PavlovianAgent.for_engine(self.engine, config.agent).to(self.device)
        self.replay = make_replay(config, self.device)
        dqn, pav = config.agent.dqn, config.agent.pavlovian
        self.window = NStepWindow(dqn.n_step, dqn.gamma, pav.gamma)
        dyna = config.agent.dyna
        self.planner = (
            DynaPlanner(
                dyna.buffer_size,
                self.device,
                dqn.gamma,
                dyna.max_disagreement,
                oracle=self.engine if dyna.model == "oracle" else None,
            )
            if dyna.enabled
            else None
        )
        self.imagined_batch = round(
            train.batch_size * dyna.imagined_fraction / (1.0 - dyna.imagined_fraction)
        )

    # ------------------------------------------------------------------ the loop
    def train(self) -> Path:
        """Train until ``train.episodes`` episodes have finished; return the run folder."""
        cfg = self.config
        logger = self._open_run()
        exploration = cfg.agent.exploration
        use_bias = cfg.agent.pavlovian.weight > 0
        clock = LoopClock(self)
        try:
            step_limit = cfg.train.max_env_steps or float("inf")
            while self.episodes < cfg.train.episodes and self.env_steps < step_limit:
                # 1. Act: softmax over Q plus the Pavlovian bias, at this episode's temperature.
                tau = temperature(self.episodes, exploration.start, exploration.decay, exploration.floor)
                successors = self.agent.successors(self.observation, self.engine) if use_bias else None
                actions = self.agent.act(self.observation, successors, tau, self.generator)
                # The oracle planner imagines from the true state of what was acted on.
                acting_state = (
                    self.engine.state()
                    if self.planner is not None and self.planner.oracle is not None
                    else None
                )
                # 2. Step every env; finished envs restart on their own.
                out = self.engine.step(actions)
                nxt = out["next"]
                self.env_steps += 1
                # 3. Store n-step transitions, their reward with the count bonus when it is on.
                bonus = self.visits.observe(nxt["info"], self.episodes) if self.visits is not None else None
                transitions = self.window.push_outcome(
                    self.observation, actions, nxt, state=acting_state, reward_bonus=bonus
                )
                if transitions is not None:
                    self.replay.extend(transitions)
                # 3b. Dyna: K imagined transitions per real one, into their own buffer.
                if self._planning():
                    dyna = cfg.agent.dyna
                    self.planner.plan(
                        self.agent,
                        self.replay,
                        dyna.planning_steps * cfg.env.num_envs,
                        dyna.depth,
                        tau,
                        self.generator,
                    )
                # 4. Associate cues with what follows them, during the cue phase.
                if self.episodes < self.cue_learning_episodes:
                    cues = nxt["observation", "vector"][..., CUE_COLUMNS]
                    self.cues.observe(cues, nxt["reward", "instrumental"], nxt["done"])
                else:
                    self.cues.freeze()
                # 5. Bookkeeping of finished episodes (with the model's SPE on this real step).
                accumulate(self._episode, nxt, bonus)
                if self.agent.model is not None:
                    spe = self.agent.state_prediction_error(
                        self.observation, actions, nxt["observation", "vector"]
                    )
                    self._episode["spe"] += spe.mean(dim=-1)
                    arbitrator = self.agent.arbitrator
                    if arbitrator is not None:
                        # Reliabilities follow the prediction errors; the MB system enters after warm-up.
                        arbitrator.observe_spe(spe)
                        if self.env_steps >= cfg.agent.arbitration.warmup_steps:
                            arbitrator.activate()
                        arbitrator.step_dynamics()
                for row in self._finished_episodes(nxt, tau):
                    logger.log_episode(row)
                self.observation = out["observation"]
                # 6. Gradient updates, at updates_per_step on average.
                if self.env_steps >= cfg.train.learning_starts and len(self.replay) >= cfg.train.batch_size:
                    self.update_credit += cfg.train.updates_per_step
                    while self.update_credit >= 1.0:
                        self.update_credit -= 1.0
                        self._update()
                    # 6b. Dyna-Q planning backups on imagined transitions alone.
                    if self.planner is not None and len(self.planner.buffer) >= cfg.train.batch_size:
                        self.planning_credit += cfg.agent.dyna.planning_updates
                        while self.planning_credit >= 1.0:
                            self.planning_credit -= 1.0
                            self.agent.planning_update(
                                self.planner.buffer.sample(cfg.train.batch_size), self._advantage_alpha()
                            )
                # 7. Checkpoint (and evaluate) every checkpoint_every episodes and at snapshots;
                # print progress.
                clock.tick(logger, tau)
        finally:
            self._close_run(logger, clock)
        return self.run_dir

    def _open_run(self) -> MetricsLogger:
        """Lock the run folder; create it for a fresh run (never over an existing one); open
        the metrics."""
        self._lock_run()
        if self.observation is None:
            if (self.run_dir / "checkpoints" / "last.pt").exists():
                self.lock.release()
                raise ConfigError(
                    f"{self.run_dir} already holds a run; continue it with --resume {self.run_dir} "
                    "or choose another train.name (nothing was overwritten)"
                )
            self.run_dir.mkdir(parents=True, exist_ok=True)
            save_config(self.config, self.run_dir / "config.yaml")
            self.observation = self.engine.reset()["observation"]
        self._session_started = time.perf_counter()
        try:
            return MetricsLogger(self.run_dir, resume_rows=self.episodes)
        except BaseException:
            self.lock.release()
            raise

    def _lock_run(self) -> None:
        """Hold the run folder's lock (RunLockedError when another process has it)."""
        if not self.lock.held:
            self.lock.acquire()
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

    def _planning(self) -> bool:
        dyna = self.config.agent.dyna
        return (
            self.planner is not None
            and self.env_steps >= dyna.warmup_steps
            and (dyna.model == "oracle" or self.model_accuracy >= dyna.min_accuracy)
            and len(self.replay) >= self.config.train.batch_size
        )

    def _advantage_alpha(self) -> float:
        dqn = self.config.agent.dqn
        return advantage_alpha(dqn.advantage_learning, dqn.advantage_learning_start, self.episodes)

    def _update(self) -> None:
        batch = self.replay.sample()
        imagined = None
        if (
            self.planner is not None
            and self.imagined_batch
            and len(self.planner.buffer) >= self.imagined_batch
        ):
            imagined = self.planner.buffer.sample(self.imagined_batch)
        losses = self.agent.update(batch, self.cues.values(), imagined, self._advantage_alpha())
        if "model_accuracy" in losses:
            self.model_accuracy += 0.05 * (losses["model_accuracy"].item() - self.model_accuracy)
        if self.config.train.prioritized:
            batch.set("td_error", losses["td_error"])
            self.replay.update_tensordict_priority(batch)
        self._losses["instrumental"] += losses["instrumental"].item()
        self._losses["pavlovian"] += losses["pavlovian"].item()
        if "model" in losses:
            self._losses["model"] += losses["model"].item()
            self._losses["model_accuracy"] += losses["model_accuracy"].item()
        self._losses["count"] += 1

    # ------------------------------------------------------------------ episode metrics
    def _arbitration_columns(self) -> dict:
        arbitrator = self.agent.arbitrator
        if arbitrator is None:
            return {"arbitration_weight": "", "chi_mf": "", "chi_mb": "", "p_mb": ""}
        with torch.no_grad():
            return {
                "arbitration_weight": float(arbitrator.weight().mean()),
                "chi_mf": float(arbitrator.chi_mf.mean()),
                "chi_mb": float(arbitrator.chi_mb().mean()),
                "p_mb": float(arbitrator.p_mb.mean()),
            }

    @staticmethod
    def _fresh_losses() -> dict[str, float]:
        return {"instrumental": 0.0, "pavlovian": 0.0, "model": 0.0, "model_accuracy": 0.0, "count": 0}

    def _fresh_accumulators(self) -> dict[str, torch.Tensor]:
        return episode_accumulators(self.config.env.num_envs, self.device)

    def _finished_episodes(self, nxt: TensorDict, tau: float) -> list[dict]:
        done = nxt["done"]
        if not bool(done.any()):
            return []
        rows = []
        cue_values = self.cues.values().tolist()
        has_model = self.agent.model is not None
        updated = self._losses["count"] > 0  # losses are empty for rows without an update
        count = max(1, self._losses["count"])
        for e in done.nonzero().squeeze(-1).tolist():
            self.episodes += 1
            acc = {k: float(v[e]) for k, v in self._episode.items()}
            row = episode_row(
                self.episodes,
                self.env_steps * self.config.env.num_envs,
                nxt,
                e,
                acc,
                tau,
                cue_values,
                self._losses["instrumental"] / count if updated else "",
                self._losses["pavlovian"] / count if updated else "",
            )
            steps = row["episode_steps"]
            row.update(
                {
                    "spe": acc["spe"] / steps if has_model else "",
                    "loss_model": self._losses["model"] / count if has_model and updated else "",
                    "model_accuracy": self._losses["model_accuracy"] / count
                    if has_model and self._losses["count"]
                    else "",
                    "imagined_transitions": self.planner.generated if self.planner is not None else "",
                    **self._arbitration_columns(),
                }
            )
            rows.append(row)
            for v in self._episode.values():
                v[e] = 0.0
        self._losses = self._fresh_losses()
        return rows

    # ------------------------------------------------------------------ checkpoints
    def save(self, logger: MetricsLogger | None = None) -> Path:
        """Checkpoint the whole run, after the evaluation that scores it (logged to evaluations.csv)."""
        score, served_network = checkpoint_evaluation(
            self.agent, self.config, self.grid_map, self.episodes, self.env_steps, self.device, logger
        )
        payload = {
            "config": to_dict(self.config),
            "served_network": served_network,
            "observation_shapes": self.engine.observation_shapes,
            "agent": self.agent.training_state(),
            "cues": self.cues.state_dict(),
            "counters": {
                "episodes": self.episodes,
                "env_steps": self.env_steps,
                "update_credit": self.update_credit,
                "planning_credit": self.planning_credit,
                "model_accuracy": self.model_accuracy,
                "wall_clock_s": self.training_seconds(),
            },
            "rng": {"torch": torch.get_rng_state(), "agent": self.generator.get_state()},
            "engine": self.engine.state_dict(),
            "visits": self.visits.state_dict() if self.visits is not None else None,
            "collector": {
                "observation": self.observation.to_dict(),
                "episode": dict(self._episode),
                "window": self.window.state_dict() if self.window is not None else None,
                "losses": dict(self._losses),
            },
        }
        if self.planner is not None:
            payload["planner"] = self.planner.state_dict()
        if self.config.train.save_buffer and self.replay is not None:
            payload["replay"] = self.replay.state_dict()
            if self.planner is not None:
                payload["imagined_replay"] = self.planner.buffer.state_dict()
        return self.checkpoints.save(payload, self.episodes, score)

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
        if lock.took_over:
            print(f"{run_dir}: took over the lock left by {lock.took_over}, which has ended", file=sys.stderr)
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
        if missing:
            raise CheckpointError(
                f"{state['path']}: cannot resume: the checkpoint lacks {', '.join(map(repr, missing))}"
            )
        where = f"{state['path']} (resumed)"
        try:
            saved = config_from_dict(state["config"], f"{state['path']} (stored config)")
        except ConfigError as error:
            raise CheckpointError(f"{state['path']}: its stored config does not load: {error}") from None
        tree = to_dict(saved)
        for dotted, value in overrides.items():
            set_dotted(tree, dotted, value)
        config = config_from_dict(tree, where)
        check_resumable(saved, config, where)
        trainer = make_trainer(config, run_dir) if cls is Trainer else cls(config, run_dir=run_dir)
        shapes = {k: [int(v) for v in value] for k, value in state["observation_shapes"].items()}
        if shapes != trainer.engine.observation_shapes:
            raise CheckpointError(
                f"{state['path']}: the checkpoint's observations {shapes} do not fit map "
                f"'{trainer.engine.map.name}' {trainer.engine.observation_shapes} (was the map file changed?)"
            )
        check_tables_fit(state["agent"].get("tables", {}).get("successor"), trainer.engine, state["path"])
        try:
            trainer._load_state(state)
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
        config = self.config
        self.agent.load_training_state(state["agent"])
        self.cues.load_state_dict(state["cues"])
        # best.pt stays until a checkpoint scores at least as high (older checkpoints lack
        # the score: their evaluations.csv has it).
        if "best_score" in state:
            self.checkpoints.best_score = state["best_score"]
        else:
            self.checkpoints.best_score = best_logged_score(self.run_dir, state)
        counters = state["counters"]
        self.episodes = int(counters["episodes"])
        self.env_steps = int(counters["env_steps"])
        self.update_credit = float(counters["update_credit"])
        self.planning_credit = float(counters.get("planning_credit", 0.0))
        self.model_accuracy = float(counters.get("model_accuracy", 0.0))
        self.wall_clock_s = float(counters.get("wall_clock_s", 0.0))
        if self.planner is not None and "planner" in state:
            self.planner.load_state_dict(state["planner"])
            if "imagined_replay" in state:
                self.planner.buffer.load_state_dict(state["imagined_replay"])
        torch.set_rng_state(state["rng"]["torch"])
        self.generator.set_state(state["rng"]["agent"])
        self.engine.load_state_dict(state["engine"])
        collector = state["collector"]
        self.observation = TensorDict(collector["observation"], batch_size=[config.env.num_envs]).to(
            self.device
        )
        # Checkpoints of earlier versions lack some sums; they start at zero.
        self._episode.update({k: v.to(self.device) for k, v in collector["episode"].items()})
        restore_visit_counts(self.visits, state, state["path"])
        if self.window is not None:
            self.window.load_state_dict(collector["window"])
        self._losses = dict(collector["losses"])
        if "replay" in state:
            self.replay.load_state_dict(state["replay"])


#: The parts of a checkpoint a resume restores (besides config and agent, which every
#: checkpoint has).
RESUMED_PARTS = ("cues", "counters", "rng", "engine", "collector")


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


def best_logged_score(run_dir: Path, state: dict) -> float | None:
    """The best checkpoint score in ``run_dir``'s evaluations.csv up to checkpoint ``state``
    (the rows of the network each checkpoint served; None without any)."""
    path = run_dir / "evaluations.csv"
    if not path.exists():
        return None
    with path.open(newline="") as handle:
        rows = [r for r in csv.DictReader(handle) if r.get("served") != "0"]
    episodes = int(state["counters"]["episodes"])
    scores = [evaluation_score(r) for r in rows if int(r["episode"]) <= episodes]
    return max(scores, default=None)


def restore_visit_counts(visits: VisitCounts | None, state: dict, source: str | Path) -> None:
    """Load the visit counts of checkpoint ``state`` into ``visits`` (None: no bonus, nothing
    to load); refuse a checkpoint trained without counts."""
    if visits is None:
        return
    if state.get("visits") is None:
        raise CheckpointError(
            f"{source}: trained without agent.exploration.count_bonus; its visit counts are "
            "unknown, so it cannot continue with one"
        )
    visits.load_state_dict(state["visits"])


def episode_accumulators(num_envs: int, device: torch.device) -> dict[str, torch.Tensor]:
    """Per-env sums over the running episode, zeroed at each episode's end."""
    names = ("spe", "instrumental", "cue", "novelty", "collisions", "gps_denied_steps", "nlos_steps")
    return {name: torch.zeros(num_envs, device=device) for name in names}


def accumulate(acc: dict[str, torch.Tensor], nxt: TensorDict, novelty: torch.Tensor | None = None) -> None:
    """Add one batched step's rewards (and count bonus [E, A], when on) and events to the episode sums."""
    acc["instrumental"] += nxt["reward", "instrumental"].sum(-1)
    if novelty is not None:
        acc["novelty"] += novelty.sum(-1)
    acc["cue"] += nxt["reward", "cue"].sum(-1)
    acc["collisions"] += nxt["info", "collision"].sum(-1)
    acc["gps_denied_steps"] += nxt["info", "gps_denied"].sum(-1)
    acc["nlos_steps"] += (~nxt["info", "los"]).sum(-1)


def episode_row(
    episode: int,
    env_steps: int,
    nxt: TensorDict,
    env: int,
    acc: dict[str, float],
    tau: float,
    cue_values: list[float],
    loss_instrumental: float | str,
    loss_pavlovian: float | str,
) -> dict:
    """The metrics.csv row of the episode that env ``env`` of step outcome ``nxt`` just ended
    (model and arbitration columns empty; the caller fills those it has)."""
    success = bool(nxt["terminated"][env])
    steps = int(nxt["info", "steps"][env])
    row = dict.fromkeys(EPISODE_COLUMNS, "")
    row.update(
        {
            "episode": episode,
            "env_steps": env_steps,
            "steps_to_mission": steps if success else "",
            "success": int(success),
            "episode_steps": steps,
            "team_return": acc["instrumental"] + acc["cue"],
            "instrumental_return": acc["instrumental"],
            "cue_return": acc["cue"],
            "novelty_return": acc["novelty"],
            "final_peb_m": float(nxt["info", "peb"][env]),
            "collisions": int(acc["collisions"]),
            "gps_denied_steps": int(acc["gps_denied_steps"]),
            "nlos_steps": int(acc["nlos_steps"]),
            "temperature": tau,
            "loss_instrumental": loss_instrumental,
            "loss_pavlovian": loss_pavlovian,
            "cue_value_gate": cue_values[0],
            "cue_value_gps_denied": cue_values[1],
            "cue_value_nlos": cue_values[2],
        }
    )
    return row


def evaluation_score(report: dict) -> float:
    """A checkpoint evaluation's score (``best.pt`` has the highest): its success rate minus
    0.001 per mean evaluation step (an evaluation report or evaluations.csv row)."""
    return float(report["success_rate"]) - 1e-3 * float(report["mean_steps"])


def checkpoint_evaluation(
    agent: PavlovianAgent,
    config: Config,
    grid_map,
    episodes: int,
    env_steps: int,
    device: torch.device,
    logger: MetricsLogger | None,
) -> tuple[float | None, str]:
    """The evaluation before a checkpoint (logged to evaluations.csv), of the policy of
    ``train.eval_network`` at ``train.eval_temperature`` ("better": of both networks').

    Returns the checkpoint's :func:`evaluation_score` (None without evaluation episodes)
    and the network the checkpoint serves: the configured one, or for "better" the one that
    scored higher (the online one on a tie). Each evaluated network gets a row, ``served`` 1
    on the served one's.
    """
    train = config.train
    if not train.eval_episodes:
        return None, train.eval_network

    def evaluate(policy: PavlovianAgent, pavlovian_weight: float | None = None) -> dict:
        return evaluate_greedy(
            policy,
            grid_map,
            config.env.task,
            train.eval_episodes,
            seed=train.seed + 2,
            device=device,
            pavlovian_weight=pavlovian_weight,
            temperature=train.eval_temperature or None,
        )

    networks = ("online", "target") if train.eval_network == "better" else (train.eval_network,)
    reports = {}
    for network in networks:
        policy = policy_of(agent, network)
        report = evaluate(policy)
        if config.agent.pavlovian.weight > 0:
            # Also without the Pavlovian bias: what the instrumental values alone achieve.
            plain = evaluate(policy, pavlovian_weight=0.0)
            report["success_rate_no_bias"] = plain["success_rate"]
            report["mean_steps_no_bias"] = plain["mean_steps"]
        report["score"] = evaluation_score(report)
        reports[network] = report
    served = max(networks, key=lambda n: reports[n]["score"])  # the first (online) on a tie
    if logger is not None:
        for network, report in reports.items():
            row = {"episode": episodes, "env_steps": env_steps * config.env.num_envs, **report}
            logger.log_evaluation({**row, "network": network, "served": int(network == served)})
    return reports[served]["score"], served


class LoopClock:
    """When a training loop checkpoints, keeps snapshots and prints progress."""

    def __init__(self, trainer: Trainer, progress: bool = True) -> None:
        self.trainer = trainer
        self.progress = progress
        train = trainer.config.train
        self.next_checkpoint = (trainer.episodes // train.checkpoint_every + 1) * train.checkpoint_every
        self.snapshots = sorted(e for e in set(train.snapshot_episodes) if e > trainer.episodes)
        self.started = self.last_print = time.perf_counter()
        self.steps_at_start = trainer.env_steps

    def tick(self, logger: MetricsLogger, tau: float) -> None:
        """After each batched step: checkpoint (with its greedy evaluation) when due."""
        trainer, train = self.trainer, self.trainer.config.train
        due = [e for e in self.snapshots if e <= trainer.episodes]
        if trainer.episodes >= self.next_checkpoint or trainer.episodes >= train.episodes or due:
            path = trainer.save(logger)
            for episodes in due:
                trainer.checkpoints.snapshot(path, episodes)
                self.snapshots.remove(episodes)
            while self.next_checkpoint <= trainer.episodes:
                self.next_checkpoint += train.checkpoint_every
        now = time.perf_counter()
        if self.progress and train.progress_seconds and now - self.last_print >= train.progress_seconds:
            rate = (
                (trainer.env_steps - self.steps_at_start) * trainer.config.env.num_envs / (now - self.started)
            )
            print(
                f"\r[{train.name}] episode {trainer.episodes}/{train.episodes}  "
                f"success(last 50) {logger.recent_success():.0%}  tau {tau:.3f}  {rate:,.0f} env-steps/s",
                end="",
                file=sys.stderr,
                flush=True,
            )
            self.last_print = now

    def close(self) -> None:
        if self.progress and self.trainer.config.train.progress_seconds:
            print(file=sys.stderr)


def make_trainer(config: Config, run_dir: str | Path | None = None) -> Trainer:
    """The trainer of ``config.agent.kind``: :class:`Trainer` (deep) or the tabular one."""
    if config.agent.kind == "tabular":
        from pavrl.training.tabular_trainer import TabularTrainer

        return TabularTrainer(config, run_dir)
    return Trainer(config, run_dir)
