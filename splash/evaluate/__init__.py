"""Evaluation of learned rewards (splash.md §9): metrics and the paper's figures."""
from splash.evaluate.metrics import (correlations, event_metrics, kendall_ceiling, pair_accuracy, score_reward,
                                     split_metrics, team_series, unit_returns)

__all__ = ["correlations", "event_metrics", "kendall_ceiling", "pair_accuracy", "score_reward", "split_metrics",
           "team_series", "unit_returns"]
