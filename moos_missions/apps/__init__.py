"""MOOS apps of the simulated game and the field: each a MOOSApp with --help, --example, --interface.

The backseat player: ``psplashagent.py`` (pSplashAgent). Shoreside: the game managers (``game_managers.py``, rules in ``game_rules.py``), the broker, node
comms and pShare stand-ins (``share.py``). Vehicle: the simulated Heron, node reporter, helm
stand-in, range event and node-report parser (``vehicle.py``).
"""
