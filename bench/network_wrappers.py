"""Why shared-parameter networks are torchrl's MLP and ConvNet, not its multi-agent modules.

Usage: python bench/network_wrappers.py [--batch 16] [--repeats 300] [--threads 1]

torchrl's ``MultiAgentMLP`` and ``MultiAgentConvNet`` with ``share_params=True`` compute
the same as an ``MLP`` / ``ConvNet`` applied over the agent dim (from the same initial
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
from torch import nn
from torchrl.modules import MLP, ConvNet, MultiAgentConvNet, MultiAgentMLP

from pavrl.models.networks import conv_layers, mlp_layers
from pavrl.training.config import NetworkConfig

AGENTS = 4
PATCH = 11  # the default env.observation.patch_size
VECTOR = 20  # about the observation vector's width


def layers(config: NetworkConfig) -> list[tuple[str, dict, tuple[int, ...]]]:
    """(name, keyword arguments, input shape after the batch and agent dims) of each layer."""
    conv = conv_layers(config)
    side = (PATCH + 2 - 3) // 2 + 1
    encoder_inputs = config.conv_channels[1] * side * side + VECTOR
    mlp = mlp_layers(config)
    encoder_mlp = dict(in_features=encoder_inputs, out_features=config.latent, **mlp)
    return [
        ("encoder conv", conv, (4, PATCH, PATCH)),
        ("encoder mlp", encoder_mlp, (encoder_inputs,)),
        ("value head", dict(in_features=config.latent, out_features=1, **mlp), (config.latent,)),
        ("advantage head", dict(in_features=config.latent, out_features=5, **mlp), (config.latent,)),
        ("Pavlovian head", dict(in_features=config.latent, out_features=1, **mlp), (config.latent,)),
    ]


def build(name: str, kwargs: dict, multi_agent: bool) -> nn.Module:
    torch.manual_seed(0)
    if "conv" in name:
        if multi_agent:
            return MultiAgentConvNet(n_agents=AGENTS, centralized=False, share_params=True, **kwargs)
        return ConvNet(**kwargs)
    if multi_agent:
        inputs, outputs = kwargs.pop("in_features"), kwargs.pop("out_features")
        return MultiAgentMLP(
            n_agent_inputs=inputs,
            n_agent_outputs=outputs,
            n_agents=AGENTS,
            centralized=False,
            share_params=True,
            **kwargs,
        )
    return MLP(**kwargs)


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
        for name, kwargs, shape in layers(NetworkConfig()):
            plain, wrapped = build(name, dict(kwargs), False), build(name, dict(kwargs), True)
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
