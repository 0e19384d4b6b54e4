"""Vehicle dynamics: desired speed and heading error -> new speed and heading, for arrays of agents.

Both models are simplified uSimMarine + pMarinePID chains (ctf.md §2). ``step_2024`` is the SPLASH-era
model with its two trajectory-changing quirks kept on purpose (subtractive turn loss, accel clamp
applied to the new speed instead of the old one); ``fixed=True`` turns them off. ``step_heron`` is the
MOOS-faithful Heron model used for sim-to-real checks. Controller memories (thrust, PID previous
errors) live in a `DynamicsMemory` of arrays so one call advances every agent of every game. The
heading comes back as a change (a few degrees, unwrapped) so the caller can average old and new
heading without trigonometry.
"""
from dataclasses import dataclass
from typing import List, Optional, Tuple

import numpy as np

from splash.ctf.config import CTFConfig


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

    def thrust_to_speed(self, thrust: np.ndarray) -> np.ndarray:
        return np.interp(thrust, self.map_thrust, self.map_speed)

    def speed_to_thrust(self, speed: np.ndarray) -> np.ndarray:
        """Smallest non-negative thrust that holds ``speed`` (used when a reset gives a speed)."""
        t, s = np.asarray(self.map_thrust), np.asarray(self.map_speed)
        keep = (t >= 0) & np.concatenate([[True], np.diff(s) > 0])  # strictly increasing part
        return np.interp(speed, s[keep], t[keep])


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


def params_heron(max_speed: float = 2.0) -> USVParams:
    """The 2025 Heron model (ctf.md §2.2): slow spin-up, 0.5 m/s² braking, no acceleration limit."""
    return USVParams(
        map_thrust=(0.0, 40.0, 100.0), map_speed=(0.0, 1.0, 2.0),
        max_thrust=100.0, max_rudder=100.0, turn_loss=0.85, turn_rate=60.0,
        max_acc=0.0, max_dec=0.5, max_speed=max_speed,
        speed_pid=PIDGains(kp=1.0, integral_limit=0.07, zero_first_derivative=True),
        heading_pid=PIDGains(kp=0.9, kd=0.6, integral_limit=0.3, zero_first_derivative=True),
    )


def params_for(cfg: CTFConfig) -> USVParams:
    """The vehicle model of the configuration's profile."""
    if cfg.profile == "heron":
        return params_heron(cfg.max_speed)
    return params_2024(cfg.max_speed)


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


class DynamicsMemory:
    """Controller state kept between motion updates: thrust and the two PID loops (per agent)."""

    def __init__(self, params: USVParams, shape: Tuple[int, ...]) -> None:
        self.thrust = np.zeros(shape)
        self.speed_pid = PIDMemory(params.speed_pid, shape)
        self.heading_pid = PIDMemory(params.heading_pid, shape)

    def arrays(self) -> List[np.ndarray]:
        """Every memory array (for snapshots of selected games)."""
        loops = (self.speed_pid, self.heading_pid)
        return [self.thrust] + [a for p in loops for a in (p.prev_error, p.integral, p.primed)]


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
    if fixed:
        new = np.minimum(raw * (1.0 - loss), params.max_speed)
        new = np.clip(new, speed - params.max_dec * dt, speed + params.max_acc * dt)
    else:
        new = np.minimum(raw - loss, params.max_speed)  # [BUG] kept: loss subtracted, not multiplied
        # [BUG] kept: the limit is applied to the new speed, not relative to the previous one
        new = np.where((new - speed) / dt > params.max_acc, new + params.max_acc * dt,
                       np.where((speed - new) / dt > params.max_dec, new - params.max_dec * dt, new))
    turn = _turn_2024(params, rudder, thrust, dt)
    turn[(new + speed) / 2.0 < 0.5] = 0.0  # cannot turn when the mean speed is below 0.5 m/s
    return new, turn


def step_heron(params: USVParams, mem: DynamicsMemory, speed: np.ndarray, desired_speed: np.ndarray,
               heading_error: np.ndarray, dt: float) -> Tuple[np.ndarray, np.ndarray]:
    """One Heron motion update (ctf.md §2.2): returns (new speed in [0, max], heading change in deg)."""
    thrust = mem.thrust + mem.speed_pid.output(desired_speed - speed, dt)
    thrust[thrust < 0.01] = 0.0
    np.minimum(thrust, params.max_thrust, out=thrust)
    rudder = np.clip(mem.heading_pid.output(heading_error, dt), -params.max_rudder, params.max_rudder)
    rudder[thrust <= 0.0] = 0.0
    mem.thrust[...] = thrust
    new = params.thrust_to_speed(thrust) * (1.0 - turn_loss(params, rudder))
    if params.max_acc > 0:
        np.minimum(new, speed + params.max_acc * dt, out=new)
    if params.max_dec > 0:
        np.maximum(new, speed - params.max_dec * dt, out=new)
    np.clip(new, 0.0, params.max_speed, out=new)
    turn = _turn(params, rudder, thrust, dt)
    turn[new == 0.0] = 0.0
    return new, turn

