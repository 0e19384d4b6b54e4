"""Mission launch (rendering, conventions, refusals) and the backseat preflight against our MOOSDB."""
import time

import pytest
from click.testing import CliRunner

from moos_missions.launch.launch import LaunchError, render_shoreside, render_vehicle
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
    assert moos.process_config("pMarinePIDV22")["simulation"] == "true"
    heartbeat = [b for b in ("pDeadManPost_shore", "pDeadManPost_policy") if moos.has_process_config(b)]
    assert len(heartbeat) == 2


@pytest.mark.parametrize("kwargs, word", [
    (dict(warp=10.0), "--warp 10 without --sim"), (dict(boat="zed"), "--boat zed"),
    (dict(role="green_one"), "--role green_one"), (dict(shore=""), "--shore is required"),
    (dict(shore="300.1.1.1"), "not an IPv4")])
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
    python = MissionFile.read(str(tmp_path / "targ_blue_one.python.moos"), strict=True)
    assert python.value("ServerPort") == "9015" and python.value("ServerHost") == "192.168.14.100"
    refused = CliRunner().invoke(splash_main, ["mission", "launch", "vehicle", "--boat", "abe", "--role", "blue_one",
                                               "--shore", "1.2.3.4", "--policy", "p", "--warp", "4", "--dry-run"])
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
