"""Preference pairs for SPLASH and D-REX (splash.md §6, §8): agent banks, the split, the pair builder."""
from splash.pairs.bank import NOOP_BIN, AgentBank, bank_from_trajectories, bin_name, bin_noise
from splash.pairs.build import PairSet, build_pairs, cross_pairs, pairs_per_bin
from splash.pairs.split import split_games

__all__ = ["NOOP_BIN", "AgentBank", "bank_from_trajectories", "bin_name", "bin_noise", "PairSet",
           "build_pairs", "cross_pairs", "pairs_per_bin", "split_games"]
