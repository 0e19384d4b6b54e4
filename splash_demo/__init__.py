"""`splash demo`: the whole mission end to end (demonstrations -> BC -> reward -> RL -> MOOS game ->
field analysis -> report/index.html) into one folder a newcomer can open (issue 12).

It sits above the three packages because it drives all of them (`splash` trains, `moos_missions`
plays the game, `field_tools` reads its logs), and none of them may import it (tests/test_layers.py).
It is shore-side only: the boat bundle leaves it out. `settings` names the steps and presets,
`pipeline` runs them with step.json reuse, `report` writes the pages, `cli` is the command.
"""
