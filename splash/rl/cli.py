"""`splash rl ...`: PPO on a learned reward (or the true score) in the batched simulator."""
import dataclasses
import json
import os
from typing import Optional, Tuple

import click

from splash.ctf.config import PROFILES


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
def rl() -> None:
    """Reinforcement learning on the learned reward (the step after `splash reward`).

    An options-level policy (it picks one of the 7 options; the intra-option policies act) is trained
    with PPO (stable-baselines3) in the batched array engine, paid only by a reward runtime file, or
    by the true score for the reference run, and exported as a runtime policy file that `bc:<file>`,
    `splash bc eval` and pSplashAgent run like options-BC.
    """


def _training():
    """splash.rl.train, or a clear word on the missing extra (torch / stable-baselines3: `train`)."""
    try:
        from splash.rl import train
    except ImportError as exc:
        from splash.cli import missing_hint

        raise click.ClickException(missing_hint(exc)) from None
    return train


def _settings(**kw):
    """RLSettings with the given fields; a hold without --gamma keeps 0.99 a second (`horizon_gamma`)."""
    train = _training()
    s = dataclasses.replace(train.RLSettings(), **{k: v for k, v in kw.items() if v is not None})
    if kw.get("gamma") is None:
        s = dataclasses.replace(s, gamma=train.horizon_gamma(s.decision_steps, s.config().step_dt))
    return s


@rl.command(short_help="Train an options-level policy with PPO on a reward file or the true score.")
@click.option("--reward", required=True, metavar="FILE|score",
              help="A reward runtime file (SPLASH, D-REX: kind reward), or 'score' (+1 own, -1 opponent capture).")
@click.option("--init", default="none", show_default=True, metavar="bc:FILE|none",
              help="Start the actor from an options-BC runtime file, or from scratch.")
@click.option("--opponent", "opponents", multiple=True, metavar="SPEC[,SPEC]",
              help="Red team spec (one for the team or one per agent); repeat for a mix, the games dealt "
                   "evenly. Default: heuristic:easy, heuristic:medium and heuristic:hard.")
@click.option("--steps", type=int, default=2_000_000, show_default=True,
              help="Budget in agent-steps (engine steps of one controlled agent).")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@click.option("--out", type=click.Path(dir_okay=False), required=True,
              help="Policy runtime file to write; learning_curve.csv/.png and the checkpoint go beside it.")
@click.option("--games", "n_games", type=click.IntRange(min=1), help="Games stepped at once (default 64).")
@click.option("--decision-steps", type=click.IntRange(min=1),
              help="Engine steps an option is held (default 10 = 1 s).")
@click.option("--gamma", type=click.FloatRange(min=0, max=1, max_open=True),
              help="Discount per decision (default 0.99 a second of game time: 0.99 at a 1 s hold, 0.904 at 10 s).")
@click.option("--form", type=click.Choice(["state", "shaping"]),
              help="A learned reward as the state reward per decision, or its potential-based shaping.")
@click.option("--credit", type=click.Choice(["team", "agent"]),
              help="A learned reward paid to each agent as its team's mean R (default), or R of its own state.")
@click.option("--init-temperature", type=click.FloatRange(min=0, min_open=True),
              help="With --init: start at the file's logits divided by this (the same greedy choices, softer "
                   "draws for PPO to learn from; default 1).")
@click.option("--roles", type=click.Choice(["shared", "agent"]),
              help="One policy for every agent (default), or one per agent index, so the team can split roles "
                   "(then --out's stem gets one file per agent: policy.agent0.npz, policy.agent1.npz).")
@click.option("--eval-every", type=click.IntRange(min=1), help="Updates between evaluations vs heuristic:hard.")
@click.option("--eval-games", type=click.IntRange(min=1), help="Games of each evaluation (default 20).")
@click.option("--profile", type=click.Choice(PROFILES), help="Dynamics profile (default splash2024).")
@click.option("--max-time", type=click.FloatRange(min=0, min_open=True), help="Game length, s (default 720).")
@click.option("--max-score", type=click.IntRange(min=1), help="Captures that end a game (default 2).")
@click.option("--restart", is_flag=True, help="Ignore (delete) the checkpoint beside --out and start over.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as one JSON object.")
@click.option("--progress/--no-progress", default=True, show_default=True, help="Progress bar on stderr.")
def train(reward: str, init: str, opponents: Tuple[str, ...], steps: int, seed: int, out: str,
          n_games: Optional[int], decision_steps: Optional[int], gamma: Optional[float], form: Optional[str],
          credit: Optional[str], init_temperature: Optional[float], roles: Optional[str], eval_every: Optional[int],
          eval_games: Optional[int], profile: Optional[str], max_time: Optional[float], max_score: Optional[int],
          restart: bool, as_json: bool, progress: bool) -> None:
    """Train with PPO and write the policy to --out (kind options_policy, plus meta.decision_steps).

    The learner sees only the reward's values: the reward file's R(s) of each decision's end state,
    averaged over the team (--credit), standardized (or with --form shaping its difference), or with
    'score' the team's captures. The true
    score is measured only in the periodic evaluation (--eval-games vs heuristic:hard), which goes
    into learning_curve.csv and the progress bar. Interrupted, the same command resumes from
    OUT.ckpt.pt.

    \b
    Example:
      splash rl train --reward out/reward/models/splash.npz --init bc:options_bc.npz \\
          --steps 20000000 --seed 0 --out rl/splash/policy.npz
    """
    from splash.rl.reward import SCORE
    from splash.runtime.model_file import RuntimeFileError

    train_mod = _training()
    DEFAULT_OPPONENTS, train_rl = train_mod.DEFAULT_OPPONENTS, train_mod.train_rl

    if steps <= 0:
        raise click.BadParameter(f"{steps}: the budget must be > 0 agent-steps", param_hint="--steps")
    if reward != SCORE and not os.path.isfile(reward):
        raise click.BadParameter(f"{reward}: no such file (a reward runtime file, or 'score')", param_hint="--reward")
    try:
        s = _settings(n_games=n_games, decision_steps=decision_steps, gamma=gamma, form=form, credit=credit,
                      roles=roles, init_temperature=init_temperature, eval_every=eval_every, eval_games=eval_games,
                      profile=profile, max_time=max_time, max_score=max_score)
        summary = train_rl(reward, out, settings=s, init=init, opponents=opponents or DEFAULT_OPPONENTS,
                           steps=steps, seed=seed, restart=restart, progress=progress)
    except RuntimeFileError as exc:
        raise click.UsageError(str(exc)) from None
    except ValueError as exc:
        raise click.UsageError(str(exc)) from None
    if as_json:
        click.echo(json.dumps(summary))
    else:
        e = summary["final_eval"]
        click.echo(f"wrote {summary['policy']}: {summary['agent_steps']:,} agent-steps, {summary['updates']} updates "
                   f"in {summary['wall_seconds']:.0f} s; vs heuristic:hard {e['eval_wins']}/{e['eval_games']} wins, "
                   f"mean score {e['eval_mean_score']:.2f}; curve {summary['curve']}; sha256 {summary['sha256'][:16]}...")


RAY_HELP = ("Run the RL runs and evaluation cells as Ray tasks: 'auto' joins the running cluster, 'local' starts "
            "one here, else a cluster address (needs the 'ray' extra).")


@rl.command(short_help="SPLASH vs D-REX vs true-score RL from one options-BC; 100-game evaluation table.")
@click.option("--preset", type=click.Choice(["tiny", "small", "paper"]), default="small", show_default=True,
              help="paper: the figures' size (one run under 30 min here); small: minutes; tiny: CI only.")
@click.option("--demos", type=click.Path(exists=True), required=True, help="Folder (or file) of demonstrations.")
@click.option("--out", type=click.Path(file_okay=False), required=True, help="Output folder.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@click.option("--rewards", type=click.Path(exists=True, file_okay=False),
              help="A finished `splash reward experiment` folder (its models/splash.npz and drex.npz) instead "
                   "of running one.")
@click.option("--bc", type=click.Path(exists=True, dir_okay=False),
              help="An options-BC runtime file instead of training one on --demos.")
@click.option("--roles", type=click.Choice(["shared", "agent"]), default="shared", show_default=True,
              help="The RL runs' policies: one for every agent, or one per agent index (see `splash rl train`).")
@click.option("--init", "init", type=click.Choice(["bc", "scratch"]), default="bc", show_default=True,
              help="Start the RL runs from the experiment's options-BC, or from scratch.")
@click.option("--decision-steps", type=click.IntRange(min=1),
              help="Engine steps the RL policies hold an option (default the preset's, 10 = 1 s); the discount "
                   "keeps 0.99 a second, a rollout the preset's game time a slot but at least 8 decisions.")
@click.option("--steps", type=int, help="Agent-steps per RL run (default the preset's); more than a finished "
              "run's goes on from its checkpoint, and its cells are played again.")
@click.option("--workers", type=click.IntRange(min=1), default=3, show_default=True,
              help="Processes: the three RL runs side by side, then the evaluation cells.")
@click.option("--ray", "ray_address", metavar="auto|local|ADDRESS", help=RAY_HELP)
@click.option("--json", "as_json", is_flag=True, help="Print results.json.")
@click.option("--progress/--no-progress", default=True, show_default=True)
def experiment(preset: str, demos: str, out: str, seed: int, rewards: Optional[str], bc: Optional[str], roles: str,
               init: str, decision_steps: Optional[int], steps: Optional[int], workers: int,
               ray_address: Optional[str], as_json: bool, progress: bool) -> None:
    """Writes OUT/results.json, OUT/results.md (W / L / D and mean score per policy and opponent),
    OUT/curves.png (the three runs' win rate vs heuristic:hard and mean score against agent-steps),
    OUT/rl/<run>/policy.npz + learning_curve.csv/.png, OUT/eval/ (one file per cell), and unless given
    OUT/options_bc.npz and OUT/reward/ (the reward experiment). Run again to resume.

    \b
    Example:
      splash rl experiment --preset paper --demos demos/ --out out/rl_paper
    """
    from splash.executors import make_executor
    from splash.rl.experiment import Experiment
    from splash.runtime.model_file import RuntimeFileError

    _training()

    try:
        ex = Experiment(preset, demos, out, seed=seed, rewards=rewards, bc=bc, roles=roles, init=init,
                        decision_steps=decision_steps, steps=steps,
                        executor=make_executor(ray_address, workers), workers=workers, progress=progress,
                        say=lambda m: click.echo(m, err=True))
        results = ex.run()
    except (ValueError, RuntimeFileError) as exc:
        raise click.UsageError(str(exc)) from None
    if as_json:
        click.echo(json.dumps(results))
    else:
        with open(f"{out}/results.md") as fh:
            click.echo(fh.read())
