import json
from pathlib import Path

import numpy as np
import pytest

from pavrl.envs import GridMap, generate_map, load_map, parse_map
from pavrl.envs.geometry import distance_field, line_of_sight
from pavrl.envs.maps import MAX_MAP_SIDE

REFERENCE = Path(__file__).resolve().parents[2] / "shared" / "reference" / "paper_scenario.json"

SMALL = """\
#######
#1..G.#
#.#...#
#~..T2#
#######
"""


def test_paper_map_matches_reference(paper_map):
    assert (paper_map.width, paper_map.height) == (37, 25)
    assert paper_map.target == (30, 12)
    assert paper_map.starts == ((10, 20), (2, 16), (4, 6), (12, 2))
    for name in ("obstacles", "gps_denied", "gates", "los"):
        array = getattr(paper_map, name)
        assert array.shape == (25, 37) and array.dtype == bool
    assert paper_map.gates.sum() == 4
    gates = [tuple(p) for p in np.argwhere(paper_map.gates)[:, ::-1]]
    assert gates == [(26, 10), (26, 11), (26, 15), (26, 16)]
    if REFERENCE.exists():
        rows = json.loads(REFERENCE.read_text())["rows_top_to_bottom"]
        assert paper_map.to_text() == "".join(r + "\n" for r in rows)


def test_parse_indexing_bottom_row_is_y0():
    m = parse_map(SMALL)
    assert m.starts == ((1, 3), (5, 1))
    assert m.target == (4, 1)
    assert m.gates[3, 4] and m.gps_denied[1, 1] and m.obstacles[2, 2]
    assert m.obstacles[0].all() and m.obstacles[4].all()
    assert parse_map(m.to_text()).to_text() == SMALL


def test_load_by_path_and_save_roundtrip(tmp_path, paper_map):
    path = tmp_path / "copy.txt"
    paper_map.save(path)
    again = load_map(path)
    assert again.to_text() == paper_map.to_text()
    assert np.array_equal(again.los, paper_map.los)


@pytest.mark.parametrize(
    "text, fragment, where",
    [
        ("#1T#\n#.x#\n", "unknown character 'x'", ":2:3:"),
        ("#1T#\n#..\n", "ragged rows", ":2:"),
        ("#1.#\n#..#\n", "no target", ""),
        ("#1T#\n#.T#\n", "several targets", ":2:3:"),
        ("#.T#\n#..#\n", "no agent", ""),
        ("#1T#\n#.1#\n", "agent 1 appears twice", ":2:3:"),
        ("#1T#\n#.3#\n", "agent 2 is missing", ":2:3:"),
        ("1#T.\n.#..\n", "agent 1 at (0, 1) cannot reach the target", ":1:1:"),
        ("", "empty", ""),
        ("\n\n", "empty", ""),
    ],
)
def test_bad_maps_name_file_line_column(tmp_path, text, fragment, where):
    path = tmp_path / "bad.txt"
    path.write_text(text)
    with pytest.raises(ValueError) as info:
        load_map(path)
    message = str(info.value)
    assert str(path) in message
    assert fragment in message
    assert where in message


def test_oversized_maps(tmp_path):
    wide = tmp_path / "wide.txt"
    wide.write_text("1T" + "." * (MAX_MAP_SIDE - 1) + "\n")
    with pytest.raises(ValueError, match="larger than the 1024 x 1024 maximum"):
        load_map(wide)
    huge = tmp_path / "huge.txt"
    huge.write_bytes(b"." * (MAX_MAP_SIDE * (MAX_MAP_SIDE + 2) + 1))
    with pytest.raises(ValueError, match="bytes, larger than any map"):
        load_map(huge)


def test_missing_map_file():
    with pytest.raises(FileNotFoundError, match="no_such_map"):
        load_map("no_such_map")
    with pytest.raises(FileNotFoundError):
        load_map("/nonexistent/folder/map.txt")


def _room_interior(m: GridMap) -> np.ndarray:
    """Cells reachable from the target without crossing a gate."""
    return distance_field(m.free & ~m.gates, [m.target]) >= 0


@pytest.mark.parametrize("seed", range(40))
def test_generated_maps_are_valid(seed):
    rng = np.random.default_rng(seed)
    width, height = (int(v) for v in rng.integers(16, 96, size=2))
    m = generate_map(width, height, seed=seed, num_agents=int(rng.integers(1, 10)))
    assert (m.width, m.height) == (width, height)
    # Round trip through the strict parser: every validity check of load_map holds.
    again = parse_map(m.to_text(), source=f"generated seed {seed}")
    assert again.starts == m.starts and again.target == m.target
    dist = m.distance_to_target
    assert (dist[m.free] >= 0).all(), "every free cell is reachable"
    assert len(set(m.starts)) == len(m.starts)
    for x, y in m.starts:
        assert not m.gps_denied[y, x] and not m.gates[y, x] and dist[y, x] > 0
    assert m.gates.any()
    assert not (m.obstacles & (m.gates | m.gps_denied)).any()
    # The gates are the target room's only openings: with them closed, nothing outside
    # the room sees the target, and the room is sealed.
    interior = _room_interior(m)
    assert not interior[np.nonzero(m.gates)].any()
    closed_los = line_of_sight(m.obstacles | m.gates, m.target)
    assert not (closed_los & ~interior).any()
    assert not any(interior[y, x] for x, y in m.starts)


def test_generator_is_deterministic_and_seed_dependent():
    a, b, c = generate_map(64, 48, seed=3), generate_map(64, 48, seed=3), generate_map(64, 48, seed=4)
    assert a.to_text() == b.to_text()
    assert a.to_text() != c.to_text()


def test_generator_largest_and_smallest():
    big = generate_map(1024, 1024, seed=0)
    assert big.obstacles.shape == (1024, 1024)
    assert big.los[big.target[1], big.target[0]]
    small = generate_map(16, 16, seed=0, num_agents=9)
    assert small.num_agents == 9


@pytest.mark.parametrize(
    "args, fragment",
    [
        ((15, 20, 0), "width=15"),
        ((20, 2000, 0), "height=2000"),
    ],
)
def test_generator_rejects_bad_sizes(args, fragment):
    with pytest.raises(ValueError, match=fragment):
        generate_map(*args)
    with pytest.raises(ValueError, match="num_agents"):
        generate_map(32, 32, 0, num_agents=10)
