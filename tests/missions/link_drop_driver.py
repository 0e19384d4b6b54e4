"""Inside a private network namespace: a real-stack 1v1 game in which blue_one's shore link drops.

An nftables filter in the namespace drops every UDP packet to blue_one's pShare input port and from
its pShare output sockets (found in /proc: that process's UDP sockets) for ``drop`` MOOS s, while
blue_one plays; then the filter goes. Recorded by our client in blue_one's MOOSDB: pSplashAgent's
POLICY_EVENT/POLICY_STATUS, NAV_*, DEPLOY. If pDeadManPost stopped the boat (no shore HEARTBEAT for
15 s: DEPLOY=false, as designed), the operator's `splash mission deploy --boat blue_one` is pressed
once the link is back, as on the water. Then red_one's pSplashAgent is SIGKILLed (a silent policy),
and PAUSE ends the game. One JSON line for tests/missions/test_link_drop.py, with the managers' posts
as the game's watcher counted them.

``python -m tests.missions.link_drop_driver JSON_ARGS``
"""
import json
import os
import signal
import subprocess
import sys
import time
from typing import Any, Dict, List

from moos_missions.launch import netns
from moos_missions.launch.control import send, shore_posts
from moos_missions.missions.field import FIELDS
from moos_missions.missions.real_game import DEPLOY_POSTS, PAUSE_POSTS
from moos_missions.moos import pymoos
from tests.missions.real_scenarios import Probe, _game_stack, wait_for

WATCH = ["NAV_X", "NAV_Y", "NAV_SPEED", "POLICY_STATUS", "POLICY_EVENT", "DEPLOY", "ACTION", "RLA_SPEED",
         "HEARTBEAT", "PROC_WATCH_EVENT", "NODE_REPORT_RED_ONE"]
TABLE = "splash_link_drop"
SUICIDE_PORT = 4000  # every MOOS app listens on the multicast "suicide" channel 224.1.1.3:4000: not the link


def udp_ports(pid: int) -> List[int]:
    """Local UDP ports of the sockets process ``pid`` holds (its /proc fds against /proc/net/udp)."""
    inodes = set()
    for fd in os.listdir("/proc/%d/fd" % pid):
        try:
            target = os.readlink("/proc/%d/fd/%s" % (pid, fd))
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    ports = []
    with open("/proc/net/udp") as f:
        next(f)
        for line in f:
            parts = line.split()
            if parts[9] in inodes:
                ports.append(int(parts[1].split(":")[1], 16))
    return sorted(set(ports))


def nft(script: str) -> None:
    subprocess.run(["nft", "-f", "-"], input=script, text=True, check=True, capture_output=True)


def block(input_port: int, output_ports: List[int]) -> None:
    """Drop at the receiving end (the input hook): the sender's sendto still succeeds, as over a dead
    radio link; dropped at output, sendto fails with EPERM, which a link outage never causes."""
    rules = ["udp dport %d drop" % input_port] + ["udp sport %d drop" % p for p in output_ports]
    nft("table inet %s {\n chain link_in {\n  type filter hook input priority 0; policy accept;\n  %s\n }\n}\n"
        % (TABLE, "\n  ".join(rules)))


def unblock() -> None:
    nft("delete table inet %s\n" % TABLE)


def _state(text: str) -> str:
    return dict(p.partition("=")[::2] for p in str(text).split(",")).get("state", "")


def link_drop(args: Dict[str, Any]) -> Dict[str, Any]:
    drop = float(args.get("drop", 15.0))
    stack, missions, warp = _game_stack(dict(args, team_size=1), players=True)
    fld = FIELDS["popolopen"]()
    with stack:
        probe = Probe(missions["blue_one"][1], "uSplashLinkProbe", WATCH)
        try:
            stack.wait_nodes(120.0)
            stack.watcher.post(DEPLOY_POSTS)
            moving = wait_for(lambda: (probe.latest("NAV_SPEED") or 0) > 0.5, 60.0)
            stack.sleep_moos(20.0)
            share = stack.antlers["blue_one"].find("pShare")
            ports = [p for p in udp_ports(share) if p != SUICIDE_PORT]
            input_port = missions["blue_one"][1] + 300
            t_drop = pymoos.time()
            block(input_port, [p for p in ports if p != input_port])
            stack.sleep_moos(drop)
            unblock()
            t_back = pymoos.time()

            def playing() -> bool:
                status = probe.values("POLICY_STATUS", since=t_back)
                return bool(status) and _state(status[-1][1]) == "acting" and probe.latest("DEPLOY") == "true" \
                    and (probe.latest("NAV_SPEED") or 0) > 0.3
            fresh = wait_for(lambda: any(str(v).startswith("inputs fresh") for _, v in
                                         probe.values("POLICY_EVENT", since=t_back)), 10.0)
            deadman = any(v == "false" for _, v in probe.values("DEPLOY", since=t_drop))
            redeployed = t_redeploy = None
            if probe.latest("DEPLOY") == "false":  # pDeadManPost stopped it: the operator deploys it again
                t_redeploy = pymoos.time()
                redeployed = send("127.0.0.1", 9000, shore_posts("deploy", "blue_one"), operator="link_test").ok
            resumed = wait_for(playing, 30.0 / warp + 5.0)
            t_resumed = pymoos.time() if resumed else None
            stack.sleep_moos(10.0)
            alive = all(a.running() for a in stack.antlers.values())
            # then red_one's policy dies without a word (SIGKILL), as a hung or crashed backseat would
            t_kill = pymoos.time()
            os.kill(stack.antlers["red_one"].find("pSplashAgent"), signal.SIGKILL)
            stack.sleep_moos(12.0)
            stack.watcher.post(PAUSE_POSTS)
            stack.watcher.counting = False
            time.sleep(1.0 / warp + 0.5)
            events = [(t, str(v)) for t, v in probe.values("POLICY_EVENT") if t >= t_drop - 1]
            xy = [(t, x) for t, x in probe.values("NAV_X") if t >= t_drop]
            ys = dict(probe.values("NAV_Y"))
            inside = [float(fld.boundary_distance(x, ys.get(t, probe.latest("NAV_Y")))) for t, x in xy]
            heartbeats = [t for t, _ in probe.values("HEARTBEAT")]
            result = {
                "warp": warp, "drop": drop, "moving_before": moving, "pshare_ports": ports,
                "t_drop": t_drop, "t_back": t_back, "t_resumed": t_resumed, "resumed": resumed,
                "fresh": fresh, "deadman_stopped": deadman, "operator_redeployed": redeployed,
                "t_redeploy": t_redeploy, "all_alive": alive,
                "policy_events": events, "min_inside_m": min(inside) if inside else None,
                "heartbeat_gap": max((b - a for a, b in zip(heartbeats, heartbeats[1:])), default=None),
                "missing_apps": [str(v) for t, v in probe.values("PROC_WATCH_EVENT")
                                 if "missing" in str(v) and t < t_kill],
                "t_kill": t_kill, "score": stack.watcher.score,
                "logdir": os.path.dirname(missions["blue_one"][0])}
        finally:
            probe.close()
    return result


def main() -> int:
    args = json.loads(sys.argv[1])
    if netns.inside():
        netns.loopback_up()
    pymoos.set_moos_timewarp(float(args.get("warp", 2.0)))
    try:
        print(json.dumps({"result": link_drop(args)}))
        return 0
    except Exception as exc:  # noqa: BLE001 - said to the test
        import traceback
        print(json.dumps({"error": "%s: %s" % (type(exc).__name__, exc), "trace": traceback.format_exc()}))
        return 1
    finally:
        try:
            unblock()
        except (subprocess.CalledProcessError, OSError):
            pass


if __name__ == "__main__":
    sys.exit(main())
