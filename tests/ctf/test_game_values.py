"""Engine details the mutation check found untested (issue 15): the 2024 relative-bearing fold, the
varied start's per-agent headings, and the reset's error for a bad game selection."""
import numpy as np
import pytest

from splash.ctf import CTFConfig, CTFGame
from splash.ctf.game import _relative_bearing_2024


def test_2024_relative_bearing_folds_everything_above_180_degrees():
    south, east = np.array([0.0, -1.0]), np.array([1.0, 0.0])
    # compass 180 − heading −0.5 = 180.5 -> −179.5 (a left turn); exactly 180 stays 180 (a right turn)
    assert _relative_bearing_2024(south, np.array(-0.5)) == pytest.approx(-179.5)
    assert _relative_bearing_2024(south, np.array(0.0)) == 180.0
    assert _relative_bearing_2024(east, np.array(-100.0)) == pytest.approx(-170.0)   # 190 -> −170


def test_varied_start_turns_each_agent_by_its_own_draw_within_45_degrees():
    game = CTFGame(CTFConfig(team_size=3), n_games=50, seed=3)
    game.reset(varied=True)
    turn = (game.heading - np.where(np.arange(6) < 3, -90.0, 90.0) + 180.0) % 360.0 - 180.0
    assert np.abs(turn).max() <= 45.0
    assert np.unique(np.round(turn, 9)).size == turn.size   # one draw per agent and game


def test_reset_names_a_bad_game_selection():
    game = CTFGame(CTFConfig(team_size=1), n_games=2)
    with pytest.raises(TypeError, match="games must be a bool mask or integer indices, got float64"):
        game.reset(games=np.array([0.5]))
