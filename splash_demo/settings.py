"""What `splash demo` runs and at what size: the six steps' folder names and titles, the opponents the
steps share, and the presets (``Scale``). The pipeline, the report page and the command all read them
here, so a step's name is written once."""
from dataclasses import dataclass
from typing import Optional, Tuple

STEPS = ("1_demos", "2_bc", "3_reward", "4_rl", "5_game", "6_field")
TITLES = {"1_demos": "demonstrations", "2_bc": "behavioural cloning", "3_reward": "SPLASH and D-REX rewards",
          "4_rl": "RL on the SPLASH reward", "5_game": "simulated MOOS game",
          "6_field": "field tools on the game's logs"}
RL_JUDGE = "heuristic:hard"   # the RL policy flies in the game when it beats options-BC against this one
RED = "heuristic:easy"   # the demonstrations' opponent, the BC evaluation's and the MOOS game's red


@dataclass(frozen=True)
class Scale:
    """How big each step is; ``small`` is the ten-minute default, ``paper`` the paper's sizes."""

    demos: int                    # demonstrations generated (ignored with --demos)
    bc_epochs: int                # splash.md §4: 10
    eval_games: int               # BC evaluation games per kind and opponent
    opponents: Tuple[str, ...]    # BC evaluation opponents
    reward_preset: str            # `splash reward experiment --preset`
    reward_games: Optional[int]   # rollouts per training bin (None: the preset's)
    reward_unseen: Optional[int]  # rollouts per unseen bin (None: the preset's)
    game_duration: float          # MOOS game time, s
    warp: float                   # MOOS time warp
    game_time: Optional[float] = None  # demonstrations', BC evaluation's and rollouts' game length (None: theirs)
    rl_preset: str = "small"      # `splash rl experiment --preset`: the RL run's size (step 4)
    rl_eval_games: int = 50       # games of RL and of options-BC vs RL_JUDGE that decide who flies


SCALES = {
    # warp 5: the highest at which the MOOS apps kept their tick rates on a loaded 2-core machine
    # (BENCHMARKS.md, the simulated MOOS game); at warp 10 they fell to half rate and the game changed
    "small": Scale(20, 3, 50, (RED,), "small", None, None, 300.0, 5.0),
    "paper": Scale(50, 10, 100, ("heuristic:easy", "heuristic:medium", "heuristic:hard"), "paper", None, None,
                   600.0, 5.0, rl_preset="paper", rl_eval_games=100),
    # CI only: seconds per step, numbers without meaning
    "tiny": Scale(3, 1, 3, (RED,), "small", 3, 2, 30.0, 10.0, game_time=30.0, rl_preset="tiny", rl_eval_games=2),
}
