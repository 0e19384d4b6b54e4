"""Pictures of recorded games: a Fig. 2-style plot of one game and an optional animation file.

Everything here reads a `Trace` and nothing else, so drawing can never change the physics (the
pygame renderer of the original sub-steps the dynamics when it draws; ctf.md §7, §13.2). Figures are
built on `matplotlib.figure.Figure` directly, with no pyplot state and no GUI backend.
"""
import os
from typing import List, Optional, Tuple

import numpy as np
from matplotlib import animation, colormaps
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Rectangle

from tqdm import tqdm

from splash.ctf.trace import Trace, trace_events

TEAM_NAMES = ("blue", "red")
TEAM_COLOURS = ("#1f4fd6", "#c81e1e")
_TEAM_MAPS = ("Blues", "Reds")
_SIDE_TINT = ("#e8f0ff", "#ffecec")
TAGGED_COLOUR = "#22aa22"          # the paper's green halo around tagged agents
_EVENT_STYLE = {
    "grab": dict(marker="*", s=220, c="gold", edgecolors="k", linewidths=0.8, zorder=6),
    "capture": dict(marker="D", s=120, c="gold", edgecolors="k", linewidths=1.2, zorder=6),
    "tag": dict(marker="X", s=120, c="k", edgecolors="w", linewidths=0.8, zorder=6),
}


def agent_colours(team_size: int) -> List[Tuple[float, float, float, float]]:
    """One shade per agent (blue agents then red), darker for lower ids, within each team's hue."""
    shades = np.linspace(0.9, 0.55, team_size) if team_size > 1 else np.array([0.8])
    return [colormaps[name](s) for name in _TEAM_MAPS for s in shades]


def draw_field(ax: Axes, trace: Trace) -> None:
    """Field rectangle with team halves, scrimmage line, flag homes, grab zones and keep-out rings."""
    cfg = trace.config
    w, h = cfg.world_size
    xs = cfg.scrimmage_x
    home = cfg.flag_home
    for team in range(2):
        x0 = xs if home[team, 0] > xs else 0.0
        ax.add_patch(Rectangle((x0, 0), w - xs if x0 else xs, h, color=_SIDE_TINT[team], zorder=0))
        ax.add_patch(Circle(home[team], cfg.catch_radius, fill=False, ec="k", lw=1.0, zorder=1))
        ax.add_patch(Circle(home[team], cfg.flag_keepout, fill=False, ec=TEAM_COLOURS[team],
                            lw=0.8, ls="--", zorder=1))
        ax.plot(*home[team], marker="^", ms=9, color=TEAM_COLOURS[team], mec="k", zorder=2)
    ax.add_patch(Rectangle((0, 0), w, h, fill=False, ec="k", lw=2.0, zorder=3))
    ax.plot([xs, xs], [0, h], color="k", lw=1.5, zorder=1)
    pad = 3.0
    ax.set_xlim(-pad, w + pad)
    ax.set_ylim(-pad, h + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, east)")
    ax.set_ylabel("y (m, north)")


def _split_by_state(xy: np.ndarray, flag: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Two copies of a track with NaN gaps: one drawn where ``flag`` is False, one where it is True."""
    off, on = xy.copy(), xy.copy()
    off[flag] = np.nan
    on[~flag] = np.nan
    return off, on


def mark_times(trace: Trace, game: int, n_marks: int) -> np.ndarray:
    """Step indices of ``n_marks`` evenly spaced time marks over the game (first and last included)."""
    n = trace.length(game)
    return np.unique(np.linspace(0, n - 1, max(n_marks, 2)).round().astype(np.int64))


def plot_game(trace: Trace, game: int = 0, n_marks: int = 6, ax: Optional[Axes] = None,
              title: Optional[str] = None) -> Figure:
    """Fig. 2-style plot of one recorded game.

    Each agent's track in its team's colour (dotted while tagged) with numbered time marks (a green
    halo when tagged at that moment), and grab, capture and tag events marked where they happened.
    """
    if ax is None:
        fig = Figure(figsize=(12, 6.6), layout="constrained")
        ax = fig.add_subplot()
    else:
        fig = ax.figure
    draw_field(ax, trace)
    cfg = trace.config
    n = trace.length(game)
    pos = trace.pos[:n, game].astype(np.float64)
    tagged = trace.tagged[:n, game]
    colours = agent_colours(cfg.team_size)
    marks = mark_times(trace, game, n_marks)
    for agent in range(cfg.n_agents):
        free, held = _split_by_state(pos[:, agent], tagged[:, agent])
        ax.plot(free[:, 0], free[:, 1], color=colours[agent], lw=1.6, zorder=4)
        ax.plot(held[:, 0], held[:, 1], color=colours[agent], lw=1.2, ls=":", zorder=4)
        for k, step in enumerate(marks):
            x, y = pos[step, agent]
            halo = TAGGED_COLOUR if tagged[step, agent] else "k"
            ax.plot(x, y, "o", ms=13, color=colours[agent], mec=halo,
                    mew=3.0 if tagged[step, agent] else 0.8, zorder=5)
            ax.text(x, y, str(k), ha="center", va="center", fontsize=7, color="w",
                    fontweight="bold", zorder=7)
    for event in trace_events(trace, game):
        ax.scatter([event["x"]], [event["y"]], **_EVENT_STYLE[str(event["kind"])])
    ax.legend(handles=_legend_handles(cfg.team_size, colours, trace.time[marks, game]),
              loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=5, fontsize=8, frameon=False)
    ax.set_title(title or _score_title(trace, game, n - 1))
    return fig


def _score_title(trace: Trace, game: int, step: int) -> str:
    caps = trace.captures[step, game]
    return (f"{trace.config.profile}  t = {trace.time[step, game]:.1f} s   "
            f"captures blue {caps[0]} : {caps[1]} red   (grabs {trace.grabs[step, game][0]} : "
            f"{trace.grabs[step, game][1]}, tags {trace.tags[step, game][0]} : {trace.tags[step, game][1]})")


def _legend_handles(team_size: int, colours: list, mark_times_s: np.ndarray) -> list:
    handles = [Line2D([], [], color=colours[a], lw=1.6,
                      label=f"{TEAM_NAMES[a // team_size]} {a}") for a in range(2 * team_size)]
    handles.append(Line2D([], [], color="grey", lw=1.2, ls=":", label="tagged (driving home)"))
    handles.append(Line2D([], [], marker="o", ls="", ms=9, color="grey", mec=TAGGED_COLOUR, mew=3,
                          label="tagged at a time mark"))
    times = ", ".join(f"{k}: {t:.0f}" for k, t in enumerate(mark_times_s))
    handles.append(Line2D([], [], marker="o", ls="", ms=9, color="grey", label=f"time marks (s) {times}"))
    for kind, style in _EVENT_STYLE.items():
        handles.append(Line2D([], [], marker=style["marker"], ls="", ms=10, color=style["c"],
                              mec="k", label=kind))
    return handles


def check_plot_path(path: str) -> str:
    """The picture format of ``path`` (e.g. "png"); ValueError when matplotlib can't write it."""
    ext = os.path.splitext(path)[1].lower().lstrip(".")
    formats = FigureCanvasAgg.get_supported_filetypes()
    if ext not in formats:
        raise ValueError(f"{path}: picture format {ext or '(none)'!r} is not one of {', '.join(sorted(formats))}")
    return ext


def save_plot(trace: Trace, path: str, game: int = 0, n_marks: int = 6, dpi: int = 120) -> None:
    """Write the `plot_game` picture of one game (format from the file name, e.g. .png, .pdf, .svg)."""
    check_plot_path(path)
    fig = plot_game(trace, game, n_marks)
    _make_parent(path)
    fig.savefig(path, dpi=dpi)


def figure_to_rgb(fig: Figure) -> np.ndarray:
    """(H, W, 3) uint8 picture of a figure, for ``render_mode="rgb_array"``."""
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def check_animation_path(path: str) -> str:
    """The animation format of ``path`` (".gif" or ".mp4"); ValueError when it can't be written here."""
    ext = os.path.splitext(path)[1].lower()
    if ext not in (".gif", ".mp4"):
        raise ValueError(f"{path}: animation must be .gif or .mp4, not {ext or 'no extension'!r}")
    if ext == ".mp4" and not animation.writers.is_available("ffmpeg"):
        raise ValueError(f"{path}: MP4 needs ffmpeg on the PATH; write a .gif instead")
    return ext


def animate_game(trace: Trace, path: str, game: int = 0, fps: int = 10,
                 seconds_per_frame: float = 2.0, trail_s: float = 30.0, dpi: int = 80,
                 progress: bool = False) -> int:
    """Write an animation of one game; returns the number of frames.

    ``.gif`` uses the pillow writer; ``.mp4`` needs ffmpeg on the PATH (a clear error otherwise).
    One frame every ``seconds_per_frame`` of game time; each agent shows the last ``trail_s`` of track.
    Drawing costs ~0.1 s a frame, hence the optional progress bar (stderr).
    """
    if check_animation_path(path) == ".gif":
        writer: animation.AbstractMovieWriter = animation.PillowWriter(fps=fps)
    else:
        writer = animation.FFMpegWriter(fps=fps)
    cfg = trace.config
    n = trace.length(game)
    dt = float(trace.time[1, game] - trace.time[0, game]) if n > 1 else cfg.step_dt
    stride = max(1, int(round(seconds_per_frame / dt)))
    frames = np.unique(np.append(np.arange(0, n, stride), n - 1))
    trail = max(1, int(round(trail_s / dt)))
    pos = trace.pos[:n, game].astype(np.float64)

    fig = Figure(figsize=(10, 5.6))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.1, top=0.93)   # fixed: no per-frame layout
    draw_field(ax, trace)
    colours = agent_colours(cfg.team_size)
    artists = _AnimationArtists(ax, cfg.n_agents, colours)
    _make_parent(path)
    with writer.saving(fig, path, dpi=dpi):
        for step in tqdm(frames, desc="animate", unit="frame", disable=not progress):
            artists.update(trace, game, int(step), pos[max(0, step - trail):step + 1])
            writer.grab_frame()
    return int(frames.size)


class _AnimationArtists:
    """The moving parts of an animation frame: trails, agents, tagged halos, flags and the title."""

    def __init__(self, ax: Axes, n_agents: int, colours: list) -> None:
        self.ax = ax
        self.trails = [ax.plot([], [], color=c, lw=1.4, zorder=4)[0] for c in colours]
        self.agents = [ax.plot([], [], "o", ms=10, color=c, mec="k", zorder=5)[0] for c in colours]
        self.flags = [ax.plot([], [], "^", ms=11, color=c, mec="k", zorder=6)[0] for c in TEAM_COLOURS]
        self.carry = [ax.plot([], [], ".", ms=6, zorder=7)[0] for _ in range(n_agents)]

    def update(self, trace: Trace, game: int, step: int, recent: np.ndarray) -> None:
        team_of = trace.config.team_of
        for a, (trail, dot, carry) in enumerate(zip(self.trails, self.agents, self.carry)):
            trail.set_data(recent[:, a, 0], recent[:, a, 1])
            x, y = recent[-1, a]
            dot.set_data([x], [y])
            is_tagged = bool(trace.tagged[step, game, a])
            dot.set_markeredgecolor(TAGGED_COLOUR if is_tagged else "k")
            dot.set_markeredgewidth(3.0 if is_tagged else 0.8)
            holding = bool(trace.has_flag[step, game, a])
            carry.set_data([x] if holding else [], [y] if holding else [])
            carry.set_color(TEAM_COLOURS[1 - team_of[a]])
        for team, flag in enumerate(self.flags):
            fx, fy = trace.flag_pos[step, game, team]
            flag.set_data([fx], [fy])
        self.ax.set_title(_score_title(trace, game, step))


def _make_parent(path: str) -> None:
    parent = os.path.dirname(os.path.abspath(path))
    os.makedirs(parent, exist_ok=True)
