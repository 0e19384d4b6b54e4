import numpy as np

from splash.pairs import AgentBank, build_pairs, cross_pairs, pairs_per_bin, split_games
from tests.reward.synth import BINS, synthetic_bank


def test_paper_preset_gives_256000_pairs_before_pruning():
    bank = synthetic_bank(games_per_bin=100, length=1, dim=1)
    train = split_games(bank, 0.8, seed=3)
    for b in BINS:
        assert train[bank.bin == b].sum() == 160          # 80 games x 2 agents per bin
    pairs = build_pairs(bank, train, prune=False)
    assert pairs.counts["before_pruning"] == 256_000 == len(pairs)


def test_split_keeps_games_whole_and_pairs_never_mix_splits():
    bank = synthetic_bank(games_per_bin=10)
    train = split_games(bank, 0.8, seed=1)
    for g in np.unique(bank.game):
        assert len(set(train[bank.game == g])) == 1
    pairs = build_pairs(bank, train)
    assert train[pairs.worse].all() and train[pairs.better].all()
    val = build_pairs(bank, ~train)
    assert (~train[val.worse]).all() and (~train[val.better]).all()
    assert not np.array_equal(split_games(bank, 0.8, seed=1), split_games(bank, 0.8, seed=2))


def test_small_bins_keep_a_validation_game():
    bank = synthetic_bank(games_per_bin=2)
    train = split_games(bank, 0.8, seed=0)
    for b in BINS:
        in_bin = bank.bin == b
        assert len(np.unique(bank.game[in_bin & train])) == 1
        assert len(np.unique(bank.game[in_bin & ~train])) == 1
    assert split_games(bank, 1.0, seed=0).all()


def test_lower_noise_preferred_full_cross_product_between_bins_only():
    bank = synthetic_bank(games_per_bin=3, agents=1)
    w, b = cross_pairs(bank)
    assert len(w) == 10 * 3 * 3
    assert (bank.noise[b] < bank.noise[w]).all()          # noop (inf) is always the worse one
    assert len(set(zip(w.tolist(), b.tolist()))) == len(w)


def test_pruning_rules_and_their_counts():
    # bins 0.5 (better) and 1.0 (worse), one agent each game
    bank = AgentBank(np.zeros((4, 1), np.float32), np.arange(5), eta=np.array([1.0, -1.0, 0.0, 2.0]),
                     psi=np.array([1.0, -1.0, 1.0, 1.0]), bin=np.array(["0.50", "0.50", "1.00", "1.00"], object),
                     game=np.arange(4), agent=np.zeros(4, int))
    pairs = build_pairs(bank)
    c = pairs.counts
    assert c["before_pruning"] == 4
    # (w=2,b=0) keep; (w=3,b=0): eta 2>1 removed by eta; (w=2,b=1): psi 1>-1; (w=3,b=1): psi
    assert c["removed_by_psi"] == 2 and c["removed_by_eta"] == 1 and c["removed_by_eta_alone"] == 3
    assert c["after_pruning"] == 1 and (pairs.worse.tolist(), pairs.better.tolist()) == ([2], [0])
    assert pairs_per_bin(bank, pairs) == {"0.50": 1, "1.00": 1}
