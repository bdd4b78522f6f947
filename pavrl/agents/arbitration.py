"""Arbitration between model-free and model-based values by their reliability.

Per agent (algorithm_notes section 1, Lee et al. 2014; Geerts et al. 2020):

* model-free reliability, Pearce-Hall on reward prediction errors:
  chi_MF <- chi_MF + eta (1 - min(|RPE|, d_max) / d_max - chi_MF), the RPEs those of each
  replayed batch (``rpe_source`` "replay") or, once per finished episode, the episode's
  discounted return less the model-free value of its first state (``rpe_source`` "episode",
  :class:`EpisodeSurprise`);
* model-based reliability from state prediction errors: SPEs binned into [0, b1), [b1, b2),
  [b2, 1], discounted counts n_k over a window, Dirichlet(1 + n) posterior, and
  chi_MB = (E_0 / V_0) / sum_k (E_k / V_k), the normalised inverse Fano factor of the
  "small error" bin;
* Lee's two-state dynamics P <- P + dt [alpha(chi_MF) (1 - P) - beta(chi_MB) P] with
  alpha(chi) = A_a / (1 + exp(B_a chi)), beta(chi) = A_b / (1 + exp(B_b chi)),
  B = ln(A / rate_at_one - 1);
* the learned weight w = sigmoid(kappa (chi_MB - chi_MF) + b), trained to make
  Q_hyb = w sg(Q_MB) + (1 - w) sg(Q_MF) match the return target, plus
  kl_weight * KL(Bern(w) || Bern(P)) (algorithm_notes 1.4 B), the weight annealed to 0 over
  ``kl_anneal_updates`` updates where that is set.

``mode``: "none" (w = 0, no model-based values), "lee" (w = P, no learning), "learned".
Before ``warmup_steps`` real steps w = 0; then P starts at 0.5.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from pavrl.config.agent import ArbitrationConfig


def pearce_hall_after(reliability: torch.Tensor, surprise: torch.Tensor, rate: float) -> torch.Tensor:
    """A reliability [..., A] after one Pearce-Hall step at ``rate`` toward 1 - ``surprise``
    [..., A] (in [0, 1]): chi_MF's, and the Pavlovian gate's (agent.pavlovian.gate)."""
    return reliability + rate * (1.0 - surprise - reliability)


def rpe_surprise(rpe: torch.Tensor, rpe_max: float) -> torch.Tensor:
    """The mean surprise [A] of a batch's reward prediction errors ``rpe`` [B, A]:
    min(|RPE|, rpe_max) / rpe_max."""
    return rpe.abs().clamp(max=rpe_max).mean(dim=0) / rpe_max


def chi_mf_after(config: ArbitrationConfig, chi_mf: torch.Tensor, surprise: torch.Tensor) -> torch.Tensor:
    """chi_MF [..., A] after one Pearce-Hall step toward 1 - ``surprise`` [..., A] (in [0, 1])."""
    return pearce_hall_after(chi_mf, surprise, config.pearce_hall_rate)


class EpisodeSurprise:
    """The model-free system's surprise at each episode's outcome, batched over N envs x A
    agents (R runs of N / R envs each, run-major, as in lockstep training): the episode's
    discounted return G = sum_t gamma^t r_t against V_MF(s_0) = max_a Q_MF(s_0, a), the value
    the model-free system predicted at the episode's first state, as
    min(|G - V_MF(s_0)|, rpe_max) / rpe_max.

    A moved goal shows here at once (the predicted success does not come), where the RPEs of
    replayed batches, nearly all from before the move and each of one step, hardly change.
    """

    def __init__(
        self, num_envs: int, num_agents: int, gamma: float, rpe_max: float, device, num_runs: int = 1
    ) -> None:
        if num_envs % num_runs:
            raise ValueError(f"num_envs ({num_envs}) must be a multiple of num_runs ({num_runs})")
        self.gamma, self.rpe_max, self.num_runs = gamma, rpe_max, num_runs
        self.predicted = torch.zeros(num_envs, num_agents, device=device)
        self.returns = torch.zeros(num_envs, num_agents, device=device)
        self.discount = torch.ones(num_envs, device=device)
        #: Envs whose next step is an episode's first.
        self.starting = torch.ones(num_envs, dtype=torch.bool, device=device)

    def needs_values(self) -> bool:
        """Whether the next :meth:`observe` needs the state values (an episode starts)."""
        return bool(self.starting.any())

    def observe(
        self, values: torch.Tensor | None, reward: torch.Tensor, done: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """One batched step: ``values`` [N, A] V_MF of the states acted on (None where
        :meth:`needs_values` was False), its ``reward`` [N, A] and ``done`` [N]. Returns each
        run's mean surprise over its episodes that ended now [R, A] and whether any did [R]."""
        if values is not None:
            self.predicted = torch.where(self.starting[:, None], values, self.predicted)
        self.returns += self.discount[:, None] * reward
        self.discount = self.discount * self.gamma
        error = (self.returns - self.predicted).abs().clamp(max=self.rpe_max)
        surprise = error / self.rpe_max * done[:, None]
        runs = self.num_runs
        ended = done.view(runs, -1).float().sum(dim=1)
        mean = surprise.view(runs, -1, surprise.shape[-1]).sum(dim=1) / ended.clamp(min=1.0)[:, None]
        self.returns = torch.where(done[:, None], torch.zeros_like(self.returns), self.returns)
        self.discount = torch.where(done, torch.ones_like(self.discount), self.discount)
        self.starting = done.clone()
        return mean, ended > 0

    def restart(self, runs: torch.Tensor) -> None:
        """Start afresh the envs of the runs in bool mask ``runs`` [R] (a new run in a slot)."""
        envs = runs.repeat_interleave(self.starting.numel() // runs.numel())
        self.starting[envs] = True
        self.returns[envs] = 0.0
        self.discount[envs] = 1.0

    def state_dict(self) -> dict:
        return {key: getattr(self, key) for key in ("predicted", "returns", "discount", "starting")}

    def load_state_dict(self, state: dict) -> None:
        for key, value in state.items():
            getattr(self, key).copy_(value)


def spe_counts_after(config: ArbitrationConfig, counts: torch.Tensor, spe: torch.Tensor) -> torch.Tensor:
    """The SPE bin counts [..., A, 3] after state prediction errors [..., E, A] (counted into
    the three bins, discounted over the window)."""
    low, high = config.spe_bins
    bins = torch.stack([spe < low, (spe >= low) & (spe < high), spe >= high], dim=-1).float().sum(dim=-3)
    decay = math.exp(-spe.shape[-2] / config.spe_window)
    return counts * decay + bins


def reliability_mb(counts: torch.Tensor) -> torch.Tensor:
    """Model-based reliability chi_MB [..., A] in [0, 1] from the Dirichlet posterior over the
    SPE bins' counts [..., A, 3]."""
    k = counts.shape[-1]
    total = counts.sum(dim=-1, keepdim=True)
    mean = (1.0 + counts) / (k + total)
    var = (1.0 + counts) * (k + total - 1.0 - counts) / ((k + total) ** 2 * (k + total + 1.0))
    precision = mean / var
    return precision[..., 0] / precision.sum(dim=-1)


def p_mb_after(
    config: ArbitrationConfig,
    p_mb: torch.Tensor,
    chi_mf: torch.Tensor,
    chi_mb: torch.Tensor,
    active: torch.Tensor,
) -> torch.Tensor:
    """P_MB [..., A] after one env step of Lee's two-state dynamics, where ``active`` [...]
    (the model-based system has entered); unchanged elsewhere."""

    def rate(chi: torch.Tensor, amplitude: float, at_one: float) -> torch.Tensor:
        slope = math.log(amplitude / at_one - 1.0)
        return amplitude / (1.0 + torch.exp(slope * chi))

    alpha = rate(chi_mf, config.mf_to_mb_amplitude, config.mf_to_mb_at_one)
    beta = rate(chi_mb, config.mb_to_mf_amplitude, config.mb_to_mf_at_one)
    moved = (p_mb + config.dt * (alpha * (1.0 - p_mb) - beta * p_mb)).clamp(0.0, 1.0)
    return torch.where(active.unsqueeze(-1), moved, p_mb)


def kl_weight_after(config: ArbitrationConfig, updates: int | torch.Tensor) -> float | torch.Tensor:
    """The arbitration loss's KL weight after ``updates`` gradient updates (an int, or one per
    run): ``kl_weight``, falling linearly to 0 over ``kl_anneal_updates`` (0: constant)."""
    if config.kl_anneal_updates <= 0:
        return config.kl_weight
    left = 1.0 - updates / config.kl_anneal_updates
    if isinstance(left, torch.Tensor):
        return config.kl_weight * left.clamp(min=0.0)
    return config.kl_weight * max(left, 0.0)


def arbitration_weight(
    config: ArbitrationConfig,
    kappa: torch.Tensor,
    bias: torch.Tensor,
    chi_mf: torch.Tensor,
    chi_mb: torch.Tensor,
    p_mb: torch.Tensor,
    active: torch.Tensor,
) -> torch.Tensor:
    """w [..., A] in [0, 1], the share of Q_MB in Q_hyb: 0 before the model-based system
    enters (``active`` [...]) and with mode "none", P_MB with "lee", else
    sigmoid(kappa (chi_MB - chi_MF) + b) (``kappa``, ``bias`` [...])."""
    if config.mode == "none":
        return torch.zeros_like(p_mb)
    if config.mode == "lee":
        w = p_mb
    else:
        w = torch.sigmoid(kappa.unsqueeze(-1) * (chi_mb - chi_mf) + bias.unsqueeze(-1))
    return torch.where(active.unsqueeze(-1), w, torch.zeros_like(w))


class Arbitrator(nn.Module):
    """Reliabilities and the arbitration weight of each agent. The dynamics are the module's
    functions above, which lockstep applies to K runs' states at once."""

    def __init__(self, config: ArbitrationConfig, num_agents: int) -> None:
        super().__init__()
        self.config = config
        self.kappa = nn.Parameter(torch.full((), config.kappa_init))
        self.bias = nn.Parameter(torch.full((), config.bias_init))
        self.register_buffer("chi_mf", torch.full((num_agents,), 0.5))
        self.register_buffer("spe_counts", torch.zeros(num_agents, 3))
        self.register_buffer("p_mb", torch.zeros(num_agents))
        self.register_buffer("active", torch.zeros((), dtype=torch.bool))

    # ------------------------------------------------------------------ reliabilities
    @torch.no_grad()
    def next_chi_mf(self, rpe: torch.Tensor) -> torch.Tensor:
        """chi_MF [A] after reward prediction errors [B, A] (Pearce-Hall), without keeping it;
        with ``rpe_source`` "episode" the kept one (replayed batches are no evidence then)."""
        if self.config.rpe_source == "episode":
            return self.chi_mf.clone()
        return chi_mf_after(self.config, self.chi_mf, rpe_surprise(rpe, self.config.rpe_max))

    @torch.no_grad()
    def observe_rpe(self, rpe: torch.Tensor) -> None:
        """Update chi_MF from reward prediction errors [B, A] (once per gradient update)."""
        self.chi_mf.copy_(self.next_chi_mf(rpe))

    @torch.no_grad()
    def observe_episodes(self, surprise: torch.Tensor) -> None:
        """Update chi_MF from the mean surprise [A] of the episodes that just ended
        (:class:`EpisodeSurprise`; ``rpe_source`` "episode")."""
        self.chi_mf.copy_(chi_mf_after(self.config, self.chi_mf, surprise))

    @torch.no_grad()
    def observe_step(self, spe: torch.Tensor, env_steps: int) -> None:
        """One real env step, the arbitration's one call per step: count its state prediction
        errors [E, A], let the model-based system enter after ``warmup_steps`` real steps, and
        advance Lee's dynamics."""
        self.observe_spe(spe)
        if env_steps >= self.config.warmup_steps:
            self.activate()
        self.step_dynamics()

    @torch.no_grad()
    def observe_spe(self, spe: torch.Tensor) -> None:
        """Count state prediction errors [E, A] into the three bins (discounted over the window)."""
        self.spe_counts.copy_(spe_counts_after(self.config, self.spe_counts, spe))

    def chi_mb(self) -> torch.Tensor:
        """Model-based reliability [A] in [0, 1] from the Dirichlet posterior over SPE bins."""
        return reliability_mb(self.spe_counts)

    @torch.no_grad()
    def step_dynamics(self) -> None:
        """One env step of Lee's two-state dynamics of P_MB (once the model-based system is in)."""
        self.p_mb.copy_(p_mb_after(self.config, self.p_mb, self.chi_mf, self.chi_mb(), self.active))

    @torch.no_grad()
    def activate(self) -> None:
        """End of warm-up: the model-based system enters, P_MB from 0.5."""
        if not bool(self.active):
            self.active.fill_(True)
            self.p_mb.fill_(0.5)

    # ------------------------------------------------------------------ the weight
    def weight(self, chi_mf: torch.Tensor | None = None) -> torch.Tensor:
        """w [A] in [0, 1]: the share of Q_MB in Q_hyb (``chi_mf``: instead of the kept one)."""
        chi_mf = self.chi_mf if chi_mf is None else chi_mf
        return arbitration_weight(
            self.config, self.kappa, self.bias, chi_mf, self.chi_mb(), self.p_mb, self.active
        )

    def loss(
        self,
        q_mb: torch.Tensor,
        q_mf: torch.Tensor,
        target: torch.Tensor,
        kl_weight: float | torch.Tensor,
        chi_mf: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """MSE of w sg(Q_MB) + (1 - w) sg(Q_MF) to the return target, plus KL to Lee's P (w
        from ``chi_mf`` when given: the reliability after this batch's RPE)."""
        w = self.weight(chi_mf)
        hybrid = w * q_mb.detach() + (1.0 - w) * q_mf.detach()
        mse = ((target.detach() - hybrid) ** 2).mean()
        p = self.p_mb.clamp(1e-4, 1 - 1e-4)
        wc = w.clamp(1e-4, 1 - 1e-4)
        kl = (wc * torch.log(wc / p) + (1 - wc) * torch.log((1 - wc) / (1 - p))).mean()
        return mse + kl_weight * kl


def hybrid_q(q_mb: torch.Tensor, q_mf: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    """Q_hyb = w Q_MB + (1 - w) Q_MF, with w [..., A] per agent and Q [..., A, actions] (w's
    leading dims broadcast against Q's)."""
    w = w.unsqueeze(-1)
    return w * q_mb + (1.0 - w) * q_mf
