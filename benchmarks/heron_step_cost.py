"""Step cost of the vehicle models: the engine's ``step()`` at 1024 games for each profile.

The faithful ``heron`` model (uSimMarineV22 + pMarinePIDV22: a 9-sample derivative history and the
NAV_* the PID last read, per agent) does more per motion update than the pyquaticus Heron model it
replaced; this measures how much, against ``heron-pyquaticus`` and ``splash2024`` in the same run.
Profiles are timed in interleaved rounds (the machine is shared: compare the ratios) on the same
seeded random actions; the motion-model call alone (on the engine's (games, agents) arrays) is timed
too, since the rest of the step (events, keep-out, bounces) is shared by all profiles.

    python benchmarks/heron_step_cost.py [--games 1024] [--ticks 200] [--rounds 5]
"""
import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"     # before numpy is imported: one core

import argparse  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402
from functools import partial  # noqa: E402

import numpy as np  # noqa: E402

from splash.ctf import N_ACTIONS, CTFConfig, CTFGame  # noqa: E402
from splash.ctf.dynamics import DynamicsMemory, params_for, step_2024, step_moos, step_pyquaticus  # noqa: E402

PROFILES = ("splash2024", "heron-pyquaticus", "heron", "heron-legacy")


def step_seconds(profile: str, actions: np.ndarray) -> float:
    """Seconds per ``step()`` over the given (ticks, games, agents) actions (after 3 warm-up steps)."""
    cfg = CTFConfig(profile=profile, max_time=1e6)
    game = CTFGame(cfg, n_games=actions.shape[1], seed=0)
    for a in actions[:3]:
        game.step(a)
    t0 = time.perf_counter()
    for a in actions[3:]:
        game.step(a)
    return (time.perf_counter() - t0) / (len(actions) - 3)


def model_seconds(profile: str, shape: tuple, ticks: int, rng: np.random.Generator) -> float:
    """Seconds per call of the profile's motion model alone on (games, agents) arrays."""
    cfg = CTFConfig(profile=profile)
    params = params_for(cfg)
    mem = DynamicsMemory(params, shape)
    speed, heading = rng.uniform(0, cfg.max_speed, shape), rng.uniform(-180, 180, shape)
    want, error = rng.uniform(0, cfg.max_speed, shape), rng.uniform(-180, 180, shape)
    if params.moos is not None:
        call = partial(step_moos, params, mem, speed, want, error, cfg.tau, heading)
    elif profile == "splash2024":
        call = partial(step_2024, params, mem, speed, want, error, cfg.tau)
    else:
        call = partial(step_pyquaticus, params, mem, speed, want, error, cfg.tau)
    call()
    t0 = time.perf_counter()
    for _ in range(ticks):
        call()
    return (time.perf_counter() - t0) / ticks


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--games", type=int, default=1024)
    ap.add_argument("--ticks", type=int, default=200)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    actions = rng.integers(0, N_ACTIONS, (args.ticks + 3, args.games, 4))
    step = {p: [] for p in PROFILES}
    model = {p: [] for p in PROFILES}
    for _ in range(args.rounds):
        for p in PROFILES:
            step[p].append(step_seconds(p, actions))
            model[p].append(model_seconds(p, (args.games, 4), args.ticks, rng))
    print(f"{args.games} games x 4 agents, {args.ticks} steps, median of {args.rounds} interleaved rounds; "
          f"Python {platform.python_version()}, numpy {np.__version__}, load {os.getloadavg()[0]:.1f}")
    base_step, base_model = np.median(step["heron-pyquaticus"]), np.median(model["heron-pyquaticus"])
    old_step, old_model = np.median(step["splash2024"]), np.median(model["splash2024"])
    print("| profile | step() µs | x heron-pyquaticus | x splash2024 | motion model µs | x heron-pyquaticus "
          "| x splash2024 |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    for p in PROFILES:
        s, m = np.median(step[p]), np.median(model[p])
        print(f"| {p} | {s * 1e6:,.0f} | {s / base_step:.2f} | {s / old_step:.2f} | {m * 1e6:,.0f} | "
              f"{m / base_model:.2f} | {m / old_model:.2f} |")


if __name__ == "__main__":
    main()
