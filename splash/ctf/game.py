"""CTFGame: N independent capture-the-flag games stepped at once (ctf.md §1, 2024-IRL rules).

Every state array has the games on axis 0 and the agents (blue then red) on axis 1, and a step is a
fixed sequence of array operations in the order of ctf.md §1.4: clock, cooldowns, actions, motion
(x sim_speedup), grabs, tags, captures, untags, end of game. The only Python loops are over the
sim_speedup sub-steps, the two teams, and the ``team_size`` tagger slots of the tag resolution (the
original's "first found in id order, a target tagged earlier is no longer eligible" is a greedy
sequential match; with 1-3 taggers a slot loop over all games is cheaper and clearer than a
vectorized matching). Where the original handles agents one by one inside the motion update, the
only order effect that survives batching (a bouncing blue carrier returning the red flag before the
red agents' keep-out check) is reproduced explicitly.
Finished games are frozen: a step leaves them exactly as they were until they are reset.
"""
from functools import partial
from typing import Optional

import numpy as np

from splash.ctf import keepout2024
from splash.ctf.actions import action_map, actions_to_commands
from splash.ctf.config import HERON_PROFILES, CTFConfig
from splash.ctf.dynamics import DynamicsMemory, params_for, step_2024, step_moos, step_pyquaticus
from splash.ctf.observation import compass, compute_obs, normalize, wrap180

# state arrays a frozen (finished) game keeps through a step
_FROZEN_STATE = ("pos", "prev_pos", "heading", "speed", "tagged", "has_flag", "on_side", "cooldown",
                 "flag_pos", "flag_taken", "captures", "grabs", "tags", "steps", "time",
                 "oob", "made_tag", "grabbed", "captured", "_speed32")


class CTFGame:
    """Batch of ``n_games`` games of one configuration; see the module docstring for the step order.

    Public state (G = n_games, A = n_agents, blue agents first):
    ``pos`` (G, A, 2) m, ``heading`` (G, A) compass deg in [−180, 180), ``speed`` (G, A) m/s,
    ``tagged``/``has_flag``/``on_side`` (G, A) bool, ``cooldown`` (G, A) s (max = ready),
    ``flag_pos`` (G, 2, 2), ``flag_taken`` (G, 2), ``captures``/``grabs``/``tags`` (G, 2) per team,
    ``steps``/``time``/``done``/``winner`` (G,), ``thrust`` (G, A). Events of the last step: ``oob`` (G, A)
    bool (bounced off the boundary), ``made_tag`` (G, A) id of the agent it tagged or −1,
    ``grabbed``/``captured`` (G, A) bool.
    """

    def __init__(self, cfg: CTFConfig, n_games: int = 1, seed: Optional[int] = 0) -> None:
        if not isinstance(cfg, CTFConfig):
            raise TypeError(f"CTFGame: cfg must be a CTFConfig, got {type(cfg).__name__}")
        if not isinstance(n_games, (int, np.integer)) or isinstance(n_games, bool) or n_games < 1:
            raise ValueError(f"CTFGame: n_games must be an integer >= 1, got {n_games!r}")
        if seed is not None and (not isinstance(seed, (int, np.integer)) or seed < 0):
            raise ValueError(f"CTFGame: seed must be None or an integer >= 0, got {seed!r}")
        self.cfg = cfg
        self.n_games = G = int(n_games)
        self.n_agents = A = cfg.n_agents
        self.rng = np.random.default_rng(seed)
        n = cfg.team_size
        self._n = n
        self._team = cfg.team_of
        self._own_home = cfg.flag_home[self._team]            # (A, 2)
        self._opp_team = 1 - self._team                        # whose flag each agent attacks
        self._table = action_map(cfg)
        self._params = params_for(cfg)
        self._heron = cfg.profile in HERON_PROFILES
        self._moos = self._params.moos is not None   # step_moos also reads the heading
        self._dynamics = step_pyquaticus if self._heron else partial(step_2024, fixed=cfg.fixed)
        # the 2024 original's own arithmetic (float32 velocity round trip, its orders of operations)
        self._original = not self._heron and not cfg.fixed
        self._mem = DynamicsMemory(self._params, (G, A))
        w, h = cfg.world_size
        r = cfg.agent_radius
        self._bounds = (r, w - r, r, h - r)
        # spawn (ctf.md §1.13): blue at 3W/4 facing west, red at W/4 facing east
        slot = np.arange(A) % n
        self._spawn_pos = np.stack([np.where(self._team == 0, 0.75 * w, 0.25 * w),
                                    h / (n + 1) * (slot + 1)], axis=-1)
        self._spawn_heading = np.where(self._team == 0, -90.0, 90.0)
        # tagged agents with teleport_on_tag: own flag home moved keepout + 0.1 m toward the scrimmage
        toward = np.sign(cfg.scrimmage_x - self._own_home[:, 0])
        self._toward_scrimmage = np.stack([toward, np.zeros(A)], -1)
        self._tag_spot = self._own_home + (cfg.flag_keepout + 0.1) * self._toward_scrimmage

        self.pos = np.zeros((G, A, 2))
        self.prev_pos = np.zeros((G, A, 2))
        self.heading = np.zeros((G, A))
        self.speed = np.zeros((G, A))
        self._speed32 = np.zeros((G, A), dtype=bool)   # speed holds a float32 value (see _speed_error_2024)
        self._trig = None                              # (heading, sin, cos) of the last update
        self.tagged = np.zeros((G, A), dtype=bool)
        self.has_flag = np.zeros((G, A), dtype=bool)
        self.on_side = np.ones((G, A), dtype=bool)
        self.cooldown = np.zeros((G, A))
        self.flag_pos = np.zeros((G, 2, 2))
        self.flag_taken = np.zeros((G, 2), dtype=bool)
        self.captures = np.zeros((G, 2), dtype=np.int64)
        self.grabs = np.zeros((G, 2), dtype=np.int64)
        self.tags = np.zeros((G, 2), dtype=np.int64)
        self.steps = np.zeros(G, dtype=np.int64)
        self.time = np.zeros(G)
        self.done = np.zeros(G, dtype=bool)
        self.winner = np.full(G, -1, dtype=np.int64)
        self.oob = np.zeros((G, A), dtype=bool)
        self.made_tag = np.full((G, A), -1, dtype=np.int64)
        self.grabbed = np.zeros((G, A), dtype=bool)
        self.captured = np.zeros((G, A), dtype=bool)
        self.reset()

    @property
    def thrust(self) -> np.ndarray:
        """(G, A) current thrust (percent) of every agent's controller."""
        return self._mem.thrust

    # ---- reset ----------------------------------------------------------------------------------
    def reset(self, pos: Optional[np.ndarray] = None, heading: Optional[np.ndarray] = None,
              speed: Optional[np.ndarray] = None, games: Optional[np.ndarray] = None,
              random_init: bool = False, varied: Optional[bool] = None) -> None:
        """Start the selected games afresh (all if ``games`` is None; a bool mask or index array).

        Default start is ctf.md §1.13; ``random_init`` draws positions uniformly in each team's own
        half (inside the boundary margin, outside its flag keep-out) and headings uniformly, from the
        seeded ``rng``. ``varied`` (default ``cfg.varied_start``) jitters the §1.13 start instead, see
        `_varied_start`. ``pos``/``heading``/``speed`` override, shaped (g, A, 2)/(g, A)/(g, A) for the
        g selected games (or broadcastable to that). A given speed comes with the thrust that holds it.
        PID memories are kept across resets, as in the original.
        """
        sel = np.arange(self.n_games) if games is None else _selection(games, self.n_games)
        g, A = len(sel), self.n_agents
        if random_init:
            new_pos, new_heading = self._random_start(g)
        elif self.cfg.varied_start if varied is None else varied:
            new_pos, new_heading = self._varied_start(g)
        else:
            new_pos = np.broadcast_to(self._spawn_pos, (g, A, 2))
            new_heading = np.broadcast_to(self._spawn_heading, (g, A))
        new_pos = new_pos if pos is None else _state_input("pos", pos, (g, A, 2))
        new_heading = new_heading if heading is None else wrap180(_state_input("heading", heading, (g, A)))
        new_speed = np.zeros((g, A)) if speed is None else _state_input("speed", speed, (g, A))
        if ((new_speed < 0) | (new_speed > self.cfg.max_speed)).any():
            raise ValueError(f"CTFGame.reset: speed must be in [0, max_speed = {self.cfg.max_speed:g}] m/s")

        self.pos[sel] = new_pos
        self.prev_pos[sel] = new_pos
        self.heading[sel] = new_heading
        self.speed[sel] = new_speed
        self._speed32[sel] = False
        self._mem.restart(sel, self._params, new_heading, new_speed)
        x = new_pos[..., 0]
        self.on_side[sel] = np.where(self._team == 0, x >= self.cfg.scrimmage_x, x <= self.cfg.scrimmage_x)
        self.cooldown[sel] = self.cfg.tag_cooldown
        self.flag_pos[sel] = self.cfg.flag_home
        for name in ("tagged", "has_flag", "flag_taken", "oob", "grabbed", "captured", "done"):
            getattr(self, name)[sel] = False
        for name in ("captures", "grabs", "tags", "steps", "time"):
            getattr(self, name)[sel] = 0
        self.made_tag[sel] = -1
        self.winner[sel] = -1

    def _varied_start(self, g: int):
        """The seeded varied start: each agent's §1.13 spawn moved uniformly by up to ±W/8 in x and
        ±0.45·H/(n+1) in y (so the slots keep their order across the field), kept inside the
        boundary margin and its own half and at least 2 m outside its own flag keep-out, and its
        heading turned by up to ±45°. Drawn from the game's seeded ``rng``."""
        cfg = self.cfg
        x0, x1, y0, y1 = self._bounds
        sx = cfg.scrimmage_x
        lo = np.where(self._team == 0, max(sx, x0), x0)
        hi = np.where(self._team == 0, x1, min(sx, x1))
        dx, dy = cfg.width / 8.0, 0.45 * cfg.height / (self._n + 1)
        pos = np.empty((g, self.n_agents, 2))
        redraw = np.ones((g, self.n_agents), dtype=bool)
        while redraw.any():  # rejection of starts near the own keep-out; rare, a few rounds at most
            cols = np.nonzero(redraw)[1]
            jitter = self.rng.uniform(-1.0, 1.0, (len(cols), 2)) * [dx, dy]
            spot = self._spawn_pos[cols] + jitter
            pos[redraw] = np.stack([np.clip(spot[:, 0], lo[cols], hi[cols]), np.clip(spot[:, 1], y0, y1)], -1)
            redraw = np.hypot(*np.moveaxis(pos - self._own_home, -1, 0)) <= cfg.flag_keepout + 2.0
        heading = wrap180(self._spawn_heading + self.rng.uniform(-45.0, 45.0, (g, self.n_agents)))
        return pos, heading

    def _random_start(self, g: int):
        cfg = self.cfg
        x0, x1, y0, y1 = self._bounds
        sx = cfg.scrimmage_x
        lo = np.where(self._team == 0, max(sx, x0), x0)
        hi = np.where(self._team == 0, x1, min(sx, x1))
        pos = np.empty((g, self.n_agents, 2))
        redraw = np.ones((g, self.n_agents), dtype=bool)
        while redraw.any():  # rejection of starts inside the own keep-out; a few rounds at most
            k = int(redraw.sum())
            cols = np.nonzero(redraw)[1]
            pos[redraw] = np.stack([self.rng.uniform(lo[cols], hi[cols]), self.rng.uniform(y0, y1, k)], -1)
            redraw = np.hypot(*np.moveaxis(pos - self._own_home, -1, 0)) <= cfg.flag_keepout
        return pos, self.rng.uniform(-180.0, 180.0, (g, self.n_agents))

    # ---- step -----------------------------------------------------------------------------------
    def step(self, actions: np.ndarray) -> None:
        """Advance every unfinished game by one step (sim_speedup motion updates).

        ``actions``: int (G, A) ACTION_MAP indices (negative ones count from the end, −1 = no-op),
        or float (G, A, 2) (desired speed m/s, clipped to [0, max_speed]; relative heading deg,
        wrapped to (−180, 180]). Bad actions raise before any game moves.
        """
        desired_speed, heading_error = self._commands(actions)
        frozen = self.done.copy() if self.done.any() else None
        if frozen is not None:
            kept = {name: getattr(self, name)[frozen] for name in _FROZEN_STATE}
            kept_mem = [a[frozen] for a in self._mem.arrays()]

        cfg = self.cfg
        self.steps += 1
        self.time[...] = self.steps * cfg.step_dt  # counted, not summed: 100 s is exactly 1000 steps
        np.minimum(self.cooldown + cfg.step_dt, cfg.tag_cooldown, out=self.cooldown)
        self.oob[...] = False
        self.made_tag[...] = -1
        self.grabbed[...] = False
        self.captured[...] = False
        for _ in range(cfg.sim_speedup):
            self._move(desired_speed, heading_error)
        self._grab()
        self._tag()
        self._capture()
        if not cfg.teleport_on_tag:
            self._untag()
        self._check_end(frozen)

        if frozen is not None:
            for name, value in kept.items():
                getattr(self, name)[frozen] = value
            for array, value in zip(self._mem.arrays(), kept_mem):
                array[frozen] = value

    def _commands(self, actions: np.ndarray):
        shape = (self.n_games, self.n_agents)
        act = np.asarray(actions)
        if act.dtype.kind in "iu":
            if act.shape != shape:
                raise ValueError(f"CTFGame.step: discrete actions have shape {act.shape}, expected {shape}")
            try:
                return actions_to_commands(self._table, act)
            except ValueError as exc:
                raise ValueError(f"CTFGame.step: {exc}; positions are [game, agent]") from None
        if act.dtype.kind == "f":
            if act.shape != shape + (2,):
                raise ValueError(f"CTFGame.step: continuous actions have shape {act.shape}, "
                                 f"expected {shape + (2,)} (speed m/s, relative heading deg)")
            if not np.isfinite(act).all():
                g, a = np.argwhere(~np.isfinite(act).all(-1))[0]
                raise ValueError(f"CTFGame.step: non-finite continuous action for game {g}, agent {a}")
            # wrapped to (−180, 180], so that the discrete table's 180 keeps its turn direction
            return np.clip(act[..., 0], 0.0, self.cfg.max_speed), -wrap180(-act[..., 1])
        raise TypeError("CTFGame.step: actions must be int indices or float (speed, heading), "
                        f"got {act.dtype}")

    def _move(self, desired_speed: np.ndarray, heading_error: np.ndarray) -> None:
        """One motion update of every agent (ctf.md §1.4 step 4, §1.9, §1.10, §2)."""
        cfg, n = self.cfg, self._n
        pos, x, y = self.pos, self.pos[..., 0], self.pos[..., 1]
        sx = cfg.scrimmage_x
        self.on_side[:, :n] = x[:, :n] >= sx
        self.on_side[:, n:] = x[:, n:] <= sx
        x0, x1, y0, y1 = self._bounds
        oob = (x < x0) | (x > x1) | (y < y0) | (y > y1)  # pre-move position
        any_oob = bool(oob.any())

        if self.tagged.any():  # tagged agents ignore their action and drive to their own flag home
            gi, ai = np.nonzero(self.tagged)
            to_home = self._own_home[ai] - pos[gi, ai]
            desired_speed, heading_error = desired_speed.copy(), heading_error.copy()
            desired_speed[gi, ai] = cfg.max_speed
            if self._original:
                heading_error[gi, ai] = _relative_bearing_2024(to_home, self.heading[gi, ai])
            else:
                heading_error[gi, ai] = wrap180(compass(to_home) - self.heading[gi, ai])
        speed = self.speed
        if self._moos:
            new_speed, turn = step_moos(self._params, self._mem, speed, desired_speed, heading_error,
                                        cfg.tau, self.heading)
        elif self._original:
            new_speed, turn = self._dynamics(self._params, self._mem, speed, desired_speed, heading_error,
                                             cfg.tau, speed_error=self._speed_error_2024(desired_speed))
        else:
            new_speed, turn = self._dynamics(self._params, self._mem, speed, desired_speed, heading_error,
                                             cfg.tau)
        start = pos.copy()
        if self._original:
            new_heading = wrap180(self.heading + turn)
            kept = self._keep_out_2024(start, new_speed, new_heading, oob)
        else:
            self._keep_out(start, new_speed, turn, oob)
        if any_oob:  # what a bounce restores, taken before the state moves on
            back, back_heading = self.prev_pos[oob], self.heading[oob]

        if self._original:
            self._integrate_2024(start, new_speed, new_heading, oob, kept)
            if any_oob:
                self._bounce(oob, back, back_heading)
            self._carry_flags()
            return
        # position by mean speed along the mean of old and new heading (|turn| < 180°, so the
        # half-way angle is that mean)
        mean = np.radians(self.heading + 0.5 * turn)
        travel = cfg.tau * 0.5 * (new_speed + speed)
        pos[..., 0] = start[..., 0] + travel * np.sin(mean)
        pos[..., 1] = start[..., 1] + travel * np.cos(mean)
        self.prev_pos[...] = start
        self.heading[...] = wrap180(self.heading + turn)
        if self._heron:  # Heron models (pyquaticus 2025, uSimMarine) keep the averaged velocity as speed
            new_speed = 0.5 * (new_speed + speed)
        np.clip(new_speed, 0.0, cfg.max_speed, out=self.speed)
        if any_oob:
            self._bounce(oob, back, back_heading)
        self._carry_flags()

    def _speed_error_2024(self, desired_speed: np.ndarray) -> np.ndarray:
        """desired − current speed as the original computes it (ctf.md §2.1, float32 notes).

        The original hands every action to its controllers as a float32 (speed, heading) pair, and a
        speed re-derived from its float32 velocity is a float32 too: where both are float32 (an
        untagged agent whose last update re-derived its speed) the difference is taken in float32.
        Tagged agents are driven at the float64 max speed; other speeds (0 after a bounce, the max
        after clipping, a slow boat's) are float64.
        """
        both32 = self._speed32 & ~self.tagged
        error = desired_speed - self.speed
        f32 = desired_speed.astype(np.float32) - self.speed.astype(np.float32)
        np.copyto(error, f32, where=both32)
        return error

    def _integrate_2024(self, start: np.ndarray, new_speed: np.ndarray, new_heading: np.ndarray,
                        oob: np.ndarray, kept: np.ndarray) -> None:
        """New heading, speed and position in the 2024 original's arithmetic (ctf.md §2.1 steps 7-9).

        The original turns (speed, new heading) into a float32 velocity vector and, when the speed
        is above 0.1 m/s, reads speed and heading back from it: the stored speed is that vector's
        float32 length. Speeds change by exactly 0.1 m/s per step so often that the accel clamp's
        test sits on ties, and these last bits decide it. Agents slid by the keep-out get their
        speed and heading from the (float64) slid velocity instead (``_keep_out_2024``); bounced
        agents are left to ``_bounce``.
        """
        cfg = self.cfg
        speed = self.speed
        fast = (new_speed > 0.1) & ~oob & ~kept
        rad = np.radians(_fold360(90.0 - new_heading))
        vx = (new_speed * np.cos(rad)).astype(np.float32)
        vy = (new_speed * np.sin(rad)).astype(np.float32)
        np.copyto(new_speed, np.sqrt(vx * vx + vy * vy), where=fast)
        np.copyto(new_heading, _compass_2024(vx.astype(float), vy.astype(float)), where=fast)
        total = new_speed + speed
        # float32 + float32 stays float32 in the original
        np.copyto(total, new_speed.astype(np.float32) + speed.astype(np.float32), where=fast & self._speed32)
        sin0, cos0 = self._heading_trig()
        h1 = np.radians(new_heading)
        sin1, cos1 = np.sin(h1), np.cos(h1)
        # unit vector of the mean heading atan2(Σsin, Σcos): the original takes sin and cos of that
        # angle; normalizing the sums is the same direction to ~1e-16 at a tenth of the cost (the
        # old and new heading are never opposite: a turn is at most ~10° per update)
        east, north = sin1 + sin0, cos1 + cos0
        norm = np.sqrt(east * east + north * north)
        norm[norm == 0.0] = 1.0   # (no direction only if both sums vanish: then no motion either)
        step = total / 2.0
        self.pos[..., 0] = start[..., 0] + east / norm * step * cfg.tau
        self.pos[..., 1] = start[..., 1] + north / norm * step * cfg.tau
        self.prev_pos[...] = start
        self.heading[...] = new_heading
        self._trig = (new_heading, sin1, cos1)
        self._speed32[...] = fast & (new_speed <= cfg.max_speed)
        np.clip(new_speed, 0.0, cfg.max_speed, out=self.speed)

    def _heading_trig(self):
        """sin and cos of the current headings (rad), kept from the last update where the heading
        has not changed since (bounces, resets and frozen games are recomputed)."""
        if self._trig is None:
            rad = np.radians(self.heading)
            return np.sin(rad), np.cos(rad)
        cached, sin, cos = self._trig
        changed = cached != self.heading
        if changed.any():
            rad = np.radians(self.heading[changed])
            sin, cos = sin.copy(), cos.copy()
            sin[changed], cos[changed] = np.sin(rad), np.cos(rad)
        return sin, cos

    def _keep_out_hits(self, start: np.ndarray, oob: np.ndarray) -> np.ndarray:
        """(G, A) agents inside their own flag's keep-out (pre-move) while that flag is home."""
        cfg, n = self.cfg, self._n
        rel = start - self._own_home
        inside = np.einsum("gai,gai->ga", rel, rel) < cfg.flag_keepout ** 2
        if not inside.any():
            return inside
        own_taken = self.flag_taken[:, self._team].copy()
        # agents move in id order: a blue carrier bouncing this update has already returned the red
        # flag when the red agents (later ids) are checked
        own_taken[:, n:] &= ~(oob[:, :n] & self.has_flag[:, :n]).any(1, keepdims=True)
        return inside & ~own_taken & ~oob

    def _keep_out_2024(self, start: np.ndarray, new_speed: np.ndarray, new_heading: np.ndarray,
                       oob: np.ndarray) -> np.ndarray:
        """The keep-out slide in the 2024 original's arithmetic (splash/ctf/keepout2024.py): the
        agent is placed on the circle, and above 0.1 m/s its speed and heading come from the slid
        float64 velocity. Returns the (G, A) mask of the agents it moved."""
        hit = self._keep_out_hits(start, oob)
        for g, a in zip(*np.nonzero(hit)):
            s, h = new_speed[g, a], new_heading[g, a]
            rad = np.radians(np.mod(90.0 - h, 360.0))
            vel32 = np.array([s * np.cos(rad), s * np.sin(rad)], dtype=np.float32)
            point, vel = keepout2024.slide(start[g, a], self.prev_pos[g, a], self._own_home[a],
                                           self.cfg.flag_keepout, vel32)
            start[g, a] = point
            if s > 0.1:   # (scalar math here, as the original: np.arctan2 can differ in the last bit)
                new_speed[g, a] = np.linalg.norm(vel)
                new_heading[g, a] = keepout2024.compass(vel)
        return hit

    def _keep_out(self, start: np.ndarray, new_speed: np.ndarray, turn: np.ndarray,
                  oob: np.ndarray) -> None:
        """Own-flag keep-out (pre-move check): back to where the path entered, radial velocity removed."""
        cfg = self.cfg
        hit = self._keep_out_hits(start, oob)
        if not hit.any():
            return
        gi, ai = np.nonzero(hit)
        home = self._own_home[ai]
        radius = cfg.flag_keepout + 0.1
        p, q = start[gi, ai], self.prev_pos[gi, ai]
        d = p - q  # entry point: smaller root of |q + t·d − home| = radius along the last path
        f = q - home
        a = np.einsum("ki,ki->k", d, d)
        b = np.einsum("ki,ki->k", f, d)
        c = np.einsum("ki,ki->k", f, f) - radius ** 2
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (-b - np.sqrt(np.maximum(b * b - a * c, 0.0))) / a
        entry = q + t[:, None] * d
        # an agent placed inside (no path) is pushed straight out, or toward the scrimmage from dead centre
        out = p - home
        norm = np.hypot(out[:, 0], out[:, 1])[:, None]
        out = np.where(norm > 0, out / np.where(norm > 0, norm, 1.0), self._toward_scrimmage[ai])
        placed = np.where((a > 0)[:, None], entry, home + radius * out)
        start[gi, ai] = placed

        s = new_speed[gi, ai]
        heading = self.heading[gi, ai]
        rad = np.radians(heading + turn[gi, ai])
        vel = s[:, None] * np.stack([np.sin(rad), np.cos(rad)], -1)
        u = (placed - home) / radius
        vel -= np.einsum("ki,ki->k", vel, u)[:, None] * u
        slid = np.hypot(vel[:, 0], vel[:, 1])
        fast = s > 0.1  # speed and heading are re-derived from the slid velocity only when moving
        new_speed[gi[fast], ai[fast]] = slid[fast]
        turns = fast & (slid > 1e-9)  # a head-on approach stops dead: a zero vector has no heading
        turn[gi[turns], ai[turns]] = wrap180(compass(vel) - heading)[turns]

    def _bounce(self, oob: np.ndarray, back: np.ndarray, back_heading: np.ndarray) -> None:
        """Agents that started the update out of bounds (ctf.md §1.9): they do not move this update."""
        cfg = self.cfg
        gi, ai = np.nonzero(oob)
        self.oob |= oob
        np.add.at(self.tags, (gi, self._opp_team[ai]), 1)  # a wall hit counts as an opponent tag
        self._drop_flags(oob & self.has_flag)
        if cfg.teleport_on_tag:
            back, back_heading = self._spawn_pos[ai], self._spawn_heading[ai]
        else:
            back_heading = wrap180(back_heading + 180.0)
        self.pos[oob] = back
        self.prev_pos[oob] = back
        self.heading[oob] = back_heading
        self.speed[oob] = 0.0
        self._speed32[oob] = False
        self._mem.thrust[oob] = 0.0
        if cfg.tag_on_wall_collision:
            self.tagged |= oob

    def _drop_flags(self, carriers: np.ndarray) -> None:
        """Carriers lose the flag they hold; it returns home."""
        if not carriers.any():
            return
        gi, ai = np.nonzero(carriers)
        flag = self._opp_team[ai]
        self.has_flag[gi, ai] = False
        self.flag_taken[gi, flag] = False
        self.flag_pos[gi, flag] = self.cfg.flag_home[flag]

    def _carry_flags(self) -> None:
        n = self._n
        for team, agents in ((1, slice(0, n)), (0, slice(n, None))):  # blue carries red's flag, red blue's
            holders = self.has_flag[:, agents]
            held = holders.any(1)
            if held.any():
                carried = (holders[..., None] * self.pos[:, agents]).sum(1)
                self.flag_pos[held, team] = carried[held]

    # ---- events -----------------------------------------------------------------------------------
    def _grab(self) -> None:
        """Flag pickups (ctf.md §1.7): per team the first eligible agent in id order."""
        opp = self._opp_team
        to_flag = self.flag_pos[:, opp] - self.pos
        near = np.einsum("gai,gai->ga", to_flag, to_flag) < self.cfg.catch_radius ** 2
        can = near & ~self.has_flag & ~self.tagged & ~self.flag_taken[:, opp]
        if not can.any():
            return
        n = self._n
        for agents in (slice(0, n), slice(n, None)):
            team_can = can[:, agents]
            gi = np.nonzero(team_can.any(1))[0]
            ai = team_can[gi].argmax(1) + agents.start
            self.has_flag[gi, ai] = True
            self.grabbed[gi, ai] = True
            self.flag_taken[gi, opp[ai]] = True
            self.grabs[gi, self._team[ai]] += 1

    def _tag(self) -> None:
        """Tags (ctf.md §1.5): taggers in id order each tag the first eligible target in id order."""
        cfg, n = self.cfg, self._n
        if cfg.teleport_on_tag:
            self.tagged[...] = False
        blue, red = self.pos[:, :n], self.pos[:, n:]
        diff = blue[:, :, None] - red[:, None]
        dist2 = np.einsum("gijk,gijk->gij", diff, diff)                  # (G, blue i, red j)
        close = (dist2 > 0) & (dist2 < cfg.catch_radius ** 2)
        tagger = self.on_side & ~self.tagged & (self.cooldown >= cfg.tag_cooldown)
        target = ~self.on_side & ~self.tagged
        # cand[g, team, k, m]: team's k-th agent may tag the opponent team's m-th agent. Taggers are on
        # their own side and targets off theirs, so no agent is both: the teams resolve independently
        cand = np.stack([close & tagger[:, :n, None] & target[:, None, n:],
                         close.transpose(0, 2, 1) & tagger[:, n:, None] & target[:, None, :n]], axis=1)
        if not cand.any():
            return
        hit = np.zeros((self.n_games, 2, n), dtype=bool)  # targets tagged so far, per tagging team
        made = np.full((self.n_games, 2, n), -1, dtype=np.int64)
        for k in range(n):
            free = cand[:, :, k] & ~hit
            found = free.any(-1)
            first = free.argmax(-1)
            gi, ti = np.nonzero(found)
            hit[gi, ti, first[gi, ti]] = True
            made[gi, ti, k] = first[gi, ti]
        # target indices -> agent ids (blue's targets are red: offset n)
        tagger_ids = made >= 0
        self.made_tag[:, :n] = np.where(tagger_ids[:, 0], made[:, 0] + n, -1)
        self.made_tag[:, n:] = np.where(tagger_ids[:, 1], made[:, 1], -1)
        self.cooldown[tagger_ids.reshape(self.n_games, -1)] = 0.0
        self.tags += tagger_ids.sum(-1)
        newly = np.concatenate([hit[:, 1], hit[:, 0]], axis=1)            # (G, A) agents tagged now
        self._drop_flags(newly & self.has_flag)
        self.tagged |= newly
        if cfg.teleport_on_tag:
            spot = np.broadcast_to(self._tag_spot, self.pos.shape)
            self.pos[newly] = spot[newly]
            self.prev_pos[newly] = spot[newly]
            self.speed[newly] = 0.0

    def _capture(self) -> None:
        """Captures (ctf.md §1.8): a carrier on its own side scores; only the first per step (2024)."""
        can = self.has_flag & self.on_side
        gi = np.nonzero(can.any(1))[0]
        if not gi.size:
            return
        ai = can[gi].argmax(1)
        self.captured[gi, ai] = True
        self.captures[gi, self._team[ai]] += 1
        first = np.zeros_like(can)
        first[gi, ai] = True
        self._drop_flags(first)

    def _untag(self) -> None:
        """Tagged agents within catch radius of their own flag home are untagged (ctf.md §1.6)."""
        if not self.tagged.any():
            return
        rel = self.pos - self._own_home
        home = np.einsum("gai,gai->ga", rel, rel) < self.cfg.catch_radius ** 2
        self.tagged &= ~home

    def _check_end(self, frozen: Optional[np.ndarray]) -> None:
        """Red's win is checked before blue's, then the clock (ctf.md §1.11)."""
        cfg = self.cfg
        red = self.captures[:, 1] >= cfg.max_score
        blue = self.captures[:, 0] >= cfg.max_score
        ended = red | blue | (self.steps >= cfg.max_steps)
        if frozen is not None:
            ended &= ~frozen
        self.winner[ended] = np.where(red[ended], 1, np.where(blue[ended], 0, -1))
        self.done |= ended

    # ---- observation -------------------------------------------------------------------------------
    def observe(self, normalized: bool = True) -> np.ndarray:
        """(G, A, obs_dim) observation of every agent (ctf.md §4), normalized to [−1, 1] by default."""
        raw = compute_obs(self.cfg, self)
        return normalize(self.cfg, raw) if normalized else raw


def _fold360(deg: np.ndarray) -> np.ndarray:
    """``deg mod 360`` for deg in [−360, 360) (a float mod that is exact there, without np.mod's cost)."""
    return np.where(deg < 0.0, deg + 360.0, deg)


def _compass_2024(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Nautical direction of (x, y) as the original computes it: (90 − atan2(y, x)) mod 360, folded
    to (−180, 180]."""
    deg = _fold360(90.0 - np.degrees(np.arctan2(y, x)))
    return np.where(deg > 180.0, deg - 360.0, deg)


def _relative_bearing_2024(vec: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """The original's bearing of ``vec`` relative to ``heading`` (its mag_bearing_to arithmetic):
    compass = (90 − atan2(y, x)) mod 360 folded to (−180, 180], then (compass − heading) mod 360
    folded the same way. Same angle as ``wrap180(compass(vec) - heading)``, other last bits."""
    rel = np.mod(_compass_2024(vec[..., 0], vec[..., 1]) - heading, 360.0)
    return np.where(rel > 180.0, rel - 360.0, rel)


def _selection(games: np.ndarray, n_games: int) -> np.ndarray:
    sel = np.asarray(games)
    if sel.dtype == bool:
        if sel.shape != (n_games,):
            raise ValueError(f"CTFGame.reset: games mask has shape {sel.shape}, expected ({n_games},)")
        return np.nonzero(sel)[0]
    if sel.dtype.kind not in "iu":
        raise TypeError(f"CTFGame.reset: games must be a bool mask or integer indices, got {sel.dtype}")
    sel = sel.ravel()
    if sel.size and (sel.min() < -n_games or sel.max() >= n_games):
        raise ValueError(f"CTFGame.reset: game index out of range for {n_games} games")
    return np.unique(sel % n_games)


def _state_input(name: str, value: np.ndarray, shape: tuple) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"CTFGame.reset: {name} must be numbers shaped {shape}, got {value!r:.60}") from None
    try:
        arr = np.broadcast_to(arr, shape)
    except ValueError:
        raise ValueError(f"CTFGame.reset: {name} has shape {arr.shape}, expected {shape}") from None
    if not np.isfinite(arr).all():
        raise ValueError(f"CTFGame.reset: {name} contains non-finite values")
    return arr

