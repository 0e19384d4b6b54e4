"""normalize: the same numbers on every input layout, and a recycled result is never one a caller holds."""
import numpy as np
import pytest

from splash.ctf import CTFConfig, CTFGame
from splash.ctf.observation import _centre_and_half_width, normalize

CFG = CTFConfig()


def _plain(raw):
    mid, half = _centre_and_half_width(CFG)
    return (np.asarray(raw, float) - mid) / half


@pytest.mark.parametrize("shape", [(41,), (1, 41), (3, 4, 41), (7, 41), (1024, 4, 41), (5, 64, 41)])
def test_values_are_the_plain_formula(shape):
    raw = np.random.default_rng(0).uniform(-300, 300, size=shape)
    assert np.array_equal(normalize(CFG, raw), _plain(raw))
    strided = np.random.default_rng(1).uniform(-300, 300, size=shape[:-1] + (82,))[..., ::2]
    assert np.array_equal(normalize(CFG, strided), _plain(strided))
    as32 = raw.astype(np.float32)
    assert np.array_equal(normalize(CFG, as32), _plain(as32))
    assert np.array_equal(normalize(CFG, raw.tolist()), _plain(raw))


def test_given_out_and_in_place():
    raw = np.random.default_rng(2).uniform(-300, 300, size=(1024, 4, 41))
    expected = _plain(raw)
    out = np.empty_like(raw)
    assert normalize(CFG, raw, out=out) is out and np.array_equal(out, expected)
    assert normalize(CFG, raw, out=raw) is raw and np.array_equal(raw, expected)


def test_results_held_by_callers_never_change():
    game = CTFGame(CFG, n_games=1024, seed=0)
    game.reset(varied=True)
    kept = [game.observe() for _ in range(6)]        # more than the pool holds
    view = game.observe()[:, 0]                      # only a view of this one survives
    snapshot = [k.copy() for k in kept] + [view.copy()]
    game.step(np.full((1024, 4), 4))
    for _ in range(10):
        fresh = game.observe()
        assert not any(np.shares_memory(fresh, k) for k in kept + [view])
    for k, s in zip(kept + [view], snapshot):
        assert np.array_equal(k, s)


def test_dropped_results_are_recycled():
    raw = np.random.default_rng(3).uniform(-300, 300, size=(1024, 4, 41))
    first = normalize(CFG, raw)
    address = first.__array_interface__["data"][0]
    del first
    assert normalize(CFG, raw).__array_interface__["data"][0] == address
