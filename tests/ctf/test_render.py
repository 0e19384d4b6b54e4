"""Pictures read traces only: plots and animations of real games, and physics untouched by drawing."""
import numpy as np
import pytest
from matplotlib import animation
from matplotlib.colors import same_color
from PIL import Image

from splash.ctf import CTFConfig
from splash.ctf.match import run_match
from splash.ctf.render import (TAGGED_COLOUR, agent_colours, animate_game, check_animation_path,
                               figure_to_rgb, mark_times, plot_game, save_plot)
from splash.ctf.trace import trace_events

CFG = CTFConfig(max_time=120.0)
BLUE, RED = ["heuristic:hard"] * 2, ["attacker:medium"] * 2


@pytest.fixture(scope="module")
def result():
    return run_match(CFG, BLUE, RED, n_games=2, seed=1, trace_game=0)


def test_recording_and_drawing_do_not_change_the_games(result, tmp_path):
    before = {k: v.copy() for k, v in result.trace.arrays.items()}
    save_plot(result.trace, str(tmp_path / "g.png"))
    plain = run_match(CFG, BLUE, RED, n_games=2, seed=1)
    for key in ("captures", "grabs", "tags", "winner", "end_time"):
        assert np.array_equal(getattr(plain, key), getattr(result, key)), key
    for k, v in before.items():
        assert np.array_equal(result.trace.arrays[k], v), k


def test_plot_draws_every_track_mark_and_event(result):
    trace = result.trace
    fig = plot_game(trace, n_marks=5)
    ax = fig.axes[0]
    marks = mark_times(trace, 0, 5)
    assert marks[0] == 0 and marks[-1] == trace.length(0) - 1
    # each agent: a free track, a tagged track, one marker per time mark
    colours = agent_colours(2)
    for agent, colour in enumerate(colours):
        mine = [ln for ln in ax.lines if same_color(ln.get_color(), colour)]
        assert len(mine) == 2 + len(marks), agent
    haloed = [ln for ln in ax.lines if ln.get_marker() == "o" and ln.get_markeredgecolor() == TAGGED_COLOUR]
    assert len(haloed) == int(trace.tagged[marks, 0].sum())
    assert len(ax.collections) == len(trace_events(trace))
    numbers = sorted({t.get_text() for t in ax.texts})
    assert numbers == [str(k) for k in range(len(marks))]
    caps = trace.captures[trace.length(0) - 1, 0]
    assert f"captures blue {caps[0]} : {caps[1]} red" in ax.get_title()


def test_saved_png_and_rgb_array_are_pictures(result, tmp_path):
    path = tmp_path / "sub" / "game.png"
    save_plot(result.trace, str(path))
    with Image.open(path) as img:
        assert img.format == "PNG" and img.size[0] > 800
    rgb = figure_to_rgb(plot_game(result.trace))
    assert rgb.dtype == np.uint8 and rgb.ndim == 3 and rgb.shape[2] == 3
    assert len(np.unique(rgb.reshape(-1, 3), axis=0)) > 10


def test_gif_animation_has_one_frame_per_interval(result, tmp_path):
    short = result.trace.select([0])
    path = tmp_path / "game.gif"
    assert short.length(0) == 1201                     # 120 s at 10 Hz, plus the reset snapshot
    frames = animate_game(short, str(path), seconds_per_frame=30.0, dpi=40)
    assert frames == 5                                 # at 0, 30, 60, 90 and 120 s
    with Image.open(path) as img:
        assert img.format == "GIF" and img.n_frames == frames


def test_animation_formats_are_checked_before_drawing(tmp_path):
    with pytest.raises(ValueError, match=r"\.gif or \.mp4"):
        check_animation_path(str(tmp_path / "game.avi"))
    assert check_animation_path("x.GIF") == ".gif"
    if animation.writers.is_available("ffmpeg"):
        assert check_animation_path("x.mp4") == ".mp4"
    else:
        with pytest.raises(ValueError, match="ffmpeg"):
            check_animation_path("x.mp4")


def test_other_team_sizes_and_the_heron_profile_draw_too(tmp_path):
    cfg = CTFConfig(profile="heron", team_size=3, max_time=15.0)
    res = run_match(cfg, ["heuristic:hard"] * 3, ["attacker:easy", "defender:easy", "random"],
                    n_games=2, seed=0, trace_game=1)
    fig = plot_game(res.trace, n_marks=3)
    tracks = [ln for ln in fig.axes[0].lines if ln.get_marker() in ("None", "") and ln.get_linestyle() == "-"]
    assert len(tracks) == 6 + 1          # one solid track per agent, plus the scrimmage line
    assert "heron" in fig.axes[0].get_title()
    assert animate_game(res.trace, str(tmp_path / "h.gif"), seconds_per_frame=5.0, dpi=30) == 4
