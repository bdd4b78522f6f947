"""The paper's own agent, tabular (``agent.kind: tabular``): the baseline the deep agent must match.

Per agent, tables over its own true cell (the paper's state; independent learners):

* Q-learning: Q[k, s, a] += alpha (r + gamma (1 - terminal) max_a' Q[k, s', a'] - Q[k, s, a]);
* a Pavlovian critic: V[k, s] += alpha (x(s') . v + gamma_P (1 - terminal) V[k, s'] - V[k, s]),
  x the cue events on arrival (gate entered, GPS-denied entered, NLOS) and v the cue values
  (learned or innate, as in the deep agent);
* Dyna-Q: a deterministic model of the last observed outcome of each (k, s, a), and
  ``planning_steps`` Q-updates per real step and env on (s, a) pairs drawn uniformly from
  those visited;
* a softmax over (Q + w_P B_P) / tau, B_P(s, a) = V(s'_a) - V(s'_hover) with s'_a the
  successor under the known kinematics, tau on the deep agent's schedule;
* alpha = max(floor, start * decay^episode), the paper's 0.55 -> 0.08 with decay 0.999.

Every update is batched over envs and agents. Updates of one table entry from several envs
in the same step are averaged (applying each with alpha would overshoot by the count).
The agent acts on the true cells, which :meth:`successors` reads from the engine, so the
greedy evaluation drives it like the deep agent.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict
from torch import nn

from pavrl.agents.model_free import select_actions
from pavrl.agents.pavlovian import bias_term
from pavrl.config.agent import AgentConfig
from pavrl.envs.geometry import HOVER, NUM_ACTIONS


def learning_rate(episode: int, start: float, decay: float, floor: float) -> float:
    """alpha after ``episode`` finished episodes: max(floor, start * decay**episode)."""
    return max(floor, start * decay**episode)


def table_bytes(num_agents: int, num_cells: int) -> int:
    """Memory of the tables: Q, the model (next cell, reward, terminal, visited) and V."""
    entries = num_agents * num_cells * NUM_ACTIONS
    return entries * (4 + 8 + 4 + 1 + 1) + num_agents * num_cells * 4


class TabularAgent(nn.Module):
    """Tables of every agent (buffers, so they checkpoint with ``state_dict``)."""

    #: The greedy evaluation must hand this agent the engine's true state (see module doc).
    needs_state = True
    model = None
    arbitrator = None

    def __init__(self, num_agents: int, num_cells: int, successor: torch.Tensor, config: AgentConfig) -> None:
        super().__init__()
        self.config = config
        #: w_P now (the training loop fades it; see PavlovianAgent.pavlovian_weight).
        self.pavlovian_weight = config.pavlovian.weight
        self.num_agents, self.num_cells = num_agents, num_cells
        shape = (num_agents, num_cells, NUM_ACTIONS)
        self.register_buffer("successor", successor.reshape(num_cells, NUM_ACTIONS).clone())
        self.register_buffer("q", torch.zeros(shape))
        self.register_buffer("v", torch.zeros(num_agents, num_cells))
        self.register_buffer("model_next", torch.zeros(shape, dtype=torch.long))
        self.register_buffer("model_reward", torch.zeros(shape))
        self.register_buffer("model_terminal", torch.zeros(shape, dtype=torch.bool))
        self.register_buffer("visited", torch.zeros(shape, dtype=torch.bool))

    # ------------------------------------------------------------------ acting
    def successors(self, observation: TensorDict, engine) -> TensorDict:
        """The engine's true state: this agent acts on cells, not observations."""
        return engine.state()

    @torch.no_grad()
    def act(
        self,
        observation: TensorDict | None,
        successors: TensorDict,
        tau: float | None,
        generator: torch.Generator | None = None,
        pavlovian_weight: float | None = None,
        model_free: bool = False,
    ) -> torch.Tensor:
        """Actions [E, A] at the cells ``successors["cell"]`` [E, A]: softmax of
        (Q + w_P B_P) / tau, or its argmax when ``tau`` is None."""
        preference = self.policy_preferences(observation, successors, pavlovian_weight, model_free)
        return select_actions(preference, tau, generator)

    @torch.no_grad()
    def policy_preferences(
        self,
        observation: TensorDict | None,
        successors: TensorDict,
        pavlovian_weight: float | None = None,
        model_free: bool = False,
    ) -> torch.Tensor:
        """Q + w_P B_P [E, A, 5] at the cells ``successors["cell"]`` [E, A] (the tables are
        model-free; ``model_free`` is accepted for the deep agent's signature)."""
        cell = successors["cell"]
        weight = self.pavlovian_weight if pavlovian_weight is None else pavlovian_weight
        agents = torch.arange(self.num_agents, device=cell.device)
        preference = self.q[agents, cell]  # [E, A, 5]
        if weight:
            after = self.v[agents[:, None], self.successor[cell]]  # V at each action's successor
            bias = after - after[..., HOVER : HOVER + 1]
            preference = preference + bias_term(bias, preference, weight, self.config.pavlovian.bias_limit)
        return preference

    # ------------------------------------------------------------------ learning
    def _averaged_update(
        self, table: torch.Tensor, index: torch.Tensor, delta: torch.Tensor, lr: float
    ) -> None:
        """table.view(-1)[index] += lr * (mean of the deltas sent to each entry)."""
        flat = table.view(-1)
        total = torch.zeros_like(flat).index_add_(0, index, delta)
        count = torch.zeros_like(flat).index_add_(0, index, torch.ones_like(delta))
        hit = count > 0
        flat[hit] += lr * total[hit] / count[hit]

    def _q_update(
        self,
        cell: torch.Tensor,
        action: torch.Tensor,
        reward: torch.Tensor,
        nxt: torch.Tensor,
        terminal: torch.Tensor,
        lr: float,
    ) -> None:
        """Q-learning on agent transitions: every argument [N, A] (``terminal`` bool)."""
        agents = torch.arange(self.num_agents, device=cell.device).expand_as(cell)
        bootstrap = self.q[agents, nxt].amax(dim=-1) * (~terminal)
        delta = reward + self.config.dqn.gamma * bootstrap - self.q[agents, cell, action]
        index = (agents * self.num_cells + cell) * NUM_ACTIONS + action
        self._averaged_update(self.q, index.reshape(-1), delta.reshape(-1), lr)

    @torch.no_grad()
    def learn(
        self,
        cell: torch.Tensor,
        action: torch.Tensor,
        reward: torch.Tensor,
        next_cell: torch.Tensor,
        terminated: torch.Tensor,
        cue_reward: torch.Tensor,
        lr: float,
        generator: torch.Generator,
    ) -> None:
        """One real step of every env [E, A] (``terminated`` [E]; ``cue_reward`` [E, A] =
        x(s') . v): Q-learning, the Pavlovian critic, the model, then Dyna-Q planning."""
        terminal = terminated[:, None].expand_as(cell)
        self._q_update(cell, action, reward, next_cell, terminal, lr)
        agents = torch.arange(self.num_agents, device=cell.device).expand_as(cell)
        pavlovian = cue_reward + self.config.pavlovian.gamma * self.v[agents, next_cell] * (~terminal)
        index = agents * self.num_cells + cell
        self._averaged_update(self.v, index.reshape(-1), (pavlovian - self.v[agents, cell]).reshape(-1), lr)
        self.model_next[agents, cell, action] = next_cell
        self.model_reward[agents, cell, action] = reward
        self.model_terminal[agents, cell, action] = terminal
        self.visited[agents, cell, action] = True
        draws = self.config.tabular.planning_steps * cell.shape[0]
        if draws:
            # Uniform over each agent's visited (s, a); [A, draws] flat indices.
            seen = self.visited.view(self.num_agents, -1).float()
            picked = torch.multinomial(seen, draws, replacement=True, generator=generator)
            s, a = picked // NUM_ACTIONS, picked % NUM_ACTIONS
            agents = torch.arange(self.num_agents, device=cell.device)[:, None].expand_as(s)
            self._q_update(
                s.T,
                a.T,
                self.model_reward[agents, s, a].T,
                self.model_next[agents, s, a].T,
                self.model_terminal[agents, s, a].T,
                lr,
            )

    # ------------------------------------------------------------------ state
    def training_state(self) -> dict:
        return {"tables": self.state_dict()}

    def load_training_state(self, state: dict) -> None:
        self.load_state_dict(state["tables"])


def check_table_size(num_agents: int, num_cells: int, limit: int, where: str) -> None:
    """Raise ValueError when the tables would not fit in ``limit`` bytes."""
    size = table_bytes(num_agents, num_cells)
    if size > limit:
        raise ValueError(
            f"{where}: the tabular agent's tables for {num_agents} agents x {num_cells} cells need "
            f"{size / 2**20:,.1f} MiB, over agent.tabular.max_table_bytes = {limit / 2**20:,.1f} MiB"
        )
