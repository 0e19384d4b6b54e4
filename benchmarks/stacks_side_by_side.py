"""The same games on both MOOS stacks: `splash mission game --stack real` and `--stack python`.

For each seed, one game on the real MOOS-IvP stack (pAntler, the real apps and managers, in a private
network namespace) and one on our Python stand-ins, same policies, warp, game time and start poses.
Prints per team and game the grabs, tags and captures the managers posted on each stack, whether
the winner agrees, the field tools' counts from each game's logs against those (they must be
equal), and the CPU seconds per MOOS second of each stack (every process of the game, start-up
and shutdown included, over the game's whole MOOS span: wall x warp).

    python benchmarks/stacks_side_by_side.py --seeds 0 1 2 --warp 4 --duration 300 --logdir /tmp/sbs
"""
import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

TEAMS = ("blue", "red")
KEYS = ("grabs", "tags", "captures")


def play(stack: str, args, seed: int) -> dict:
    logdir = os.path.join(args.logdir, "%s_s%d" % (stack, seed))
    cmd = [sys.executable, "-m", "splash.cli", "mission", "game", "--stack", stack, "--blue", args.blue,
           "--red", args.red, "--warp", str(args.warp), "--duration", str(args.duration), "--seed", str(seed),
           "--logdir", logdir, "--json"] + (["--netns"] if stack == "real" else [])
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=args.duration / args.warp + 400)
    if run.returncode != 0:
        raise RuntimeError("%s seed %d: %s" % (stack, seed, run.stderr[-2000:]))
    return json.loads(run.stdout)


def field_counts(result: dict) -> dict:
    """`splash field events --json` on the game's log directories: the counts the field tools read."""
    dirs = list(result["logdirs"].values())
    run = subprocess.run([sys.executable, "-m", "splash.cli", "field", "events", "--json"] + dirs,
                         capture_output=True, text=True, timeout=600)
    if run.returncode != 0:
        raise RuntimeError("field events: %s" % run.stderr[-2000:])
    out = json.loads(run.stdout)
    counts = {team: {k: out[k][team] for k in KEYS} for team in TEAMS}
    counts["boundary_tags"] = out["boundary_tags"]
    counts["interventions"] = out["interventions"]
    return counts


def winner(score: dict) -> int:
    b, r = score["blue"]["captures"], score["red"]["captures"]
    return (b > r) - (r > b)


def cpu_per_moos_s(result: dict) -> float:
    return result["cpu_s"] / (result["wall_s"] * result["warp"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--blue", default="heuristic:hard")
    ap.add_argument("--red", default="heuristic:medium")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--warp", type=float, default=4.0)
    ap.add_argument("--duration", type=float, default=300.0)
    ap.add_argument("--logdir", default="/tmp/stacks_side_by_side")
    args = ap.parse_args()
    rows = []
    for seed in args.seeds:
        games = {}
        for stack in ("real", "python"):
            load = os.getloadavg()[0]
            games[stack] = play(stack, args, seed)
            games[stack]["field"] = field_counts(games[stack])
            games[stack]["load"] = load
            g = games[stack]
            print("seed %d %-6s %s  field %s  wall %.1f s cpu %.1f s  %.3f cpu s / MOOS s  load %.1f" % (
                seed, stack, json.dumps({t: g[t] for t in TEAMS}), json.dumps({t: g["field"][t] for t in TEAMS}),
                g["wall_s"], g["cpu_s"], cpu_per_moos_s(g), load), flush=True)
        rows.append((seed, games))
        with open(os.path.join(args.logdir, "results.json"), "w") as f:  # the raw results, for a later look
            json.dump([{"seed": k, **g} for k, g in rows], f, indent=1)
    print()
    print("| seed | team | grabs real / python | tags real / python | captures real / python | field tools = managers "
          "(real, python) |")
    print("| --- | --- | --- | --- | --- | --- |")
    for seed, games in rows:
        for team in TEAMS:
            real, py = games["real"][team], games["python"][team]
            same = [all(games[s]["field"][team][k] == games[s][team][k] for k in KEYS) for s in ("real", "python")]
            print("| %d | %s | %d / %d | %d / %d | %d / %d | %s, %s |" % (
                seed, team, real["grabs"], py["grabs"], real["tags"], py["tags"], real["captures"], py["captures"],
                "yes" if same[0] else "NO", "yes" if same[1] else "NO"))
    for key in KEYS:
        diff = [abs(g["real"][t][key] - g["python"][t][key]) for _, g in rows for t in TEAMS]
        mean = {s: np.mean([g[s][t][key] for _, g in rows for t in TEAMS]) for s in ("real", "python")}
        print("%-8s mean real %.2f python %.2f  mean |diff| %.2f per team-game" % (key, mean["real"], mean["python"],
                                                                                  np.mean(diff)))
    same = sum(winner(g["real"]) == winner(g["python"]) for _, g in rows)
    print("winner agrees in %d of %d games" % (same, len(rows)))
    for stack in ("real", "python"):
        per = [cpu_per_moos_s(g[stack]) for _, g in rows]
        print("%-6s cpu s per MOOS s %.3f (games %s), wall per game %.1f s, cpu %.1f s" % (
            stack, np.mean(per), ", ".join("%.3f" % p for p in per), np.mean([g[stack]["wall_s"] for _, g in rows]),
            np.mean([g[stack]["cpu_s"] for _, g in rows])))
    print("warp %g, %g s games, %s vs %s, %s" % (args.warp, args.duration, args.blue, args.red,
                                                time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())))


if __name__ == "__main__":
    main()
