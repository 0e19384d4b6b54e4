"""Options-level demonstrations: the scripted demonstrator (a stand-in for the paper's human), the
keyboard recording tool, and the `splash demos` commands. Files hold `splash.trajectory` trajectories."""
