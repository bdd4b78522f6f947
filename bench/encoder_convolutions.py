"""K runs' encoder convolutions, each run with its own weights, four ways, on this machine.

Usage: python bench/encoder_convolutions.py [--runs 64] [--patches 64 320] [--threads 0]
                                            [--repeats 5]

Lockstep training (pavrl/agents/stacked.py) evaluates the observation encoder of K runs, each
with its own weights, on each run's batch of patches. This times the encoder's two
convolutions (``NetworkConfig()``'s channels, 3 x 3, the second of stride 2, ReLU after
each) on K runs x N patches of the observation's shape, forward without grad and forward
plus the weights' backward, as:

- ``per_run``: one ordinary convolution per run and layer (what ``train.lockstep_encoder:
  per_run`` does inside vmap);
- ``per_run_channels_last``: the same with the input in channels_last memory format;
- ``grouped``: one grouped convolution over all runs per layer (what torch.vmap makes of a
  convolution with per-run weights, ``train.lockstep_encoder: vmap``);
- ``unfold_bmm``: the patches unfolded (im2col) and one batched matmul over runs per layer
  (``torch.baddbmm`` with weights [K, C_in * 9, C_out]).

Every variant's output is checked against ``per_run``'s. Times are ms per call and the
ratio to ``per_run`` in the same invocation.
"""

from __future__ import annotations

import argparse

import torch
import torch.nn.functional as F
from network_wrappers import milliseconds  # bench/, the script's folder

from pavrl.config.agent import NetworkConfig
from pavrl.envs.config import LocalizationConfig
from pavrl.envs.engine import PATCH_CHANNELS


def layers(runs: int, generator: torch.Generator) -> list[tuple[torch.Tensor, torch.Tensor, int]]:
    """Per-run (weight [K, C_out, C_in, 3, 3], bias [K, C_out], stride) of the two convolutions."""
    channels = [len(PATCH_CHANNELS), *NetworkConfig().conv_channels]
    out = []
    for c_in, c_out, stride in zip(channels[:-1], channels[1:], (1, 2), strict=True):
        weight = torch.randn(runs, c_out, c_in, 3, 3, generator=generator) / (3 * c_in**0.5)
        bias = torch.randn(runs, c_out, generator=generator) * 0.1
        out.append((weight, bias, stride))
    return out


def per_run(x, convs, channels_last=False):
    outputs = []
    for k in range(x.shape[0]):
        h = x[k].contiguous(memory_format=torch.channels_last) if channels_last else x[k]
        for weight, bias, stride in convs:
            h = F.relu(F.conv2d(h, weight[k], bias[k], stride=stride, padding=1))
        outputs.append(h)
    return torch.stack(outputs)


def grouped(x, convs):
    runs, n = x.shape[:2]
    h = x.transpose(0, 1).reshape(n, -1, *x.shape[-2:])  # [N, K * C, H, W]
    for weight, bias, stride in convs:
        h = F.relu(F.conv2d(h, weight.flatten(0, 1), bias.flatten(), stride=stride, padding=1, groups=runs))
    return h.reshape(n, runs, -1, *h.shape[-2:]).transpose(0, 1)


def unfold_bmm(x, convs):
    runs, n = x.shape[:2]
    h = x.flatten(0, 1)  # [K * N, C, H, W]
    for weight, bias, stride in convs:
        c_out = weight.shape[1]
        side = (h.shape[-1] + 2 - 3) // stride + 1
        columns = F.unfold(h, 3, padding=1, stride=stride)  # [K * N, C_in * 9, side^2]
        columns = columns.reshape(runs, n, -1, side * side).transpose(2, 3).reshape(runs, n * side * side, -1)
        out = torch.baddbmm(bias[:, None, :], columns, weight.flatten(2).transpose(1, 2)).relu()
        h = out.reshape(runs * n, side, side, c_out).permute(0, 3, 1, 2)
    return h.reshape(runs, n, *h.shape[1:])


VARIANTS = {
    "per_run": per_run,
    "per_run_channels_last": lambda x, convs: per_run(x, convs, channels_last=True),
    "grouped": grouped,
    "unfold_bmm": unfold_bmm,
}


def time_call(fn, x, convs, backward: bool, repeats: int) -> float:
    """Mean ms per call of ``fn`` (with the weights' backward when ``backward``)."""
    leaves = [t for weight, bias, _ in convs for t in (weight, bias)]

    def once():
        with torch.set_grad_enabled(backward):
            y = fn(x, convs)
            if backward:
                torch.autograd.grad(y.sum(), leaves)

    return milliseconds(once, repeats)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=64)
    parser.add_argument("--patches", type=int, nargs="+", default=[64, 320], help="patches per run")
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's default)")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    generator = torch.Generator().manual_seed(0)
    convs = layers(args.runs, generator)
    for weight, bias, _ in convs:
        weight.requires_grad_()
        bias.requires_grad_()
    print(f"{args.runs} runs, torch threads {torch.get_num_threads()}, {args.repeats} repeats")
    for patches in args.patches:
        side = LocalizationConfig().patch_size
        x = torch.rand(args.runs, patches, len(PATCH_CHANNELS), side, side, generator=generator)
        with torch.no_grad():
            reference = per_run(x, convs)
            for name, fn in VARIANTS.items():
                error = (fn(x, convs) - reference).abs().max().item()
                if error > 1e-4:
                    raise AssertionError(f"{name} differs from per_run by {error}")
        for backward in (False, True):
            times = {name: time_call(fn, x, convs, backward, args.repeats) for name, fn in VARIANTS.items()}
            mode = "forward + backward" if backward else "forward, no grad"
            base = times["per_run"]
            cells = ", ".join(f"{name} {ms:.1f} ms ({ms / base:.2f}x)" for name, ms in times.items())
            print(f"{patches} patches per run, {mode}: {cells}")


if __name__ == "__main__":
    main()
