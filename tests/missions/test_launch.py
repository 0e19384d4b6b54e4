"""Mission launch (rendering, conventions, refusals) and the backseat preflight against our MOOSDB."""
import time

import pytest
from click.testing import CliRunner

from moos_missions.launch.launch import LaunchError, bhv_actions, render_shoreside, render_vehicle
from moos_missions.missions.field import FIELDS, Field
from moos_missions.launch.preflight import read_vars, run_checks
from moos_missions.moos import pymoos
from moos_missions.moos.db import MOOSDB
from moos_missions.moos.mission import MissionFile
from splash.cli import main as splash_main


def test_vehicle_follows_the_role_port_and_boat_ip_tables(tmp_path):
    r = render_vehicle(str(tmp_path), "Cal", "red_two", "192.168.1.199", "p.npz")
    moos = MissionFile.read(str(tmp_path / "targ_red_two.moos"), strict=True)
    assert moos.value("ServerPort") == "9012" and moos.value("Community") == "red_two"
    assert moos.process_config("pShare")["input"] == "route = 192.168.16.100:9312"
    assert moos.process_config("iM300")["ip_addr"] == "192.168.16.1"
    assert moos.process_config("uFldNodeBroker")["try_shore_host"] == "pshare_route=192.168.1.199:9300"
    assert moos.process_config("pLogger")["File"] == "LOG_CAL_RED_TWO"
    assert not moos.has_process_config("uSimMarineV22")
    bhv = (tmp_path / "targ_red_two.bhv").read_text()
    assert "nostarve = RLA_SPEED, RLA_HEADING, 2" in bhv and "BHV_OpRegionRecover" in bhv
    assert r.command == ["pAntler", str(tmp_path / "targ_red_two.moos")]
    sim = render_vehicle(str(tmp_path), "cal", "red_two", "192.168.1.199", "p.npz", sim=True, warp=10)
    moos = MissionFile.read(list(sim.files)[0], strict=True)
    assert moos.has_process_config("uSimMarineV22") and not moos.has_process_config("iM300")
    assert moos.value("MOOSTimeWarp") == "10"
    # `simulation = true` keeps pMarinePIDV22 stale for ever (its stale flag is cleared only by the check it skips)
    assert moos.process_config("pMarinePIDV22").get("simulation") is None
    heartbeat = [b for b in ("pDeadManPost_shore", "pDeadManPost_policy") if moos.has_process_config(b)]
    assert len(heartbeat) == 2


@pytest.mark.parametrize("kwargs, word", [
    (dict(warp=10.0), "--warp 10 without --sim"), (dict(boat="zed"), "--boat zed"),
    (dict(role="green_one"), "--role green_one"), (dict(shore=""), "--shore is required"),
    (dict(shore="300.1.1.1"), "not an IPv4"), (dict(safe_action="DEFEND_MED"), "defines no mode for it"),
    (dict(players="blue_one,red_one,red_two"), "as many blue as red"),
    (dict(role="blue_two", players="blue_one,red_one"), "not among --players")])
def test_launch_refusals(tmp_path, kwargs, word):
    args = dict(outdir=str(tmp_path), boat="abe", role="blue_one", shore="192.168.14.199", policy="p.npz")
    args.update(kwargs)
    with pytest.raises(LaunchError, match=word):
        render_vehicle(**args)


def test_shoreside_and_cli_dry_run(tmp_path):
    render_shoreside(str(tmp_path), "192.168.14.199")
    shore = MissionFile.read(str(tmp_path / "targ_shoreside.moos"), strict=True)
    assert shore.process_config("pShare")["input"] == "route = 192.168.14.199:9300"
    for app in ("uFldShoreBroker", "uFldNodeComms", "uFldTagManager", "uFldFlagManager", "pLogger"):
        assert shore.has_process_config(app)
    run = CliRunner().invoke(splash_main, ["mission", "launch", "vehicle", "--boat", "abe", "--role", "blue_one",
                                           "--shore", "192.168.14.199", "--policy", "heuristic:easy", "--sim",
                                           "--warp", "10", "--engine", "python", "--outdir", str(tmp_path),
                                           "--dry-run"])
    assert run.exit_code == 0, run.output
    assert "would start: (python community) %s" % (tmp_path / "targ_blue_one.python.moos") in run.output
    assert "--shore is required" not in run.output
    python = MissionFile.read(str(tmp_path / "targ_blue_one.python.moos"), strict=True)
    # --sim: this host, whatever the boat (one machine hosts the game)
    assert python.value("ServerPort") == "9015" and python.value("ServerHost") == "127.0.0.1"
    refused = CliRunner().invoke(splash_main, ["mission", "launch", "vehicle", "--boat", "abe", "--role", "blue_one",
                                               "--shore", "1.2.3.4", "--policy", "heuristic:easy", "--warp", "4",
                                               "--dry-run"])
    assert refused.exit_code == 2 and "without --sim" in refused.output


def test_preflight_reads_the_vehicle_db(tmp_path):
    db = MOOSDB(port=0, community="blue_one")
    with db.running_in_thread() as port:
        mission = tmp_path / "targ_blue_one.moos"
        mission.write_text("ServerHost = 127.0.0.1\nServerPort = %d\nCommunity = blue_one\nMOOSTimeWarp = 1\n"
                           "LatOrigin = 42.358436\nLongOrigin = -71.087448\n" % port)
        feed = pymoos.comms()
        feed.set_on_connect_callback(lambda: True)
        feed.run("127.0.0.1", port, "feed")
        assert feed.wait_until_connected(3000)
        for name, value in (("IM300_RAW_NMEA", "$GPRMC,..."), ("M300_BATT_VOLTAGE", 12.1), ("RC_CTRL_ENABLED", "false"),
                            ("PROC_WATCH_SUMMARY", "All Present"), ("NODE_BROKER_ACK", "community=shoreside,status=ok"),
                            ("IVPHELM_STATE", "PARK"), ("LOGGER_DIRECTORY", str(tmp_path))):
            feed.notify(name, value)
        time.sleep(0.2)
        values = read_vars("127.0.0.1", port, wait=0.5, pymoos=pymoos)
        feed.close(True)
    checks = {c.name: c for c in run_checks(MissionFile.read(str(mission)), values, None, None,
                                            (42.358436, -71.087448))}
    assert not checks["battery above 13.0 V"].ok and "M300_BATT_VOLTAGE=12.1" in checks["battery above 13.0 V"].read
    for name in ("vehicle MOOSDB", "RC control off", "uProcessWatch all ok", "node broker acknowledged",
                 "helm running", "LatOrigin matches the field", "log directory with free disk", "time warp 1",
                 "iM300 connected, NMEA flowing"):
        assert checks[name].ok, checks[name]
    assert "0.0 m from the field" in checks["LatOrigin matches the field"].read


def _mode_blocks(bhv: str):
    return {b.split("{")[0].split("=")[1].strip(): b for b in bhv.split("set MODE")[1:]}


def test_sim_vehicle_is_one_host_and_valid_for_the_real_apps(tmp_path):
    policy = tmp_path / "options_bc.npz"
    policy.write_bytes(b"")
    r = render_vehicle(str(tmp_path / "out"), "abe", "blue_two", None, str(policy), sim=True, warp=4,
                       field_name="popolopen", behavior_dirs="/opt/ivp/behaviors")
    moos = MissionFile.read(str(tmp_path / "out" / "targ_blue_two.moos"), strict=True)
    # one machine: no 192.168.N.100 anywhere, the shore on this host
    assert "192.168." not in (tmp_path / "out" / "targ_blue_two.moos").read_text()
    assert moos.process_config("pShare")["input"] == "route = localhost:9316"
    assert moos.process_config("uFldNodeBroker")["try_shore_host"] == "pshare_route=localhost:9300"
    assert moos.process_config("pHostInfo")["default_hostip_force"] == "localhost"
    apps = [name for _, name in moos.antler_apps()]
    for app in ("pHostInfo", "pContactMgrV20", "pSplashAgent", "uSimMarineV22", "pDeadManPost_policy"):
        assert app in apps, app
    assert moos.process_config("pContactMgrV20")["post_closest_range"] == "true"
    assert moos.process_config("pHelmIvP")["ivp_behavior_dirs"] == "/opt/ivp/behaviors"
    assert moos.process_config("pHelmIvP")["hold_on_app"] == "pContactMgrV20"
    assert "POLICY_STATUS @ 0" in moos.process_config("pLogger").get_all("Log")
    assert moos.process_config("pSplashAgent")["policy"] == str(policy)
    watch = moos.process_config("uProcessWatch")
    assert watch["watch_all"] == "antler" and "uPreflight*" in watch.get_all("nowatch")
    # the start pose is the simulator's for blue_two on popolopen, inside blue's half, facing the field
    start = dict(kv.split("=") for kv in moos.process_config("uSimMarineV22")["start_pos"].split(","))
    x, y = float(start["x"]), float(start["y"])
    assert 0 < x < 80 and 0 < y < 80, start
    bhv = (tmp_path / "out" / "targ_blue_two.bhv").read_text()
    waypoints = {b.split("name =")[1].split()[0]: b for b in bhv.split("Behavior = BHV_Waypoint")[1:]}
    assert "point = x=20,y=40" in waypoints["waypt_untag"] and "points" not in waypoints["waypt_untag"]
    ret = waypoints["waypt_return"].split("point = ")[1].split()[0]
    rx, ry = (float(v.split("=")[1]) for v in ret.split(","))
    fld = FIELDS["popolopen"]()
    assert fld.boundary_distance(rx, ry) < -5 and fld.to_sim(rx, ry)[0] > 80, ret   # off the field, blue's side
    modes = _mode_blocks(bhv)
    assert {"CONTROLLED", "DEFENDING", "HOLDING", "RETURNING"} <= set(modes)
    assert "updates = CONTACT_INFO" in bhv and "templating = spawn" in bhv
    assert r.macros["SAFE_ACTION"] in bhv_actions(bhv)
    assert moos.process_config("pDeadManPost_policy").get_all("deadflag")[0] == "ACTION = DEFEND_E"


@pytest.mark.parametrize("field_name", ["charles-2025", "wp-2025", "popolopen", "jervis-2023"])
def test_every_field_preset_renders_starts_in_own_half(tmp_path, field_name):
    fld = FIELDS[field_name]()
    roles = ["blue_one", "blue_two", "blue_three", "red_one", "red_two", "red_three"]
    starts = []
    for role, boat in zip(roles, ("abe", "ben", "cal", "deb", "eve", "fin")):
        render_vehicle(str(tmp_path), boat, role, None, "heuristic:easy", sim=True, field_name=field_name,
                       players=",".join(roles))
        moos = MissionFile.read(str(tmp_path / ("targ_%s.moos" % role)), strict=True)
        pose = dict(kv.split("=") for kv in moos.process_config("uSimMarineV22")["start_pos"].split(","))
        x, y = float(pose["x"]), float(pose["y"])
        sx, _ = fld.to_sim(x, y)
        half = fld.size[0] / 2
        assert fld.boundary_distance(x, y) > 0, (role, pose)
        assert (sx > half) if role.startswith("blue") else (sx < half), (role, pose)
        starts.append((x, y))
        bhv = (tmp_path / ("targ_%s.bhv" % role)).read_text()
        assert "$(" not in bhv and "point = x=" in bhv
    assert len(set(starts)) == len(starts)   # nobody on top of another
    render_shoreside(str(tmp_path), None, sim=True, field_name=field_name)
    shore = MissionFile.read(str(tmp_path / "targ_shoreside.moos"), strict=True)
    assert shore.process_config("pShare")["input"] == "route = localhost:9300"
    assert shore.process_config("pHostInfo")["default_hostip_force"] == "localhost"
    assert Field.from_mission(shore).size == fld.size


def test_bhv_actions_reads_the_modes():
    text = "set MODE = A {\n  MODE = ACTIVE\n  ACTION = CONTROL // x\n}\nBehavior = X\n{\n  ACTION = NOPE\n}\n"
    assert bhv_actions(text) == ["CONTROL"]


def test_a_policy_file_reaches_psplashagent_by_absolute_path(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "options_bc.npz").write_bytes(b"")
    for spec, expected in (("options_bc.npz", str(tmp_path / "options_bc.npz")),
                           ("bc:options_bc.npz", "bc:" + str(tmp_path / "options_bc.npz")),
                           ("policy:options_bc.npz", "policy:" + str(tmp_path / "options_bc.npz")),
                           ("heuristic:hard", "heuristic:hard")):
        render_vehicle(str(tmp_path / "out"), "abe", "blue_one", None, spec, sim=True)
        moos = MissionFile.read(str(tmp_path / "out" / "targ_blue_one.moos"), strict=True)
        assert moos.process_config("pSplashAgent")["policy"] == expected


def test_a_per_agent_policy_file_launches_only_on_its_own_boat_number(tmp_path):
    """An RL run with --roles agent writes one file per agent (meta.team_agent): blue_two takes agent 1's,
    blue_one is refused it by name before anything is rendered."""
    from tests.rl.helpers import random_options_policy

    policy = random_options_policy(tmp_path / "policy.agent1.npz", meta={"team_agent": 1})
    args = ["mission", "launch", "vehicle", "--boat", "abe", "--shore", "192.168.14.199", "--policy", f"bc:{policy}",
            "--sim", "--warp", "10", "--engine", "python", "--outdir", str(tmp_path / "m"), "--dry-run"]
    ok = CliRunner().invoke(splash_main, args + ["--role", "blue_two"])
    assert ok.exit_code == 0, ok.output
    refused = CliRunner().invoke(splash_main, args + ["--role", "blue_one"])
    assert refused.exit_code == 2 and "team_agent is 1" in refused.output, refused.output
    # a team of three: blue_three is agent 2 of it, checked with the team's own size
    import dataclasses
    from tests.rl.helpers import CFG
    three = random_options_policy(tmp_path / "policy3.agent2.npz", cfg=dataclasses.replace(CFG, team_size=3),
                                  meta={"team_agent": 2})
    args3 = [a if a != f"bc:{policy}" else f"bc:{three}" for a in args] + [
        "--players", "blue_one,blue_two,blue_three,red_one,red_two,red_three", "--role", "blue_three"]
    ok3 = CliRunner().invoke(splash_main, args3)
    assert ok3.exit_code == 0, ok3.output
