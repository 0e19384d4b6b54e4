"""Property-based tests: no byte sequence from one client hurts the others or the stored values.

One DB serves every example; each example opens a fresh attacker, sends random or mutated bytes,
closes, and then the good client must still round-trip a value and every value it stored must read
back unchanged. A sans-IO property checks the engine on arbitrary well-framed messages too.
"""
import itertools
import struct
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from moos_missions.moos.codec import BANNER, MOOSMsg, encode_message, encode_packet
from moos_missions.moos.db import MOOSDB
from moos_missions.moos.db_engine import DBEngine

from .db_helpers import RawClient

GOOD_VALUES = {"GOOD_D": 2.5, "GOOD_S": "keep me, intact", "GOOD_B": b"\x00\x01\xfe\xff"}
_names = itertools.count()
FUZZ = settings(max_examples=40, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


class Community:
    """A long-lived DB with a good publisher/subscriber pair that owns GOOD_* values."""

    def __init__(self, port: int) -> None:
        self.port = port
        self.good = RawClient(port, "good")
        for key, value in GOOD_VALUES.items():
            self.good.notify(key, value)
        self.good.register("GOOD_ECHO")
        self.good.sync()

    def check(self) -> None:
        tag = float(next(_names))
        self.good.notify("GOOD_ECHO", tag)
        echoes = [m.double for m in self.good.sync() if m.key == "GOOD_ECHO"]
        assert echoes == [tag], "the good client lost its own round trip"
        with RawClient(self.port, f"reader{next(_names)}") as reader:
            reader.send(*[MOOSMsg("R", "D", key, double=0.0, src=reader.name)
                          for key in GOOD_VALUES])
            stored = {m.key: m for m in reader.sync()}
        for key, value in GOOD_VALUES.items():
            got = stored[key]
            assert got.src == "good"
            assert (got.double if isinstance(value, float) else got.string) == (
                value.encode() if isinstance(value, str) else value)


@pytest.fixture(scope="module")
def community():
    server = MOOSDB(port=0, community="fuzz", handshake_timeout=1.0)
    with server.running_in_thread() as port:
        yield Community(port)


def _attack(port: int, payload: bytes, handshake: bool) -> None:
    if handshake:
        attacker = RawClient(port, f"attacker{next(_names)}")
    else:
        attacker = RawClient(port, None)
    try:
        attacker.send_raw(payload)
        attacker.packets(timeout=0.02)
    except OSError:
        pass  # the DB hung up on us: that is its right
    finally:
        attacker.close()


@pytest.mark.parametrize("stage", ["instead_of_banner", "after_banner", "after_handshake"])
@FUZZ
@given(payload=st.binary(min_size=1, max_size=2000))
def test_random_bytes(community, stage, payload):
    prefix = BANNER if stage == "after_banner" else b""
    _attack(community.port, prefix + payload, handshake=stage == "after_handshake")
    community.check()


def _template() -> bytes:
    """A realistic packet: timing, notifies of all three types, a register, a wildcard, a request."""
    return encode_packet([
        MOOSMsg("T", "D", "_async_timing", double=0.0, time=time.time()),
        MOOSMsg("N", "D", "FUZZ_D", double=1.0, src="fz"),
        MOOSMsg("N", "S", "FUZZ_S", string="text", src="fz", src_aux="aux"),
        MOOSMsg("N", "B", "FUZZ_B", string=b"\x00\x01", src="fz"),
        MOOSMsg("R", "D", "FUZZ_D", double=0.5, src="fz"),
        MOOSMsg("*", "S", "fz", string="AppPattern=*,VarPattern=FUZZ_*,Interval=0", src="fz"),
        MOOSMsg("Q", "S", "VAR_SUMMARY", id=-2, src="fz"),
    ])


mutation = st.one_of(
    st.tuples(st.just("flip"), st.integers(0, 10 ** 6), st.integers(0, 255)),
    st.tuples(st.just("cut"), st.integers(0, 10 ** 6), st.just(0)),
    st.tuples(st.just("insert"), st.integers(0, 10 ** 6), st.integers(0, 255)),
    st.tuples(st.just("int32"), st.integers(0, 10 ** 6),
              st.sampled_from([0, -1, 1, 8, 9, 53, 54, 2 ** 31 - 1, -2 ** 31, 2 ** 30])),
)


def _mutate(packet: bytes, mutations) -> bytes:
    data = bytearray(packet)
    for kind, where, value in mutations:
        at = where % (len(data) + 1)
        if kind == "flip" and at < len(data):
            data[at] = value
        elif kind == "cut":
            del data[at:]
        elif kind == "insert":
            data.insert(at, value)
        elif kind == "int32" and at + 4 <= len(data):
            struct.pack_into("<i", data, at, value)
    return bytes(data)


@FUZZ
@given(mutations=st.lists(mutation, min_size=1, max_size=4), repeat=st.integers(1, 3))
def test_mutated_packets_after_handshake(community, mutations, repeat):
    _attack(community.port, _mutate(_template(), mutations) * repeat, handshake=True)
    community.check()


@FUZZ
@given(mutations=st.lists(mutation, min_size=1, max_size=3))
def test_mutated_handshakes(community, mutations):
    handshake = encode_packet([MOOSMsg("i", "S", "asynchronous", string=f"hs{next(_names)}",
                                       time=time.time())])
    _attack(community.port, _mutate(BANNER + handshake + _template(), mutations), handshake=False)
    community.check()


text = st.text(max_size=12)
message = st.builds(
    MOOSMsg, msg_type=st.sampled_from(list("NRU*/QT.CiWKA~^") + ["x"]),
    data_type=st.sampled_from(list("DSB~x")), key=text,
    double=st.floats(allow_nan=True, allow_infinity=True), string=st.binary(max_size=40),
    time=st.floats(allow_nan=True, allow_infinity=True), id=st.integers(-2 ** 31, 2 ** 31 - 1),
    src=st.sampled_from(["a", "b", "", "ghost"]), src_aux=text, community=text)


@settings(max_examples=200, deadline=None)
@given(packets=st.lists(st.tuples(st.sampled_from(["a", "b"]), st.lists(message, max_size=6)),
                        max_size=12))
def test_engine_never_raises_and_keeps_other_values(packets):
    """Any sequence of well-framed messages from clients a and b leaves c's value alone."""
    engine = DBEngine("prop")
    for name in ("a", "b", "c"):
        assert engine.connect(name, name != "b", time.time())[0]
    engine.handle_packet("c", [MOOSMsg("N", "S", "C_OWNED", string="c's", src="c")])
    for name, msgs in packets:
        # nobody else writes c's variable, and nobody asks for the legitimate wipe-out DB_CLEAR
        msgs = [m for m in msgs if m.key != "C_OWNED"
                and not (m.msg_type == "Q" and "DB_CLEAR" in m.key)]
        reply, _ = engine.handle_packet(name, msgs)
        assert reply is None or len(reply) >= 63  # never an empty packet
        for _, pushed in engine.take_async_mail():
            assert struct.unpack_from("<i", pushed, 4)[0] > 0
    reply, _ = engine.handle_packet("c", [MOOSMsg("R", "D", "C_OWNED", double=0.0, src="c")])
    assert encode_message(MOOSMsg("N", "S", "C_OWNED", string="c's", src="c",
                                  community="prop")) in reply
