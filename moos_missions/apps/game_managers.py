"""uFldTagManager and uFldFlagManager: the shoreside game managers as MOOS apps.

The rules live in ``game_rules.py``; these apps read the charles-2025-style ProcessConfig blocks,
hand the mail to the rules and post what the rules say, in order, at their AppTick. Requests are
answered after the tick's other mail (node reports, untags), as the real managers did.
"""
from typing import Any, List

from moos_missions.missions.gamevars import GameVarError, parse_point, parse_pts, parse_vname
from moos_missions.moos.app import MOOSApp, Setting, Var

from .game_rules import Flag, FlagRules, Post, TagRules


class _Manager(MOOSApp):
    def _post(self, posts: List[Post]) -> None:
        for var, value in posts:
            self.notify(var, value)


class TagManager(_Manager):
    """uFldTagManager (README §3 items 1-3; field.md A.3.6)."""

    app_name = "uFldTagManager"
    summary = "Tag manager: TAG_REQUEST -> TAG_RESULT_<V>, TAGGED_*, boundary tags, untags, CANTAG_SUMMARY."
    default_app_tick = 4.0
    settings = (
        Setting("zone_one", "pts={80,0:80,80:160,80:160,0}", "team one's zone"),
        Setting("zone_two", "pts={0,0:0,80:80,80:80,0}", "team two's zone"),
        Setting("team_one", "red", ""), Setting("team_two", "blue", ""),
        Setting("tag_range", "10", "m"), Setting("tag_min_interval", "10", "s after a tag before the next"),
    )
    subscribes = (Var("NODE_REPORT", "positions and teams"), Var("TAG_REQUEST", "vname=<V>"),
                  Var("UNTAG_REQUEST", "vname=<V> (the flag manager's home_post)"))
    publishes = (
        Var("TAG_RESULT_<V>", "event=N,src=..,team=..,tagged=..|rejected=.."), Var("TAG_RESULT_VERBOSE", ""),
        Var("TAGGED_<V>", "true/false (qbridged: TAGGED on V)"), Var("TAGGED_VEHICLES", "every tick"),
        Var("FLAG_RESET", "vname=<target>"), Var("CANTAG_<V>", ""), Var("CANTAG_SUMMARY", "name=<time>,..."),
        Var("ONFIELD_<V>", ""), Var("TAG_RELEASE_<V>", ""), Var("LED_TAGGED_<V>", ""), Var("SAY_MOOS*", ""),
    )

    def on_startup(self) -> bool:
        cfg = self.config
        try:
            zones = {(cfg.get("team_one") or "red").lower(): parse_pts(cfg.get("zone_one") or "", "zone_one"),
                     (cfg.get("team_two") or "blue").lower(): parse_pts(cfg.get("zone_two") or "", "zone_two")}
        except GameVarError as exc:
            self.report_config_warning(str(exc))
            return False
        self.rules = TagRules(zones, cfg.get_float("tag_range", 10.0), cfg.get_float("tag_min_interval", 10.0),
                              start_time=self.moos_time())
        return True

    def on_new_mail(self, mail: List[Any]) -> bool:
        requests = []
        now = self.moos_time()
        for msg in mail:
            key = msg.key()
            try:
                if key == "NODE_REPORT":
                    self.rules.node_report(msg.string())
                elif key == "UNTAG_REQUEST":
                    self._post(self.rules.untag(parse_vname(msg.string(), key), now))
                elif key == "TAG_REQUEST":
                    requests.append(parse_vname(msg.string(), key))
            except GameVarError as exc:
                self.report_run_warning(str(exc))
        for vname in requests:
            self._post(self.rules.request(vname, now))
        return True

    def iterate(self) -> bool:
        self._post(self.rules.tick(self.moos_time()))
        return True

    def build_report(self) -> str:
        return "vehicles: %s\ntagged: %s\nevents: %d, tags by team: %s" % (
            ", ".join(sorted(self.rules.nodes)), ", ".join(n for n, t in self.rules.tagged.items() if t),
            self.rules.event, self.rules.tags)


class FlagManager(_Manager):
    """uFldFlagManager (README §3 items 3-6; field.md A.3.7)."""

    app_name = "uFldFlagManager"
    summary = "Flag manager: FLAG_GRAB_REQUEST, captures (CTF_GOAL, *_SCORES), resets, untag-at-home posts."
    default_app_tick = 2.0
    settings = (
        Setting("flag", "x=140,y=40,label=red", "a flag (repeatable): home and owning team"),
        Setting("flag_range", "10", "m"),
    )
    subscribes = (Var("NODE_REPORT", "positions"), Var("FLAG_GRAB_REQUEST", "vname=<V> from community V"),
                  Var("FLAG_RESET", "vname=<V> | all"), Var("TAGGED_VEHICLES", "from the tag manager"))
    publishes = (
        Var("FLAG_SUMMARY", "flags joined by ' # ', owner= before label="), Var("HAS_FLAG_<V>", ""),
        Var("FLAG_GRAB_REPORT", "grabbed=<label> | Nothing grabbed - <reason>"), Var("<LABEL>_FLAG_GRABBED", ""),
        Var("CTF_GOAL", "vname=<UPPER>,vteam=..,flag=..,time=.."), Var("BLUE_SCORES", "double"),
        Var("RED_SCORES", "double"), Var("UNTAG_REQUEST", "vname=<V>, twice"), Var("UFMG_HEARTBEAT", ""),
    )

    def on_startup(self) -> bool:
        flags = []
        rng = self.config.get_float("flag_range", 10.0)
        for spec in self.config.get_all("flag"):
            try:
                x, y = parse_point(spec, "flag")
                label = [p.split("=", 1)[1] for p in spec.split(",") if p.strip().lower().startswith("label=")]
                flags.append(Flag(label[0].strip().lower(), x, y, rng))
            except (GameVarError, IndexError):
                self.report_config_warning("flag = %s: expected x=..,y=..,label=<team>" % spec)
                return False
        self.rules = FlagRules(flags, start_time=self.moos_time())
        self._post(self.rules.startup())
        return True

    def on_new_mail(self, mail: List[Any]) -> bool:
        grabs = []
        for msg in mail:
            key = msg.key()
            try:
                if key == "NODE_REPORT":
                    self.rules.node_report(msg.string())
                elif key == "TAGGED_VEHICLES":
                    self.rules.tagged_vehicles(msg.string())
                elif key == "FLAG_RESET":
                    self._post(self.rules.reset(msg.string()))
                elif key == "FLAG_GRAB_REQUEST":
                    grabs.append((parse_vname(msg.string(), key), msg.community()))
            except GameVarError as exc:
                self.report_run_warning(str(exc))
        for vname, community in grabs:
            self._post(self.rules.grab(vname, community))
        return True

    def iterate(self) -> bool:
        self._post(self.rules.tick(self.moos_time()))
        return True

    def build_report(self) -> str:
        return "flags: %s\nscores: %s, grabs: %s" % (self.rules.summary(), self.rules.scores, self.rules.grabs)
