"""Our game-manager stand-ins against the real uFldTagManager / uFldFlagManager: the same scripted
node reports and requests (tests/apps/manager_probe.py), the same answers at the 10 m boundaries,
and replies within a tick of each manager's AppTick."""
import subprocess

import pytest

from tests import real_stack

APPS = ("MOOSDB", "pAntler", "uFldTagManager", "uFldFlagManager")
WHY_NOT = real_stack.missing(*APPS) or real_stack.netns_missing()


def _probe(which: str, folder) -> dict:
    argv = real_stack.driver("tests.apps.manager_probe", which, str(folder))
    if which == "real":
        return real_stack.last_json(real_stack.run_in_netns(argv, timeout=180))
    return real_stack.last_json(subprocess.run(argv, cwd=str(real_stack.ROOT), capture_output=True, text=True,
                                               timeout=180))


@pytest.fixture(scope="module")
def python_answers(tmp_path_factory):
    return _probe("python", tmp_path_factory.mktemp("probe_python"))


@pytest.mark.slow
def test_stand_ins_answer_at_the_documented_boundaries(python_answers):
    got = python_answers
    assert got["grab"]["10.0"] == "grabbed=red" and got["grab"]["10.01"].startswith("Nothing grabbed")
    assert got["capture"] == {"10.5": False, "10.01": False, "10.0": False, "9.99": True}
    assert got["tag"]["10.0"] == "tagged=red_one" and got["tag"]["10.01"] == "tagged=none"
    assert got["tag_again_at_once"] == "rejected=freq"
    assert got["untag_home"] == {"10.5": False, "10.01": False, "10.0": False, "9.99": True}
    assert got["untagged_after_home"]
    assert got["tag_reply_s"]["max"] <= 0.25 + 0.15 and got["grab_reply_s"]["max"] <= 0.5 + 0.15


@pytest.mark.slow
@pytest.mark.skipif(bool(WHY_NOT), reason=WHY_NOT or "-")
def test_stand_ins_answer_as_the_real_managers(python_answers, tmp_path):
    real = _probe("real", tmp_path)
    for rule in ("grab", "capture", "tag", "tag_again_at_once", "untag_home", "untagged_after_home"):
        assert python_answers[rule] == real[rule], (rule, python_answers[rule], real[rule])
    for what, tick in (("tag_reply_s", 0.25), ("grab_reply_s", 0.5)):
        assert real[what]["max"] <= tick + 0.15 and python_answers[what]["max"] <= tick + 0.15, (what, real, python_answers)
