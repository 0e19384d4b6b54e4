"""Which option each blue agent holds, as a share of its live steps, over a match: what the RL probes
of BENCHMARKS.md (RL, session 8) report beside their wins (did a role split appear, which way did the
policy move), and for a policy file the mean entropy and top probability of its network's choice
(how much a PPO start from it explores). The match is `run_match`'s (the same games, seeds and
policies), stepped here so that each options-level policy's choice can be counted; other policies'
agents are left out.

Run: .venv/bin/python benchmarks/option_usage.py 'bc:policy.agent0.npz,bc:policy.agent1.npz'
         [--red heuristic:hard] [--games 32] [--seed 0] [--json]
"""
import argparse
import json

import numpy as np

from splash.ctf.actions import action_map, joint_actions
from splash.ctf.config import CTFConfig
from splash.ctf.game import CTFGame
from splash.ctf.match import outcome, side_specs, team_policies
from splash.options import OPTIONS, OptionLevelPolicy
from splash.runtime.policy import softmax


def option_usage(blue: str, red: str, games: int, seed: int) -> dict:
    cfg = CTFConfig(max_time=720.0, max_score=2, varied_start=True)
    game = CTFGame(cfg, n_games=games, seed=seed)
    policies = (team_policies(cfg, 0, side_specs(blue, cfg.team_size), games, seed)
                + team_policies(cfg, 1, side_specs(red, cfg.team_size, "red"), games, seed))
    table = action_map(cfg)
    counts = np.zeros((cfg.team_size, len(OPTIONS)))
    entropy, top = np.zeros(cfg.team_size), np.zeros(cfg.team_size)
    while not game.done.all():
        live = ~game.done
        raw = game.observe(normalized=False)
        game.step(joint_actions(table, [p.act(raw[:, i]) for i, p in enumerate(policies)]))
        for k, p in enumerate(policies[:cfg.team_size]):
            if isinstance(p, OptionLevelPolicy):
                np.add.at(counts[k], p.last_option[live], 1)
            model = getattr(getattr(p, "chooser", None), "model", None)
            if model is not None:
                probs = softmax(model.forward(model.normalize(raw[live, k])))
                entropy[k] += float(-(probs * np.log(probs + 1e-12)).sum())
                top[k] += float(probs.max(axis=1).sum())
    won = outcome(game.winner, game.captures)
    steps = np.maximum(counts.sum(axis=1), 1)
    shares = counts / steps[:, None]
    return {"blue": blue, "red": red, "games": games, "seed": seed,
            "entropy_nats": [round(float(e), 3) for e in entropy / steps],
            "top_probability": [round(float(t), 3) for t in top / steps],
            "wins": int((won == 0).sum()), "losses": int((won == 1).sum()), "draws": int((won == -1).sum()),
            "shares": [{o: round(float(v), 3) for o, v in zip(OPTIONS, row)} for row in shares]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("blue", help="blue team spec: one for the team or one per agent, comma-separated")
    ap.add_argument("--red", default="heuristic:hard")
    ap.add_argument("--games", type=int, default=32)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    try:
        r = option_usage(args.blue, args.red, args.games, args.seed)
    except ValueError as exc:
        ap.error(str(exc))
    if args.json:
        print(json.dumps(r))
        return
    print(f"{r['blue']} vs {r['red']}: {r['games']} games, seed {r['seed']}, "
          f"W / L / D {r['wins']} / {r['losses']} / {r['draws']}")
    for k, row in enumerate(r["shares"]):
        if not any(row.values()):
            print(f"  agent {k}: not an options-level policy")
            continue
        print(f"  agent {k}: " + "  ".join(f"{o} {v:.2f}" for o, v in row.items())
              + f"; choice entropy {r['entropy_nats'][k]:.2f} nats (uniform {np.log(len(OPTIONS)):.2f}), "
                f"top probability {r['top_probability'][k]:.2f}")


if __name__ == "__main__":
    main()
