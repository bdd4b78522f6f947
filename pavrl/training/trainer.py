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
from pavrl.training.config import Config, ConfigError, config_from_dict, save_config, to_dict
from pavrl.training.evaluate import evaluate_greedy, policy_of
from pavrl.training.metrics import EPISODE_COLUMNS, MetricsLogger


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
        self._build_learner()
        self.model_accuracy = 0.0  # running mean over updates
        self.checkpoints = CheckpointManager(self.run_dir / "checkpoints", train.keep_checkpoints)
        # Counters.
        self.episodes = 0
        self.env_steps = 0
        self.update_credit = 0.0
        self.planning_credit = 0.0
        self.observation: TensorDict | None = None
        self._episode = self._fresh_accumulators()
        self._losses = self._fresh_losses()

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
            logger.close()
            clock.close()
        return self.run_dir

    def _open_run(self) -> MetricsLogger:
        """Create the run folder of a fresh run (never over an existing one); open the metrics."""
        if self.observation is None:
            if (self.run_dir / "checkpoints" / "last.pt").exists():
                raise ConfigError(
                    f"{self.run_dir} already holds a run; continue it with --resume {self.run_dir} "
                    "or choose another train.name (nothing was overwritten)"
                )
            self.run_dir.mkdir(parents=True, exist_ok=True)
            save_config(self.config, self.run_dir / "config.yaml")
            self.observation = self.engine.reset()["observation"]
        return MetricsLogger(self.run_dir, resume_rows=self.episodes)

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
        """Continue the run in ``run_dir`` from its last checkpoint (``overrides``: e.g. a longer budget)."""
        run_dir = Path(run_dir)
        state = load_checkpoint(run_dir)
        if "lockstep" in state:
            raise CheckpointError(
                f"{state['path']}: this run was trained in lockstep (shard {state['lockstep']['shard']}); "
                "its checkpoints hold the networks for evaluation, not the optimizer: continue it by "
                "rerunning its study, which resumes the shard"
            )
        tree = state["config"]
        for dotted, value in (overrides or {}).items():
            node = tree
            *parents, leaf = dotted.split(".")
            for part in parents:
                node = node.setdefault(part, {})
            node[leaf] = value
        config = config_from_dict(tree, f"{state['path']} (resumed)")
        trainer = make_trainer(config, run_dir) if cls is Trainer else cls(config, run_dir=run_dir)
        trainer.agent.load_training_state(state["agent"])
        trainer.cues.load_state_dict(state["cues"])
        # best.pt stays until a checkpoint scores at least as high (older checkpoints lack
        # the score: their evaluations.csv has it).
        if "best_score" in state:
            trainer.checkpoints.best_score = state["best_score"]
        else:
            trainer.checkpoints.best_score = best_logged_score(run_dir, state)
        counters = state["counters"]
        trainer.episodes = int(counters["episodes"])
        trainer.env_steps = int(counters["env_steps"])
        trainer.update_credit = float(counters["update_credit"])
        trainer.planning_credit = float(counters.get("planning_credit", 0.0))
        trainer.model_accuracy = float(counters.get("model_accuracy", 0.0))
        if trainer.planner is not None and "planner" in state:
            trainer.planner.load_state_dict(state["planner"])
            if "imagined_replay" in state:
                trainer.planner.buffer.load_state_dict(state["imagined_replay"])
        torch.set_rng_state(state["rng"]["torch"])
        trainer.generator.set_state(state["rng"]["agent"])
        trainer.engine.load_state_dict(state["engine"])
        collector = state["collector"]
        trainer.observation = TensorDict(collector["observation"], batch_size=[config.env.num_envs]).to(
            trainer.device
        )
        # Checkpoints of earlier versions lack some sums; they start at zero.
        trainer._episode.update({k: v.to(trainer.device) for k, v in collector["episode"].items()})
        restore_visit_counts(trainer.visits, state, state["path"])
        if trainer.window is not None:
            trainer.window.load_state_dict(collector["window"])
        trainer._losses = dict(collector["losses"])
        if "replay" in state:
            trainer.replay.load_state_dict(state["replay"])
        save_config(config, run_dir / "config.yaml")
        return trainer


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
