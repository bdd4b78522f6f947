"""n-step transitions from batched env steps, with the Pavlovian cue counts alongside.

A window of the last n steps of every env is kept in preallocated tensors; each new step
emits the transition that starts at the window's oldest step, with

* ``reward``: sum_k gamma^k r_(t+k+1) over the steps k < K before the first episode end
  in the window (K <= n), per agent;
* ``next_observation``: the observation after those K steps (the final one if the
  episode ended), and ``bootstrap_discount`` = gamma^K, or 0 if the episode terminated;
* ``step_reward``, ``step_next_vector``, ``step_terminated``: the first step alone (one-step
  data for the transition model);
* ``state``: the env's true state at the first step, when :meth:`NStepWindow.push` is given
  one (for planning with the exact simulator, ``agent.dyna.model = "oracle"``);
* ``cue_counts``: sum_(k<K) gamma_P^k x(o_(t+k+1)) of the cue events of the K arrivals
  after o_t (each observation's cue events are those of arriving in it), so that the
  Pavlovian target is cue_counts . v + pavlovian_discount * V_P(next_observation) for any
  cue values v, as TD's r_P(s') + gamma_P V_P(s') (algorithm_notes section 2): V_P(s) is
  what follows s, not the cue of arriving in s; ``pavlovian_discount`` = gamma_P^K, or 0
  if terminated.

Every step's transition is emitted exactly once, when it becomes the oldest in the window;
episodes never mix, so nothing needs flushing at episode ends.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict

from pavrl.envs.engine import CUE_COLUMNS


def stored_reward(nxt: TensorDict, bonus: torch.Tensor | None = None) -> torch.Tensor:
    """The reward [E, A] of an engine step (its ``"next"`` TensorDict) as the learner stores
    it and its transition model learns to predict it: the instrumental reward, plus the
    exploration ``bonus`` [E, A] where there is one."""
    reward = nxt["reward", "instrumental"]
    return reward if bonus is None else reward + bonus


class NStepWindow:
    """Turns a stream of batched steps into n-step team transitions (TensorDict [E])."""

    def __init__(self, n: int, gamma: float, pavlovian_gamma: float) -> None:
        self.n = n
        self.gamma = gamma
        self.pavlovian_gamma = pavlovian_gamma
        self._window: TensorDict | None = None
        self._count = 0

    def state_dict(self) -> dict:
        return {"count": self._count, "window": None if self._window is None else self._window.to_dict()}

    def load_state_dict(self, state: dict) -> None:
        self._count = int(state["count"])
        window = state["window"]
        if window is None:
            self._window = None
        else:
            self._window = TensorDict(window, batch_size=window["action"].shape[:2])

    def push_outcome(
        self,
        observation: TensorDict,
        action: torch.Tensor,
        nxt: TensorDict,
        state: TensorDict | None = None,
        reward_bonus: torch.Tensor | None = None,
    ) -> TensorDict | None:
        """:meth:`push` of one engine step: ``nxt`` is the step's ``"next"`` TensorDict;
        ``reward_bonus`` [E, A] (an exploration bonus) is added to its instrumental reward."""
        return self.push(
            observation,
            action,
            stored_reward(nxt, reward_bonus),
            nxt["observation"],
            nxt["terminated"],
            nxt["done"],
            state=state,
            executed_move=nxt.get(("info", "executed_move"), None),
        )

    def push(
        self,
        observation: TensorDict,
        action: torch.Tensor,
        reward: torch.Tensor,
        next_observation: TensorDict,
        terminated: torch.Tensor,
        done: torch.Tensor,
        state: TensorDict | None = None,
        executed_move: torch.Tensor | None = None,
    ) -> TensorDict | None:
        """Add one batched step; return the n-step transitions now complete, or None.

        Args:
            observation: acted-on observation, TensorDict [E] (patch, vector with agent dim).
            action: [E, A] actions taken.
            reward: [E, A] instrumental reward of the step.
            next_observation: TensorDict [E], the observation after the step (final if done).
            terminated, done: [E] team flags of the step.
            state: optional TensorDict [E], the envs' true state when ``observation`` was seen.
            executed_move: optional [E, A], the move each agent made (the engine's
                ``info["executed_move"]``: a slip's, not the action's), the transition
                model's label.
        """
        step = TensorDict(
            {
                "observation": observation,
                "action": action,
                "reward": reward,
                "next_observation": next_observation,
                "terminated": terminated,
                "done": done,
            },
            batch_size=[action.shape[0]],
        )
        if state is not None:
            step["state"] = state
        # (A window restored from a checkpoint of before the executed move goes on without it.)
        if executed_move is not None and (self._window is None or "executed_move" in self._window.keys()):
            step["executed_move"] = executed_move
        if self._window is None:
            self._window = step.unsqueeze(0).expand(self.n, *step.batch_size).clone()
        self._window[self._count % self.n] = step
        self._count += 1
        if self._count < self.n:
            return None
        return self._transitions(oldest=self._count % self.n)

    def _transitions(self, oldest: int) -> TensorDict:
        """The transitions that start at ring slot ``oldest``. Only the per-step flags, rewards
        and cue events are put in time order; the observations are read in place, since
        reordering the whole window copied n steps of patches every step."""
        ring = self._window
        n, num_envs = ring.batch_size
        device = ring.device
        order = (torch.arange(n, device=device) + oldest) % n  # time order: oldest first
        done = ring["done"][order]  # [n, E]
        terminated = ring["terminated"][order]
        # alive[k]: no episode end strictly before step k.
        ended_before = torch.cumsum(done.long(), dim=0) - done.long()
        alive = ended_before == 0
        last = torch.where(
            done.any(dim=0), done.long().argmax(dim=0), torch.full_like(done[0], n - 1, dtype=torch.long)
        )
        horizon = last + 1  # K per env
        envs = torch.arange(num_envs, device=device)
        k = torch.arange(n, device=device, dtype=torch.float32)[:, None]
        discounts = (self.gamma**k) * alive  # [n, E]
        reward = (ring["reward"][order] * discounts[..., None]).sum(dim=0)  # [E, A]
        final_terminated = terminated[last, envs]
        steps = horizon.float()
        bootstrap = torch.where(final_terminated, torch.zeros_like(steps), self.gamma**steps)
        # Cue counts of the arrivals o_(t+1) .. o_(t+K).
        cues = ring["next_observation", "vector"][..., CUE_COLUMNS][order]  # [n, E, A, 3]
        p_discounts = (self.pavlovian_gamma**k) * alive
        cue_counts = (cues * p_discounts[..., None, None]).sum(dim=0)
        next_observation = ring["next_observation"][(oldest + last) % n, envs]
        p_tail = self.pavlovian_gamma**steps
        pavlovian_discount = torch.where(final_terminated, torch.zeros_like(steps), p_tail)
        first = ring[oldest]  # views into the ring, copied below: the next push overwrites them
        transitions = TensorDict(
            {
                "observation": first["observation"],
                "action": first["action"],
                # The first step alone, for the transition model.
                "step_reward": first["reward"],
                "step_next_vector": first["next_observation", "vector"],
                "step_terminated": first["terminated"],
            },
            batch_size=[num_envs],
        )
        if "state" in first.keys():
            transitions["state"] = first["state"]
        if "executed_move" in first.keys():
            transitions["step_executed_move"] = first["executed_move"]
        transitions = transitions.clone()
        transitions.update(
            {
                "reward": reward,
                "next_observation": next_observation,
                "bootstrap_discount": bootstrap,
                "cue_counts": cue_counts,
                "pavlovian_discount": pavlovian_discount,
            }
        )
        return transitions
