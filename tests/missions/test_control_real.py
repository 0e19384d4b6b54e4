"""`splash mission deploy|stop` against a real shoreside: real MOOSDB, pShare, uFldShoreBroker and
pLogger, and a real vehicle community brokered to it, in a private network namespace at warp 4."""
import pytest

from tests import real_stack

APPS = ("MOOSDB", "pAntler", "pShare", "pHostInfo", "uFldShoreBroker", "uFldNodeBroker", "pLogger")
WHY_NOT = real_stack.missing(*APPS) or real_stack.netns_missing()
pytestmark = [pytest.mark.slow, pytest.mark.skipif(bool(WHY_NOT), reason=WHY_NOT or "-")]


def test_real_shoreside_bridges_our_posts_signed_and_on_its_clock(tmp_path):
    result = real_stack.last_json(real_stack.run_in_netns(
        real_stack.driver("tests.missions.real_shore_driver", str(tmp_path)), timeout=150))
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
    assert any("DEPLOY_BLUE_ONE" in line and "uSplashCtl_ann:operator=ann," in line for line in lines), lines
    assert any("DEPLOY_ALL" in line and "uSplashCtl_bob:operator=bob," in line for line in lines), lines
