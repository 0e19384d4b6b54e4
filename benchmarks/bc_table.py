"""The BC result table of README / BENCHMARKS: policy files x opponents x profiles, 100 games each.

Each cell is `splash bc eval FILE --games N --opponent OPP --seed S --profile P` (varied start, the
demonstrations' 720 s and max 2 captures); rows print as they finish, as Markdown, and with
``--jsonl`` each evaluation's summary is appended to a file as one JSON line.

    python benchmarks/bc_table.py options=options_bc.npz vanilla=vanilla_bc.npz \\
        [--opponents heuristic:easy,heuristic:medium,heuristic:hard] [--profiles splash2024,heron]
"""
import argparse
import json
import time

from splash.bc.evaluate import evaluate_bc


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("policies", nargs="+", metavar="NAME=FILE")
    ap.add_argument("--opponents", default="heuristic:easy,heuristic:medium,heuristic:hard")
    ap.add_argument("--profiles", default="splash2024,heron")
    ap.add_argument("--games", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sample", action="store_true", help="draw from the policy's distribution")
    ap.add_argument("--jsonl", help="append each summary to this file")
    args = ap.parse_args()
    pairs = [p.split("=", 1) for p in args.policies]
    print("| policy | profile | opponent | games | wins | losses | draws | mean score | seed | choice | s |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |", flush=True)
    for profile in args.profiles.split(","):
        for opponent in args.opponents.split(","):
            for name, path in pairs:
                t0 = time.perf_counter()
                s = evaluate_bc(path, games=args.games, opponent=opponent, seed=args.seed, profile=profile,
                                sample=args.sample).summary()
                spent = time.perf_counter() - t0
                print(f"| {name} | {profile} | {opponent} | {s['games']} | {s['wins']} | {s['losses']} | "
                      f"{s['draws']} | {s['mean_score']:.2f} | {s['seed']} | {s['choice']} | {spent:.0f} |",
                      flush=True)
                if args.jsonl:
                    with open(args.jsonl, "a") as fh:
                        fh.write(json.dumps(dict(s, name=name, seconds=spent)) + "\n")


if __name__ == "__main__":
    main()
