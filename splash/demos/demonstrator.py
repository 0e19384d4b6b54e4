"""The scripted demonstrator: a rule-based options-level player, a STAND-IN for the paper's human.

No human demonstrator is available here, so this plays the blue team the way the paper describes its
human playing (splash.md §3, paper §V-A): one defender that guards and tags, one attacker that flanks,
attacks, avoids and retreats. It is deliberately imperfect, like a person at a keyboard:

* reaction delay: a new option is taken only once the situation has called for it for a reaction
  time drawn uniformly from REACTION_STEPS (0.4-1.5 s at 10 Hz) - until then the old key stays held;
* poor choices: at each decision point (every DECISION_STEPS) with probability MISTAKE_RATE it
  presses a uniformly random wrong option and keeps it for MISTAKE_HOLD_STEPS.

All games of a batch are decided at once with masks; the per-game state is the held option, the
pending one and the timers. Roles come from what each agent observes, not from its slot: the agent
nearest its own flag defends (unless it carries the opponent's flag), the others attack. A role by
slot index would be invisible to BC, which sees only the observation and pools both agents: it
could not tell which role a state asked for (measured: options-BC swapped and doubled roles, 89/100).
"""
from typing import Optional

import numpy as np

from splash.ctf.config import CTFConfig
from splash.ctf.observation import obs_index
from splash.options.geometry import OPTION_INDEX, OPTIONS, OptionView
from splash.options.policy import OptionLevelPolicy

NAME = "scripted demonstrator (stand-in for the human demonstrator)"
REACTION_STEPS = (4, 15)        # reaction delay, steps (inclusive range)
DECISION_STEPS = 10             # how often a poor choice may be made, steps
MISTAKE_RATE = 0.05             # probability of a poor choice at each decision point
MISTAKE_HOLD_STEPS = (20, 60)   # how long a poor choice is kept, steps
AVOID_RANGE = 12.0              # attacker: an able defender this close makes it avoid (m)
ATTACK_RANGE = 35.0             # attacker: this close to the flag it stops flanking and attacks (m)
FLAG_CLEAR = 22.0               # attacker: waits while an opponent is this close to the flag (m)

_O = OPTION_INDEX


def defender_choice(v: OptionView) -> np.ndarray:
    """Tag an untagged intruder when there is one, else guard."""
    intruder = ((~v.opp_tagged) & (~v.opp_on_side)).any(0)
    return np.where(intruder, _O["tag"], _O["guard"])


def attacker_choice(v: OptionView) -> np.ndarray:
    """Carrying the flag: retreat. On the own side: flank. Across: avoid an able defender that is
    close; near the flag, wait (no-op) while any opponent - tagged ones untag there - is within
    FLAG_CLEAR m of it, else attack; farther out keep flanking."""
    dist_flag = np.hypot(*v.opp_home)
    threatened = ((~v.opp_tagged) & v.opp_on_side & (v.opp_d < AVOID_RANGE)).any(0)
    gap = np.hypot(v.opp[0] - v.opp_home[0], v.opp[1] - v.opp_home[1])
    crowded = (v.opp_on_side & (gap < FLAG_CLEAR)).any(0)
    near = dist_flag < ATTACK_RANGE
    across = np.where(near, np.where(crowded, _O["noop"], _O["attack"]), _O["flank"])
    across = np.where(threatened, _O["avoid"], across)
    return np.where(v.has_flag, _O["retreat"], np.where(v.on_side, _O["flank"], across))


def defends(cfg: CTFConfig, raw: np.ndarray) -> np.ndarray:
    """(G,) whether this agent is its team's defender: it does not carry the flag and no teammate
    that does not carry it either is nearer the own flag (distances from the agent's observation)."""
    ix = obs_index(cfg.team_size)
    r = np.asarray(raw, dtype=float)
    hb = np.radians(r[:, ix["own_home_bearing"]])
    hx, hy = r[:, ix["own_home_distance"]] * np.cos(hb), r[:, ix["own_home_distance"]] * np.sin(hb)
    mine = np.hypot(hx, hy)
    nearest = r[:, ix["has_flag"]] == 0
    for k in range(cfg.team_size - 1):
        tb = np.radians(r[:, ix[f"teammate_{k}_bearing"]])
        td = r[:, ix[f"teammate_{k}_distance"]]
        theirs = np.hypot(hx - td * np.cos(tb), hy - td * np.sin(tb))
        free = r[:, ix[f"teammate_{k}_has_flag"]] == 0
        nearest &= ~(free & (theirs < mine))
    return nearest


class ScriptedDemonstrator:
    """Chooser (``OptionLevelPolicy``) for one blue agent slot in ``n_games`` games; see module doc."""

    def __init__(self, cfg: CTFConfig, agent: int, n_games: int, seed: int = 0):
        self.cfg, self.agent, self.n_games = cfg, agent, n_games
        self.rng = np.random.default_rng(seed)
        self.held = np.full(n_games, -1, dtype=np.intp)
        self.pending = np.full(n_games, -1, dtype=np.intp)
        self.wait = np.zeros(n_games, dtype=np.int64)       # steps until the pending option is taken
        self.mistake = np.zeros(n_games, dtype=np.int64)    # steps a poor choice is still kept
        self.clock = np.zeros(n_games, dtype=np.int64)

    def reset(self, games: Optional[np.ndarray] = None) -> None:
        sel = slice(None) if games is None else games
        self.held[sel], self.pending[sel] = -1, -1
        self.wait[sel], self.mistake[sel], self.clock[sel] = 0, 0, 0

    def __call__(self, raw_obs: np.ndarray, norm_obs: np.ndarray) -> np.ndarray:
        view = OptionView(self.cfg, raw_obs)
        want = np.where(defends(self.cfg, raw_obs), defender_choice(view), attacker_choice(view)).astype(np.intp)
        n = self.n_games
        lo, hi = REACTION_STEPS
        start = self.held < 0                               # the first key is pressed at once
        self.held[start] = want[start]
        changed = (want != self.pending) & (want != self.held)
        self.pending[changed] = want[changed]
        self.wait[changed] = self.rng.integers(lo, hi + 1, int(changed.sum()))
        self.pending[want == self.held] = -1
        self.wait -= 1
        react = (self.pending >= 0) & (self.wait <= 0) & (self.mistake <= 0)
        self.held[react] = self.pending[react]
        self.pending[react] = -1
        # poor choices: a random wrong key, held for a while
        self.mistake -= 1
        decide = (self.clock % DECISION_STEPS == 0) & (self.mistake <= 0)
        slip = decide & (self.rng.random(n) < MISTAKE_RATE)
        if slip.any():
            k = int(slip.sum())
            wrong = (want[slip] + self.rng.integers(1, len(OPTIONS), k)) % len(OPTIONS)
            self.held[slip] = wrong
            self.mistake[slip] = self.rng.integers(MISTAKE_HOLD_STEPS[0], MISTAKE_HOLD_STEPS[1] + 1, k)
        self.clock += 1
        return self.held.copy()


def demonstrator_policy(cfg: CTFConfig, agent: int, n_games: int, seed: int = 0) -> OptionLevelPolicy:
    """The ``demonstrator`` spec: an `OptionLevelPolicy` driven by `ScriptedDemonstrator`."""
    if cfg.team_of[agent] != 0:
        raise ValueError("the scripted demonstrator plays blue (agents 0..team_size-1)")
    return OptionLevelPolicy(ScriptedDemonstrator(cfg, agent, n_games, seed), cfg, n_games, agent)


def demonstrator_spec(mode: str, cfg: CTFConfig, agent: int, n_games: int, seed: int) -> OptionLevelPolicy:
    """The ``demonstrator`` spec (a ``splash.policies`` entry point of splash.ctf.policy); takes no argument."""
    if mode:
        raise ValueError(f"policy spec 'demonstrator:{mode}': the demonstrator takes no argument")
    return demonstrator_policy(cfg, agent, n_games, seed)


demonstrator_spec.form = "demonstrator"
