"""pSplashAgent with runtime files (splash.runtime): a policy checked against its hash and
observation layout, and the live reward SPLASH_REWARD."""
import numpy as np
import pytest

from splash import runtime
from tests.apps.agent_helpers import commands, game_state, mail_of, make_app, posted


def _save(path, kind, cfg, out_dim, seed=0):
    rng = np.random.default_rng(seed)
    d = cfg.obs_dim
    layers = [(rng.normal(0, 0.3, (d, 16)), rng.normal(0, 0.1, 16)), (rng.normal(0, 0.3, (16, out_dim)),
                                                                      rng.normal(0, 0.1, out_dim))]
    return runtime.save_model(str(path), kind, layers, ["tanh"], runtime.obs_layout(cfg), {"test": True})


def _tick(app, field, game):
    app._pymoos.now += 0.1
    app.on_new_mail(mail_of(field, game, app._pymoos.now))
    app.iterate()


def test_vanilla_policy_file_checked_against_its_hash(tmp_path):
    field, cfg, game = game_state(steps=10)
    path = tmp_path / "vanilla.npz"
    sha = _save(path, "vanilla_policy", cfg, 4)
    app = make_app("  policy_sha256 = %s\n" % sha, policy="bc:%s" % path)
    assert app.model_sha == sha and posted(app, "POLICY_MODEL") == ["spec=bc:%s,sha256=%s" % (path, sha)]
    for _ in range(5):
        _tick(app, field, game)
    full, half = cfg.action_speeds
    assert commands(app) and {s for s, _ in commands(app)} <= {0.0, min(full, app.max_speed)}
    status = dict(kv.split("=", 1) for kv in posted(app, "POLICY_STATUS")[-1].split(","))
    assert status["sha256"] == sha[:16]
    with pytest.raises(ValueError, match="policy_sha256 = 00ff but bc:.* has %s" % sha):
        make_app("  policy_sha256 = 00ff\n", policy="bc:%s" % path)


def test_damaged_or_foreign_policy_files_are_refused_by_name(tmp_path):
    field, cfg, game = game_state()
    path = tmp_path / "p.npz"
    _save(path, "vanilla_policy", cfg, 4)
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    bad = tmp_path / "bad.npz"
    bad.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="policy = bc:.*bad.npz"):
        make_app(policy="bc:%s" % bad)
    three = tmp_path / "3v3.npz"
    _save(three, "vanilla_policy", field.sim_config(team_size=3), 4)
    with pytest.raises(ValueError, match="obs_layout"):
        make_app(policy="bc:%s" % three)


def test_live_reward(tmp_path):
    field, cfg, game = game_state(steps=10)
    path = tmp_path / "reward.npz"
    sha = _save(path, "reward", cfg, 1, seed=3)
    app = make_app("  reward = %s\n" % path, policy="heuristic:hard")
    assert posted(app, "POLICY_MODEL")[0].endswith("reward_sha256=%s" % sha)
    model = runtime.load_model(str(path))
    for _ in range(3):
        _tick(app, field, game)
        blue = app.tracker.observation(app._pymoos.now)[:2]        # the team's two players
        want = float(model.forward(model.normalize(blue)).mean())
        assert posted(app, "SPLASH_REWARD")[-1] == pytest.approx(want)
    policy_file = tmp_path / "pol.npz"
    _save(policy_file, "vanilla_policy", cfg, 4)
    with pytest.raises(ValueError, match="reward = .*pol.npz: .*kind"):
        make_app("  reward = %s\n" % policy_file)


@pytest.mark.parametrize("form", ["bc:%s", "policy:%s", "%s"])
def test_options_policy_posts_the_option(tmp_path, form):
    """A policy file named any way the spec language allows (the README passes a bare path)."""
    from splash.options import OPTIONS
    field, cfg, game = game_state(steps=10)
    path = tmp_path / "options.npz"
    _save(path, "options_policy", cfg, len(OPTIONS))
    app = make_app(policy=form % path)
    for _ in range(5):
        _tick(app, field, game)
    assert commands(app) and set(posted(app, "SPLASH_OPTION")) <= set(OPTIONS) | {"auto_return"}


def test_options_policy_file_checked_against_its_hash(tmp_path):
    from splash.options import OPTIONS
    field, cfg, game = game_state(steps=10)
    path = tmp_path / "options.npz"
    sha = _save(path, "options_policy", cfg, len(OPTIONS))
    app = make_app("  policy_sha256 = %s\n" % sha, policy="bc:%s" % path)
    assert app.model_sha == sha and posted(app, "POLICY_MODEL") == ["spec=bc:%s,sha256=%s" % (path, sha)]
    with pytest.raises(ValueError, match="policy_sha256 = 00ff but bc:.* has %s" % sha):
        make_app("  policy_sha256 = 00ff\n", policy="bc:%s" % path)
