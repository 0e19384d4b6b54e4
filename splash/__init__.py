"""SPLASH: preference-based inverse RL from suboptimal options-level demonstrations.

The learning side of the project: the capture-the-flag simulator (`splash.ctf`) and, on top of it,
options, demonstrations, behavioural cloning, noise-injected rollouts and the SPLASH reward.
This package imports neither `moos_missions` nor `field_tools`.
"""

__version__ = "0.1.0"
