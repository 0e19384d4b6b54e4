"""Capture-the-flag array simulator: N independent 2024-IRL-style games stepped at once with numpy.

Agent order in every array is blue agents then red agents (team 0 = blue, team 1 = red); positions
are in the field frame (x east in [0, W], y north in [0, H]).
"""
from splash.ctf.actions import ACTION_MAP, N_ACTIONS, NOOP, action_map, actions_to_commands
from splash.ctf.config import PROFILES, CTFConfig
from splash.ctf.game import CTFGame

__all__ = ["ACTION_MAP", "NOOP", "N_ACTIONS", "PROFILES", "CTFConfig", "CTFGame", "action_map",
           "actions_to_commands"]
