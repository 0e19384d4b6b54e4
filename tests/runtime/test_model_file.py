"""The runtime file: round trip, the numpy forward pass, and every bad file named for what is wrong."""
import json
import subprocess
import sys

import numpy as np
import pytest

from splash.ctf import CTFConfig
from splash.ctf.observation import normalize
from splash.runtime import RuntimeFileError, load_model, obs_layout, save_model
from splash.runtime.model_file import _digest

CFG = CTFConfig()


def _layers(seed=0, sizes=(41, 16, 16, 7), dtype=np.float32):
    rng = np.random.default_rng(seed)
    return [(rng.normal(size=(a, b)).astype(dtype), rng.normal(size=b).astype(dtype))
            for a, b in zip(sizes[:-1], sizes[1:])]


@pytest.fixture
def model_path(tmp_path):
    path = tmp_path / "policy.npz"
    save_model(path, "options_policy", _layers(), ["tanh", "relu"], obs_layout(CFG), {"options": list("abcdefg")})
    return path


def _rewrite(path, edit):
    """Rewrite a file's header through ``edit(header)``, re-signing it so only the edit is wrong."""
    with np.load(path) as npz:
        entries = {k: npz[k] for k in npz.files}
    header = json.loads(bytes(entries.pop("header")).decode())
    edit(header)
    entries.pop("sha256")
    entries = {"header": np.frombuffer(json.dumps(header).encode(), np.uint8), **entries}
    entries["sha256"] = np.frombuffer(_digest(entries).encode(), np.uint8)
    np.savez(path, **entries)


def test_round_trip_forward_is_the_mlp(model_path):
    model = load_model(model_path, kind="options_policy", obs_layout=obs_layout(CFG))
    assert model.kind == "options_policy" and model.meta == {"options": list("abcdefg")}
    assert len(model.sha256) == 64 and model.obs_layout == obs_layout(CFG)
    x = np.random.default_rng(1).uniform(-1, 1, size=(5, 41))
    (w0, b0), (w1, b1), (w2, b2) = [(w.astype(float), b.astype(float)) for w, b in _layers()]
    expected = np.maximum(np.tanh(x @ w0 + b0) @ w1 + b1, 0) @ w2 + b2
    assert model.dtype == np.float32      # stored float32: computed in float32
    np.testing.assert_allclose(model.forward(x), expected, rtol=1e-5, atol=1e-4)
    path64 = model_path.with_name("p64.npz")
    save_model(path64, "options_policy", [(w.astype(float), b.astype(float)) for w, b in _layers()],
               ["tanh", "relu"], obs_layout(CFG))
    np.testing.assert_allclose(load_model(path64).forward(x), expected, rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match=r"expected \(N, 41\)"):
        model.forward(x[:, :40])


def test_normalize_matches_the_simulator(model_path):
    model = load_model(model_path)
    raw = np.random.default_rng(2).uniform(-200, 200, size=(7, 41))
    assert np.array_equal(model.normalize(raw), normalize(CFG, raw))


def test_save_returns_the_checked_digest_and_is_deterministic(tmp_path):
    a = save_model(tmp_path / "a.npz", "reward", _layers(sizes=(41, 8, 1)), ["relu"], obs_layout(CFG))
    b = save_model(tmp_path / "b.npz", "reward", _layers(sizes=(41, 8, 1)), ["relu"], obs_layout(CFG))
    assert a == b == load_model(tmp_path / "a.npz").sha256


@pytest.mark.parametrize("kwargs, message", [
    ({"kind": "policy"}, "kind 'policy'"),
    ({"activations": ["tanh"]}, "activations"),
    ({"activations": ["sigmoid", "tanh"]}, "activations"),
    ({"layers": _layers(sizes=(40, 16, 16, 7))}, "layer 0 has W"),
    ({"meta": {"x": object()}}, "not plain JSON"),
    ({"meta": {"x": float("nan")}}, "not plain JSON"),
])
def test_save_refuses_bad_input(tmp_path, kwargs, message):
    args = {"kind": "options_policy", "layers": _layers(), "activations": ["tanh", "relu"],
            "obs_layout": obs_layout(CFG), "meta": {}, **kwargs}
    with pytest.raises(ValueError, match=message):
        save_model(tmp_path / "p.npz", **args)
    assert not (tmp_path / "p.npz").exists()


def _fails(path, check, message, **kwargs):
    with pytest.raises(RuntimeFileError, match=message) as info:
        load_model(path, **kwargs)
    assert info.value.check == check and str(path) in str(info.value)


def test_missing_and_foreign_files(tmp_path):
    _fails(tmp_path / "nope.npz", "format", "no such file")
    text = tmp_path / "text.npz"
    text.write_text("W0 = 1\n")
    _fails(text, "format", "not an .npz archive")
    other = tmp_path / "other.npz"
    np.savez(other, pos=np.zeros(3))
    _fails(other, "format", "no 'header' entry")


def test_wrong_format_version_and_missing_fields(model_path):
    _rewrite(model_path, lambda h: h.update(version=2))
    _fails(model_path, "version", "format version 2; this runtime reads version 1")
    _rewrite(model_path, lambda h: h.update(version=1, format="trace"))
    _fails(model_path, "format", "format 'trace'")
    _rewrite(model_path, lambda h: (h.update(format="splash-runtime"), h.pop("activations")))
    _fails(model_path, "field", "'activations' is missing")


def test_missing_layout_field(model_path):
    _rewrite(model_path, lambda h: h["obs_layout"].pop("high"))
    _fails(model_path, "field", "'obs_layout.high' is missing")


def test_changed_weight_is_a_hash_mismatch(model_path):
    with np.load(model_path) as npz:
        entries = {k: npz[k] for k in npz.files}
    entries["W1"] = entries["W1"].copy()
    entries["W1"][3, 4] += 1e-3
    np.savez(model_path, **entries)
    _fails(model_path, "sha256", "SHA-256 mismatch")


def test_truncated_file(model_path):
    data = model_path.read_bytes()
    model_path.write_bytes(data[: len(data) // 2])
    _fails(model_path, "format", "not a runtime file")
    model_path.write_bytes(data[:-40])   # the zip directory damaged
    _fails(model_path, "format", "not a runtime file")


def test_wrong_kind_and_layout(model_path):
    _fails(model_path, "kind", "kind is 'options_policy', expected 'vanilla_policy'", kind="vanilla_policy")
    _fails(model_path, "obs_layout", "obs_layout.names differs: 41 entries in the file, 55 expected",
           obs_layout=obs_layout(CTFConfig(team_size=3)))
    _fails(model_path, "obs_layout", r"obs_layout.high differs: team_score \(entry 18\) is 10.0 in the file, 2.0",
           obs_layout=obs_layout(CTFConfig(max_score=2)))
    _fails(model_path, "obs_layout", "obs_layout.profile is 'splash2024' in the file, 'heron' expected",
           obs_layout=obs_layout(CTFConfig(profile="heron")))


def test_header_and_arrays_disagree(model_path):
    _rewrite(model_path, lambda h: h.update(layers=[[41, 16], [16, 16], [16, 8]]))
    _fails(model_path, "shape", "layer 2 has W")
    _rewrite(model_path, lambda h: h.update(layers=[[41, 16], [16, 16], [16, 7], [7, 1]], activations=["tanh"] * 3))
    _fails(model_path, "field", "array 'W3' is missing")


def test_runtime_runs_without_torch(model_path):
    code = ("import sys; sys.modules['torch'] = None\n"
            "import numpy as np\n"
            "from splash.runtime import load_model\n"
            f"m = load_model({str(model_path)!r}, kind='options_policy')\n"
            "print(m.forward(np.zeros((2, 41))).shape)\n"
            "assert sys.modules['torch'] is None\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "(2, 7)"
