import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test

import pavrl  # noqa: F401  (registers the Gymnasium id)
from pavrl.envs import BatchedLocalization, TorchRLLocalization, parallel_env
from pavrl.envs.policies import ShortestPathPolicy

INFO_KEYS = {
    "peb",
    "success",
    "position",
    "los",
    "gps_denied",
    "collision",
    "instrumental_reward",
    "cue_reward",
    "cue_events",
}


@pytest.mark.parametrize(
    "options", [{}, {"observe_visits": True, "new_cell_reward": 0.1}], ids=["plain", "visits"]
)
def test_pettingzoo_api_and_seed_tests(options):
    parallel_api_test(parallel_env("paper", **options), num_cycles=300)
    parallel_seed_test(lambda: parallel_env("paper", **options), num_cycles=200)


def test_pettingzoo_infos_from_reset_on():
    env = parallel_env("paper", max_steps=5)
    obs, infos = env.reset(seed=1)
    assert env.agents == ["uav_0", "uav_1", "uav_2", "uav_3"]
    for agent in env.agents:
        assert INFO_KEYS <= set(infos[agent])
        assert env.observation_space(agent).contains(obs[agent])
    assert infos["uav_0"]["peb"] == pytest.approx(52.6, abs=0.1)
    assert tuple(infos["uav_1"]["position"]) == (2, 16)
    for _ in range(5):
        obs, rewards, terms, truncs, infos = env.step({a: 4 for a in env.agents})
    assert all(truncs.values()) and env.agents == []
    with pytest.raises(RuntimeError):
        env.step({})


def test_pettingzoo_reward_mixes_cue_reward_by_weight():
    for weight in (0.0, 1.0):
        env = parallel_env("paper", cue_reward_weight=weight)
        env.reset(seed=0)
        _, rewards, _, _, infos = env.step({a: 1 for a in env.agents})
        for a in env.possible_agents:
            expected = infos[a]["instrumental_reward"] + weight * infos[a]["cue_reward"]
            assert rewards[a] == pytest.approx(expected)


def test_bad_options_are_named():
    with pytest.raises(ValueError, match="unknown key 'max_step'; did you mean 'max_steps'"):
        parallel_env("paper", max_step=10)
    with pytest.raises(ValueError, match="radio.bandwidth"):
        parallel_env("paper", radio={"bandwidth": 1e6})
    with pytest.raises(ValueError, match="'max_steps' must be an integer"):
        parallel_env("paper", max_steps="long")
    with pytest.raises(ValueError, match="render_mode"):
        parallel_env("paper", render_mode="human")


def test_gymnasium_env_passes_checker():
    env = gymnasium.make("pavrl/UAVLocalization-v0")
    check_env(env.unwrapped, skip_render_check=False)
    env = gymnasium.make("pavrl/UAVLocalization-v0", observe_visits=True)
    check_env(env.unwrapped)
    assert env.observation_space["patch"].shape == (5, 11, 11)
    env = gymnasium.make("pavrl/UAVLocalization-v0", teammates="hover", agent_index=2, render_mode="ansi")
    check_env(env.unwrapped)


def test_gymnasium_teammates_walk_shortest_paths(paper_map):
    env = gymnasium.make("pavrl/UAVLocalization-v0")
    obs, info = env.reset(seed=0)
    policy = ShortestPathPolicy(paper_map)
    engine = env.unwrapped.engine
    for t in range(60):
        own = int(policy(engine.cell)[0, 0])
        obs, reward, terminated, truncated, info = env.step(own)
        if terminated:
            break
    assert terminated and info["success"] and t < 35


@pytest.mark.parametrize(
    "options", [{}, {"observe_visits": True, "new_cell_reward": 0.1}], ids=["plain", "visits"]
)
def test_torchrl_env_passes_check_env_specs(options):
    from torchrl.envs.utils import check_env_specs

    env = TorchRLLocalization("paper", num_envs=3, seed=0, **options)
    check_env_specs(env)
    rollout = env.rollout(20)
    assert rollout["next", "uav", "reward"].shape == (3, 20, 4, 1)
    assert rollout["next", "peb"].shape == (3, 20, 1)


def test_torchrl_partial_reset():
    env = TorchRLLocalization("paper", num_envs=2, seed=0, max_steps=3)
    td = env.reset()
    for _ in range(3):
        td["uav", "action"] = torch.full((2, 4), 4)
        td, td_next_root = env.step_and_maybe_reset(td)
        td = td_next_root
    assert td["uav", "position"][0, 0].tolist() == [10, 20]
    assert env.engine.steps.tolist() == [0, 0]


def _engine_trajectory(actions, seed):
    engine = BatchedLocalization("paper", num_envs=1, seed=seed, auto_reset=False)
    first = engine.reset()["observation"]
    rows = [(first["vector"][0].numpy(), first["patch"][0].numpy(), None, None)]
    for a in actions:
        out = engine.step(torch.tensor([a]))["next"]
        rows.append(
            (
                out["observation", "vector"][0].numpy(),
                out["observation", "patch"][0].numpy(),
                out["reward", "instrumental"][0].numpy(),
                out["info", "position"][0].numpy(),
            )
        )
    return rows


def test_same_seed_same_trajectory_in_every_front_end(paper_map):
    rng = np.random.default_rng(0)
    # Random moves, with agent 1 sent through a GPS-denied area so noise matters.
    actions = rng.integers(0, 5, size=(60, 4)).tolist()
    seed = 11
    reference = _engine_trajectory(actions, seed)

    pz = parallel_env("paper")
    obs, _ = pz.reset(seed=seed)
    assert np.array_equal(obs["uav_2"]["vector"], reference[0][0][2])
    for t, a in enumerate(actions, start=1):
        obs, rewards, _, _, infos = pz.step(dict(zip(pz.possible_agents, a, strict=True)))
        vec, patch, instrumental, position = reference[t]
        for k, agent in enumerate(pz.possible_agents):
            assert np.array_equal(obs[agent]["vector"], vec[k])
            assert np.array_equal(obs[agent]["patch"], patch[k])
            assert rewards[agent] == pytest.approx(float(instrumental[k]))
            assert np.array_equal(infos[agent]["position"], position[k])

    trl = TorchRLLocalization("paper", num_envs=1, seed=seed)
    td = trl.reset()
    assert np.array_equal(td["uav", "observation", "vector"][0].numpy(), reference[0][0])
    for t, a in enumerate(actions, start=1):
        td["uav", "action"] = torch.tensor([a])
        td = trl.step(td)["next"]
        vec, patch, instrumental, position = reference[t]
        assert np.array_equal(td["uav", "observation", "vector"][0].numpy(), vec)
        assert np.array_equal(td["uav", "observation", "patch"][0].numpy(), patch)
        assert np.allclose(td["uav", "reward"][0, :, 0].numpy(), instrumental)

    # Gymnasium: the learner is agent 0, teammates hover; replay that in the engine.
    hover_actions = [[a[0], 4, 4, 4] for a in actions]
    reference = _engine_trajectory(hover_actions, seed)
    env = gymnasium.make("pavrl/UAVLocalization-v0", teammates="hover")
    obs, _ = env.reset(seed=seed)
    assert np.array_equal(obs["vector"], reference[0][0][0])
    for t, a in enumerate(hover_actions, start=1):
        obs, reward, *_ = env.step(a[0])
        assert np.array_equal(obs["vector"], reference[t][0][0])
        assert reward == pytest.approx(float(reference[t][2][0]))


def test_pettingzoo_env_runs_inside_torchrls_wrapper():
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper
    from torchrl.envs.utils import check_env_specs

    env = PettingZooWrapper(parallel_env("paper", max_steps=20), use_mask=True, done_on_any=False)
    assert env.group_map == {"uav": ["uav_0", "uav_1", "uav_2", "uav_3"]}
    check_env_specs(env)
    rollout = env.rollout(25, break_when_any_done=False)
    assert rollout["next", "uav", "info", "peb"].shape == (25, 4)


def test_async_vector_env_with_the_default_start_method():
    # In a subprocess with a timeout: the failure this guards against is a hang (a child
    # forked after torch's thread pool ran blocks in its first parallel kernel).
    import subprocess
    import sys

    script = (
        "import gymnasium, pavrl\n"
        "env = gymnasium.make_vec('pavrl/UAVLocalization-v0', num_envs=2, vectorization_mode='async')\n"
        "observation, _ = env.reset(seed=0)\n"
        "env.step(env.action_space.sample())\n"
        "print(observation['vector'].shape)\n"
        "env.close()\n"
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "(2, 20)"


def test_torchrl_gymenv_by_id():
    from torchrl.envs import GymEnv
    from torchrl.envs.utils import check_env_specs

    env = GymEnv("pavrl/UAVLocalization-v0")  # torchrl passes frameskip, and retries without
    check_env_specs(env)
    assert env.rollout(3)["next", "reward"].shape == (3, 1)


def test_unknown_options_are_type_errors_naming_the_key():
    with pytest.raises(TypeError, match="unexpected keyword argument 'frameskip'"):
        gymnasium.make("pavrl/UAVLocalization-v0", frameskip=4)
    with pytest.raises(ValueError, match="did you mean 'max_steps'"):
        gymnasium.make("pavrl/UAVLocalization-v0", max_step=4)
