"""A boat's shore link drops for 15 s (MOOS) in a real-stack game (tests/missions/link_drop_driver.py):
its pSplashAgent goes safe within its staleness limit, the boat stays inside the field, it plays again
once the link is back (after the operator's DEPLOY if pDeadManPost stopped it, as designed), nothing
crashes, and blue_one's own log has no hole: its pLogger wrote on through the outage."""
import json
import shutil
from pathlib import Path

import pytest

from moos_missions.launch.realmoos import ALL_APPS
from moos_missions.moos.alog import iter_records, read_header_lines, open_alog
from tests import real_stack

WHY_NOT = (real_stack.missing(*ALL_APPS) or real_stack.netns_missing()
           or ("" if shutil.which("nft") else "no nft (nftables) to drop the link with"))
pytestmark = [pytest.mark.slow, pytest.mark.skipif(bool(WHY_NOT), reason=WHY_NOT or "-")]
WARP, DROP = 2.0, 15.0
REPORT_STALE = 3.0  # pSplashAgent's report_stale (MOOS s); at warp 2 its 0.5 s real floor is 1 MOOS s


def _alog(logdir: str, stem: str) -> Path:
    return next(Path(logdir).glob("LOG_*_%s_*/*.alog" % stem.upper()))


def _absolute(alog: Path):
    with open_alog(alog) as f:
        start = read_header_lines(f)[0].logstart
    return [(start + r.time, r.var, r.value) for r in iter_records(alog)]


@pytest.fixture(scope="module")
def dropped(tmp_path_factory):
    out = tmp_path_factory.mktemp("link_drop")
    args = {"outdir": str(out), "warp": WARP, "drop": DROP, "blue": "heuristic:hard", "red": "heuristic:medium",
            "seed": 0}
    proc = real_stack.run_in_netns(real_stack.driver("tests.missions.link_drop_driver", json.dumps(args)),
                                   timeout=400)
    got = real_stack.last_json(proc)
    assert "result" in got, "%s\n%s" % (got.get("error"), got.get("trace"))
    return got["result"]


def test_the_policy_goes_safe_within_its_staleness_limit(dropped):
    r = dropped
    assert r["moving_before"], r
    safe = [t for t, text in r["policy_events"] if text.startswith("safe command") and t >= r["t_drop"]]
    assert safe, r["policy_events"]
    # the last report before the drop may be up to a report period old: limit + the agent's tick + 1 s
    assert safe[0] - r["t_drop"] <= REPORT_STALE + 1.0 + 0.1 * WARP, (safe[0] - r["t_drop"], r["policy_events"])


def test_the_boat_stays_in_the_field_and_plays_again(dropped):
    r = dropped
    assert r["min_inside_m"] is not None and r["min_inside_m"] > 0, r["min_inside_m"]
    assert r["resumed"], r
    assert any(text.startswith("inputs fresh again") and t >= r["t_back"] for t, text in r["policy_events"]), \
        r["policy_events"]
    assert r["all_alive"] and not r["missing_apps"], r


def test_no_log_line_is_lost(dropped):
    r = dropped
    rows = _absolute(_alog(r["logdir"], "blue_one"))
    window = [t for t, var, _ in rows if var == "NAV_X" and r["t_drop"] - 2 <= t <= r["t_back"] + 2]
    gaps = [b - a for a, b in zip(window, window[1:])]
    assert window and max(gaps) <= 1.0, max(gaps)                   # uSimMarineV22 posts NAV_* at 5 Hz
    status = sorted(t for t, var, _ in rows if var == "POLICY_STATUS" and r["t_drop"] <= t <= r["t_back"])
    assert status and max(b - a for a, b in zip(status, status[1:])) <= 1.5   # every MOOS second
    beats = sorted(t for t, var, _ in rows if var == "HEARTBEAT")
    assert any(t > r["t_back"] for t in beats), "the shore's HEARTBEAT never came back into blue_one's log"


def test_field_tools_count_the_managers_posts_and_show_both_interventions(dropped):
    from field_tools.cli import field
    from tests.moos.test_alogscan import _runner
    r = dropped
    dirs = sorted(str(d) for d in Path(r["logdir"]).glob("LOG_*") if d.is_dir())
    result = _runner().invoke(field, ["events", "--json"] + dirs)
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    for team in ("blue", "red"):
        assert {k: out[k][team] for k in ("tags", "grabs", "captures")} == r["score"][team], (team, out, r["score"])
    notes = [(e["role"], e["detail"]) for e in out["events"] if e["kind"] == "intervention"]
    assert any(role == "blue_one" and "stale inputs" in d for role, d in notes), notes
    assert any(role == "red_one" and "went silent" in d for role, d in notes), notes
