"""Episode bookkeeping, progress and checkpoint evaluations, shared by every training loop.

* :func:`episode_accumulators`, :func:`accumulate`, :func:`episode_row`: per-env sums over
  the running episode and the metrics.csv row of each finished one;
* :func:`checkpoint_evaluation`, :func:`evaluation_score`, :func:`best_logged_score`: the
  evaluation before each checkpoint and the score that picks ``best.pt``;
* :class:`LoopClock`: when a loop checkpoints, keeps snapshots and prints progress.
"""

from __future__ import annotations

import csv
import dataclasses
import sys
import time
from pathlib import Path
from typing import Protocol

import torch
from tensordict import TensorDict

from pavrl.agents.agent import PavlovianAgent
from pavrl.agents.novelty import VisitCounts
from pavrl.agents.pavlovian import faded_weight
from pavrl.envs import CUE_EVENTS
from pavrl.envs.engine import scheduled_site
from pavrl.training.checkpoint import CheckpointError, CheckpointManager
from pavrl.training.config import Config
from pavrl.training.evaluate import EvaluationPolicy, evaluate_policies, policy_of
from pavrl.training.metrics import EPISODE_COLUMNS, MetricsLogger

_ENTERED_GPS_DENIED = CUE_EVENTS.index("entered_gps_denied")


def scheduled_regime(config: Config, episodes):
    """(target site, slipping) of a run's episodes once ``episodes`` (an int, or a tensor of
    one per run) have finished: env.target_switch_episodes' schedule."""
    env = config.env
    sites = 1 + len(env.task.target_sites)
    return scheduled_site(episodes, env.target_switch_episodes, sites, env.slip_in_alternate_blocks)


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
    names = (
        "spe",
        "instrumental",
        "cue",
        "novelty",
        "collisions",
        "gps_denied_steps",
        "gps_denied_entries",
        "no_fix_steps",
        "nlos_steps",
    )
    return {name: torch.zeros(num_envs, device=device) for name in names}


def accumulate(acc: dict[str, torch.Tensor], nxt: TensorDict, novelty: torch.Tensor | None = None) -> None:
    """Add one batched step's rewards (and count bonus [E, A], when on) and events to the episode sums."""
    acc["instrumental"] += nxt["reward", "instrumental"].sum(-1)
    if novelty is not None:
        acc["novelty"] += novelty.sum(-1)
    acc["cue"] += nxt["reward", "cue"].sum(-1)
    acc["collisions"] += nxt["info", "collision"].sum(-1)
    acc["gps_denied_steps"] += nxt["info", "gps_denied"].sum(-1)
    acc["gps_denied_entries"] += nxt["info", "cue_events"][..., _ENTERED_GPS_DENIED].sum(-1)
    acc["no_fix_steps"] += nxt["info", "no_fix"].sum(-1)
    acc["nlos_steps"] += (~nxt["info", "los"]).sum(-1)


def episode_row(
    episode: int,
    env_steps: int,
    nxt: TensorDict,
    env: int,
    acc: dict[str, float],
    tau: float,
    cue_values: list[float],
) -> dict:
    """The metrics.csv row of the episode that env ``env`` of step outcome ``nxt`` just ended
    (loss, model and arbitration columns empty; the caller fills those it has)."""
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
            "map_index": int(nxt["info", "map_index"][env]),
            "team_return": acc["instrumental"] + acc["cue"],
            "instrumental_return": acc["instrumental"],
            "cue_return": acc["cue"],
            "novelty_return": acc["novelty"],
            "final_peb_m": float(nxt["info", "peb"][env]),
            "collisions": int(acc["collisions"]),
            "gps_denied_steps": int(acc["gps_denied_steps"]),
            "gps_denied_entries": int(acc["gps_denied_entries"]),
            "no_fix_steps": int(acc["no_fix_steps"]),
            "nlos_steps": int(acc["nlos_steps"]),
            "temperature": tau,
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


@dataclasses.dataclass
class CheckpointEvaluation:
    """A checkpoint's evaluation to play: the run's ``agent`` (the networks it checkpoints)
    and ``config``, its counters when it checkpointed (``episodes`` finished, ``env_steps``
    batched), and where its rows go (``logger``; None: not logged)."""

    agent: PavlovianAgent
    config: Config
    episodes: int
    env_steps: int
    logger: MetricsLogger | None = None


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
    ``train.eval_network`` at ``train.eval_temperature`` ("better": of both networks'):
    :func:`checkpoint_evaluations` of one run."""
    request = CheckpointEvaluation(agent, config, episodes, env_steps, logger)
    return checkpoint_evaluations([request], grid_map, device)[0]


def checkpoint_evaluations(
    requests: list[CheckpointEvaluation], grid_map, device: torch.device
) -> list[tuple[float | None, str]]:
    """Play the checkpoint evaluations ``requests`` (runs on one map) as one batched rollout
    (:func:`~pavrl.training.evaluate.evaluate_policies`; runs of the tables one at a time)
    and log each to its run's evaluations.csv.

    Each run's policy is that of its ``train.eval_network`` (both networks for "better") at
    ``train.eval_temperature``, with the w_P it trains with now, where its target stands now
    (the nonstationary regime); with w_P > 0 also without the Pavlovian bias (what the
    instrumental values alone achieve: the ``*_no_bias`` columns). Returns each run's
    checkpoint :func:`evaluation_score` (None without evaluation episodes) and the network
    the checkpoint serves: the configured one, or for "better" the one that scored higher
    (the online one on a tie). Each evaluated network gets a row, ``served`` 1 on the
    served one's.
    """
    plays = []  # (request index, network, with the bias?, policy)
    for index, request in enumerate(requests):
        config, train = request.config, request.config.train
        if not train.eval_episodes:
            continue
        agent = request.agent
        agent.pavlovian_weight = faded_weight(
            config.agent.pavlovian, request.episodes, train.schedule_episodes
        )
        # Where the next episode plays, or after the last one, where that one played (not
        # the block after the budget, which no episode trains in).
        site, slipping = scheduled_regime(config, min(request.episodes, train.episodes - 1))
        networks = ("online", "target") if train.eval_network == "better" else (train.eval_network,)
        for network in networks:
            policy = policy_of(agent, network)
            weights = (None, 0.0) if agent.pavlovian_weight > 0 else (None,)
            for weight in weights:
                play = EvaluationPolicy(
                    policy,
                    train.eval_episodes,
                    seed=train.seed + 2,
                    pavlovian_weight=weight,
                    temperature=train.eval_temperature or None,
                    site=int(site),
                    slipping=bool(slipping),
                )
                plays.append((index, network, weight is None, play))
    batchable = all(isinstance(r.agent, PavlovianAgent) for r in requests)
    groups = ([plays] if plays else []) if batchable else [[p] for p in plays]
    reports = []
    for group in groups:
        task = requests[group[0][0]].config.env.task
        reports += evaluate_policies([play for *_, play in group], grid_map, task, device)
    by_run: dict[int, dict[str, dict]] = {}
    for (index, network, biased, _), report in zip(plays, reports, strict=True):
        mine = by_run.setdefault(index, {})
        if biased:  # (each network's policy with the bias comes before the one without)
            mine[network] = report
        else:
            mine[network]["success_rate_no_bias"] = report["success_rate"]
            mine[network]["mean_steps_no_bias"] = report["mean_steps"]
    results = []
    for index, request in enumerate(requests):
        if index not in by_run:
            results.append((None, request.config.train.eval_network))
            continue
        reports_of_run = by_run[index]
        for report in reports_of_run.values():
            report["score"] = evaluation_score(report)
        served = max(reports_of_run, key=lambda n: reports_of_run[n]["score"])  # online on a tie
        if request.logger is not None:
            for network, report in reports_of_run.items():
                steps = request.env_steps * request.config.env.num_envs
                row = {"episode": request.episodes, "env_steps": steps, **report}
                request.logger.log_evaluation({**row, "network": network, "served": int(network == served)})
        results.append((reports_of_run[served]["score"], served))
    return results


class CheckpointedRun(Protocol):
    """What :class:`LoopClock` needs of a run: its config, counters, checkpoints and save."""

    config: Config
    checkpoints: CheckpointManager
    episodes: int  # finished episodes
    env_steps: int  # batched env steps

    def save(self, logger: MetricsLogger | None = None, snapshots: list[int] = ()) -> None:
        """Checkpoint the run after its evaluation (now, or batched with other runs' later),
        and keep the checkpoint as the snapshots of episodes ``snapshots`` too."""


def format_duration(seconds: float) -> str:
    """``seconds`` as "42s", "3m05s" or "1h02m"."""
    seconds = max(0, int(round(seconds)))
    if seconds < 60:
        return f"{seconds}s"
    if seconds < 3600:
        return f"{seconds // 60}m{seconds % 60:02d}s"
    return f"{seconds // 3600}h{seconds % 3600 // 60:02d}m"


def say_progress(line: str) -> None:
    """Show a progress ``line`` on stderr: in place of the last one on a terminal, as a
    plain line otherwise (a log file)."""
    if sys.stderr.isatty():
        print(f"\r\033[K{line}", end="", file=sys.stderr, flush=True)
    else:
        print(line, file=sys.stderr, flush=True)


def end_progress() -> None:
    """End the in-place progress line (on a terminal; nothing otherwise)."""
    if sys.stderr.isatty():
        print(file=sys.stderr)


class LoopClock:
    """When a training loop checkpoints, keeps snapshots and prints progress.

    Progress (every ``train.progress_seconds``, on stderr): episode, the success rate of the
    last episodes, temperature, env-steps/s, elapsed time and ETA, and a line before each
    checkpoint evaluation. On a terminal it is one status line rewritten in place; in a log
    file (not a terminal) plain lines."""

    def __init__(self, trainer: CheckpointedRun, progress: bool = True) -> None:
        self.trainer = trainer
        train = trainer.config.train
        self.progress = progress and train.progress_seconds > 0
        self.next_checkpoint = (trainer.episodes // train.checkpoint_every + 1) * train.checkpoint_every
        self.snapshots = sorted(e for e in set(train.snapshot_episodes) if e > trainer.episodes)
        self.started = self.last_print = time.perf_counter()
        self.steps_at_start = trainer.env_steps
        self.episodes_at_start = trainer.episodes

    def tick(self, logger: MetricsLogger, tau: float) -> None:
        """After each batched step: checkpoint (with its greedy evaluation) when due."""
        trainer, train = self.trainer, self.trainer.config.train
        due = [e for e in self.snapshots if e <= trainer.episodes]
        if trainer.episodes >= self.next_checkpoint or trainer.episodes >= train.episodes or due:
            if train.eval_episodes:
                self._say(
                    f"[{train.name}] episode {trainer.episodes}: evaluating the checkpoint "
                    f"({train.eval_episodes} episodes of at most {trainer.config.env.task.max_steps} steps)"
                )
            trainer.save(logger, snapshots=due)
            for episodes in due:
                self.snapshots.remove(episodes)
            while self.next_checkpoint <= trainer.episodes:
                self.next_checkpoint += train.checkpoint_every
        now = time.perf_counter()
        if self.progress and now - self.last_print >= train.progress_seconds:
            self._say(self.status(logger, tau, now))
            self.last_print = now

    def status(self, logger: MetricsLogger, tau: float, now: float) -> str:
        """The progress line: episode, recent success, tau, env-steps/s, elapsed and ETA."""
        trainer, train = self.trainer, self.trainer.config.train
        elapsed = now - self.started
        rate = (trainer.env_steps - self.steps_at_start) * trainer.config.env.num_envs / max(elapsed, 1e-9)
        done = trainer.episodes - self.episodes_at_start
        remaining = [(train.episodes - trainer.episodes) * elapsed / done] if done else []
        if train.max_env_steps:
            steps = trainer.env_steps - self.steps_at_start
            if steps:
                remaining.append((train.max_env_steps - trainer.env_steps) * elapsed / steps)
        eta = format_duration(min(remaining)) if remaining else "?"
        recent, count = logger.recent_success(), logger.recent_count()
        success = f"success {recent:.0%} of the last {count}" if count else "no episode finished yet"
        return (
            f"[{train.name}] episode {trainer.episodes}/{train.episodes}  {success}  tau {tau:.3f}  "
            f"{rate:,.0f} env-steps/s  elapsed {format_duration(elapsed)}  ETA {eta}"
        )

    def _say(self, line: str) -> None:
        if self.progress:
            say_progress(line)

    def close(self) -> None:
        if self.progress:
            end_progress()


def run_summary(run_dir: Path) -> tuple[list[str], str | None]:
    """What ``best.pt`` and ``last.pt`` of ``run_dir`` scored at their evaluations (the served
    network's rows of evaluations.csv), and a warning (None without one): when the last
    checkpoint's evaluation policy succeeds less often than the best one's, or when none
    succeeded (saying how the policy without the Pavlovian bias did, when it was measured)."""
    path = run_dir / "evaluations.csv"
    if not path.exists():
        return [], None
    with path.open(newline="") as handle:
        rows = [r for r in csv.DictReader(handle) if r.get("served") != "0"]
    if not rows:
        return [], None
    top = max(evaluation_score(r) for r in rows)
    best = [r for r in rows if evaluation_score(r) == top][-1]  # best.pt moves on to a tie
    last = rows[-1]

    def line(name: str, row: dict) -> str:
        return (
            f"{name}: episode {row['episode']}, success {float(row['success_rate']):.0%}, "
            f"mean {float(row['mean_steps']):.1f} steps ({row.get('network') or 'online'} network)"
        )

    warning = None
    if float(last["success_rate"]) < float(best["success_rate"]):
        warning = (
            f"last.pt's evaluation policy succeeds in {float(last['success_rate']):.0%} of its "
            f"evaluation episodes, best.pt's (episode {best['episode']}) in "
            f"{float(best['success_rate']):.0%}: evaluate and serve {run_dir / 'checkpoints' / 'best.pt'}"
        )
    elif float(best["success_rate"]) == 0.0:
        warning = "no checkpoint's evaluation policy succeeded in any evaluation episode"
        plain = last.get("success_rate_no_bias") or ""
        if plain and float(plain) > 0.0:
            warning += (
                f"; without the Pavlovian bias (--pavlovian-weight 0) last.pt succeeds in {float(plain):.0%}"
            )
    return [line("best.pt", best), line("last.pt", last)], warning
