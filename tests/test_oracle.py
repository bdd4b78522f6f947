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
    # Zero rows are dominated by any nonzero one; of equal rows (all zero here) the first stays.
    assert undominated(torch.cat([torch.zeros(2, 3, dtype=torch.float64), rows])).tolist() == [3, 5, 7]
    assert undominated(torch.zeros(4, 3, dtype=torch.float64)).tolist() == [0]


def test_paper_map_bound_is_tight_and_below_the_papers_trajectories(paper_map):
    bound = oracle_bound(paper_map)
    assert bound.steps == 22 and bound.tight
    assert bound.steps < 34  # the paper's final trajectories take 34 steps each


def test_a_search_past_its_time_limit_stops_with_the_steps_it_proved(paper_map, monkeypatch):
    from pavrl.envs import oracle

    probes = []
    real = oracle.best_configuration

    def slow_after_probes(candidates, *args, **kwargs):
        probes.append(max(len(c) for c in candidates))
        if len(probes) > 5:  # as if the search were slow from the sixth probe on
            raise oracle.OracleTimeLimit
        return real(candidates, *args, **kwargs)

    monkeypatch.setattr(oracle, "best_configuration", slow_after_probes)
    with pytest.raises(oracle.OracleTimeLimit, match="more than 60 s") as stopped:
        oracle.oracle_bound(paper_map, time_limit_s=60)
    # Probes at steps 1, 2, 3, 4 and 5 found nothing: the bound is at least 6, and below 22.
    assert stopped.value.at_least == 6
    assert "fewer than 6 steps" in str(stopped.value)


def test_the_step_search_finds_what_a_scan_over_every_step_finds(paper_map):
    """Growing the steps by a quarter and bisecting gives the linear scan's answer."""
    from pavrl.envs import oracle

    least_peb = oracle.step_probe(paper_map, LocalizationConfig(), first=False)
    assert least_peb(21) is None and least_peb(22) is not None
    assert oracle.oracle_bound(paper_map).steps == 22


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
    # Rewards and observations do not change a bound: the record serves those tasks too.
    same_bound = LocalizationConfig(max_steps=200, snr_progress_weight=10, observe_visits=True)
    assert oracle.oracle_record("generated:16x16:3", same_bound, cache) == first
    with pytest.raises(AssertionError, match="searched again"):  # another task: another bound
        oracle.oracle_record(
            "generated:16x16:3", LocalizationConfig(max_steps=200, peb_threshold_m=2.0), cache
        )
    with pytest.raises(AssertionError, match="searched again"):  # another map
        oracle.oracle_record("generated:16x16:4", task, cache)
    # A cache written before keys named only the bound's options (the whole task) still serves.
    import hashlib
    import json

    earlier_repr = repr(task).replace(", observe_visits=False, new_cell_reward=0.0", "")
    assert "observe_visits" not in earlier_repr
    text = oracle.map_from_spec("generated:16x16:3").to_text() + earlier_repr
    legacy = tmp_path / "legacy.json"
    legacy.write_text(
        json.dumps({f"generated:16x16:3 {hashlib.sha1(text.encode()).hexdigest()[:16]}": first})
    )
    assert oracle.oracle_record("generated:16x16:3", task, legacy) == first
    cache.write_text("{not json")
    with pytest.raises(AssertionError, match="searched again"):  # a damaged cache is not trusted
        oracle.oracle_record("generated:16x16:3", task, cache)
    monkeypatch.undo()

    def stopped(*args, **kwargs):
        raise oracle.OracleTimeLimit("the exact search took more than 1 s", at_least=7)

    monkeypatch.setattr(oracle, "oracle_bound", stopped)
    other = tmp_path / "other.json"
    too_long = oracle.oracle_record("paper", LocalizationConfig(), other, time_limit_s=1)
    assert too_long["steps"] is None and too_long["at_least"] == 7
    assert "not computed: the exact search took more than 1 s" in too_long["note"]
    assert oracle.oracle_record("paper", LocalizationConfig(), other, time_limit_s=1) == too_long
    monkeypatch.setattr(oracle, "oracle_bound", no_search)
    with pytest.raises(AssertionError, match="searched again"):  # a longer limit searches again
        oracle.oracle_record("paper", LocalizationConfig(), other, time_limit_s=2)
