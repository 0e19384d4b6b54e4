"""The analysis of one game as files: a self-contained offline HTML report (figures embedded as data
URIs, the events table, Table I, per-agent scores), the tidy export, the 10 Hz grid, the trajectories.
"""
import base64
import html
import io
import json
import os
from typing import Dict, List, Optional

import pandas as pd
from matplotlib.figure import Figure

from splash.trajectory import save_trajectories

from . import plots
from .events import summarize
from .export import tidy, write_table
from .game import RebuiltGame
from .scores import Scores
from .trajectories import trajectories

_STYLE = """body{font-family:sans-serif;margin:2em;max-width:1100px;color:#222}
table{border-collapse:collapse;margin:0.5em 0 1.5em}td,th{border:1px solid #bbb;padding:2px 8px;font-size:13px}
th{background:#eee}img{max-width:100%;border:1px solid #ddd;margin:0.5em 0}.warn{color:#a40}
h1{font-size:22px}h2{font-size:17px;margin-top:1.6em}"""


def figure_uri(fig: Figure) -> str:
    """A PNG data URI of a figure (closes it)."""
    import matplotlib.pyplot as plt
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _table(rows: List[Dict[str, object]], columns: List[str]) -> str:
    head = "".join(f"<th>{html.escape(c)}</th>" for c in columns)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(_fmt(r.get(c)))}</td>" for c in columns) + "</tr>" for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _fmt(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.3f}" if abs(value) < 1e5 else f"{value:.6g}"
    return "" if value is None else str(value)


def table_one(game: RebuiltGame) -> List[Dict[str, object]]:
    """Paper Table I: duration, captures and grabs per team."""
    s = summarize(game.events, game.roles)
    return [{"team": t, "duration (s)": round(game.duration, 1), "captures": s["captures"][t],  # type: ignore[index]
             "grabs": s["grabs"][t], "tags": s["tags"][t]} for t in ("blue", "red")]  # type: ignore[index]


def render_html(game: RebuiltGame, grid: pd.DataFrame, scores: Optional[Scores], files: Dict[str, str]) -> str:
    """The report page; every figure is embedded, so the page needs nothing but itself."""
    figures = [("Tracks on the field (MOOS local metres)", plots.tracks(game, grid))]
    if game.geometry.origin is not None:
        figures.append(("Tracks on lat/lon", plots.tracks(game, grid, latlon=True)))
    figures.append(("Events timeline", plots.timeline(game)))
    if scores is not None:
        figures.append(("Learned reward over time (captures dashed)", plots.reward_curve(game, scores)))
    speed_fig = plots.speeds(grid)
    if speed_fig is not None:
        figures.append(("Commanded and achieved speed", speed_fig))
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>Field game {html.escape(game.game.mission_hash)}"
             f"</title><style>{_STYLE}</style></head><body>",
             f"<h1>Field game {html.escape(game.game.mission_hash)}</h1>",
             f"<p>{len(game.game.logs)} logs; roles: "
             + ", ".join(f"{html.escape(r)} on {html.escape(b or '?')}" for r, b in game.roles.items())
             + f". Times are seconds since the {'shoreside' if game.shore is not None else 'earliest'} LOGSTART; "
             f"the game ran from {game.start:.1f} s to {game.end:.1f} s.</p>",
             "<h2>Table I</h2>", _table(table_one(game), ["team", "duration (s)", "captures", "grabs", "tags"])]
    if scores is not None:
        parts += ["<h2>Per-agent scores</h2>",
                  f"<p>Reward file {html.escape(scores.path)} (sha256 {scores.sha256}).</p>",
                  _table(scores.table().to_dict("records"), ["role", "team", "return", "mean_reward"])]
    for title, fig in figures:
        parts.append(f"<h2>{html.escape(title)}</h2><img alt='{html.escape(title)}' src='{figure_uri(fig)}'>")
    parts.append("<h2>Events</h2>")
    parts.append(_table([e.as_json() for e in game.events], ["time", "kind", "role", "team", "detail"]))
    if game.warnings:
        parts.append("<h2>Warnings</h2><ul>" + "".join(f"<li class='warn'>{html.escape(w)}</li>"
                                                       for w in game.warnings) + "</ul>")
    parts.append("<h2>Files</h2><ul>" + "".join(f"<li>{html.escape(k)}: {html.escape(os.path.basename(v))}</li>"
                                                for k, v in files.items()) + "</ul></body></html>")
    return "\n".join(parts)


def write_analysis(game: RebuiltGame, grid: pd.DataFrame, out: str, scores: Optional[Scores] = None) -> Dict[str, str]:
    """Everything into folder ``out``: report.html, events.json, export.{parquet,csv}, grid.{parquet,csv},
    trajectories.npz (and scores.csv with a reward). Returns name -> path."""
    os.makedirs(out, exist_ok=True)
    files: Dict[str, str] = {}
    for key, path in write_table(tidy(game), os.path.join(out, "export")).items():
        files[f"export_{key}"] = path
    for key, path in write_table(grid, os.path.join(out, "grid")).items():
        files[f"grid_{key}"] = path
    traj_path = os.path.join(out, "trajectories.npz")
    try:
        save_trajectories(traj_path, trajectories(game, grid))
        files["trajectories"] = traj_path
    except ValueError as exc:  # players the simulator cannot seat (no team in the name, uneven teams)
        game.warnings.append(f"no trajectories: {exc}")
    events_path = os.path.join(out, "events.json")
    with open(events_path, "w") as fh:
        json.dump(game.summary(), fh, indent=1)
    files["events"] = events_path
    if scores is not None:
        score_path = os.path.join(out, "scores.csv")
        frame = pd.DataFrame(scores.reward, columns=scores.names)
        frame.insert(0, "time", scores.time)
        frame.to_csv(score_path, index=False)
        files["scores"] = score_path
    report = os.path.join(out, "report.html")
    page = render_html(game, grid, scores, files)
    with open(report, "w", encoding="utf-8") as fh:
        fh.write(page)
    files["report"] = report
    return files
