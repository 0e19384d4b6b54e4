import numpy as np
import pytest
import torch

from splash.evaluate import correlations, unit_returns
from splash.pairs import build_pairs, split_games
from splash.reward import LossConfig, TrainConfig, snippet_pairs, state_rewards, train_drex, train_splash
from tests.reward.synth import synthetic_bank


def _heldout_kendall(net, bank, mask):
    sub = bank.subset(np.flatnonzero(mask))
    return correlations(unit_returns(sub, state_rewards(net, sub.states)), sub.eta)["kendall"]


@pytest.mark.slow   # ~10 s alone, most of it torch's first optimizer import
def test_fast_trainer_learns_the_hidden_progress_and_counts_pair_visits():
    torch.set_num_threads(1)
    bank = synthetic_bank(games_per_bin=12, length=10, seed=1)
    train = split_games(bank, 0.8, seed=0)
    pairs = build_pairs(bank, train)
    net, hist = train_splash(bank, pairs, LossConfig(), TrainConfig(trainer="fast", epochs=10, unit_frac=0.3,
                                                                     lr=1e-3), progress=False)
    assert hist["pair_visits"] >= 10 * len(pairs) and hist["steps"] > 10
    assert _heldout_kendall(net, bank, ~train) > 0.5


def test_paper_trainer_visits_each_pair_once_per_epoch_in_batches_of_32():
    bank = synthetic_bank(games_per_bin=4, length=6, seed=2)
    pairs = build_pairs(bank)
    _, hist = train_splash(bank, pairs, LossConfig(), TrainConfig(trainer="paper", epochs=2), progress=False)
    assert hist["pair_visits"] == 2 * len(pairs)
    assert hist["steps"] == 2 * int(np.ceil(len(pairs) / 32))


def test_on_epoch_sees_each_epoch_end_and_leaves_the_training_as_it_was():
    bank = synthetic_bank(games_per_bin=4, length=6, seed=2)
    pairs = build_pairs(bank)
    cfg = TrainConfig(trainer="paper", epochs=3)
    seen = []

    def on_epoch(net, hist):
        seen.append((hist["pair_visits"], hist["steps"], state_rewards(net, bank.states)))

    train_splash(bank, pairs, LossConfig(), cfg, progress=False, on_epoch=on_epoch)
    per_epoch = int(np.ceil(len(pairs) / 32))
    assert [(v, s) for v, s, _ in seen] == [(k * len(pairs), k * per_epoch) for k in (1, 2, 3)]
    plain, _ = train_splash(bank, pairs, LossConfig(), cfg, progress=False)
    np.testing.assert_array_equal(seen[-1][2], state_rewards(plain, bank.states))
    assert not np.array_equal(seen[0][2], seen[-1][2])


def test_drex_snippets_follow_the_progress_prior_and_train():
    bank = synthetic_bank(games_per_bin=6, length=60, seed=3)
    train = np.ones(bank.n, bool)
    snips = snippet_pairs(bank, train, 500, np.random.default_rng(0))
    assert (bank.noise[snips.better] < bank.noise[snips.worse]).all()
    assert (snips.better_start >= snips.worse_start).all()
    assert (snips.length >= 12).all() and (snips.length <= 49).all()                  # [50, 200) raw / 4
    assert (snips.better_start + snips.length <= bank.lengths[snips.better]).all()
    assert (snips.worse_start + snips.length <= bank.lengths[snips.worse]).all()
    for trainer in ("paper", "fast"):
        _, hist = train_drex(bank, snips, TrainConfig(trainer=trainer, epochs=1, drex_unit_frac=0.5),
                             progress=False)
        assert hist["pair_visits"] == len(snips)


def test_exported_reward_scores_like_the_net_with_numpy_only(tmp_path):
    from splash.ctf.config import CTFConfig
    from splash.reward import export_reward, make_net
    from splash.runtime import load_model

    cfg = CTFConfig()
    net = make_net(cfg.obs_dim, seed=5)
    path = str(tmp_path / "r.npz")
    sha = export_reward(net, path, cfg, {"method": "splash"})
    model = load_model(path, kind="reward")
    x = np.random.default_rng(0).uniform(-1, 1, (50, cfg.obs_dim)).astype(np.float32)
    assert model.sha256 == sha and model.meta["method"] == "splash"
    np.testing.assert_allclose(model.forward(x)[:, 0], state_rewards(net, x), rtol=1e-4, atol=1e-5)
    with pytest.raises(ValueError, match="kind"):
        load_model(path, kind="options_policy")


_FAULTS = """
import resource, sys
import torch
from splash.reward.train import keep_freed_memory
kept = keep_freed_memory() if sys.argv[1] == "keep" else False
for _ in range(3):                # warm-up: the heap grows to its working size, threads start
    a = torch.ones(16 << 20)
    del a
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(40):
    a = torch.ones(16 << 20)      # 64 MB, above malloc's mmap threshold: the size of a fast step's activations
    del a
print(kept, resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def test_keep_freed_memory_stops_the_page_faults_of_each_step():
    import subprocess
    import sys

    def run(mode):
        out = subprocess.run([sys.executable, "-c", _FAULTS, mode], capture_output=True, text=True, check=True)
        kept, faults = out.stdout.split()
        return kept == "True", int(faults)

    _, default = run("default")
    kept, after = run("keep")
    if not kept:
        pytest.skip("not glibc: mallopt is not there")
    assert default > 40 * 16_000               # each of the 40 64 MB tensors faults its 16,384 4-KiB pages in
    # with freed memory kept the pages come back mapped: measured 0 in most runs, at worst a few
    # tensors' worth (the kernel takes memory back now and then); a quarter of the default is far off
    assert after < default / 4
