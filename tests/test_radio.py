import math

import numpy as np
import pytest

from pavrl.envs import RadioConfig, team_peb
from pavrl.envs.geometry import line_of_sight
from pavrl.envs.radio import range_std_m, snr_db

GATES = [(26, 16), (26, 15), (26, 11), (26, 10)]


def test_link_budget_matches_the_paper_numbers():
    radio = RadioConfig()
    assert radio.snr_at_reference_db == pytest.approx(57.95, abs=0.01)
    assert radio.ranging_constant_m == pytest.approx(116.9, abs=0.1)
    assert snr_db(10.0, True, radio) == pytest.approx(37.95, abs=0.01)
    assert snr_db(10.0, False, radio) == pytest.approx(22.95, abs=0.01)
    assert range_std_m(snr_db(10.0, True, radio), radio) == pytest.approx(1.48, abs=0.01)
    assert range_std_m(snr_db(10.0, False, radio), radio) == pytest.approx(8.31, abs=0.02)
    assert snr_db(0.2, True, radio) == snr_db(1.0, True, radio)  # clamped at 1 m
    assert math.isinf(range_std_m(-0.5, radio))  # below 0 dB: dropped


def test_line_of_sight_on_known_cells(paper_map):
    los = paper_map.los
    assert los[10, 16:26].all(), "the corridor lined up with the lower gates sees the target"
    assert los[9:18, 27:36].all(), "the whole target room sees the target"
    assert not los[20, 10] and not los[16, 2] and not los[6, 4] and not los[2, 12], "starts are NLOS"
    assert not los[12, 24] and not los[12, 25], "right behind the room's wall is NLOS"
    assert not los[paper_map.obstacles].any()
    # Exact traversal; sampled ray casting finds 109 because it misses one ray that only
    # grazes a wall corner (algorithm_notes section 6.3).
    assert los.sum() == 110


def _segment_crosses_open_cell(p0, p1, cell) -> bool:
    """Liang-Barsky: does the segment meet the open unit square centred at cell?"""
    t0, t1 = 0.0, 1.0
    for a, b, c in ((p0[0], p1[0], cell[0]), (p0[1], p1[1], cell[1])):
        d = b - a
        lo, hi = c - 0.5, c + 0.5
        if d == 0:
            if not lo < a < hi:
                return False
            continue
        ta, tb = (lo - a) / d, (hi - a) / d
        t0, t1 = max(t0, min(ta, tb)), min(t1, max(ta, tb))
    return t0 < t1


@pytest.mark.parametrize("seed", range(6))
def test_line_of_sight_matches_exact_geometry(seed):
    rng = np.random.default_rng(seed)
    obstacles = rng.random((9, 11)) < 0.2
    origin = (int(rng.integers(11)), int(rng.integers(9)))
    obstacles[origin[1], origin[0]] = False
    los = line_of_sight(obstacles, origin)
    blocks = [tuple(c) for c in np.argwhere(obstacles)[:, ::-1]]
    for y in range(9):
        for x in range(11):
            if obstacles[y, x]:
                assert not los[y, x]
                continue
            blocked = any(_segment_crosses_open_cell(origin, (x, y), b) for b in blocks)
            assert los[y, x] == (not blocked), (origin, (x, y))


def test_peb_of_known_layouts(paper_map):
    threshold = 1.0
    assert team_peb(paper_map, paper_map.starts) == pytest.approx(52.6, abs=0.1)
    assert team_peb(paper_map, paper_map.starts) > 10 * threshold
    assert team_peb(paper_map, GATES) == pytest.approx(0.82, abs=0.01)
    assert team_peb(paper_map, GATES) < threshold
    best_nlos = [(25, 12), (25, 13), (29, 7), (30, 7)]
    assert team_peb(paper_map, best_nlos) == pytest.approx(2.52, abs=0.01)
    assert team_peb(paper_map, [(28, 10), (28, 14), (4, 6), (12, 2)]) == pytest.approx(0.59, abs=0.01)


def test_gps_denied_error_adds_to_range_variance(paper_map):
    # (15, 20) is GPS-denied; the same layout without the position error localizes better.
    layout = [(15, 20), (26, 16), (26, 11), (12, 2)]
    assert paper_map.gps_denied[20, 15]
    with_error = team_peb(paper_map, layout)
    without = team_peb(paper_map, layout, RadioConfig(gps_denied_position_var_m2=0.0))
    assert without < with_error


def test_singular_information_gives_the_cap(paper_map):
    radio = RadioConfig()
    # One agent: rank-one information matrix.
    assert team_peb(paper_map, [(28, 12)], radio) == radio.max_peb_m
