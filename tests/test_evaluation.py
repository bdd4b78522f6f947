"""Evaluation batched over runs: the deep agent's one acting path, and a shard's queued
checkpoints evaluated in one rollout."""

import csv
import dataclasses
import math

import pytest
import torch

from pavrl.agents.agent import PavlovianAgent
from pavrl.envs.engine import BatchedLocalization
from pavrl.envs.maps import map_from_spec
from pavrl.training import lockstep
from pavrl.training.config import load_config
from pavrl.training.episodes import checkpoint_evaluations, evaluation_score
from pavrl.training.evaluate import EvaluationPolicy, StackedPolicy, evaluate_greedy, evaluate_policies
from pavrl.training.lockstep import LockstepRun, LockstepTrainer

#: Condition (iv) in small: the transition model, learned cues and learned arbitration.
FULL_AGENT = [
    "agent.network.encoder=mlp",
    "agent.model.enabled=true",
    "agent.model.hidden=32",
    "agent.pavlovian.cues.mode=learned",
    "agent.arbitration.mode=learned",
    "agent.pavlovian.successor_value=cue_and_value",
    "agent.pavlovian.bias_limit=q_spread",
]


def full_agents(count: int, engine: BatchedLocalization, config) -> list[PavlovianAgent]:
    """``count`` full agents of different weights, cue values and arbitration states."""
    agents = []
    for seed in range(count):
        torch.manual_seed(seed)
        agent = PavlovianAgent.for_engine(engine, config.agent).eval()
        agent.pavlovian_weight = 0.5 + seed
        agent.cue_values = torch.tensor([1.0, -2.0, -0.5]) * (seed + 1)
        agent.arbitrator.active.fill_(True)  # the model-based system in
        with torch.no_grad():  # w from about 0.3 to 0.7: some runs read the model's successors
            agent.arbitrator.bias.fill_(-1.0 + seed)
        agents.append(agent)
    return agents


def assert_same_report(alone: dict, batched: dict) -> None:
    """The same evaluation: its episodes' outcomes exactly, its action gaps (floats of the
    networks' arithmetic, which batched kernels round in another order) to 1e-4."""
    assert alone.keys() == batched.keys()
    for key, value in alone.items():
        if isinstance(value, float) and "gap" in key:
            assert math.isclose(value, batched[key], rel_tol=1e-4, abs_tol=1e-5), key
        else:
            assert value == batched[key], key


def test_the_stacked_policy_ranks_what_each_agent_ranks_alone():
    """StackedAgents.policy_preferences over K runs (vmapped) against each agent's alone
    (one run: its own tensors, the plain kernels): Q_hyb through the learned model's
    lookahead, the bias at the engine's or the model's successors, the runs that are biased
    or mixed selected. Tolerance: float32 sums of a few hundred terms of size <= |Q| ~ 1
    round by about 1e-6 relative; the vmapped kernels sum in another order."""
    torch.set_num_threads(1)
    config = load_config("configs/smoke.yaml", FULL_AGENT)
    grid_map = map_from_spec(config.env.map)
    engine = BatchedLocalization(grid_map, num_envs=4, config=config.env.task, seed=3)
    torch.manual_seed(0)
    for _ in range(5):  # off the starts
        observation = engine.step(torch.randint(0, 5, (4, engine.num_agents)))["observation"]
    agents = full_agents(3, engine, config)
    assert [bool(a.arbitrator.weight().mean() > 0.5) for a in agents] == [False, False, True]
    weights = [a.pavlovian_weight for a in agents]
    weights[1] = 0.0  # one run unbiased: the biased ones are selected
    successors = engine.successor_observations()
    together = StackedPolicy(agents).preferences(
        torch.cat([observation] * 3), weights, lambda: torch.cat([successors] * 3)
    )
    for k, agent in enumerate(agents):
        alone = StackedPolicy([agent]).preferences(observation, [weights[k]], lambda: successors)
        torch.testing.assert_close(together[4 * k : 4 * (k + 1)], alone, rtol=1e-5, atol=1e-5)
    # The bias is on where w_P is: run 1's preferences are its Q alone.
    plain = StackedPolicy([agents[1]]).preferences(observation, [0.0], lambda: successors)
    torch.testing.assert_close(together[4:8], plain, rtol=1e-5, atol=1e-5)
    biased = StackedPolicy([agents[0]]).preferences(observation, [1.0], lambda: successors)
    assert not torch.allclose(biased, together[:4])


def test_policies_batched_play_what_each_plays_alone():
    """evaluate_policies over policies of other seeds, sites and w_P: each report is the
    one evaluate_greedy gives the policy alone. The softmax policy (temperature 1) is
    compared, whose draws a rounding difference flips only when a uniform lands within
    ~1e-6 of a CDF step (about 1e-6 x the ~10^3 draws here); the action gaps are floats,
    compared to float32 rounding."""
    torch.set_num_threads(1)
    config = load_config("configs/smoke.yaml", [*FULL_AGENT, "env.task.target_sites=[[30, 21]]"])
    grid_map = map_from_spec(config.env.map)
    task = dataclasses.replace(config.env.task, max_steps=40)
    engine = BatchedLocalization(grid_map, num_envs=1, config=task)
    agents = full_agents(4, engine, config)  # MIN_STACKED_NETWORKS: one stacked rollout
    policies = [
        EvaluationPolicy(agents[0], 3, seed=0, temperature=1.0),
        EvaluationPolicy(agents[1], 3, seed=7, temperature=1.0, pavlovian_weight=0.0, site=1),
        EvaluationPolicy(agents[2], 3, seed=9, temperature=1.0, slipping=False),
        EvaluationPolicy(agents[3], 3, seed=4, temperature=1.0),
    ]
    together = evaluate_policies(policies, grid_map, task)
    for policy, batched in zip(policies, together, strict=True):
        alone = evaluate_greedy(
            policy.agent,
            grid_map,
            task,
            policy.episodes,
            seed=policy.seed,
            pavlovian_weight=policy.pavlovian_weight,
            temperature=policy.temperature,
            site=policy.site,
            slipping=policy.slipping,
        )
        assert_same_report(alone, batched)
    assert together[1]["target_site"] == 1 and together[1]["pavlovian_weight"] == 0.0
    # The policies really differ (seeds, sites and weights reach their episodes).
    assert len({(r["mean_steps"], r["mean_final_peb_m"]) for r in together}) == 4


def test_a_networks_policies_share_its_slot_and_play_what_each_plays_alone():
    """One network's policies with and without the bias play in one slot of the stack (its
    envs' own w_P): each report is the one it gets alone, and out of order they come back
    in the order given; a network with fewer policies than another is padded."""
    torch.set_num_threads(1)
    config = load_config("configs/smoke.yaml", FULL_AGENT)
    grid_map = map_from_spec(config.env.map)
    task = dataclasses.replace(config.env.task, max_steps=30)
    engine = BatchedLocalization(grid_map, num_envs=1, config=task)
    agent, other = full_agents(2, engine, config)
    policies = [
        EvaluationPolicy(agent, 2, seed=1),
        EvaluationPolicy(other, 2, seed=3),
        EvaluationPolicy(agent, 2, seed=1, pavlovian_weight=0.0),
        EvaluationPolicy(other, 2, seed=3, pavlovian_weight=0.0),
        EvaluationPolicy(other, 2, seed=5, pavlovian_weight=0.2),  # other has one more: padded
    ]
    together = evaluate_policies(policies, grid_map, task)
    for policy, report in zip(policies, together, strict=True):
        assert_same_report(evaluate_policies([policy], grid_map, task)[0], report)
    assert [r["pavlovian_weight"] for r in together] == [0.5, 1.5, 0.0, 0.0, 0.2]


def test_evaluate_policies_refuses_what_it_cannot_batch():
    config = load_config("configs/smoke.yaml")
    grid_map = map_from_spec(config.env.map)
    engine = BatchedLocalization(grid_map, num_envs=1, config=config.env.task)
    agent = PavlovianAgent.for_engine(engine, config.agent)
    with pytest.raises(ValueError, match="same number of episodes"):
        evaluate_policies([EvaluationPolicy(agent, 2), EvaluationPolicy(agent, 3)], grid_map, config.env.task)
    with pytest.raises(ValueError, match="all argmax or all softmax"):
        evaluate_policies(
            [EvaluationPolicy(agent, 2), EvaluationPolicy(agent, 2, temperature=1.0)],
            grid_map,
            config.env.task,
        )


def test_a_shard_writes_every_queued_checkpoint_with_its_evaluation(tmp_path, monkeypatch):
    """Runs of other paces in one shard: each run's checkpoints (every 2 episodes, a
    snapshot, the last) are queued and evaluated in batches, and every one is written with
    its own episode's evaluation rows, in order; best.pt is the best-scored of them."""
    settings = [
        "agent.network.encoder=mlp",
        "train.checkpoint_every=2",
        "train.keep_checkpoints=10",
        "train.snapshot_episodes=[3]",
        "train.eval_network=better",
        "env.num_envs=1",  # episodes end one at a time: a checkpoint at each due episode
        "env.task.max_steps=30",
        "agent.pavlovian.weight=0.5",
    ]
    runs = [
        LockstepRun(
            load_config(
                "configs/smoke.yaml", [*settings, f"train.seed={seed}", f"train.episodes={episodes}"]
            ),
            tmp_path / f"seed{seed}",
        )
        for seed, episodes in ((0, 6), (1, 9), (2, 5))
    ]
    batches = []  # the runs of each batched evaluation

    def recorded(requests, *args):
        batches.append(sorted(r.config.train.seed for r in requests))
        return checkpoint_evaluations(requests, *args)

    monkeypatch.setattr(lockstep, "checkpoint_evaluations", recorded)
    shard = LockstepTrainer(runs, slots=2)
    shard.train()
    assert not shard.pending
    assert [0, 1] in batches and [1, 2] in batches  # the slots' checkpoints evaluated together
    for run in runs:
        episodes = run.config.train.episodes
        due = sorted({*range(2, episodes + 1, 2), 3, episodes})
        with (run.run_dir / "evaluations.csv").open() as handle:
            rows = list(csv.DictReader(handle))
        # Two networks, each with and without the bias, at every checkpoint, in order.
        assert [int(r["episode"]) for r in rows] == [e for e in due for _ in ("online", "target")]
        assert all(r["success_rate_no_bias"] != "" for r in rows)
        checkpoints = run.run_dir / "checkpoints"
        for episode in due:
            state = torch.load(checkpoints / f"ckpt_{episode:07d}.pt", weights_only=False)
            assert state["counters"]["episodes"] == episode
        snapshot = torch.load(checkpoints / "snapshot_0000003.pt", weights_only=False)
        assert snapshot["counters"]["episodes"] == 3
        served = [r for r in rows if r["served"] == "1"]
        scores = [evaluation_score(r) for r in served]
        best_row = [r for r, score in zip(served, scores, strict=True) if score == max(scores)][-1]
        best = torch.load(checkpoints / "best.pt", weights_only=False)
        assert best["counters"]["episodes"] == int(best_row["episode"])  # (a tie moves best.pt on)
