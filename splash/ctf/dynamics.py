"""Vehicle dynamics: desired speed and heading error -> new speed and heading, for arrays of agents.

All models are uSimMarine + pMarinePID chains (ctf.md §2). ``step_2024`` is the SPLASH-era model with
its two trajectory-changing quirks kept on purpose (subtractive turn loss, accel clamp applied to the
new speed instead of the old one); ``fixed=True`` turns them off. ``step_pyquaticus`` is pyquaticus
2025's Heron model (profile ``heron-pyquaticus``). ``step_moos`` is what the MOOS-IvP apps themselves
do (profile ``heron``: uSimMarineV22 + pMarinePIDV22; ``heron-legacy``: the deprecated pair): the turn
rate scaled with speed, the yaw derivative averaged over its last samples, the PID reading NAV_* that
the simulator posts every second update with the speed snapped to 0.01 m/s. Controller memories
(thrust, PID errors, what the PID last read) live in a `DynamicsMemory` of arrays so one call advances
every agent of every game. The heading comes back as a change (a few degrees, unwrapped) so the caller
can average old and new heading without trigonometry.
"""
from dataclasses import dataclass
from typing import List, Optional, Tuple

import numpy as np

from splash.ctf.config import CTFConfig
from splash.ctf.observation import wrap180


@dataclass(frozen=True)
class PIDGains:
    """One pMarinePID loop: output = kp·e + kd·de/dt + ki·∫e, integral clamped to ±integral_limit."""

    kp: float
    kd: float = 0.0
    ki: float = 0.0
    integral_limit: float = 0.0
    zero_first_derivative: bool = False  # 2025: no derivative kick on the very first call


@dataclass(frozen=True)
class USVParams:
    """Constants of one vehicle model (thrust map as (thrust, speed) breakpoints)."""

    map_thrust: Tuple[float, ...]
    map_speed: Tuple[float, ...]
    max_thrust: float
    max_rudder: float
    turn_loss: float
    turn_rate: float
    max_acc: float  # m/s², 0 = unlimited
    max_dec: float
    max_speed: float
    speed_pid: PIDGains
    heading_pid: PIDGains
    thrust_gain: float = 1.0  # 2024 "speed_factor": thrust grows by this times the speed-PID output
    moos: Optional["MOOSApps"] = None  # what the MOOS apps add (step_moos models only)

    def __post_init__(self) -> None:
        t, s = np.asarray(self.map_thrust, float), np.asarray(self.map_speed, float)
        if t.ndim != 1 or t.shape != s.shape or len(t) < 2:
            raise ValueError(f"USVParams: map_thrust and map_speed must be two equal-length lists of >= 2 "
                             f"breakpoints, got {len(t)} and {len(s)}")
        if (np.diff(t) <= 0).any() or (np.diff(s) < 0).any() or t[-1] < 0:
            raise ValueError("USVParams: the thrust map needs map_thrust strictly increasing up to a thrust "
                             f">= 0 and map_speed not decreasing, got {tuple(t)} -> {tuple(s)}")

    def thrust_to_speed(self, thrust: np.ndarray) -> np.ndarray:
        return np.interp(thrust, self.map_thrust, self.map_speed)

    def speed_to_thrust(self, speed: np.ndarray) -> np.ndarray:
        """Smallest non-negative thrust that holds ``speed`` (used when a reset gives a speed): on a
        plateau of the map its first thrust, above one the segment that leaves it (speeds outside the
        map are clipped to it)."""
        keep = np.asarray(self.map_thrust) >= 0
        t, s = np.asarray(self.map_thrust)[keep], np.asarray(self.map_speed)[keep]
        v = np.clip(speed, s[0], s[-1])
        i = np.minimum(np.searchsorted(s, v, side="left"), len(s) - 1)   # first breakpoint >= v
        j = np.maximum(i - 1, 0)
        rise = s[i] - s[j]
        frac = (v - s[j]) / np.where(rise > 0, rise, 1.0)
        return np.where(s[i] == v, t[i], t[j] + frac * (t[i] - t[j]))


def params_2024(max_speed: float = 1.5) -> USVParams:
    """The 2024-IRL in-env model (ctf.md §2.1)."""
    return USVParams(
        map_thrust=(-100.0, 0.0, 20.0, 40.0, 60.0, 80.0, 100.0),
        map_speed=(-2.0, 0.0, 1.0, 2.0, 3.0, 5.0, 5.0),
        max_thrust=70.0, max_rudder=100.0, turn_loss=0.85, turn_rate=70.0,
        max_acc=1.0, max_dec=1.0, max_speed=max_speed,
        speed_pid=PIDGains(kp=1.0), heading_pid=PIDGains(kp=0.35, kd=0.07, integral_limit=0.07),
        thrust_gain=20.0,
    )


@dataclass(frozen=True)
class MOOSApps:
    """What the MOOS-IvP apps do around the thrust map and PID gains.

    Both apps tick once per motion update: AppTick 10 at the engine's tau of 0.1 s (the reference
    runs' setting); the render-mode stepping of 1/30 s makes them tick at 30 Hz.

    ``turn_full_speed``: uSimMarineV22's turn-speed map, the turn rate grows linearly from 0 at rest to
    ``turn_rate`` at this speed (0 = no map: full rate at any speed). ``deriv_samples``: the yaw loop's
    derivative is the mean of its last N difference quotients. ``nav_every``: NAV_* are posted after
    every N-th simulator update and the PID reads the latest posted, NAV_SPEED snapped to
    ``nav_speed_step``. ``yaw_needs_thrust``: pMarinePIDV22 runs the yaw loop only while thrust > 0
    (the deprecated pMarinePID runs it always). ``stop_cuts_thrust``: the deprecated pMarinePID sets
    thrust (and so rudder) to 0 while the desired speed is 0, instead of letting the speed loop wind down.
    """

    turn_full_speed: float = 5.0
    deriv_samples: int = 9
    nav_every: int = 2
    nav_speed_step: float = 0.01
    yaw_needs_thrust: bool = True
    stop_cuts_thrust: bool = False


def _heron_constants(max_speed: float) -> dict:
    """The Heron's thrust map, limits and gains, shared by every Heron model (ctf.md §2.2)."""
    return dict(map_thrust=(0.0, 40.0, 100.0), map_speed=(0.0, 1.0, 2.0),
                max_thrust=100.0, max_rudder=100.0, turn_loss=0.85, turn_rate=60.0,
                max_acc=0.0, max_dec=0.5, max_speed=max_speed)


def params_heron(max_speed: float = 2.0) -> USVParams:
    """uSimMarineV22 + pMarinePIDV22 with the Heron settings (profile ``heron``), yaw Ki 0."""
    return USVParams(**_heron_constants(max_speed), speed_pid=PIDGains(kp=1.0, integral_limit=0.07),
                     heading_pid=PIDGains(kp=0.9, kd=0.6, integral_limit=0.3), moos=MOOSApps())


def params_heron_legacy(max_speed: float = 2.0) -> USVParams:
    """The deprecated uSimMarine + pMarinePID with the Heron settings (profile ``heron-legacy``)."""
    return USVParams(**_heron_constants(max_speed), speed_pid=PIDGains(kp=1.0, integral_limit=0.07),
                     heading_pid=PIDGains(kp=0.9, kd=0.6, integral_limit=0.3),
                     moos=MOOSApps(turn_full_speed=0.0, yaw_needs_thrust=False, stop_cuts_thrust=True))


def params_heron_pyquaticus(max_speed: float = 2.0) -> USVParams:
    """pyquaticus 2025's Heron model (ctf.md §2.2): slow spin-up, 0.5 m/s² braking, no acceleration limit."""
    return USVParams(
        **_heron_constants(max_speed),
        speed_pid=PIDGains(kp=1.0, integral_limit=0.07, zero_first_derivative=True),
        heading_pid=PIDGains(kp=0.9, kd=0.6, integral_limit=0.3, zero_first_derivative=True),
    )


_PARAMS = {"heron": params_heron, "heron-legacy": params_heron_legacy,
           "heron-pyquaticus": params_heron_pyquaticus}


def params_for(cfg: CTFConfig) -> USVParams:
    """The vehicle model of the configuration's profile."""
    return _PARAMS.get(cfg.profile, params_2024)(cfg.max_speed)


class PIDMemory:
    """Previous error, integral and "called before" flag of one PID loop for every agent."""

    def __init__(self, gains: PIDGains, shape: Tuple[int, ...]) -> None:
        self.gains = gains
        self.prev_error = np.zeros(shape)
        self.integral = np.zeros(shape)
        self.primed = np.zeros(shape, dtype=bool)

    def output(self, error: np.ndarray, dt: float) -> np.ndarray:
        """PID output; every agent's memory advances (a bounced boat's too, as in the original)."""
        g = self.gains
        out = g.kp * error
        if g.kd:
            deriv = (error - self.prev_error) / dt
            if g.zero_first_derivative:
                deriv *= self.primed
            out += g.kd * deriv
        integral = self.integral
        if g.ki:
            integral = np.clip(integral + g.ki * error * dt, -g.integral_limit, g.integral_limit)
            out += integral
        self.prev_error[...] = error
        self.integral[...] = integral
        self.primed[...] = True
        return out


class MarinePIDMemory:
    """pMarinePIDV22's yaw loop (MOOS ScalarPID) for every agent.

    Unlike `PIDMemory` the loop runs only where asked (pMarinePIDV22 skips it while thrust is 0), the
    time step is the time since the agent's loop last ran, and the derivative is the mean of the last
    ``samples`` difference quotients (kept in a ring buffer with their running sum; the first run has
    none: D = 0). That mean is what keeps the rudder saturated for seconds after a heading step.
    """

    def __init__(self, gains: PIDGains, samples: int, shape: Tuple[int, ...]) -> None:
        self.gains = gains
        self.prev_error = np.zeros(shape)
        self.integral = np.zeros(shape)
        self.since = np.zeros(shape)                  # s since the loop last ran
        self.history = np.zeros(shape + (samples,))   # difference quotients, a ring buffer per agent
        self.total = np.zeros(shape)                  # their sum
        self.count = np.zeros(shape, dtype=np.int64)  # runs so far (the history holds min(count-1, N))

    def arrays(self) -> List[np.ndarray]:
        return [self.prev_error, self.integral, self.since, self.history, self.total, self.count]

    def clear(self, sel: np.ndarray) -> None:
        """Forget the selected agents' past (a fresh controller)."""
        for a in self.arrays():
            a[sel] = 0

    def output(self, error: np.ndarray, dt: float, run: np.ndarray, limit: float) -> np.ndarray:
        """Loop output where ``run`` (0 elsewhere), clamped to ±limit; memories advance where it runs.

        Cost is one gather and one scatter of the running agents' samples, whatever ``samples`` is.
        """
        g = self.gains
        self.since += dt
        every = bool(run.all())
        push = run & (self.count > 0)   # the first run has no quotient (and an empty, all-zero history)
        n = self.history.shape[-1]
        if push.any():
            flat = np.arange(push.size) if push.all() else np.flatnonzero(push)
            quotient = ((error - self.prev_error) / self.since).ravel()[flat]
            rows = self.history.reshape(-1, n)
            slot = (self.count.ravel()[flat] - 1) % n      # ring buffer: overwrite the oldest sample
            self.total.ravel()[flat] += quotient - rows[flat, slot]
            rows[flat, slot] = quotient
        deriv = self.total / np.clip(self.count, 1, n)
        out = g.kp * error + g.kd * deriv
        if g.ki:  # the first run has no time step yet, so adds nothing
            step = np.where(self.count > 0, self.since, 0.0)
            integral = np.clip(self.integral + g.ki * error * step, -g.integral_limit, g.integral_limit)
            np.copyto(self.integral, integral, where=run)
            out += self.integral
        np.clip(out, -limit, limit, out=out)
        if every:
            self.prev_error[...] = error
            self.since[...] = 0.0
            self.count += 1
        else:
            out[~run] = 0.0
            np.copyto(self.prev_error, error, where=run)
            self.since[run] = 0.0
            self.count += run
        return out


class DynamicsMemory:
    """Controller state kept between motion updates: thrust and the two PID loops (per agent).

    For the MOOS models (``params.moos``) also what the PID last read: ``nav_heading`` (compass deg)
    and ``nav_speed`` (snapped), and ``updates``, the motion updates made so far (NAV_* posting phase).
    """

    def __init__(self, params: USVParams, shape: Tuple[int, ...]) -> None:
        self.thrust = np.zeros(shape)
        self.speed_pid = PIDMemory(params.speed_pid, shape)
        self.moos = params.moos
        if self.moos is None:
            self.heading_pid = PIDMemory(params.heading_pid, shape)
        else:
            self.heading_pid = MarinePIDMemory(params.heading_pid, self.moos.deriv_samples, shape)
            self.nav_heading = np.zeros(shape)
            self.nav_speed = np.zeros(shape)
            self.updates = np.zeros(shape, dtype=np.int64)

    def arrays(self) -> List[np.ndarray]:
        """Every memory array (for snapshots of selected games)."""
        speed = [self.speed_pid.prev_error, self.speed_pid.integral, self.speed_pid.primed]
        if self.moos is not None:
            return [self.thrust, *speed, *self.heading_pid.arrays(), self.nav_heading, self.nav_speed,
                    self.updates]
        heading = [self.heading_pid.prev_error, self.heading_pid.integral, self.heading_pid.primed]
        return [self.thrust, *speed, *heading]

    def restart(self, sel: np.ndarray, params: USVParams, heading: np.ndarray, speed: np.ndarray) -> None:
        """Selected agents start again at (heading, speed) with the thrust that holds that speed.

        The pyquaticus-style models keep their PID memories across a restart, as the original does;
        the MOOS models start with fresh controllers that have just read the new pose, as the apps
        would after a restart of the vehicle.
        """
        self.thrust[sel] = params.speed_to_thrust(speed)
        if self.moos is not None:
            self.heading_pid.clear(sel)
            self.nav_heading[sel] = heading
            self.nav_speed[sel] = _snap(speed, self.moos.nav_speed_step)
            self.updates[sel] = 0


def turn_loss(params: USVParams, rudder: np.ndarray) -> np.ndarray:
    """Speed lost to the rudder, (|δ|/100)·turn_loss, in the original's order of operations.

    The order matters: at full rudder |δ|·(0.85/100) is 0.8500000000000001, one ulp above 0.85,
    which pushes a speed change of exactly 0.1 m/s per 0.1 s over the 2024 accel-clamp threshold
    (a bounced boat restarting at full rudder then backs off twice as far and can bounce again).
    """
    return np.abs(rudder) / 100.0 * params.turn_loss


def _turn(params: USVParams, rudder: np.ndarray, thrust: np.ndarray, dt: float) -> np.ndarray:
    # Δψ = δ·(turn_rate/100)·dt·(1 + (|T|−50)/50), sign flipped for reverse thrust
    #    = δ·(turn_rate/100)·dt·T/50
    return rudder * thrust * (params.turn_rate / 100.0 * dt / 50.0)


def _turn_2024(params: USVParams, rudder: np.ndarray, thrust: np.ndarray, dt: float) -> np.ndarray:
    """Δψ = δ·(turn_rate/100)·dt·(1 + (|T|−50)/50), sign flipped for reverse thrust, evaluated in
    the original's order: the heading sits on accel-clamp ties, so its last bits matter."""
    turn = rudder * (params.turn_rate / 100.0) * dt * (1.0 + (np.abs(thrust) - 50.0) / 50.0)
    return np.where(thrust < 0, -turn, turn)


def step_2024(params: USVParams, mem: DynamicsMemory, speed: np.ndarray, desired_speed: np.ndarray,
              heading_error: np.ndarray, dt: float, fixed: bool = False,
              speed_error: Optional[np.ndarray] = None) -> Tuple[np.ndarray, np.ndarray]:
    """One 2024 motion update (ctf.md §2.1 steps 1-5): returns (new speed, heading change in deg).

    The new speed is returned *unclipped* because the original integrates position with it (it can
    exceed max speed or go negative after the accel-clamp quirk); the caller stores clip(s, 0, max).
    With ``fixed`` it is never negative, so position and stored speed agree.
    The controllers run for every agent before the out-of-bounds check (§2.1 steps 1-6); a bounce
    then zeroes the thrust of the agents it stops. ``speed_error`` overrides desired − speed (the
    engine passes the original's float32 difference where the original computes one).
    """
    error = desired_speed - speed if speed_error is None else speed_error
    u_speed = mem.speed_pid.output(error, dt)
    rudder = np.clip(mem.heading_pid.output(heading_error, dt), -params.max_rudder, params.max_rudder)
    thrust = np.clip(mem.thrust + params.thrust_gain * u_speed, -params.max_thrust, params.max_thrust)
    mem.thrust[...] = thrust
    raw = params.thrust_to_speed(thrust)
    loss = turn_loss(params, rudder)
    if fixed:  # and never below 0: the position moves with the speed that is stored
        new = np.minimum(raw * (1.0 - loss), params.max_speed)
        new = np.maximum(np.clip(new, speed - params.max_dec * dt, speed + params.max_acc * dt), 0.0)
    else:
        new = np.minimum(raw - loss, params.max_speed)  # [BUG] kept: loss subtracted, not multiplied
        # [BUG] kept: the limit is applied to the new speed, not relative to the previous one
        new = np.where((new - speed) / dt > params.max_acc, new + params.max_acc * dt,
                       np.where((speed - new) / dt > params.max_dec, new - params.max_dec * dt, new))
    turn = _turn_2024(params, rudder, thrust, dt)
    turn[(new + speed) / 2.0 < 0.5] = 0.0  # cannot turn when the mean speed is below 0.5 m/s
    return new, turn


def _mapped_speed(params: USVParams, thrust: np.ndarray, rudder: np.ndarray, speed: np.ndarray,
                  dt: float) -> np.ndarray:
    """Thrust-map speed times (1 − turn loss), accel/decel limited relative to ``speed``, in [0, max]."""
    new = params.thrust_to_speed(thrust) * (1.0 - turn_loss(params, rudder))
    if params.max_acc > 0:
        np.minimum(new, speed + params.max_acc * dt, out=new)
    if params.max_dec > 0:
        np.maximum(new, speed - params.max_dec * dt, out=new)
    return np.clip(new, 0.0, params.max_speed, out=new)


def step_pyquaticus(params: USVParams, mem: DynamicsMemory, speed: np.ndarray, desired_speed: np.ndarray,
                    heading_error: np.ndarray, dt: float) -> Tuple[np.ndarray, np.ndarray]:
    """One pyquaticus 2025 Heron update (ctf.md §2.2): (new speed in [0, max], heading change in deg)."""
    thrust = mem.thrust + mem.speed_pid.output(desired_speed - speed, dt)
    thrust[thrust < 0.01] = 0.0
    np.minimum(thrust, params.max_thrust, out=thrust)
    rudder = np.clip(mem.heading_pid.output(heading_error, dt), -params.max_rudder, params.max_rudder)
    rudder[thrust <= 0.0] = 0.0
    mem.thrust[...] = thrust
    new = _mapped_speed(params, thrust, rudder, speed, dt)
    turn = _turn(params, rudder, thrust, dt)
    turn[new == 0.0] = 0.0
    return new, turn


def _snap(value: np.ndarray, step: float) -> np.ndarray:
    """``value`` rounded to the nearest multiple of ``step`` (MOOS snapToStep; step 0 = unchanged)."""
    return np.floor(np.asarray(value) / step + 0.5) * step if step > 0 else np.asarray(value, dtype=float)


def step_moos(params: USVParams, mem: DynamicsMemory, speed: np.ndarray, desired_speed: np.ndarray,
              heading_error: np.ndarray, dt: float, heading: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """One update of the MOOS apps (PID tick, then simulator tick): (new speed, heading change in deg).

    ``heading`` is the true heading (compass deg) the ``heading_error`` is relative to, so the desired
    heading is heading + error; the PID steers toward it from the NAV_HEADING it last read, and adds
    the speed loop's output on (desired − NAV_SPEED) to the thrust. The new speed is the mapped one (after turn loss and
    braking); the caller moves by the mean of old and new and keeps that mean, as uSimMarineV22 does.
    """
    apps = params.moos
    posted = (mem.updates == 0) | ((mem.updates - 1) % apps.nav_every == 0)  # the last update posted NAV_*
    if posted.any():
        np.copyto(mem.nav_heading, heading, where=posted)
        np.copyto(mem.nav_speed, _snap(speed, apps.nav_speed_step), where=posted)
    mem.updates += 1
    desired_heading = heading + heading_error
    # pMarinePID: the speed loop adds to the thrust, then the yaw loop steers toward the desired heading
    thrust = mem.thrust + mem.speed_pid.output(desired_speed - mem.nav_speed, dt)
    thrust[thrust < 0.01] = 0.0
    np.minimum(thrust, params.max_thrust, out=thrust)
    if apps.stop_cuts_thrust:  # the cut thrust is also what the loop reads back next time
        thrust[np.abs(desired_speed) <= 0.001] = 0.0
    mem.thrust[...] = thrust
    # wrap180's [−180, 180): an error of exactly 180° turns left, as MOOS's (−180, 180] of current − desired
    error = wrap180(desired_heading - mem.nav_heading)
    run = thrust > 0.0 if apps.yaw_needs_thrust else np.ones(np.shape(thrust), dtype=bool)
    rudder = mem.heading_pid.output(error, dt, run, params.max_rudder)
    rudder[thrust <= 0.0] = 0.0
    # uSimMarineV22: speed from the thrust map with turn loss and braking, then the turn
    new = _mapped_speed(params, thrust, rudder, speed, dt)
    rate = params.turn_rate
    if apps.turn_full_speed > 0:
        rate = rate * np.minimum(new / apps.turn_full_speed, 1.0)
    turn = rudder * thrust * (rate / 100.0 * dt / 50.0)
    turn[new == 0.0] = 0.0
    return new, turn



class HeronVehicles:
    """Simulated Herons driven as a MOOS helm drives them (uSimMarineV22 + pMarinePIDV22, or the
    deprecated pair): DESIRED_SPEED (m/s) and DESIRED_HEADING (compass deg) in, NAV_* out.

    For a simulated MOOS vehicle app: call `advance` once per AppTick with the MOOS time since the
    last call (0.1 s at AppTick 10); `nav()` gives what uSimMarineV22 posts and `nav_posted` whether
    it posts after this update (every second one). It runs the same `step_moos` as the engine's
    ``heron`` profile, so the app and the simulated games agree. Frame: x east, y north (m).
    """

    def __init__(self, n: int = 1, x: float = 0.0, y: float = 0.0, heading: float = 0.0,
                 speed: float = 0.0, profile: str = "heron", max_speed: float = 2.0) -> None:
        if profile not in ("heron", "heron-legacy"):
            raise ValueError(f"HeronVehicles: profile {profile!r} is not a MOOS Heron profile "
                             "('heron' or 'heron-legacy')")
        if not max_speed > 0:
            raise ValueError(f"HeronVehicles: max_speed must be > 0 m/s, got {max_speed!r}")
        self.params = _PARAMS[profile](float(max_speed))
        self.x, self.y = np.full(n, float(x)), np.full(n, float(y))
        self.heading = np.full(n, float(heading)) % 360.0
        self.speed = np.full(n, float(speed))
        if (self.speed < 0).any() or (self.speed > self.params.max_speed).any():
            raise ValueError(f"HeronVehicles: speed must be in [0, {self.params.max_speed:g}] m/s")
        self.mem = DynamicsMemory(self.params, (n,))
        self.mem.restart(np.arange(n), self.params, self.heading, self.speed)

    @property
    def nav_posted(self) -> bool:
        """Whether uSimMarineV22 posts NAV_* after the update just made (the first, then every second)."""
        return bool((self.mem.updates[0] - 1) % self.params.moos.nav_every == 0)

    @property
    def thrust(self) -> np.ndarray:
        """(n,) DESIRED_THRUST the PID sent in the last update (percent)."""
        return self.mem.thrust

    def advance(self, desired_speed: np.ndarray, desired_heading: np.ndarray, dt: float = 0.1) -> None:
        """One PID + simulator update of every vehicle by ``dt`` seconds (scalars broadcast)."""
        if not dt > 0:
            raise ValueError(f"HeronVehicles.advance: dt must be > 0 s, got {dt!r}")
        shape = self.heading.shape
        want_speed = np.clip(np.broadcast_to(np.asarray(desired_speed, dtype=float), shape), 0.0,
                             self.params.max_speed)
        error = wrap180(np.broadcast_to(np.asarray(desired_heading, dtype=float), shape) - self.heading)
        new, turn = step_moos(self.params, self.mem, self.speed, want_speed, error, dt, self.heading)
        mean = np.radians(self.heading + 0.5 * turn)
        travel = dt * 0.5 * (new + self.speed)
        self.x += travel * np.sin(mean)
        self.y += travel * np.cos(mean)
        self.heading = (self.heading + turn) % 360.0
        self.speed = 0.5 * (new + self.speed)

    def nav(self) -> dict:
        """NAV_X, NAV_Y, NAV_HEADING ([0, 360)) and NAV_SPEED (snapped to 0.01 m/s) as (n,) arrays."""
        return {"NAV_X": self.x.copy(), "NAV_Y": self.y.copy(), "NAV_HEADING": self.heading.copy(),
                "NAV_SPEED": _snap(self.speed, self.params.moos.nav_speed_step)}
