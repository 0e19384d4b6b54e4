import math

import numpy as np
import pytest
import torch

from splash.reward import LossConfig, pair_losses, unit_stats
from splash.reward.train import TrainConfig, _unit_batch, paper_plan
from splash.pairs import build_pairs
from tests.reward.synth import synthetic_bank


def _stats(seqs):
    r = torch.tensor(np.concatenate(seqs), dtype=torch.float64)
    offsets = torch.tensor(np.concatenate([[0], np.cumsum([len(s) for s in seqs])]))
    return unit_stats(r, offsets)


def test_unit_stats_match_a_plain_reading():
    seqs = [np.array([1.0, 3.0, 2.0, 5.0]), np.array([0.5]), np.array([2.0, -1.0, 4.0])]
    st = _stats(seqs)
    for k, s in enumerate(seqs):
        assert st.ret[k] == pytest.approx(s.sum())
        assert st.first[k] == s[0] and st.last[k] == s[-1] and st.length[k] == len(s)
        assert st.d1[k] == pytest.approx(np.abs(np.diff(s)).sum())
        assert st.d2[k] == pytest.approx(np.abs(np.diff(s, 2)).sum())


def test_pair_terms_by_hand():
    a, b = np.array([0.0, 1.0, 3.0]), np.array([2.0, 2.0, 1.0, 4.0])   # worse a (psi -1), better b (psi +1)
    st = _stats([a, b])
    psi = torch.tensor([-1.0, 1.0], dtype=torch.float64)
    t = pair_losses(st, torch.tensor([0]), torch.tensor([1]), psi, LossConfig())
    sig = lambda x: 1 / (1 + math.exp(-x))
    assert t["bt"].item() == pytest.approx(-math.log(sig(b.sum() - a.sum())))
    # phi(t1, t2) = -log sig(psi2 (R(t2 final) - R(t1 initial)))
    phi = lambda s1, s2, p2: -math.log(sig(p2 * (s2[-1] - s1[0])))
    want_if = phi(a, b, 1) + phi(b, a, -1) + phi(a, a, -1) + phi(b, b, 1)
    assert t["if"].item() == pytest.approx(want_if)
    d1 = np.abs(np.diff(a)).sum() + np.abs(np.diff(b)).sum()
    d2 = np.abs(np.diff(a, 2)).sum() + np.abs(np.diff(b, 2)).sum()
    want_dr = 10 * d1 / (3 + 4 - 2) + 20 * d2 / (3 + 4 - 4)       # |t_i| + |t_j|, not |t_j| + |t_j|
    assert t["dr"].item() == pytest.approx(want_dr)
    assert t["total"].item() == pytest.approx(t["bt"].item() + 4 * want_if + want_dr)


def test_each_term_switches_off():
    st = _stats([np.array([0.0, 1.0, 3.0]), np.array([2.0, 1.0, 4.0])])
    psi = torch.tensor([-1.0, 1.0], dtype=torch.float64)
    w, b = torch.tensor([0]), torch.tensor([1])
    full = pair_losses(st, w, b, psi, LossConfig())
    for flag, term in (("bt", "bt"), ("initial_final", "if"), ("dr", "dr")):
        off = pair_losses(st, w, b, psi, LossConfig(**{flag: False}))
        assert off[term].item() == 0.0 and full[term].item() > 0.0
        others = [k for k in ("bt", "if", "dr") if k != term]
        assert all(off[k].item() == full[k].item() for k in others)


def test_draws_add_no_initial_final_term():
    st = _stats([np.array([0.0, 5.0]), np.array([1.0, -3.0])])
    psi = torch.tensor([0.0, 0.0], dtype=torch.float64)
    t = pair_losses(st, torch.tensor([0]), torch.tensor([1]), psi, LossConfig())
    assert t["if"].item() == 0.0


def test_literal_paper_form_is_unbounded_below_for_losses_and_bounded_form_is_not():
    """Eq. 7 as printed, -psi * log sig(R(final) - R(initial)), is log sig(x) <= 0 for a lost game
    (psi = -1): it goes to -inf as x -> -inf, so minimizing it drives losing final states down without
    end, with a gradient that never fades. The bounded form -log sig(-x) goes to 0 instead, and its
    gradient vanishes once the final state is below the start."""
    lit, bnd = LossConfig(if_form="literal"), LossConfig()
    values = {}
    for gap in (-1.0, -10.0, -100.0):
        x = torch.tensor([0.0, gap], dtype=torch.float64, requires_grad=True)
        st = unit_stats(x, torch.tensor([0, 2]))
        psi = torch.tensor([-1.0], dtype=torch.float64)
        one = torch.tensor([0])
        for name, cfg in (("literal", lit), ("bounded", bnd)):
            x.grad = None
            loss = pair_losses(st, one, one, psi, cfg)["if"].sum()
            loss.backward(retain_graph=True)
            values[name, gap] = (loss.item(), x.grad[1].item())
    assert values["literal", -100.0][0] < values["literal", -10.0][0] < values["literal", -1.0][0] < 0
    assert values["literal", -100.0][0] < -300                       # 4 terms x ~ -100: unbounded below
    assert abs(values["literal", -100.0][1]) > 3.9                   # still pushing (gradient ~ -4)
    assert 0 <= values["bounded", -100.0][0] < values["bounded", -10.0][0] < values["bounded", -1.0][0]
    assert abs(values["bounded", -100.0][1]) < 1e-10                 # done: no more push


def test_fast_step_is_the_mean_of_the_same_per_pair_losses():
    """One step over all distinct units gives exactly the per-pair losses the paper trainer's
    minibatches compute one small batch at a time: the fast trainer optimizes the same objective."""
    bank = synthetic_bank(games_per_bin=4, length=9)
    pairs = build_pairs(bank)
    net = torch.nn.Sequential(torch.nn.Linear(6, 8), torch.nn.ReLU(), torch.nn.Linear(8, 1))
    cfg = LossConfig()

    def losses(batch):
        r = net(torch.from_numpy(bank.states[batch.idx])).squeeze(-1).double()
        st = unit_stats(r, torch.from_numpy(batch.offsets))
        return pair_losses(st, torch.from_numpy(batch.worse), torch.from_numpy(batch.better),
                           torch.from_numpy(batch.psi), cfg)["total"].detach().numpy()

    units = np.unique(np.concatenate([pairs.worse, pairs.better]))
    whole = losses(_unit_batch(bank, units, pairs.worse, pairs.better))
    rng = np.random.default_rng(0)
    minib = [losses(b) for b in paper_plan(bank, pairs, TrainConfig(trainer="paper", epochs=1), rng)]
    assert len(minib) == int(np.ceil(len(pairs) / 32))
    assert np.concatenate(minib).mean() == pytest.approx(whole.mean(), rel=1e-5)
