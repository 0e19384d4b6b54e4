"""load_pymoos(): the real pymoos when importable, else ours; SPLASH_PYMOOS forces either."""
import sys

import pytest

from moos_missions.moos import load_pymoos
from moos_missions.moos import pymoos as ours


@pytest.fixture
def fake_real_pymoos(tmp_path, monkeypatch):
    """A real importable module named ``pymoos`` on sys.path, standing in for the C++ build."""
    (tmp_path / "pymoos.py").write_text('"""stand-in for the compiled pymoos"""\nREAL = True\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "pymoos", raising=False)
    yield
    sys.modules.pop("pymoos", None)


@pytest.fixture
def no_real_pymoos(monkeypatch):
    monkeypatch.setitem(sys.modules, "pymoos", None)  # makes `import pymoos` raise ImportError


def test_default_prefers_the_real_module(fake_real_pymoos, monkeypatch):
    monkeypatch.delenv("SPLASH_PYMOOS", raising=False)
    assert getattr(load_pymoos(), "REAL", False) is True


def test_default_falls_back_to_ours(no_real_pymoos, monkeypatch):
    monkeypatch.delenv("SPLASH_PYMOOS", raising=False)
    assert load_pymoos() is ours


def test_python_forces_ours_even_when_real_exists(fake_real_pymoos, monkeypatch):
    monkeypatch.setenv("SPLASH_PYMOOS", "python")
    assert load_pymoos() is ours


def test_real_insists_on_the_real_module(no_real_pymoos, monkeypatch):
    monkeypatch.setenv("SPLASH_PYMOOS", "real")
    with pytest.raises(ImportError, match="SPLASH_PYMOOS=real"):
        load_pymoos()


def test_real_returns_it_when_present(fake_real_pymoos, monkeypatch):
    monkeypatch.setenv("SPLASH_PYMOOS", " Real ")
    assert getattr(load_pymoos(), "REAL", False) is True


def test_unknown_choice_is_a_clear_error(monkeypatch):
    monkeypatch.setenv("SPLASH_PYMOOS", "cpp")
    with pytest.raises(ValueError, match="SPLASH_PYMOOS must be 'real' or 'python', not 'cpp'"):
        load_pymoos()


def test_ours_offers_the_pymoos_surface():
    for name in ("time", "local_time", "set_moos_timewarp", "get_moos_timewarp", "is_little_end_in",
                 "comms", "moos_msg", "moos_msg_list", "pyMOOSException"):
        assert hasattr(ours, name), name
    methods = {n for n in dir(ours.comms) if not n.startswith("_")}
    assert {"run", "close", "fetch", "notify", "notify_binary", "register", "wait_until_connected",
            "set_on_connect_callback", "set_on_mail_callback", "add_active_queue",
            "add_message_route_to_active_queue", "get_number_message_read"} <= methods
