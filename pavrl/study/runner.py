"""Run a study: every (condition, seed) of the grid, then the merged tables and figures.

Each run keeps its own folder, ``<out_dir>/runs/<condition>_seed<seed>/`` (a normal run
folder: config.yaml, metrics.csv, evaluations.csv, checkpoints/), plus ``wall_clock.json``
once it has finished. A killed study resumes where it stopped: finished runs are skipped,
a run with a checkpoint but no ``wall_clock.json`` continues from its last checkpoint, and
the rest start fresh. A run folder made with a different config than the study now asks
for is an error (nothing is overwritten).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import yaml

from pavrl.study.aggregate import aggregate
from pavrl.study.config import RunSpec, StudySettings, load_study
from pavrl.study.executors import make_executor
from pavrl.training.checkpoint import CheckpointError, load_checkpoint
from pavrl.training.config import ConfigError, config_from_dict, to_dict
from pavrl.training.trainer import Trainer, make_trainer

#: Config keys that may differ from a run folder's: they do not change the training (threads,
#: progress, snapshots: these only add files and greedy evaluations), or (the budget) a
#: shorter run is continued to the new one.
_IGNORED_KEYS = (
    "train.threads",
    "train.progress_seconds",
    "train.device",
    "train.episodes",
    "train.snapshot_episodes",
)


def _flatten(tree: dict, prefix: str = "") -> dict:
    flat = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def _check_same_config(spec: RunSpec, run_dir: Path) -> None:
    """Refuse a run folder whose saved config differs from the study's (besides _IGNORED_KEYS)."""
    saved_path = run_dir / "config.yaml"
    if not saved_path.exists():
        return
    # Through the config classes, so keys added since then read as their defaults.
    saved = _flatten(to_dict(config_from_dict(yaml.safe_load(saved_path.read_text()), str(saved_path))))
    wanted = _flatten(to_dict(spec.config))
    differ = sorted(
        k for k in set(saved) | set(wanted) if k not in _IGNORED_KEYS and saved.get(k) != wanted.get(k)
    )
    if differ:
        shown = "; ".join(f"{k}: {saved.get(k)!r} there, {wanted.get(k)!r} now" for k in differ[:3])
        raise ConfigError(
            f"{run_dir} was trained with another config ({shown}); move it away or choose "
            "another study.out_dir (nothing was overwritten)"
        )


def run_status(spec: RunSpec, run_dir: Path) -> str:
    """ "done", "partial" (a checkpoint to continue from) or "new"."""
    try:
        episodes = load_checkpoint(run_dir)["counters"]["episodes"]
    except CheckpointError:
        return "new"
    if episodes >= spec.config.train.episodes and (run_dir / "wall_clock.json").exists():
        return "done"
    return "partial"


def train_run(spec: RunSpec, run_dir: Path) -> float:
    """Train (or continue) one run to its budget; return its wall-clock seconds this session."""
    started = time.perf_counter()
    status = run_status(spec, run_dir)
    if status == "partial":
        Trainer.resume(run_dir, {"train.episodes": spec.config.train.episodes}).train()
    elif status == "new":
        make_trainer(spec.config, run_dir).train()
    seconds = time.perf_counter() - started
    (run_dir / "wall_clock.json").write_text(json.dumps({"seconds": seconds, "resumed": status == "partial"}))
    return seconds


def _train_job(job: tuple[int, RunSpec, Path]) -> float:
    """One executor job: train one run (module level, so worker processes can import it)."""
    _, spec, run_dir = job
    return train_run(spec, run_dir)


def run_study(path: str | Path, figures: bool = True, log=print) -> dict:
    """Run (or resume) the study file at ``path``; return its summary."""
    settings, specs = load_study(path)
    return run_specs(settings, specs, figures=figures, log=log)


def run_specs(settings: StudySettings, specs: list[RunSpec], figures: bool = True, log=print) -> dict:
    """Train every run not yet finished, then aggregate (and draw the figures)."""
    out = Path(settings.out_dir)
    run_dirs = {spec.name: out / "runs" / spec.name for spec in specs}
    for spec in specs:  # all checked before any compute
        _check_same_config(spec, run_dirs[spec.name])
    out.mkdir(parents=True, exist_ok=True)
    (out / "study.yaml").write_text(yaml.safe_dump({"study": to_dict(settings)}, sort_keys=False))
    jobs = []
    for k, spec in enumerate(specs):
        if run_status(spec, run_dirs[spec.name]) == "done":
            log(f"[{k + 1}/{len(specs)}] {spec.name}: finished before, skipped")
        else:
            jobs.append((k, spec, run_dirs[spec.name]))
    executor = make_executor(settings.launcher, settings.workers, settings.ray_address, settings.ray_retries)
    for (k, spec, _), seconds in executor.run(_train_job, jobs):
        log(f"[{k + 1}/{len(specs)}] {spec.name}: {seconds:.0f} s")
    summary = aggregate(settings, specs, run_dirs)
    if figures:
        from pavrl.plots import study_figures

        for figure in study_figures(out):
            log(f"wrote {figure}")
    log(f"study summary: {out / 'summary.md'}")
    return summary
