"""Does a learned reward rank team plans as the true score does? Fixed team plans (one option per agent,
e.g. attack + guard) and policy files play the RL games vs an opponent; per plan: W / L / D, mean score,
and each reward file's mean state reward per decision (the team's mean R, as the RL learner is paid
it, unstandardized). A reward an RL run can climb should put the plans that win above those that lose.

Policy files choose every decision (1 s, the RL policies' hold). Run:
  .venv/bin/python benchmarks/reward_team_plans.py --reward splash=SPLASH.npz --reward drex=DREX.npz \
      [--policy bc=options_bc.npz] [--games 64] [--opponent heuristic:hard] [--seed 5]
"""
import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

PLANS = ("attack,guard", "flank,guard", "attack,tag", "flank,tag", "attack,attack", "guard,guard")


def play(cfg, chooser, rewards: dict, games: int, opponent: str, seed: int) -> dict:
    """Each game's first run to its end: outcome and the rewards' mean per decision."""
    from splash.rl.games import OptionGames

    g = OptionGames(cfg, [opponent], games, 10, seed)
    sums = {k: np.zeros(games) for k in rewards}
    decisions, result = np.zeros(games), np.full((games, 2), -1)
    while (result[:, 0] < 0).any():
        live = result[:, 0] < 0
        d = g.decide(chooser(g.obs))
        for k, r in rewards.items():
            sums[k][live] += r.raw(d.final_obs).reshape(games, -1)[:, 0][live]
        decisions[live] += 1
        ended = live & d.done
        result[ended] = d.captures[ended]
    score = result[:, 0] - result[:, 1]
    return {"wins": int((score > 0).sum()), "losses": int((score < 0).sum()), "draws": int((score == 0).sum()),
            "mean_score": float(score.mean()), **{k: float(np.mean(v / decisions)) for k, v in sums.items()}}


def named_file(text: str) -> tuple:
    """``NAME=FILE`` -> (name, file), the file existing."""
    name, sep, path = text.partition("=")
    if not sep or not name or not os.path.isfile(path):
        raise argparse.ArgumentTypeError(f"{text!r}: expected NAME=FILE with an existing file")
    return name, path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reward", action="append", required=True, metavar="NAME=FILE", type=named_file)
    ap.add_argument("--policy", action="append", default=[], metavar="NAME=FILE", type=named_file)
    ap.add_argument("--games", type=int, default=64)
    ap.add_argument("--opponent", default="heuristic:hard")
    ap.add_argument("--seed", type=int, default=5)
    args = ap.parse_args()

    from splash.ctf.config import CTFConfig
    from splash.options import OPTION_INDEX
    from splash.rl.reward import LearnedReward
    from splash.runtime import load_model
    from splash.runtime.policy import choose

    cfg = CTFConfig(profile="splash2024", team_size=2, max_time=720.0, max_score=2, varied_start=True)
    rewards = {n: LearnedReward(f, cfg, credit="team") for n, f in args.reward}
    choosers = {}
    for name, path in args.policy:
        m = load_model(path, kind="options_policy")
        choosers[name] = (lambda m: lambda obs: choose(m.forward(m.normalize(obs))))(m)
    for plan in PLANS:
        picks = [OPTION_INDEX[o] for o in plan.split(",")]
        choosers[plan] = (lambda picks: lambda obs: np.tile(picks, len(obs) // len(picks)))(picks)
    names = list(rewards)
    print(f"{args.games} games each vs {args.opponent}, seed {args.seed}; reward columns: mean team R per decision")
    print("| plan | W / L / D | mean score | " + " | ".join(names) + " |")
    print("|---|---|---|" + "---|" * len(names))
    for name, chooser in choosers.items():
        r = play(cfg, chooser, rewards, args.games, args.opponent, args.seed)
        print(f"| {name} | {r['wins']} / {r['losses']} / {r['draws']} | {r['mean_score']:+.2f} | "
              + " | ".join(f"{r[n]:+.3f}" for n in names) + " |", flush=True)


if __name__ == "__main__":
    main()
