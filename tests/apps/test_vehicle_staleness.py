"""Staleness limits of the simulated vehicle at time warp: one stall of a loaded machine is not a
stale policy or a dead helm, while at warp 1 the configured limits stand (field.md A.2.1, A.6.1)."""
import pytest

from moos_missions.apps.vehicle import HelmSplash, SimHeron
from moos_missions.moos import moostime
from moos_missions.moos.mission import MissionFile

MISSION = """ServerHost = 127.0.0.1
ServerPort = 9999
Community = blue_one
MOOSTimeWarp = {warp}

ProcessConfig = pHelmSplash
{{
  nostarve = {nostarve}
}}

ProcessConfig = uSimHeron
{{
  start_pos = x=20,y=40,heading=90
}}
"""


def test_stale_limit_floors_only_warped_limits():
    assert moostime.stale_limit(2.0, 0.5, warp=1.0) == 2.0
    assert moostime.stale_limit(2.0, 0.5, warp=5.0) == 2.5
    assert moostime.stale_limit(2.0, 0.5, warp=10.0) == 5.0
    assert moostime.stale_limit(3.0, 0.0, warp=10.0) == 3.0


@pytest.mark.parametrize("warp, nostarve, expected_nostarve, expected_tardy",
                         [(1, 2.0, 2.0, 2.0), (1, 1.0, 1.0, 2.0), (5, 2.0, 2.5, 2.5), (10, 2.0, 5.0, 5.0)])
def test_helm_nostarve_and_tardy_helm_at_warp(tmp_path, warp, nostarve, expected_nostarve, expected_tardy):
    path = tmp_path / "targ.moos"
    path.write_text(MISSION.format(warp=warp, nostarve=nostarve))
    mission = MissionFile.read(str(path))
    helm = HelmSplash(mission, moos_name="pHelmSplash")
    assert helm.on_startup()
    assert helm.nostarve == expected_nostarve
    sim = SimHeron(mission, moos_name="uSimHeron")
    sim.notify = lambda *args, **kwargs: True  # not connected: nothing to post to
    assert sim.on_startup()
    assert sim.tardy_helm == expected_tardy
