"""Model-based values: the learned transition model's use: imagined successors, Q_MB, Dyna.

An imagined successor of an agent's observation under an action (one ensemble member, or
the member mean) is: the patch shifted by the predicted displacement (the cells coming
into view are unknown and read as free), and the vector plus the predicted change. The
team's reward and termination come from the model's heads.

* :func:`model_based_q`: Q_MB(s, a) = mean_e [r_e + gamma (1 - d_e) max_a' Qbar(s'_e, a')],
  a lookahead through each member with the target network: by default one step ("one model
  step plus the cached tail"), H steps as an option; distinct from the cached Q_MF
  (algorithm_notes section 4).
* :func:`imagined_step`: one imagined transition through one ensemble member, kept where
  the members agree: Dyna's step (the stacked learner's rollouts branch from replayed real
  states with the model-free softmax, into their own buffer, never the real one).
"""

from __future__ import annotations

import torch
from tensordict import TensorDict

from pavrl.envs.geometry import NUM_ACTIONS
from pavrl.models.world_model import model_inputs


def shift_patch(patch: torch.Tensor, displacement: torch.Tensor) -> torch.Tensor:
    """The egocentric patch [..., C, P, P] after moving by ``displacement`` [...] (0 up .. 4 stay).

    Row 0 is the +y edge: moving up brings a new top row into view (read as 0) and moves
    everything else one row down.
    """
    zero_row = torch.zeros_like(patch[..., :1, :])
    zero_col = torch.zeros_like(patch[..., :, :1])
    shifted = torch.stack(
        [
            torch.cat([zero_row, patch[..., :-1, :]], dim=-2),  # up
            torch.cat([patch[..., 1:, :], zero_row], dim=-2),  # down
            torch.cat([zero_col, patch[..., :, :-1]], dim=-1),  # left
            torch.cat([patch[..., :, 1:], zero_col], dim=-1),  # right
            patch,  # stay
        ]
    )  # [5, ..., C, P, P]
    index = displacement.reshape(1, *displacement.shape, 1, 1, 1).expand(1, *patch.shape)
    return shifted.gather(0, index).squeeze(0)


@torch.no_grad()
def predict(
    agent,
    observation: TensorDict,
    action: torch.Tensor,
    latent: torch.Tensor | None = None,
    per_member: bool = False,
) -> dict[str, torch.Tensor]:
    """Per-member predictions for taking ``action`` [..., A] in ``observation`` [...], without
    the successor patches (most of imagining's cost; :func:`imagine` renders them).

    Returns tensors with a leading member dim M: ``vector`` of the imagined successor,
    ``displacement`` (the predicted move), ``reward``, ``done`` probability, ``cues``
    probabilities, ``probs`` of the displacement, and ``disagreement`` [...] (Jensen-Shannon
    divergence of the members' displacement distributions, max over agents; no member dim).
    ``latent``: the encoder's output for ``observation`` when the caller has it already.
    ``per_member``: ``observation`` [M, ...] and ``action`` [M, ..., A] are one branch per
    member, each predicted by its own member only (M times less work than every member on
    every branch).
    """
    if latent is None:
        latent = agent.network.encoder(observation["patch"], observation["vector"])
    inputs = model_inputs(latent, observation["patch"], observation["vector"])
    pred = agent.model(inputs, action, per_member)
    probs = torch.softmax(pred["displacement"], dim=-1)  # [M, ..., A, 5]
    mean = probs.mean(dim=0)
    entropy = lambda p: -(p * torch.log(p.clamp_min(1e-8))).sum(-1)  # noqa: E731
    return {
        "vector": observation["vector"] + pred["next_vector_delta"],
        "displacement": probs.argmax(dim=-1),
        "reward": pred["reward_mean"],
        "done": torch.sigmoid(pred["done"]),
        "cues": torch.sigmoid(pred["cues"]),
        "probs": probs,
        "disagreement": (entropy(mean) - entropy(probs).mean(dim=0)).amax(dim=-1),
    }


@torch.no_grad()
def imagine(
    agent,
    observation: TensorDict,
    action: torch.Tensor,
    latent: torch.Tensor | None = None,
    member: int | None = None,
    per_member: bool = False,
) -> dict[str, torch.Tensor]:
    """:func:`predict`'s predictions plus ``patch``, the imagined successor patches [M, ...]
    of every member, or, with ``member``, only that member's [...] (for a caller that uses
    one member's successor); ``per_member`` as in :func:`predict`, each member's successor
    of its own branch [M, ...]."""
    outcome = predict(agent, observation, action, latent, per_member)
    displacement = outcome["displacement"]
    if per_member:
        outcome["patch"] = shift_patch(observation["patch"], displacement)
    elif member is None:
        members = displacement.shape[0]
        patch = observation["patch"].expand(members, *observation["patch"].shape)
        outcome["patch"] = shift_patch(patch, displacement)
    else:
        outcome["patch"] = shift_patch(observation["patch"], displacement[member])
    return outcome


def imagined_step(
    outcome: dict[str, torch.Tensor], member, patch: torch.Tensor, max_disagreement: float
) -> tuple[torch.Tensor, TensorDict, torch.Tensor, torch.Tensor]:
    """One imagined team step through ensemble ``member`` from :func:`predict`'s ``outcome``
    [M, N, ...] for observations [N] with patches ``patch`` [N, A, C, P, P]: reward [N, A], the
    next observation [N], team termination [N] (when the agents' predicted termination says
    so on average) and which transitions to keep [N] (members agreeing within
    ``max_disagreement``). ``member``: an index, or (runs, members) index tensors [R] that
    pick one member of each run from outcomes [R, M, N, ...] (then all of N is [R, N])."""
    terminated = outcome["done"][member].mean(dim=-1) > 0.5
    next_observation = TensorDict(
        {
            "patch": shift_patch(patch, outcome["displacement"][member]),
            "vector": outcome["vector"][member],
        },
        batch_size=terminated.shape,
    )
    keep = outcome["disagreement"] <= max_disagreement
    return outcome["reward"][member], next_observation, terminated, keep


@torch.no_grad()
def _target_q_of_shifted(
    agent, base_patch: torch.Tensor, displacement: torch.Tensor, vector: torch.Tensor
) -> torch.Tensor:
    """Qbar [M, ..., A, 5] of imagined successors whose patches are ``base_patch`` [*B, A, C,
    P, P] shifted by ``displacement`` [M, *X, *B, A] and whose vectors are ``vector`` [M, *X,
    *B, A, V]. Only 5 shifted patches of each agent can occur, whatever the member or the
    action, so the convolutions run once per (agent, shift), not once per (member, action)."""
    encoder = agent.target_network.encoder
    device = base_patch.device
    shifts = torch.stack(
        [shift_patch(base_patch, torch.full(base_patch.shape[:-3], d, device=device)) for d in range(5)]
    )
    features = encoder.patch_features(shifts)  # [5, *B, A, F]
    extra = displacement.dim() - features.dim() + 1  # how many dims *X has
    features = features.view(5, *([1] * extra), *features.shape[1:])
    features = features.expand(5, *displacement.shape[1:], features.shape[-1])
    index = displacement[..., None].expand(*displacement.shape, features.shape[-1])
    latent = encoder.from_patch_features(features.gather(0, index), vector)
    return agent.target_network.q_values(latent)


@torch.no_grad()
def _lookahead(
    agent,
    observation: TensorDict,
    action: torch.Tensor,
    gamma: float,
    steps: int,
    latent: torch.Tensor | None = None,
    base_patch: torch.Tensor | None = None,
) -> torch.Tensor:
    """Per-member H-step model value [M, ...]: the model's rewards along the path that takes
    ``action`` and then the target network's greedy actions, plus gamma^H max_a Qbar at its end
    (each member follows its own imagined path). ``base_patch``: the patches [*B, A, C, P, P]
    that ``observation``'s broadcast (over leading action dims) to, so that the first imagined
    state's convolutions run once per distinct shift (and, one step ahead, the imagined
    patches are never rendered)."""
    rendered = steps > 1 or base_patch is None
    outcome = (imagine if rendered else predict)(agent, observation, action, latent=latent)
    total, alive = outcome["reward"], 1.0 - outcome["done"]
    state = TensorDict(
        {"vector": outcome["vector"]} | ({"patch": outcome["patch"]} if rendered else {}),
        batch_size=outcome["reward"].shape[:-1],
    )

    def target_q(k: int, state: TensorDict) -> torch.Tensor:
        if k == 0 and base_patch is not None:
            return _target_q_of_shifted(agent, base_patch, outcome["displacement"], state["vector"])
        return agent.target_network(state["patch"], state["vector"])[0]

    for k in range(1, steps):  # each member on its own imagined branch
        step = imagine(agent, state, target_q(k - 1, state).argmax(dim=-1), per_member=True)
        total = total + (gamma**k) * alive * step["reward"]
        alive = alive * (1.0 - step["done"])
        state = TensorDict({"patch": step["patch"], "vector": step["vector"]}, batch_size=state.batch_size)
    q_end = target_q(steps - 1, state)
    return total + (gamma**steps) * alive * q_end.max(dim=-1).values


@torch.no_grad()
def model_based_q(
    agent, observation: TensorDict, gamma: float, steps: int = 1
) -> tuple[torch.Tensor, torch.Tensor]:
    """Q_MB [..., A, 5] and its spread over members (std) for every action of every agent,
    looking ``steps`` model steps ahead (1: one model step plus the cached tail)."""
    lead = observation["vector"].shape[:-1]  # [..., A]
    n = NUM_ACTIONS
    # All five actions at once: one encoder pass, one model pass, one target-network pass a step.
    latent = agent.network.encoder(observation["patch"], observation["vector"])
    actions = torch.arange(n, device=latent.device).view(n, *([1] * len(lead))).expand(n, *lead)
    expanded = TensorDict(
        {key: value.expand(n, *value.shape) for key, value in observation.items()},
        batch_size=[n, *observation.batch_size],
    )
    values = _lookahead(
        agent,
        expanded,
        actions,
        gamma,
        steps,
        latent=latent.expand(n, *latent.shape),
        base_patch=observation["patch"],
    )
    per_member = values.movedim(1, -1)  # [M, 5, ..., A] -> [M, ..., A, 5]
    return per_member.mean(dim=0), per_member.std(dim=0, unbiased=False)


@torch.no_grad()
def model_successors(agent, observation: TensorDict) -> TensorDict:
    """Imagined successor observations [E, 5, A] under each action, from the member mean:
    the learned-model counterpart of :meth:`BatchedLocalization.successor_observations`."""
    lead = observation["vector"].shape[:-1]  # [E, A]
    patches, vectors = [], []
    for action in range(NUM_ACTIONS):
        chosen = torch.full(lead, action, dtype=torch.long, device=observation["vector"].device)
        outcome = imagine(agent, observation, chosen)
        displacement = outcome["probs"].mean(dim=0).argmax(dim=-1)
        patches.append(shift_patch(observation["patch"], displacement))
        vectors.append(outcome["vector"].mean(dim=0))
    return TensorDict(
        {"patch": torch.stack(patches, dim=1), "vector": torch.stack(vectors, dim=1)},
        batch_size=[lead[0], NUM_ACTIONS, lead[1]],
    )


@torch.no_grad()
def model_based_q_taken(
    agent, observation: TensorDict, action: torch.Tensor, gamma: float, steps: int = 1
) -> torch.Tensor:
    """Q_MB(s, a) [..., A] for the given actions only (see :func:`model_based_q`)."""
    return _lookahead(agent, observation, action, gamma, steps).mean(dim=0)
