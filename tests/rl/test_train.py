"""`splash.rl`: PPO learns from the reward file's values alone, the export is the torch actor, bad input
is refused by name, a run resumes from its checkpoint."""
import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from splash.cli import main
from splash.ctf.match import run_match
from splash.rl.train import RLSettings, Run, build_ppo, export_policy, torch_logits
from splash.runtime import load_model
from tests.rl.helpers import CFG, distance_reward, random_options_policy

TINY = RLSettings(n_games=8, n_steps=8, batch_size=128, n_epochs=4, lr=1e-3, ent_coef=0.0, target_kl=None,
                  eval_every=100, eval_games=1, max_time=30.0, hidden=(32, 32))


def _home_distance(policy_file: str) -> float:
    """Blue's mean distance to the own flag home at the end of a 30 s game of the file's policy vs an idle
    red team (at the start it is 27 m; the option that goes there, retreat, ends at 8 m, guard at 14, attack at 59)."""
    res = run_match(CFG, [f"bc:{policy_file}"] * 2, ["noop"] * 2, n_games=2, seed=3, trace_game=1)
    pos = np.asarray(res.trace.arrays["pos"])[-1, 0, :2]     # (blue agents, 2)
    return float(np.linalg.norm(pos - CFG.flag_home[0], axis=-1).mean())


def test_the_learner_goes_where_the_reward_file_pays(tmp_path):
    """Two reward files, one paying for the own flag's home spot, one for being far from it: each
    policy goes where its file pays (the true score plays no part: red is idle, nobody scores)."""
    dist = {}
    for name, sign in (("near", -1.0), ("far", 1.0)):
        reward = distance_reward(tmp_path / f"{name}.npz", sign)
        out = tmp_path / name / "policy.npz"
        Run(reward, str(out), settings=TINY, opponents=["noop"], steps=8 * 2 * 8 * 10 * 12, seed=0,
            progress=False).train()
        dist[name] = _home_distance(str(out))
    assert dist["near"] < 20.0 < 40.0 < dist["far"], dist   # both started 27 m away


def test_export_is_the_torch_actor_and_loads_without_torch(tmp_path):
    init = random_options_policy(tmp_path / "bc.npz", hidden=(24, 24))
    run = Run("score", str(tmp_path / "rl" / "policy.npz"), settings=TINY, init=f"bc:{init}", steps=1, seed=0,
              progress=False)
    env = run._env(0)
    model = build_ppo(env, dataclasses.replace(run.s, value_warmup=1), run.init, 0)
    x = env.games.normalized(env.games.obs)
    # started from the file: the actor's logits are the file's
    assert np.allclose(torch_logits(model, x), load_model(init).forward(x), atol=1e-5)
    model.learn(env.num_envs * TINY.n_steps)              # the value warm-up: the actor stays the file's
    assert np.allclose(torch_logits(model, x), load_model(init).forward(x), atol=1e-5)
    model.learn(env.num_envs * TINY.n_steps)              # now the actor moves off the file's
    path = str(tmp_path / "exported.npz")
    export_policy(model, path, CFG, TINY, {"test": True})
    exported = load_model(path, kind="options_policy")
    assert exported.meta["decision_steps"] == TINY.decision_steps
    assert not np.allclose(exported.forward(x), load_model(init).forward(x), atol=1e-3)
    np.testing.assert_allclose(exported.forward(x), torch_logits(model, x), atol=1e-5)
    np.save(tmp_path / "x.npy", x)
    code = ("import sys; sys.modules['torch'] = None\n"
            "import numpy as np\n"
            "from splash.ctf.config import CTFConfig\n"
            "from splash.ctf.policy import make_policy\n"
            "from splash.runtime import load_model\n"
            f"m = load_model({path!r}); x = np.load({str(tmp_path / 'x.npy')!r})\n"
            f"np.save({str(tmp_path / 'y.npy')!r}, m.forward(x))\n"
            "cfg = CTFConfig(max_time=30.0, max_score=2, varied_start=True)\n"
            f"p = make_policy('bc:{path}', cfg, 0, 3, 0); print(p.act(np.zeros((3, cfg.obs_dim))).shape)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "(3, 2)"
    np.testing.assert_allclose(np.load(tmp_path / "y.npy"), torch_logits(model, x), atol=1e-5)


def test_the_runtime_holds_an_rl_choice_for_its_decision_steps(tmp_path):
    from splash.runtime.policy import BCOptionChooser

    path = random_options_policy(tmp_path / "p.npz", meta={"decision_steps": 3})
    chooser = BCOptionChooser(load_model(path), CFG)
    rng = np.random.default_rng(0)
    raws = [rng.uniform(-1, 1, (50, CFG.obs_dim)) for _ in range(7)]
    got = [chooser(r, r) for r in raws]       # bounds agree: the second argument is what the net reads
    fresh = [BCOptionChooser(load_model(path), CFG)._choose(r, r) for r in raws]
    for t in range(7):
        np.testing.assert_array_equal(got[t], fresh[3 * (t // 3)])
    assert any((fresh[0] != fresh[k]).any() for k in (1, 2))    # the held choice is not just a constant
    chooser.reset(np.array([0, 1]))
    after = chooser(raws[1], raws[1])
    np.testing.assert_array_equal(after[:2], fresh[1][:2])
    np.testing.assert_array_equal(after[2:], fresh[6][2:])
    bad = random_options_policy(tmp_path / "bad.npz", meta={"decision_steps": 0})
    with pytest.raises(ValueError, match="decision_steps"):
        run_match(CFG, [f"bc:{bad}"] * 2, ["noop"] * 2)


def _train_cli(tmp_path, *args):
    return CliRunner().invoke(main, ["rl", "train", "--out", str(tmp_path / "o" / "policy.npz"), "--games", "2",
                                     "--max-time", "30", "--no-progress", *args])


def test_bad_input_is_named(tmp_path):
    reward = distance_reward(tmp_path / "r.npz", -1.0)
    policy = random_options_policy(tmp_path / "p.npz")
    wide = random_options_policy(tmp_path / "wide.npz", cfg=dataclasses.replace(CFG, max_score=10))
    three = distance_reward(tmp_path / "r3.npz", -1.0, cfg=dataclasses.replace(CFG, team_size=3))
    cases = [
        (["--reward", policy], "kind is 'options_policy', expected 'reward'"),
        (["--reward", three], "obs_layout"),
        (["--reward", str(tmp_path / "missing.npz")], "no such file"),
        (["--reward", reward, "--init", f"bc:{wide}"], "obs_layout.high differs"),
        (["--reward", reward, "--init", f"bc:{reward}"], "kind is 'reward', expected 'options_policy'"),
        (["--reward", reward, "--init", "vanilla:x.npz"], "--init"),
        (["--reward", reward, "--opponent", "heuristic:impossible"], "heuristic:impossible"),
        (["--reward", reward, "--steps", "0"], "--steps"),
        (["--reward", reward, "--steps", "-5"], "--steps"),
        (["--reward", reward, "--steps", "5"], "--steps 5: less than one decision (10 agent-steps)"),
        (["--reward", reward, "--decision-steps", "301"], "a hold longer than a game (300 engine steps)"),
    ]
    for args, message in cases:
        res = _train_cli(tmp_path, *args)
        assert res.exit_code == 2, (args, res.output)
        assert message in res.output, (args, res.output)
    for args in (["--reward", policy], ["--reward", reward, "--init", f"bc:{wide}"]):
        assert (policy if args[1] == policy else wide) in _train_cli(tmp_path, *args).output


def test_resume_continues_from_the_checkpoint(tmp_path):
    reward = distance_reward(tmp_path / "r.npz", -1.0)
    s = dataclasses.replace(TINY, n_games=2, batch_size=32, eval_every=1)
    per_update = s.agent_steps_per_update()
    out = str(tmp_path / "run" / "policy.npz")
    first = Run(reward, out, settings=s, opponents=["noop"], steps=2 * per_update, progress=False).train()
    assert first["agent_steps"] == 2 * per_update and first["resumed_at"] == 0
    again = Run(reward, out, settings=s, opponents=["noop"], steps=4 * per_update, progress=False).train()
    assert again["resumed_at"] == 2 * per_update and again["agent_steps"] == 4 * per_update
    rows = open(tmp_path / "run" / "learning_curve.csv").read().splitlines()
    assert [int(r.split(",")[1]) for r in rows[1:]] == [0, 1, 2, 3, 4]
    with pytest.raises(ValueError, match=r"checkpoint of another run \(differs in settings.lr\)"):
        Run(reward, out, settings=dataclasses.replace(s, lr=0.5), opponents=["noop"], steps=8 * per_update,
            progress=False).train()
    # the curve's cadence is not learning: a resume may change it
    later = Run(reward, out, settings=dataclasses.replace(s, eval_every=2), opponents=["noop"], steps=5 * per_update,
                progress=False).train()
    assert later["resumed_at"] == 4 * per_update and later["agent_steps"] == 5 * per_update
    res = _train_cli(tmp_path, "--reward", reward, "--opponent", "noop", "--steps", str(per_update), "--json",
                     "--eval-games", "1")
    assert res.exit_code == 0, res.output
    summary = json.loads(res.output.strip().splitlines()[-1])
    assert load_model(summary["out"]).meta["provenance"]["reward"]["sha256"] == load_model(reward).sha256
    assert (tmp_path / "o" / "learning_curve.png").exists()


def test_per_agent_roles_export_one_file_per_agent_each_its_torch_actor(tmp_path):
    """With --roles agent the actor also reads a one-hot of the agent index; it starts as the BC file for
    every agent, and exports one ordinary options file per agent (the one-hot folded into the first
    bias) that reproduces the torch actor for that agent and refuses another agent's slot."""
    from splash.bc.evaluate import evaluate_bc
    from splash.rl.train import policy_paths

    s = dataclasses.replace(TINY, roles="agent", value_warmup=0)
    init = random_options_policy(tmp_path / "bc.npz", hidden=(24, 24))
    out = str(tmp_path / "rl" / "policy.npz")
    run = Run("score", out, settings=s, init=f"bc:{init}", steps=1, seed=0, progress=False)
    env = run._env(0)
    assert env.observation_space.shape == (CFG.obs_dim + 2,)
    model = build_ppo(env, s, run.init, 0)
    x = env.games.normalized(env.games.obs)
    for agent in (0, 1):
        assert np.allclose(torch_logits(model, x, agent), load_model(init).forward(x), atol=1e-5)
    model.learn(2 * env.num_envs * s.n_steps)
    files = export_policy(model, out, CFG, s, {"test": True})
    assert [p for p, _ in files] == policy_paths(out, s) == [str(tmp_path / "rl" / f"policy.agent{k}.npz")
                                                             for k in (0, 1)]
    for agent, (path, sha) in enumerate(files):
        m = load_model(path, kind="options_policy")
        assert m.sha256 == sha and m.meta["team_agent"] == agent and m.layers[0][0].shape[0] == CFG.obs_dim
        np.testing.assert_allclose(m.forward(x), torch_logits(model, x, agent), atol=1e-5)
    assert not np.allclose(torch_logits(model, x, 0), torch_logits(model, x, 1), atol=1e-4)
    team = ",".join(p for p, _ in files)
    ev = evaluate_bc(team, games=2, opponent="noop", max_time=30.0).summary()
    assert ev["games"] == 2 and ev["sha256"] == ",".join(h for _, h in files)
    with pytest.raises(ValueError, match="team_agent is 1"):
        run_match(CFG, [f"bc:{files[1][0]}", f"bc:{files[0][0]}"], ["noop"] * 2)
    res = CliRunner().invoke(main, ["policy", "eval", f"{team},{tmp_path / 'missing.npz'}", "--games", "1"])
    assert res.exit_code == 2 and "missing.npz" in res.output


def test_an_init_temperature_softens_the_start_and_keeps_its_choice(tmp_path):
    """--init at temperature T: the actor starts at the file's logits / T (the same greedy choice,
    more for PPO to compare); T must be > 0."""
    s = dataclasses.replace(TINY, init_temperature=3.0)
    init = random_options_policy(tmp_path / "bc.npz", hidden=(24, 24))
    run = Run("score", str(tmp_path / "rl" / "policy.npz"), settings=s, init=f"bc:{init}", steps=1, progress=False)
    env = run._env(0)
    x = env.games.normalized(env.games.obs)
    logits = torch_logits(build_ppo(env, s, run.init, 0), x)
    np.testing.assert_allclose(logits, load_model(init).forward(x) / 3.0, atol=1e-5)
    np.testing.assert_array_equal(logits.argmax(1), load_model(init).forward(x).argmax(1))
    with pytest.raises(ValueError, match="init_temperature: 0.0 must be > 0"):
        dataclasses.replace(TINY, init_temperature=0.0)


def test_a_hold_without_gamma_keeps_0_99_a_second():
    from splash.rl.cli import _settings

    assert _settings().gamma == 0.99
    assert _settings(decision_steps=100).gamma == pytest.approx(0.904382, abs=1e-6)
    assert _settings(decision_steps=100, gamma=0.95).gamma == 0.95
