import numpy as np

from pavrl.envs import parallel_env
from pavrl.envs.render import GATE_RGB, OBSTACLE_RGB, TARGET_RGB, render_ansi, render_rgb
from pavrl.envs.show import main as show_main


def test_rgb_colours_follow_the_paper(paper_map):
    px = 4
    img = render_rgb(paper_map, cell_px=px)
    assert img.shape == (25 * px, 37 * px, 3) and img.dtype == np.uint8

    def cell(x, y):
        return tuple(img[(24 - y) * px + px // 2, x * px + px // 2])

    assert cell(0, 0) == OBSTACLE_RGB
    assert cell(26, 15) == GATE_RGB
    assert cell(*paper_map.target) == TARGET_RGB
    assert cell(15, 20) == (170, 170, 170)


def test_pettingzoo_renders_agents_and_trails():
    env = parallel_env("paper", render_mode="rgb_array")
    env.reset(seed=0)
    before = env.render()
    env.step({a: 3 for a in env.agents})
    after = env.render()
    assert before.shape == after.shape and not np.array_equal(before, after)
    text = parallel_env("paper", render_mode="ansi")
    text.reset(seed=0)
    screen = text.render()
    rows = screen.splitlines()
    assert len(rows) == 25 and all(len(r) == 37 for r in rows)
    assert rows[24 - 20][10] == "1" and rows[24 - 12][30] == "T"


def test_ansi_shows_agents_where_they_are(paper_map):
    rows = render_ansi(paper_map, np.array([[1, 1], [2, 1], [3, 1], [4, 1]])).splitlines()
    assert rows[23][1:5] == "1234"
    assert rows[24 - 20][10] == "."


def test_show_cli_writes_png_and_reports(tmp_path, capsys):
    out = tmp_path / "scenario.png"
    assert show_main(["--map", "paper", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    printed = capsys.readouterr().out
    assert "steps, final PEB" in printed and "success" in printed


def test_show_cli_rejects_bad_arguments(tmp_path, capsys):
    import pytest

    with pytest.raises(SystemExit):
        show_main(["--map", "no_such_map", "--out", str(tmp_path / "x.png")])
    assert "map file not found" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        show_main(["--out", str(tmp_path / "missing" / "x.png")])
    assert "does not exist" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        show_main(["--map", "generated:axb:1"])
