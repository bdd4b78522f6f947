import itertools

import numpy as np
import pytest
import torch

from pavrl.envs import LocalizationConfig, parse_map
from pavrl.envs.geometry import distance_field
from pavrl.envs.oracle import oracle_bound, undominated
from pavrl.envs.radio import cell_tables, peb_from_fisher

TINY_MAPS = [
    """\
########
#1.....#
#..##..#
#2.#T..#
#..##..#
#3.....#
########
""",
    """\
#########
#1..#...#
#.#.#.#.#
#2#...#T#
#########
""",
    """\
#######
#1...2#
#.###.#
#..T..#
#######
""",
]


def brute_force_bound(grid_map, config, max_steps):
    """Fewest steps by enumerating every reachable configuration (agents may share cells)."""
    fisher = cell_tables(grid_map, config.radio).fisher.reshape(-1, 3)
    distances = [distance_field(grid_map.free, [s]).ravel() for s in grid_map.starts]
    for steps in range(1, max_steps + 1):
        reachable = [np.nonzero((d >= 0) & (d <= steps))[0] for d in distances]
        combos = np.array(list(itertools.product(*reachable)))
        total = torch.from_numpy(fisher[combos].sum(axis=1))
        if bool((peb_from_fisher(total, config.radio.max_peb_m) <= config.peb_threshold_m).any()):
            return steps
    return None


@pytest.mark.parametrize("text", TINY_MAPS)
@pytest.mark.parametrize("threshold", [0.6, 1.0, 2.0])
def test_oracle_equals_brute_force_on_tiny_maps(text, threshold):
    grid_map = parse_map(text)
    config = LocalizationConfig(peb_threshold_m=threshold, max_steps=40)
    bound = oracle_bound(grid_map, config)
    assert bound.steps == brute_force_bound(grid_map, config, 40)
    if bound.steps is not None:
        assert bound.peb_m <= threshold
        assert bound.achieved_steps is None or bound.achieved_steps >= bound.steps, "below a proven bound"


def test_undominated_keeps_exactly_the_psd_maximal_rows():
    rows = torch.tensor(
        [
            [1.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 1.0],
            [1.0, 0.0, 1.0],
            [0.5, 0.6, 0.8],
        ],
        dtype=torch.float64,
    )
    # [2,0,0] beats [1,0,0]; [1,0,1] beats [0,0,1]; its copy goes; [.5,.6,.8] is incomparable
    # with [1,0,1] and with [2,0,0] (the differences are indefinite).
    assert undominated(rows).tolist() == [1, 3, 5]


def test_paper_map_bound_is_tight_and_below_the_papers_trajectories(paper_map):
    bound = oracle_bound(paper_map)
    assert bound.steps == 22 and bound.tight
    assert bound.steps < 34  # the paper's final trajectories take 34 steps each


def test_a_search_too_large_gives_up_with_a_clear_error(paper_map, monkeypatch):
    from pavrl.envs import oracle

    monkeypatch.setattr(oracle, "MAX_PARTIAL_TEAMS", 100)
    with pytest.raises(oracle.OracleSearchTooLarge, match="more than 100 partial teams"):
        oracle.oracle_bound(paper_map)


def test_oracle_records_are_cached_per_map_layout_and_task(tmp_path, monkeypatch):
    from pavrl.envs import oracle

    cache = tmp_path / "oracle_cache.json"
    task = LocalizationConfig(max_steps=200)
    first = oracle.oracle_record("generated:16x16:3", task, cache)
    assert first["steps"] == oracle.oracle_bound(oracle.map_from_spec("generated:16x16:3"), task).steps
    assert first["tight"] == (first["achieved_steps"] == first["steps"])

    def no_search(*args, **kwargs):
        raise AssertionError("searched again")

    monkeypatch.setattr(oracle, "oracle_bound", no_search)
    assert oracle.oracle_record("generated:16x16:3", task, cache) == first  # read back
    with pytest.raises(AssertionError, match="searched again"):  # another task: another bound
        oracle.oracle_record(
            "generated:16x16:3", LocalizationConfig(max_steps=200, peb_threshold_m=2.0), cache
        )
    with pytest.raises(AssertionError, match="searched again"):  # another map
        oracle.oracle_record("generated:16x16:4", task, cache)
    cache.write_text("{not json")
    with pytest.raises(AssertionError, match="searched again"):  # a damaged cache is not trusted
        oracle.oracle_record("generated:16x16:3", task, cache)
    monkeypatch.undo()
    monkeypatch.setattr(oracle, "MAX_PARTIAL_TEAMS", 100)
    too_large = oracle.oracle_record("paper", LocalizationConfig(), tmp_path / "other.json")
    assert too_large["steps"] is None and "more than 100 partial teams" in too_large["note"]
