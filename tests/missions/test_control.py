"""`splash mission deploy|return|stop`: the shoreside viewer's posts, posted to a MOOSDB, read back, signed."""
import json
import socket
import subprocess
import sys
import time

import pytest
from click.testing import CliRunner

from moos_missions.launch.control import ControlError, parse_shore, posts_for, send, sender, shore_posts
from moos_missions.moos import moostime, pymoos
from moos_missions.moos.db import MOOSDB
from splash.cli import main as splash_main


def test_the_posts_are_the_charles_2025_viewer_ones():
    assert shore_posts("deploy") == [("DEPLOY_ALL", "true"), ("MOOS_MANUAL_OVERRIDE_ALL", "false"),
                                     ("RETURN_ALL", "false"), ("STATION_KEEP_ALL", "false")]
    assert shore_posts("stop") == [("DEPLOY_ALL", "false"), ("MOOS_MANUAL_OVERRIDE_ALL", "true"),
                                   ("AQUATICUS_GAME_STATE", "pause")]
    assert shore_posts("return") == [("DEPLOY_ALL", "true"), ("MOOS_MANUAL_OVERRIDE_ALL", "false"), ("RETURN_ALL", "true"),
                                     ("STATION_KEEP_ALL", "false"), ("OZONE_TAGS", "false")]
    # one boat: uFldShoreBroker's qbridge FOO_$V upper-cases the community name
    assert shore_posts("deploy", "blue_one") == [("DEPLOY_BLUE_ONE", "true"), ("MOOS_MANUAL_OVERRIDE_BLUE_ONE", "false"),
                                                 ("RETURN_BLUE_ONE", "false"), ("STATION_KEEP_BLUE_ONE", "false")]
    assert shore_posts("stop", "red_two") == [("DEPLOY_RED_TWO", "false"), ("MOOS_MANUAL_OVERRIDE_RED_TWO", "true")]
    assert [v for v, _ in posts_for("return", ["blue_one", "red_one"])] == \
        [v + s for s in ("_BLUE_ONE", "_RED_ONE") for v in ("DEPLOY", "MOOS_MANUAL_OVERRIDE", "RETURN", "STATION_KEEP")]


@pytest.mark.parametrize("call, word", [(lambda: shore_posts("launch"), "launch"),
                                        (lambda: shore_posts("stop", "blue one"), "blue one"),
                                        (lambda: parse_shore("host:port"), "HOST[:PORT]"),
                                        (lambda: parse_shore(":9000"), "HOST[:PORT]"),
                                        (lambda: sender("bob smith"), "bob smith")])
def test_bad_requests_are_named(call, word):
    with pytest.raises(ControlError, match=word.replace("[", r"\[").replace("]", r"\]")):
        call()


def test_shore_address_and_sender():
    assert parse_shore("10.0.0.5") == ("10.0.0.5", 9000)
    assert parse_shore("localhost:9100") == ("localhost", 9100)
    name, aux = sender("ann.k")
    assert name == "uSplashCtl_ann_k"
    assert aux.startswith("operator=ann.k,host=") and ",pid=" in aux


def _listener(port: int, wanted):
    got = []
    comms = pymoos.comms()
    comms.set_on_connect_callback(lambda: all(comms.register(v, 0) for v in wanted))
    comms.set_on_mail_callback(lambda: got.extend(comms.fetch()) or True)
    comms.run("127.0.0.1", port, "uXMS_test")
    assert comms.wait_until_connected(3000)
    return comms, got


def test_send_posts_reads_back_and_signs_every_post():
    db = MOOSDB(port=0, community="shoreside")
    with db.running_in_thread() as port:
        listener, got = _listener(port, ["DEPLOY_BLUE_ONE", "MOOS_MANUAL_OVERRIDE_BLUE_ONE"])
        try:
            sent = send("127.0.0.1", port, shore_posts("stop", "blue_one"), operator="ann")
            assert sent.ok and sent.confirmed == [True, True]
            assert sent.held["DEPLOY_BLUE_ONE"][:2] == ("false", "uSplashCtl_ann")
            deadline = time.monotonic() + 3
            while len(got) < 2 and time.monotonic() < deadline:
                time.sleep(0.02)
            seen = {m.key(): m for m in got}
            assert seen["DEPLOY_BLUE_ONE"].string() == "false"
            assert seen["MOOS_MANUAL_OVERRIDE_BLUE_ONE"].source() == "uSplashCtl_ann"
            assert seen["DEPLOY_BLUE_ONE"].source_aux().startswith("operator=ann,")
            # a later press by someone else is reported as theirs, not confirmed as ours
            listener.notify("DEPLOY_BLUE_ONE", "true")
            time.sleep(0.2)
            again = send("127.0.0.1", port, [("RETURN_BLUE_ONE", "true")], operator="bob")
            assert again.ok and again.held["RETURN_BLUE_ONE"][1] == "uSplashCtl_bob"
        finally:
            listener.close(True)


def test_unreachable_shore_says_so_quickly():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # bound, not listening: refused
        t0 = time.monotonic()
        with pytest.raises(ConnectionError, match="127.0.0.1:%d" % port):
            send("127.0.0.1", port, shore_posts("deploy"), operator="ann", timeout=0.5)
    assert time.monotonic() - t0 < 3


def test_cli_needs_a_target_and_dry_runs():
    runner = CliRunner()
    for args in (["--shore", "127.0.0.1"], ["--shore", "127.0.0.1", "--all", "--boat", "blue_one"]):
        result = runner.invoke(splash_main, ["mission", "deploy"] + args)
        assert result.exit_code == 2 and "--boat NAME" in result.output
    result = runner.invoke(splash_main, ["mission", "return", "--shore", "shore.local:9001", "--boat", "red_one",
                                         "--operator", "ann", "--dry-run", "--json"])
    assert result.exit_code == 0, result.output
    out = json.loads(result.output)
    assert out["shore"] == "shore.local:9001" and out["sender"] == "uSplashCtl_ann"
    assert [p["var"] for p in out["posts"]][:3] == ["DEPLOY_RED_ONE", "MOOS_MANUAL_OVERRIDE_RED_ONE", "RETURN_RED_ONE"]


def test_cli_posts_and_reports_json():
    db = MOOSDB(port=0, community="shoreside")
    with db.running_in_thread() as port:
        result = CliRunner().invoke(splash_main, ["mission", "deploy", "--shore", "127.0.0.1:%d" % port, "--all",
                                                  "--operator", "ann", "--json"])
    assert result.exit_code == 0, result.output
    out = json.loads(result.output)
    assert out["ok"] and all(p["confirmed"] for p in out["posts"])
    assert [p["var"] for p in out["posts"]][0] == "DEPLOY_ALL"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_posts_carry_the_shore_clock_under_time_warp():
    """A helm drops mail more than ok_skew (60 s) off its clock: at warp 4 the stamps must be warped too."""
    port = _free_port()
    db = subprocess.Popen([sys.executable, "-m", "splash.cli", "moos", "db", "--port", str(port),
                           "--community", "shoreside", "--time-warp", "4"],
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        skew = moostime.get_skew()
        sent = send("127.0.0.1", port, shore_posts("deploy"), operator="ann", timeout=8)
        assert sent.ok
        assert moostime.get_skew() == skew  # the process's clock is left as it was
        stamp = sent.held["DEPLOY_ALL"][2]
        assert abs(stamp - 4 * time.time()) < 30, "stamp %.1f vs the DB's clock %.1f" % (stamp, 4 * time.time())
    finally:
        db.terminate()
        db.wait(10)
