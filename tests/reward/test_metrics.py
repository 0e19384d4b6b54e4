import numpy as np
import pytest

from splash.evaluate import correlations, event_metrics, pair_accuracy, split_metrics, unit_returns
from splash.pairs import AgentBank


def _bank(rewards_by_game, scores_by_game):
    states, offs, scores, game = [], [0], [], []
    for g, (r, sc) in enumerate(zip(rewards_by_game, scores_by_game)):
        for _ in range(2):                       # two agents with the same rewards
            states.append(np.asarray(r, np.float32)[:, None])
            scores.append(np.asarray(sc, np.float32))
            offs.append(offs[-1] + len(r))
            game.append(g)
    k = len(game)
    return AgentBank(np.concatenate(states), np.array(offs), np.zeros(k), np.zeros(k), np.array(["x"] * k, object),
                     np.array(game), np.tile([0, 1], k // 2), np.concatenate(scores))


def test_returns_are_length_normalized_and_correlations_rank():
    bank = _bank([[1, 2, 3], [0, 0]], [[[0, 0]] * 3, [[0, 0]] * 2])
    r = bank.states[:, 0].astype(float)
    assert unit_returns(bank, r).tolist() == [2.0, 2.0, 0.0, 0.0]
    c = correlations(np.array([1.0, 2, 3, 4]), np.array([-1.0, 0, 2, 5]))
    assert c["spearman"] == pytest.approx(1) and c["kendall"] == pytest.approx(1)
    assert np.isnan(correlations(np.ones(3), np.arange(3.0))["kendall"])
    assert pair_accuracy(np.array([1.0, 2, 3]), np.array([0.0, 0, 1])) == 1.0    # the tie is not counted
    assert pair_accuracy(np.array([3.0, 2, 1]), np.array([0.0, 1, 2])) == 0.0


def test_capture_event_signs_and_score_difference_correlation():
    # game 0: blue scores at row 2 and the reward rises; red scores at row 4 and it falls
    scores = [[0, 0], [0, 0], [1, 0], [1, 0], [1, 1]]
    good = _bank([[0, 0, 1, 1, 0]], [scores])
    m = event_metrics(good, good.states[:, 0].astype(float))
    assert m["capture_events"] == 2 and m["event_sign_accuracy"] == 1.0
    assert m["score_diff_correlation"] == pytest.approx(1.0)
    bad = _bank([[0, 0, -1, -1, 0]], [scores])
    assert event_metrics(bad, bad.states[:, 0].astype(float))["event_sign_accuracy"] == 0.0
    assert set(split_metrics(good, good.states[:, 0].astype(float))) >= {"pearson", "spearman", "kendall", "pair_accuracy"}


def test_kendall_ceiling_is_what_a_tie_free_perfect_ranking_reaches():
    from scipy import stats

    from splash.evaluate import kendall_ceiling

    eta = np.array([0.0, 0, 1, 2])                 # 6 pairs, 1 tied: sqrt(5/6)
    assert kendall_ceiling(eta) == pytest.approx(np.sqrt(5 / 6))
    assert stats.kendalltau([1.0, 2, 3, 4], eta)[0] == pytest.approx(np.sqrt(5 / 6))
    assert kendall_ceiling(np.arange(5.0)) == pytest.approx(1.0)
    assert kendall_ceiling(np.array([3.0, 3, 3])) == 0.0
    assert split_metrics(_bank([[1, 2], [0, 0]], [[[0, 0]] * 2] * 2), np.arange(8.0))["kendall_ceiling"] == 0.0


def test_score_reward_is_the_running_score_difference():
    from splash.evaluate import score_reward

    scores = [[0, 0], [1, 0], [1, 2]]
    bank = _bank([[0, 0, 0]], [scores])
    assert score_reward(bank).tolist() == [0.0, 1.0, -1.0] * 2
    assert unit_returns(bank, score_reward(bank)).tolist() == [0.0, 0.0]
