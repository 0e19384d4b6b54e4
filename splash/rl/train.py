"""PPO (stable-baselines3) on the options-level games, exported as a runtime policy file.

The actor is an MLP of options-BC's form (2 x 256 Tanh -> 7 logits), so its weights can start from an
options-BC file and its export is an ordinary ``options_policy`` runtime file (plus
``meta.decision_steps``), which `make_policy`, `splash bc eval` and pSplashAgent run unchanged. The
critic is a separate MLP of the same width. Started from options-BC, the first ``value_warmup``
updates train the critic only, so that the first policy updates follow advantages of a fitted value
instead of a random one (without it PPO unlearns much of BC in its first updates).

Budgets are in agent-steps: engine steps of one controlled agent (a decision is ``decision_steps``
of them). Torch runs one thread: the networks are small, the batches of one decision are a few
hundred rows, and the engine needs the other core (BENCHMARKS.md, RL).
"""
import csv
import dataclasses
import json
import os
import tempfile
import time
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from tqdm import tqdm

from splash.bc.train import save_bc
from splash.ctf.config import CTFConfig
from splash.options import OPTIONS
from splash.rl.env import CTFVecEnv
from splash.rl.reward import CREDITS, FORMS, SCORE, RunningStats, make_reward
from splash.runtime.layout import obs_layout
from splash.runtime.model_file import RuntimeFileError, load_model

CHECKPOINT_VERSION = 1
ROLES = ("shared", "agent")
DEFAULT_OPPONENTS = ("heuristic:easy", "heuristic:medium", "heuristic:hard")
CURVE_FIELDS = ("agent_steps", "updates", "wall_seconds", "agent_steps_per_s", "games_finished",
                "mean_learned_return", "train_win_rate", "eval_games", "eval_wins", "eval_losses",
                "eval_win_rate", "eval_mean_score")


@dataclasses.dataclass(frozen=True)
class RLSettings:
    """The PPO run's settings (BENCHMARKS.md, RL, says why these values)."""

    n_games: int = 64              # games stepped at once; 2 blue slots each
    decision_steps: int = 10       # engine steps an option is held: 1 s of game time
    n_steps: int = 32              # decisions per slot per rollout: a batch of n_games * 2 * 32
    batch_size: int = 1024
    n_epochs: int = 4
    lr: float = 2.5e-4
    gamma: float = 0.99            # per decision: 0.99 a second (`horizon_gamma`), ~100 s, a capture's time scale
    gae_lambda: float = 0.95
    clip_range: float = 0.1
    ent_coef: float = 0.003
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    target_kl: Optional[float] = 0.03
    value_warmup: int = 5          # updates training the critic only (with --init)
    init_temperature: float = 1.0  # with --init: the file's logits divided by this (same argmax, more exploration)
    hidden: tuple = (256, 256)     # actor and critic widths (from scratch; with --init, the file's)
    form: str = "state"            # learned reward: state reward, or potential-based shaping
    credit: str = "team"           # learned reward: each agent paid its team's mean R, or its own R
    roles: str = "shared"          # one policy for every agent, or one per agent index (a role split)
    eval_every: int = 10           # updates between evaluations vs heuristic:hard
    eval_games: int = 20
    max_time: float = 720.0
    max_score: int = 2
    profile: str = "splash2024"
    team_size: int = 2

    def __post_init__(self):
        if self.form not in FORMS:
            raise ValueError(f"form {self.form!r} is not one of {FORMS}")
        if self.credit not in CREDITS:
            raise ValueError(f"credit {self.credit!r} is not one of {CREDITS}")
        if self.roles not in ROLES:
            raise ValueError(f"roles {self.roles!r} is not one of {ROLES}")
        if not self.init_temperature > 0:
            raise ValueError(f"init_temperature: {self.init_temperature} must be > 0")
        for name in ("n_games", "decision_steps", "n_steps", "batch_size", "n_epochs", "eval_every", "eval_games"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name}: {getattr(self, name)} must be >= 1")
        if self.decision_steps > self.config().max_steps:
            raise ValueError(f"--decision-steps {self.decision_steps}: a hold longer than a game "
                             f"({self.config().max_steps} engine steps)")

    def config(self) -> CTFConfig:
        return CTFConfig(profile=self.profile, team_size=self.team_size, max_time=self.max_time,
                         max_score=self.max_score, varied_start=True)

    def agent_steps_per_update(self) -> int:
        return self.n_games * self.team_size * self.n_steps * self.decision_steps


GAMMA_PER_SECOND = 0.99


def horizon_gamma(decision_steps: int, step_dt: float) -> float:
    """The per-decision discount of a ``decision_steps`` hold that keeps 0.99 a second of game time (a
    ~100 s horizon, a grab and return), so a longer hold does not stretch the horizon."""
    return round(GAMMA_PER_SECOND ** (decision_steps * step_dt), 6)


def parse_init(init: Optional[str]) -> Optional[str]:
    """``bc:<file>`` -> the file; None / "none" / "scratch" -> None."""
    if init is None or init in ("none", "scratch"):
        return None
    kind, _, path = init.partition(":")
    if kind != "bc" or not path:
        raise ValueError(f"--init {init!r}: expected bc:<options-BC runtime file> or none")
    return path


def init_model(path: str, cfg: CTFConfig):
    """The options-BC file to start from, checked: kind, layout (every field), tanh layers, 7 outputs."""
    model = load_model(path, kind="options_policy", obs_layout=obs_layout(cfg))
    if any(a != "tanh" for a in model.activations):
        raise RuntimeFileError(path, "field", f"activations {list(model.activations)}: the actor is a Tanh MLP")
    if model.out_dim != len(OPTIONS):
        raise RuntimeFileError(path, "shape", f"{model.out_dim} outputs, expected {len(OPTIONS)} options")
    return model


class WarmupPPO(PPO):
    """PPO whose first ``warmup`` updates leave the actor's parameters alone (critic only)."""

    def __init__(self, *args, warmup: int = 0, **kwargs):
        super().__init__(*args, **kwargs)
        self.warmup, self.updates_done = int(warmup), 0

    def actor_parameters(self) -> List[torch.nn.Parameter]:
        p = self.policy
        return list(p.mlp_extractor.policy_net.parameters()) + list(p.action_net.parameters())

    def train(self) -> None:
        frozen = self.updates_done < self.warmup
        for param in self.actor_parameters():
            param.requires_grad_(not frozen)
        try:
            super().train()
        finally:
            for param in self.actor_parameters():
                param.requires_grad_(True)
        self.updates_done += 1


def actor_net(model: PPO) -> torch.nn.Sequential:
    """The actor as one Sequential (hidden layers, then the 7 logits), sharing the PPO's modules."""
    return torch.nn.Sequential(*model.policy.mlp_extractor.policy_net, model.policy.action_net)


def load_actor(model: PPO, init, temperature: float = 1.0) -> None:
    """Copy a runtime file's layers into the actor, the logits divided by ``temperature`` (options-BC
    is confident: its greedy choice stays, PPO gets choices to compare); inputs the file lacks (the
    role one-hot) get zero weights, so every agent starts as the file's policy."""
    linears = [m for m in actor_net(model) if isinstance(m, torch.nn.Linear)]
    with torch.no_grad():
        for k, (lin, (w, b)) in enumerate(zip(linears, init.layers)):
            scale = 1.0 / temperature if k == len(linears) - 1 else 1.0
            w = torch.from_numpy(np.asarray(w, np.float32).T) * scale
            lin.weight.zero_()
            lin.weight[:, :w.shape[1]] = w
            lin.bias.copy_(torch.from_numpy(np.asarray(b, np.float32)) * scale)


def build_ppo(env: CTFVecEnv, s: RLSettings, init, seed: int) -> WarmupPPO:
    hidden = [w.shape[1] for w, _ in init.layers[:-1]] if init is not None else list(s.hidden)
    kwargs = dict(net_arch=dict(pi=hidden, vf=list(s.hidden)), activation_fn=torch.nn.Tanh,
                  ortho_init=init is None)
    model = WarmupPPO("MlpPolicy", env, warmup=s.value_warmup if init is not None else 0, learning_rate=s.lr,
                      n_steps=s.n_steps, batch_size=min(s.batch_size, s.n_steps * env.num_envs),
                      n_epochs=s.n_epochs, gamma=s.gamma,
                      gae_lambda=s.gae_lambda, clip_range=s.clip_range, ent_coef=s.ent_coef, vf_coef=s.vf_coef,
                      max_grad_norm=s.max_grad_norm, target_kl=s.target_kl, policy_kwargs=kwargs, seed=seed,
                      device="cpu", verbose=0)
    if init is not None:
        load_actor(model, init, s.init_temperature)
    return model


def policy_paths(out: str, s: RLSettings) -> List[str]:
    """The files a run exports: ``out``, or with per-agent roles ``<out stem>.agent<k>.npz`` per agent."""
    if s.roles == "shared":
        return [out]
    stem = out[:-4] if out.endswith(".npz") else out
    return [f"{stem}.agent{k}.npz" for k in range(s.team_size)]


def agent_net(model: PPO, agent: int, obs_dim: int) -> torch.nn.Sequential:
    """Agent ``agent``'s actor without the role input: its one-hot column folded into the first bias."""
    layers = list(actor_net(model))
    first = layers[0]
    folded = torch.nn.Linear(obs_dim, first.out_features)
    with torch.no_grad():
        folded.weight.copy_(first.weight[:, :obs_dim])
        folded.bias.copy_(first.bias + first.weight[:, obs_dim + agent])
    return torch.nn.Sequential(folded, *layers[1:])


def export_policy(model: PPO, out: str, cfg: CTFConfig, s: RLSettings, provenance: Dict) -> List[Tuple[str, str]]:
    """The actor as options-policy runtime files holding ``decision_steps`` (one per agent with per-agent
    roles, each naming its ``team_agent``); returns (path, SHA-256) per file."""
    extra = {"decision_steps": s.decision_steps, "decision_seconds": s.decision_steps * cfg.step_dt}
    provenance = dict(provenance, trainer="splash.rl (PPO)")
    paths = policy_paths(out, s)
    if s.roles == "shared":
        return [(out, save_bc(out, "options", actor_net(model), cfg, provenance, extra=extra))]
    return [(path, save_bc(path, "options", agent_net(model, k, cfg.obs_dim), cfg, provenance,
                           extra=dict(extra, team_agent=k))) for k, path in enumerate(paths)]


def torch_logits(model: PPO, x: np.ndarray, agent: Optional[int] = None) -> np.ndarray:
    """The torch actor's logits of normalized observations (with per-agent roles, as agent ``agent``):
    what the export must reproduce."""
    x = np.asarray(x, np.float32)
    if agent is not None:
        role = np.zeros((len(x), model.observation_space.shape[0] - x.shape[1]), np.float32)
        role[:, agent] = 1.0
        x = np.hstack([x, role])
    with torch.no_grad():
        return actor_net(model)(torch.from_numpy(x)).numpy()


class Curve:
    """learning_curve.csv rows (kept in the checkpoint, written whole each time) and the .png."""

    def __init__(self, rows: Optional[List[Dict]] = None):
        self.rows = list(rows or [])

    def write(self, csv_path: str, title: str) -> None:
        with open(csv_path, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=CURVE_FIELDS)
            w.writeheader()
            w.writerows(self.rows)
        curve_plot(os.path.splitext(csv_path)[0] + ".png", {title: self.rows})


def curve_plot(path: str, runs: Dict[str, List[Dict]]) -> None:
    """Win rate vs heuristic:hard and mean true score against agent-steps, one line per run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    for name, rows in runs.items():
        rows = [r for r in rows if r.get("eval_games")]
        x = [r["agent_steps"] for r in rows]
        a.plot(x, [r["eval_win_rate"] for r in rows], marker="o", label=name)
        b.plot(x, [r["eval_mean_score"] for r in rows], marker="o", label=name)
    a.set(xlabel="agent-steps", ylabel="win rate vs heuristic:hard", ylim=(-0.02, 1.02))
    b.set(xlabel="agent-steps", ylabel="mean true score vs heuristic:hard")
    for ax in (a, b):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def quick_eval(model: PPO, cfg: CTFConfig, s: RLSettings, games: int, seed: int,
               opponent: str = "heuristic:hard") -> Dict[str, object]:
    """The current actor, exported, played by the runtime (the boat's code path) vs ``opponent``."""
    from splash.bc.evaluate import evaluate_bc

    with tempfile.TemporaryDirectory() as tmp:
        files = export_policy(model, os.path.join(tmp, "policy.npz"), cfg, s, {})
        ev = evaluate_bc(",".join(p for p, _ in files), games=games, opponent=opponent, seed=seed, profile=cfg.profile,
                         max_time=cfg.max_time, max_score=cfg.max_score)
    return ev.summary()


def _key(s: RLSettings, reward: str, reward_sha: Optional[str], init: Optional[str], init_sha: Optional[str],
         opponents: Sequence[str], seed: int) -> Dict[str, object]:
    key = {"settings": dataclasses.asdict(s), "reward": reward, "reward_sha256": reward_sha,
           "init": init, "init_sha256": init_sha, "opponents": list(opponents), "seed": seed}
    return json.loads(json.dumps(key))    # as the checkpoint's JSON gives it back (tuples as lists)


def checkpoint_path(out: str) -> str:
    return out + ".ckpt.pt"


def save_checkpoint(path: str, model: WarmupPPO, key: Dict, curve: Curve, stats: RunningStats, wall: float) -> None:
    meta = {"version": CHECKPOINT_VERSION, "key": key, "num_timesteps": int(model.num_timesteps),
            "updates": model.updates_done, "curve": curve.rows, "reward_stats": stats.state(), "wall": wall}
    tmp = f"{path}.tmp{os.getpid()}"
    torch.save({"policy": model.policy.state_dict(), "optimizer": model.policy.optimizer.state_dict(),
                "meta": json.dumps(meta)}, tmp)
    os.replace(tmp, path)


def load_checkpoint(path: str, key: Dict) -> Optional[Dict]:
    """The checkpoint's contents when it was made with ``key``; a ValueError when made with another."""
    if not os.path.exists(path):
        return None
    data = torch.load(path, weights_only=True)
    meta = json.loads(data["meta"])
    if meta.get("version") != CHECKPOINT_VERSION:
        raise ValueError(f"{path}: checkpoint version {meta.get('version')!r}, expected {CHECKPOINT_VERSION}")
    diff = _differences(meta["key"], key)
    if diff:
        raise ValueError(f"{path}: a checkpoint of another run (differs in {', '.join(diff)}); "
                         "delete it or pass --restart")
    return dict(data, meta=meta)


EVAL_ONLY = ("eval_every", "eval_games")      # settings of the curve, not of learning: free to change on resume


def _differences(made: Dict, asked: Dict) -> List[str]:
    """The key's entries (settings by field) that differ, besides the evaluation-only settings."""
    out = sorted(k for k in asked if k != "settings" and made.get(k) != asked[k])
    theirs, ours = made.get("settings", {}), asked["settings"]
    out += [f"settings.{k}" for k in sorted(set(theirs) | set(ours))
            if k not in EVAL_ONLY and theirs.get(k) != ours.get(k)]
    return out


class _Progress(BaseCallback):
    """Progress bar, evaluation every ``eval_every`` updates, checkpoint after each update."""

    def __init__(self, run: "Run"):
        super().__init__()
        self.run = run

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        self.run.after_update()


class Run:
    """One `splash rl train` run: environment, PPO, checkpoints, curve, export."""

    def __init__(self, reward: str, out: str, settings: RLSettings = RLSettings(), init: Optional[str] = None,
                 opponents: Sequence[str] = DEFAULT_OPPONENTS, steps: int = 1_000_000, seed: int = 0,
                 restart: bool = False, progress: bool = True, label: Optional[str] = None):
        if steps <= 0:
            raise ValueError(f"--steps {steps}: the budget of agent-steps must be > 0")
        if not opponents:
            raise ValueError("no opponent given")
        self.s, self.out, self.steps, self.seed, self.progress = settings, out, int(steps), int(seed), progress
        self.cfg = settings.config()
        self.opponents = list(opponents)
        self.reward = make_reward(reward, self.cfg, settings.form, settings.gamma, settings.credit)
        self.init_path = parse_init(init)
        self.init = init_model(self.init_path, self.cfg) if self.init_path else None
        self.label = label or ("score" if reward == SCORE else os.path.basename(reward))
        self.key = _key(settings, reward if reward == SCORE else os.path.abspath(reward), self.reward.sha256,
                        self.init_path and os.path.abspath(self.init_path), self.init and self.init.sha256,
                        self.opponents, self.seed)
        self.ckpt = checkpoint_path(out)
        if restart and os.path.exists(self.ckpt):
            os.remove(self.ckpt)
        self.curve_csv = os.path.join(os.path.dirname(os.path.abspath(out)), "learning_curve.csv")

    def _env(self, offset: int) -> CTFVecEnv:
        # the games' seed moves on with the budget spent, so a resumed run plays new games
        seed = int(np.random.SeedSequence([self.seed, offset]).generate_state(1)[0])
        return CTFVecEnv(self.cfg, self.opponents, self.s.n_games, self.s.decision_steps, self.reward, seed,
                         roles=self.s.roles == "agent")

    def train(self) -> Dict[str, object]:
        """Train to the budget (resuming from the checkpoint when there is one), export, return a summary."""
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            return self._train()
        finally:
            torch.set_num_threads(threads)

    def _train(self) -> Dict[str, object]:
        s = self.s
        if self.steps < s.decision_steps:
            raise ValueError(f"--steps {self.steps}: less than one decision ({s.decision_steps} agent-steps)")
        state = load_checkpoint(self.ckpt, self.key)
        done_steps = int(state["meta"]["num_timesteps"]) * s.decision_steps if state else 0
        self.env = self._env(done_steps)
        self.model = build_ppo(self.env, s, self.init, self.seed)
        self.curve, self.wall0 = Curve(), 0.0
        if state:
            self.model.policy.load_state_dict(state["policy"])
            self.model.policy.optimizer.load_state_dict(state["optimizer"])
            self.model.num_timesteps = int(state["meta"]["num_timesteps"])
            self.model.updates_done = int(state["meta"]["updates"])
            self.curve = Curve(state["meta"]["curve"])
            self.reward.stats = RunningStats(**state["meta"]["reward_stats"])
            self.wall0 = float(state["meta"]["wall"])
        self.resumed_at = done_steps
        self.t0 = time.perf_counter()
        self._mark = (done_steps, self.t0, 0)
        total = self.steps // s.decision_steps
        os.makedirs(os.path.dirname(os.path.abspath(self.out)), exist_ok=True)
        if not self.curve.rows:
            self._evaluate()
        self.bar = tqdm(total=self.steps, initial=min(done_steps, self.steps), unit="agent-step", unit_scale=True,
                        desc=f"RL {self.label}", disable=not self.progress, leave=False)
        try:
            if self.model.num_timesteps < total:
                self.model.learn(total - self.model.num_timesteps, callback=_Progress(self), reset_num_timesteps=False)
                self.after_update(final=True)
        finally:
            self.bar.close()
        provenance = {"reward": self.reward.describe(), "init": self.init_path and os.path.basename(self.init_path),
                      "init_sha256": self.init and self.init.sha256, "opponents": self.opponents, "seed": self.seed,
                      "agent_steps": self.agent_steps, "settings": dataclasses.asdict(s)}
        files = export_policy(self.model, self.out, self.cfg, s, provenance)
        last = self.curve.rows[-1]
        # "policy" and "sha256": one entry per file, comma-separated as a team's policy spec is
        return {"out": self.out, "policy": ",".join(p for p, _ in files), "sha256": ",".join(h for _, h in files),
                "roles": s.roles, "decision_steps": s.decision_steps, "label": self.label,
                "agent_steps": self.agent_steps,
                "updates": self.model.updates_done, "wall_seconds": round(self.wall, 1),
                "resumed_at": self.resumed_at, "reward": self.reward.describe(),
                "final_eval": {k: last[k] for k in ("eval_games", "eval_wins", "eval_losses", "eval_win_rate",
                                                    "eval_mean_score")},
                "curve": self.curve_csv}

    @property
    def agent_steps(self) -> int:
        return int(self.model.num_timesteps) * self.s.decision_steps

    @property
    def wall(self) -> float:
        return self.wall0 + time.perf_counter() - self.t0

    def after_update(self, final: bool = False) -> None:
        """Called before each rollout (so after each update) and once at the end."""
        m = self.model
        if m.updates_done == 0 and not final:
            return
        last_updates = self.curve.rows[-1]["updates"] if self.curve.rows else -1
        if m.updates_done == last_updates:
            return
        if final or m.updates_done % self.s.eval_every == 0:
            self._evaluate()
        save_checkpoint(self.ckpt, m, self.key, self.curve, self.reward.stats, self.wall)
        self._postfix()
        self.bar.n = min(self.agent_steps, self.steps)
        self.bar.refresh()

    def _postfix(self) -> None:
        """steps/s of the last update, the learned return of the games finished lately, the last win rate."""
        now, steps = time.perf_counter(), self.agent_steps
        last_steps, last_time = getattr(self, "_last", (steps, now))
        self._last = (steps, now)
        recent = self.env.finished[-20:]
        row = self.curve.rows[-1] if self.curve.rows else {}
        self.bar.set_postfix(sps=f"{(steps - last_steps) / max(now - last_time, 1e-9):.0f}",
                             R=f"{np.mean([f['learned_return'] for f in recent]):.1f}" if recent else "-",
                             win_hard=f"{row['eval_win_rate']:.2f}" if row else "-", refresh=False)

    def _evaluate(self) -> None:
        m, env = self.model, self.env
        steps, now = self.agent_steps, time.perf_counter()
        s0, t0, f0 = self._mark
        finished = env.finished[f0:]
        ev = quick_eval(m, self.cfg, self.s, self.s.eval_games, self.seed + 1)
        row = {"agent_steps": steps, "updates": m.updates_done, "wall_seconds": round(self.wall, 1),
               "agent_steps_per_s": round((steps - s0) / max(now - t0, 1e-9), 1), "games_finished": len(finished),
               "mean_learned_return": round(float(np.mean([f["learned_return"] for f in finished])), 4)
               if finished else "", "train_win_rate": round(float(np.mean([f["win"] for f in finished])), 4)
               if finished else "", "eval_games": ev["games"], "eval_wins": ev["wins"], "eval_losses": ev["losses"],
               "eval_win_rate": ev["wins"] / ev["games"], "eval_mean_score": round(ev["mean_score"], 4)}
        self.curve.rows.append(row)
        self.curve.write(self.curve_csv, self.label)
        self._mark = (steps, time.perf_counter(), len(env.finished))


def train_rl(reward: str, out: str, **kwargs) -> Dict[str, object]:
    """`splash rl train` as a function (see `Run`)."""
    return Run(reward, out, **kwargs).train()
