"""The SPLASH reward (splash.md §7), its two trainers (§10), D-REX (§8), and the runtime export."""
from splash.reward.drex import DREX_LOSS, SnippetPairs, snippet_pairs, train_drex
from splash.reward.loss import LossConfig, UnitStats, pair_losses, unit_stats
from splash.reward.net import RewardNet, export_reward, make_net, state_rewards
from splash.reward.train import TRAINERS, TrainConfig, train_splash

__all__ = ["DREX_LOSS", "SnippetPairs", "snippet_pairs", "train_drex", "LossConfig", "UnitStats",
           "pair_losses", "unit_stats", "RewardNet", "export_reward", "make_net", "state_rewards",
           "TRAINERS", "TrainConfig", "train_splash"]
