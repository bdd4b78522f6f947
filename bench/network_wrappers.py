"""Why shared-parameter networks are torchrl's MLP and ConvNet, not its multi-agent modules.

Usage: python bench/network_wrappers.py [--batch 16] [--repeats 300] [--threads 1]

torchrl's ``MultiAgentMLP`` and ``MultiAgentConvNet`` with ``share_params=True`` compute
the same as an ``MLP`` / ``ConvNet`` applied over the agent dim (with the same
weights), but swap their parameters into an empty network on every forward (tensordict's
``to_module``). This times, in one run, the layers of pavrl's agent network
(pavrl.models.networks: the encoder's convolutions and MLP, the dueling and Pavlovian
heads) both ways, on ``--batch`` x 4 agents (16: acting on 16 envs; 64: a replayed batch),
forward alone and forward + backward, and checks that both give the same outputs.
"""

from __future__ import annotations

import argparse
import time

import torch
from tensordict import TensorDict
from torch import nn
from torchrl.modules import MultiAgentConvNet, MultiAgentMLP

from pavrl.config.agent import NetworkConfig
from pavrl.envs.engine import VECTOR_FEATURES
from pavrl.envs.geometry import NUM_ACTIONS
from pavrl.models.networks import AgentNetwork, conv_layers, mlp_layers

AGENTS = 4
PATCH = 11  # the default env.observation.patch_size


def layers(config: NetworkConfig) -> list[tuple[str, nn.Module, nn.Module, tuple[int, ...]]]:
    """(name, pavrl's layer, its multi-agent twin with the same weights, the input shape after
    the batch and agent dims) of each layer of pavrl's agent network."""
    torch.manual_seed(0)
    network = AgentNetwork(AGENTS, PATCH, len(VECTOR_FEATURES), NUM_ACTIONS, config)
    conv = MultiAgentConvNet(n_agents=AGENTS, centralized=False, share_params=True, **conv_layers(config))
    TensorDict.from_module(network.encoder.conv).to_module(conv.params)  # the same weights
    rows = [("encoder conv", network.encoder.conv, conv, (4, PATCH, PATCH))]
    for name, mlp in (
        ("encoder mlp", network.encoder.mlp),
        ("value head", network.value),
        ("advantage head", network.advantage),
        ("Pavlovian head", network.pavlovian),
    ):
        inputs, outputs = mlp[0].in_features, mlp[-1].out_features
        twin = MultiAgentMLP(
            n_agent_inputs=inputs,
            n_agent_outputs=outputs,
            n_agents=AGENTS,
            centralized=False,
            share_params=True,
            **mlp_layers(config),
        )
        TensorDict.from_module(mlp).to_module(twin.params)  # the same weights
        rows.append((name, mlp, twin, (inputs,)))
    return rows


def milliseconds(call, repeats: int) -> float:
    for _ in range(5):
        call()
    start = time.perf_counter()
    for _ in range(repeats):
        call()
    return (time.perf_counter() - start) / repeats * 1000.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, nargs="+", default=[16, 64])
    parser.add_argument("--repeats", type=int, default=300)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, {AGENTS} agents")
    for batch in args.batch:
        totals = {False: [0.0, 0.0], True: [0.0, 0.0]}
        for name, plain, wrapped, shape in layers(NetworkConfig()):
            inputs = torch.randn(batch, AGENTS, *shape)
            with torch.no_grad():
                assert torch.equal(plain(inputs), wrapped(inputs)), name
            row = []
            for multi_agent, module in ((False, plain), (True, wrapped)):
                with torch.no_grad():
                    forward = milliseconds(lambda m=module, x=inputs: m(x), args.repeats)
                both = milliseconds(lambda m=module, x=inputs: m(x).sum().backward(), args.repeats)
                totals[multi_agent][0] += forward
                totals[multi_agent][1] += both
                row += [forward, both]
            print(
                f"batch {batch:3d} x {AGENTS}, {name:15s}: forward {row[0]:.3f} ms "
                f"(multi-agent {row[2]:.3f}), forward + backward {row[1]:.3f} ms (multi-agent {row[3]:.3f})"
            )
        (pf, pb), (mf, mb) = totals[False], totals[True]
        print(
            f"batch {batch:3d} x {AGENTS}, all five layers: forward {pf:.3f} ms against {mf:.3f} "
            f"({mf / pf:.2f}x), forward + backward {pb:.3f} ms against {mb:.3f} ({mb / pb:.2f}x)"
        )


if __name__ == "__main__":
    main()
