"""Behavioural cloning (splash.md §4), training side (torch): options-BC and vanilla BC.

The trained networks leave this package only as runtime files (`splash.runtime`), which the
``bc:<file>`` policy spec and the boat evaluate with numpy alone.
"""
