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
    "agent.network.encoder=conv",
    "train.episodes=8",
    "train.learning_starts=30",
    "train.checkpoint_every=4",
    "env.task.max_steps=60",
    "agent.exploration.decay=0.9",
]


#: Condition (iii) in small: the transition model and Dyna from early on, with two-step
#: rollouts and planning backups.
DYNA = [
    "agent.model.enabled=true",
    "agent.model.hidden=32",
    "agent.dyna.enabled=true",
    "agent.dyna.planning_steps=1",
    "agent.dyna.warmup_steps=20",
    "agent.dyna.min_accuracy=0.0",
    "agent.dyna.depth=2",
    "agent.dyna.planning_updates=0.5",
    "agent.dyna.buffer_size=2000",
]

#: Condition (iv) in small: (iii) with learned cues and the learned arbitration, whose
#: model-based system enters at step 15.
FULL_AGENT = [
    *DYNA,
    "agent.pavlovian.cues.mode=learned",
    "agent.arbitration.mode=learned",
    "agent.arbitration.warmup_steps=15",
    "agent.arbitration.kl_anneal_updates=40",  # each run's own update count anneals its anchor
    "agent.arbitration.spe_reward_scale=1.0",  # the SPE counts each run's reward misses
    "agent.arbitration.target=hybrid",  # w's target bootstrapped on each run's Q_hyb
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


#: Adam's coefficients (torch's defaults, which the agent and RunAdam use).
ADAM_BETAS = (0.9, 0.999)


def one_flipped_adam_step(lr: float) -> float:
    """The most by which one Adam update can move a weight differently in two runs: each
    step is at most lr (1 - beta1) / sqrt(1 - beta2) in magnitude (Kingma & Ba 2015, section
    2.1, the case 1 - beta1 > sqrt(1 - beta2)), so two steps in opposite directions differ by
    twice that."""
    beta1, beta2 = ADAM_BETAS
    return 2.0 * lr * (1.0 - beta1) / math.sqrt(1.0 - beta2)


def assert_same_parameters(alone: dict, together: dict, lr: float) -> None:
    """The same weights up to float rounding, but for the few that a ReLU unit at its kink
    decides.

    The slots run the same arithmetic with other kernels (batched, vmapped), which round
    differently in the last bits. Where a ReLU unit's input sits at its kink for some input,
    that rounding switches it on in one run and off in the other, and Adam, which normalizes
    each step to about lr whatever the gradient's size, turns the switch into a different
    step for the weights into that unit: at most :func:`one_flipped_adam_step`. So (1) at
    most 0.1% of the weights may differ by more than the rounding tolerance (measured: 5 of
    the 360 weights into one conv channel, or one unit of the Pavlovian head), and (2) none
    by more than one flipped Adam step (measured up to 0.56 lr, on an AMD EPYC; the bound is
    6.3 lr). Leaking replay, RNG or gradients between slots moves every weight, by many
    steps: both fail."""
    outliers = total = 0
    bound = one_flipped_adam_step(lr)
    for key, value in alone.items():
        difference = (value - together[key]).abs()
        assert float(difference.max()) <= bound, (key, float(difference.max()), bound)
        outliers += int((difference > 1e-5 + 1e-4 * together[key].abs()).sum())
        total += value.numel()
    assert outliers <= total // 1000, f"{outliers} of {total} weights differ"


@pytest.mark.parametrize(
    "extra",
    [
        [],
        ["agent.exploration.count_bonus=0.5", "agent.exploration.count_bonus_decay=0.9"],
        ["env.task.observe_visits=true", "env.task.new_cell_reward=0.1"],
        [
            "agent.pavlovian.fade_fraction=0.5",
            "agent.pavlovian.bias_limit=q_spread",
            "agent.pavlovian.cues.baseline=state_value",
            "agent.pavlovian.cues.learning_fraction=1.0",
            "agent.pavlovian.successor_value=cue_and_value",  # each run's own cue values
            "agent.pavlovian.channels=two",  # approach and withdrawal, weighed apart
            "agent.pavlovian.withdrawal_weight=2.0",
            "agent.pavlovian.gate=mf_reliability",  # each run's own reliability gates its w_P
        ],
        [
            "env.task.target_sites=[[30, 21], [30, 4]]",
            "env.target_switch_episodes=2",
            "env.task.slip_probability=0.2",
            "env.slip_in_alternate_blocks=true",
        ],
        # Conditions (iii) and (iv), on the MLP encoder, which keeps the test short (the
        # others cover the conv one); (iv)'s model-based system enters at step 15.
        ["agent.network.encoder=mlp", *DYNA],
        # The full agent's chi_MF from each run's own episodes (rpe_source=episode).
        ["agent.network.encoder=mlp", *FULL_AGENT, "agent.arbitration.rpe_source=episode"],
        # Prioritized replay, the motivational gate and Dyna through the exact simulator (its
        # slips and noise from each run's stream).
        [
            "agent.network.encoder=mlp",
            "train.prioritized=true",
            "env.task.battery_capacity=150",
            "agent.motivation.enabled=true",
            "env.task.slip_probability=0.2",
            *[o for o in DYNA if not o.startswith("agent.model")],
            "agent.dyna.model=oracle",
        ],
    ],
    ids=[
        "plain",
        "count bonus",
        "visit memory",
        "fading prior, two channels, gate",
        "moving target",
        "dyna",
        "full agent",
        "prioritized, gate, oracle",
    ],
)
def test_a_seed_alone_and_in_a_batch_gives_the_same_curve(tmp_path, extra):
    """In a batch of 8 slots (9 runs: one refills the slot its first run leaves)."""
    torch.set_num_threads(1)
    slots = 8
    # seed: (w_P, slot); seed `slots` refills the slot that seed 0 leaves
    watched = {3: (0.5, 3), slots: (0.0, 0)}
    alone = {}
    for seed, (weight, _) in watched.items():
        alone[seed] = LockstepTrainer([run(tmp_path, seed, weight, "alone", extra)])
        alone[seed].train()
    shard = [run(tmp_path, seed, 0.5 if seed % 2 else 0.0, "shard", extra) for seed in range(slots + 1)]
    shard[0] = run(tmp_path, 0, 0.0, "shard", ["train.episodes=4", *extra])  # finishes first
    together = LockstepTrainer(shard, slots=slots)
    together.train()
    for seed, (weight, slot) in watched.items():
        name = f"seed{seed}_w{weight}"
        assert_same_curve(tmp_path / "alone" / name, tmp_path / "shard" / name)
        for file in ("best.pt", "last.pt"):
            a = load_agent(tmp_path / "alone" / name / "checkpoints" / file)
            b = load_agent(tmp_path / "shard" / name / "checkpoints" / file)
            assert_same_parameters(a.network.state_dict(), b.network.state_dict(), a.config.agent.dqn.lr)
        if a.agent.model is not None:
            lr = a.config.agent.model.lr
            assert_same_parameters(a.agent.model.state_dict(), b.agent.model.state_dict(), lr)
        lone, batched = alone[seed].learner, together.learner
        if lone.imagined is not None:  # each run imagined on its own (and something)
            assert int(lone.imagined_generated[0]) > 0
            assert torch.equal(lone.imagined_generated[0], batched.imagined_generated[slot])
        if lone.stacked.has_arbitrator:  # w moved off 0 and the states agree
            assert float(lone.stacked.arbitration_weights()[0].mean()) > 0
            for key, value in lone.stacked.arbitration[0].items():
                torch.testing.assert_close(
                    value, batched.stacked.arbitration[slot][key], rtol=1e-4, atol=1e-5
                )
        if alone[seed].visits is not None:  # the counts the bonus comes from agree exactly
            assert alone[seed].visits.table(0).sum() > 0
            assert torch.equal(alone[seed].visits.table(0), together.visits.table(slot))
    # The runs really differ from each other (seeds and w_P reach the results).
    assert rows(tmp_path / "shard" / "seed3_w0.5") != rows(tmp_path / "shard" / "seed5_w0.5")


def test_lockstep_refuses_what_it_cannot_batch(tmp_path):
    for condition in ("paper_dyna", "paper_full"):
        assert lockstep_unsupported(load_config(f"configs/{condition}.yaml")) is None
    tabular = load_config("configs/paper_tabular.yaml")
    assert "agent.kind is 'tabular'" in lockstep_unsupported(tabular)
    with pytest.raises(ConfigError, match="cannot train in lockstep"):
        LockstepTrainer([LockstepRun(tabular, tmp_path / "a")])
    with pytest.raises(ConfigError, match="agent.dyna.buffer_size = 8 is below"):
        load_config("configs/paper_dyna.yaml", ["agent.dyna.buffer_size=8"])
    with pytest.raises(ConfigError, match="train.buffer_size = 8 is below env.num_envs = 16"):
        load_config("configs/paper_dyna.yaml", ["train.buffer_size=8"])
    a = run(tmp_path, 0, 0.0, "x")
    b = run(tmp_path, 1, 0.0, "x", ["train.batch_size=8"])
    with pytest.raises(ConfigError, match="train.batch_size differs"):
        LockstepTrainer([a, b])


def test_a_lockstep_run_folder_is_a_normal_one_but_resumes_only_through_its_shard(tmp_path):
    only = run(tmp_path, 0, 0.5, "one", ["train.eval_network=better"])
    LockstepTrainer([only]).train()
    folder = only.run_dir
    assert len(rows(folder)) >= 8
    assert (folder / "evaluations.csv").exists() and (folder / "config.yaml").exists()
    with (folder / "evaluations.csv").open() as handle:
        evaluations = list(csv.DictReader(handle))
    assert [r["network"] for r in evaluations[:2]] == ["online", "target"]
    served = [r["network"] for r in evaluations if r["served"] == "1"][-1]
    agent = load_agent(folder)  # inference without training machinery
    assert agent.network_name == served  # the network the last evaluation chose
    with pytest.raises(CheckpointError, match="lockstep"):
        Trainer.resume(folder)


def test_a_killed_shard_resumes_exactly(tmp_path):
    torch.set_num_threads(1)
    extra = [  # the counts, the model, Dyna's rings and counters and the arbitration resume too
        "train.save_buffer=true",
        "agent.exploration.count_bonus=0.5",
        "agent.network.encoder=mlp",
        *FULL_AGENT,
        # Small rings: the shard is saved (with them) at every step until the kill.
        "train.buffer_size=500",
        "agent.dyna.buffer_size=500",
    ]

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


@pytest.mark.parametrize("trainer", ["Trainer", "lockstep"])
def test_advantage_learning_switches_on_at_its_start_episode(tmp_path, trainer):
    """With ``advantage_learning_start`` = 4 (the 4 envs' first episodes), the first 4 rows are
    those of plain Double DQN, bit for bit, and later ones are not; from episode 0 they differ
    from the first rows on (updates start at step 30 of the first 60-step episodes)."""
    torch.set_num_threads(1)

    def train(tag, extra):
        config = run(tmp_path, 0, 0.0, tag, ["train.eval_episodes=0", *extra]).config
        if trainer == "Trainer":
            return Trainer(config, tmp_path / tag).train()
        only = LockstepRun(config, tmp_path / tag)
        LockstepTrainer([only]).train()
        return only.run_dir

    plain = rows(train("plain", []))
    late = rows(train("late", ["agent.dqn.advantage_learning=0.9", "agent.dqn.advantage_learning_start=4"]))
    early = rows(train("early", ["agent.dqn.advantage_learning=0.9"]))
    assert late[:4] == plain[:4] and late[4:] != plain[4:]
    assert [r["loss_instrumental"] for r in early[:4]] != [r["loss_instrumental"] for r in plain[:4]]


def test_run_replay_stores_and_draws_each_runs_transitions_bit_for_bit():
    """Leaves of every dtype the rings hold (uint8 patches moved as int32 words, uint8 rows
    that are not, bool flags, float vectors) come back as they went in, each run from its
    own ring, across the wrap."""
    from tensordict import TensorDict

    from pavrl.training.stacked_learner import RunReplay

    runs, capacity, count = 3, 5, 4
    generator = torch.Generator().manual_seed(0)
    patch_shape = (runs, count, 2, 4, 3, 3)
    ring = RunReplay(runs, capacity, torch.device("cpu"))
    written = [[] for _ in range(runs)]  # each run's transitions in the order written
    for write in range(3):
        batch = TensorDict(
            {
                "patch": torch.randint(0, 256, patch_shape, generator=generator, dtype=torch.uint8),
                "odd": torch.randint(0, 256, (runs, count, 3), generator=generator, dtype=torch.uint8),
                "done": torch.rand(runs, count, 4, generator=generator) < 0.5,
                "vector": torch.randn(runs, count, 2, 7, generator=generator),
            },
            batch_size=[runs, count],
        )
        valid = torch.rand(runs, count, generator=generator) < 0.7
        valid = valid if write else torch.ones(runs, count, dtype=torch.bool)
        ring.extend(batch, valid)
        for run in range(runs):
            written[run] += [batch[run, n] for n in range(count) if valid[run, n]]
    draws = torch.tensor([[0.0, 0.5, 0.99]] * runs, dtype=torch.float64)
    drawn = ring.sample(draws)
    for run in range(runs):
        assert int(ring.length[run]) == min(len(written[run]), capacity)
        for column, u in enumerate(draws[run].tolist()):
            slot = int(u * int(ring.length[run]))
            # the transition in ring slot `slot`: the last one written there
            expected = written[run][max(i for i in range(len(written[run])) if i % capacity == slot)]
            for key in ("patch", "odd", "done", "vector"):
                got = drawn[run, column][key]
                assert got.dtype == expected[key].dtype and torch.equal(got, expected[key]), (run, key)


_PAGE_FAULTS_OF_LARGE_TENSORS = """
import resource, sys
import torch
from pavrl.training.memory import reuse_freed_memory
if sys.argv[1] == "set":
    assert reuse_freed_memory()
faults = []
for _ in range(5):  # the first ones grow the heap; then a block reuses freed pages
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    torch.ones(64 << 18)  # 64 MiB of float32, touched, then freed
    faults.append(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
print(*faults)
"""


def _page_faults_of_large_tensors(setting: str) -> list[int]:
    """Minor page faults of each of five 64 MiB tensors made and freed in turn by a fresh
    interpreter, as train.py's process is at the start of a run (a long-lived process's
    heap, pytest's after hundreds of tests, can be fragmented in ways a run's is not)."""
    import subprocess
    import sys

    result = subprocess.run(
        [sys.executable, "-c", _PAGE_FAULTS_OF_LARGE_TENSORS, setting],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    return [int(n) for n in result.stdout.split()]


def test_training_reuses_freed_memory_for_large_tensors():
    """After the loop's malloc setting a large tensor takes pages an earlier one freed;
    without it (glibc's default maps fresh pages for every block of 32 MiB or more) each one
    faults in all its pages."""
    import platform
    import resource
    import sys

    if not sys.platform.startswith("linux") or platform.libc_ver()[0] != "glibc":
        pytest.skip("the setting is glibc's")
    pages = (64 << 20) // resource.getpagesize()
    default = _page_faults_of_large_tensors("default")
    assert default[-1] >= pages // 2, f"the control: page faults {default} for blocks of {pages} pages"
    faults = _page_faults_of_large_tensors("set")
    assert faults[-1] < pages // 4, f"page faults {faults} for blocks of {pages} pages"


@pytest.mark.parametrize("encoder", ["conv", "mlp"])
def test_every_entry_point_trains_the_encoder_its_config_names(tmp_path, encoder):
    """train.py's Trainer and a lockstep shard (a study's runs) build the same network."""
    config = load_config("configs/paper_full.yaml", [*SETTINGS[1:], f"agent.network.encoder={encoder}"])
    alone = Trainer(config, run_dir=tmp_path / "alone").learner.agent.network
    shard = LockstepTrainer([LockstepRun(config, tmp_path / "shard_run")], shard_dir=tmp_path / "shard")
    in_shard = shard.learner.fresh_agent(config).network
    shapes = {k: tuple(v.shape) for k, v in alone.state_dict().items()}
    assert shapes == {k: tuple(v.shape) for k, v in in_shard.state_dict().items()}
    assert (alone.encoder.conv is not None) == (encoder == "conv")


def test_a_shards_progress_line_counts_episodes_success_and_eta(tmp_path, capsys):
    runs = [
        run(tmp_path, seed, 0.0, "progress", ["train.progress_seconds=0.001", "train.episodes=4"])
        for seed in (0, 1, 2)
    ]
    shard = LockstepTrainer(runs, slots=2)
    shard.train()
    lines = [line for line in capsys.readouterr().err.splitlines() if line.startswith("[lockstep")]
    assert lines, "no progress line"
    last = lines[-1]
    assert "of 3" in last and "/12" in last and "ETA " in last and "env-steps/s" in last, last
    assert shard.episodes_done() == (12, 12)


@pytest.mark.parametrize(
    "extra",
    [[], ["agent.network.encoder=mlp", *FULL_AGENT, "agent.pavlovian.weight=0.5"]],
    ids=["plain", "full agent"],
)
def test_train_py_trains_the_run_a_study_shard_of_one_trains(tmp_path, extra):
    """One learner: train.py's run (the Trainer) is the stacked learner with one slot and the
    run's own streams, so it is the same run, bit for bit, as in a lockstep shard of one (the
    same kernels: both take the one-run path)."""
    torch.set_num_threads(1)
    shard_run = run(tmp_path, 7, 0.0, "shard", extra)
    LockstepTrainer([shard_run], shard_dir=tmp_path / "shard_dir").train()
    alone = Trainer(shard_run.config, run_dir=tmp_path / "trainer")
    assert alone.deep
    alone.train()
    a, b = rows(tmp_path / "trainer"), rows(shard_run.run_dir)
    assert len(a) == len(b) > 0
    for ra, rb in zip(a, b, strict=True):
        # The shard computes each run's temperature in float32, the Trainer one run's in
        # Python's float64: the rows print them with other digits.
        assert math.isclose(float(ra.pop("temperature")), float(rb.pop("temperature")), rel_tol=1e-6)
        assert ra == rb
    mine = load_agent(tmp_path / "trainer" / "checkpoints" / "last.pt")
    theirs = load_agent(shard_run.run_dir / "checkpoints" / "last.pt")
    for key, value in mine.network.state_dict().items():
        assert torch.equal(value, theirs.network.state_dict()[key]), key


def test_prioritized_run_replay_draws_by_priority_and_weighs_by_importance():
    from tensordict import TensorDict

    from pavrl.training.stacked_learner import PrioritizedRunReplay

    replay = PrioritizedRunReplay(2, 8, torch.device("cpu"))
    values = torch.arange(2 * 4, dtype=torch.float32).view(2, 4)
    replay.extend(TensorDict({"x": values}, batch_size=[2, 4]), torch.tensor([True, True]))
    assert torch.equal(replay.priority[:, :4], torch.ones(2, 4, dtype=torch.float64))  # new: the max, 1
    uniform = torch.rand(2, 4000, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    batch = replay.sample(uniform)
    assert torch.equal(batch["_weight"], torch.ones(2, 4000))  # equal priorities: uniform, weight 1
    # Run 0's transition 2 gets a TD error 15 times the others' (its priority (15/1)^0.6 = 5.1
    # times theirs); run 1 is not updating and keeps its priorities.
    replay._drawn = (torch.tensor([0, 1]), torch.tensor([[0, 1, 2, 3], [0, 1, 2, 3]]))
    replay.update_priorities(torch.tensor([[1.0, 1.0, 15.0, 1.0]] * 2), torch.tensor([True, False]))
    assert torch.equal(replay.priority[1, :4], torch.ones(4, dtype=torch.float64))
    batch = replay.sample(uniform)
    share = (batch["x"][0] == 2).double().mean()
    expected = 15**0.6 / (3 + 15**0.6)
    assert abs(float(share) - expected) < 4 * (expected * (1 - expected) / 4000) ** 0.5
    assert ((batch["x"][1] >= 4) & (batch["x"][1] < 8)).all()  # run 1 draws its own ring only
    weights = batch["_weight"][0]
    torch.testing.assert_close(weights[batch["x"][0] != 2], torch.ones(int((batch["x"][0] != 2).sum())))
    torch.testing.assert_close(weights[batch["x"][0] == 2].max(), torch.tensor(15 ** (-0.6 * 0.4)))
    # The next new transition enters at the largest priority run 0 has seen.
    replay.extend(TensorDict({"x": values[:, :1]}, batch_size=[2, 1]), torch.tensor([True, True]))
    assert float(replay.priority[0, 4]) == pytest.approx(15**0.6)
    assert float(replay.priority[1, 4]) == 1.0
