"""The six steps of `splash demo` over one output folder, each CALLING the stage the user can also run
alone (``splash demos generate``, ``splash bc train/eval``, ``splash reward experiment``, ``splash rl
train``, ``splash mission game``, ``splash field analyze``), each into its own folder of ``OUT``:

1. ``1_demos``: options-level demonstrations of the scripted demonstrator (or ``--demos DIR``);
2. ``2_bc``: options-BC and vanilla BC trained on them and evaluated against the heuristic;
3. ``3_reward``: the SPLASH and D-REX rewards (and ablations) of the reward experiment;
4. ``4_rl``: PPO on step 3's SPLASH reward from step 2's options-BC; it and options-BC vs heuristic:hard;
5. ``5_game``: a simulated 2v2 MOOS game over TCP, blue two pSplashAgents on step 4's RL policy when it
   beat options-BC vs heuristic:hard, else on options-BC;
6. ``6_field``: the field tools on step 5's logs, scored with step 3's SPLASH reward;

then ``report/index.html`` (splash_demo.report) and ``report/summary.json``. A step whose ``step.json``
says it finished with the same settings and the same inputs is reused; ``--force`` runs everything again.
"""
import glob
import json
import os
import platform
import time
from dataclasses import asdict
from typing import Callable, Dict, Optional, Tuple

import click

from splash.cli import load_trajectory_files
from splash.runtime.model_file import files_sha256

from .report import bc_table_markdown, render_index
from .settings import RED, RL_JUDGE, SCALES, STEPS, TITLES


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
                trajs = load_trajectory_files(files)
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
            trajs = load_trajectory_files(files)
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
            from field_tools.cli import load_game
            from field_tools.game import grid
            from field_tools.report import write_analysis
            from field_tools.scores import load_reward, score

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


def cpu_seconds() -> float:
    """CPU time of this process and its finished children (the rollout workers): the machine's load
    stretches wall time, not this."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def machine() -> str:
    """What the figures were measured on (CPU count, load, Python)."""
    try:
        load = "load average %.1f/%.1f/%.1f" % os.getloadavg()
    except OSError:
        load = "load unknown"
    return f"{platform.machine()} {platform.system()}, {os.cpu_count()} CPU(s), {load}, Python {platform.python_version()}"


def metric_summary(metrics: dict) -> dict:
    """Kendall τ per split and the capture-event sign accuracy of SPLASH and D-REX."""
    out = {}
    for method in ("splash", "drex"):
        m = metrics.get(method, {})
        out[method] = {split: m[split]["kendall"] for split in ("validation", "unseen", "demos") if split in m}
        out[method]["event_sign_accuracy"] = m.get("event_sign_accuracy")
    return out
