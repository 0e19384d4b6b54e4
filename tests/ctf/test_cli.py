"""`splash sim play` and `splash sim plot` through the real root program."""
import json
import os
import subprocess
import sys

import pytest
from click.testing import CliRunner
from PIL import Image

from splash.cli import main
from splash.ctf import CTFConfig
from splash.ctf.match import run_match
from splash.ctf.trace import Trace

SHORT = ["--max-time", "30", "--no-progress"]


def _play(*args):
    return CliRunner().invoke(main, ["sim", "play", *args])


def test_json_is_the_match_summary():
    res = _play("--blue", "heuristic:hard", "--red", "attacker:easy,defender:easy", "--games", "3",
                "--seed", "2", "--json", *SHORT)
    assert res.exit_code == 0, res.output
    got = json.loads(res.stdout)
    direct = run_match(CTFConfig(max_time=30.0), ["heuristic:hard"] * 2,
                       ["attacker:easy", "defender:easy"], n_games=3, seed=2).summary()
    assert got == direct
    assert set(got) == {"games", "wins", "losses", "draws", "blue", "red", "settings"}
    assert got["games"] == 3
    for team in ("blue", "red"):
        assert set(got[team]) == {"policies", "captures", "grabs", "tags"}
    assert got["red"]["policies"] == ["attacker:easy", "defender:easy"]
    assert got["settings"]["max_time"] == 30.0 and got["settings"]["seed"] == 2


def test_table_lists_both_teams_and_draws():
    res = _play("--games", "2", *SHORT)
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    assert lines[1].split()[:5] == ["team", "wins", "captures", "grabs", "tags"]
    assert lines[2].startswith("blue") and lines[3].startswith("red") and lines[4].startswith("draws")


@pytest.mark.parametrize("args, words", [
    (["--red", "attacker:easy,defender:brutal"], ["--red", "'defender:brutal'"]),
    (["--blue", "heuristic:hard,noop,noop"], ["--blue", "3 policies"]),
    (["--blue", "wizard"], ["--blue", "'wizard'"]),
    (["--animate", "game.avi"], ["--animate", ".gif or .mp4"]),
    (["--plot", "game.xyz"], ["--plot", "'xyz'", "png"]),
    (["--profile", "pyq2025"], ["--profile"]),
    (["--seed", "-1"], ["--seed"]),
])
def test_bad_options_are_click_errors_naming_the_entry(args, words):
    res = _play(*args, *SHORT)
    assert res.exit_code == 2
    for word in words:
        assert word in res.output


def test_plot_trace_and_replot(tmp_path):
    png, npz, again = tmp_path / "g.png", tmp_path / "g.npz", tmp_path / "again.png"
    res = _play("--plot", str(png), "--save-trace", str(npz), "--json", *SHORT)
    assert res.exit_code == 0, res.output
    json.loads(res.stdout)                       # "wrote ..." lines went to stderr
    assert png.stat().st_size > 10_000
    assert Trace.load(str(npz)).n_steps == 301
    res = CliRunner().invoke(main, ["sim", "plot", str(npz), str(again)])
    assert res.exit_code == 0, res.output
    assert again.stat().st_size > 10_000


def test_animate_writes_a_gif_of_game_0(tmp_path):
    gif = tmp_path / "game.gif"
    res = _play("--animate", str(gif), "--max-time", "12", "--no-progress")
    assert res.exit_code == 0, res.output
    with Image.open(gif) as img:
        assert img.n_frames == 7          # one frame per 2 s of game time, 0..12 s


@pytest.mark.parametrize("value", ["nan", "inf", "1e308"])
def test_a_max_time_the_clock_cannot_count_is_a_usage_error(value):
    res = _play("--max-time", value, "--no-progress")
    assert res.exit_code == 2 and "CTFConfig.max_time" in res.output


def test_an_output_in_a_folder_that_cannot_be_made_is_refused_before_the_match(tmp_path):
    blocker = tmp_path / "plain_file"
    blocker.write_text("not a folder")
    for option, name in (("--save-trace", "g.npz"), ("--plot", "g.png")):
        res = _play(option, str(blocker / "sub" / name), *SHORT)
        assert res.exit_code == 2 and option in res.output and "not a folder" in res.output
    res = _play("--save-trace", str(tmp_path / "new" / "g.npz"), *SHORT)
    assert res.exit_code == 0 and Trace.load(str(tmp_path / "new" / "g.npz")).n_steps == 301
    res = CliRunner().invoke(main, ["sim", "plot", str(tmp_path / "new" / "g.npz"), str(blocker / "g.png")])
    assert res.exit_code == 2 and "OUT" in res.output and "not a folder" in res.output


def test_plot_of_a_bad_trace_file_names_it(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    res = CliRunner().invoke(main, ["sim", "plot", str(bad), str(tmp_path / "x.png")])
    assert res.exit_code != 0 and "bad.npz" in res.output


def test_help_explains_the_options():
    res = CliRunner().invoke(main, ["sim", "play", "--help"])
    assert res.exit_code == 0
    for opt in ("--blue", "--red", "--games", "--max-time", "--max-score", "--profile", "--plot",
                "--animate", "--json"):
        assert opt in res.output


@pytest.mark.slow
def test_installed_program_prints_one_json_object_and_progress_on_stderr(tmp_path):
    exe = os.path.join(os.path.dirname(sys.executable), "splash")
    proc = subprocess.run([exe, "sim", "play", "--games", "2", "--max-time", "20", "--json"],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["games"] == 2
    assert len(proc.stdout.strip().splitlines()) == 1


@pytest.mark.slow
def test_headless_play_gives_the_section_6_4_attacker_defender_score():
    """ctf.md §6.4: 2x attacker-easy vs 2x defender-easy, 600 s, seed 0, headless: 2:0 on the original."""
    res = _play("--blue", "attacker:easy", "--red", "defender:easy", "--max-time", "600",
                "--max-score", "100", "--seed", "0", "--json", "--no-progress")
    assert res.exit_code == 0, res.output
    got = json.loads(res.stdout)
    assert (got["blue"]["captures"], got["red"]["captures"]) == (2, 0)
    assert got["wins"] == 1


def test_rendered_physics_is_the_render_mode_stepping():
    """--rendered-physics only changes the stepping (3 updates of 1/30 s per 0.1 s step)."""
    res = _play("--blue", "attacker:easy", "--red", "defender:easy", "--max-time", "2", "--seed", "0",
                "--rendered-physics", "--json", "--no-progress")
    assert res.exit_code == 0, res.output
    settings = json.loads(res.stdout)["settings"]
    assert settings["tau"] == pytest.approx(1.0 / 30.0) and settings["sim_speedup"] == 3
