"""Strict actions: every front end takes integers in 0..NUM_ACTIONS-1 and nothing else.

A float (2.7), a bool (True), a string ("3"), NaN or an out-of-range value is an error that
names the agent and the value, never silently rounded or cast: a policy that emits such a
value has a bug worth seeing.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import torch

from pavrl.envs.geometry import NUM_ACTIONS


def action_index(value: Any, agent: str) -> int:
    """``value`` as an action index: a Python, NumPy or torch integer (a 0-d array or tensor
    too) in 0..NUM_ACTIONS-1; raise ValueError naming ``agent`` and the value otherwise."""
    if isinstance(value, (np.ndarray, torch.Tensor)) and value.ndim == 0:
        dtype = value.dtype
        is_integer = (
            not value.dtype.is_floating_point and not value.dtype.is_complex and dtype != torch.bool
            if isinstance(value, torch.Tensor)
            else np.issubdtype(dtype, np.integer)
        )
        if is_integer:
            value = value.item()
    elif isinstance(value, np.integer):
        value = int(value)
    if not isinstance(value, int) or isinstance(value, bool):
        raise ValueError(
            f"action of {agent} must be an integer in 0..{NUM_ACTIONS - 1}, got {value!r} "
            f"({type(value).__name__})"
        )
    if not 0 <= value < NUM_ACTIONS:
        raise ValueError(f"action of {agent} must lie in 0..{NUM_ACTIONS - 1}, got {value}")
    return value


def team_actions(actions: Mapping[str, Any], agents: Iterable[str]) -> list[int]:
    """The actions of ``agents``, in order, from a {agent: action} mapping that must name each
    of them and no other."""
    agents = list(agents)
    if not isinstance(actions, Mapping):
        raise ValueError(f"actions must be a mapping {{agent: action}}, got {type(actions).__name__}")
    missing = [a for a in agents if a not in actions]
    if missing:
        raise ValueError(f"actions missing for agents {missing}")
    unknown = [a for a in actions if a not in agents]
    if unknown:
        raise ValueError(f"actions for unknown agents {unknown}; the agents are {agents}")
    return [action_index(actions[a], a) for a in agents]


def check_action_tensor(actions: Any, shape: tuple[int, ...], num_actions: int = NUM_ACTIONS) -> torch.Tensor:
    """``actions`` as a tensor of integers of ``shape`` (e.g. [E, A]) in 0..num_actions-1;
    raise ValueError saying what is wrong (a float or bool dtype, a shape, a value out of
    range, with its index)."""
    if not isinstance(actions, torch.Tensor):
        array = np.asarray(actions)
        if array.dtype.kind not in "iu":
            raise ValueError(f"actions must have an integer dtype, got {array.dtype}")
        actions = torch.as_tensor(array)
    if actions.dtype.is_floating_point or actions.dtype.is_complex or actions.dtype == torch.bool:
        raise ValueError(f"actions must have an integer dtype, got {actions.dtype}")
    if tuple(actions.shape) != tuple(shape):
        raise ValueError(f"actions must have shape {tuple(shape)}, got {tuple(actions.shape)}")
    if actions.numel():
        lowest, highest = torch.aminmax(actions)
        if int(lowest) < 0 or int(highest) >= num_actions:
            bad = ((actions < 0) | (actions >= num_actions)).nonzero()[0].tolist()
            raise ValueError(
                f"actions must lie in 0..{num_actions - 1}, got {int(actions[tuple(bad)])} "
                f"at {'[env, agent]' if len(shape) == 2 else 'index'} {bad}"
            )
    return actions
