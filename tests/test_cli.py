"""The ``pavrl`` command line: its subcommands route to train.py's modes and the tools."""

import sys
import tomllib
from pathlib import Path

import pytest

from pavrl.cli import SUBCOMMANDS

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "configs" / "smoke.yaml"


def test_the_console_entry_point_is_declared():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["scripts"]["pavrl"] == "pavrl.cli:main"


def test_help_lists_every_subcommand_and_bad_ones_exit_2(cli):
    code, _ = cli("--help", pavrl=True)
    assert code == 0 and all(name in cli.out for name in SUBCOMMANDS)
    code, err = cli("trian", pavrl=True)
    assert code == 2 and "unknown subcommand 'trian'" in err
    code, err = cli("resume", pavrl=True)
    assert code == 2 and "give the run folder first" in err
    code, err = cli("study", SMOKE, pavrl=True)
    assert code == 2 and "is not one study file" in err
    code, err = cli("study", SMOKE, "--finished", pavrl=True)
    assert code == 2 and "is not a study file" in err and len(err.strip().splitlines()) == 1


def test_each_subcommand_has_its_own_help(cli):
    helps = {}
    for name in ("train", "resume", "evaluate", "study"):
        code, _ = cli(name, "--help", pavrl=True)
        assert code == 0 and cli.out.startswith(f"usage: pavrl {name}"), (name, cli.out)
        helps[name] = cli.out
    assert len(set(helps.values())) == 4
    assert "--pavlovian-weight" in helps["evaluate"] and "--pavlovian-weight" not in helps["train"]
    assert "--finished" in helps["study"]


def test_train_resume_evaluate_and_show_through_pavrl(tmp_path, cli):
    code, err = cli("train", SMOKE, f"train.runs_dir={tmp_path}", "train.episodes=4", pavrl=True)
    assert code == 0, err
    run_dir = tmp_path / "smoke"
    code, err = cli("resume", run_dir, "train.episodes=8", pavrl=True)
    assert code == 0, err
    code, err = cli("evaluate", run_dir, "--episodes", 1, "--render", "picture.png", pavrl=True)
    assert code == 0 and (run_dir / "eval.json").exists(), err
    assert (run_dir / "picture.png").read_bytes()[:4] == b"\x89PNG", "a bare name goes into the run folder"
    code, err = cli("show", "--map", "paper", "--out", tmp_path / "map.png", pavrl=True)
    assert code == 0 and (tmp_path / "map.png").read_bytes()[:4] == b"\x89PNG", err
    code, err = cli("resume", run_dir, "env.num_envs=2", pavrl=True)
    assert code == 2 and err.startswith("pavrl resume: error: ") and "env.num_envs" in err


def test_a_finished_run_has_its_learning_curve_and_pavrl_plots_redraws_it(tmp_path, cli):
    code, err = cli("train", SMOKE, f"train.runs_dir={tmp_path}", "train.episodes=4", pavrl=True)
    run_dir = tmp_path / "smoke"
    curve = run_dir / "curve.png"
    assert code == 0 and f"learning curve: {curve}" in cli.out, err
    assert curve.read_bytes()[:4] == b"\x89PNG"
    curve.unlink()
    code, err = cli("plots", run_dir, pavrl=True)
    assert code == 0 and curve.read_bytes()[:4] == b"\x89PNG", err
    code, err = cli("plots", tmp_path, pavrl=True)  # neither a run nor a study folder
    assert code == 2 and "neither a run folder" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("module", ["pavrl.cli"])
def test_python_dash_m_runs_the_same_cli(module):
    import subprocess

    result = subprocess.run([sys.executable, "-m", module, "--help"], capture_output=True, text=True)
    assert result.returncode == 0 and "evaluate" in result.stdout


def test_torchrl_logs_on_stderr_without_colour_and_a_closed_pipe_ends_quietly(tmp_path):
    import subprocess

    command = [sys.executable, str(ROOT / "train.py"), "--config", str(SMOKE), f"train.runs_dir={tmp_path}"]
    result = subprocess.run([*command, "train.episodes=2"], capture_output=True, text=True, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "[torchrl]" not in result.stdout and "\033[" not in result.stderr
    # torchrl's log (the INFO line of each replay storage it allocates; pavrl's training has
    # its own rings) still there, where logs go, when something allocates one.
    allocating = (
        "from pavrl.cli import torchrl_log_to_stderr; torchrl_log_to_stderr(); "
        "from torchrl.data import LazyTensorStorage; import torch; "
        "LazyTensorStorage(4).set(0, torch.zeros(1)); print('done')"
    )
    logged = subprocess.run([sys.executable, "-c", allocating], capture_output=True, text=True, cwd=tmp_path)
    assert logged.returncode == 0, logged.stderr
    assert logged.stdout == "done\n" and "[torchrl][INFO]" in logged.stderr and "\033[" not in logged.stderr
    # The reader of stdout gone before pavrl writes (pavrl --help | head): no traceback.
    reader_gone = subprocess.run(
        f"{sys.executable} -m pavrl.cli --help | true; exit ${{PIPESTATUS[0]}}",
        shell=True,
        executable="/bin/bash",
        capture_output=True,
        text=True,
    )
    assert "Traceback" not in reader_gone.stderr and reader_gone.returncode in (0, 1), reader_gone.stderr


def test_a_garbage_checkpoint_is_refused_without_torchs_advice_to_unpickle_it(tmp_path, cli):
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"not a checkpoint at all")
    code, err = cli("evaluate", garbage, pavrl=True)
    assert code == 2 and "not a readable checkpoint" in err and len(err.strip().splitlines()) == 1
    assert "weights_only" not in err and "will likely succeed" not in err


@pytest.mark.parametrize("stop, code", [("SIGINT", 130), ("SIGTERM", 143)])
def test_ctrl_c_and_sigterm_end_in_one_line_keep_the_checkpoint_and_release_the_run(tmp_path, stop, code):
    import signal
    import subprocess
    import time

    command = [sys.executable, str(ROOT / "train.py"), "--config", str(SMOKE), f"train.runs_dir={tmp_path}"]
    budget = [
        "train.episodes=100000",  # far more than it can train before the signal
        "train.checkpoint_every=2",
        "train.eval_episodes=1",
        "env.task.max_steps=20",
    ]
    process = subprocess.Popen([*command, *budget], stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    last = tmp_path / "smoke" / "checkpoints" / "last.pt"
    deadline = time.monotonic() + 120
    while not last.exists() and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.2)
    assert last.exists(), "no checkpoint within 2 minutes"
    process.send_signal(getattr(signal, stop))
    _, err = process.communicate(timeout=60)
    assert process.returncode == code, err
    final = err.strip().splitlines()[-1]
    assert final.startswith(f"train.py: stopped by {stop} while training ") and "--resume" in final, err
    assert "Traceback" not in err
    # The run folder is released and resumes from the checkpoint kept.
    resumed = subprocess.run(
        [sys.executable, str(ROOT / "train.py"), "--resume", str(tmp_path / "smoke"), "train.episodes=6"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert resumed.returncode == 0, resumed.stderr


def test_pavrl_plots_refuses_a_malformed_table_naming_file_and_line(tmp_path, cli):
    code, err = cli("train", SMOKE, f"train.runs_dir={tmp_path}", "train.episodes=4", pavrl=True)
    assert code == 0, err
    metrics = tmp_path / "smoke" / "metrics.csv"
    good = metrics.read_text()
    lines = len(good.splitlines())
    for damaged, why in (
        (good + "garbage\n", f"line {lines + 1}: 1 fields, the header has"),
        (good[: good.rindex(",")] + "\n", f"line {lines}: "),  # the last row cut short
        (good + good.splitlines()[-1].replace("4,", "x,", 1) + "\n", f"line {lines + 1}: episode 'x'"),
    ):
        metrics.write_text(damaged)
        code, err = cli("plots", tmp_path / "smoke", pavrl=True)
        assert code == 2 and str(metrics) in err and why in err, err
        assert len(err.strip().splitlines()) == 1


def test_a_committed_study_redraws_its_learning_rate_from_the_tables_it_keeps(tmp_path, cli):
    """A study's merged metrics.csv is not committed; its curves.csv is, and is enough."""
    import shutil

    committed = ROOT / "experiments" / "paper_study" / "paper_study"
    assert not (committed / "metrics.csv").exists() and (committed / "curves.csv").exists()
    study = tmp_path / "paper_study"
    shutil.copytree(committed, study)
    (study / "learning_rate.png").unlink()
    code, err = cli("plots", study, pavrl=True)
    assert code == 0 and (study / "learning_rate.png").read_bytes()[:4] == b"\x89PNG", err
