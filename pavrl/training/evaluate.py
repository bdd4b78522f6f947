"""Inference without training machinery, and evaluation.

``load_agent(path)`` rebuilds the networks of a checkpoint (no optimizer, no buffers, no
cue learner), acting with its online or its target network; ``evaluate_greedy`` runs
episodes of the argmax policy (or of the softmax at a temperature), all envs in one
batched engine, and reports success rate, steps to mission, final PEB, collisions and
steps in GPS-denied areas.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict

from pavrl.agents.agent import PavlovianAgent
from pavrl.agents.pavlovian import checkpoint_cue_values, faded_weight, gated_weight, successor_values
from pavrl.agents.stacked import StackedAgents, default_per_run_encoder
from pavrl.agents.tabular import TabularAgent
from pavrl.envs.config import LocalizationConfig
from pavrl.envs.engine import CUE_COLUMNS, LOS_COLUMN, BatchedLocalization
from pavrl.envs.maps import GridMap
from pavrl.envs.torchrl_env import GROUP
from pavrl.files import atomic_write_text
from pavrl.streams import EVALUATION_ACTIONS, EVALUATION_NOISE, CounterStreams, sample_categorical, stream_key
from pavrl.training.checkpoint import CheckpointError, load_checkpoint
from pavrl.training.config import Config, ConfigError, stored_config

#: The networks a deep agent's policy can act with, and their checkpoint entries.
POLICY_NETWORKS = {"online": "network", "target": "target_network"}


def policy_name(network: str, temperature: float) -> str:
    """How reports name an evaluation policy: "online network, argmax" (temperature 0) or,
    e.g., "target network, softmax at 0.01"; ``network`` "better" (``train.eval_network``):
    "better of online and target network, argmax"."""
    acting = "better of online and target network" if network == "better" else f"{network} network"
    return f"{acting}, " + (f"softmax at {temperature:g}" if temperature else "argmax")


def policy_of(agent: PavlovianAgent, network: str) -> PavlovianAgent:
    """``agent`` itself for ``network`` "online"; for "target", a copy of it whose acting
    network holds its target network's weights (for evaluating that policy)."""
    if network == "online":
        return agent
    if network != "target":
        raise ValueError(f"network must be one of {tuple(POLICY_NETWORKS)}, got {network!r}")
    policy = copy.deepcopy(agent)
    policy.network.load_state_dict(agent.target_network.state_dict())
    return policy


#: Where torchrl's front end keeps the team's observation and action (TorchRLLocalization).
TORCHRL_OBSERVATION = (GROUP, "observation")
TORCHRL_ACTION = (GROUP, "action")


def team_observation(observation: Any) -> tuple[TensorDict, list[str] | None]:
    """A team's observation as the engine's TensorDict [E] (``patch`` [E, A, C, P, P],
    ``vector`` [E, A, F]), and the PettingZoo agent names when it came as their dict.

    Accepts what every front end hands out: the engine's observation (or a step's output,
    which holds one under ``"observation"``), a torchrl TensorDict with
    ``("uav", "observation")``, a PettingZoo dict ``{"uav_k": {"patch", "vector"}}`` of NumPy
    arrays, or a mapping of ``patch`` / ``vector`` arrays with the env and agent axes.
    """
    if isinstance(observation, TensorDict):
        if TORCHRL_OBSERVATION in observation.keys(True):
            observation = observation[TORCHRL_OBSERVATION]
        elif "observation" in observation.keys():
            observation = observation["observation"]
        return _check_team_axes(observation), None
    if (
        isinstance(observation, dict)
        and observation
        and all(isinstance(v, dict) for v in observation.values())
    ):
        names = [f"uav_{k}" for k in range(len(observation))]
        if sorted(observation) != sorted(names):
            raise ValueError(f"a PettingZoo observation names agents {names}, got {sorted(observation)}")
        stacked = {
            key: torch.as_tensor(np.stack([np.asarray(observation[name][key]) for name in names]))[None]
            for key in ("patch", "vector")
        }
        return TensorDict(stacked, [1]), names
    if isinstance(observation, dict) and {"patch", "vector"} <= set(observation):
        parts = {key: torch.as_tensor(np.asarray(observation[key])) for key in ("patch", "vector")}
        _check_team_axes(parts)
        return TensorDict(parts, [parts["vector"].shape[0]]), None
    raise ValueError(
        "observation must be the engine's or torchrl's TensorDict, a PettingZoo dict {agent: observation} "
        f"or a mapping of 'patch' and 'vector' arrays, got {type(observation).__name__}"
    )


def _check_team_axes(observation: Any) -> Any:
    """``observation`` itself when its patch and vector have the env and agent axes."""
    patch, vector = observation.get("patch", None), observation.get("vector", None)
    if patch is None or vector is None:
        raise ValueError(f"observation must hold 'patch' and 'vector', got {sorted(observation.keys())}")
    if patch.ndim != 5 or vector.ndim != 3:
        raise ValueError(
            "a team's observation has the env and agent axes: patch [E, A, C, P, P] and vector [E, A, F], "
            f"got patch {list(patch.shape)} and vector {list(vector.shape)} (a single agent's view, e.g. "
            "Gymnasium's, is not enough for the team's policy)"
        )
    return observation


class InferenceAgent:
    """A trained team's greedy policy: argmax over Q (or Q_hyb) + w_P * B_P, Q from the
    network :func:`load_agent` put in ``agent.network`` (the online or the target one).

    Wraps the networks of a checkpoint (and its transition model and arbitrator, which the
    model-based values need), without optimizer, replay or cue learner.
    """

    def __init__(
        self,
        agent: PavlovianAgent,
        config: Config | None = None,
        observation_shapes: dict | None = None,
        network_name: str = "online",
    ) -> None:
        self.agent = agent.eval()
        #: Whose weights act: "online" or "target" (see :func:`load_agent`).
        self.network_name = network_name
        self.network = getattr(agent, "network", None)  # the tabular agent has tables instead
        self.config = config
        self.observation_shapes = observation_shapes
        self.pavlovian_weight = agent.pavlovian_weight
        self._policy: StackedPolicy | None = None  # the deep agent's, made on the first act

    @torch.no_grad()
    def act(
        self,
        observation: Any,
        successors: TensorDict | None = None,
        pavlovian_weight: float | None = None,
        env: Any = None,
    ) -> Any:
        """Greedy team actions for ``observation`` in any front end's format (see
        :func:`team_observation`): LongTensor [E, A], or ``{"uav_k": int}`` for a PettingZoo dict.

        The Pavlovian bias (w_P != 0) and the tabular agent need each agent's successor
        observations [E, 5, A]: give ``successors`` (``engine.successor_observations()``), or
        ``env``, the env (engine, PettingZoo, Gymnasium vector or torchrl front end) the
        observation came from, and they are computed from its state. Without either such a
        policy is a ValueError, never a silently different one; ``pavlovian_weight=0`` acts
        on the instrumental values alone.
        """
        team, names = team_observation(observation)
        weight = self.pavlovian_weight if pavlovian_weight is None else pavlovian_weight

        if isinstance(self.agent, PavlovianAgent):  # the deep agent's one acting path, one run
            if self._policy is None:
                self._policy = StackedPolicy([self.agent])

            def engine_successors() -> TensorDict:  # (only where the bias is on)
                if successors is not None:
                    return successors
                return _engine_of(env, "the Pavlovian bias").successor_observations()

            actions = self._policy.preferences(team, [weight], engine_successors).argmax(dim=-1)
        else:  # the tables act on the true cells
            if successors is None:
                successors = self.agent.successors(team, _engine_of(env, "a tabular agent"))
            actions = self.agent.act(team, successors, None, pavlovian_weight=pavlovian_weight)
        if names is not None:
            return {name: int(actions[0, k]) for k, name in enumerate(names)}
        return actions

    def needs_successors(self, pavlovian_weight: float | None = None) -> bool:
        """Whether acting needs successor observations: the bias at ``pavlovian_weight`` (None:
        the agent's w_P) is on, or the agent is tabular (it acts on the true cells)."""
        weight = self.pavlovian_weight if pavlovian_weight is None else pavlovian_weight
        return bool(weight) or getattr(self.agent, "needs_state", False)

    @property
    def uses_successors(self) -> bool:
        return self.needs_successors()

    def policy_module(self, env: Any = None) -> Any:
        """The greedy policy as a ``tensordict.nn.TensorDictModule`` for torchrl rollouts:
        reads ``("uav", "observation", "patch" | "vector")``, writes ``("uav", "action")``
        (int64 [E, A]). ``env`` (the TorchRLLocalization it acts in) supplies the successor
        observations when the policy needs them, as in :meth:`act`."""
        from tensordict.nn import TensorDictModule

        return TensorDictModule(
            _TeamPolicy(self, env),
            in_keys=[(*TORCHRL_OBSERVATION, "patch"), (*TORCHRL_OBSERVATION, "vector")],
            out_keys=[TORCHRL_ACTION],
        )


class _TeamPolicy(torch.nn.Module):
    """:meth:`InferenceAgent.act` as a module of (patch, vector) tensors."""

    def __init__(self, agent: InferenceAgent, env: Any) -> None:
        super().__init__()
        self.agent, self.env = agent, env

    def forward(self, patch: torch.Tensor, vector: torch.Tensor) -> torch.Tensor:
        observation = TensorDict({"patch": patch, "vector": vector}, list(patch.shape[:1]))
        return self.agent.act(observation, env=self.env)


def _engine_of(env: Any, needs: str) -> BatchedLocalization:
    """The batched engine behind ``env`` (itself, or a front end's ``engine``)."""
    engine = (
        env
        if isinstance(env, BatchedLocalization)
        else getattr(getattr(env, "unwrapped", env), "engine", None)
    )
    if engine is None:
        raise ValueError(
            f"{needs} needs each agent's successor observations: pass successors= or env= (the env the "
            "observation came from), or pavlovian_weight=0 for the instrumental values alone"
        )
    return engine


def load_agent(
    path: str | Path, device: str | torch.device = "cpu", network: str | None = None
) -> InferenceAgent:
    """The policy of a checkpoint file (or of a run folder's last checkpoint).

    ``network``: whose weights act, "online" or "target" (the deep agent's Polyak-averaged
    target network); default: the one the checkpoint serves, its run's
    ``train.eval_network`` (for "better", the one its evaluation chose).
    """
    state = load_checkpoint(path, map_location=device)
    try:
        config = stored_config(state["config"], f"{state['path']} (stored config)")
    except ConfigError as error:
        raise CheckpointError(f"{state['path']}: its stored config does not load: {error}") from None
    if network is None:
        network = state.get("served_network", config.train.eval_network)
        if network not in POLICY_NETWORKS:
            raise CheckpointError(
                f"{state['path']}: train.eval_network = {network!r} but the checkpoint records "
                "no evaluated network; pass network='online' or 'target'"
            )
    if network not in POLICY_NETWORKS:
        raise ValueError(f"network must be one of {tuple(POLICY_NETWORKS)}, got {network!r}")
    if network != "online" and config.agent.kind == "tabular":
        raise CheckpointError(f"{state['path']}: a tabular agent has no {network} network")
    shapes = {k: [int(v) for v in value] for k, value in state["observation_shapes"].items()}
    num_agents, channels, patch_size, _ = shapes["patch"]
    if config.agent.kind == "tabular":
        tables = state["agent"]["tables"]
        agent = TabularAgent(num_agents, tables["successor"].shape[0], tables["successor"], config.agent)
        agent.load_training_state(state["agent"])
        agent.pavlovian_weight = _checkpoint_pavlovian_weight(config, state)
        return InferenceAgent(agent.to(device), config, shapes, network)
    agent = PavlovianAgent(
        num_agents,
        patch_size,
        shapes["vector"][-1],
        config.agent,
        patch_channels=channels,
    )
    try:
        agent.network.load_state_dict(state["agent"][POLICY_NETWORKS[network]])
        agent.target_network.load_state_dict(state["agent"]["target_network"])
        if agent.model is not None:
            agent.model.load_state_dict(state["agent"]["model"])
        if agent.arbitrator is not None:
            agent.arbitrator.load_state_dict(state["agent"]["arbitrator"])
    except (RuntimeError, KeyError) as error:
        raise CheckpointError(f"{state['path']}: network weights do not fit: {error}") from None
    agent.pavlovian_weight = _checkpoint_pavlovian_weight(config, state)
    if "pavlovian_reliability" in state["agent"]:  # what gated w_P (agent.pavlovian.gate)
        agent.pavlovian_reliability = torch.as_tensor(state["agent"]["pavlovian_reliability"]).float()
    agent = agent.to(device)
    if "cues" in state:  # the bias's cue rewards (agent.pavlovian.successor_value)
        agent.cue_values = checkpoint_cue_values(config.agent.pavlovian.cues, state["cues"]).to(device)
    return InferenceAgent(agent, config, shapes, network)


def _checkpoint_pavlovian_weight(config: Config, state: dict) -> float:
    """The w_P a checkpoint's policy acted with when it was saved (agent.pavlovian.fade_fraction)."""
    episodes = int(state["counters"]["episodes"])
    return faded_weight(config.agent.pavlovian, episodes, config.train.schedule_episodes)


def check_tables_fit(successor: torch.Tensor | None, engine: BatchedLocalization, source: str) -> None:
    """Raise CheckpointError when a tabular agent's successor table (None: not tabular) is not
    ``engine``'s map's: its tables are over another map's cells."""
    if successor is not None and not torch.equal(successor.cpu(), engine.successor_table.cpu()):
        raise CheckpointError(
            f"{source}: the tabular agent's tables are for another map ({successor.shape[0]} cells); "
            f"map '{engine.map.name}' has {engine.map.height * engine.map.width} cells and its own layout"
        )


def check_fits(agent: InferenceAgent, engine: BatchedLocalization, source: str) -> None:
    """Raise CheckpointError when the agent's observation shapes do not fit ``engine``'s."""
    want = engine.observation_shapes
    check_tables_fit(getattr(agent.agent, "successor", None), engine, source)
    if agent.observation_shapes != want:
        raise CheckpointError(
            f"{source}: the checkpoint's observations {agent.observation_shapes} do not fit map "
            f"'{engine.map.name}' with this task's options {want}"
        )


#: Steps at the end of an episode over which :func:`evaluate_greedy` counts each agent's
#: distinct cells (a policy that hovers or steps back and forth occupies 1 or 2).
LOOP_WINDOW = 64


def distinct_per_column(values: torch.Tensor) -> torch.Tensor:
    """Distinct entries along dim 0 of ``values`` [L, ...], for every other index: [...]."""
    ordered = values.sort(dim=0).values
    return (ordered[1:] != ordered[:-1]).sum(dim=0) + 1


@dataclasses.dataclass
class EvaluationPolicy:
    """One policy to evaluate, and how (see :func:`evaluate_greedy`): ``agent`` (a
    PavlovianAgent, InferenceAgent or TabularAgent) over ``episodes`` episodes, its noise and
    softmax draws keyed by ``seed``, at ``pavlovian_weight`` (None: the agent's w_P) and
    ``temperature`` (None: argmax), on target site ``site``, moves slipping per ``slipping``
    (None: where ``slip_probability`` > 0)."""

    agent: Any
    episodes: int
    seed: int = 0
    pavlovian_weight: float | None = None
    temperature: float | None = None
    site: int = 0
    slipping: bool | None = None


@torch.no_grad()
def evaluate_greedy(
    agent: Any,
    grid_map: GridMap,
    task: LocalizationConfig,
    episodes: int,
    seed: int = 0,
    device: str | torch.device = "cpu",
    pavlovian_weight: float | None = None,
    record: bool = False,
    temperature: float | None = None,
    site: int = 0,
    slipping: bool | None = None,
) -> dict[str, Any]:
    """Run ``episodes`` greedy episodes at once; return the summary (and trajectories if ``record``).

    ``agent`` is a PavlovianAgent, an InferenceAgent or a TabularAgent; ``pavlovian_weight``
    overrides its w_P (0: the instrumental values alone); ``temperature`` samples the
    softmax policy at that temperature instead of taking the argmax (e.g. the training
    floor: an argmax policy can loop where its softmax does not). The position noise and
    the softmax's draws come from counter-based streams keyed by ``seed`` (the same
    episodes alone and in a batch of policies, :func:`evaluate_policies`). ``site`` and
    ``slipping``: the target site played and whether moves slip (``task.target_sites`` and
    ``task.slip_probability``; None: the engine's default). The report's
    ``failed_cells_last_steps`` is the mean number of distinct cells each agent occupied in
    the last :data:`LOOP_WINDOW` steps of the episodes that failed (None if none did): near
    1-2 the policy ended hovering or stepping back and forth; larger, it was still moving.
    ``median_action_gap`` is the median, over every step each agent acted, of the gap
    between its best and second-best action's preference (Q + w_P B_P, return units), and
    ``failed_action_gap_last_steps`` the same over the failed episodes' last
    :data:`LOOP_WINDOW` steps: gaps small against the network's error leave an argmax at
    its mercy. ``failed_agents_in_los`` is the mean number of agents in line of sight of
    the target at the end of the failed episodes: the default 1 m PEB threshold needs
    several agents' LOS ranges.
    """
    policy = EvaluationPolicy(agent, episodes, seed, pavlovian_weight, temperature, site, slipping)
    return evaluate_policies([policy], grid_map, task, device, record)[0]


def evaluation_noise_keys(seed: int, episodes: int) -> torch.Tensor:
    """The position-noise stream keys [episodes] of an evaluation keyed by ``seed``."""
    return torch.tensor([stream_key(seed, EVALUATION_NOISE, env) for env in range(episodes)])


def gated_weights(learners: list[PavlovianAgent], weights: list[float], device) -> torch.Tensor:
    """Each agent's w_P [L, A] of each learner's w_P ``weights[l]``, gated by its model-free
    reliability where its config says so (:func:`~pavrl.agents.pavlovian.gated_weight`)."""
    return torch.stack(
        [
            gated_weight(a.config.pavlovian, w, a.pavlovian_reliability.to(device))
            for a, w in zip(learners, weights, strict=True)
        ]
    )


class StackedPolicy:
    """Deep agents' policies (one run each), acting at once through the deep agent's one
    acting path, :meth:`~pavrl.agents.stacked.StackedAgents.policy_preferences` over a run
    axis (one agent: its own tensors, unvmapped)."""

    def __init__(self, learners: list[PavlovianAgent]) -> None:
        template = learners[0]
        if len(learners) > 1:  # a template of its own: the stack patches its encoder
            template = copy.deepcopy(template)
        device = next(template.network.parameters()).device
        per_run = default_per_run_encoder(template.config.network.encoder, device)
        self.stacked = StackedAgents(template, learners, per_run_encoder=per_run, trainable=False)
        self.live = torch.ones(len(learners), dtype=torch.bool, device=device)
        self.cue_values = torch.stack([a.cue_values.to(device) for a in learners])
        self.learners = learners
        self.device = device

    def gated_weights(self, weights: list[float]) -> torch.Tensor:
        """Each run's agents' w_P [K, A] of runs' w_P ``weights`` (:func:`gated_weights`)."""
        return gated_weights(self.learners, weights, self.device)

    @torch.no_grad()
    def preferences(self, observation: TensorDict, weights, successors) -> torch.Tensor:
        """Q (Q_hyb) + w_P B_P [K x N, A, 5] of observations [K x N] (run-major): run k's at
        w_P ``weights[k]`` (a list of numbers, each gated by its agent's model-free
        reliability where its config says so), or at the w_P [K, N, A] of every env and
        agent (already gated: :meth:`gated_weights`); ``successors``: a function returning
        the engine's successor observations [K x N, 5, A] (called only where a run is
        biased)."""
        k = self.live.numel()
        weight = weights if isinstance(weights, torch.Tensor) else self.gated_weights(weights)
        patch, vector = observation["patch"], observation["vector"]  # (a front end may batch agents)
        by_run = TensorDict(
            {
                "patch": patch.reshape(k, -1, *patch.shape[1:]),
                "vector": vector.reshape(k, -1, *vector.shape[1:]),
            },
            batch_size=[k, vector.shape[0] // k],
        )
        preference, _, _ = self.stacked.policy_preferences(
            by_run, self.live, weight, self.cue_values, successors
        )
        return preference.reshape(-1, *preference.shape[2:])


#: The fewest distinct networks whose evaluations share one stacked rollout: below it each
#: network's plays one of its own, faster than vmap over so few (measured on the paper
#: task's condition (iv): 2 networks 0.88x, 4 1.10x, 8 2.14x the rollouts one at a time).
MIN_STACKED_NETWORKS = 4


@torch.no_grad()
def evaluate_policies(
    policies: list[EvaluationPolicy],
    grid_map: GridMap,
    task: LocalizationConfig,
    device: str | torch.device = "cpu",
    record: bool = False,
) -> list[dict[str, Any]]:
    """Evaluate ``policies`` in one batched rollout (every policy's episodes are envs of one
    engine, the deep policies' networks one stack); return each policy's report, as
    :func:`evaluate_greedy` gives it. Deep policies batch when they play the same number of
    episodes (a network with fewer policies than another plays copies of its first in the
    spare envs); a tabular one is evaluated alone.
    Policies of one network (e.g. with and without the bias) share its slot of the stack;
    fewer than :data:`MIN_STACKED_NETWORKS` networks play one rollout each. A policy's
    episodes are what it plays alone, up to the rounding of the stacked networks'
    arithmetic."""
    if not policies:
        return []
    learners = [p.agent.agent if isinstance(p.agent, InferenceAgent) else p.agent for p in policies]
    deep = all(isinstance(a, PavlovianAgent) for a in learners)
    sizes = [p.episodes for p in policies]
    networks = list({id(a): a for a in learners}.values())  # each network once, in order
    slot = [next(k for k, n in enumerate(networks) if n is a) for a in learners]
    shares = [slot.count(k) for k in range(len(networks))]
    if len(policies) > 1 and (not deep or len(set(sizes)) > 1):
        raise ValueError(
            "policies evaluated at once must all be deep and play the same number of episodes, "
            f"got {[type(a).__name__ for a in learners]} with {sizes} episodes"
        )
    temperatures = [p.temperature for p in policies]
    if len({t is None for t in temperatures}) > 1:
        raise ValueError(
            f"policies evaluated at once are all argmax or all softmax, got temperatures {temperatures}"
        )
    for t in temperatures:
        if t is not None and not t > 0:
            raise ValueError(f"the evaluation temperature must be > 0, got {t}")
    if len(set(shares)) > 1:  # every network as many policies (copies of its first), reports dropped
        padding = [
            policies[slot.index(k)] for k, share in enumerate(shares) for _ in range(max(shares) - share)
        ]
        return evaluate_policies([*policies, *padding], grid_map, task, device, record)[: len(policies)]
    order = sorted(range(len(policies)), key=slot.__getitem__)  # network-major, stable
    groups = None
    if 1 < len(networks) < MIN_STACKED_NETWORKS:  # each network's policies apart
        groups = [[i for i in order if slot[i] == k] for k in range(len(networks))]
    elif order != list(range(len(policies))):  # each network's envs contiguous
        groups = [order]
    if groups is not None:
        reports: list[dict[str, Any]] = [{}] * len(policies)
        for group in groups:
            played = evaluate_policies([policies[i] for i in group], grid_map, task, device, record)
            for i, report in zip(group, played, strict=True):
                reports[i] = report
        return reports
    weights = [
        a.pavlovian_weight if p.pavlovian_weight is None else p.pavlovian_weight
        for p, a in zip(policies, learners, strict=True)
    ]
    modes = [a.training for a in learners]
    for a in learners:
        a.eval()
    n = sum(sizes)
    noise = CounterStreams(
        torch.cat([evaluation_noise_keys(p.seed, p.episodes) for p in policies]).to(device)
    )
    engine = BatchedLocalization(
        grid_map, num_envs=n, device=device, config=task, auto_reset=False, noise_streams=noise
    )
    slips = task.slip_probability > 0
    owner = torch.repeat_interleave(torch.arange(len(policies)), torch.tensor(sizes)).to(device)
    sites = torch.tensor([p.site for p in policies], device=device)[owner]
    slipping = torch.tensor(
        [slips if p.slipping is None else bool(p.slipping) for p in policies], device=device
    )
    if any(p.site or p.slipping is not None for p in policies):
        engine.set_site(sites, slipping[owner])
    if deep:
        policy = StackedPolicy(networks)
        gated = gated_weights(learners, weights, device)  # each policy's [P, A], each env's [K, N, A]
        env_weights = gated[owner].reshape(len(networks), -1, gated.shape[-1])

        def preferences(observation: TensorDict) -> torch.Tensor:
            return policy.preferences(observation, env_weights, engine.successor_observations)

    else:  # one policy of its own kind (the tables act on the true cells: successors always)
        other = learners[0]
        needs_state = weights[0] or getattr(other, "needs_state", False)

        def preferences(observation: TensorDict) -> torch.Tensor:
            successors = other.successors(observation, engine) if needs_state else None
            return other.policy_preferences(observation, successors, pavlovian_weight=weights[0])

    action_streams = None
    if temperatures[0] is not None:
        action_streams = CounterStreams(
            torch.tensor([stream_key(p.seed, EVALUATION_ACTIONS) for p in policies], device=device)
        )
        tau = torch.tensor(temperatures, device=device)[owner].view(-1, 1, 1)
    observation = engine.reset()["observation"]
    finished = torch.zeros(n, dtype=torch.bool, device=device)
    steps = torch.zeros(n, dtype=torch.long, device=device)
    success = torch.zeros_like(finished)
    final_peb = torch.zeros(n, device=device)
    collisions = torch.zeros(n, device=device)
    gps_denied = torch.zeros(n, device=device)
    final_los = torch.zeros(n, device=device)  # agents in LOS of the target at the end
    trajectories = [engine.positions.cpu().numpy()] if record else None
    recent_cells = engine.cell.unsqueeze(0).repeat(LOOP_WINDOW, 1, 1)  # [L, N, A], a ring
    window_cells = torch.zeros(engine.cell.shape, device=device)
    gaps = []  # [N, A] per step: best minus second-best preference
    step = 0
    while not bool(finished.all()):
        preference = preferences(observation)
        if action_streams is None:
            actions = preference.argmax(dim=-1)
        else:
            probs = torch.softmax(preference / tau, dim=-1)
            uniform = action_streams.uniform((sizes[0], engine.num_agents)).reshape(n, -1)
            actions = sample_categorical(probs, uniform)
        top_two = preference.topk(2, dim=-1).values
        gaps.append(torch.where(finished[:, None], torch.nan, top_two[..., 0] - top_two[..., 1]))
        out = engine.step(actions)["next"]
        recent_cells[step % LOOP_WINDOW] = engine.cell
        step += 1
        live = ~finished
        collisions += out["info", "collision"].sum(-1) * live
        gps_denied += out["info", "gps_denied"].sum(-1) * live
        ended = out["done"] & live
        steps = torch.where(ended, out["info", "steps"], steps)
        success |= ended & out["terminated"]
        final_peb = torch.where(ended, out["info", "peb"], final_peb)
        final_los = torch.where(ended, out["info", "los"].sum(-1).float(), final_los)
        if bool(ended.any()):
            counted = distinct_per_column(recent_cells).float()
            window_cells = torch.where(ended[:, None], counted, window_cells)
        finished |= ended
        if record:
            trajectories.append(out["info", "position"].cpu().numpy())
        observation = out["observation"]
    for a, mode in zip(learners, modes, strict=True):
        a.train(mode)
    gap = torch.stack(gaps)  # [T, N, A], NaN after an episode's end
    # Each episode's last LOOP_WINDOW acting steps: its steps - LOOP_WINDOW .. steps - 1.
    tail = torch.arange(len(gaps), device=device)[:, None] >= (steps - LOOP_WINDOW)[None]
    stacked_trajectories = np.stack(trajectories) if record else None  # [T + 1, N, A, 2]
    reports = []
    for index, policy in enumerate(policies):
        rows = owner == index
        won, failed = success[rows], ~success[rows]
        mine = gap[:, rows]
        failed_tail = mine[(tail[:, rows] & failed[None])[..., None].expand_as(mine)]
        report: dict[str, Any] = {
            "episodes": policy.episodes,
            "pavlovian_weight": weights[index],
            "target_site": int(policy.site),
            "slipping": int(slips and bool(engine.slipping[rows].any())),
            "temperature": policy.temperature,
            "success_rate": float(won.float().mean()),
            "mean_steps": float(steps[rows].float().mean()),
            "mean_steps_to_mission": float(steps[rows][won].float().mean()) if bool(won.any()) else None,
            "mean_final_peb_m": float(final_peb[rows].mean()),
            "mean_collisions": float(collisions[rows].mean()),
            "mean_gps_denied_steps": float(gps_denied[rows].mean()),
            "failed_cells_last_steps": float(window_cells[rows][failed].mean())
            if bool(failed.any())
            else None,
            "median_action_gap": float(mine.nanmedian()),
            "failed_action_gap_last_steps": float(failed_tail.nanmedian()) if bool(failed.any()) else None,
            "failed_agents_in_los": float(final_los[rows][failed].mean()) if bool(failed.any()) else None,
        }
        if record:
            envs = rows.nonzero().squeeze(-1).tolist()
            report["trajectories"] = [stacked_trajectories[: int(steps[e]) + 1, e] for e in envs]
        reports.append(report)
    return reports


#: What the numbers of an evaluation report count, and in which units (in ``eval.json``).
REPORT_UNITS = {
    "success_rate": "fraction of the evaluation episodes that localized the target",
    "mean_steps": "team steps per episode (max_steps where the mission failed)",
    "mean_steps_to_mission": "team steps per successful episode",
    "mean_final_peb_m": "team PEB at the episode's end, metres",
    "mean_collisions": "collisions per episode, summed over agents",
    "mean_gps_denied_steps": "agent-steps in GPS-denied cells per episode, summed over agents",
    "failed_cells_last_steps": f"distinct cells per agent over a failed episode's last {LOOP_WINDOW} steps",
    "median_action_gap": "best minus second-best action preference, return units",
    "failed_action_gap_last_steps": "the same over the failed episodes' last steps",
    "failed_agents_in_los": "agents in line of sight of the target at a failed episode's end",
}


def write_report(report: dict[str, Any], path: str | Path) -> None:
    """``eval.json`` without the raw trajectories, with :data:`REPORT_UNITS`."""
    plain = {k: _json_number(v) for k, v in report.items() if k != "trajectories"}
    plain["units"] = {k: v for k, v in REPORT_UNITS.items() if k in plain}
    atomic_write_text(path, json.dumps(plain, indent=2, allow_nan=False) + "\n")


def _json_number(value: Any) -> Any:
    """``value`` as JSON holds it: NaN and infinities, which JSON has no word for, as null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


@torch.no_grad()
def pavlovian_values(
    agent: Any, grid_map: GridMap, task: LocalizationConfig, ranked: bool = False
) -> np.ndarray:
    """The Pavlovian state value V_P [A, H, W] of each agent at each free cell (NaN on
    obstacles), with the other agents at their starts, at the start of an episode, each
    cell observed as the agent arriving there from outside its gate or GPS-denied area
    observes it (the cell's own cue events, and NLOS where it has no line of sight), as the
    bias's successors are.

    ``ranked``: instead, what the bias ranks a move into each cell by
    (``agent.pavlovian.successor_value``): V_P itself, or r_P + gamma_P V_P, r_P the cue
    reward of those arrival events at the agent's cue values (channels weighted as in the
    bias)."""
    learner = agent.agent if isinstance(agent, InferenceAgent) else agent
    free = np.flatnonzero(grid_map.free.ravel())
    if isinstance(learner, TabularAgent):  # its critic is a table over the agent's own cell
        values = np.full(tuple(learner.v.shape), np.nan)
        values[:, free] = learner.v[:, free].cpu().numpy()
        return values.reshape(-1, grid_map.height, grid_map.width)
    engine = BatchedLocalization(grid_map, num_envs=1, config=task)
    network = learner.network
    a = engine.num_agents
    starts = engine.state()["cell"][0]
    values = np.full((a, grid_map.height * grid_map.width), np.nan)
    for k in range(a):
        cells = starts.repeat(len(free), 1)
        cells[:, k] = torch.from_numpy(free)
        state = TensorDict(
            {
                "cell": cells,
                "steps": torch.zeros(len(free), dtype=torch.long),
                "battery": torch.ones(len(free), a),
            },
            batch_size=[len(free)],
        )
        observation = engine.observe(state)
        vector = observation["vector"].clone()
        arrival = torch.stack(
            [
                torch.from_numpy(grid_map.gates.ravel()[free]),
                torch.from_numpy(grid_map.gps_denied.ravel()[free]),
                vector[:, k, LOS_COLUMN] < 0.5,
            ],
            dim=-1,
        ).to(vector)
        vector[:, k, CUE_COLUMNS] = arrival
        channels = network.pavlovian_channel_values(network.encoder(observation["patch"], vector))[:, k]
        if ranked:
            v = successor_values(learner.config.pavlovian, channels, vector[:, k], learner.cue_values)
        else:
            v = channels.sum(dim=-1)
        values[k, free] = v.cpu().numpy()
    return values.reshape(a, grid_map.height, grid_map.width)
