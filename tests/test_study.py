import csv
import dataclasses
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import NONSTATIONARY
from scipy import stats as scipy_stats

from pavrl.study import runner as runner_module
from pavrl.study.aggregate import aggregate
from pavrl.study.config import load_study
from pavrl.study.runner import run_specs, run_status
from pavrl.study.stats import compare, mean_confidence_interval
from pavrl.training.config import ConfigError
from pavrl.training.lockstep import LockstepTrainer
from pavrl.training.trainer import Trainer

SMOKE = str(Path("configs/smoke.yaml").resolve())


def write_study(tmp_path: Path, **settings) -> Path:
    tmp_path.mkdir(parents=True, exist_ok=True)
    study = {
        "out_dir": str(tmp_path / "study"),
        "seeds": [0, 1],
        "episodes": 4,
        "eval_every": 2,
        "eval_episodes": 1,
        "conditions": [
            {"name": "plain", "config": SMOKE, "overrides": ["agent.pavlovian.weight=0.0"]},
            {"name": "biased", "config": SMOKE, "overrides": ["train.snapshot_episodes=[1, 4]"]},
        ],
    }
    study.update(settings)
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump({"study": study}))
    return path


def test_a_study_takes_overrides_of_its_own_keys_and_of_every_run(tmp_path):
    path = write_study(tmp_path)
    settings, runs = load_study(path, ["study.seeds=[7]", "study.episodes=2", "env.num_envs=2"])
    assert settings.seeds == (7,) and [r.seed for r in runs] == [7, 7]
    assert all(r.config.train.episodes == 2 and r.config.env.num_envs == 2 for r in runs)
    biased = next(r for r in runs if r.condition == "biased")
    assert biased.config.train.snapshot_episodes == (1, 4)  # the condition's own overrides stay
    assert all(c.overrides[-1] == "env.num_envs=2" for c in settings.conditions)  # recorded in study.yaml
    with pytest.raises(ConfigError, match=r"sets train.seed itself; set study.seeds"):
        load_study(path, ["train.seed=3"])
    with pytest.raises(ConfigError, match="num_env"):
        load_study(path, ["env.num_env=2"])


def test_study_overrides_on_the_command_line(tmp_path, cli):
    path = write_study(tmp_path, out_dir=str(tmp_path / "short"))
    code, err = cli("study", path, "study.seeds=[0]", "study.episodes=2", pavrl=True)
    assert code == 0, err
    assert sorted(p.name for p in (tmp_path / "short" / "runs").iterdir() if p.is_dir()) == [
        "biased_seed0",
        "plain_seed0",
    ]
    code, err = cli("study", path, "study.seeds=[0]", "study.episodes=2", "--finished", pavrl=True)
    assert code == 0 and (tmp_path / "short" / "summary.md").exists(), err  # aggregated, nothing trained
    code, err = cli("study", path, "train.episodes=3", pavrl=True)
    assert code == 2 and "set study.episodes instead" in err and len(err.strip().splitlines()) == 1


def test_grid_expansion(tmp_path):
    settings, runs = load_study(write_study(tmp_path, seeds=[3, 5, 7]))
    assert [r.name for r in runs] == [f"{c}_seed{s}" for c in ("plain", "biased") for s in (3, 5, 7)]
    for run in runs:
        train = run.config.train
        assert train.seed == run.seed and train.name == run.name and train.episodes == 4
        assert Path(train.runs_dir) == tmp_path / "study" / "runs"
        assert train.checkpoint_every == 2 and train.eval_episodes == 1
        assert run.config.agent.pavlovian.weight == (1.0 if run.condition == "biased" else 0.0)
    # Config paths are relative to the study file's folder.
    (tmp_path / "configs").mkdir()
    (tmp_path / "configs" / "mine.yaml").write_text("train:\n  episodes: 9\n")
    path = tmp_path / "configs" / "study.yaml"
    path.write_text(
        yaml.safe_dump({"study": {"seeds": [0], "conditions": [{"name": "a", "config": "mine.yaml"}]}})
    )
    assert load_study(path)[1][0].config.train.episodes == 9


def test_a_part_file_trains_some_seeds_and_conditions_of_its_study_with_the_same_configs(tmp_path):
    # The study's conditions name configs relative to its folder, the part lies elsewhere.
    (tmp_path / "whole" / "configs").mkdir(parents=True)
    (tmp_path / "whole" / "configs" / "mine.yaml").write_text("train:\n  episodes: 9\n")
    whole = write_study(
        tmp_path / "whole",
        seeds=[0, 1, 2, 3],
        conditions=[
            {"name": "plain", "config": "configs/mine.yaml", "overrides": ["agent.pavlovian.weight=0.0"]},
            {"name": "biased", "config": "configs/mine.yaml"},
        ],
    )
    (tmp_path / "parts").mkdir()
    part = tmp_path / "parts" / "part.yaml"
    part.write_text(
        yaml.safe_dump(
            {
                "extends": "../whole/study.yaml",
                "study": {"out_dir": str(tmp_path / "part"), "seeds": [2, 3], "conditions": ["plain"]},
            }
        )
    )
    settings, runs = load_study(part)
    _, whole_runs = load_study(whole)
    assert [r.name for r in runs] == ["plain_seed2", "plain_seed3"]
    assert settings.episodes == 4 and settings.eval_every == 2  # the study's own settings
    expected = {r.name: r.config for r in whole_runs}
    for run in runs:
        # The same run as in the whole study, but for the folder it is written to.
        assert run.config.train.runs_dir == str(tmp_path / "part" / "runs")
        moved = dataclasses.replace(run.config.train, runs_dir=expected[run.name].train.runs_dir)
        assert dataclasses.replace(run.config, train=moved) == expected[run.name]
    (tmp_path / "parts" / "bad.yaml").write_text(yaml.safe_dump({"study": {"conditions": ["plain"]}}))
    # Without conditions the part trains all of them.
    part.write_text(yaml.safe_dump({"extends": "../whole/study.yaml", "study": {"seeds": [5]}}))
    assert [r.name for r in load_study(part)[1]] == ["plain_seed5", "biased_seed5"]
    for text, message in [
        ({"extends": "../whole/study.yaml", "study": {"conditions": ["fancy"]}}, "names ['fancy'], not"),
        ({"extends": "../whole/study.yaml", "study": {"conditions": [{"name": "plain"}]}}, "lists the names"),
        ({"extends": "../whole/study.yaml"}, "its 'study' section is missing"),
        ({"extends": "../whole/study.yaml", "study": {}, "seeds": [1]}, "not ['seeds']"),
        ({"extends": "nowhere.yaml", "study": {}}, "study file not found"),
        ({"extends": "part.yaml", "study": {}}, "itself a part"),
        ({"extends": "../whole/configs/mine.yaml", "study": {}}, "not a study file"),
        ({"extends": "../whole/study.yaml", "study": {"seedz": [1]}}, "did you mean 'seeds'"),
        ({"extends": "bad.yaml", "study": {}}, "study.conditions must be a list of conditions"),
    ]:
        part.write_text(yaml.safe_dump(text))
        with pytest.raises(ConfigError, match=re.escape(message)):
            load_study(part)


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"seedz": [1]}, "did you mean 'seeds'"),
        ({"conditions": []}, "study.conditions is empty"),
        ({"seeds": [1, 1]}, "repeats a seed"),
        ({"conditions": [{"name": "a", "config": SMOKE}, {"name": "a", "config": SMOKE}]}, "names two"),
        ({"conditions": [{"name": "a", "config": "nowhere.yaml"}]}, "config file not found"),
        ({"conditions": [{"name": "a", "config": SMOKE, "overrides": ["agent.dqn.gama=1"]}]}, "(a)"),
        ({"conditions": [{"name": "a b", "config": SMOKE}]}, "non-empty word"),
        ({"competent_success": 1.5}, "outside (0, 1]"),
    ],
)
def test_bad_study_files_are_refused_before_any_run(tmp_path, settings, message):
    path = write_study(tmp_path, **settings)
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        load_study(path)
    assert not (tmp_path / "study").exists()


def test_train_cli_runs_a_study_file(tmp_path):
    def cli(path):
        return subprocess.run(
            [sys.executable, "train.py", "--config", str(path)], capture_output=True, text=True, timeout=300
        )

    bad = cli(
        write_study(tmp_path, conditions=[{"name": "a", "config": SMOKE, "overrides": ["train.batch=3"]}])
    )
    assert bad.returncode == 2 and "unknown key 'train.batch'; did you mean 'batch_size'" in bad.stderr
    assert "Traceback" not in bad.stderr and not (tmp_path / "study").exists()
    study = write_study(
        tmp_path, seeds=[0], episodes=2, progress_seconds=0.01, conditions=[{"name": "a", "config": SMOKE}]
    )
    good = cli(study)
    assert good.returncode == 0, good.stderr
    # The run's progress (a lockstep shard here), as plain lines: stderr is not a terminal.
    assert "[lockstep 1 slots, group0_000] runs 1 finished, 0 live of 1  episodes 2/2" in good.stderr
    assert "\r" not in good.stderr
    # Without snapshots, the value map of a condition with a bias is its run's at the end.
    for name in (
        "summary.md",
        "runs.csv",
        "curves.csv",
        "metrics.csv",
        "learning_rate.png",
        "pavlovian_values_a.png",
    ):
        assert (tmp_path / "study" / name).exists(), name


def test_a_killed_study_resumes_without_redoing_finished_runs(tmp_path, monkeypatch):
    study_file = write_study(tmp_path, lockstep=False)
    settings, specs = load_study(study_file)
    with pytest.raises(ConfigError, match="no run of the study has finished yet"):
        runner_module.aggregate_finished(study_file, figures=False, log=lambda _: None)
    real_train_run = runner_module.train_run
    calls = []

    def killed_after_two(spec, run_dir):
        if len(calls) == 2:
            raise KeyboardInterrupt  # the study is killed before its third run
        calls.append(spec.name)
        return real_train_run(spec, run_dir)

    monkeypatch.setattr(runner_module, "train_run", killed_after_two)
    with pytest.raises(KeyboardInterrupt):
        run_specs(settings, specs, figures=False, log=lambda _: None)
    out = Path(settings.out_dir)
    finished = {name: (out / "runs" / name / "metrics.csv").stat().st_mtime_ns for name in calls}
    # The results so far: the two finished runs, nothing trained.
    so_far = runner_module.aggregate_finished(study_file, figures=False, log=lambda _: None)
    assert sum(c["runs"] for c in so_far["conditions"]) == 2
    with (out / "runs.csv").open() as handle:
        assert sorted(f"{r['condition']}_seed{r['seed']}" for r in csv.DictReader(handle)) == sorted(calls)
    assert all((out / "runs" / name / "metrics.csv").stat().st_mtime_ns == t for name, t in finished.items())
    # The fourth run was killed mid-way: it has a checkpoint but never finished.
    partial = specs[3]
    short = dataclasses.replace(partial.config, train=dataclasses.replace(partial.config.train, episodes=2))
    Trainer(short, out / "runs" / partial.name).train()
    assert run_status(partial, out / "runs" / partial.name) == "partial"
    monkeypatch.setattr(runner_module, "train_run", real_train_run)
    log = []
    summary = run_specs(settings, specs, figures=True, log=log.append)
    assert sum("skipped" in line for line in log) == 2
    for name, mtime in finished.items():
        assert (out / "runs" / name / "metrics.csv").stat().st_mtime_ns == mtime, f"{name} was redone"
    resumed = json.loads((out / "runs" / partial.name / "wall_clock.json").read_text())
    assert resumed["resumed"] is True
    assert all(run_status(s, out / "runs" / s.name) == "done" for s in specs)
    assert [c["runs"] for c in summary["conditions"]] == [2, 2]
    for figure in (
        "learning_rate.png",
        "hazard_entries.png",
        "pavlovian_values_biased.png",
        "final_trajectories.png",
    ):
        assert (out / figure).stat().st_size > 0, figure
    assert not (out / "pavlovian_values_plain.png").exists()  # no bias: no map of what it ranks
    # Every run folder has its learning curve, drawn again only where its metrics changed.
    curves = {s.name: out / "runs" / s.name / "curve.png" for s in specs}
    assert all(path.read_bytes()[:4] == b"\x89PNG" for path in curves.values())
    drawn = {name: path.stat().st_mtime_ns for name, path in curves.items()}
    from pavrl.plots import run_curves

    assert run_curves(out / "runs") == []
    assert drawn == {name: path.stat().st_mtime_ns for name, path in curves.items()}
    snapshots = sorted(p.name for p in (out / "runs" / "biased_seed0" / "checkpoints").glob("snapshot_*"))
    assert snapshots == ["snapshot_0000001.pt", "snapshot_0000004.pt"]
    # A study whose conditions changed refuses the old run folders.
    changed = write_study(
        tmp_path, conditions=[{"name": "plain", "config": SMOKE, "overrides": ["agent.dqn.gamma=0.9"]}]
    )
    with pytest.raises(ConfigError, match="trained with another config"):
        runner_module.run_study(changed, figures=False, log=lambda _: None)


def test_finished_runs_copied_into_another_study_folder_count_there(tmp_path):
    from pavrl.study.runner import _check_same_config
    from pavrl.training.config import save_config

    _, specs = load_study(write_study(tmp_path))
    spec = specs[0]
    for name, gamma in (("copied", spec.config.agent.dqn.gamma), ("changed", 0.5)):
        config = dataclasses.replace(
            spec.config,
            train=dataclasses.replace(
                spec.config.train, runs_dir=str(tmp_path / "other_study" / "runs"), save_buffer=True
            ),
            agent=dataclasses.replace(
                spec.config.agent, dqn=dataclasses.replace(spec.config.agent.dqn, gamma=gamma)
            ),
        )
        run_dir = tmp_path / name / spec.name
        run_dir.mkdir(parents=True)
        save_config(config, run_dir / "config.yaml")
        if name == "copied":
            _check_same_config(spec, run_dir)  # trained elsewhere, with the same learning options
        else:
            with pytest.raises(ConfigError, match="agent.dqn.gamma"):
                _check_same_config(spec, run_dir)


def _fake_run(run_dir: Path, steps: list[int], competent_at: int | None, seconds: float) -> None:
    run_dir.mkdir(parents=True)
    with (run_dir / "metrics.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(
            [
                "episode",
                "env_steps",
                "episode_steps",
                "success",
                "steps_to_mission",
                "gps_denied_steps",
                "gps_denied_entries",
                "collisions",
                "arbitration_weight",
            ]
        )
        total = 0
        for k, s in enumerate(steps):
            total += s
            success = s < 60  # the synthetic episode limit
            writer.writerow([k + 1, total, s, int(success), s if success else "", 2, k + 3, 1, ""])
    with (run_dir / "evaluations.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(
            [
                "episode",
                "env_steps",
                "success_rate",
                "mean_steps",
                "success_rate_no_bias",
                "mean_steps_no_bias",
            ]
        )
        for episode in range(2, len(steps) + 1, 2):
            good = competent_at is not None and episode >= competent_at
            writer.writerow([episode, episode * 10, 1.0 if good else 0.25, 20 if good else 90, "", ""])
    (run_dir / "wall_clock.json").write_text(json.dumps({"seconds": seconds}))


def test_aggregation_on_synthetic_metrics(tmp_path):
    settings, specs = load_study(write_study(tmp_path, seeds=[0, 1, 2], episodes=6, eval_every=2))
    out = Path(settings.out_dir)
    curves = {
        "plain": [[30, 20, 10, 10, 10, 10], [40, 30, 20, 10, 10, 10], [50, 40, 30, 20, 10, 10]],
        "biased": [[90, 80, 70, 60, 50, 40]] * 3,
    }
    competent = {"plain": [2, 4, 6], "biased": [None, None, 6]}
    run_dirs = {}
    for spec in specs:
        run_dirs[spec.name] = out / "runs" / spec.name
        _fake_run(
            run_dirs[spec.name],
            curves[spec.condition][spec.seed],
            competent[spec.condition][spec.seed],
            10.0 + spec.seed,
        )
    summary = aggregate(settings, specs, run_dirs)
    with (out / "curves.csv").open() as handle:
        rows = [r for r in csv.DictReader(handle) if r["condition"] == "plain"]
    first = np.array([30.0, 40.0, 50.0])
    half = scipy_stats.t.ppf(0.975, 2) * first.std(ddof=1) / math.sqrt(3)
    assert float(rows[0]["mean_steps"]) == pytest.approx(40.0)
    assert float(rows[0]["ci95_low"]) == pytest.approx(40.0 - half)
    assert float(rows[5]["ci95_high"]) == pytest.approx(10.0)  # all seeds equal: zero width
    with (out / "runs.csv").open() as handle:
        runs = list(csv.DictReader(handle))
    assert [r["episodes_to_competence"] for r in runs] == ["2", "4", "6", "", "", "6"]
    # GPS-denied entries 3, 4, ... per episode: the first quarter of 6 episodes is the first.
    assert [r["hazard_entries_first_quarter"] for r in runs] == ["3"] * 6
    plain, biased = summary["conditions"]
    assert plain["competent_runs"] == 3 and plain["median_episodes_to_competence"] == 4
    assert biased["competent_runs"] == 1 and plain["final_greedy_steps_mean"] == 20.0
    assert plain["wall_clock_s_total"] == pytest.approx(33.0)
    comparison, _ = summary["comparisons"]  # episodes, then env steps
    # plain (2, 4, 6) vs biased (censored 7, 7, 6): plain is faster in 8 of 9 pairs, one tie.
    assert comparison["rank_biserial"] == pytest.approx(1 - 2 * 0.5 / 9)
    assert comparison["p_value"] == pytest.approx(
        scipy_stats.mannwhitneyu([2, 4, 6], [7, 7, 6], alternative="two-sided").pvalue
    )
    assert comparison["median_difference"] == -3.0
    markdown = (out / "summary.md").read_text()
    assert "| plain | 3 | 3 | 4 (2, 4, 6)" in markdown and "| biased | 3 | 1 | 6 (-, -, 6)" in markdown
    assert summary["evaluation_policy"] == "online network, argmax"
    assert "evaluations by the online network, argmax" in markdown
    assert plain["best_greedy_steps"] == [20.0, 20.0, 20.0] and biased["final_successful_runs"] == 1
    # The softmax policy's last training episodes: plain seed 2 succeeded in all 6 (50, 40, 30, 20,
    # 10, 10: mean 26.7); biased in the last 2 of 6 (50, 40).
    assert plain["training_success_tail"] == [1.0, 1.0, 1.0]
    assert plain["training_steps_to_mission_tail"][2] == pytest.approx(160 / 6)
    assert biased["training_success_tail"] == [pytest.approx(2 / 6)] * 3
    assert biased["training_steps_to_mission_tail"] == [45.0] * 3
    # The first training success: plain's first episodes all succeed; biased's first below
    # the limit of 60 steps is its fifth (50).
    assert plain["first_training_success"] == [1, 1, 1] and biased["first_training_success"] == [5, 5, 5]
    assert [r["first_training_success"] for r in runs] == ["1", "1", "1", "5", "5", "5"]
    assert set(summary["oracle_steps"]) == {"plain", "biased"}


def test_an_oracle_search_that_ran_out_of_time_is_reported_with_the_steps_it_proved(tmp_path, monkeypatch):
    from pavrl.study import aggregate as aggregation

    settings, specs = load_study(write_study(tmp_path, seeds=[0], episodes=6, eval_every=2))
    out = Path(settings.out_dir)
    run_dirs = {}
    for spec in specs:
        run_dirs[spec.name] = out / "runs" / spec.name
        _fake_run(run_dirs[spec.name], [30, 20, 10, 10, 10, 10], 2, 10.0)
    stopped = {
        "map": "paper",
        "steps": None,
        "at_least": 7,
        "time_limit_s": 1.0,
        "note": "not computed: the exact search took more than 1 s; it proved that no team "
        "localizes the target in fewer than 7 steps",
    }
    monkeypatch.setattr(aggregation, "oracle_record", lambda *args, **kwargs: stopped)
    summary = aggregate(settings, specs, run_dirs)
    assert summary["oracle_steps"] == {"plain": None, "biased": None}
    assert summary["oracle_at_least"] == {"plain": 7, "biased": 7}
    markdown = (out / "summary.md").read_text()
    assert markdown.count("| >= 7 (search stopped) |") == 2
    assert "Oracle bound on paper: not computed: the exact search took more than 1 s" in markdown


def test_statistics():
    values = np.array([[1.0, 10.0], [2.0, 10.0], [3.0, 10.0], [4.0, 10.0]])
    mean, low, high = mean_confidence_interval(values)
    assert mean.tolist() == [2.5, 10.0]
    half = scipy_stats.t.ppf(0.975, 3) * np.std([1, 2, 3, 4], ddof=1) / 2
    assert low[0] == pytest.approx(2.5 - half) and high[0] == pytest.approx(2.5 + half)
    assert low[1] == high[1] == 10.0
    faster = compare([10, 12, 14, 16, 18], [None, None, 40, 50, 60], budget=100)
    assert faster["rank_biserial"] == 1.0 and faster["p_value"] < 0.05
    low, high = faster["median_difference_ci95"]
    assert low <= faster["median_difference"] <= high < 0
    same = compare([10, 20, 30], [10, 20, 30], budget=100)
    assert same["rank_biserial"] == 0.0 and same["p_value"] == 1.0


def test_pavlovian_value_map_is_the_networks_value_at_each_cell(paper_map):
    import torch

    from pavrl.agents.agent import PavlovianAgent
    from pavrl.config.agent import AgentConfig
    from pavrl.envs import BatchedLocalization, LocalizationConfig
    from pavrl.training.evaluate import pavlovian_values

    task = LocalizationConfig()
    engine = BatchedLocalization(paper_map, num_envs=1, config=task)
    agent = PavlovianAgent.for_engine(engine, AgentConfig())
    values = pavlovian_values(agent, paper_map, task)
    assert values.shape == (4, paper_map.height, paper_map.width)
    assert np.isnan(values[:, paper_map.obstacles]).all() and not np.isnan(values[:, paper_map.free]).any()
    # At its start cell, an agent's value is the network's on the (noise-free) first
    # observation, with the cell's own arrival events (a gate's, a GPS-denied area's, NLOS).
    from pavrl.envs.engine import CUE_COLUMNS

    observation = engine.observe(engine.state())
    for k, (x, y) in enumerate(paper_map.starts):
        arrival = [paper_map.gates[y, x], paper_map.gps_denied[y, x], not paper_map.los[y, x]]
        vector = observation["vector"].clone()
        vector[0, k, CUE_COLUMNS] = torch.tensor(arrival, dtype=vector.dtype)
        with torch.no_grad():
            _, v = agent.network(observation["patch"], vector)
        assert values[k, y, x] == pytest.approx(float(v[0, k]), abs=1e-6)


@pytest.fixture(scope="session")
def local_ray():
    """A local Ray started once per test session (the test is skipped without Ray)."""
    ray = pytest.importorskip("ray")
    if not ray.is_initialized():
        ray.init(num_cpus=2, include_dashboard=False)
    yield ray
    ray.shutdown()


@pytest.mark.parametrize("launcher", ["processes", "ray"])
def test_other_launchers_give_the_serial_results(tmp_path, launcher, request):
    """launcher: processes (local workers) and ray (Ray tasks) give the serial results."""
    if launcher == "ray":
        request.getfixturevalue("local_ray")
    outcomes = {}
    for name in ("serial", launcher):
        # The same shards (shard_runs), which decide the results; by default the serial
        # launcher would make one shard of what the others split over their workers.
        path = write_study(tmp_path / name, launcher=name, workers=2, seeds=[0], episodes=4, shard_runs=1)
        settings, specs = load_study(path)
        run_specs(settings, specs, figures=False, log=lambda _: None)
        outcomes[name] = {
            spec.name: (Path(settings.out_dir) / "runs" / spec.name / "metrics.csv").read_text().splitlines()
            for spec in specs
        }
    assert outcomes["serial"].keys() == outcomes[launcher].keys()
    for name, rows in outcomes["serial"].items():
        assert outcomes[launcher][name] == rows, name


def test_a_killed_lockstep_study_resumes_its_shard_and_matches_an_unbroken_one(tmp_path, monkeypatch):
    conditions = [
        {
            "name": "plain",
            "config": SMOKE,
            "overrides": ["agent.pavlovian.weight=0.0", "train.save_buffer=true"],
        },
        {"name": "biased", "config": SMOKE, "overrides": ["train.save_buffer=true"]},
        {"name": "tabular", "config": SMOKE, "overrides": ["agent.kind=tabular"]},
    ]
    whole_settings, whole_specs = load_study(
        write_study(tmp_path / "whole", lockstep_slots=2, workers=1, seeds=[0, 1], conditions=conditions)
    )
    run_specs(whole_settings, whole_specs, figures=False, log=lambda _: None)
    settings, specs = load_study(
        write_study(tmp_path / "killed", lockstep_slots=2, workers=1, seeds=[0, 1], conditions=conditions)
    )
    jobs = runner_module.plan_jobs(
        settings, specs, {s.name: Path(settings.out_dir) / "runs" / s.name for s in specs}
    )
    # The four deep runs share one shard; the tables train alone.
    assert sorted(len(job.specs) for job in jobs) == [1, 1, 4]
    real_save = LockstepTrainer.save_shard
    saves = []

    def killed_after_a_run_finished(self):
        path = real_save(self)
        saves.append(path)
        if len(saves) == 2:  # after the checkpoint that knows the first run finished
            raise KeyboardInterrupt
        return path

    monkeypatch.setattr(LockstepTrainer, "save_shard", killed_after_a_run_finished)
    with pytest.raises(KeyboardInterrupt):
        run_specs(settings, specs, figures=False, log=lambda _: None)
    monkeypatch.setattr(LockstepTrainer, "save_shard", real_save)
    out = Path(settings.out_dir)
    in_shard = [s for s in specs if s.condition != "tabular"]
    assert not any((out / "runs" / s.name / "wall_clock.json").exists() for s in in_shard)
    assert (out / "runs" / in_shard[0].name / "checkpoints" / "last.pt").exists()
    log = []
    run_specs(settings, specs, figures=False, log=log.append)
    assert all(run_status(s, out / "runs" / s.name) == "done" for s in specs)
    for spec in specs:
        with (out / "runs" / spec.name / "metrics.csv").open() as a:
            with (Path(whole_settings.out_dir) / "runs" / spec.name / "metrics.csv").open() as b:
                assert list(csv.DictReader(a)) == list(csv.DictReader(b)), spec.name
    # A third pass finds everything finished.
    log = []
    run_specs(settings, specs, figures=False, log=log.append)
    assert sum("skipped" in line for line in log) == len(specs)
    # A finished lockstep run cannot be extended: said before any compute.
    longer = [
        dataclasses.replace(
            s, config=dataclasses.replace(s.config, train=dataclasses.replace(s.config.train, episodes=8))
        )
        for s in specs
    ]
    with pytest.raises(ConfigError, match="cannot be extended"):
        run_specs(settings, longer, figures=False, log=lambda _: None)


def test_the_paper_conditions_all_train_in_lockstep_shards(tmp_path):
    """(i) to (iv) in lockstep shards; the tabular agent one run per job."""
    conditions = [
        {"name": name, "config": str(Path(f"configs/{name}.yaml").resolve())}
        for name in ("paper_instrumental", "paper_pavlovian", "paper_dyna", "paper_full", "paper_tabular")
    ] + [
        {
            "name": "faithful_pavlovian",
            "config": str(Path("configs/paper_faithful/paper_pavlovian.yaml").resolve()),
        }
    ]
    settings, specs = load_study(write_study(tmp_path, seeds=[0, 1, 2], conditions=conditions, workers=1))
    jobs = runner_module.plan_jobs(
        settings, specs, {s.name: Path(settings.out_dir) / "runs" / s.name for s in specs}
    )
    shards = sorted(sorted({s.condition for s in job.specs}) for job in jobs if job.shard_dir is not None)
    alone = sorted(job.specs[0].condition for job in jobs if job.shard_dir is None)
    # The paper-faithful (ii) differs from (i) only in w_P, which may differ within a shard;
    # the fading prior's (ii) also in its schedule and bias limit.
    assert shards == [
        ["faithful_pavlovian", "paper_instrumental"],
        ["paper_dyna"],
        ["paper_full"],
        ["paper_pavlovian"],
    ]
    assert alone == ["paper_tabular"] * 3


def test_shards_are_sized_by_what_runs_at_once(tmp_path):
    """The serial launcher runs one job at a time: its compatible runs form one shard (its
    slots refill); processes and Ray split them over their workers."""
    sizes = {}
    for launcher in ("serial", "processes"):
        path = write_study(tmp_path / launcher, launcher=launcher, workers=2, seeds=[0, 1, 2])
        settings, specs = load_study(path)
        run_dirs = {s.name: Path(settings.out_dir) / "runs" / s.name for s in specs}
        jobs = runner_module.plan_jobs(settings, specs, run_dirs, log=lambda _: None)
        sizes[launcher] = sorted(len(job.specs) for job in jobs)
    assert sizes == {"serial": [6], "processes": [3, 3]}


def test_runs_added_to_a_finished_lockstep_study_train_in_a_new_shard(tmp_path):
    plain = {"name": "plain", "config": SMOKE, "overrides": ["agent.pavlovian.weight=0.0"]}
    biased = {"name": "biased", "config": SMOKE}
    path = write_study(tmp_path, lockstep_slots=2, workers=1, conditions=[plain])
    settings, specs = load_study(path)
    run_specs(settings, specs, figures=False, log=lambda _: None)
    out = Path(settings.out_dir)
    first = {s.name: (out / "runs" / s.name / "metrics.csv").read_text() for s in specs}
    # The second condition differs only in w_P, so its runs join the same lockstep group.
    settings, specs = load_study(
        write_study(tmp_path, lockstep_slots=2, workers=1, conditions=[plain, biased])
    )
    log = []
    summary = run_specs(settings, specs, figures=False, log=log.append)
    assert sum("finished before, skipped" in line for line in log) == 2
    assert json.loads((out / "shards" / "group0_000_1" / "shard.json").read_text())["runs"] == [
        "biased_seed0",
        "biased_seed1",
    ]
    assert all(run_status(s, out / "runs" / s.name) == "done" for s in specs)
    for name, text in first.items():
        assert (out / "runs" / name / "metrics.csv").read_text() == text  # untouched
    assert [c["condition"] for c in summary["conditions"]] == ["plain", "biased"]


def test_recompetence_and_the_rise_of_w_are_measured_at_each_move_of_the_target():
    from pavrl.study.aggregate import after_switches

    # Moves at episodes 10 and 20 of 30. Competent again 4 episodes after the first move,
    # never in the second block (its length, 10, a lower bound).
    evaluations = [
        {"episode": str(e), "success_rate": str(1.0 if e in (8, 14, 18) else 0.0)} for e in range(2, 31, 2)
    ]
    weight = {e: 0.1 for e in range(1, 31)}
    weight.update({12: 0.5, 13: 0.7, 22: 0.3})  # rises of 0.6 and 0.2 within 5 episodes
    rows = [{"episode": str(e), "arbitration_weight": str(weight[e])} for e in range(1, 31)]
    recompetence, rise = after_switches(rows, evaluations, 10, competent=0.9)
    assert recompetence == pytest.approx((4 + 10) / 2)
    assert rise == pytest.approx((0.6 + 0.2) / 2)
    no_arbitration = [{**r, "arbitration_weight": ""} for r in rows]
    assert after_switches(no_arbitration, evaluations, 10, 0.9) == (pytest.approx(7.0), None)
    assert after_switches(rows, evaluations, 0, 0.9) == (None, None)


def test_the_final_evaluation_of_a_moving_target_run_is_where_its_last_episode_played():
    from pavrl.study.aggregate import final_evaluation
    from pavrl.study.config import RunSpec
    from pavrl.training.config import load_config

    # Moves every 4 of 16 episodes among 3 sites, slipping in odd blocks: episode 16 (the
    # 16th, block 3) played site 0 with slips.
    config = load_config(SMOKE, ["train.episodes=16", *NONSTATIONARY])
    spec = RunSpec("moving", 0, config)

    def row(episode: int, block: int) -> dict:
        return {"episode": str(episode), "target_site": str(block % 3), "slipping": str(block % 2)}

    # As runs logged before the fix: the evaluation after the budget played block 4.
    old = [row(12, 3), row(14, 3), row(16, 4)]
    assert final_evaluation(spec, old)["episode"] == "14"
    assert final_evaluation(spec, [*old[:2], row(16, 3)])["episode"] == "16"
    # Without slips the logged slipping is 0 in every block.
    still = load_config(SMOKE, ["train.episodes=16", *NONSTATIONARY[:2]])
    rows = [{**r, "slipping": "0"} for r in old]
    assert final_evaluation(RunSpec("moving", 0, still), rows)["episode"] == "14"
    assert final_evaluation(RunSpec("still", 0, load_config(SMOKE)), old)["episode"] == "16"


def test_the_target_moves_figure_aligns_w_and_success_to_each_move(tmp_path):
    from pavrl.plots import MOVE_LEAD_EPISODES, _latest_evaluations, _move_windows, target_moves_figure

    # Column k holds the value after k + 1 episodes: the window's x = 0 is the last episode
    # at the old site, x = 1 the first at the new one.
    episodes = np.arange(1, 31, dtype=float)[None].repeat(2, axis=0)
    x, windows = _move_windows(episodes, [10, 20], block=10)
    assert x[0] == -MOVE_LEAD_EPISODES and x[-1] == 9
    assert windows.shape == (4, len(x))
    assert windows[:, x == 0].ravel().tolist() == [10, 10, 20, 20]
    assert windows[:, x == 1].ravel().tolist() == [11, 11, 21, 21]
    # Evaluations where each run's fall (run 1's a step later): the latest one at or before x.
    at = np.array([[6, 8, 10, 12], [7, 9, 11, 13]])
    rate = np.array([[0.0, 0.25, 0.5, 1.0], [0.0, 0.25, 0.5, 1.0]])
    x, success = _latest_evaluations(at, rate, [10], block=3)
    assert x.tolist() == list(range(-MOVE_LEAD_EPISODES, 3))
    assert np.isnan(success[:, x == -5]).all()  # before either run's first evaluation
    assert success[:, x >= -1].tolist() == [[0.25, 0.5, 0.5, 1.0], [0.25, 0.25, 0.5, 0.5]]
    # A study folder whose target moves after 10 and 20 of 30 episodes, and one where it stays:
    # the schedule comes from the runs' own config.yaml (metrics.csv does not log the site).
    settings = {"seeds": [0, 1], "conditions": [{"name": "plain"}, {"name": "full"}]}
    for moving in (True, False):
        study = tmp_path / ("moving" if moving else "still")
        run_config = {"train": {"episodes": 30}}
        if moving:
            run_config["env"] = {"target_switch_episodes": 10, "task": {"target_sites": [[30, 21], [30, 4]]}}
        for c in ("plain", "full"):
            (study / "runs" / f"{c}_seed0").mkdir(parents=True)
            (study / "runs" / f"{c}_seed0" / "config.yaml").write_text(yaml.safe_dump(run_config))
        metrics = [
            {"condition": c, "seed": seed, "episode": e, "arbitration_weight": 0.1 if c == "full" else ""}
            for c in ("plain", "full")
            for seed in (0, 1)
            for e in range(1, 31)
        ]
        evaluations = [
            {"condition": c, "seed": seed, "episode": e, "success_rate": float(e % 10 > 4), "served": 1}
            for c in ("plain", "full")
            for seed in (0, 1)
            for e in range(0, 31, 2)
        ]
        for name, rows in (("metrics.csv", metrics), ("evaluations.csv", evaluations)):
            with (study / name).open("w", newline="") as handle:
                writer = csv.DictWriter(handle, list(rows[0]))
                writer.writeheader()
                writer.writerows(rows)
        path = target_moves_figure(study, settings)
        if moving:
            assert path == study / "target_moves.png" and path.read_bytes()[:4] == b"\x89PNG"
        else:
            assert path is None and not (study / "target_moves.png").exists()


def test_the_value_contrast_compares_cells_with_the_free_cells_around_them():
    from pavrl.study.aggregate import value_contrast

    cells = np.zeros((7, 7), dtype=bool)
    cells[3, 3] = True
    free = np.ones((7, 7), dtype=bool)
    free[5, :] = False  # a row of obstacles, two rows off: inside the ring
    values = np.zeros((2, 7, 7))
    values[:, 3, 3] = 5.0
    values[:, 1, 1] = 1.0  # two cells off: in the ring
    values[:, 6, 6] = 100.0  # three cells off: outside it
    values[:, 5, 3] = -50.0  # an obstacle: not counted
    assert value_contrast(values, cells, free) == pytest.approx(5.0 - 1.0 / 19)
    assert value_contrast(values, np.zeros_like(cells), free) is None  # no such cells


WORKER_JOB = """
import os, sys, time
from pathlib import Path

def job(folder):
    Path(folder, "worker.pid").write_text(str(os.getpid()))
    time.sleep(120)

if __name__ == "__main__":
    from pavrl.study.executors import ProcessExecutor
    list(ProcessExecutor(1).run(job, [sys.argv[1]]))
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="workers end with their parent on Linux")
def test_the_workers_of_a_killed_study_end_with_it(tmp_path):
    """A study killed by SIGKILL (no cleanup runs) takes its local worker processes with it,
    instead of leaving them training into its folders."""
    (tmp_path / "killed_study.py").write_text(WORKER_JOB)
    study = subprocess.Popen([sys.executable, "killed_study.py", str(tmp_path)], cwd=tmp_path)
    pid_file = tmp_path / "worker.pid"
    try:
        deadline = time.monotonic() + 120
        while not pid_file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        assert pid_file.exists(), "the worker never started"
        worker = int(pid_file.read_text())
        study.send_signal(signal.SIGKILL)
        study.wait()
        deadline = time.monotonic() + 30
        while Path(f"/proc/{worker}").exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        status = Path(f"/proc/{worker}/status")
        alive = status.exists() and "zombie" not in status.read_text()
        if alive:
            os.kill(worker, signal.SIGKILL)
        assert not alive, "the worker outlived its killed study"
    finally:
        study.kill()


def test_a_ray_study_without_ray_is_refused_in_one_line_before_any_compute(tmp_path, cli):
    import importlib.util

    if importlib.util.find_spec("ray") is not None:
        pytest.skip("Ray is installed here")
    path = write_study(tmp_path, launcher="ray")
    code, err = cli("study", path, pavrl=True)
    assert code == 2 and "needs Ray, which is not installed" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "study" / "runs").exists()
