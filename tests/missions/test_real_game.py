"""The real-stack game's pieces that need no MOOS-IvP: what it renders, how it counts the managers'
posts, and that pAntler's children are stopped by session (checked with stand-in processes)."""
import os
import subprocess
import sys
import time

from moos_missions.launch.antler import Antler, session_members
from moos_missions.missions.real_game import ShoreWatcher, render_real_missions
from moos_missions.moos.mission import MissionFile


def test_watcher_counts_the_managers_posts():
    w = ShoreWatcher(["blue_one", "blue_two", "red_one", "red_two"], 4.0)
    posts = [("TAG_RESULT_RED_TWO", "event=6,src=red_two,team=red,tagged=none"),
             ("TAG_RESULT_RED_TWO", "event=9,src=red_two,team=red,tagged=blue_two"),
             ("TAG_RESULT_BLUE_ONE", "event=9,src=blue_one,team=blue,rejected=freq"),
             ("HAS_FLAG_BLUE_ONE", "true"), ("HAS_FLAG_BLUE_ONE", "true"), ("HAS_FLAG_BLUE_ONE", "false"),
             ("HAS_FLAG_BLUE_ONE", "true"),
             ("CTF_GOAL", "vname=BLUE_ONE,vteam=blue,flag=red,time=17971660282.76"),
             ("UFSB_NODE_COUNT", 3.0)]
    for i, (key, value) in enumerate(posts):
        w.handle(key, value, float(i))
    assert w.score == {"blue": {"captures": 1, "grabs": 2, "tags": 0}, "red": {"captures": 0, "grabs": 0, "tags": 1}}
    assert w.nodes == 3
    w.counting = False
    w.handle("CTF_GOAL", "vname=RED_ONE,vteam=red,flag=blue,time=1", 20.0)
    assert w.score["red"]["captures"] == 0


def test_real_missions_are_the_boats_templates_on_loopback(tmp_path):
    missions, boats = render_real_missions(str(tmp_path), "heuristic:hard", "heuristic:easy", 4.0, seed=1)
    assert sorted(missions) == ["blue_one", "blue_two", "red_one", "red_two", "shoreside"]
    assert missions["shoreside"][1] == 9000 and missions["red_two"][1] == 9012
    shore = MissionFile.read(missions["shoreside"][0], strict=True)
    assert shore.process_config("pShare")["input"] == "route = localhost:9300"
    for role in boats:
        moos = MissionFile.read(missions[role][0], strict=True)
        assert moos.process_config("pShare")["input"] == "route = localhost:%d" % (missions[role][1] + 300)
        assert moos.process_config("pSplashAgent")["profile"] == "heron"
        assert moos.has_process_config("uSimMarineV22") and (tmp_path / ("targ_%s.bhv" % role)).exists()
    # the simulator's varied start for the seed, as the python stack's
    from moos_missions.missions.game import FIELDS, start_poses
    x, y, h = start_poses(FIELDS["popolopen"](), 2, 1)["blue_two"]
    moos = MissionFile.read(missions["blue_two"][0])
    assert moos.process_config("uSimMarineV22")["start_pos"] == "x=%.2f,y=%.2f,heading=%.1f" % (x, y, h)


def test_antler_stop_reaches_children_in_their_own_process_groups(tmp_path):
    # a stand-in pAntler: like the real one it puts each child in a process group of its own
    fake = tmp_path / "bin" / "pAntler"
    fake.parent.mkdir()
    fake.write_text("#!%s\nimport os, signal, subprocess, sys, time\n"
                    "signal.signal(signal.SIGINT, signal.SIG_IGN)\n"
                    "kids = [subprocess.Popen(['sleep', '60'], preexec_fn=lambda: os.setpgid(0, 0)) for _ in range(3)]\n"
                    "time.sleep(60)\n" % sys.executable)
    fake.chmod(0o755)
    (tmp_path / "m.moos").write_text("ServerPort = 9000\n")
    env = dict(os.environ, PATH="%s:%s" % (fake.parent, os.environ["PATH"]))
    antler = Antler(str(tmp_path / "m.moos"), env=env).start()
    deadline = time.monotonic() + 10
    while len(antler.members()) < 4 and time.monotonic() < deadline:
        time.sleep(0.05)
    members = antler.members()
    assert len(members) == 4
    started = time.monotonic()
    antler.stop(grace=1.0)
    assert session_members(antler.pid) == [] and time.monotonic() - started < 8
    for pid in members:
        try:
            os.kill(pid, 0)
            alive = subprocess.run(["ps", "-o", "stat=", "-p", str(pid)], capture_output=True, text=True).stdout
            assert alive.strip().startswith("Z") or not alive.strip(), pid
        except ProcessLookupError:
            pass


def test_stack_real_without_the_binaries_says_what_is_missing(tmp_path, monkeypatch):
    from click.testing import CliRunner
    from splash.cli import main as splash_main
    monkeypatch.setenv("REAL_MOOS", str(tmp_path / "nowhere"))
    monkeypatch.delenv("IVP_BEHAVIOR_DIRS", raising=False)
    run = CliRunner().invoke(splash_main, ["mission", "game", "--stack", "real", "--netns", "--duration", "10",
                                           "--logdir", str(tmp_path / "logs")])
    assert run.exit_code == 1, run.output
    assert "--stack real" in run.output and "pHelmIvP" in run.output and "libBHV_RLAgent.so" in run.output
    assert "IVP_BEHAVIOR_DIRS" in run.output
