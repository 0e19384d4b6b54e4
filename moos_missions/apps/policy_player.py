"""pPolicyPlayer: the stand-in player of the simulated game until pSplashAgent (issue 9) lands.

It plays a ``make_policy`` spec through the helm contract pSplashAgent uses (ACTION=CONTROL,
RLA_SPEED, RLA_HEADING, RLA_ACTION_COUNT), observing with the one MOOS-state -> observation
function (``Field.observe_players``, which calls the simulator's ``compute_obs``). It has none of
pSplashAgent's safety duties; ``splash mission game`` uses pSplashAgent when it is importable.
"""
from typing import Any, Dict, List

import numpy as np

from moos_missions.missions.field import FIELDS, Field, Player, slot_order
from moos_missions.missions.gamevars import (GameVarError, flag_holders, parse_cantag_summary,
                                              parse_flag_summary, parse_names, parse_node_report)
from moos_missions.moos.app import MOOSApp, Setting, Var
from splash.ctf.actions import action_map, actions_to_commands
from splash.ctf.policy import make_policy


class PolicyPlayer(MOOSApp):
    """Observe the game from MOOS mail, act with a policy spec, post RLA_* at AppTick."""

    app_name = "pPolicyPlayer"
    summary = "Stand-in player: a make_policy spec driving BHV_RLAgent's RLA_SPEED/RLA_HEADING."
    default_app_tick = 10.0
    settings = (
        Setting("policy", "heuristic:easy", "policy spec (make_policy)"),
        Setting("field", "aquaticus-sim", "field preset, or red_zone/blue_zone/red_flag/blue_flag"),
        Setting("players", "blue_one,blue_two,red_one,red_two", "every player of the game"),
        Setting("profile", "heron", "simulator profile of the policy"),
        Setting("seed", "0", "policy seed"),
    )
    subscribes = (Var("NAV_X", ""), Var("NAV_Y", ""), Var("NAV_HEADING", ""), Var("NAV_SPEED", ""),
                  Var("NODE_REPORT_<V>", "the other players"), Var("TAGGED_VEHICLES", ""),
                  Var("FLAG_SUMMARY", ""), Var("BLUE_SCORES", ""), Var("RED_SCORES", ""),
                  Var("CANTAG_SUMMARY", ""))
    publishes = (Var("ACTION", "CONTROL"), Var("RLA_SPEED", "m/s"), Var("RLA_HEADING", "compass deg"),
                 Var("RLA_ACTION_COUNT", "actions so far"))

    def on_startup(self) -> bool:
        cfg = self.config
        try:
            preset = cfg.get("field")
            self.field = FIELDS[preset]() if preset in FIELDS else Field.from_config(cfg, "pPolicyPlayer")
            self.players = [p.strip().lower() for p in (cfg.get("players") or "").split(",") if p.strip()]
            team_size = len(self.players) // 2
            self.cfg = self.field.sim_config(team_size, cfg.get("profile", "heron") or "heron")
            self.me = self.community.lower()
            self.slot = slot_order(self.players).index(self.me)
            self.policy = make_policy(cfg.get("policy", "heuristic:easy") or "", self.cfg, self.slot, 1,
                                      int(cfg.get_float("seed", 0.0)))
        except (ValueError, KeyError) as exc:
            self.report_config_warning(str(exc))
            return False
        self.table = action_map(self.cfg)
        self.nav: Dict[str, float] = {}
        self.reports: Dict[str, Any] = {}
        self.tagged: List[str] = []
        self.holders: Dict[str, str] = {}
        self.scores = {"blue": 0, "red": 0}
        self.cantag: Dict[str, float] = {}
        self.count = 0
        self.on_connect()  # the first on_connect ran before the players were known
        return True

    def on_connect(self) -> None:
        super().on_connect()
        for name in getattr(self, "players", []):
            self.register("NODE_REPORT_" + name.upper())

    def on_new_mail(self, mail: List[Any]) -> bool:
        for msg in mail:
            key = msg.key()
            try:
                if key.startswith("NAV_") and msg.is_double():
                    self.nav[key] = msg.double()
                elif key.startswith("NODE_REPORT_"):
                    report = parse_node_report(msg.string(), key)
                    self.reports[report.name] = report
                elif key == "TAGGED_VEHICLES":
                    self.tagged = parse_names(msg.string(), key)
                elif key == "FLAG_SUMMARY":
                    self.holders = flag_holders(parse_flag_summary(msg.string(), key))
                elif key in ("BLUE_SCORES", "RED_SCORES"):
                    self.scores[key.split("_")[0].lower()] = int(msg.double())
                elif key == "CANTAG_SUMMARY":
                    self.cantag = parse_cantag_summary(msg.string(), key)
            except GameVarError as exc:
                self.report_run_warning(str(exc))
        return True

    def iterate(self) -> bool:
        if len(self.nav) < 4 or any(p not in self.reports for p in self.players if p != self.me):
            return True
        now = self.moos_time()
        state = []
        for name in self.players:
            if name == self.me:
                x, y, h, s = self.nav["NAV_X"], self.nav["NAV_Y"], self.nav["NAV_HEADING"], self.nav["NAV_SPEED"]
            else:
                r = self.reports[name]
                x, y, h, s = r.x, r.y, r.heading, r.speed
            left = self.cantag.get(name, -1e300) - now
            cooldown = None if left <= 0 else self.cfg.tag_cooldown - left
            state.append(Player(name, x, y, h, s, name in self.tagged, name in self.holders, cooldown))
        raw, _ = self.field.observe_players(self.cfg, state, self.scores)
        action = self.policy.act(raw[self.slot][None].astype(np.float64))
        action = np.asarray(action)
        if action.ndim == 2:  # (1, 2) speed, relative heading
            speed, rel = float(action[0, 0]), float(action[0, 1])
        else:
            cmd_speed, cmd_rel = actions_to_commands(self.table, action.astype(np.int64))
            speed, rel = float(cmd_speed[0]), float(cmd_rel[0])
        self.count += 1
        self.notify("ACTION", "CONTROL")
        self.notify("RLA_SPEED", speed)
        self.notify("RLA_HEADING", (self.nav["NAV_HEADING"] + rel) % 360.0)
        self.notify("RLA_ACTION_COUNT", float(self.count))
        return True
