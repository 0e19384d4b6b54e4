"""The vehicle side: MOOS plumbing (`moos_missions.moos`), the backseat policy app, mission files,
a launcher, and a simulated MOOS community so whole games run on one machine.

May import `splash`; never `field_tools`. Runs on a Heron backseat: Python 3.9 and numpy only.
"""
