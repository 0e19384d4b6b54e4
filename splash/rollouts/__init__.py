"""Noise-injected options-level rollouts (splash.md §5)."""
from splash.rollouts.noise import EpsGreedy, noisy_policy
from splash.rollouts.run import DOWNSAMPLE, STRIDE, BinSpec, bin_seed, play_games, run_bins, run_rollouts

__all__ = ["EpsGreedy", "noisy_policy", "DOWNSAMPLE", "STRIDE", "BinSpec", "bin_seed", "play_games",
           "run_bins", "run_rollouts"]
