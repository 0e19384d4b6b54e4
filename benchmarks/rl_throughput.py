"""How much of an RL run's time the learner takes: the simulator's agent-steps/s stepping the options
games alone (options drawn at random each decision, red the default easy/medium/hard mix) against the
rate of a PPO run on the same games (rollouts with the actor in the loop, the reward file evaluated,
PPO's updates), in the same process, one torch / BLAS thread. CPU seconds are given beside wall
seconds: on the shared machine the wall rate moves with the others' load, the CPU rate much less.

Run: .venv/bin/python benchmarks/rl_throughput.py [--preset paper] [--updates 3] [--reward FILE|score] [--init bc:FILE]
"""
import argparse
import os
import tempfile
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402


def _clock():
    return time.perf_counter(), time.process_time()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="paper", help="the `splash rl experiment` preset whose settings to use")
    ap.add_argument("--updates", type=int, default=3, help="PPO updates timed")
    ap.add_argument("--reward", default="score", help="a reward runtime file, or score")
    ap.add_argument("--init", default="none", help="bc:<options-BC file> or none")
    ap.add_argument("--seconds", type=float, default=20.0, help="time spent stepping alone")
    args = ap.parse_args()

    from splash.rl.experiment import PRESETS, rl_settings
    from splash.rl.games import OptionGames
    from splash.rl.train import Run, quick_eval

    p = PRESETS[args.preset]
    s = rl_settings(p, "splash2024", 2)
    cfg = s.config()
    games = OptionGames(cfg, p.opponents, s.n_games, s.decision_steps, 0)
    rng = np.random.default_rng(0)
    games.decide(rng.integers(0, 7, games.n_slots))
    (w0, c0), n = _clock(), 0
    while time.perf_counter() - w0 < args.seconds:
        games.decide(rng.integers(0, 7, games.n_slots))
        n += 1
    w1, c1 = _clock()
    alone = n * games.n_slots * s.decision_steps
    alone_cpu_rate = alone / (c1 - c0)
    print(f"stepping alone: {s.n_games} games, {alone:,} agent-steps in {w1 - w0:.1f} s wall / {c1 - c0:.1f} s CPU: "
          f"{alone / (w1 - w0):,.0f} agent-steps/s wall, {alone_cpu_rate:,.0f} per CPU s")

    import torch

    from splash.rl.train import build_ppo

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        steps = args.updates * s.agent_steps_per_update()
        run = Run(args.reward, os.path.join(tmp, "policy.npz"), settings=s, init=args.init, steps=steps, seed=0,
                  progress=False)
        env = run._env(0)
        model = build_ppo(env, s, run.init, 0)
        model.learn(s.agent_steps_per_update() // s.decision_steps)   # warm-up: the first rollout and update
        w0, c0 = _clock()
        model.learn(steps // s.decision_steps, reset_num_timesteps=False)
        w1, c1 = _clock()
        e0 = _clock()
        quick_eval(model, cfg, s, s.eval_games, 1)
        e1 = _clock()
    rate = steps / (c1 - c0)
    print(f"PPO training: {steps:,} agent-steps ({args.updates} updates of {s.agent_steps_per_update():,}) in "
          f"{w1 - w0:.1f} s wall / {c1 - c0:.1f} s CPU: {steps / (w1 - w0):,.0f} agent-steps/s wall, "
          f"{rate:,.0f} per CPU s")
    print(f"the learner's share of training CPU time (actor in the loop, reward, PPO updates): "
          f"{1.0 - rate / alone_cpu_rate:.0%}")
    print(f"one curve point ({s.eval_games} games vs heuristic:hard through the runtime): {e1[0] - e0[0]:.1f} s wall / "
          f"{e1[1] - e0[1]:.1f} s CPU")
    load = os.getloadavg()
    print(f"load average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f}, {os.cpu_count()} CPUs")


if __name__ == "__main__":
    main()
