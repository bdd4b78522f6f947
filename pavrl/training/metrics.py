"""Per-episode metrics: ``metrics.csv`` (one row per finished episode) and TensorBoard scalars."""

from __future__ import annotations

import csv
from collections import deque
from pathlib import Path

from pavrl.files import CsvAppender

#: Columns of metrics.csv, in order.
EPISODE_COLUMNS: tuple[str, ...] = (
    "episode",  # finished episodes so far, over all envs
    "env_steps",  # env steps so far (one env, one step), over all envs
    "steps_to_mission",  # steps of this episode if it succeeded, else empty
    "success",  # 1 if the team's PEB reached the threshold
    "episode_steps",  # steps of this episode
    "map_index",  # the engine map it played: env.train_maps' index, or the target site
    "team_return",  # sum over agents of instrumental + cue rewards
    "instrumental_return",  # sum over agents of instrumental rewards
    "cue_return",  # sum over agents of the env's cue rewards
    "novelty_return",  # sum over agents of the count bonus added in replay (0: no bonus)
    "final_peb_m",  # team PEB at the last step, metres
    "collisions",  # agent collisions
    "gps_denied_steps",  # agent-steps in GPS-denied cells
    "gps_denied_entries",  # entries into GPS-denied cells (from a cell with GPS), summed over agents
    "no_fix_steps",  # agent-steps without a GPS fix (GPS-denied cells and env.task.gps_reacquire_steps after)
    "nlos_steps",  # agent-steps out of line of sight
    "temperature",  # softmax temperature of the episode's last step
    "loss_instrumental",  # mean instrumental loss since the previous row (empty: no update since)
    "loss_pavlovian",  # mean Pavlovian loss since the previous row (empty: no update since)
    "cue_value_gate",  # the agent's cue values (learned or fixed)
    "cue_value_gps_denied",
    "cue_value_nlos",
    "spe",  # mean state prediction error of this episode's real transitions (empty: no model)
    "loss_model",  # mean transition-model loss since the previous row (empty: no model)
    "model_accuracy",  # mean move-outcome accuracy on the replayed batches since the previous row
    "imagined_transitions",  # imagined team transitions generated so far (empty: no planning)
    "arbitration_weight",  # w, the share of Q_MB in the policy's values, mean over agents
    "chi_mf",  # model-free reliability (Pearce-Hall on |RPE|), mean over agents
    "chi_mb",  # model-based reliability (Dirichlet on SPE), mean over agents
    "p_mb",  # Lee's P_MB, mean over agents
    "pavlovian_gate",  # 1 - the model-free reliability gating w_P, mean over agents (agent.pavlovian.gate)
)


#: Columns of evaluations.csv: one row per greedy evaluation (at each checkpoint).
EVALUATION_COLUMNS: tuple[str, ...] = (
    "episode",  # finished training episodes at the evaluation
    "env_steps",  # training env steps at the evaluation
    "success_rate",  # fraction of evaluation episodes that localized the target
    "mean_steps",  # mean evaluation episode length (max_steps where the mission failed)
    "mean_final_peb_m",
    "mean_collisions",
    "mean_gps_denied_steps",
    # distinct cells per agent over the last 64 steps of the failed episodes (1-2: it hovered
    # or stepped back and forth; empty when every episode succeeded)
    "failed_cells_last_steps",
    "pavlovian_weight",  # w_P the evaluation policy acted with (agent.pavlovian.fade_fraction fades it)
    "target_site",  # the target site played (env.target_switch_episodes; 0: the map's own target)
    "slipping",  # 1 where moves could slip (env.task.slip_probability)
    "success_rate_no_bias",  # the same evaluation with w_P = 0 (empty when w_P = 0 already)
    "mean_steps_no_bias",
    "temperature",  # the evaluation policy's softmax temperature (empty: the argmax)
    "network",  # the network whose policy was evaluated: online or target
    "score",  # success_rate - 0.001 mean_steps: best.pt is the checkpoint whose served row's is highest
    # 1: the checkpoint serves this row's network (train.eval_network; "better" evaluates both
    # and serves the higher score's); 0: the other network's row
    "served",
)


def _kept_rows(path: Path, resume_rows: int) -> list[dict]:
    """Rows of a CSV up to episode ``resume_rows`` (all rows written before a checkpoint).
    A last row cut short (a kill mid-append, after every checkpoint) is dropped; a damaged
    row anywhere else is a ValueError naming the file and line."""
    if not resume_rows or not path.exists():
        return []
    with path.open(newline="") as handle:
        lines = handle.read().splitlines()
    reader = csv.DictReader(lines)
    kept = []
    for row in reader:
        episode = row.get("episode") or ""
        if episode.isdigit() and None not in row and None not in row.values():
            if int(episode) <= resume_rows:
                kept.append(row)
        elif reader.line_num < len(lines):
            raise ValueError(
                f"{path}, line {reader.line_num}: a damaged row ({lines[reader.line_num - 1][:40]!r})"
            )
    return kept


class MetricsLogger:
    """Appends rows to ``<run>/metrics.csv`` and scalars to ``<run>/tensorboard``.

    On resume, rows past ``resume_rows`` (written after the checkpoint by a run that was
    killed) are dropped so that the curve continues without duplicates.
    """

    def __init__(self, run_dir: Path, resume_rows: int = 0, hparams: dict | None = None) -> None:
        self.path = run_dir / "metrics.csv"
        rows = _kept_rows(self.path, resume_rows)
        # Both tables are replaced whole (header and kept rows), then appended to: a failed
        # write (a full disk) leaves the previous file, not a truncated one.
        self._episodes = CsvAppender(self.path, EPISODE_COLUMNS, rows)
        evaluations = run_dir / "evaluations.csv"
        self._evaluations = CsvAppender(evaluations, EVALUATION_COLUMNS, _kept_rows(evaluations, resume_rows))
        self._recent = deque((int(r["success"]) for r in rows[-50:]), maxlen=50)
        try:
            from torch.utils.tensorboard import SummaryWriter

            self._tensorboard = SummaryWriter(str(run_dir / "tensorboard"), purge_step=resume_rows or None)
            if hparams:
                self._log_hparams(hparams)
        except ImportError:  # tensorboard is a dependency; tolerate its absence
            self._tensorboard = None

    def _log_hparams(self, hparams: dict) -> None:
        """The run's options as TensorBoard hparams of this run (not a run of their own, as
        ``SummaryWriter.add_hparams`` would make), against the evaluation success rate."""
        from torch.utils.tensorboard.summary import hparams as hparams_summary

        plain = {k: v if isinstance(v, (bool, int, float, str)) else str(v) for k, v in hparams.items()}
        for summary in hparams_summary(plain, {"eval/success_rate": 0.0}):
            self._tensorboard.file_writer.add_summary(summary)

    def log_evaluation(self, row: dict) -> None:
        self._evaluations.append(row)
        if self._tensorboard is not None and row.get("served", 1):
            self._tensorboard.add_scalar("eval/success_rate", row["success_rate"], row["episode"])
            self._tensorboard.add_scalar("eval/mean_steps", row["mean_steps"], row["episode"])

    def log_episode(self, row: dict) -> None:
        self._episodes.append(row)
        self._recent.append(int(row["success"]))
        if self._tensorboard is not None:
            step = row["episode"]
            for key in (
                "success",
                "episode_steps",
                "team_return",
                "instrumental_return",
                "cue_return",
                "final_peb_m",
                "collisions",
                "gps_denied_steps",
                "temperature",
            ):
                self._tensorboard.add_scalar(f"charts/{key}", row[key], step)
            for key in ("loss_instrumental", "loss_pavlovian"):
                if row[key] != "":
                    self._tensorboard.add_scalar(f"losses/{key[5:]}", row[key], step)
            for key in ("cue_value_gate", "cue_value_gps_denied", "cue_value_nlos"):
                self._tensorboard.add_scalar(f"cues/{key[10:]}", row[key], step)
            for key in (
                "spe",
                "loss_model",
                "model_accuracy",
                "arbitration_weight",
                "chi_mf",
                "chi_mb",
                "p_mb",
            ):
                if row[key] != "":
                    self._tensorboard.add_scalar(f"model/{key}", row[key], step)

    def recent_success(self) -> float:
        """Success rate of the last (at most 50) finished episodes (0 before any)."""
        return sum(self._recent) / len(self._recent) if self._recent else 0.0

    def recent_count(self) -> int:
        """How many episodes :meth:`recent_success` is over."""
        return len(self._recent)

    def close(self) -> None:
        self._episodes.close()
        self._evaluations.close()
        if self._tensorboard is not None:
            self._tensorboard.close()
