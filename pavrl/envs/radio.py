r"""Radio link budget, ranging accuracy and the team's position error bound (PEB).

The model, with the paper's numbers (algorithm_notes section 6):

* Link budget: transmit power -10 dBm, TX and RX antenna gains 2 dBi, free-space loss at
  the 1 m reference distance :math:`20\log_{10}(4\pi f/c) = 40.05` dB at 2.4 GHz, then
  :math:`10\beta\log_{10} d` with path-loss exponent :math:`\beta = 2` in line of sight
  (LOS) and 3.5 otherwise (NLOS). Noise: -174 dBm/Hz + 10 log10(1 MHz) + 10 dB noise
  figure = -104.0 dBm. So :math:`\mathrm{SNR}(d) = 57.95 - 10\beta\log_{10} d` dB,
  with d clamped to at least 1 m.
* Ranging: the time-of-arrival CRLB :math:`\sigma_d^2 = c^2 / (8\pi^2 B_\mathrm{eff}^2
  \mathrm{SNR})` with the RMS bandwidth of a flat 1 MHz spectrum,
  :math:`B_\mathrm{eff} = B/\sqrt{12}`, i.e. :math:`\sigma_d = K/\sqrt{\mathrm{SNR}}`
  with K = 116.95 m: 1.48 m at 10 m in LOS, 8.32 m at 10 m in NLOS. A measurement below
  0 dB SNR is dropped.
* The agent's own position error (variance 100 m^2 per coordinate in GPS-denied cells,
  0 elsewhere by default) is marginalised out of each range, which adds it to the range
  variance: agent i contributes :math:`J_i = u_i u_i^T / (\sigma_{d,i}^2 + \sigma_{p,i}^2)`
  with :math:`u_i` the unit vector from the target to the agent.
* Team PEB: :math:`\sqrt{\mathrm{tr}((\sum_i J_i)^{-1})}` in metres; a singular
  information matrix gives the cap ``max_peb_m``.

With this model all four agents at the paper's starts give 52.6 m, the best layout without
line of sight about 2.5 m, and four agents at the gates 0.82 m, so the default 1.0 m
threshold can only be met by passing the gates.

Every quantity depends only on the cell an agent stands in, so :func:`cell_tables`
precomputes them once per map and the engine only gathers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from pavrl.envs.maps import GridMap

SPEED_OF_LIGHT = 299_792_458.0  # m/s
THERMAL_NOISE_DBM_PER_HZ = -174.0


@dataclass(frozen=True)
class RadioConfig:
    """Link budget and localization model; numbers default to the paper's."""

    #: Target beacon transmit power, dBm.
    tx_power_dbm: float = -10.0
    #: Transmit antenna gain, dBi.
    tx_gain_dbi: float = 2.0
    #: Receive antenna gain, dBi.
    rx_gain_dbi: float = 2.0
    #: Carrier frequency, Hz.
    carrier_hz: float = 2.4e9
    #: Signal bandwidth, Hz.
    bandwidth_hz: float = 1.0e6
    #: Receiver noise figure, dB.
    noise_figure_db: float = 10.0
    #: Path-loss exponent in line of sight.
    path_loss_exponent_los: float = 2.0
    #: Path-loss exponent without line of sight.
    path_loss_exponent_nlos: float = 3.5
    #: Distances are clamped to at least this, metres (the reference distance).
    min_distance_m: float = 1.0
    #: Range measurements below this SNR are dropped, dB.
    min_snr_db: float = 0.0
    #: Range measurements with a larger standard deviation are dropped, metres.
    max_range_std_m: float = math.inf
    #: Own-position error variance per coordinate in GPS-denied cells, m^2.
    gps_denied_position_var_m2: float = 100.0
    #: Own-position error variance per coordinate elsewhere, m^2.
    gps_position_var_m2: float = 0.0
    #: PEB reported when the team's information matrix is singular, metres.
    max_peb_m: float = 1000.0

    @property
    def snr_at_reference_db(self) -> float:
        """SNR at 1 m, dB (57.95 dB with the paper's numbers)."""
        fspl = 20.0 * math.log10(4.0 * math.pi * self.carrier_hz / SPEED_OF_LIGHT)
        received = self.tx_power_dbm + self.tx_gain_dbi + self.rx_gain_dbi - fspl
        noise = THERMAL_NOISE_DBM_PER_HZ + 10.0 * math.log10(self.bandwidth_hz) + self.noise_figure_db
        return received - noise

    @property
    def ranging_constant_m(self) -> float:
        """K in sigma_d = K / sqrt(SNR), metres (116.95 m for 1 MHz)."""
        rms_bandwidth = self.bandwidth_hz / math.sqrt(12.0)
        return SPEED_OF_LIGHT / (2.0 * math.sqrt(2.0) * math.pi * rms_bandwidth)


def snr_db(distance_m: np.ndarray, los: np.ndarray, radio: RadioConfig) -> np.ndarray:
    """SNR of the target's beacon at ``distance_m`` metres, dB, LOS or not."""
    beta = np.where(los, radio.path_loss_exponent_los, radio.path_loss_exponent_nlos)
    d = np.maximum(np.asarray(distance_m, dtype=np.float64), radio.min_distance_m)
    return radio.snr_at_reference_db - 10.0 * beta * np.log10(d)


def range_std_m(snr: np.ndarray, radio: RadioConfig) -> np.ndarray:
    """Ranging CRLB standard deviation, metres, for SNR in dB; inf where dropped."""
    snr = np.asarray(snr, dtype=np.float64)
    std = radio.ranging_constant_m / np.sqrt(10.0 ** (snr / 10.0))
    dropped = (snr < radio.min_snr_db) | (std > radio.max_range_std_m)
    return np.where(dropped, np.inf, std)


@dataclass(frozen=True)
class CellTables:
    """Per-cell radio quantities of a map, each (H, W) or (H, W, 3), float64."""

    snr_db: np.ndarray
    range_std_m: np.ndarray
    position_var_m2: np.ndarray
    #: Fisher information about the target's position from one agent in each cell:
    #: (J_xx, J_xy, J_yy) in 1/m^2; zero where the measurement is dropped.
    fisher: np.ndarray


def cell_tables(grid_map: GridMap, radio: RadioConfig) -> CellTables:
    """Precompute every per-cell radio quantity of ``grid_map`` once."""
    ys, xs = np.mgrid[0 : grid_map.height, 0 : grid_map.width]
    dx = (xs - grid_map.target[0]).astype(np.float64)
    dy = (ys - grid_map.target[1]).astype(np.float64)
    distance = np.hypot(dx, dy)
    snr = snr_db(distance, grid_map.los, radio)
    std = range_std_m(snr, radio)
    position_var = np.where(grid_map.gps_denied, radio.gps_denied_position_var_m2, radio.gps_position_var_m2)
    # The agent's own position error adds to the range variance along the bearing
    # (Schur complement + Sherman-Morrison); an agent on the target has no bearing.
    with np.errstate(invalid="ignore", divide="ignore"):
        ux = np.where(distance > 0, dx / distance, 0.0)
        uy = np.where(distance > 0, dy / distance, 0.0)
        info = np.where(np.isfinite(std), 1.0 / (std**2 + position_var), 0.0)
    fisher = np.stack([info * ux * ux, info * ux * uy, info * uy * uy], axis=-1)
    fisher[grid_map.obstacles] = 0.0
    return CellTables(snr_db=snr, range_std_m=std, position_var_m2=position_var, fisher=fisher)


def peb_from_information(
    jxx: torch.Tensor, jxy: torch.Tensor, jyy: torch.Tensor, max_peb_m: float
) -> torch.Tensor:
    """PEB sqrt(tr(J^-1)) in metres from the entries of J = [[jxx, jxy], [jxy, jyy]] (1/m^2).

    Returns ``max_peb_m`` where J is singular (fewer than two independent bearings) and
    never more than it.
    """
    trace = jxx + jyy
    det = jxx * jyy - jxy * jxy
    # Relative test: det vanishes against trace^2 when all bearings are collinear.
    singular = det <= 1e-12 * trace * trace
    peb = torch.sqrt(trace / torch.where(singular, torch.ones_like(det), det))
    return torch.where(singular | (peb > max_peb_m), torch.full_like(peb, max_peb_m), peb)


def peb_from_fisher(fisher: torch.Tensor, max_peb_m: float) -> torch.Tensor:
    """:func:`peb_from_information` of (..., 3) packed (J_xx, J_xy, J_yy)."""
    return peb_from_information(*fisher.unbind(-1), max_peb_m)


def team_peb(
    grid_map: GridMap, positions: list[tuple[int, int]] | np.ndarray, radio: RadioConfig | None = None
) -> float:
    """Team PEB in metres of agents standing at ``positions`` (x, y) on ``grid_map``."""
    radio = radio or RadioConfig()
    tables = cell_tables(grid_map, radio)
    pos = np.asarray(positions, dtype=np.int64).reshape(-1, 2)
    total = tables.fisher[pos[:, 1], pos[:, 0]].sum(axis=0)
    return float(peb_from_fisher(torch.from_numpy(total), radio.max_peb_m))
