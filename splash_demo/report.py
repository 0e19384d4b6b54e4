"""The pages `splash demo` writes: ``2_bc/results.md`` (the BC evaluation table) and ``report/index.html``,
one self-contained page (figures embedded as data URIs, the field report's body spliced in) that a
newcomer opens first."""
import base64
import html
import os
import re
from typing import Dict, Sequence

from .settings import RED, RL_JUDGE, STEPS, TITLES


def bc_table_markdown(rows: Sequence[dict]) -> str:
    """2_bc/results.md: one row per BC evaluation (policy, opponent, record, mean score)."""
    lines = ["| policy | opponent | games | wins | losses | draws | mean score |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['kind']} ({r['choice']}) | {r['opponent']} | {r['games']} | {r['wins']} | {r['losses']} | "
                     f"{r['draws']} | {r['mean_score']:.2f} |")
    return "\n".join(lines)


_STYLE = """body{font-family:sans-serif;margin:2em;max-width:1100px;color:#222}
table{border-collapse:collapse;margin:0.5em 0 1.5em}td,th{border:1px solid #bbb;padding:2px 8px;font-size:13px}
th{background:#eee}img{max-width:100%;border:1px solid #ddd;margin:0.5em 0}.ok{color:#070}.bad{color:#b00}
h1{font-size:22px}h2{font-size:17px;margin-top:1.6em}code{background:#f4f4f4;padding:0 3px}"""


def _png_uri(path: str) -> str:
    with open(path, "rb") as fh:
        return "data:image/png;base64," + base64.b64encode(fh.read()).decode("ascii")


def _rows(head: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    th = "".join(f"<th>{html.escape(str(h))}</th>" for h in head)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>" for row in rows)
    return f"<table><tr>{th}</tr>{body}</table>"


def _rel(path: str, folder: str) -> str:
    return html.escape(os.path.relpath(path, folder))


def _md_table(path: str) -> str:
    """A Markdown file's tables as HTML tables (its other lines as paragraphs)."""
    with open(path) as fh:
        lines = [line.rstrip("\n") for line in fh]
    parts, block = [], []

    def flush():
        if block:
            cells = [[c.strip() for c in row.strip().strip("|").split("|")] for row in block
                     if not re.fullmatch(r"\|?[\s|:-]+\|?", row.strip())]
            parts.append(_rows(cells[0], cells[1:]))
            block.clear()

    for line in lines:
        if line.strip().startswith("|"):
            block.append(line)
            continue
        flush()
        if line.strip():
            parts.append(f"<p>{html.escape(line.lstrip('# '))}</p>")
    flush()
    return "\n".join(parts)


def score_text(captures: dict) -> str:
    """A score as the page and the command print it."""
    return f"blue {captures['blue']} : red {captures['red']}"


def render_index(summary: dict, manifests: Dict[str, dict]) -> str:
    """report/index.html: one page, every figure embedded; the field report's content at its end."""
    here = os.path.join(summary["out"], "report")
    o = summary["outputs"]
    ok = lambda flag: "<span class='ok'>yes</span>" if flag else "<span class='bad'>NO</span>"  # noqa: E731
    d, b, r, rl, g, f = (manifests[s] for s in STEPS)
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>SPLASH demo</title><style>{_STYLE}</style>"
             "</head><body>",
             "<h1>SPLASH end to end: demonstrations → BC → reward → RL → MOOS game → field analysis</h1>",
             f"<p>Preset <code>{html.escape(summary['preset'])}</code>, seed {summary['seed']}, made "
             f"{html.escape(summary['date'])} on {html.escape(summary['machine'])}. Each step's folder holds its "
             "outputs and a <code>step.json</code>; rerunning <code>splash demo</code> reuses them "
             "(<code>--force</code> runs everything again).</p>",
             _rows(["step", "folder", "wall s", "CPU s", "finished"],
                   [[TITLES[s], os.path.relpath(os.path.join(summary["out"], s), here), manifests[s]["seconds"],
                     manifests[s].get("cpu_seconds", ""), manifests[s]["finished"]] for s in STEPS]),
             "<h2>Checks</h2>",
             f"<p>Score in the game's logs (field tools) equals the score the game printed: "
             f"{ok(summary['checks']['log_score_equals_game_score'])} (logs {score_text(summary['log_score'])}, game "
             f"{score_text(summary['game_score'])}).<br>The reward curve below comes from step 3's SPLASH model: "
             f"{ok(summary['checks']['report_reward_is_step3_splash'])} (sha256 {summary['reward_sha256']}).</p>"]
    dr = d["result"]
    parts += ["<h2>1. Demonstrations</h2>",
              f"<p>{dr['games']} games by {html.escape(dr['demonstrator'])} against {RED}: wins {dr['wins']}, "
              f"losses {dr['losses']}, draws {dr['draws']}; η &gt; 0 in {dr['eta_positive']} of {dr['games']} "
              f"(the paper's human: 47 of 50), mean η {dr['mean_eta']:.2f}. Files: "
              f"<code>{_rel(o['1_demos']['demos_dir'], here)}</code>.</p>"]
    rows = [[e["kind"], e["opponent"], e["games"], e["wins"], e["losses"], e["draws"], f"{e['mean_score']:.2f}"]
            for e in b["result"]["evaluations"]]
    parts += ["<h2>2. Behavioural cloning</h2>",
              "<p>Options-BC and vanilla BC (splash.md §4) trained on the demonstrations, each evaluated from "
              "seeded varied starts (greedy choices; score = blue captures − red captures). The paper: "
              "options-BC 99/100, mean 1.89; vanilla BC 2/100, mean −1.86.</p>",
              _rows(["policy", "opponent", "games", "wins", "losses", "draws", "mean score"], rows),
              f"<p>Runtime files: <code>{_rel(o['2_bc']['options_bc'], here)}</code> (sha256 "
              f"{b['result']['sha256']['options']}), <code>{_rel(o['2_bc']['vanilla_bc'], here)}</code>.</p>"]
    parts += ["<h2>3. SPLASH and D-REX rewards</h2>", _md_table(o["3_reward"]["metrics_md"])]
    for fig in ("fig3_extrapolation", "fig4_reward_over_game"):
        if fig in o["3_reward"]:
            parts.append(f"<img alt='{fig}' src='{_png_uri(o['3_reward'][fig])}'>")
    parts.append(f"<p>Reward files: <code>{_rel(o['3_reward']['splash'], here)}</code> (sha256 "
                 f"{r['result']['splash_sha256']}), <code>{_rel(o['3_reward']['drex'], here)}</code>.</p>")
    lr = rl["result"]
    t = lr["trained"]
    parts += ["<h2>4. RL on the SPLASH reward</h2>",
              f"<p>PPO (stable-baselines3) in the batched simulator, paid only by step 3's SPLASH reward file, "
              f"started from step 2's options-BC: {t['agent_steps']:,} agent-steps, {t['updates']} updates, "
              f"{t['wall_seconds']:.0f} s. Then it and options-BC against {RL_JUDGE} (seeded varied starts):</p>",
              _rows(["policy", "opponent", "games", "wins", "losses", "draws", "mean score"],
                    [[n, e["opponent"], e["games"], e["wins"], e["losses"], e["draws"], f"{e['mean_score']:.2f}"]
                     for n, e in lr["evaluations"].items()]),
              f"<p><b>Flies in the MOOS game: {'the RL policy' if lr['flies'] == 'rl' else 'options-BC'}</b> "
              f"({html.escape(lr['why'])}).</p>"]
    if os.path.exists(o["4_rl"]["curve_png"]):
        parts.append(f"<img alt='learning curve' src='{_png_uri(o['4_rl']['curve_png'])}'>")
    gr = g["result"]
    flew = "RL policy" if lr["flies"] == "rl" else "options-BC"
    parts += ["<h2>5. Simulated MOOS game</h2>",
              f"<p>{gr['duration']:g} s of game time at warp {gr['warp']:g} ({gr['wall_s']:.0f} s wall): blue two "
              f"{html.escape(gr['player'])} apps on the {flew} file, red {RED}; one MOOSDB, bridges, game "
              "managers and logger per community, all over TCP on 127.0.0.1. Score the game printed:</p>",
              _rows(["team", "captures", "grabs", "tags"],
                    [[t, gr[t]["captures"], gr[t]["grabs"], gr[t]["tags"]] for t in ("blue", "red")]),
              "<p>Log directories: " + ", ".join(f"<code>{_rel(p, here)}</code>" for p in gr["logdirs"].values())
              + "</p>",
              "<h2>6. Field tools on the game's logs</h2>",
              f"<p>What <code>splash field analyze</code> made of the logs (all its files in "
              f"<code>{_rel(os.path.dirname(o['6_field']['report']), here)}</code>):</p>"]
    with open(o["6_field"]["report"], encoding="utf-8") as fh:
        field_page = fh.read()
    match = re.search(r"<body[^>]*>(.*)</body>", field_page, flags=re.S)
    if match:
        body = re.sub(r"<h1>", "<h2>", re.sub(r"</h1>", "</h2>", match.group(1)))
        parts.append(f"<div class='field'>{body}</div>")
    else:
        parts.append(f"<p><a href='{_rel(o['6_field']['report'], here)}'>the field report</a></p>")
    parts.append("</body></html>")
    return "\n".join(parts)
