"""BC training: the runtime file reproduces torch to 1e-5, a seed reproduces a run, specs play it."""
import numpy as np
import pytest
import torch

from splash.bc.train import BCSettings, make_mlp, mlp_layers, save_bc, train_bc
from splash.ctf import CTFConfig
from splash.ctf.match import run_match
from splash.ctf.policy import make_policy
from splash.options import LOW_LEVEL_ACTIONS
from splash.runtime import load_model, obs_layout
from splash.runtime.policy import choose

CFG = CTFConfig(max_time=20.0, max_score=2)
FAST = BCSettings(epochs=2)


def _data(n=600, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1, 1, size=(n, CFG.obs_dim)).astype(np.float32)
    y = (x[:, 0] > 0).astype(np.int64) + 2 * (x[:, 1] > 0)   # 4 classes, learnable
    return x, y


def test_training_learns_and_is_reproducible_from_its_seed():
    x, y = _data()
    net_a, hist_a = train_bc(x, y, 4, seed=3, settings=BCSettings(epochs=4))
    net_b, hist_b = train_bc(x, y, 4, seed=3, settings=BCSettings(epochs=4))
    net_c, _ = train_bc(x, y, 4, seed=4, settings=BCSettings(epochs=4))
    assert hist_a == hist_b
    assert all(np.array_equal(wa, wb) for (wa, _), (wb, _) in zip(mlp_layers(net_a), mlp_layers(net_b)))
    assert not np.array_equal(mlp_layers(net_a)[0][0], mlp_layers(net_c)[0][0])
    assert hist_a["loss"][-1] < hist_a["loss"][0] and hist_a["accuracy"][-1] > 0.8


def test_architecture_is_the_papers():
    net = make_mlp(41, 7, BCSettings().hidden)
    shapes = [w.shape for w, _ in mlp_layers(net)]
    assert shapes == [(41, 256), (256, 256), (256, 7)]
    assert [type(m).__name__ for m in net] == ["Linear", "Tanh", "Linear", "Tanh", "Linear"]


def test_runtime_equals_torch(tmp_path):
    x, y = _data()
    net, _ = train_bc(x, y, 4, seed=0, settings=FAST)
    path = tmp_path / "vanilla.npz"
    digest = save_bc(str(path), "vanilla", net, CFG, {"seed": 0})
    model = load_model(path, kind="vanilla_policy", obs_layout=obs_layout(CFG))
    assert model.sha256 == digest and model.meta["actions"] == list(LOW_LEVEL_ACTIONS)
    assert model.meta["provenance"]["versions"]["torch"] == torch.__version__
    probe = np.random.default_rng(9).uniform(-1.5, 1.5, size=(257, CFG.obs_dim)).astype(np.float32)
    with torch.no_grad():
        expected = net(torch.from_numpy(probe)).numpy()
    np.testing.assert_allclose(model.forward(probe), expected, atol=1e-5, rtol=0)


def test_vanilla_spec_plays_the_4_actions(tmp_path):
    x, y = _data()
    net, _ = train_bc(x, y, 4, seed=0, settings=FAST)
    path = str(tmp_path / "vanilla.npz")
    save_bc(path, "vanilla", net, CFG, {})
    raw = np.random.default_rng(1).uniform(-50, 50, size=(64, CFG.obs_dim))
    greedy = make_policy(f"bc:{path}", CFG, 0, 64, seed=0).act(raw)
    model = load_model(path)
    assert np.array_equal(greedy, np.asarray(LOW_LEVEL_ACTIONS)[model.forward(model.normalize(raw)).argmax(1)])
    sampled = make_policy(f"bc-sample:{path}", CFG, 0, 64, seed=0).act(raw)
    assert set(sampled.tolist()) <= set(LOW_LEVEL_ACTIONS)
    result = run_match(CFG, [f"bc:{path}"] * 2, ["heuristic:easy"] * 2, n_games=3, seed=0)
    assert result.games == 3


def test_choose_samples_by_probability():
    logits = np.log(np.array([[0.7, 0.2, 0.1, 1e-12]] * 20000))
    picks = choose(logits, np.random.default_rng(0))
    share = np.bincount(picks, minlength=4) / len(picks)
    np.testing.assert_allclose(share, [0.7, 0.2, 0.1, 0.0], atol=0.015)
    assert np.array_equal(choose(logits), np.zeros(20000))


def test_bad_policy_files_are_named(tmp_path):
    with pytest.raises(ValueError, match="nope.npz: no such file"):
        make_policy(f"bc:{tmp_path}/nope.npz", CFG, 0, 4, seed=0)
    x, y = _data()
    net, _ = train_bc(x, y, 4, seed=0, settings=BCSettings(epochs=1))
    path = str(tmp_path / "v.npz")
    save_bc(path, "vanilla", net, CFG, {})
    with pytest.raises(ValueError, match="obs_layout.names differs"):
        make_policy(f"bc:{path}", CTFConfig(team_size=3), 0, 4, seed=0)
