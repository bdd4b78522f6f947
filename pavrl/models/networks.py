"""The agent's networks: a shared observation encoder, dueling Q heads, a Pavlovian value head.

All modules take inputs with any leading batch dims and an agent dim: patch
[..., A, 4, P, P] uint8, vector [..., A, F]. They are built on torchrl's models, so one
flag switches between parameters shared by all agents (the agent id is in the
observation: torchrl's ``MLP`` and ``ConvNet`` over the agent dim) and one set per agent
(its ``MultiAgentMLP`` and ``MultiAgentConvNet``, vmapped, no Python loop over agents).
The shared case does not use the multi-agent modules with ``share_params=True``: they
compute the same, from the same initial weights, but swap their parameters into an empty
network on every forward (tensordict's ``to_module``), which costs more than the heads'
arithmetic: the five layers' forward on 16 x 4 rows (acting) took 4.7 ms that way
against 2.4 ms (bench/network_wrappers.py, BENCHMARKS.md).
"""

from __future__ import annotations

import torch
from torch import nn
from torchrl.modules import MLP, ConvNet, MultiAgentConvNet, MultiAgentMLP

from pavrl.config.agent import NetworkConfig
from pavrl.envs.engine import PATCH_CHANNELS, POSITION_COLUMNS


def position_fourier_features(vector: torch.Tensor, octaves: int) -> torch.Tensor:
    """sin and cos of 2^k * pi * u, k < ``octaves``, for the position u of ``vector``'s rows.

    Returns [..., 4 * octaves]: the sines of x's octaves, of y's, then the cosines.
    """
    scales = torch.pi * 2.0 ** torch.arange(octaves, device=vector.device, dtype=vector.dtype)
    angles = (vector[..., POSITION_COLUMNS, None] * scales).flatten(-2)  # [..., 2 * octaves]
    return torch.cat([torch.sin(angles), torch.cos(angles)], dim=-1)


def conv_layers(config: NetworkConfig, patch_channels: int = len(PATCH_CHANNELS)) -> dict:
    """The encoder's two 3 x 3 convolutions (the second of stride 2) over a patch of
    ``patch_channels`` channels, as torchrl ConvNet arguments."""
    return dict(
        in_features=patch_channels,
        num_cells=list(config.conv_channels),
        kernel_sizes=3,
        strides=[1, 2],
        paddings=[1, 1],
        activation_class=nn.ReLU,
    )


def mlp_layers(config: NetworkConfig) -> dict:
    """One hidden ReLU layer of ``config.hidden`` units, as torchrl MLP arguments (less the sizes)."""
    return dict(depth=1, num_cells=config.hidden, activation_class=nn.ReLU)


def agent_mlp(inputs: int, outputs: int, num_agents: int, config: NetworkConfig) -> nn.Module:
    """:func:`mlp_layers` on [..., A, inputs], per agent (shared or own parameters)."""
    if config.share_parameters:
        return MLP(in_features=inputs, out_features=outputs, **mlp_layers(config))
    return MultiAgentMLP(
        n_agent_inputs=inputs,
        n_agent_outputs=outputs,
        n_agents=num_agents,
        centralized=False,
        share_params=False,
        **mlp_layers(config),
    )


class ObservationEncoder(nn.Module):
    """CNN over the local patch plus an MLP over [CNN features, vector, Fourier features of
    the position (``config.position_octaves``)]: one latent per agent. With
    ``config.encoder`` "mlp" there is no CNN: the flattened patch is the MLP's patch input.
    ``patch_channels``: the patch's channel count (:func:`pavrl.envs.patch_channels`)."""

    def __init__(
        self,
        num_agents: int,
        patch_size: int,
        num_vector_features: int,
        config: NetworkConfig,
        patch_channels: int = len(PATCH_CHANNELS),
    ) -> None:
        super().__init__()
        self.conv: nn.Module | None = None
        if config.encoder == "mlp":
            patch_inputs = patch_channels * patch_size * patch_size
        else:
            layers = conv_layers(config, patch_channels)
            if config.share_parameters:
                self.conv = ConvNet(**layers)
            else:
                self.conv = MultiAgentConvNet(
                    n_agents=num_agents, centralized=False, share_params=False, **layers
                )
            side = (patch_size + 2 - 3) // 2 + 1  # after the stride-2 convolution
            patch_inputs = config.conv_channels[1] * side * side
        self.position_octaves = config.position_octaves
        inputs = patch_inputs + num_vector_features + 4 * config.position_octaves
        self.mlp = agent_mlp(inputs, config.latent, num_agents, config)
        self.latent_size = config.latent

    def forward(self, patch: torch.Tensor, vector: torch.Tensor) -> torch.Tensor:
        return self.from_patch_features(self.patch_features(patch), vector)

    def patch_features(self, patch: torch.Tensor) -> torch.Tensor:
        """The convolutions' flat output [..., A, F] for patches [..., A, C, P, P] (the
        encoder's first half: callers with repeated patches run it once per distinct one);
        without convolutions, the flattened patch in its own dtype: the concatenation in
        :meth:`from_patch_features` converts it in the same pass (a separate ``float()``
        first cost a second copy of the largest input, about as long as the concatenation)."""
        if self.conv is None:
            return patch.flatten(-3)
        lead = patch.shape[:-4]
        num_agents = patch.shape[-4]
        # MultiAgentConvNet wants exactly [B, A, C, H, W] (ConvNet takes any leading dims).
        image = patch.reshape(-1, num_agents, *patch.shape[-3:]).float()
        return self.conv(image).reshape(*lead, num_agents, -1)

    def from_patch_features(self, features: torch.Tensor, vector: torch.Tensor) -> torch.Tensor:
        """The latent [..., A, latent] from :meth:`patch_features` and the vector [..., A, V]
        (float32; the patch features may be any dtype, cast by the concatenation)."""
        inputs = [features, vector]
        if self.position_octaves:
            inputs.append(position_fourier_features(vector, self.position_octaves))
        return torch.relu(self.mlp(torch.cat(inputs, dim=-1)))


class AgentNetwork(nn.Module):
    """Encoder + dueling instrumental Q head + Pavlovian state-value head.

    ``forward(patch, vector)`` returns ``(q [..., A, 5], v_pavlovian [..., A])``. The
    Pavlovian head has ``pavlovian_channels`` outputs (1, or 2: an appetitive and an aversive
    value); V_P is their sum.
    """

    def __init__(
        self,
        num_agents: int,
        patch_size: int,
        num_vector_features: int,
        num_actions: int,
        config: NetworkConfig,
        detach_pavlovian: bool = True,
        patch_channels: int = len(PATCH_CHANNELS),
        pavlovian_channels: int = 1,
    ) -> None:
        super().__init__()
        self.encoder = ObservationEncoder(num_agents, patch_size, num_vector_features, config, patch_channels)

        self.value = agent_mlp(config.latent, 1, num_agents, config)
        self.advantage = agent_mlp(config.latent, num_actions, num_agents, config)
        self.pavlovian = agent_mlp(config.latent, pavlovian_channels, num_agents, config)
        self.detach_pavlovian = detach_pavlovian

    def q_values(self, latent: torch.Tensor) -> torch.Tensor:
        """Dueling combination V + A - mean(A), [..., A, actions]."""
        advantage = self.advantage(latent)
        return self.value(latent) + advantage - advantage.mean(dim=-1, keepdim=True)

    def pavlovian_channel_values(self, latent: torch.Tensor) -> torch.Tensor:
        """The Pavlovian values [..., A, C] of each channel; the encoder gets no gradient from
        them when ``detach_pavlovian``."""
        return self.pavlovian(latent.detach() if self.detach_pavlovian else latent)

    def pavlovian_value(self, latent: torch.Tensor) -> torch.Tensor:
        """V_P [..., A]: the channels' values summed."""
        return self.pavlovian_channel_values(latent).sum(dim=-1)

    def forward(self, patch: torch.Tensor, vector: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        latent = self.encoder(patch, vector)
        return self.q_values(latent), self.pavlovian_value(latent)
