"""Watch a game in the browser: the live shoreside view and the replay of pulled logs share one page.

Both read the game through the field tools' model (``field_tools.game`` / ``events``): the replay
rebuilds the logs as ``splash field analyze`` does; the live view feeds the shoreside's mail, as
alog lines, through the same reader and event builder. The server (aiohttp: one package that is
both the asyncio HTTP server and its streaming responses, no separate ASGI server) is in the
``view`` extra and never runs on a boat. ``static/`` is the whole front end: plain JS, SVG, no
build step, nothing fetched from outside the app.
"""
