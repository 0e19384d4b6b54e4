"""ktm's multicast self-exit request, sent and heard on the loopback interface only."""
import socket
import threading

import pytest

from moos_missions.moos import ktm
from moos_missions.moos.ktm import KtmCommand, KtmListener, parse_command

GROUP = "239.255.42.99"  # administratively scoped, and joined on 127.0.0.1 only


@pytest.fixture
def port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _listener(name, port, **kw):
    killed = threading.Event()
    listener = KtmListener(name, killed.set, group=GROUP, port=port, interface="127.0.0.1", **kw)
    return listener.start(), killed


def _send(port, **kw):
    return ktm.send(group=GROUP, port=port, interface="127.0.0.1", wait=0.4, **kw)


def test_parse_command():
    assert parse_command(b"K:elks have been know to waltz:p*\n") == \
        KtmCommand("K", "elks have been know to waltz", "p*")
    assert parse_command(b"?:a:b:c") == KtmCommand("?", "a", "b:c")
    assert parse_command(b"K") is None
    assert parse_command(b"\xff:\xfe:*") is None


def test_kill_matching_name(port):
    listener, killed = _listener("pLogger", port)
    try:
        replies = _send(port, pattern="pLog*")
        assert killed.wait(2.0)
        assert len(replies) == 1
        assert replies[0].startswith("pLogger") and replies[0].endswith(
            "on 127.0.0.1 is committing suicide\n")
        assert listener.killed.is_set()
    finally:
        listener.stop()


def test_query_wrong_phrase_and_other_names_do_not_kill(port):
    listener, killed = _listener("pHelmIvP", port)
    other, other_killed = _listener("uSimMarine", port)
    try:
        replies = _send(port, action=ktm.QUERY)
        assert sorted(r.split()[0] for r in replies) == ["pHelmIvP", "uSimMarine"]
        assert all(r.endswith("would die\n") for r in replies)
        assert _send(port, phrase="not the phrase") == []
        assert len(_send(port, pattern="uSim*")) == 1
        assert other_killed.wait(2.0)
        assert not killed.is_set()
    finally:
        listener.stop()
        other.stop()


def test_custom_phrase(port):
    listener, killed = _listener("pMine", port, phrase="die now")
    try:
        assert _send(port) == []
        assert not killed.is_set()
        _send(port, phrase="die now")
        assert killed.wait(2.0)
    finally:
        listener.stop()


def test_join_failure_names_group_and_interface(port):
    listener = KtmListener("pX", lambda: None, group=GROUP, port=port, interface="192.0.2.1")
    with pytest.raises(OSError, match="cannot hear ktm on 239.255.42.99:%d via 192.0.2.1" % port):
        listener.start()
