"""`splash mission deploy|stop` against a real shoreside: real MOOSDB, pShare, uFldShoreBroker and
pLogger, and a real vehicle community brokered to it, in a private network namespace at warp 4."""
import json
import os
import signal
import subprocess

import pytest

from tests import real_stack

APPS = ("MOOSDB", "pAntler", "pShare", "pHostInfo", "uFldShoreBroker", "uFldNodeBroker", "pLogger")
pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(bool(real_stack.missing(*APPS)), reason=real_stack.missing(*APPS) or "-"),
              pytest.mark.skipif(not real_stack.netns_ok(), reason="cannot make a private network namespace")]


def test_real_shoreside_bridges_our_posts_signed_and_on_its_clock(tmp_path):
    cmd = real_stack.netns_prefix() + [
        "ip link set lo up && exec %s -m tests.missions.real_shore_driver %s" % (real_stack.PYTHON, tmp_path)]
    proc = subprocess.Popen(cmd, cwd=real_stack.ROOT, env=real_stack.env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=150)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # the driver, pAntler and every app: one session
        out, err = proc.communicate()
        pytest.fail("the real shoreside run did not finish in 150 s: " + err[-2000:])
    assert proc.returncode == 0, err[-3000:]
    result = json.loads(out.strip().splitlines()[-1])
    assert result["brokered"], "uFldShoreBroker never counted blue_one"
    assert result["deploy_sent"]["ok"], result["deploy_sent"]
    assert result["deployed"], result["boat_after_deploy"]
    value, src, aux, stamp = result["boat_after_deploy"]["DEPLOY"]
    assert (value, src) == ("true", "uSplashCtl_ann") and aux.startswith("operator=ann,")
    boat_time = result["boat_after_deploy"]["DB_TIME"][0]  # the vehicle DB's warped clock
    assert abs(stamp - boat_time) < 60, "DEPLOY stamped %.1f, the boat's clock %.1f (helm ok_skew 60 s)" % (
        stamp, boat_time)
    assert result["stop_cli"]["rc"] == 0 and result["stop_cli"]["out"]["ok"], result["stop_cli"]
    assert result["stopped"], result["boat_after_stop"]
    assert result["boat_after_stop"]["DEPLOY"][1] == "uSplashCtl_bob"
    # the shoreside log names who pressed (LogAuxSrc): source and aux
    lines = result["shore_alog_lines"]
    assert any("DEPLOY_BLUE_ONE" in l and "uSplashCtl_ann:operator=ann," in l for l in lines), lines
    assert any("DEPLOY_ALL" in l and "uSplashCtl_bob:operator=bob," in l for l in lines), lines
