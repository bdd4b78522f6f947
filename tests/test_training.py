import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from conftest import MODEL_BASED_OVERRIDES, NONSTATIONARY
from tensordict import TensorDict
from torchrl.modules import MultiAgentConvNet, MultiAgentMLP

from pavrl.envs.geometry import NUM_ACTIONS
from pavrl.models import networks
from pavrl.training.checkpoint import CheckpointError, load_checkpoint
from pavrl.training.config import (
    DEFAULT_YAML_HEADER,
    Config,
    ConfigError,
    load_config,
    render_defaults,
    with_fixed_schedules,
)
from pavrl.training.episodes import best_logged_score, evaluation_score
from pavrl.training.evaluate import InferenceAgent, evaluate_greedy, load_agent, policy_of
from pavrl.training.metrics import EPISODE_COLUMNS
from pavrl.training.trainer import Trainer

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ROOT / "configs" / "smoke.yaml"


def smoke_config(tmp_path, *overrides):
    return load_config(SMOKE, [f"train.runs_dir={tmp_path}", *overrides])


def run_cli(*args, cwd=ROOT):
    return subprocess.run(
        [sys.executable, str(ROOT / "train.py"), *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
    )


def test_default_yaml_documents_every_key_at_its_default():
    text = (ROOT / "configs" / "default.yaml").read_text()
    assert text.strip() == (DEFAULT_YAML_HEADER + render_defaults()).strip()
    assert load_config(ROOT / "configs" / "default.yaml") == Config()
    for name in ("paper_instrumental", "paper_pavlovian", "smoke"):
        load_config(ROOT / "configs" / f"{name}.yaml")
    assert load_config(ROOT / "configs" / "paper_instrumental.yaml").agent.pavlovian.weight == 0.0


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["agent.dqn.lrr=1"], "unknown key 'agent.dqn.lrr'; did you mean 'lr'"),
        (["train.episodes=many"], "'train.episodes' must be an integer, got 'many'"),
        (["agent.dqn.gamma=1.5"], "agent.dqn.gamma = 1.5 is outside the allowed range [0.0, 1.0]"),
        (["agent.dqn"], "malformed override 'agent.dqn'"),
        (["=3"], "malformed override"),
        (["agent.pavlovian.cues.mode=sometimes"], "must be one of ['learned', 'innate']"),
        (["agent.network.position_octaves=17"], "agent.network.position_octaves = 17 is outside"),
        (["train.eval_temperature=-0.1"], "train.eval_temperature = -0.1 is outside"),
        (["train.eval_network=average"], "must be one of ['online', 'target', 'better']"),
        (["train.eval_network=better", "train.eval_episodes=0"], "train.eval_episodes = 0 runs none"),
        (["agent.kind=tabular", "train.eval_network=target"], "the tabular agent has no target network"),
        (["agent.dqn.advantage_learning_start=300"], "needs agent.dqn.advantage_learning > 0"),
        (["agent.arbitration.mb_to_mf_at_one=0.9"], "mb_to_mf_at_one = 0.9 must lie in (0, "),
    ],
)
def test_bad_configs_are_named(overrides, message):
    with pytest.raises(ConfigError) as info:
        load_config(SMOKE, overrides)
    assert message in str(info.value)
    assert "smoke.yaml" in str(info.value) or str(info.value).startswith("malformed override")


def test_unknown_key_in_a_file_names_the_file(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("train:\n  episodez: 3\n")
    with pytest.raises(ConfigError, match=r"bad.yaml: unknown key 'train.episodez'; did you mean 'episodes'"):
        load_config(path)


def test_train_writes_a_complete_run_and_evaluates(tmp_path):
    config = smoke_config(tmp_path)
    trainer = Trainer(config)
    run_dir = trainer.train()
    assert (run_dir / "config.yaml").exists()
    # The resolved config: what was trained, its schedules fixed at the start.
    assert load_config(run_dir / "config.yaml") == with_fixed_schedules(config)
    assert with_fixed_schedules(config).train.schedule_episodes == config.train.episodes
    with (run_dir / "metrics.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert tuple(rows[0]) == EPISODE_COLUMNS
    assert [int(r["episode"]) for r in rows] == list(range(1, len(rows) + 1))
    assert len(rows) >= config.train.episodes
    assert list((run_dir / "tensorboard").iterdir())
    names = {p.name for p in (run_dir / "checkpoints").iterdir()}
    assert {"last.pt", "best.pt"} <= names
    assert len([n for n in names if n.startswith("ckpt_")]) <= config.train.keep_checkpoints
    # The checkpoint holds plain data only.
    state = torch.load(run_dir / "checkpoints" / "last.pt", weights_only=True)
    assert state["counters"]["episodes"] == trainer.episodes
    # Inference without training machinery gives the trained agent's greedy actions.
    agent = load_agent(run_dir / "checkpoints" / "last.pt")
    assert not hasattr(agent, "optimizer")
    observation = trainer.engine.reset()["observation"]
    successors = trainer.engine.successor_observations()
    assert torch.equal(
        agent.act(observation, successors), InferenceAgent(trainer.agent).act(observation, successors)
    )
    report = evaluate_greedy(agent, trainer.grid_map, config.env.task, episodes=3)
    assert set(report) >= {
        "success_rate",
        "mean_steps",
        "mean_final_peb_m",
        "mean_collisions",
        "mean_gps_denied_steps",
    }


def version_1_network(monkeypatch, *args):
    """An AgentNetwork as version 1 built it: torchrl's multi-agent modules with shared parameters."""

    def mlp(in_features, out_features, **layers):
        return MultiAgentMLP(
            n_agent_inputs=in_features,
            n_agent_outputs=out_features,
            n_agents=args[0],
            centralized=False,
            share_params=True,
            **layers,
        )

    def conv(**layers):
        return MultiAgentConvNet(n_agents=args[0], centralized=False, share_params=True, **layers)

    with monkeypatch.context() as patched:
        patched.setattr(networks, "MLP", mlp)
        patched.setattr(networks, "ConvNet", conv)
        return networks.AgentNetwork(*args)


def test_version_1_checkpoints_load_with_their_parameters_renamed(tmp_path, monkeypatch):
    config = smoke_config(tmp_path, "train.episodes=2", "train.eval_episodes=0")
    trainer = Trainer(config)
    run_dir = trainer.train()
    network = trainer.agent.network
    num_agents, _, patch_size, _ = trainer.observation["patch"].shape[1:]
    args = (
        num_agents,
        patch_size,
        trainer.observation["vector"].shape[-1],
        NUM_ACTIONS,
        config.agent.network,
    )
    torch.manual_seed(0)
    fresh = networks.AgentNetwork(*args)
    torch.manual_seed(0)
    old = version_1_network(monkeypatch, *args)
    # The same network (same initial weights, same outputs) under version 1's names.
    assert all(
        torch.equal(a, b) for a, b in zip(fresh.state_dict().values(), old.state_dict().values(), strict=True)
    )
    assert any(".params." in name for name in old.state_dict())
    old_name = dict(zip(fresh.state_dict(), old.state_dict(), strict=True))
    # A real checkpoint, rewritten as version 1 wrote it (the flat names of the Trainer's
    # networks and the nested ones of a lockstep shard's stacked parameters).
    state = torch.load(run_dir / "checkpoints" / "last.pt", weights_only=True)
    old.load_state_dict({old_name[k]: v for k, v in state["agent"]["network"].items()})
    state["version"] = 1
    for key in ("network", "target_network"):
        state["agent"][key] = {old_name[k]: v for k, v in state["agent"][key].items()}
    state["agent"]["stacked"] = {"params": TensorDict.from_module(old).to_dict()}
    version_1 = tmp_path / "version_1.pt"
    torch.save(state, version_1)

    upgraded = load_checkpoint(version_1)
    assert upgraded["version"] == 2
    stacked = TensorDict(upgraded["agent"].pop("stacked")["params"], [])
    assert set(stacked.keys(True, True)) == set(TensorDict.from_module(network).keys(True, True))
    assert (stacked == TensorDict.from_module(network).detach()).all()
    saved = load_checkpoint(run_dir / "checkpoints" / "last.pt")["agent"]
    for key in ("network", "target_network"):
        current = saved[key]
        assert upgraded["agent"][key].keys() == current.keys()
        assert all(torch.equal(upgraded["agent"][key][k], current[k]) for k in current)
    observation = trainer.engine.reset()["observation"]
    successors = trainer.engine.successor_observations()
    assert torch.equal(
        load_agent(version_1).act(observation, successors),
        InferenceAgent(trainer.agent).act(observation, successors),
    )


@pytest.mark.parametrize(
    "extra",
    [
        [],
        ["agent.exploration.count_bonus=0.5"],
        ["env.task.observe_visits=true", "env.task.new_cell_reward=0.1"],
        ["train.prioritized=true"],  # the priorities come back with the replay
    ],
    ids=["plain", "count bonus", "visit memory", "prioritized"],
)
def test_resume_continues_counters_curves_and_parameters(tmp_path, extra):
    config = smoke_config(
        tmp_path, "train.episodes=8", "train.save_buffer=true", "train.eval_episodes=0", *extra
    )
    first = Trainer(config)
    first.train()
    saved = load_checkpoint(first.run_dir)
    resumed = Trainer.resume(first.run_dir, {"train.episodes": 16})
    for name, tensor in resumed.agent.network.state_dict().items():
        assert torch.equal(tensor, saved["agent"]["network"][name]), name
    assert resumed.episodes == saved["counters"]["episodes"] >= 8
    assert resumed.agent.updates == saved["agent"]["updates"]
    assert len(resumed.learner.replay) == len(first.learner.replay)
    resumed.train()
    assert resumed.episodes >= 16
    with (first.run_dir / "metrics.csv").open() as handle:
        episodes = [int(r["episode"]) for r in csv.DictReader(handle)]
    assert episodes == list(range(1, len(episodes) + 1)), "the curve continues without gaps or repeats"
    # An uninterrupted run of the same length ends with the same parameters.
    straight = Trainer(
        smoke_config(
            tmp_path / "straight",
            "train.episodes=16",
            "train.save_buffer=true",
            "train.eval_episodes=0",
            "train.checkpoint_every=8",
            *extra,
        )
    )
    straight.train()
    if straight.visits is not None:  # the visit counts came back with the checkpoint
        assert torch.equal(straight.visits.counts, resumed.visits.counts)
    if hasattr(straight.learner.replay, "priority"):  # the same priorities after the resume
        assert torch.equal(straight.learner.replay.priority, resumed.learner.replay.priority)
        assert float(straight.learner.replay.priority.std()) > 0
    if straight.engine.visited is not None:  # and the episodes' visited cells
        assert torch.equal(straight.engine.visited, resumed.engine.visited)
        assert straight.engine.visited.sum() > 0
    for (name, a), b in zip(
        straight.agent.network.state_dict().items(), resumed.agent.network.state_dict().values(), strict=True
    ):
        assert torch.allclose(a, b, atol=1e-6), name


def test_a_resumed_run_keeps_its_best_checkpoint(tmp_path):
    first = Trainer(smoke_config(tmp_path, "train.episodes=8", "train.checkpoint_every=4"))
    run_dir = first.train()
    saved = load_checkpoint(run_dir)
    with (run_dir / "evaluations.csv").open() as handle:
        scores = [evaluation_score(r) for r in csv.DictReader(handle)]
    assert len(scores) >= 2 and saved["best_score"] == pytest.approx(max(scores))
    resumed = Trainer.resume(run_dir, {"train.episodes": 16})
    assert resumed.checkpoints.best_score == saved["best_score"]
    # Checkpoints before best_score was recorded: from evaluations.csv, up to the checkpoint.
    assert best_logged_score(run_dir, saved) == pytest.approx(saved["best_score"])
    assert best_logged_score(run_dir, {"counters": {"episodes": 4}}) == pytest.approx(scores[0])
    # A worse checkpoint after the resume leaves best.pt where it was.
    best = run_dir / "checkpoints" / "best.pt"
    before = best.stat().st_ino
    resumed.checkpoints.save({"config": saved["config"]}, 99, saved["best_score"] - 1.0)
    assert best.stat().st_ino == before
    assert torch.load(run_dir / "checkpoints" / "last.pt")["best_score"] == saved["best_score"]
    resumed.checkpoints.save({"config": saved["config"]}, 100, saved["best_score"] + 1.0)
    assert best.stat().st_ino != before


def test_cli_smoke_train_then_evaluate_and_render(tmp_path, cli):
    # The real script once; its evaluations in this process (the same main()).
    result = run_cli("--config", SMOKE, f"train.runs_dir={tmp_path}")
    assert result.returncode == 0, result.stderr
    checkpoint = tmp_path / "smoke" / "checkpoints" / "best.pt"
    png = tmp_path / "trajectories.png"
    code, err = cli("--evaluate", checkpoint, "--episodes", 2, "--render", png)
    assert code == 0, err
    report = json.loads((tmp_path / "smoke" / "eval.json").read_text())
    assert report["episodes"] == 2 and 0.0 <= report["success_rate"] <= 1.0
    assert png.read_bytes()[:4] == b"\x89PNG"
    code, err = cli(
        "--evaluate", checkpoint, "--episodes", 1, "--pavlovian-weight", 0, "--out", tmp_path / "no_bias.json"
    )
    assert json.loads((tmp_path / "no_bias.json").read_text())["pavlovian_weight"] == 0.0
    code, err = cli(
        "--evaluate", checkpoint, "--episodes", 1, "--temperature", 0.08, "--out", tmp_path / "softmax.json"
    )
    assert code == 0, err
    assert json.loads((tmp_path / "softmax.json").read_text())["temperature"] == 0.08
    args = ("--episodes", 1, "--network", "target", "--temperature", 0, "--out", tmp_path / "target.json")
    code, err = cli("--evaluate", checkpoint, *args)
    assert code == 0, err
    report = json.loads((tmp_path / "target.json").read_text())
    assert report["network"] == "target" and report["temperature"] is None  # 0: the argmax
    folder = tmp_path / "reports"
    folder.mkdir()
    code, err = cli("--evaluate", checkpoint, "--episodes", 1, "--out", folder)  # a folder: eval.json in it
    assert code == 0, err
    assert json.loads((folder / "eval.json").read_text())["episodes"] == 1


@pytest.mark.parametrize(
    "args, message",
    [
        (["--config", "configs/smoke.yaml", "agent.dqn.lrr=1"], "did you mean 'lr'"),
        (["--config", "configs/smoke.yaml", "env.map=atlantis"], "map file not found"),
        (["--config", "configs/smoke.yaml", "agent.dqn.gamma=-1"], "outside the allowed range"),
        (["--config", "configs/smoke.yaml", "agent.dyna.planning_updates=2"], "needs agent.dyna.enabled"),
        (["--config", "configs/smoke.yaml", "agent.kind=tabular", "agent.model.enabled=true"], "deep agent"),
        (["--config", "configs/nope.yaml"], "config file not found"),
        (["--evaluate", "runs/does_not_exist/checkpoints/best.pt"], "checkpoint not found"),
        (["--resume", "runs/does_not_exist"], "run folder not found"),
        (["--evaluate", "runs/any", "--temperature", "-1"], "--temperature must be >= 0"),
        (["--evaluate", "runs/any", "--network", "average"], "invalid choice: 'average'"),
        (["--evaluate", "runs/any", "--out", "nowhere/eval.json"], "--out: folder nowhere does"),
        (["--evaluate", "runs/any", "--render", "nowhere/x.png"], "--render: folder nowhere does"),
        (["--evaluate", "runs/any", "--render", "configs"], "--render: configs is a folder"),
    ],
)
def test_cli_bad_input_exits_2_without_traceback(cli, args, message):
    code, err = cli(*args)
    assert code == 2 and message in err, err


def test_cli_rejects_corrupted_and_unfitting_checkpoints(tmp_path, cli):
    corrupted = tmp_path / "broken.pt"
    corrupted.write_bytes(b"not a checkpoint at all")
    code, err = cli("--evaluate", corrupted)
    assert code == 2 and "not a readable checkpoint" in err
    config = smoke_config(tmp_path)
    Trainer(config).train()
    three_agents = tmp_path / "three.txt"
    three_agents.write_text("#######\n#1.2.3#\n#....T#\n#######\n")
    code, err = cli("--evaluate", tmp_path / "smoke" / "checkpoints" / "last.pt", f"env.map={three_agents}")
    assert code == 2 and "do not fit" in err
    with pytest.raises(CheckpointError):
        load_checkpoint(tmp_path / "nothing_here")


def test_non_finite_loss_stops_and_keeps_the_last_good_checkpoint(tmp_path):
    # The first checkpoint (4 episodes of at most 40 steps) comes before the first update;
    # the updates then diverge on the huge collision penalty (fixed cue values: learned ones
    # would diverge on it first, and their checkpoint is refused the same way).
    result = run_cli(
        "--config",
        SMOKE,
        f"train.runs_dir={tmp_path}",
        "train.episodes=16",
        "agent.pavlovian.cues.mode=innate",
        "train.eval_episodes=0",
        "train.learning_starts=41",
        "env.task.collision_penalty=1e38",
        "agent.dqn.huber_delta=1e9",
    )
    assert result.returncode == 1, result.stderr
    assert "non-finite loss" in result.stderr and "Traceback" not in result.stderr
    last = load_checkpoint(tmp_path / "smoke")  # whole, finite and with its digest
    assert last["counters"]["episodes"] >= 4 and last["agent"]["updates"] == 0
    # With learned cues their association diverges first: no checkpoint holds it.
    result = run_cli(
        "--config",
        SMOKE,
        f"train.runs_dir={tmp_path}",
        "train.name=learned",
        "train.eval_episodes=0",
        "train.learning_starts=41",
        "env.task.collision_penalty=1e38",
    )
    assert result.returncode == 1 and "cues.weights holds non-finite values" in result.stderr, result.stderr
    assert not (tmp_path / "learned" / "checkpoints" / "last.pt").exists()


def test_prioritized_replay_trains_and_updates_priorities(tmp_path):
    config = smoke_config(tmp_path, "train.prioritized=true", "train.episodes=8", "train.eval_episodes=0")
    trainer = Trainer(config)
    trainer.train()
    assert trainer.agent.updates > 0
    priorities = trainer.learner.replay.priority[0, : len(trainer.learner.replay)]
    assert priorities.std() > 0, "priorities moved away from the uniform initial value"


def test_prioritized_replay_repeats_with_its_seed(tmp_path):
    # Its draws come from the run's own stream (torchrl's sampler drew from NumPy's unseeded one).
    for name in ("a", "b"):
        config = smoke_config(
            tmp_path,
            "train.prioritized=true",
            "train.episodes=8",
            "train.eval_episodes=0",
            f"train.name={name}",
        )
        Trainer(config).train()
    assert (tmp_path / "a" / "metrics.csv").read_text() == (tmp_path / "b" / "metrics.csv").read_text()


def test_a_fresh_run_never_overwrites_an_existing_one(tmp_path):
    config = smoke_config(tmp_path, "train.episodes=4", "train.eval_episodes=0")
    Trainer(config).train()
    saved = (tmp_path / "smoke" / "metrics.csv").read_bytes()
    result = run_cli("--config", SMOKE, f"train.runs_dir={tmp_path}")
    assert result.returncode == 2 and "already holds a run" in result.stderr
    assert (tmp_path / "smoke" / "metrics.csv").read_bytes() == saved


def test_resume_and_evaluate_cover_the_model_based_parts(tmp_path):
    full = [
        *MODEL_BASED_OVERRIDES,
        "agent.pavlovian.weight=1.0",
        "train.save_buffer=true",
        "train.eval_episodes=1",
        "agent.arbitration.rpe_source=episode",  # its episode outcomes resume too
    ]
    config = smoke_config(tmp_path, "train.episodes=8", *full)
    first = Trainer(config)
    first.train()
    resumed = Trainer.resume(first.run_dir, {"train.episodes": 12})
    for name, tensor in first.agent.model.state_dict().items():
        assert torch.equal(tensor, resumed.agent.model.state_dict()[name]), name
    for name, tensor in first.agent.arbitrator.state_dict().items():
        assert torch.equal(tensor, resumed.agent.arbitrator.state_dict()[name]), name
    assert not torch.equal(first.agent.arbitrator.chi_mf, torch.full_like(first.agent.arbitrator.chi_mf, 0.5))
    for name, tensor in first.learner.episode_surprise.state_dict().items():
        assert torch.equal(tensor, resumed.learner.episode_surprise.state_dict()[name]), name
    assert torch.equal(resumed.learner.imagined_generated, first.learner.imagined_generated)
    assert int(first.learner.imagined_generated[0]) > 0
    assert len(resumed.learner.imagined) == len(first.learner.imagined)
    assert resumed.learner.model_accuracy == first.learner.model_accuracy
    resumed.train()
    agent = load_agent(first.run_dir / "checkpoints" / "last.pt")
    assert agent.agent.model is not None and agent.agent.arbitrator is not None
    observation = resumed.engine.reset()["observation"]
    assert torch.equal(
        agent.act(observation, env=resumed.engine),
        InferenceAgent(resumed.agent).act(observation, env=resumed.engine),
    )
    with (first.run_dir / "metrics.csv").open() as handle:
        last = list(csv.DictReader(handle))[-1]
    assert last["arbitration_weight"] != "" and last["spe"] != ""


def test_evaluation_samples_the_softmax_policy_at_a_temperature(paper_map):
    from pavrl.agents.agent import PavlovianAgent
    from pavrl.envs.engine import BatchedLocalization

    config = load_config(SMOKE)
    engine = BatchedLocalization(paper_map, num_envs=1, config=config.env.task)
    torch.manual_seed(0)
    agent = PavlovianAgent.for_engine(engine, config.agent)

    def trajectories(**options):
        report = evaluate_greedy(agent, paper_map, config.env.task, episodes=3, record=True, **options)
        return report, [t.tolist() for t in report["trajectories"]]

    greedy, greedy_paths = trajectories()
    assert greedy["temperature"] is None
    hot, hot_paths = trajectories(temperature=100.0)
    again, again_paths = trajectories(temperature=100.0)
    assert hot["temperature"] == 100.0 and hot_paths == again_paths  # seeded: reproducible
    assert hot_paths != greedy_paths  # nearly uniform actions, not the argmax
    _, other_seed = trajectories(temperature=100.0, seed=5)
    assert other_seed != hot_paths
    with pytest.raises(ValueError, match="temperature must be > 0"):
        evaluate_greedy(agent, paper_map, config.env.task, episodes=1, temperature=0.0)


# Agents 1 and 2 behind a wall, agent 3 in line of sight of the target.
BEHIND_A_WALL = """\
#########
#1.#....#
#..#..T.#
#2.#.3..#
#.......#
#########
"""


def test_evaluation_counts_the_cells_a_failing_policy_ends_in(paper_map):
    from pavrl.agents.agent import PavlovianAgent
    from pavrl.envs.engine import BatchedLocalization
    from pavrl.envs.geometry import HOVER
    from pavrl.envs.maps import parse_map
    from pavrl.training.evaluate import LOOP_WINDOW

    config = load_config(SMOKE, ["env.task.max_steps=100"])
    engine = BatchedLocalization(paper_map, num_envs=1, config=config.env.task)
    torch.manual_seed(0)
    agent = PavlovianAgent.for_engine(engine, config.agent)

    class Hovering(torch.nn.Module):  # the agent's interface, always hovering
        def __init__(self):
            super().__init__()
            self.config = agent.config
            self.calls = 0

        def policy_preferences(self, observation, successors, pavlovian_weight):
            # Hover ahead of the other actions by step / 100.
            preference = torch.zeros(*observation["vector"].shape[:2], 5)
            preference[..., HOVER] = self.calls / 100
            self.calls += 1
            return preference

    hover = evaluate_greedy(Hovering(), paper_map, config.env.task, 2, pavlovian_weight=0.0)
    assert hover["success_rate"] == 0.0 and hover["failed_cells_last_steps"] == 1.0
    # Gaps 0, 0.01, .., 0.99 over the 100 steps; the last 64 are 0.36 .. 0.99 (lower medians).
    assert hover["median_action_gap"] == pytest.approx(0.49)
    assert hover["failed_action_gap_last_steps"] == pytest.approx(0.67)
    moving = evaluate_greedy(agent, paper_map, config.env.task, episodes=2, record=True, temperature=100.0)
    assert moving["success_rate"] == 0.0
    # The same count from the recorded trajectories: distinct cells of each agent's last 64 steps.
    expected = [
        len({tuple(p) for p in trail[-LOOP_WINDOW:, a].tolist()})
        for trail in moving["trajectories"]
        for a in range(engine.num_agents)
    ]
    assert moving["failed_cells_last_steps"] == pytest.approx(sum(expected) / len(expected))
    assert moving["failed_cells_last_steps"] > 2.0
    # Agents in LOS of the target where the failed episodes ended, from the map's LOS table.
    ends = [trail[-1].tolist() for trail in moving["trajectories"]]
    in_los = [sum(bool(paper_map.los[y, x]) for x, y in end) for end in ends]
    assert moving["failed_agents_in_los"] == pytest.approx(sum(in_los) / len(in_los))
    # A team that hovers where one agent of three, on the target's side of the wall, sees it.
    few = parse_map(BEHIND_A_WALL)
    assert [bool(few.los[y, x]) for x, y in few.starts] == [False, False, True]
    hover_few = evaluate_greedy(Hovering(), few, config.env.task, 2, pavlovian_weight=0.0)
    assert hover_few["success_rate"] == 0.0 and hover_few["failed_agents_in_los"] == 1.0


def test_better_network_evaluates_both_and_serves_the_higher_score(tmp_path):
    config = smoke_config(tmp_path, "train.eval_network=better")
    run_dir = Trainer(config).train()
    # Evaluating the second network leaves training alone: the same episodes as "online"'s.
    online_dir = Trainer(smoke_config(tmp_path / "online", "train.eval_network=online")).train()
    assert (run_dir / "metrics.csv").read_text() == (online_dir / "metrics.csv").read_text()
    with (run_dir / "evaluations.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    by_episode: dict[str, list[dict]] = {}
    for row in rows:
        by_episode.setdefault(row["episode"], []).append(row)
    assert len(by_episode) >= 2
    for pair in by_episode.values():
        assert [r["network"] for r in pair] == ["online", "target"]
        assert sorted(r["served"] for r in pair) == ["0", "1"]
        served = next(r for r in pair if r["served"] == "1")
        other = next(r for r in pair if r["served"] == "0")
        assert float(served["score"]) >= float(other["score"])
        if float(served["score"]) == float(other["score"]):
            assert served["network"] == "online"  # ties go to the network being trained
        for row in pair:
            expected = float(row["success_rate"]) - 1e-3 * float(row["mean_steps"])
            assert float(row["score"]) == pytest.approx(expected)
    # Each checkpoint serves its evaluation's choice; load_agent acts with those weights.
    last_episode = max(by_episode, key=int)
    chosen = next(r["network"] for r in by_episode[last_episode] if r["served"] == "1")
    last = run_dir / "checkpoints" / "last.pt"
    stored = torch.load(last, weights_only=True)
    assert stored["served_network"] == chosen
    agent = load_agent(last)
    assert agent.network_name == chosen
    entry = {"online": "network", "target": "target_network"}[chosen]
    weights = agent.network.state_dict()
    assert all(torch.equal(weights[k], stored["agent"][entry][k]) for k in weights)
    assert load_agent(last, network="target").network_name == "target"
    # The study's run record reads the served rows only.
    from pavrl.study.aggregate import run_record
    from pavrl.study.config import RunSpec

    (run_dir / "wall_clock.json").write_text('{"seconds": 1.0}')
    record = run_record(RunSpec("better", 0, config), run_dir, competent=0.5)
    served_last = next(r for r in by_episode[last_episode] if r["served"] == "1")
    assert record["final_success_rate"] == float(served_last["success_rate"])
    assert record["final_greedy_steps"] == float(served_last["mean_steps"])
    # Entries into GPS-denied cells: one per stint in them at most, at least one per stint
    # that began after the start (the starts have GPS).
    with (run_dir / "metrics.csv").open() as handle:
        metrics = list(csv.DictReader(handle))
    entries = [int(r["gps_denied_entries"]) for r in metrics]
    inside = [int(r["gps_denied_steps"]) for r in metrics]
    assert all(0 < e <= s or e == s == 0 for e, s in zip(entries, inside, strict=True))
    quarter = config.train.episodes // 4
    assert record["hazard_entries_first_quarter"] == sum(entries[:quarter])
    # Steps without a GPS fix: every GPS-denied step, and those regaining a fix after one.
    no_fix = [int(r["no_fix_steps"]) for r in metrics]
    assert all(n >= s for n, s in zip(no_fix, inside, strict=True))
    assert record["no_fix_steps_first_quarter"] == sum(no_fix[:quarter])


def test_evaluations_use_the_configured_network_and_temperature(tmp_path):
    config = smoke_config(tmp_path, "train.eval_network=target", "train.eval_temperature=0.05")
    trainer = Trainer(config)
    run_dir = trainer.train()
    with (run_dir / "evaluations.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert rows and all(float(row["temperature"]) == 0.05 for row in rows)
    # The target network's policy: a copy acting with the Polyak average, the agent untouched.
    agent = trainer.agent
    online = {k: v.clone() for k, v in agent.network.state_dict().items()}
    policy = policy_of(agent, "target")
    assert policy_of(agent, "online") is agent
    for key, value in policy.network.state_dict().items():
        assert torch.equal(value, agent.target_network.state_dict()[key])
    assert any(not torch.equal(online[k], agent.target_network.state_dict()[k]) for k in online)
    assert all(torch.equal(online[k], v) for k, v in agent.network.state_dict().items())
    # load_agent serves the run's eval_network by default, either one on request.
    last = run_dir / "checkpoints" / "last.pt"
    stored = torch.load(last, weights_only=True)["agent"]
    for network, entry in ((None, "target_network"), ("target", "target_network"), ("online", "network")):
        weights = load_agent(last, network=network).network.state_dict()
        assert all(torch.equal(weights[k], stored[entry][k]) for k in weights), network
    observation = trainer.engine.reset()["observation"]
    successors = trainer.engine.successor_observations()
    expected = InferenceAgent(policy).act(observation, successors)
    assert torch.equal(load_agent(last).act(observation, successors), expected)


def test_progress_in_a_log_file_is_plain_lines_with_elapsed_time_and_eta(tmp_path, cli):
    code, err = cli(
        "--config", SMOKE, f"train.runs_dir={tmp_path}", "train.progress_seconds=0.01", "train.episodes=8"
    )
    assert code == 0, err
    lines = [line for line in err.splitlines() if line.startswith("[smoke]")]
    assert "\r" not in err, "not a terminal: no in-place status line"
    status = [line for line in lines if "ETA" in line]
    assert status and all("elapsed" in line and "env-steps/s" in line for line in status)
    assert any("evaluating the checkpoint (2 episodes of at most 40 steps)" in line for line in lines)
    assert "best.pt: episode" in cli.out and "last.pt: episode" in cli.out


def test_the_run_summary_warns_when_the_last_checkpoint_fails_where_the_best_succeeds(tmp_path):
    from pavrl.files import atomic_write_csv
    from pavrl.training.episodes import run_summary
    from pavrl.training.metrics import EVALUATION_COLUMNS

    rows = [
        {"episode": 100, "success_rate": 1.0, "mean_steps": 28.0, "network": "online", "served": 1},
        {"episode": 200, "success_rate": 0.0, "mean_steps": 800.0, "network": "online", "served": 1},
    ]
    atomic_write_csv(tmp_path / "evaluations.csv", rows, EVALUATION_COLUMNS)
    lines, warning = run_summary(tmp_path)
    assert lines == [
        "best.pt: episode 100, success 100%, mean 28.0 steps (online network)",
        "last.pt: episode 200, success 0%, mean 800.0 steps (online network)",
    ]
    assert (
        "last.pt's evaluation policy succeeds in 0%" in warning
        and "best.pt's (episode 100) in 100%" in warning
    )
    atomic_write_csv(tmp_path / "evaluations.csv", rows[:1], EVALUATION_COLUMNS)
    assert run_summary(tmp_path)[1] is None
    failing = [{**rows[1], "success_rate_no_bias": 1.0, "mean_steps_no_bias": 27.0}]
    atomic_write_csv(tmp_path / "evaluations.csv", failing, EVALUATION_COLUMNS)
    warning = run_summary(tmp_path)[1]
    assert warning.startswith("no checkpoint's evaluation policy succeeded")
    assert "without the Pavlovian bias (--pavlovian-weight 0) last.pt succeeds in 100%" in warning


def test_tensorboard_has_the_config_as_hparams_and_reports_name_their_units(tmp_path, cli):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    code, err = cli("--config", SMOKE, f"train.runs_dir={tmp_path}", "train.episodes=4")
    assert code == 0, err
    events = EventAccumulator(str(tmp_path / "smoke" / "tensorboard"))
    events.Reload()
    assert "_hparams_/experiment" in events.PluginTagToContent("hparams")
    code, err = cli("--evaluate", tmp_path / "smoke", "--episodes", 1)
    assert code == 0, err
    units = json.loads((tmp_path / "smoke" / "eval.json").read_text())["units"]
    assert units["mean_gps_denied_steps"].endswith("summed over agents")


def test_a_fading_pavlovian_prior_trains_evaluates_and_serves_its_weight_of_the_moment(tmp_path):
    """agent.pavlovian.fade_fraction: the training policy, each evaluation and each
    checkpoint's policy act with w_P of their episode; the state-value cue baseline and the
    bias limit run in the same loop."""
    config = smoke_config(
        tmp_path,
        "train.episodes=16",
        "train.checkpoint_every=4",
        "train.keep_checkpoints=8",
        "env.task.max_steps=40",
        "agent.pavlovian.weight=2.0",
        "agent.pavlovian.fade_fraction=0.5",
        "agent.pavlovian.bias_limit=q_spread",
        "agent.pavlovian.cues.baseline=state_value",
        "agent.pavlovian.cues.learning_fraction=1.0",
    )
    trainer = Trainer(config)
    run_dir = trainer.train()
    with (run_dir / "evaluations.csv").open() as handle:
        rows = [r for r in csv.DictReader(handle) if r["served"] == "1"]
    # w_P = 2 (1 - episode / 8), down to 0 at episode 8 of 16.
    weights = [float(r["pavlovian_weight"]) for r in rows]
    assert weights == [pytest.approx(max(0.0, 2.0 * (1 - int(r["episode"]) / 8))) for r in rows]
    assert weights[0] > 0.0 and weights[-1] == 0.0
    assert rows[0]["success_rate_no_bias"] != "" and rows[-1]["success_rate_no_bias"] == ""
    assert trainer.agent.pavlovian_weight == 0.0
    assert load_agent(run_dir / "checkpoints" / "last.pt").pavlovian_weight == 0.0
    first = sorted((run_dir / "checkpoints").glob("ckpt_*.pt"))[0]
    assert load_agent(first).pavlovian_weight == pytest.approx(weights[0])
    assert trainer.cues.weights.abs().sum() > 0, "the cues learned nothing"


def test_the_target_moves_every_switch_episodes_and_the_evaluations_follow_it(tmp_path):
    """The nonstationary regime: block b of 4 episodes plays site b mod 3, its moves slipping
    in odd blocks; the greedy evaluations play the site and slips of the episode that follows
    them, the final one those of the last episode (not of a block after the budget)."""
    config = smoke_config(
        tmp_path, "train.episodes=16", "train.checkpoint_every=4", "env.task.max_steps=30", *NONSTATIONARY
    )
    run_dir = Trainer(config).train()
    with (run_dir / "evaluations.csv").open() as handle:
        evaluations = list(csv.DictReader(handle))
    assert len(evaluations) >= 3 and evaluations[-1]["episode"] == "16"
    for row in evaluations:
        block = min(int(row["episode"]), 15) // 4
        assert (int(row["target_site"]), int(row["slipping"])) == (block % 3, block % 2), row
    with (run_dir / "metrics.csv").open() as handle:
        metrics = list(csv.DictReader(handle))
    sites = [int(r["map_index"]) for r in metrics]
    assert sites[:4] == [0] * 4 and {1, 2} <= set(sites)


def test_a_moving_target_or_slips_without_their_schedule_are_refused(tmp_path):
    with pytest.raises(ConfigError, match="target_switch_episodes = 4 moves the target"):
        smoke_config(tmp_path, "env.target_switch_episodes=4")
    with pytest.raises(ConfigError, match="slip_in_alternate_blocks needs"):
        smoke_config(tmp_path, "env.slip_in_alternate_blocks=true", "env.target_switch_episodes=0")
