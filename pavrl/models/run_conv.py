"""Convolutions over stacked per-run weights: one ordinary convolution per run under vmap.

torch.vmap turns a convolution whose weights carry the vmapped (run) dim into one grouped
convolution with a group per run. On CPU that kernel is several times slower than the
same work as ordinary convolutions, and it gets worse with the number of groups
(BENCHMARKS.md: 7 ms per call at 16 runs, 101 ms at 64). :class:`PerRunConv2d` is a
convolution with its own vmap rule, one ordinary convolution per run, and its own
backward (``aten.convolution_backward``, what autograd uses for ``conv2d``), so it composes
with vmap and with autograd outside it. Outside vmap it is ``F.conv2d``.
"""

from __future__ import annotations

import functools

import torch
import torch.nn.functional as F
from torch import nn


class PerRunConv2d(torch.autograd.Function):
    """``F.conv2d(x, weight, bias, stride, padding)`` (dilation 1, one group)."""

    @staticmethod
    def forward(x, weight, bias, stride, padding):
        return F.conv2d(x, weight, bias, stride, padding)

    @staticmethod
    def setup_context(ctx, inputs, output):
        x, weight, bias, stride, padding = inputs
        ctx.save_for_backward(x, weight)
        ctx.stride, ctx.padding, ctx.has_bias = stride, padding, bias is not None

    @staticmethod
    def backward(ctx, grad):
        x, weight = ctx.saved_tensors
        mask = [ctx.needs_input_grad[0], ctx.needs_input_grad[1], ctx.has_bias and ctx.needs_input_grad[2]]
        grad_x, grad_weight, grad_bias = torch.ops.aten.convolution_backward(
            grad,
            x,
            weight,
            [weight.shape[0]] if ctx.has_bias else None,
            list(ctx.stride),
            list(ctx.padding),
            [1, 1],
            False,
            [0, 0],
            1,
            mask,
        )
        return grad_x, grad_weight, grad_bias if ctx.has_bias else None, None, None

    @staticmethod
    def vmap(info, in_dims, x, weight, bias, stride, padding):
        def runs(tensor, dim):
            # unbind, not select: its backward stacks the K gradients once, where K selects
            # would each write a full-size zero gradient (O(K^2) memory traffic).
            if tensor is None or dim is None:
                return [tensor] * info.batch_size
            return tensor.unbind(dim)

        slices = zip(*(runs(t, d) for t, d in zip((x, weight, bias), in_dims[:3], strict=True)), strict=True)
        outputs = [PerRunConv2d.apply(x_k, w_k, b_k, stride, padding) for x_k, w_k, b_k in slices]
        return torch.stack(outputs), 0


def _forward(conv: nn.Conv2d, x: torch.Tensor) -> torch.Tensor:
    return PerRunConv2d.apply(x, conv.weight, conv.bias, conv.stride, conv.padding)


def use_per_run_convolutions(module: nn.Module) -> nn.Module:
    """Make every ``nn.Conv2d`` of ``module`` a :class:`PerRunConv2d` (same results)."""
    for conv in module.modules():
        if isinstance(conv, nn.Conv2d):
            if conv.groups != 1 or conv.dilation != (1, 1) or conv.padding_mode != "zeros":
                raise ValueError(f"per-run convolutions need groups 1, dilation 1, zero padding: {conv}")
            conv.forward = functools.partial(_forward, conv)
    return module
