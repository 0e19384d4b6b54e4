"""Reinforcement learning on the learned reward (issue 23): PPO over the batched simulator at the
options level, paid by a reward runtime file or the true score, exported as a runtime policy file.

Training code: torch and stable-baselines3 (the ``train`` extra); nothing on a boat imports it.
`splash.rl.games` alone is numpy only.
"""
