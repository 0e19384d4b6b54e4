"""Pictures of a field game: tracks (paper Figs. 2 and 5), events timeline, reward curve (Fig. 4),
commanded vs achieved speed. Each function returns a matplotlib Figure (Agg; no display needed)."""
from typing import Dict, Optional

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from .events import KINDS  # noqa: E402
from .game import RebuiltGame  # noqa: E402
from .scores import Scores  # noqa: E402

TEAM_COLOURS = {"blue": "tab:blue", "red": "tab:red"}
_ROLE_SHADES = ("-", "--", ":", "-.")
_KIND_MARKERS = {"grab": ("^", "tab:green"), "denied_grab": ("v", "tab:olive"), "tag": ("X", "black"),
                 "boundary_tag": ("P", "tab:orange"), "untag": ("o", "tab:gray"), "capture": ("*", "gold"),
                 "flag_reset": ("|", "tab:purple"), "intervention": ("s", "tab:brown")}


def _field_outline(ax, game: RebuiltGame, transform=None) -> None:  # noqa: ANN001
    """Zones and flags (optionally through ``transform(x, y) -> (u, v)``)."""
    tf = transform or (lambda x, y: (np.asarray(x), np.asarray(y)))
    geo = game.geometry
    for team, zone in geo.zones().items():
        pts = np.array(list(zone) + [zone[0]], dtype=float)
        u, v = tf(pts[:, 0], pts[:, 1])
        ax.fill(u, v, color=TEAM_COLOURS[team], alpha=0.07)
        ax.plot(u, v, color=TEAM_COLOURS[team], lw=0.8, alpha=0.6)
    for team, (x, y) in geo.flags().items():
        u, v = tf(np.array([x]), np.array([y]))
        ax.plot(u, v, marker="p", ms=12, color=TEAM_COLOURS[team], mec="black", ls="none")


def tracks(game: RebuiltGame, grid: pd.DataFrame, latlon: bool = False, mark_every: float = 60.0) -> Figure:
    """Every role's track on the field; dots with the time (s) every ``mark_every``; grey where tagged,
    thick where carrying a flag. ``latlon`` draws on lat/lon axes (needs the mission's origin)."""
    if latlon and game.geometry.origin is None:
        raise ValueError("no LatOrigin/LongOrigin in the mission copies: no lat/lon picture")

    def tf(x, y):  # noqa: ANN001, ANN202
        if latlon:
            lat, lon = game.geometry.to_latlon(x, y)
            return lon, lat
        return np.asarray(x), np.asarray(y)

    fig, ax = plt.subplots(figsize=(10, 5.6))
    _field_outline(ax, game, tf)
    teams_seen: Dict[str, int] = {}
    for role, frame in grid.groupby("role", sort=True):
        team = role.split("_")[0]
        k = teams_seen[team] = teams_seen.get(team, -1) + 1
        colour = TEAM_COLOURS.get(team, "black")
        u, v = tf(frame["x"].to_numpy(float), frame["y"].to_numpy(float))
        tagged = frame["tagged"].to_numpy(bool)
        carrying = frame["has_flag"].to_numpy(bool)
        ax.plot(np.where(tagged, np.nan, u), np.where(tagged, np.nan, v), _ROLE_SHADES[k % 4], color=colour, lw=1.0,
                label=f"{role} ({game.roles.get(role) or '?'})")
        ax.plot(np.where(tagged, u, np.nan), np.where(tagged, v, np.nan), "-", color="0.6", lw=1.0)
        ax.plot(np.where(carrying, u, np.nan), np.where(carrying, v, np.nan), "-", color=colour, lw=3.0, alpha=0.6)
        times = frame["time"].to_numpy(float)
        marks = np.searchsorted(times, np.arange(times[0], times[-1] + 1e-9, mark_every)) if len(times) else []
        for i in marks:
            if i < len(times) and np.isfinite(u[i]):
                ax.plot(u[i], v[i], "o", color=colour, ms=3)
                ax.annotate(f"{times[i]:.0f}", (u[i], v[i]), fontsize=6, color=colour, xytext=(2, 2),
                            textcoords="offset points")
    ax.plot([], [], "-", color="0.6", label="tagged")
    ax.plot([], [], "-", color="0.3", lw=3, alpha=0.6, label="carrying a flag")
    if latlon:
        ax.set_xlabel("longitude (deg)")
        ax.set_ylabel("latitude (deg)")
        ax.set_aspect(1.0 / np.cos(np.radians(game.geometry.origin[0])))  # type: ignore[index]
        ax.ticklabel_format(useOffset=False, style="plain")
        ax.tick_params(labelsize=7)
    else:
        ax.set_xlabel("x (m, MOOS local)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal")
    ax.set_title(f"tracks, game {game.game.mission_hash} (time marks: s since the shoreside LOGSTART)", fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    return fig


def timeline(game: RebuiltGame) -> Figure:
    """Events over time, one row per role (captures and flag resets of 'all' on their own row)."""
    roles = list(game.roles)
    fig, ax = plt.subplots(figsize=(10, 1.2 + 0.45 * (len(roles) + 1)))
    rows = {r: i for i, r in enumerate(roles)}
    for kind in KINDS:
        marker, colour = _KIND_MARKERS[kind]
        evs = [e for e in game.events if e.kind == kind]
        if evs:
            ax.scatter([e.time for e in evs], [rows.get(e.role, len(roles)) for e in evs], marker=marker, c=colour,
                       s=60 if kind == "capture" else 30, label=f"{kind} ({len(evs)})", zorder=3)
    for r, i in rows.items():
        on = game.tagged.changes.get(r, [])
        for (t_on, v_on), nxt in zip(on, on[1:] + [(game.end, False)]):
            if v_on:
                ax.plot([t_on, nxt[0]], [i, i], color="0.75", lw=6, solid_capstyle="butt", zorder=1)
    ax.set_yticks(range(len(roles) + 1))
    ax.set_yticklabels(roles + ["(other)"], fontsize=8)
    ax.set_xlabel("time (s since the shoreside LOGSTART); grey bars: tagged")
    ax.set_xlim(game.start - 5, game.end + 5)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.35 if len(roles) < 5 else -0.2))
    ax.set_title("events", fontsize=9)
    fig.tight_layout()
    return fig


def reward_curve(game: RebuiltGame, scores: Scores) -> Figure:
    """Each team's learned reward over time, with a vertical line at every capture (paper Fig. 4)."""
    fig, ax = plt.subplots(figsize=(10, 3.6))
    for team in ("blue", "red"):
        ax.plot(scores.time, scores.team_reward(team), color=TEAM_COLOURS[team], lw=1.0, label=f"{team} team reward")
    for e in game.events:
        if e.kind == "capture":
            ax.axvline(e.time, color=TEAM_COLOURS.get(e.team, "black"), ls="--", lw=1.0)
    ax.plot([], [], "k--", lw=1.0, label="capture")
    ax.set_xlabel("time (s since the shoreside LOGSTART)")
    ax.set_ylabel("reward (mean over the team)")
    ax.set_title(f"learned reward (runtime file sha256 {scores.sha256[:12]}...)", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def speeds(grid: pd.DataFrame) -> Optional[Figure]:
    """Commanded (RLA_SPEED), helm (DESIRED_SPEED) and achieved (NAV_SPEED) speed per role."""
    roles = sorted(grid["role"].unique())
    if not roles:
        return None
    fig, axes = plt.subplots(len(roles), 1, figsize=(10, 1.3 * len(roles) + 0.6), sharex=True, squeeze=False)
    for ax, role in zip(axes[:, 0], roles):
        frame = grid[grid["role"] == role]
        for column, style in (("rla_speed", "tab:green"), ("desired_speed", "tab:orange"), ("nav_speed", "black")):
            if frame[column].notna().any():
                ax.plot(frame["time"], frame[column], color=style, lw=0.7, label=column)
        ax.set_ylabel(role, fontsize=7)
        ax.tick_params(labelsize=7)
    axes[0, 0].legend(fontsize=7, ncol=3, loc="upper right")
    axes[-1, 0].set_xlabel("time (s); speeds in m/s")
    fig.tight_layout()
    return fig
