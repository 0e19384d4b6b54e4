"""``splash demo``: the whole mission end to end, into one folder a newcomer can open (issue 12).

Six steps, each one CALLING the stage the user can also run alone (``splash demos generate``,
``splash bc train/eval``, ``splash reward experiment``, ``splash rl train``, ``splash mission game``,
``splash field analyze``), each into its own folder of ``OUT``:

1. ``1_demos``: options-level demonstrations of the scripted demonstrator (or ``--demos DIR``);
2. ``2_bc``: options-BC and vanilla BC trained on them and evaluated against the heuristic;
3. ``3_reward``: the SPLASH and D-REX rewards (and ablations) of the reward experiment;
4. ``4_rl``: PPO on step 3's SPLASH reward from step 2's options-BC; it and options-BC vs heuristic:hard;
5. ``5_game``: a simulated 2v2 MOOS game over TCP, blue two pSplashAgents on step 4's RL policy when it
   beat options-BC vs heuristic:hard, else on options-BC;
6. ``6_field``: the field tools on step 5's logs, scored with step 3's SPLASH reward;

then ``report/index.html``, the page to open first. A step whose ``step.json`` says it finished with
the same settings and the same inputs is reused; ``--force`` runs everything again. This module lives
in ``field_tools`` because it uses every package (tests/test_layers.py).
"""
import base64
import glob
import html
import json
import os
import platform
import re
import sys
import time
from dataclasses import asdict, dataclass
from typing import Callable, Dict, Optional, Sequence, Tuple

import click

from splash.runtime.model_file import files_sha256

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



class Pipeline:
    """The six steps over one output folder; ``run()`` returns the report's summary."""

    def __init__(self, out: str, preset: str = "small", demos: Optional[str] = None, seed: int = 0,
                 force: bool = False, progress: bool = True, say: Callable[[str], None] = print):
        if preset not in SCALES:
            raise click.BadParameter(f"{preset!r} is not one of {sorted(SCALES)}", param_hint="--preset")
        self.out, self.preset, self.scale = os.path.abspath(out), preset, SCALES[preset]
        self.demos_dir = os.path.abspath(demos) if demos else None
        self.seed, self.force, self.progress, self.say = seed, force, progress, say
        self.manifests: Dict[str, dict] = {}

    # ---- bookkeeping -------------------------------------------------------------------------------
    def folder(self, step: str) -> str:
        return os.path.join(self.out, step)

    def _manifest_path(self, step: str) -> str:
        return os.path.join(self.folder(step), "step.json")

    def _reusable(self, step: str, key: dict) -> Optional[dict]:
        """The step's manifest when it finished with the same settings and inputs, else None."""
        if self.force:
            return None
        try:
            with open(self._manifest_path(step)) as fh:
                manifest = json.load(fh)
        except (OSError, ValueError):
            return None
        if manifest.get("key") != key:
            return None
        if not all(os.path.exists(p) for p in manifest.get("outputs", {}).values()):
            return None
        return manifest

    def step(self, index: int, step: str, key: dict, run: Callable[[str], Tuple[Dict[str, str], dict]]) -> dict:
        """Reuse the step or run it; ``run(folder) -> (outputs name -> path, result)``."""
        self.say(f"[{index}/{len(STEPS)}] {TITLES[step]} -> {self.folder(step)}")
        manifest = self._reusable(step, key)
        if manifest is not None:
            self.say(f"      reused (finished {manifest['finished']}; --force runs it again)")
        else:
            os.makedirs(self.folder(step), exist_ok=True)
            if os.path.exists(self._manifest_path(step)):   # a step cut short is never taken as done
                os.remove(self._manifest_path(step))
            t0, cpu0 = time.perf_counter(), cpu_seconds()
            outputs, result = run(self.folder(step))
            manifest = {"step": step, "key": key, "outputs": outputs, "result": result,
                        "seconds": round(time.perf_counter() - t0, 1),
                        "cpu_seconds": round(cpu_seconds() - cpu0, 1),
                        "finished": time.strftime("%Y-%m-%d %H:%M:%S")}
            with open(self._manifest_path(step), "w") as fh:
                json.dump(manifest, fh, indent=1)
            self.say(f"      done in {manifest['seconds']:.0f} s")
        self.manifests[step] = manifest
        return manifest

    # ---- the steps ---------------------------------------------------------------------------------
    def demos(self) -> dict:
        if self.demos_dir:
            files = sorted(glob.glob(os.path.join(self.demos_dir, "*.npz")))
            if not files:
                raise click.ClickException(f"--demos {self.demos_dir}: no .npz demonstration files")
            key = {"source": self.demos_dir, "sha256": files_sha256(files)}
        else:
            key = {"source": "demonstrator", "n": self.scale.demos, "opponent": RED, "seed": self.seed,
                   "max_time": self.scale.game_time}

        def run(folder: str):
            from splash.demos.generate import demo_config, generate_demos, summarize
            from splash.trajectory import save_trajectories

            if self.demos_dir:
                trajs = load_demos(files)
                demo_files = files
                who = f"recorded demonstrations from {self.demos_dir}"
            else:
                cfg = demo_config() if self.scale.game_time is None else demo_config(max_time=self.scale.game_time)
                trajs = generate_demos(self.scale.demos, RED, self.seed, cfg, progress=self.progress)
                demo_files = []
                for k, traj in enumerate(trajs):
                    demo_files.append(os.path.join(folder, f"demo_{k:03d}.npz"))
                    save_trajectories(demo_files[-1], [traj])
                who = "the scripted demonstrator (a stand-in for the paper's human)"
            record = dict(summarize(trajs), demonstrator=who, opponent=RED, seed=self.seed)
            record_path = os.path.join(folder, "record.json")
            with open(record_path, "w") as fh:
                json.dump(record, fh, indent=1)
            outputs = {"record": record_path, "demos_dir": os.path.dirname(demo_files[0])}
            result = {k: record[k] for k in ("games", "wins", "losses", "draws", "eta_positive", "mean_eta",
                                             "demonstrator")}
            return outputs, dict(result, files=demo_files, sha256=files_sha256(demo_files))

        return self.step(1, "1_demos", key, run)

    def bc(self, demos: dict) -> dict:
        s = self.scale
        key = {"demos_sha256": demos["result"]["sha256"], "epochs": s.bc_epochs, "games": s.eval_games,
               "opponents": list(s.opponents), "seed": self.seed, "max_time": s.game_time}

        def run(folder: str):
            from splash.bc.evaluate import evaluate_bc
            from splash.bc.train import BCSettings, train_from_trajectories

            files = demos["result"]["files"]
            trajs = load_demos(files)
            outputs, trained, rows = {}, {}, []
            for kind in ("options", "vanilla"):
                path = os.path.join(folder, f"{kind}_bc.npz")
                trained[kind] = train_from_trajectories(trajs, kind, self.seed, path, sources=files,
                                                        settings=BCSettings(epochs=s.bc_epochs),
                                                        progress=self.progress)
                outputs[f"{kind}_bc"] = path
                for opponent in s.opponents:
                    length = {} if s.game_time is None else {"max_time": s.game_time}
                    ev = evaluate_bc(path, games=s.eval_games, opponent=opponent, seed=self.seed,
                                     progress=self.progress, **length)
                    rows.append(ev.summary())
            table = os.path.join(folder, "results.json")
            with open(table, "w") as fh:
                json.dump({"trained": trained, "evaluations": rows}, fh, indent=1)
            md = os.path.join(folder, "results.md")
            with open(md, "w") as fh:
                fh.write(bc_table_markdown(rows) + "\n")
            outputs.update(results=table, results_md=md)
            return outputs, {"evaluations": rows, "sha256": {k: v["sha256"] for k, v in trained.items()}}

        return self.step(2, "2_bc", key, run)

    def reward(self, demos: dict, bc: dict) -> dict:
        s = self.scale
        key = {"demos_sha256": demos["result"]["sha256"], "policy_sha256": bc["result"]["sha256"]["options"],
               "preset": s.reward_preset, "games": s.reward_games, "unseen": s.reward_unseen, "seed": self.seed,
               "max_time": s.game_time}

        def run(folder: str):
            from splash.reward.experiment import run_experiment

            sizes = None
            if s.reward_games or s.reward_unseen or s.game_time:
                from dataclasses import replace

                from splash.reward.experiment import preset_with
                sizes = preset_with(s.reward_preset, s.reward_games, s.reward_unseen)
                sizes = sizes if s.game_time is None else replace(sizes, max_time=s.game_time)
            policy = "bc:" + bc["outputs"]["options_bc"]
            extra = {} if sizes is None else {"sizes": sizes}
            metrics = run_experiment(s.reward_preset, demos["outputs"]["demos_dir"], folder, self.seed, policy,
                                     None, "fast", 2, self.progress, **extra)
            models = os.path.join(folder, "models")
            outputs = {"metrics_md": os.path.join(folder, "metrics.md"),
                       "metrics_json": os.path.join(folder, "metrics.json"),
                       "splash": os.path.join(models, "splash.npz"), "drex": os.path.join(models, "drex.npz")}
            for fig in ("fig3_extrapolation", "fig4_reward_over_game"):
                path = os.path.join(folder, f"{fig}.png")
                if os.path.exists(path):
                    outputs[fig] = path
            from splash.runtime import load_model
            return outputs, {"splash_sha256": load_model(outputs["splash"], kind="reward").sha256,
                             "summary": metric_summary(metrics)}

        return self.step(3, "3_reward", key, run)

    def rl(self, bc: dict, reward: dict) -> dict:
        s = self.scale
        key = {"policy_sha256": bc["result"]["sha256"]["options"], "reward_sha256": reward["result"]["splash_sha256"],
               "preset": s.rl_preset, "games": s.rl_eval_games, "judge": RL_JUDGE, "seed": self.seed,
               "max_time": s.game_time}

        def run(folder: str):
            from dataclasses import replace

            from splash.bc.evaluate import evaluate_bc
            from splash.rl.experiment import PRESETS, rl_settings
            from splash.rl.train import train_rl

            p = PRESETS[s.rl_preset]
            p = p if s.game_time is None else replace(p, max_time=s.game_time)
            options_bc = bc["outputs"]["options_bc"]
            settings = rl_settings(p, "splash2024", 2)
            path = os.path.join(folder, "policy.npz")
            trained = train_rl(reward["outputs"]["splash"], path, settings=settings, init=f"bc:{options_bc}",
                               steps=p.steps, seed=self.seed, opponents=p.opponents, progress=self.progress,
                               label="SPLASH reward")
            length = {} if s.game_time is None else {"max_time": s.game_time}
            evals = {name: evaluate_bc(f, games=s.rl_eval_games, opponent=RL_JUDGE, seed=self.seed,
                                       progress=self.progress, **length).summary()
                     for name, f in (("rl", path), ("options_bc", options_bc))}
            flies = "rl" if evals["rl"]["wins"] > evals["options_bc"]["wins"] else "options_bc"
            why = (f"vs {RL_JUDGE} over {s.rl_eval_games} games the RL policy won {evals['rl']['wins']}, "
                   f"options-BC {evals['options_bc']['wins']}: "
                   + ("RL beats options-BC, so RL flies" if flies == "rl" else
                      "RL does not beat options-BC, so options-BC flies"))
            outputs = {"policy": path, "curve_csv": trained["curve"],
                       "curve_png": os.path.splitext(trained["curve"])[0] + ".png",
                       "flies": path if flies == "rl" else options_bc}
            return outputs, {"trained": {k: trained[k] for k in ("sha256", "agent_steps", "updates", "wall_seconds")},
                             "evaluations": evals, "flies": flies, "why": why,
                             "flies_sha256": files_sha256([outputs["flies"]])}

        return self.step(4, "4_rl", key, run)

    def game(self, rl: dict) -> dict:
        s = self.scale
        key = {"policy_sha256": rl["result"]["flies_sha256"], "red": RED, "duration": s.game_duration,
               "warp": s.warp, "seed": self.seed}

        def run(folder: str):
            from moos_missions.missions.game import run_game

            logdir = os.path.join(folder, "logs")
            if os.path.isdir(logdir):   # a rerun must not leave the old game's logs beside the new one's
                import shutil
                shutil.rmtree(logdir)
            from tqdm import tqdm

            bar = tqdm(total=s.game_duration, unit="s", desc="MOOS game", disable=not self.progress, leave=False)
            try:
                result = run_game("bc:" + rl["outputs"]["flies"], RED, warp=s.warp, duration=s.game_duration,
                                  logdir=logdir, seed=self.seed,
                                  progress=lambda t: bar.update(max(0.0, min(t, s.game_duration) - bar.n)))
            finally:
                bar.close()
            path = os.path.join(folder, "score.json")
            with open(path, "w") as fh:
                json.dump(result, fh, indent=1)
            return {"score": path, "logs": logdir}, {k: result[k] for k in ("blue", "red", "duration", "warp",
                                                                             "wall_s", "logdirs", "player")}

        return self.step(5, "5_game", key, run)

    def field(self, game: dict, reward: dict) -> dict:
        key = {"game": game["finished"], "reward_sha256": reward["result"]["splash_sha256"]}

        def run(folder: str):
            from .cli import load_game
            from .game import grid
            from .report import write_analysis
            from .scores import load_reward, score

            rebuilt = load_game([game["outputs"]["logs"]], quiet=not self.progress)
            frame = grid(rebuilt, 10.0)
            path = reward["outputs"]["splash"]
            scores = score(rebuilt, frame, load_reward(path), path)
            files = write_analysis(rebuilt, frame, folder, scores)
            summary = rebuilt.summary()
            result = {k: summary[k] for k in ("captures", "grabs", "tags", "duration", "mission_hash")}
            result.update(reward_sha256=scores.sha256, returns=scores.returns())
            return files, result

        return self.step(6, "6_field", key, run)

    # ---- all of it ---------------------------------------------------------------------------------
    def run(self) -> dict:
        t0 = time.perf_counter()
        demos = self.demos()
        bc = self.bc(demos)
        reward = self.reward(demos, bc)
        rl = self.rl(bc, reward)
        game = self.game(rl)
        field = self.field(game, reward)
        summary = {"preset": self.preset, "scale": asdict(self.scale), "seed": self.seed, "out": self.out,
                   "seconds": {s: self.manifests[s]["seconds"] for s in STEPS},
                   "cpu_seconds": {s: self.manifests[s].get("cpu_seconds") for s in STEPS},
                   "wall_seconds_this_run": round(time.perf_counter() - t0, 1),
                   "game_score": {t: game["result"][t]["captures"] for t in ("blue", "red")},
                   "log_score": field["result"]["captures"],
                   "reward_sha256": field["result"]["reward_sha256"],
                   "step3_splash_sha256": reward["result"]["splash_sha256"],
                   "flew": rl["result"]["flies"], "why": rl["result"]["why"],
                   "machine": machine(), "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
                   "outputs": {s: self.manifests[s]["outputs"] for s in STEPS}}
        summary["checks"] = {"log_score_equals_game_score": summary["log_score"] == summary["game_score"],
                             "report_reward_is_step3_splash": summary["reward_sha256"] == summary["step3_splash_sha256"]}
        folder = os.path.join(self.out, "report")
        os.makedirs(folder, exist_ok=True)
        with open(os.path.join(folder, "summary.json"), "w") as fh:
            json.dump(summary, fh, indent=1)
        page = os.path.join(folder, "index.html")
        with open(page, "w", encoding="utf-8") as fh:
            fh.write(render_index(summary, self.manifests))
        summary["outputs"]["report"] = {"index": page, "summary": os.path.join(folder, "summary.json")}
        return summary


BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def single_threaded_blas() -> None:
    """One BLAS thread for this process (unless the user set one), taking effect when numpy has not been
    imported yet: the policies' matrix products are small, and a BLAS thread pool on a busy 2-core
    machine spins (measured here: 50 evaluation games x 100 steps took 6.8 CPU s with it, 0.9 without)."""
    if "numpy" not in sys.modules:
        for name in BLAS_THREADS:
            os.environ.setdefault(name, "1")


def cpu_seconds() -> float:
    """CPU time of this process and its finished children (the rollout workers): the machine's load
    stretches wall time, not this."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def load_demos(files: Sequence[str]) -> list:
    """Every trajectory of the files; a bad file is a user error naming it."""
    from splash.trajectory import load_trajectories

    trajs = []
    for path in files:
        try:
            trajs += load_trajectories(path)
        except ValueError as exc:
            raise click.ClickException(str(exc) if path in str(exc) else f"{path}: {exc}") from None
    return trajs


def machine() -> str:
    """What the figures were measured on (CPU count, load, Python)."""
    try:
        load = "load average %.1f/%.1f/%.1f" % os.getloadavg()
    except OSError:
        load = "load unknown"
    return f"{platform.machine()} {platform.system()}, {os.cpu_count()} CPU(s), {load}, Python {platform.python_version()}"


def bc_table_markdown(rows: Sequence[dict]) -> str:
    lines = ["| policy | opponent | games | wins | losses | draws | mean score |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['kind']} ({r['choice']}) | {r['opponent']} | {r['games']} | {r['wins']} | {r['losses']} | "
                     f"{r['draws']} | {r['mean_score']:.2f} |")
    return "\n".join(lines)


def metric_summary(metrics: dict) -> dict:
    """Kendall τ per split and the capture-event sign accuracy of SPLASH and D-REX."""
    out = {}
    for method in ("splash", "drex"):
        m = metrics.get(method, {})
        out[method] = {split: m[split]["kendall"] for split in ("validation", "unseen", "demos") if split in m}
        out[method]["event_sign_accuracy"] = m.get("event_sign_accuracy")
    return out


# ---- the page ----------------------------------------------------------------------------------------
_STYLE = """body{font-family:sans-serif;margin:2em;max-width:1100px;color:#222}
table{border-collapse:collapse;margin:0.5em 0 1.5em}td,th{border:1px solid #bbb;padding:2px 8px;font-size:13px}
th{background:#eee}img{max-width:100%;border:1px solid #ddd;margin:0.5em 0}.ok{color:#070}.bad{color:#b00}
h1{font-size:22px}h2{font-size:17px;margin-top:1.6em}code{background:#f4f4f4;padding:0 3px}"""


def _png_uri(path: str) -> str:
    with open(path, "rb") as fh:
        return "data:image/png;base64," + base64.b64encode(fh.read()).decode("ascii")


def _rows(head: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    th = "".join(f"<th>{html.escape(str(h))}</th>" for h in head)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>" for row in rows)
    return f"<table><tr>{th}</tr>{body}</table>"


def _rel(path: str, folder: str) -> str:
    return html.escape(os.path.relpath(path, folder))


def _md_table(path: str) -> str:
    """A Markdown file's tables as HTML tables (its other lines as paragraphs)."""
    with open(path) as fh:
        lines = [line.rstrip("\n") for line in fh]
    parts, block = [], []

    def flush():
        if block:
            cells = [[c.strip() for c in row.strip().strip("|").split("|")] for row in block
                     if not re.fullmatch(r"\|?[\s|:-]+\|?", row.strip())]
            parts.append(_rows(cells[0], cells[1:]))
            block.clear()

    for line in lines:
        if line.strip().startswith("|"):
            block.append(line)
            continue
        flush()
        if line.strip():
            parts.append(f"<p>{html.escape(line.lstrip('# '))}</p>")
    flush()
    return "\n".join(parts)


def _score(captures: dict) -> str:
    return f"blue {captures['blue']} : red {captures['red']}"


def render_index(summary: dict, manifests: Dict[str, dict]) -> str:
    """report/index.html: one page, every figure embedded; the field report's content at its end."""
    here = os.path.join(summary["out"], "report")
    o = summary["outputs"]
    ok = lambda flag: "<span class='ok'>yes</span>" if flag else "<span class='bad'>NO</span>"  # noqa: E731
    d, b, r, rl, g, f = (manifests[s] for s in STEPS)
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>SPLASH demo</title><style>{_STYLE}</style>"
             "</head><body>",
             "<h1>SPLASH end to end: demonstrations → BC → reward → RL → MOOS game → field analysis</h1>",
             f"<p>Preset <code>{html.escape(summary['preset'])}</code>, seed {summary['seed']}, made "
             f"{html.escape(summary['date'])} on {html.escape(summary['machine'])}. Each step's folder holds its "
             "outputs and a <code>step.json</code>; rerunning <code>splash demo</code> reuses them "
             "(<code>--force</code> runs everything again).</p>",
             _rows(["step", "folder", "wall s", "CPU s", "finished"],
                   [[TITLES[s], os.path.relpath(os.path.join(summary["out"], s), here), manifests[s]["seconds"],
                     manifests[s].get("cpu_seconds", ""), manifests[s]["finished"]] for s in STEPS]),
             "<h2>Checks</h2>",
             f"<p>Score in the game's logs (field tools) equals the score the game printed: "
             f"{ok(summary['checks']['log_score_equals_game_score'])} (logs {_score(summary['log_score'])}, game "
             f"{_score(summary['game_score'])}).<br>The reward curve below comes from step 3's SPLASH model: "
             f"{ok(summary['checks']['report_reward_is_step3_splash'])} (sha256 {summary['reward_sha256']}).</p>"]
    dr = d["result"]
    parts += ["<h2>1. Demonstrations</h2>",
              f"<p>{dr['games']} games by {html.escape(dr['demonstrator'])} against {RED}: wins {dr['wins']}, "
              f"losses {dr['losses']}, draws {dr['draws']}; η &gt; 0 in {dr['eta_positive']} of {dr['games']} "
              f"(the paper's human: 47 of 50), mean η {dr['mean_eta']:.2f}. Files: "
              f"<code>{_rel(o['1_demos']['demos_dir'], here)}</code>.</p>"]
    rows = [[e["kind"], e["opponent"], e["games"], e["wins"], e["losses"], e["draws"], f"{e['mean_score']:.2f}"]
            for e in b["result"]["evaluations"]]
    parts += ["<h2>2. Behavioural cloning</h2>",
              "<p>Options-BC and vanilla BC (splash.md §4) trained on the demonstrations, each evaluated from "
              "seeded varied starts (greedy choices; score = blue captures − red captures). The paper: "
              "options-BC 99/100, mean 1.89; vanilla BC 2/100, mean −1.86.</p>",
              _rows(["policy", "opponent", "games", "wins", "losses", "draws", "mean score"], rows),
              f"<p>Runtime files: <code>{_rel(o['2_bc']['options_bc'], here)}</code> (sha256 "
              f"{b['result']['sha256']['options']}), <code>{_rel(o['2_bc']['vanilla_bc'], here)}</code>.</p>"]
    parts += ["<h2>3. SPLASH and D-REX rewards</h2>", _md_table(o["3_reward"]["metrics_md"])]
    for fig in ("fig3_extrapolation", "fig4_reward_over_game"):
        if fig in o["3_reward"]:
            parts.append(f"<img alt='{fig}' src='{_png_uri(o['3_reward'][fig])}'>")
    parts.append(f"<p>Reward files: <code>{_rel(o['3_reward']['splash'], here)}</code> (sha256 "
                 f"{r['result']['splash_sha256']}), <code>{_rel(o['3_reward']['drex'], here)}</code>.</p>")
    lr = rl["result"]
    t = lr["trained"]
    parts += ["<h2>4. RL on the SPLASH reward</h2>",
              f"<p>PPO (stable-baselines3) in the batched simulator, paid only by step 3's SPLASH reward file, "
              f"started from step 2's options-BC: {t['agent_steps']:,} agent-steps, {t['updates']} updates, "
              f"{t['wall_seconds']:.0f} s. Then it and options-BC against {RL_JUDGE} (seeded varied starts):</p>",
              _rows(["policy", "opponent", "games", "wins", "losses", "draws", "mean score"],
                    [[n, e["opponent"], e["games"], e["wins"], e["losses"], e["draws"], f"{e['mean_score']:.2f}"]
                     for n, e in lr["evaluations"].items()]),
              f"<p><b>Flies in the MOOS game: {'the RL policy' if lr['flies'] == 'rl' else 'options-BC'}</b> "
              f"({html.escape(lr['why'])}).</p>"]
    if os.path.exists(o["4_rl"]["curve_png"]):
        parts.append(f"<img alt='learning curve' src='{_png_uri(o['4_rl']['curve_png'])}'>")
    gr = g["result"]
    flew = "RL policy" if lr["flies"] == "rl" else "options-BC"
    parts += ["<h2>5. Simulated MOOS game</h2>",
              f"<p>{gr['duration']:g} s of game time at warp {gr['warp']:g} ({gr['wall_s']:.0f} s wall): blue two "
              f"{html.escape(gr['player'])} apps on the {flew} file, red {RED}; one MOOSDB, bridges, game "
              "managers and logger per community, all over TCP on 127.0.0.1. Score the game printed:</p>",
              _rows(["team", "captures", "grabs", "tags"],
                    [[t, gr[t]["captures"], gr[t]["grabs"], gr[t]["tags"]] for t in ("blue", "red")]),
              "<p>Log directories: " + ", ".join(f"<code>{_rel(p, here)}</code>" for p in gr["logdirs"].values())
              + "</p>",
              "<h2>6. Field tools on the game's logs</h2>",
              f"<p>What <code>splash field analyze</code> made of the logs (all its files in "
              f"<code>{_rel(os.path.dirname(o['6_field']['report']), here)}</code>):</p>"]
    with open(o["6_field"]["report"], encoding="utf-8") as fh:
        field_page = fh.read()
    match = re.search(r"<body[^>]*>(.*)</body>", field_page, flags=re.S)
    if match:
        body = re.sub(r"<h1>", "<h2>", re.sub(r"</h1>", "</h2>", match.group(1)))
        parts.append(f"<div class='field'>{body}</div>")
    else:
        parts.append(f"<p><a href='{_rel(o['6_field']['report'], here)}'>the field report</a></p>")
    parts.append("</body></html>")
    return "\n".join(parts)


# ---- the command -------------------------------------------------------------------------------------
@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--out", "out", type=click.Path(file_okay=False), default=os.path.join("out", "demo"),
              show_default=True, help="Folder of the six steps and report/index.html.")
@click.option("--preset", type=click.Choice(sorted(SCALES)), default="small", show_default=True,
              help="small: about ten minutes on 2 cores; paper: the paper's sizes; tiny: CI only (seconds a step).")
@click.option("--demos", "demos", type=click.Path(exists=True, file_okay=False), default=None,
              help="Use these recorded demonstrations (a folder of trajectory .npz files) instead of generating.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True, help="Seed of every step.")
@click.option("--force", is_flag=True, help="Run every step again, even where its outputs are already there.")
@click.option("--json", "as_json", is_flag=True, help="Print the report's summary as one JSON object.")
@click.option("--progress/--no-progress", default=True, show_default=True, help="Progress bars on stderr.")
def demo(out: str, preset: str, demos: Optional[str], seed: int, force: bool, as_json: bool, progress: bool) -> None:
    """The whole mission end to end into OUT, then OUT/report/index.html (open it first).

    \b
    1. OUT/1_demos   demonstrations (the scripted demonstrator, or --demos DIR)
    2. OUT/2_bc      options-BC and vanilla BC, trained and evaluated against the heuristic
    3. OUT/3_reward  SPLASH and D-REX rewards: metrics.md, figures, runtime reward files
    4. OUT/4_rl      PPO on the SPLASH reward from options-BC; it and options-BC vs heuristic:hard
    5. OUT/5_game    a 2v2 MOOS game over TCP: blue two pSplashAgents on the RL policy if it beat
                     options-BC vs heuristic:hard, else on the options-BC file
    6. OUT/6_field   the field tools on the game's logs, scored with the SPLASH reward

    Each step is a `splash` command of its own (`splash demos generate`, `splash bc train/eval`,
    `splash reward experiment`, `splash rl train`, `splash mission game`, `splash field analyze`); a second run reuses
    every step whose settings and inputs are unchanged.

    \b
    Example:
      splash demo --out out/demo                 # the small preset
      splash demo --out out/paper --preset paper --demos my_demos/
    """
    single_threaded_blas()
    say = (lambda line: click.echo(line, err=True)) if as_json else click.echo
    pipeline = Pipeline(out, preset, demos, seed, force, progress, say)
    try:
        summary = pipeline.run()
    except (ValueError, RuntimeError, OSError) as exc:
        raise click.ClickException(str(exc)) from None
    if as_json:
        click.echo(json.dumps(summary, indent=1))
        return
    say("")
    for step in STEPS:
        say(f"{TITLES[step]:<32} {pipeline.folder(step)}  ({summary['seconds'][step]:.0f} s)")
    say(f"game score {_score(summary['game_score'])}, in the logs {_score(summary['log_score'])}; "
        f"reward sha256 {summary['reward_sha256'][:16]}...")
    say(f"flew in the MOOS game: {summary['flew']} ({summary['why']})")
    say(f"open {summary['outputs']['report']['index']}")
    if not all(summary["checks"].values()):
        raise click.ClickException("a check failed: " + ", ".join(k for k, v in summary["checks"].items() if not v))
