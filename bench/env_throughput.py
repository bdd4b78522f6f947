"""Throughput of the batched engine against the PettingZoo front end, and big-map memory.

Usage: python bench/env_throughput.py [--steps 200] [--envs 1 64 1024 4096] [--threads N]
                                     [--maps generated:256x256:0 generated:512x512:0] [--visits]
                                     [--successors]

Prints agent-steps/s (one agent moving one step, observations included) of
BatchedLocalization on the paper map at each number of envs, of the PettingZoo front end
(one env, dict actions), their ratio, the same engine rate on each of ``--maps`` as a ratio
to the paper map's in the same run, and the peak resident memory of a process running 64
envs of a generated 1024 x 1024 map. ``--visits`` also times every setting with the
episodic visit memory (``env.task.observe_visits``), as a ratio to the same setting without.
``--successors`` times ``successor_observations()`` (each agent's observation after each of
its 5 actions, what the Pavlovian bias evaluates V_P at every acting step) on the paper map,
with and without the memory, in ms per call and as a multiple of one step's time.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

import torch

from pavrl.envs import BatchedLocalization, LocalizationConfig, parallel_env
from pavrl.envs.maps import map_from_spec


def _engine_and_actions(
    num_envs: int, steps: int, device: str, grid_map="paper", config: LocalizationConfig | None = None
) -> tuple[BatchedLocalization, torch.Tensor]:
    """An engine of ``num_envs`` envs of ``grid_map`` and ``steps`` batches of random actions."""
    engine = BatchedLocalization(grid_map, num_envs=num_envs, device=device, seed=0, config=config)
    generator = torch.Generator().manual_seed(0)
    actions = torch.randint(0, 5, (steps, num_envs, engine.num_agents), generator=generator).to(device)
    return engine, actions


def _synchronize(device: str) -> None:
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def engine_rate(
    num_envs: int, steps: int, device: str, grid_map="paper", config: LocalizationConfig | None = None
) -> float:
    """Agent-steps/s of ``num_envs`` envs of ``grid_map`` stepped ``steps`` times, random actions."""
    engine, actions = _engine_and_actions(num_envs, steps, device, grid_map, config)
    for t in range(min(20, steps)):  # warm-up
        engine.step(actions[t])
    _synchronize(device)
    start = time.perf_counter()
    for t in range(steps):
        engine.step(actions[t])
    _synchronize(device)
    return steps * num_envs * engine.num_agents / (time.perf_counter() - start)


def successor_cost(
    num_envs: int, steps: int, device: str, config: LocalizationConfig | None = None
) -> tuple[float, float]:
    """Seconds per call of ``successor_observations()`` and of ``step`` on ``num_envs`` paper-map
    envs, each timed over ``steps`` calls along one random-action trajectory."""
    engine, actions = _engine_and_actions(num_envs, steps, device, "paper", config)
    step_s = successor_s = 0.0
    for t in range(steps):
        start = time.perf_counter()
        engine.successor_observations()
        _synchronize(device)
        middle = time.perf_counter()
        engine.step(actions[t])
        _synchronize(device)
        successor_s += middle - start
        step_s += time.perf_counter() - middle
    return successor_s / steps, step_s / steps


def pettingzoo_rate(steps: int) -> float:
    env = parallel_env("paper")
    env.reset(seed=0)
    generator = torch.Generator().manual_seed(0)
    actions = torch.randint(0, 5, (steps, len(env.possible_agents)), generator=generator).tolist()
    start = time.perf_counter()
    agent_steps = 0
    for t in range(steps):
        if not env.agents:
            env.reset()
        env.step(dict(zip(env.possible_agents, actions[t], strict=True)))
        agent_steps += len(env.possible_agents)
    return agent_steps / (time.perf_counter() - start)


_MEMORY_PROBE = """
import json, resource, time, torch
from pavrl.envs import BatchedLocalization, generate_map
t0 = time.perf_counter()
grid_map = generate_map(1024, 1024, seed=0)
engine = BatchedLocalization(grid_map, num_envs=64, device={device!r}, seed=0)
setup = time.perf_counter() - t0
actions = torch.randint(0, 5, (64, engine.num_agents))
t0 = time.perf_counter()
for _ in range(50):
    engine.step(actions.to({device!r}))
rate = 50 * 64 * engine.num_agents / (time.perf_counter() - t0)
print(json.dumps({{"peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "setup_s": setup, "agent_steps_per_s": rate}}))
"""


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--steps", type=int, default=200, help="timed steps per setting")
    parser.add_argument("--envs", type=int, nargs="+", default=[1, 64, 1024, 4096])
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--threads", type=int, default=None, help="torch intra-op threads")
    parser.add_argument("--maps", nargs="*", default=[], help="bigger maps to compare with the paper map")
    parser.add_argument("--visits", action="store_true", help="also time the episodic visit memory")
    parser.add_argument(
        "--successors", action="store_true", help="also time the successor observations (paper map)"
    )
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, device {args.device}")
    pz = pettingzoo_rate(args.steps * 5)
    print(f"PettingZoo front end (1 env):      {pz:>12,.0f} agent-steps/s")
    paper = {}
    for num_envs in args.envs:
        rate = paper[num_envs] = engine_rate(num_envs, args.steps, args.device)
        print(
            f"BatchedLocalization {num_envs:>5} envs:   {rate:>12,.0f} agent-steps/s  "
            f"({rate / pz:,.1f}x PettingZoo)"
        )
    plain = {("paper", n): rate for n, rate in paper.items()}
    for spec in args.maps:
        grid_map = map_from_spec(spec)
        for num_envs in args.envs:
            rate = plain[spec, num_envs] = engine_rate(num_envs, args.steps, args.device, grid_map)
            print(
                f"{spec} {num_envs:>5} envs: {rate:>12,.0f} agent-steps/s  "
                f"({rate / paper[num_envs]:.2f}x the paper map)"
            )
    if args.visits:
        visits = LocalizationConfig(observe_visits=True)
        for spec in ["paper", *args.maps]:
            for num_envs in args.envs:
                rate = engine_rate(num_envs, args.steps, args.device, map_from_spec(spec), visits)
                print(
                    f"{spec} {num_envs:>5} envs, visit memory: {rate:>12,.0f} agent-steps/s  "
                    f"({rate / plain[spec, num_envs]:.2f}x without)"
                )
    if args.successors:
        for observe_visits in (False, True):
            config = LocalizationConfig(observe_visits=observe_visits)
            for num_envs in args.envs:
                successor_cost(num_envs, 10, args.device, config)  # warm-up
                per_call, per_step = successor_cost(num_envs, args.steps, args.device, config)
                print(
                    f"successor observations {num_envs:>5} envs{', visit memory' if observe_visits else ''}: "
                    f"{per_call * 1e3:8.3f} ms per call ({per_call / per_step:.2f}x a step)"
                )
    probe = subprocess.run(
        [sys.executable, "-c", _MEMORY_PROBE.format(device=args.device)],
        capture_output=True,
        text=True,
        check=True,
    )
    mem = json.loads(probe.stdout.strip().splitlines()[-1])
    print(
        f"64 envs of a generated 1024x1024 map: peak RSS {mem['peak_rss_mb']:,.0f} MB, "
        f"setup (generate + LOS + tables) {mem['setup_s']:.2f} s, "
        f"{mem['agent_steps_per_s']:,.0f} agent-steps/s"
    )


if __name__ == "__main__":
    main()
