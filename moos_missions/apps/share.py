"""Between communities: pShare, the node/shore brokers and uFldNodeComms (field.md A.3.3, A.3.5).

``pShare`` here forwards over TCP straight into the destination community's MOOSDB (the real one
sends UDP to the destination's pShare); a route is ``host:port`` of that MOOSDB. Forwarded mail
keeps its time, source and community, as pShare's does (README §5: "bridged messages keep their
original timestamp", "the source survives bridging"). The handshake is the real one: the vehicle's
``uFldNodeBroker`` opens its routes to the shore and pings (NODE_BROKER_PING); the shore's
``uFldShoreBroker`` opens the qbridge routes (``FOO_<V>`` -> ``FOO`` on V, ``FOO_ALL`` -> ``FOO``
on all) and the plain bridges for that vehicle, then acknowledges (NODE_BROKER_ACK_<V>).
"""
import random
import time as _time
from typing import Any, Dict, List, Optional, Set, Tuple

from moos_missions.launch.control import shore_posts
from moos_missions.missions.gamevars import GameVarError, parse_pairs
from moos_missions.moos import codec
from moos_missions.moos.app import MOOSApp, Setting, Var
from moos_missions.moos.client import AsyncClient
from moos_missions.moos.codec import MOOSMsg

from .vehicle import node_reports

Route = Tuple[str, int]
SUMMARY_PERIOD = 2.0  # MOOS s between PSHARE_OUTPUT_SUMMARY posts while routes change


def parse_route(text: str) -> Route:
    host, _, port = text.strip().rpartition(":")
    if not host or not port.isdigit():
        raise ValueError("route %r: expected host:port" % text)
    return host, int(port)


class Share(MOOSApp):
    """pShare over TCP: ``output = src_name=X,dest_name=Y,route=host:port`` and PSHARE_CMD."""

    app_name = "pShare"
    summary = "Forward variables to other communities' MOOSDBs, renamed per route (pShare over TCP)."
    default_app_tick = 20.0
    settings = (Setting("output", "src_name=NODE_REPORT_LOCAL,dest_name=NODE_REPORT,route=localhost:9000",
                        "a route (repeatable): local name, name at the destination, its MOOSDB"),)
    subscribes = (Var("PSHARE_CMD", "cmd=output,src_name=..,dest_name=..,route=host:port"),
                  Var("<src_name>", "every variable a route names"))
    publishes = (Var("PSHARE_OUTPUT_SUMMARY", "the route table: SRC->DEST:host:port & ..."),)

    def on_startup(self) -> bool:
        self.routes: Dict[str, Set[Tuple[str, Route]]] = {}
        self.latest: Dict[str, MOOSMsg] = {}  # last message of each routed variable
        self.summary_changed = False
        self.last_summary = -1e300
        self.clients: Dict[Route, AsyncClient] = {}
        self.forwarded = 0
        for spec in self.config.get_all("output"):
            try:
                self._add(parse_pairs(spec, "output"))
            except (ValueError, KeyError) as exc:
                self.report_config_warning("output = %s: %s" % (spec, exc))
        return True

    def on_connect(self) -> None:
        self.register("PSHARE_CMD")
        for name in getattr(self, "routes", {}):
            self.register(name)

    def _add(self, pairs: Dict[str, str]) -> None:
        src, dest = pairs["src_name"], pairs.get("dest_name") or pairs["src_name"]
        route = parse_route(pairs["route"])
        entry = (dest, route)
        if entry in self.routes.get(src, set()):
            return
        if route not in self.clients:
            client = AsyncClient()
            client.on_connect = lambda: True
            client.quiet = True
            client.run(route[0], route[1], "%s_%s" % (self.moos_name, self.community or "x"))
            if not client.wait_until_connected(3.0):  # pShare's UDP needs no connection; TCP does
                self.report_run_warning("route %s:%d not reachable yet; mail to it is lost until it is" % route)
            self.clients[route] = client
        if src not in self.routes:
            self.register(src)
        self.routes.setdefault(src, set()).add(entry)
        if src in self.latest:  # a route opened late still gets the current value (e.g. FLAG_SUMMARY)
            self._forward(self.latest[src], dest, route)
        self.summary_changed = True

    def summary_string(self) -> str:
        return ",".join("%s->%s" % (src, " & ".join("%s:%s:%d" % (d, h, p) for d, (h, p) in sorted(out)))
                        for src, out in sorted(self.routes.items()))

    def on_new_mail(self, mail: List[Any]) -> bool:
        for msg in mail:
            key = msg.key()
            if key == "PSHARE_CMD":
                try:
                    pairs = parse_pairs(msg.string(), key)
                    if pairs.get("cmd", "output") == "output":
                        self._add(pairs)
                except (ValueError, KeyError) as exc:
                    self.report_run_warning("PSHARE_CMD %s: %s" % (msg.string(), exc))
                continue
            if key in self.routes:
                self.latest[key] = msg._msg
                for dest, route in self.routes[key]:
                    self._forward(msg._msg, dest, route)
        return True

    def _forward(self, msg: MOOSMsg, dest: str, route: Route) -> None:
        """Post ``msg`` as ``dest`` into the route's MOOSDB, keeping its time, source and community."""
        out = MOOSMsg(codec.NOTIFY, msg.data_type, dest, msg.double, msg.string, msg.time, -1.0, -1,
                      msg.src, msg.src_aux, msg.community)
        if self.clients[route].post(out, keep_source=True):
            self.forwarded += 1

    def iterate(self) -> bool:
        if self.summary_changed and self.moos_time() - self.last_summary >= SUMMARY_PERIOD:
            self.notify("PSHARE_OUTPUT_SUMMARY", self.summary_string())
            self.summary_changed, self.last_summary = False, self.moos_time()
        return True

    def build_report(self) -> str:
        return "routes: %d variables, %d forwarded\n%s" % (len(self.routes), self.forwarded,
                                                            self.summary_string().replace(",", "\n"))

    def on_shutdown(self) -> None:
        for client in self.clients.values():
            client.close(True, timeout=1.0)


def _ping_fields(text: str, var: str) -> Dict[str, str]:
    return {k.lower(): v for k, v in parse_pairs(text, var).items()}


class NodeBroker(MOOSApp):
    """uFldNodeBroker: open the routes to the shore, ping it until acknowledged."""

    app_name = "uFldNodeBroker"
    summary = "Vehicle side of the broker handshake: bridges to the shore and NODE_BROKER_PING."
    default_app_tick = 1.0
    settings = (
        Setting("try_shore_host", "pshare_route=localhost:9000", "the shore's MOOSDB (host:port)"),
        Setting("bridge", "src=NODE_REPORT_LOCAL,alias=NODE_REPORT", "a variable sent to the shore (repeatable)"),
    )
    subscribes = (Var("NODE_BROKER_ACK", "the shore's acknowledgement (qbridged)"),)
    publishes = (Var("NODE_BROKER_PING", "community, host, ports, time warp"), Var("PSHARE_CMD", "routes for pShare"))

    def on_startup(self) -> bool:
        try:
            shore = parse_pairs(self.config.get("try_shore_host") or "", "try_shore_host")
            self.shore = "%s:%d" % parse_route(shore["pshare_route"])
            self.bridges = []
            for spec in self.config.get_all("bridge"):
                pairs = parse_pairs(spec, "bridge")
                self.bridges.append((pairs["src"], pairs.get("alias") or pairs["src"]))
        except (ValueError, KeyError) as exc:
            self.report_config_warning(str(exc))
            return False
        self.acked = False
        self.key = 0
        return True

    def on_new_mail(self, mail: List[Any]) -> bool:
        for msg in mail:
            if msg.key() == "NODE_BROKER_ACK" and "status=ok" in msg.string():
                if not self.acked:
                    self.report_event("acknowledged by the shore: " + msg.string())
                self.acked = True
        return True

    def iterate(self) -> bool:
        if not self.acked:  # again until acknowledged: pShare may have registered after the first
            for src, alias in self.bridges + [("NODE_BROKER_PING", "NODE_BROKER_PING")]:
                self.notify("PSHARE_CMD", "cmd=output,src_name=%s,dest_name=%s,route=%s" % (src, alias, self.shore))
        if not self.acked or self.iteration % 10 == 0:
            self.notify("NODE_BROKER_PING", "community=%s,hostip=%s,port_db=%d,pshare_iroutes=%s:%d,"
                        "timewarp=%g,time=%.2f,key=%d" % (self.community, self.host, self.port, self.host,
                                                         self.port, self.time_warp, self.moos_time(), self.key))
            self.key += 1
        return True


class ShoreBroker(MOOSApp):
    """uFldShoreBroker: on each new vehicle's ping, open its qbridge and bridge routes and ACK."""

    app_name = "uFldShoreBroker"
    summary = "Shore side of the broker handshake: qbridge FOO_<V>/FOO_ALL -> FOO and bridges."
    default_app_tick = 4.0
    settings = (
        Setting("qbridge", "DEPLOY, NODE_REPORT, TAGGED, HAS_FLAG", "comma list of qbridged names (repeatable)"),
        Setting("bridge", "src=FLAG_SUMMARY", "a variable sent to every vehicle under the same name (repeatable)"),
    )
    subscribes = (Var("NODE_BROKER_PING", "a vehicle's ping"),)
    publishes = (Var("NODE_BROKER_ACK_<V>", "the acknowledgement"), Var("PSHARE_CMD", "routes for pShare"),
                 Var("UFSB_NODE_COUNT", "vehicles known"), Var("UFSB_QBRIDGE_VARS", "the qbridged names"),
                 Var("NODE_BROKER_VACK", "the vehicle just acknowledged"))

    def on_startup(self) -> bool:
        self.qbridge = [v.strip() for line in self.config.get_all("qbridge") for v in line.split(",") if v.strip()]
        if "NODE_BROKER_ACK" not in self.qbridge:
            self.qbridge.append("NODE_BROKER_ACK")
        self.bridges = []
        for spec in self.config.get_all("bridge"):
            try:
                pairs = parse_pairs(spec, "bridge")
                self.bridges.append((pairs["src"], pairs.get("alias") or pairs["src"]))
            except (GameVarError, KeyError) as exc:
                self.report_config_warning("bridge = %s: %s" % (spec, exc))
        self.nodes: Dict[str, str] = {}  # community -> its MOOSDB route
        self.notify("UFSB_QBRIDGE_VARS", ",".join(self.qbridge))
        return True

    def on_new_mail(self, mail: List[Any]) -> bool:
        for msg in mail:
            if msg.key() != "NODE_BROKER_PING":
                continue
            try:
                ping = _ping_fields(msg.string(), msg.key())
                name, route = ping["community"], ping["pshare_iroutes"].split("&")[0].strip()
                parse_route(route)
            except (GameVarError, KeyError, ValueError) as exc:
                self.report_run_warning("NODE_BROKER_PING %s: %s" % (msg.string(), exc))
                continue
            if name not in self.nodes:
                self.nodes[name] = route
                self.notify("UFSB_NODE_COUNT", float(len(self.nodes)))
                self.report_event("routes opened to %s at %s" % (name, route))
            self._open(name, route)  # on every ping: pShare ignores routes it has
            self.notify("NODE_BROKER_ACK_" + name.upper(), "community=%s,hostip=%s,port_db=%d,timewarp=%g,"
                        "status=ok,key=%s" % (self.community, self.host, self.port, self.time_warp,
                                              ping.get("key", "0")))
            self.notify("NODE_BROKER_VACK", name)
        return True

    def _open(self, name: str, route: str) -> None:
        up = name.upper()
        for var in self.qbridge:
            for src in (var + "_" + up, var + "_ALL"):
                self.notify("PSHARE_CMD", "cmd=output,src_name=%s,dest_name=%s,route=%s" % (src, var, route))
        for src, alias in self.bridges:
            self.notify("PSHARE_CMD", "cmd=output,src_name=%s,dest_name=%s,route=%s" % (src, alias, route))


class NodeComms(MOOSApp):
    """uFldNodeComms: each NODE_REPORT -> NODE_REPORT_<RECIPIENT> for every other vehicle in range."""

    app_name = "uFldNodeComms"
    summary = "Relay node reports to the other vehicles in comms range, COG added (NODE_REPORT_<V>)."
    default_app_tick = 10.0
    settings = (Setting("comms_range", "5000", "m"),)
    subscribes = (Var("NODE_REPORT", "the vehicles' reports, bridged from each vehicle"),)
    publishes = (Var("NODE_REPORT_<RECIPIENT>", "the report for that recipient (qbridged to it)"),)

    def on_startup(self) -> bool:
        self.range = self.config.get_float("comms_range", 5000.0)
        self.last: Dict[str, Any] = {}
        return True

    def on_new_mail(self, mail: List[Any]) -> bool:
        for msg, report in node_reports(self, mail):
            self.last[report.name] = report
            text = msg.string()
            head, sep, tail = text.partition(",DEP=")
            relayed = (head + ",COG=" + report.fields.get("HDG", "0") + sep + tail) if sep else text
            for other in self.last.values():
                if other.name != report.name and \
                        ((other.x - report.x) ** 2 + (other.y - report.y) ** 2) ** 0.5 <= self.range:
                    self.notify("NODE_REPORT_" + other.name.upper(), relayed)
        return True


def mission_hash(when: Optional[float] = None, rng: Optional[random.Random] = None) -> str:
    """``YYMMDD-HHMM`` + a letter + two words, as pMissionHash makes them."""
    words = ("LONG", "CHAD", "RUDE", "HUGO", "AVID", "TREE", "BLUE", "FISH", "WAVE", "DOCK", "SAIL",
             "MAST", "KEEL", "GULL", "TIDE", "REEF")
    rng = rng or random.Random()
    stamp = _time.strftime("%y%m%d-%H%M", _time.gmtime(_time.time() if when is None else when))
    return "%s%s-%s-%s" % (stamp, rng.choice("ABCDEFGHJKLMNPRSTVWXYZ"), rng.choice(words), rng.choice(words))


class MissionHash(MOOSApp):
    """pMissionHash: MISSION_HASH (bridged to every vehicle) and MHASH, at start and every 30 s."""

    app_name = "pMissionHash"
    summary = "Post the mission hash that groups one mission's logs (MISSION_HASH, MHASH)."
    default_app_tick = 1.0
    settings = (Setting("mission_hash", "", "a fixed hash (default: a new one at start)"),)
    publishes = (Var("MISSION_HASH", "mhash=<hash>,utc=<unwarped epoch>"), Var("MHASH", "the two words"))

    def on_startup(self) -> bool:
        self.mhash = self.config.get("mission_hash") or mission_hash()
        self.last = -1e300
        return True

    def iterate(self) -> bool:
        if self.moos_time() - self.last >= 30.0:
            self.last = self.moos_time()
            self.notify("MISSION_HASH", "mhash=%s,utc=%.2f" % (self.mhash, _time.time()))
            self.notify("MHASH", "-".join(self.mhash.split("-")[2:]))
        return True


class GameClock(MOOSApp):
    """uTimerScript stand-in: HEARTBEAT every second; the viewer's DEPLOY and PAUSE at set times.

    An operator's DEPLOY_ALL=true (``splash mission deploy``, the browser view's button) starts the
    game clock too; with ``deploy_at < 0`` only an operator deploys."""

    app_name = "uTimerScript"
    summary = "Shore heartbeat and the DEPLOY / PAUSE buttons at given MOOS seconds after start."
    default_app_tick = 4.0
    settings = (Setting("deploy_at", "5", "MOOS s after every vehicle is brokered to press DEPLOY (< 0: never, "
                                          "an operator's DEPLOY_ALL=true starts the game)"),
                Setting("wait_nodes", "4", "press DEPLOY only once this many vehicles are brokered"),
                Setting("game_time", "600", "MOOS s after DEPLOY to press PAUSE (<= 0: never)"))
    subscribes = (Var("UFSB_NODE_COUNT", "vehicles the shore broker knows"),
                  Var("DEPLOY_ALL", "an operator's deploy starts the game clock"))
    publishes = (Var("HEARTBEAT", "true every second"),
                 Var("DEPLOY_ALL", "and the rest of the DEPLOY / PAUSE buttons (launch/control.py)"),
                 Var("MOOS_MANUAL_OVERRIDE_ALL", ""), Var("RETURN_ALL", ""), Var("STATION_KEEP_ALL", ""),
                 Var("AQUATICUS_GAME_STATE", "pause"), Var("AQUATICUS_GAME_ALL", "play / pause"))

    def on_startup(self) -> bool:
        self.deploy_at = self.config.get_float("deploy_at", 5.0)
        self.wait_nodes = self.config.get_float("wait_nodes", 0.0)
        self.game_time = self.config.get_float("game_time", 0.0)
        self.nodes = 0.0
        self.all_nodes_at: Optional[float] = None
        self.deployed = self.paused = False
        self.deploy_time = 0.0
        self.last_beat = -1e300
        return True

    def on_new_mail(self, mail: List[Any]) -> bool:
        for msg in mail:
            if msg.key() == "UFSB_NODE_COUNT" and msg.is_double():
                self.nodes = msg.double()
            elif (msg.key() == "DEPLOY_ALL" and msg.is_string() and msg.source() != self.moos_name
                  and msg.string().strip().lower() == "true" and not self.deployed):
                self.deployed = True
                self.deploy_time = msg.time()
        return True

    def iterate(self) -> bool:
        now = self.moos_time()
        if now - self.last_beat >= 1.0:
            self.last_beat = now
            self.notify("HEARTBEAT", "true")
        elapsed = now - self.start_time
        if self.nodes < self.wait_nodes:
            self.all_nodes_at = None
        elif self.all_nodes_at is None:
            self.all_nodes_at = now
        if (not self.deployed and self.deploy_at >= 0 and self.all_nodes_at is not None
                and now - self.all_nodes_at >= self.deploy_at):
            self.deployed = True
            self.deploy_time = now
            for var, value in shore_posts("deploy") + [("AQUATICUS_GAME_ALL", "play")]:
                self.notify(var, value)
        if self.deployed and not self.paused and self.game_time > 0 and now - self.deploy_time >= self.game_time:
            self.paused = True
            for var, value in shore_posts("stop") + [("AQUATICUS_GAME_ALL", "pause")]:
                self.notify(var, value)
        return True
