"""Submodules evaluated one run at a time under ``vmap`` over stacked per-run parameters.

Lockstep training (:mod:`pavrl.agents.stacked`) vmaps K runs' networks over a leading
run dim. For the observation encoder that is slow on CPU: torch.vmap turns a convolution
whose weights carry the run dim into one grouped convolution (several times slower than
the same work as ordinary convolutions, and worse with more groups: 7 ms per call at 16
runs, 101 ms at 64, BENCHMARKS.md), and every layer's batched activations, tens of
megabytes at K = 64, make a round trip through memory between the layers.

:class:`PerRunForward` gives a module's forward its own vmap rule: the K runs' forwards
one after the other, each on its own weights and inputs (so its activations stay in
cache), stacked at the end. The rule runs ordinary differentiable ops, so autograd
records each run's graph and the backward is the module's own. Outside vmap it is the
module's forward (its backward by recomputation, for completeness).
"""

from __future__ import annotations

import torch
from tensordict import TensorDict
from torch import nn


class PerRunForward(torch.autograd.Function):
    """``forward(*inputs)`` of ``module`` (a :class:`_ClassForward`) with parameters ``params``
    (its leaves, in order, named ``names``)."""

    @staticmethod
    def forward(module, names, num_inputs, *tensors):
        inputs, params = tensors[:num_inputs], tensors[num_inputs:]
        return _call(module, names, params, inputs)

    @staticmethod
    def setup_context(ctx, inputs, output):
        module, names, num_inputs, *tensors = inputs
        ctx.module, ctx.names, ctx.num_inputs = module, names, num_inputs
        ctx.save_for_backward(*tensors)

    @staticmethod
    def backward(ctx, grad):
        tensors = ctx.saved_tensors
        wanted = [i for i, t in enumerate(tensors) if ctx.needs_input_grad[3 + i]]
        with torch.enable_grad():
            leaves = [t.detach().requires_grad_(i in wanted) for i, t in enumerate(tensors)]
            out = _call(ctx.module, ctx.names, leaves[ctx.num_inputs :], leaves[: ctx.num_inputs])
            grads = torch.autograd.grad(out, [leaves[i] for i in wanted], grad, allow_unused=True)
        result = [None] * len(tensors)
        for i, g in zip(wanted, grads, strict=True):
            result[i] = g
        return None, None, None, *result

    @staticmethod
    def vmap(info, in_dims, module, names, num_inputs, *tensors):
        def runs(tensor, dim):
            # unbind, not select: its backward stacks the K gradients once, where K selects
            # would each write a full-size zero gradient (O(K^2) memory traffic).
            if dim is None:
                return [tensor] * info.batch_size
            return tensor.unbind(dim)

        per_run = list(zip(*(runs(t, d) for t, d in zip(tensors, in_dims[3:], strict=True)), strict=True))
        outputs = [_call(module, names, run[num_inputs:], run[:num_inputs]) for run in per_run]
        return torch.stack(outputs), 0


class _ClassForward(nn.Module):
    """``module``'s class forward, not the per-run one installed on the instance."""

    def __init__(self, module: nn.Module) -> None:
        super().__init__()
        self.module = module

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        return type(self.module).forward(self.module, *inputs)


def _call(wrapped: _ClassForward, names: tuple[str, ...], params, inputs) -> torch.Tensor:
    # torch.func.functional_call, not tensordict's to_module: about 0.6 ms per call
    # cheaper here, and it is called K times per encoder evaluation.
    return torch.func.functional_call(wrapped, dict(zip(names, params, strict=True)), tuple(inputs))


def _per_run_forward(module: nn.Module, *inputs: torch.Tensor) -> torch.Tensor:
    params = TensorDict.from_module(module)
    names = tuple(".".join(("module", *key)) for key in params.keys(True, True))
    wrapped = _ClassForward(module)
    return PerRunForward.apply(wrapped, names, len(inputs), *inputs, *params.values(True, True))


def use_per_run_forward(module: nn.Module, kind: type[nn.Module]) -> nn.Module:
    """Evaluate every ``kind`` submodule of ``module`` one run at a time under vmap (same
    results). ``kind``'s forward must take tensors only and return one tensor."""
    for sub in module.modules():
        if isinstance(sub, kind):
            sub.forward = _per_run_forward.__get__(sub)
    return module
