"""The analysis side: read field logs (.alog), rebuild each agent's trajectory, score it with the
SPLASH reward and show what happened (events table, plots, report).

May import both `splash` and `moos_missions`.
"""
