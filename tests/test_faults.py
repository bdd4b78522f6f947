"""Faults and bad input lose nothing: run locks, failed writes, resume validation, checkpoint
integrity, names and sizes, strict actions, study wall clocks."""

import csv
import errno
import json
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from pavrl import files
from pavrl.envs.gym_env import UAVLocalizationEnv
from pavrl.envs.pettingzoo_env import parallel_env
from pavrl.files import CsvAppender, WriteError, describe
from pavrl.study.config import RunSpec
from pavrl.study.runner import train_run
from pavrl.training.checkpoint import CheckpointError, content_digest, load_checkpoint
from pavrl.training.config import RESUMABLE_KEYS, ConfigError, load_config
from pavrl.training.evaluate import load_agent
from pavrl.training.metrics import MetricsLogger
from pavrl.training.runlock import RunLock, RunLockedError
from pavrl.training.trainer import Trainer

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "configs" / "smoke.yaml"
QUICK = ("train.episodes=4", "train.eval_episodes=1", "train.checkpoint_every=4")


def smoke_config(tmp_path, *overrides):
    return load_config(SMOKE, [f"train.runs_dir={tmp_path}", *QUICK, *overrides])


def run_cli(*args, preexec_fn=None, wait=True):
    command = [sys.executable, str(ROOT / "train.py"), *map(str, args)]
    if not wait:
        return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    return subprocess.run(
        command, capture_output=True, text=True, cwd=ROOT, timeout=300, preexec_fn=preexec_fn
    )


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A finished smoke run (4 episodes, one checkpoint), copied fresh for each test that changes it."""
    folder = tmp_path_factory.mktemp("trained")
    Trainer(smoke_config(folder)).train()
    return folder / "smoke"


def copy_run(run_dir: Path, to: Path) -> Path:
    shutil.copytree(run_dir, to)
    return to


# ------------------------------------------------------------------ locks
def hold_lock(folder: Path) -> subprocess.Popen:
    """Another process holding ``folder``'s lock until it is killed."""
    code = (
        "import sys; from pavrl.training.runlock import RunLock; "
        f"RunLock({str(folder)!r}).acquire(); print('held', flush=True); sys.stdin.read()"
    )
    holder = subprocess.Popen(
        [sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    assert holder.stdout.readline().strip() == "held"
    return holder


def test_a_run_folder_held_by_a_live_process_is_refused_and_a_dead_ones_lock_taken_over(tmp_path, cli):
    folder = tmp_path / "dup"
    holder = hold_lock(folder)
    try:
        code, err = cli("--config", SMOKE, f"train.runs_dir={tmp_path}", "train.name=dup", *QUICK)
        assert code == 2, err
        assert f"in use by pid {holder.pid}" in err
        assert not (folder / "config.yaml").exists() and not (folder / "metrics.csv").exists()
    finally:
        holder.kill()
        holder.wait()
    code, err = cli("--config", SMOKE, f"train.runs_dir={tmp_path}", "train.name=dup", *QUICK)
    assert code == 0, err
    assert f"took over the lock left by pid {holder.pid}" in err
    # A clean end releases the lock: the next holder takes it without a takeover.
    with RunLock(folder) as lock:
        assert lock.took_over is None


def test_two_runs_started_under_one_name_one_trains_and_the_other_is_refused(tmp_path):
    args = ("--config", SMOKE, f"train.runs_dir={tmp_path}", "train.name=dup", "train.episodes=8")
    first, second = run_cli(*args, wait=False), run_cli(*args, "train.seed=7", wait=False)
    outcomes = sorted((process.wait(timeout=300), process.stderr.read()) for process in (first, second))
    assert [code for code, _ in outcomes] == [0, 2], outcomes
    assert "Traceback" not in outcomes[1][1]
    with (tmp_path / "dup" / "metrics.csv").open() as handle:
        episodes = [int(r["episode"]) for r in csv.DictReader(handle)]
    assert episodes == list(range(1, len(episodes) + 1)) and len(episodes) >= 8
    seeds = {
        load_checkpoint(p)["config"]["train"]["seed"] for p in (tmp_path / "dup" / "checkpoints").glob("*.pt")
    }
    assert len(seeds) == 1, "every checkpoint belongs to one run"


def test_a_resume_of_a_run_in_training_is_refused(trained, tmp_path):
    run_dir = copy_run(trained, tmp_path / "run")
    with RunLock(run_dir):  # this process trains it (a second descriptor conflicts like a second process)
        with pytest.raises(RunLockedError, match=f"in use by pid {os.getpid()}"):
            Trainer.resume(run_dir, {"train.episodes": 8})


def test_a_study_folder_has_one_process(tmp_path):
    from pavrl.study.config import StudySettings
    from pavrl.study.runner import run_specs

    out = tmp_path / "study"
    holder = hold_lock(out)
    try:
        specs = [RunSpec("c", 0, smoke_config(tmp_path))]
        with pytest.raises(RunLockedError, match="this study is in use"):
            run_specs(StudySettings(out_dir=str(out)), specs, figures=False)
    finally:
        holder.kill()
        holder.wait()


# ------------------------------------------------------------------ writes
def test_write_errors_name_the_path_and_the_cause():
    error = describe(OSError(errno.ENOSPC, "No space left on device"), "runs/x/checkpoints")
    assert str(error) == "[Errno 28] no space left on device: runs/x/checkpoints"
    assert isinstance(error, WriteError)


def test_a_failed_rewrite_on_resume_keeps_both_tables_whole(trained, tmp_path, monkeypatch):
    run_dir = copy_run(trained, tmp_path / "run")
    before = {name: (run_dir / name).read_bytes() for name in ("metrics.csv", "evaluations.csv")}
    assert all(before.values())

    def full_disk(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(files.os, "fsync", full_disk)
    with pytest.raises(WriteError, match="no space left on device: .*metrics.csv"):
        MetricsLogger(run_dir, resume_rows=2)
    for name, data in before.items():
        assert (run_dir / name).read_bytes() == data
    assert not list(run_dir.glob(".*.tmp")), "the partial file is removed"


def test_a_row_whose_write_fails_is_cut_off_again(tmp_path, monkeypatch):
    table = CsvAppender(tmp_path / "t.csv", ("episode", "x"), [{"episode": 1, "x": 0.5}])
    before = (tmp_path / "t.csv").read_bytes()
    real_write = os.write

    def half_then_full(fd, data):
        real_write(fd, data[: len(data) // 2])
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(files.os, "write", half_then_full)
    with pytest.raises(WriteError, match="no space left"):
        table.append({"episode": 2, "x": 0.25})
    monkeypatch.setattr(files.os, "write", real_write)
    assert (tmp_path / "t.csv").read_bytes() == before
    table.append({"episode": 2, "x": 0.25})
    table.close()
    assert (tmp_path / "t.csv").read_text().splitlines()[-1] == "2,0.25"


def _file_size_limit(limit: int):
    def limit_files():
        # A write past the limit fails with EFBIG, as one past a full disk fails with ENOSPC.
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return limit_files


def test_a_checkpoint_that_cannot_be_written_stops_the_run_and_keeps_the_last_good_one(trained, tmp_path):
    run_dir = copy_run(trained, tmp_path / "run")
    last = run_dir / "checkpoints" / "last.pt"
    good = last.read_bytes()
    rows = (run_dir / "metrics.csv").read_text().splitlines()
    # The replay buffer makes the next checkpoint larger than the limit; the tables fit.
    result = run_cli(
        "--resume",
        run_dir,
        "train.episodes=8",
        "train.save_buffer=true",
        preexec_fn=_file_size_limit(int(len(good) * 1.2)),
    )
    assert result.returncode == 3, result.stderr
    line = result.stderr.strip().splitlines()[-1]
    assert "file too large: " in line and "checkpoints" in line and "Traceback" not in result.stderr
    assert last.read_bytes() == good
    assert not list((run_dir / "checkpoints").glob(".*.tmp")), "no partial checkpoint is left"
    after = (run_dir / "metrics.csv").read_text().splitlines()
    assert after[: len(rows)] == rows and len(after) > len(rows), "every row is kept, new ones too"
    load_checkpoint(run_dir)  # still whole


# ------------------------------------------------------------------ resume validation
@pytest.mark.parametrize(
    "override, key",
    [
        ("env.map=generated:16x16:0", "env.map"),
        ("env.num_envs=8", "env.num_envs"),
        ("agent.network.hidden=32", "agent.network.hidden"),
        ("agent.kind=tabular", "agent.kind"),
        ("agent.dqn.lr=0.1", "agent.dqn.lr"),
        ("train.seed=3", "train.seed"),
    ],
)
def test_a_resume_that_changes_the_saved_state_is_refused_naming_the_key(trained, cli, override, key):
    def files_now():
        return {
            p: (p.stat().st_mtime_ns, p.read_bytes())
            for p in trained.rglob("*")
            if p.is_file() and p.name != ".lock"
        }

    before = files_now()
    code, err = cli("--resume", trained, override)
    assert code == 2, err
    assert f"{key} cannot change on resume" in err
    assert files_now() == before, "nothing saved was touched"


@pytest.mark.parametrize("key", RESUMABLE_KEYS)
def test_the_documented_resumable_options_may_change(trained, tmp_path, key):
    values = {
        "train.episodes": 5,
        "train.max_env_steps": 10_000,
        "train.checkpoint_every": 2,
        "train.keep_checkpoints": 1,
        "train.snapshot_episodes": [5],
        "train.save_buffer": True,
        "train.eval_episodes": 2,
        "train.eval_temperature": 0.1,
        "train.eval_network": "target",
        "train.progress_seconds": 1.0,
        "train.threads": 1,
    }
    run_dir = copy_run(trained, tmp_path / "run")
    trainer = Trainer.resume(run_dir, {key: values[key]})
    trainer.lock.release()
    value = getattr(trainer.config.train, key.split(".")[1])
    assert value == (tuple(values[key]) if isinstance(values[key], list) else values[key])
    guarantees = (ROOT / "docs" / "reliability.md").read_text()
    assert f"`{key}`" in guarantees, f"{key} is listed in the guarantees (docs/reliability.md)"


def _rewrite(source: Path, to: Path, change, digest: bool = True) -> Path:
    """``source`` changed by ``change``, written to ``to`` as pavrl writes checkpoints (with
    the changed content's digest, as a run that diverged would), or (``digest`` False) with
    the old digest, as a file altered after it was written."""
    if not digest:
        state = torch.load(source, weights_only=True)
        change(state)
        torch.save(state, to)
        return to
    state = load_checkpoint(source)
    del state["path"]
    change(state)
    state["digest"] = content_digest(state)  # save_checkpoint itself refuses non-finite state
    torch.save(state, to)
    return to


def _drop_engine(state):
    del state["engine"]


def _nan_weight(state):
    name = next(iter(state["agent"]["network"]))
    state["agent"]["network"][name] = state["agent"]["network"][name] * float("nan")


def _wrong_shape(state):
    name = next(iter(state["agent"]["network"]))
    state["agent"]["network"][name] = torch.zeros(3, 3)


def _negative_episodes(state):
    state["counters"]["episodes"] = -5


def _more_episodes_than_rows(state):
    state["counters"]["episodes"] = 90


def _truncated_engine(state):
    state["engine"]["cell"] = state["engine"]["cell"][:1]


def _altered_weight(state):
    name = next(iter(state["agent"]["network"]))
    state["agent"]["network"][name] = state["agent"]["network"][name] + 0.01


@pytest.mark.parametrize(
    "change, digest, message, evaluate_too",
    [
        (_drop_engine, True, "lacks 'engine'", False),  # evaluation needs no engine state
        (_nan_weight, True, r"agent\.network\..*non-finite", True),
        (_wrong_shape, True, "saved state does not fit", False),  # --evaluate: "weights do not fit"
        (_altered_weight, False, "does not match its digest", True),
        (_negative_episodes, True, r"counters\.episodes = -5 is not a whole number >= 0", True),
        (_more_episodes_than_rows, True, "counts 90 episodes, but .*metrics.csv holds 4 rows", False),
        (_truncated_engine, True, r"saved env state's cell is \(1, 4\)", False),
    ],
    ids=[
        "no engine",
        "NaN weights",
        "wrong shape",
        "altered after writing",
        "negative episodes",
        "more episodes than rows",
        "truncated engine state",
    ],
)
def test_bad_checkpoints_are_refused_cleanly_by_resume_and_evaluate(
    trained, tmp_path, cli, change, digest, message, evaluate_too
):
    run_dir = copy_run(trained, tmp_path / "run")
    last = run_dir / "checkpoints" / "last.pt"
    os.unlink(last)  # a hard link to the checkpoint file: replace it alone
    _rewrite(run_dir / "checkpoints" / "ckpt_0000004.pt", last, change, digest)
    commands = [("--resume", run_dir, "train.episodes=8"), ("--evaluate", last, "--episodes", 1)]
    for args in commands[: 1 + evaluate_too]:
        code, err = cli(*args)
        assert code == 2 and re.search(message, err), err
    code, err = cli(*commands[1])
    evaluation_needs_none_of_it = (_drop_engine, _more_episodes_than_rows, _truncated_engine)
    assert code == (0 if change in evaluation_needs_none_of_it else 2), err


def test_nan_weights_are_refused_by_load_agent_naming_the_tensor(trained, tmp_path):
    def nan_optimizer_state(state):
        moments = state["stacked"]["optimizer"]["exp_avg"]["network"]
        while isinstance(moments, dict):  # the first leaf of the nested moments
            parent, key = moments, next(iter(moments))
            moments = moments[key]
        parent[key] = torch.full_like(moments, float("inf"))

    for change, where in (
        (_nan_weight, "agent.network."),
        (nan_optimizer_state, "stacked.optimizer.exp_avg.network."),
    ):
        path = _rewrite(trained / "checkpoints" / "last.pt", tmp_path / "bad.pt", change)
        with pytest.raises(CheckpointError, match=where.replace(".", r"\.")):
            load_agent(path)


def test_a_tabular_run_whose_map_file_changed_is_refused(tmp_path, cli):
    grid = tmp_path / "grid.txt"
    grid.write_text("#########\n#1..#..T#\n#2......#\n#########\n")
    config = smoke_config(tmp_path, "agent.kind=tabular", f"env.map={grid}", "train.eval_episodes=1")
    Trainer(config).train()
    grid.write_text("#########\n#1.....T#\n#2..#...#\n#########\n")  # same size, another layout
    code, err = cli("--resume", tmp_path / "smoke", "train.episodes=8")
    assert code == 2 and "another map" in err, err


# ------------------------------------------------------------------ names, sizes, reports
@pytest.mark.parametrize("name", ["..", ".", "a/b", "../up", ""])
def test_run_names_must_be_plain(name):
    with pytest.raises(ConfigError, match="must be a plain folder name"):
        load_config(SMOKE, [f"train.name={name!r}" if name else "train.name=''"])


@pytest.mark.parametrize(
    "overrides, key",
    [
        (["train.buffer_size=1000000000"], "train.buffer_size = 1000000000"),
        (["agent.model.enabled=true", "agent.model.hidden=65536"], "agent.model.hidden = 65536"),
    ],
)
def test_a_config_that_cannot_fit_in_memory_is_refused_before_anything_is_made(tmp_path, cli, overrides, key):
    code, err = cli("--config", SMOKE, f"train.runs_dir={tmp_path}", *overrides)
    assert code == 2 and key in err and "needs about" in err, err
    assert not (tmp_path / "smoke").exists()


def test_a_lockstep_shard_that_cannot_fit_in_memory_is_refused(tmp_path):
    from pavrl.training.lockstep import LockstepRun, LockstepTrainer

    # 8 runs of 10^8 transitions: about 8 x 1.7 TB of replay.
    config = smoke_config(tmp_path, "train.buffer_size=100000000")
    runs = [LockstepRun(config, tmp_path / f"run{k}") for k in range(8)]
    with pytest.raises(ConfigError, match="train.buffer_size = 100000000"):
        LockstepTrainer(runs)
    assert not any(tmp_path.iterdir())


def test_eval_json_of_a_loose_checkpoint_goes_beside_it(trained, tmp_path, cli):
    loose = tmp_path / "elsewhere" / "policy.pt"
    loose.parent.mkdir()
    loose.write_bytes((trained / "checkpoints" / "best.pt").read_bytes())
    code, err = cli("--evaluate", loose, "--episodes", 1)
    assert code == 0, err
    assert (loose.parent / "eval.json").exists() and not (tmp_path / "eval.json").exists()


# ------------------------------------------------------------------ actions
BAD_ACTIONS = [2.7, "3", True, None, float("nan"), 5, -1, np.float32(1.0), torch.tensor(1.5), np.bool_(True)]


@pytest.mark.parametrize("bad", BAD_ACTIONS, ids=repr)
def test_pettingzoo_and_gymnasium_refuse_anything_but_an_integer_action(bad):
    env = parallel_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action of uav_1 must"):
        env.step({a: bad if a == "uav_1" else 0 for a in env.agents})
    single = UAVLocalizationEnv()
    single.reset(seed=0)
    with pytest.raises(ValueError, match="action of uav_0 must"):
        single.step(bad)


def test_integer_actions_of_every_kind_are_taken():
    env = parallel_env()
    env.reset(seed=0)
    kinds = [1, np.int64(2), np.array(3, dtype=np.int8), torch.tensor(4)]
    env.step(dict(zip(env.agents, kinds, strict=True)))
    with pytest.raises(ValueError, match=r"unknown agents \['uav_9'\]"):
        env.step({**dict.fromkeys(env.agents, 0), "uav_9": 0})
    with pytest.raises(ValueError, match="missing for agents"):
        env.step({"uav_0": 0})


@pytest.mark.parametrize(
    "actions, message",
    [
        (torch.full((1, 4), 2.7), "integer dtype"),
        (torch.full((1, 4), -0.5), "integer dtype"),
        (torch.ones(1, 4, dtype=torch.bool), "integer dtype"),
        (np.array([["up"] * 4]), "integer dtype"),
        (torch.zeros(1, 3, dtype=torch.long), "shape"),
        (torch.tensor([[0, 0, 9, 0]]), r"got 9 at \[env, agent\] \[0, 2\]"),
    ],
)
def test_the_engine_requires_integer_actions_of_the_right_shape(actions, message):
    env = parallel_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.engine.step(actions)


# ------------------------------------------------------------------ study bookkeeping
def test_a_resumed_study_run_counts_the_time_of_all_its_sessions(tmp_path):
    first = Trainer(smoke_config(tmp_path, "train.name=c_seed0"))
    first.train()
    earlier = load_checkpoint(first.run_dir)["counters"]["wall_clock_s"]
    assert earlier > 0
    started = time.perf_counter()
    spec = RunSpec("c", 0, smoke_config(tmp_path, "train.name=c_seed0", "train.episodes=8"))
    seconds = train_run(spec, first.run_dir)
    this_session = time.perf_counter() - started
    assert earlier < seconds <= earlier + this_session
    assert json.loads((first.run_dir / "wall_clock.json").read_text())["seconds"] == seconds


def test_a_failed_link_to_last_pt_is_a_write_error_and_keeps_the_old_one(trained, tmp_path, monkeypatch):
    from pavrl.training import checkpoint as checkpoint_module
    from pavrl.training.checkpoint import CheckpointManager

    run_dir = copy_run(trained, tmp_path / "run")
    last = run_dir / "checkpoints" / "last.pt"
    before = last.read_bytes()
    state = load_checkpoint(last)
    for key in ("path", "format", "version", "library", "best_score"):
        state.pop(key, None)

    def no_links(source, target):
        raise OSError(errno.EMLINK, "Too many links")

    monkeypatch.setattr(checkpoint_module.os, "link", no_links)
    manager = CheckpointManager(run_dir / "checkpoints", keep=3)
    with pytest.raises(WriteError, match="too many links: .*last.pt"):
        manager.save(state, 99, None)
    assert last.read_bytes() == before
    assert not list((run_dir / "checkpoints").glob(".*.tmp"))


def test_a_repeated_yaml_key_is_refused_with_the_file_and_both_lines(tmp_path, cli):
    config = tmp_path / "dup.yaml"
    config.write_text("train:\n  episodes: 4\n  seed: 1\n  episodes: 8\n")
    code, err = cli("--config", config)
    assert (
        code == 2
        and err.strip() == f"train.py: error: {config}, line 4: key 'episodes' is repeated (first at line 2)"
    )
    study = tmp_path / "study.yaml"
    study.write_text("study:\n  seeds: [0]\n  seeds: [1]\n  conditions: []\n")
    code, err = cli("--config", study)
    assert code == 2 and "line 3: key 'seeds' is repeated (first at line 2)" in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("option", ["--pavlovian-weight", "--temperature"])
@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_a_nan_or_infinite_number_on_the_command_line_is_refused(trained, cli, option, value):
    code, err = cli("--evaluate", trained, f"{option}={value}")  # (-inf alone reads as an option)
    assert code == 2 and f"argument {option}: '{value}' is not a finite number" in err


def test_eval_json_is_json_whatever_the_numbers(tmp_path):
    from pavrl.training.evaluate import write_report

    path = tmp_path / "eval.json"
    write_report({"success_rate": 0.5, "median_action_gap": float("nan"), "mean_steps": float("inf")}, path)
    report = json.loads(
        path.read_text(), parse_constant=lambda name: pytest.fail(f"bare {name} in eval.json")
    )
    assert (
        report["median_action_gap"] is None and report["mean_steps"] is None and report["success_rate"] == 0.5
    )


@pytest.mark.parametrize("seed", [-1, 2**31, 2**70])
def test_seeds_out_of_range_are_one_line_everywhere(tmp_path, cli, seed):
    from pavrl.envs import TorchRLLocalization
    from pavrl.study.config import load_study

    code, err = cli("--config", "configs/smoke.yaml", f"train.seed={seed}", f"train.runs_dir={tmp_path}")
    assert (
        code == 2 and "train.seed" in err and "[0, 2147483647]" in err and len(err.strip().splitlines()) == 1
    )
    study = tmp_path / "study.yaml"
    smoke = Path("configs/smoke.yaml").resolve()
    conditions = f"  conditions:\n    - name: a\n      config: {smoke}\n"
    study.write_text(f"study:\n  out_dir: {tmp_path / 'out'}\n  seeds: [{seed}]\n{conditions}")
    with pytest.raises(ConfigError, match=r"study.seeds must be an integer in \[0, 2147483647\]"):
        load_study(study)
    fronts = [
        lambda: parallel_env("paper").reset(seed=seed),
        lambda: UAVLocalizationEnv().reset(seed=seed),
        lambda: TorchRLLocalization("paper", num_envs=1).set_seed(seed),
    ]
    for front in fronts:
        with pytest.raises(ValueError, match=r"seed must be an integer in \[0, 2147483647\]"):
            front()


def test_a_folder_with_checkpoints_or_rows_is_never_started_afresh(trained, tmp_path, cli):
    run_dir = copy_run(trained, tmp_path / "smoke")
    (run_dir / "checkpoints" / "last.pt").unlink()
    metrics = (run_dir / "metrics.csv").read_text()
    code, err = cli("--config", SMOKE, f"train.runs_dir={tmp_path}", *QUICK)
    assert code == 2 and "already holds a run (2 checkpoint files (best.pt, ckpt_0000004.pt" in err, err
    assert "metrics.csv with 4 rows" in err
    assert (run_dir / "metrics.csv").read_text() == metrics, "nothing was overwritten"
    shutil.rmtree(run_dir / "checkpoints")
    code, err = cli("--config", SMOKE, f"train.runs_dir={tmp_path}", *QUICK)
    assert code == 2 and "already holds a run (metrics.csv with 4 rows" in err
    assert (run_dir / "metrics.csv").read_text() == metrics


def test_resume_continues_from_the_newest_intact_checkpoint_whichever_file_it_is(tmp_path, cli):
    Trainer(
        smoke_config(tmp_path, "train.checkpoint_every=2", "train.keep_checkpoints=5", "env.num_envs=1")
    ).train()
    run_dir = tmp_path / "smoke"
    checkpoints = run_dir / "checkpoints"
    assert (checkpoints / "ckpt_0000004.pt").exists() and (checkpoints / "ckpt_0000002.pt").exists()
    (checkpoints / "last.pt").unlink()  # the window between a checkpoint's rename and its link
    code, err = cli("--resume", run_dir, "train.episodes=6")
    assert code == 0, err
    # The newest (now episode 6, last.pt its link) truncated: the previous one, said so.
    newest = checkpoints / "ckpt_0000006.pt"
    data = newest.read_bytes()
    newest.write_bytes(data[: len(data) // 2])  # last.pt is the same file
    state = load_checkpoint(run_dir)
    assert state["counters"]["episodes"] == 4 and state["path"].endswith("ckpt_0000004.pt")
    code, err = cli("--resume", run_dir, "train.episodes=8")
    assert code == 0 and "using " in err and "ckpt_0000004.pt, the newest intact checkpoint" in err, err


def test_a_map_is_known_by_its_contents_on_resume(tmp_path, cli, monkeypatch):
    source = (ROOT / "configs" / "maps" / "paper.txt").read_text()
    lines = source.splitlines()
    row = next(i for i, line in enumerate(lines) if "T" in line)
    column = lines[row].index("T")
    lines[row] = lines[row][:column] + ".T" + lines[row][column + 2 :]
    moved = "\n".join(lines) + "\n"  # the target one cell to the right
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "mine.txt").write_text(source)
    monkeypatch.chdir(tmp_path)
    code, err = cli("--config", SMOKE, "env.map=maps/mine.txt", "train.runs_dir=runs", *QUICK)
    assert code == 0, err
    run_dir = tmp_path / "runs" / "smoke"
    # Resumed from another folder, where the relative env.map is another file: refused.
    other = tmp_path / "elsewhere"
    (other / "maps").mkdir(parents=True)
    (other / "maps" / "mine.txt").write_text(moved)
    monkeypatch.chdir(other)
    code, err = cli("--resume", run_dir, "train.episodes=8")
    assert code == 2 and "the run trained on map 'maps/mine.txt'" in err and "another map" in err, err
    assert str(tmp_path / "maps" / "mine.txt") in err and str(other / "maps" / "mine.txt") in err
    assert len(err.strip().splitlines()) == 1
    # The same contents there: the same map.
    (other / "maps" / "mine.txt").write_text(source)
    code, err = cli("--resume", run_dir, "train.episodes=8")
    assert code == 0, err
    # The file the run reads edited in place: refused.
    (other / "maps" / "mine.txt").write_text(moved)
    code, err = cli("--resume", run_dir, "train.episodes=12")
    assert code == 2 and "another map" in err, err


def test_a_resume_with_a_new_budget_continues_the_same_schedules(tmp_path):
    """The cue phase and w_P's fade are shares of the episodes planned when the run started:
    resumed with a longer budget, a run matches the unbroken run of that length with the
    first plan's schedules, not one whose schedules stretch."""
    fading = ("agent.pavlovian.fade_fraction=0.5", "agent.pavlovian.cues.learning_fraction=0.5")
    short = smoke_config(tmp_path / "broken", *fading, "train.save_buffer=true", "env.num_envs=2")
    Trainer(short).train()
    run_dir = tmp_path / "broken" / "smoke"
    trainer = Trainer.resume(run_dir, {"train.episodes": 8})
    assert trainer.config.train.schedule_episodes == 4 and trainer.cue_learning_episodes == 2
    trainer.train()
    whole = load_config(
        SMOKE,
        [f"train.runs_dir={tmp_path / 'whole'}", *QUICK, *fading, "train.save_buffer=true", "env.num_envs=2"]
        + ["train.episodes=8", "train.schedule_episodes=4"],
    )
    Trainer(whole).train()

    def rows(folder):
        with (folder / "metrics.csv").open() as handle:
            return [{k: v for k, v in r.items() if "second" not in k} for r in csv.DictReader(handle)]

    assert rows(run_dir) == rows(tmp_path / "whole" / "smoke")
    with (run_dir / "evaluations.csv").open() as handle:
        weights = [float(r["pavlovian_weight"]) for r in csv.DictReader(handle)]
    assert weights[-1] == 0.0  # faded out by episode 2 of the first plan


def test_a_damaged_metrics_row_on_resume_names_the_file_and_line(trained, tmp_path, cli):
    run_dir = copy_run(trained, tmp_path / "run")
    metrics = run_dir / "metrics.csv"
    lines = metrics.read_text().splitlines()
    metrics.write_text("\n".join([*lines[:2], "garbage", *lines[2:]]) + "\n")
    code, err = cli("--resume", run_dir, "train.episodes=6")
    assert code == 2 and f"{metrics}, line 3: a damaged row ('garbage')" in err, err
    assert len(err.strip().splitlines()) == 1
    # A last row cut short by a kill mid-append (after every checkpoint) is dropped.
    metrics.write_text("\n".join(lines) + "\n" + lines[-1][:7])
    code, err = cli("--resume", run_dir, "train.episodes=6")
    assert code == 0, err


def _read_only(monkeypatch, folder: Path) -> None:
    """Every write, rename, link and removal under ``folder`` fails as on a read-only file
    system (EROFS), cleanups included (root ignores permission bits, so they are simulated)."""
    import pathlib

    def refuses(path) -> bool:
        return str(Path(path).resolve()).startswith(str(folder.resolve()))

    def failing(real, *where):
        def call(*args, **kwargs):
            if any(refuses(args[i]) for i in where):
                raise OSError(errno.EROFS, "Read-only file system")
            return real(*args, **kwargs)

        return call

    monkeypatch.setattr(os, "replace", failing(os.replace, 0, 1))
    monkeypatch.setattr(os, "link", failing(os.link, 1))
    monkeypatch.setattr(pathlib.Path, "unlink", failing(pathlib.Path.unlink, 0))
    monkeypatch.setattr(pathlib.Path, "open", failing(pathlib.Path.open, 0))
    monkeypatch.setattr(pathlib.Path, "write_bytes", failing(pathlib.Path.write_bytes, 0))


def test_a_read_only_checkpoint_folder_ends_in_one_line_and_exit_code_3(tmp_path, cli, monkeypatch):
    (tmp_path / "smoke" / "checkpoints").mkdir(parents=True)
    _read_only(monkeypatch, tmp_path / "smoke" / "checkpoints")
    code, err = cli("--config", SMOKE, f"train.runs_dir={tmp_path}", *QUICK)
    assert code == 3, err
    (line,) = [line for line in err.strip().splitlines() if "[torchrl]" not in line]
    assert line.startswith("train.py: write failed: ") and "read-only file system: " in line, line
    assert "checkpoints" in line
    assert "Traceback" not in err


def test_evaluation_outputs_in_a_read_only_folder_are_refused_before_the_episodes(
    trained, tmp_path, cli, monkeypatch
):
    out = tmp_path / "read_only"
    out.mkdir()
    _read_only(monkeypatch, out)
    import pavrl.training.evaluate as evaluation

    monkeypatch.setattr(evaluation, "evaluate_greedy", lambda *a, **k: pytest.fail("evaluated first"))
    for option in ("--render", "--out"):
        code, err = cli("--evaluate", trained, option, out / "result.png")
        assert code == 3 and "read-only file system" in err and str(out) in err, err
        assert len(err.strip().splitlines()) == 1


def test_a_run_whose_v_p_learned_the_old_target_evaluates_but_is_not_resumed(trained, tmp_path, cli):
    """Before version 5 V_P(s) counted the cue of arriving in s: a run whose policy reads V_P
    (w_P > 0 in the smoke run) cannot continue on the present target; --evaluate serves it."""
    run_dir = copy_run(trained, tmp_path / "run")
    last = run_dir / "checkpoints" / "last.pt"
    os.unlink(last)
    _rewrite(run_dir / "checkpoints" / "ckpt_0000004.pt", last, lambda state: state.update(version=4))
    code, err = cli("--resume", run_dir, "train.episodes=8")
    assert code == 2 and "checkpoint version 4 trained V_P on the cue of arriving" in err, err
    assert len(err.strip().splitlines()) == 1
    code, err = cli("--evaluate", last, "--episodes", 1)
    assert code == 0, err


def test_a_single_run_checkpoint_from_before_the_one_learner_evaluates_but_is_not_resumed(
    trained, tmp_path, cli
):
    """Version 3's deep single-run checkpoints held torch's Adam in their agent and no stacked
    learner: --evaluate still serves their networks; --resume refuses them, naming the version."""

    def version_3(state):
        del state["stacked"]
        state["version"] = 3
        state["agent"]["optimizer"] = {"state": {}, "param_groups": []}
        state["rng"] = {"torch": torch.get_rng_state(), "agent": torch.get_rng_state()}

    run_dir = copy_run(trained, tmp_path / "run")
    last = run_dir / "checkpoints" / "last.pt"
    os.unlink(last)
    _rewrite(run_dir / "checkpoints" / "ckpt_0000004.pt", last, version_3)
    code, err = cli("--resume", run_dir, "train.episodes=8")
    assert code == 2 and "checkpoint version 3 holds the single-run learner's state" in err, err
    code, err = cli("--evaluate", last, "--episodes", 1)
    assert code == 0, err
