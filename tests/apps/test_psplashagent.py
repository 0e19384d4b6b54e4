"""pSplashAgent tick by tick (no network): observe / decide / act, and each safety duty of
field.md A.6.3 as the issue lists them."""
import math

import numpy as np
import pytest
from click.testing import CliRunner

from moos_missions.apps.psplashagent import COMMAND_VARS, NEVER_WRITTEN, SplashAgent, clamp_command
from moos_missions.cli import mission as mission_group
from moos_missions.moos.mission import MissionFile
from splash.ctf.actions import action_map, actions_to_commands
from splash.ctf.policy import make_policy
from tests.apps.agent_helpers import Msg, angle_diff, commands, game_state, mail_of, make_app, posted

COMMAND_NAMES = set(COMMAND_VARS["helm"]) | set(COMMAND_VARS["direct"]) | {"FLAG_GRAB_REQUEST"}


def _tick(app, mail=(), dt=0.1):
    app._pymoos.now += dt
    if mail:
        app.on_new_mail(list(mail))
    app.iterate()


def _feed(app, field, game, **kw):
    _tick(app, mail_of(field, game, app._pymoos.now + 0.1, **kw), dt=0.1)


@pytest.mark.parametrize("field_name", ["popolopen", "charles-2025", "wp-2025"])
@pytest.mark.parametrize("spec", ["attacker:easy", "defender:hard", "heuristic:hard"])
def test_commands_follow_the_policy_on_the_simulators_observation(field_name, spec):
    field, cfg, game = game_state(field_name, steps=25)
    app = make_app(policy=spec, field=field_name)
    reference = make_policy(spec, cfg, 0, 1, 0)
    table = action_map(cfg)
    for _ in range(5):
        _feed(app, field, game)
        sim_obs = game.observe(normalized=False)[0]
        np.testing.assert_allclose(app.tracker.observation(app._pymoos.now), sim_obs, atol=0.05)
        speed, rel = actions_to_commands(table, reference.act(sim_obs[:1]))
        got_speed, got_heading = commands(app)[-1]
        assert got_speed == pytest.approx(min(float(speed[0]), app.max_speed))
        want = (float(field.heading_to_moos(game.heading[0, 0])) + float(rel[0])) % 360
        assert angle_diff(got_heading, want) < 0.02
        assert 0 <= got_heading < 360
        game.step(np.full((1, 4), 16))
    assert posted(app, "ACTION")[-1] == "CONTROL"
    assert posted(app, "RLA_ACTION_COUNT")[-1] == 5.0
    assert posted(app, "POLICY_HEARTBEAT")[-1] == 5.0


def test_nothing_is_commanded_until_every_input_is_fresh():
    field, cfg, game = game_state()
    app = make_app()
    mail = mail_of(field, game, app._pymoos.now)
    without_red_two = [m for m in mail if m.key() != "NODE_REPORT_RED_TWO"]
    for _ in range(5):
        _tick(app, without_red_two)
    assert not COMMAND_NAMES & {n for n, _ in app.comms.posts}
    assert app.state == "waiting" and "NODE_REPORT_RED_TWO (never)" in app.problems
    assert posted(app, "POLICY_MODEL") == ["spec=attacker:easy,sha256=none"]   # the hash, once at start
    assert "state=waiting" in posted(app, "POLICY_STATUS")[-1]
    _tick(app, [m for m in mail_of(field, game, app._pymoos.now + 0.1) if m.key() == "NODE_REPORT_RED_TWO"])
    assert len(commands(app)) == 1 and app.state == "acting"
    # FLAG_SUMMARY is required too (posted on change only: seen once is enough)
    app2 = make_app()
    _tick(app2, [m for m in mail_of(field, game, app2._pymoos.now) if m.key() != "FLAG_SUMMARY"])
    assert not commands(app2) and "FLAG_SUMMARY (never)" in app2.problems


@pytest.mark.parametrize("dropped, limit", [("NAV_X", "nav_stale"), ("NODE_REPORT_RED_ONE", "report_stale")])
def test_stale_inputs_stop_the_policy_with_the_safe_command_once(dropped, limit):
    field, cfg, game = game_state()
    app = make_app("  nav_stale = 1\n  report_stale = 2\n")
    _feed(app, field, game)
    assert commands(app) and commands(app)[-1][0] > 0
    n = len(commands(app))
    for _ in range(40):          # 4 s of ticks with the one input never updated again
        _tick(app, [m for m in mail_of(field, game, app._pymoos.now + 0.1) if m.key() != dropped])
    new = commands(app)[n:]
    # commands continued while the input was younger than its limit, then exactly one safe command
    assert new[-1][0] == 0.0 and app.state == "stale" and all(s > 0 for s, _ in new[:-1])
    age_limit = getattr(app, limit)
    assert len(new) == pytest.approx(age_limit / 0.1, abs=1.5)
    assert any(e.startswith("safe command: stale inputs: %s" % dropped) for e in posted(app, "POLICY_EVENT"))
    assert posted(app, "ACTION")[-1] == "CONTROL"
    # fresh again: acting again
    _feed(app, field, game)
    assert app.state == "acting" and commands(app)[-1][0] > 0


def test_every_command_is_clamped_and_nan_inf_become_the_safe_command():
    assert clamp_command(9.0, -10.0, 2.0) == ((2.0, 350.0), "")
    assert clamp_command(-1.0, 720.0, 2.0) == ((0.0, 0.0), "")
    assert clamp_command(1.0, -1e-18, 2.0)[0].heading < 360.0
    assert clamp_command(float("nan"), 0.0, 2.0)[0] is None
    assert clamp_command(1.0, float("inf"), 2.0)[0] is None
    assert clamp_command("fast", 0.0, 2.0)[0] is None
    field, cfg, game = game_state()
    app = make_app("  max_speed = 1.2\n")

    class Scripted:
        def __init__(self, outputs):
            self.outputs = list(outputs)

        def act(self, raw):
            return np.array([self.outputs.pop(0)])

    app.policy = Scripted([[5.0, -200.0], [float("nan"), 10.0], [1.0, float("inf")], [-3.0, 0.0]])
    for _ in range(4):
        _feed(app, field, game)
    speeds = [s for s, _ in commands(app)]
    assert speeds == [1.2, 0.0, 0.0, 0.0]
    heading0 = float(field.heading_to_moos(game.heading[0, 0]))
    assert angle_diff(commands(app)[0][1], heading0 - 200.0) < 1e-9
    assert all(0 <= h < 360 for _, h in commands(app))
    assert app.invalid_commands == 2
    assert sum(e.startswith("safe command: invalid command") for e in posted(app, "POLICY_EVENT")) == 2


def test_configurable_safe_command():
    field, cfg, game = game_state()
    app = make_app("  safe_speed = 0.3\n  safe_action = DEFEND_E\n  nav_stale = 0.5\n")
    _feed(app, field, game)
    for _ in range(10):
        _tick(app, [m for m in mail_of(field, game, app._pymoos.now) if not m.key().startswith("NAV")])
    assert posted(app, "ACTION")[-1] == "DEFEND_E" and posted(app, "RLA_SPEED")[-1] == 0.3


def test_an_exception_posts_the_safe_command_once_and_exits():
    field, cfg, game = game_state()
    app = make_app()
    _feed(app, field, game)

    class Broken:
        def act(self, raw):
            raise ZeroDivisionError("boom")

    app.policy = Broken()
    _feed(app, field, game)
    assert commands(app)[-1][0] == 0.0 and app._quit.is_set()
    assert app.failure == "exception: ZeroDivisionError: boom"
    n = len(app.comms.posts)
    app.on_shutdown()                       # what run() does next: nothing more to command
    assert not COMMAND_NAMES & {name for name, _ in app.comms.posts[n:]}


def test_lost_connection_and_shutdown_post_the_safe_command_once():
    field, cfg, game = game_state()
    app = make_app()
    _feed(app, field, game)
    app.on_shutdown()                       # SIGINT/SIGTERM/ktm all end in stop() -> on_shutdown
    assert commands(app)[-1][0] == 0.0
    assert posted(app, "POLICY_EVENT")[-1] == "stopped: shutdown"
    n = len(commands(app))
    app.on_shutdown()
    assert len(commands(app)) == n           # once
    lost = make_app()
    _feed(lost, field, game)
    lost.comms.up = False
    lost._tick_once()
    assert lost.failure == "lost the MOOSDB connection" and lost._quit.is_set()
    idle = make_app()                        # never acted: shutdown commands nothing
    idle.on_shutdown()
    assert not commands(idle)


def test_never_writes_deploy_override_or_driver_variables():
    field, cfg, game = game_state(steps=30)
    for mode in ("helm", "direct"):
        app = make_app("  mode = %s\n  nav_stale = 0.5\n" % mode)
        for k in range(20):
            mail = mail_of(field, game, app._pymoos.now)
            _tick(app, mail if k < 10 else [m for m in mail if m.key() != "NAV_X"])
        app.on_shutdown()
        written = {n for n, _ in app.comms.posts}
        assert not written & NEVER_WRITTEN
        assert written <= app.allowed | {"APPCAST"}
        if mode == "helm":
            assert "RLA_SPEED" in written and not {"DESIRED_SPEED", "DESIRED_HEADING"} & written
        else:
            assert {"DESIRED_SPEED", "DESIRED_HEADING"} <= written and not {"RLA_SPEED", "ACTION"} & written
        for name in NEVER_WRITTEN:
            with pytest.raises(RuntimeError, match="may not write"):
                app.post(name, "true")


def test_one_bad_or_unexpected_message_does_not_drop_the_batch():
    field, cfg, game = game_state()
    app = make_app()
    mail = mail_of(field, game, app._pymoos.now)
    nav_x = [m for m in mail if m.key() == "NAV_X"][0]
    batch = [Msg("DEPLOY_ALL", "FALSE", app._pymoos.now), Msg("NODE_REPORT_RED_ONE", "NAME=red_one,X=oops", 0.0),
             Msg("FLAG_SUMMARY", "x=1,y=2 # garbage", 0.0)] + mail
    _tick(app, batch)
    assert app.bad_mail == 2 and app.ignored["DEPLOY_ALL"] == 1
    assert app.tracker.nav["NAV_X"] == nav_x.double() and commands(app)
    assert "skipped NODE_REPORT_RED_ONE: NODE_REPORT_RED_ONE: field X='oops' is not a number" in \
        app.appcast.run_warnings


def test_flag_grab_request_and_automatic_return_home():
    field, cfg, game = game_state()
    app = make_app("  max_speed = 1.8\n")
    # blue_one (slot 0) just next to the red flag home, untagged, nobody holds a flag
    game.pos[0, 0] = (21.0, 40.0)
    _feed(app, field, game)
    assert posted(app, "FLAG_GRAB_REQUEST") == ["vname=blue_one"]
    _feed(app, field, game)
    assert len(posted(app, "FLAG_GRAB_REQUEST")) == 1           # at most once a second
    app._pymoos.now += 1.0
    _feed(app, field, game, holders={"red": "blue_two"})        # a teammate has the flag: no request
    assert len(posted(app, "FLAG_GRAB_REQUEST")) == 1
    # carrying the red flag back on blue's own side: straight to the blue flag at max speed
    game.pos[0, 0] = (100.0, 10.0)
    _feed(app, field, game, holders={"red": "blue_one"})
    speed, heading = commands(app)[-1]
    x, y = field.to_moos(100.0, 10.0)
    want = math.degrees(math.atan2(field.blue_flag[0] - x, field.blue_flag[1] - y)) % 360
    assert speed == 1.8 and angle_diff(heading, want) < 1e-6
    assert posted(app, "SPLASH_OPTION")[-1] == "auto_return"


def test_status_appcast_and_latency():
    field, cfg, game = game_state()
    app = make_app()
    for _ in range(3):
        _feed(app, field, game)
    status = dict(kv.split("=", 1) for kv in posted(app, "POLICY_STATUS")[-1].split(","))
    assert status["state"] == "acting" and status["policy"] == "attacker:easy" and status["sha256"] == "none"
    assert float(status["age_NAV_X"]) >= 0 and "age_NODE_REPORT_RED_TWO" in status
    p50, p99 = app.latency_percentiles()
    assert 0 < p50 <= p99
    report = app.build_report()
    assert "NODE_REPORT_RED_TWO" in report and "decision p50" in report


def test_configuration_errors_name_the_setting():
    with pytest.raises(ValueError, match="mode = fly is not one of helm, direct"):
        make_app("  mode = fly\n")
    with pytest.raises(ValueError, match="policy = heuristic:brilliant: unknown policy spec"):
        make_app(policy="heuristic:brilliant")
    with pytest.raises(ValueError, match="policy_sha256 = abc but attacker:easy has none"):
        make_app("  policy_sha256 = abc\n")
    with pytest.raises(ValueError, match="field = nowhere is not one of"):
        make_app(field="nowhere")
    with pytest.raises(ValueError, match="vehicle 'green_one' is not one of the players"):
        make_app(vname="green_one")
    with pytest.raises(ValueError, match="ProcessConfig pSplashAgent: CTFConfig.profile: 'boat' is not one of"):
        make_app("  profile = boat\n")
    with pytest.raises(ValueError, match="nav_stale = -1 must be a number >= 0"):
        make_app("  nav_stale = -1\n")
    bad = "Community = blue_one\nProcessConfig = pSplashAgent\n{\n  policy = noop\n}\n"
    with pytest.raises(ValueError, match="no field: give field = <preset>"):
        SplashAgent(MissionFile.read(bad))


def test_cli_help_example_interface_and_clean_errors(tmp_path):
    runner = CliRunner()
    result = runner.invoke(mission_group, ["agent", "--help"])
    assert result.exit_code == 0 and "BHV_RLAgent" in result.output
    example = runner.invoke(mission_group, ["agent", "--example"]).output
    mission = tmp_path / "m.moos"
    mission.write_text("Community = red_two\n" + example)
    app = SplashAgent(MissionFile.read(mission))                 # the example is a ready block
    assert not app.appcast.config_warnings and app.vname == "blue_one" and app.field.name == "popolopen"
    interface = runner.invoke(mission_group, ["agent", "--interface"]).output
    for name in ("RLA_SPEED", "RLA_HEADING", "FLAG_GRAB_REQUEST", "POLICY_HEARTBEAT", "NODE_REPORT_<NAME>",
                 "CANTAG_SUMMARY", "SPLASH_REWARD"):
        assert name in interface
    mission.write_text("Community = red_two\nProcessConfig = pSplashAgent\n{\n field = popolopen\n mode = x\n}\n")
    result = runner.invoke(mission_group, ["agent", str(mission)])
    assert result.exit_code == 1 and "mode = x is not one of" in result.output and "Traceback" not in result.output


def test_runs_without_torch():
    """Boat code: the app imports, configures and acts with torch unimportable."""
    import subprocess
    import sys
    code = ("import sys; sys.modules['torch'] = None\n"
            "from tests.apps.agent_helpers import make_app, game_state, mail_of, commands\n"
            "field, cfg, game = game_state()\n"
            "app = make_app('  boat = abe\\n')\n"
            "app.on_new_mail(mail_of(field, game, app._pymoos.now)); app.iterate()\n"
            "assert commands(app), app.problems\n"
            "assert 'torch' not in [m for m in sys.modules if sys.modules[m] is not None]\n"
            "print(app.comms.posts[0])\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                         cwd=str(__import__("pathlib").Path(__file__).resolve().parents[2]))
    assert out.returncode == 0, out.stderr
    assert "boat=abe" in out.stdout


@pytest.mark.parametrize("spec", ["option:attack", "option:guard", "demonstrator"])
def test_options_level_specs_post_their_option(spec):
    """An options policy: the option's intra-option policy gives the command; its name is posted."""
    from splash.options import OPTIONS, option_commands
    field, cfg, game = game_state("charles-2025", steps=20)
    app = make_app(policy=spec, field="charles-2025")
    for _ in range(4):
        _feed(app, field, game)
        option = posted(app, "SPLASH_OPTION")[-1]
        assert option in OPTIONS or option == "auto_return"
        if option != "auto_return":
            own = app.tracker.observation(app._pymoos.now)[:1]
            speed, rel = option_commands(cfg, np.array([OPTIONS.index(option)]), own)
            got_speed, got_heading = commands(app)[-1]
            assert got_speed == pytest.approx(min(max(float(speed[0]), 0.0), app.max_speed))
            want = (float(field.heading_to_moos(game.heading[0, 0])) + float(rel[0])) % 360
            assert angle_diff(got_heading, want) < 0.02
    if spec.startswith("option:"):
        assert set(posted(app, "SPLASH_OPTION")) <= {spec.split(":")[1], "auto_return"}


def test_staleness_limits_have_a_real_time_floor_under_time_warp():
    text = ("Community = blue_one\nMOOSTimeWarp = 10\nProcessConfig = pSplashAgent\n{\n  field = popolopen\n"
            "  nav_stale = 1.5\n  report_stale = 8\n}\n")
    app = SplashAgent(MissionFile.read(text))
    assert (app.nav_stale, app.report_stale) == (5.0, 8.0)        # 0.5 real s x warp 10 = 5 MOOS s
    assert make_app("  nav_stale = 1\n").nav_stale == 1.0         # warp 1: the limit as configured


def test_near_the_boundary_the_boat_is_handed_to_a_moos_mode():
    field, cfg, game = game_state()
    app = make_app("  boundary_margin = 3\n  boundary_action = DEFEND_MED\n")
    for y, handed in [(40.0, False), (1.0, True), (4.5, True), (6.0, False)]:
        game.pos[0, 0] = (100.0, y)
        n = len(commands(app))
        _feed(app, field, game)
        assert app.handed_back == handed
        assert (len(commands(app)) == n) == handed            # no RLA_* while the helm's mode drives
        assert posted(app, "ACTION")[-1] == ("DEFEND_MED" if handed else "CONTROL")
    events = posted(app, "POLICY_EVENT")
    assert events[0] == "handed to DEFEND_MED: 1.0 m from the boundary"
    assert events[1] == "back in the field (6.0 m from the boundary): policy drives"
    app.on_shutdown()
    with pytest.raises(ValueError, match="helm mode only"):
        make_app("  boundary_margin = 3\n  mode = direct\n")
