"""The one policy spec language: every form builds, a runtime file is named the same way everywhere."""
import numpy as np
import pytest

from splash.ctf.config import CTFConfig
from splash.ctf.policy import make_policy, spec_file, spec_forms, with_file
from splash.options import OptionLevelPolicy

CFG = CTFConfig()


def test_plugin_kinds_build_through_entry_points():
    for spec in ("option:guard", "demonstrator"):
        pol = make_policy(spec, CFG, 0, 3, 0)
        assert isinstance(pol, OptionLevelPolicy)
        assert pol.act(np.zeros((3, CFG.obs_dim))).shape == (3, 2)
    forms = spec_forms()
    assert "demonstrator" in forms and any(f.startswith("option:<attack|") for f in forms)
    assert len(forms) == len(set(forms))


@pytest.mark.parametrize("spec", ["out/options_bc.npz", "policy:out/options_bc.npz", "bc:out/options_bc.npz",
                                  "policy-sample:out/options_bc.npz", "bc-sample:out/options_bc.npz"])
def test_every_file_form_names_its_file(spec):
    assert spec_file(spec) == "out/options_bc.npz"
    rewritten = with_file(spec, "/tmp/x.npz")
    assert spec_file(rewritten) == "/tmp/x.npz"
    assert ("sample" in rewritten) == ("sample" in spec)


def test_not_file_specs():
    for spec in ("heuristic:hard", "option:guard", "demonstrator", "noop"):
        assert spec_file(spec) is None


def test_bare_path_loads_the_same_policy_as_bc(tmp_path):
    from splash.runtime.model_file import save_model
    from splash.runtime.layout import obs_layout

    rng = np.random.default_rng(0)
    layers = [(rng.normal(size=(CFG.obs_dim, 8)), rng.normal(size=8)), (rng.normal(size=(8, 7)), rng.normal(size=7))]
    path = str(tmp_path / "p.npz")
    save_model(path, "options_policy", layers, ["relu"], obs_layout(CFG), {"source": "test"})
    obs = rng.uniform(-50, 50, size=(5, CFG.obs_dim))
    a = make_policy(path, CFG, 0, 5, 0).act(obs)
    b = make_policy(f"bc:{path}", CFG, 0, 5, 0).act(obs)
    c = make_policy(f"policy:{path}", CFG, 0, 5, 0).act(obs)
    assert np.array_equal(a, b) and np.array_equal(a, c)


@pytest.mark.parametrize("spec,message", [
    ("missing/file.npz", "missing/file.npz: no such file"),
    ("policy:", "names no file"),
    ("demonstrator:x", "takes no argument"),
    ("option:zz", "unknown option 'zz'"),
    ("warrior", "unknown policy spec 'warrior'; expected one of: heuristic:easy"),
])
def test_bad_specs_say_what_is_wrong(spec, message):
    with pytest.raises(Exception, match=message):
        make_policy(spec, CFG, 0, 1, 0)
