"""Lockstep training: K runs in one process give each run the result it gets alone."""

import csv
import math

import pytest
import torch

from pavrl.training.checkpoint import CheckpointError
from pavrl.training.config import ConfigError, load_config
from pavrl.training.evaluate import load_agent
from pavrl.training.lockstep import LockstepRun, LockstepTrainer, lockstep_unsupported
from pavrl.training.trainer import Trainer

SETTINGS = [
    "train.episodes=8",
    "train.learning_starts=30",
    "train.checkpoint_every=4",
    "env.task.max_steps=60",
    "agent.exploration.decay=0.9",
]


def run(tmp_path, seed, weight, tag, extra=()):
    config = load_config(
        "configs/smoke.yaml",
        [*SETTINGS, f"train.seed={seed}", f"agent.pavlovian.weight={weight}", *extra],
    )
    return LockstepRun(config, tmp_path / tag / f"seed{seed}_w{weight}")


def rows(run_dir):
    with (run_dir / "metrics.csv").open() as handle:
        return list(csv.DictReader(handle))


def assert_same_curve(alone, together):
    a, b = rows(alone), rows(together)
    assert len(a) == len(b) > 0
    for ra, rb in zip(a, b, strict=True):
        for key, value in ra.items():
            if value in ("", None) or rb[key] in ("", None):
                assert value == rb[key], key
            else:
                # Batched kernels round differently in the last bits; decisions are discrete.
                assert math.isclose(float(value), float(rb[key]), rel_tol=1e-4, abs_tol=1e-5), (
                    key,
                    value,
                    rb[key],
                )


@pytest.mark.parametrize(
    "extra",
    [
        [],
        ["agent.exploration.count_bonus=0.5", "agent.exploration.count_bonus_decay=0.9"],
        ["env.task.observe_visits=true", "env.task.new_cell_reward=0.1"],
    ],
    ids=["plain", "count bonus", "visit memory"],
)
def test_a_seed_alone_and_in_a_batch_of_16_gives_the_same_curve(tmp_path, extra):
    torch.set_num_threads(1)
    watched = {3: (0.5, 3), 16: (0.0, 0)}  # seed: (w_P, slot); 16 refills the slot seed 0 leaves
    alone = {}
    for seed, (weight, _) in watched.items():
        alone[seed] = LockstepTrainer([run(tmp_path, seed, weight, "alone", extra)])
        alone[seed].train()
    shard = [run(tmp_path, seed, 0.5 if seed % 2 else 0.0, "shard", extra) for seed in range(17)]
    shard[0] = run(tmp_path, 0, 0.0, "shard", ["train.episodes=4", *extra])  # finishes first
    together = LockstepTrainer(shard, slots=16)
    together.train()
    # With the bonus, one ReLU unit of the Pavlovian head ends near its kink, where the
    # batched kernels' last-bit rounding decides a few Adam steps: measured 1.7e-5 (of 0.05)
    # against 5e-7 without; a tenth of one Adam step (lr 5e-4) bounds it. The visit counts,
    # which the bonus comes from, must agree exactly.
    parameter_atol = 5e-5 if "count_bonus" in str(extra) else 1e-5
    for seed, (weight, slot) in watched.items():
        name = f"seed{seed}_w{weight}"
        assert_same_curve(tmp_path / "alone" / name, tmp_path / "shard" / name)
        for file in ("best.pt", "last.pt"):
            a = load_agent(tmp_path / "alone" / name / "checkpoints" / file).network.state_dict()
            b = load_agent(tmp_path / "shard" / name / "checkpoints" / file).network.state_dict()
            for key in a:
                torch.testing.assert_close(a[key], b[key], rtol=1e-4, atol=parameter_atol)
        if alone[seed].visits is not None:
            assert alone[seed].visits.table(0).sum() > 0
            assert torch.equal(alone[seed].visits.table(0), together.visits.table(slot))
    # The runs really differ from each other (seeds and w_P reach the results).
    assert rows(tmp_path / "shard" / "seed3_w0.5") != rows(tmp_path / "shard" / "seed5_w0.5")


def test_lockstep_refuses_what_it_cannot_batch(tmp_path):
    dyna = load_config("configs/paper_dyna.yaml")
    assert "agent.model.enabled" in lockstep_unsupported(dyna)
    with pytest.raises(ConfigError, match="cannot train in lockstep"):
        LockstepTrainer([LockstepRun(dyna, tmp_path / "a")])
    a = run(tmp_path, 0, 0.0, "x")
    b = run(tmp_path, 1, 0.0, "x", ["train.batch_size=8"])
    with pytest.raises(ConfigError, match="train.batch_size differs"):
        LockstepTrainer([a, b])


def test_a_lockstep_run_folder_is_a_normal_one_but_resumes_only_through_its_shard(tmp_path):
    only = run(tmp_path, 0, 0.5, "one")
    LockstepTrainer([only]).train()
    folder = only.run_dir
    assert len(rows(folder)) >= 8
    assert (folder / "evaluations.csv").exists() and (folder / "config.yaml").exists()
    load_agent(folder)  # inference without training machinery
    with pytest.raises(CheckpointError, match="lockstep"):
        Trainer.resume(folder)


def test_a_killed_shard_resumes_exactly(tmp_path):
    torch.set_num_threads(1)
    extra = ["train.save_buffer=true", "agent.exploration.count_bonus=0.5"]  # the counts resume too

    def shard(tag):
        return [
            run(tmp_path, seed, 0.5, tag, extra + [f"train.episodes={4 + 4 * seed}"]) for seed in range(3)
        ]

    LockstepTrainer(shard("whole"), slots=2).train()
    killed = LockstepTrainer(
        shard("killed"), slots=2, shard_dir=tmp_path / "killed" / "shard", checkpoint_seconds=0
    )
    step = killed.engine.step
    calls = {"n": 0}

    def dying_step(actions):
        calls["n"] += 1
        if calls["n"] == 150:  # after run 0 finished and run 2 took its slot
            raise KeyboardInterrupt
        return step(actions)

    killed.engine.step = dying_step
    with pytest.raises(KeyboardInterrupt):
        killed.train()
    assert (tmp_path / "killed" / "seed0_w0.5" / "wall_clock.json").exists()
    assert not (tmp_path / "killed" / "seed2_w0.5" / "wall_clock.json").exists()
    LockstepTrainer.resume(shard("killed"), tmp_path / "killed" / "shard").train()
    for seed in range(3):
        name = f"seed{seed}_w0.5"
        assert rows(tmp_path / "whole" / name) == rows(tmp_path / "killed" / name)
        assert (tmp_path / "killed" / name / "wall_clock.json").exists()
