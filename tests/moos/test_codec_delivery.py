"""No byte of a malformed packet reaches anyone, and every rejection names its real cause (issue 15).

A stream of well-formed packets with one packet spoiled in a known way (a message that runs past its
packet with self-consistent length fields, a wrong value length, a key length that does not fit, a
wrong message count) is framed by `PacketReader` in random pieces and sent to a real MOOSDB. What is
delivered must be exactly the well-formed messages: every packet before the spoiled one plus the
messages of the spoiled packet before the fault (the reader keeps good data), and - for the reader -
every packet after it. The fault's text is predicted from the spoiling, not read from the code.
"""
import itertools
import re
import struct
from typing import List, Tuple

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from moos_missions.moos.codec import (MOOSMsg, PacketReader, ProtocolError, decode_packet, encode_message,
                                      encode_packet)
from moos_missions.moos.db import MOOSDB

from .db_helpers import RawClient

_INT = struct.Struct("<i")
KINDS = ("overrun", "value_length", "key_length", "count")
_examples = itertools.count()


def _message(key: str, value: bytes, src: str) -> MOOSMsg:
    return MOOSMsg("N", "S", key, string=value, src=src, time=1.0e9)


def _spoil(packet: List[MOOSMsg], k: int, kind: str, amount: int, remaining_after: int) -> Tuple[bytes, int, str]:
    """The bytes of ``packet`` with its k-th message spoiled (or its count, for "count"): returns them,
    how many of its messages decode cleanly before the fault, and the pattern of the fault's reason."""
    encoded = [bytearray(encode_message(m)) for m in packet]
    count = len(packet)
    if kind == "count":   # one message more than present (amount odd) or one fewer (amount even)
        more = amount % 2 == 1 or count == 1
        declared = count + 1 if more else count - 1
        body = b"".join(encoded)
        data = _INT.pack(9 + len(body)) + _INT.pack(declared) + b"\0" + body
        if more:
            return data, count, rf"^message {count + 1} of {count + 1}: message at byte \d+ truncated: 0 bytes left"
        return data, count - 1, rf"^{len(encoded[-1])} stray bytes after the {count - 1} messages of the packet$"
    msg, raw = packet[k], encoded[k]
    size = len(raw)
    value_at = size - len(msg.string) - 4          # the value length field, just before the value
    (n,) = _INT.unpack_from(raw, value_at)
    where = rf"message {k + 1} of {count}: "
    if kind == "overrun":   # both lengths grown alike: a message that runs on past its packet's end
        grow = remaining_after + 1 + amount
        _INT.pack_into(raw, 0, size + grow)
        _INT.pack_into(raw, value_at, n + grow)
        reason = rf"^{where}message at byte \d+ declares length {size + grow}, but {size + remaining_after} bytes are left"
    elif kind == "value_length":
        wrong = n + 1 + amount if amount % 2 else n - 1 - amount   # (a negative one is wrong too)
        _INT.pack_into(raw, value_at, wrong)
        reason = rf"^{where}string value length {wrong} does not fit the declared message length {size} at byte \d+"
    else:   # key length: after 14 bytes of head and three length-prefixed strings
        key_at = 14 + len(msg.src.encode()) + 4 + len(msg.src_aux.encode()) + 4 + len(msg.community.encode())
        wrong = -1 if amount % 2 else size + amount
        _INT.pack_into(raw, key_at, wrong)
        reason = rf"^{where}key length {wrong} does not fit in the message at byte \d+"
    body = b"".join(encoded)
    return _INT.pack(9 + len(body)) + _INT.pack(count) + b"\0" + body, k, reason


values = st.binary(max_size=24)
packets_st = st.lists(st.lists(st.tuples(st.sampled_from(["A", "A", "B"]), values), min_size=1, max_size=4),
                      min_size=2, max_size=5)
spoiling = st.tuples(st.integers(0, 10 ** 6), st.integers(0, 10 ** 6), st.sampled_from(KINDS),
                     st.integers(0, 40))


def _stream(prefix: str, shape, spoil):
    """(bytes of the stream, packets, index of the spoiled packet, clean messages before the fault,
    reason pattern). Messages repeat a few heads, so the decoder's fast path is on most of them."""
    packets = [[_message(prefix + key, value, "pub") for key, value in packet] for packet in shape]
    pick_packet, pick_msg, kind, amount = spoil
    bad = pick_packet % len(packets)
    k = pick_msg % len(packets[bad])
    after = sum(len(encode_message(m)) for m in packets[bad][k + 1:])
    spoiled, clean, reason = _spoil(packets[bad], k, kind, amount, after)
    data = b"".join(encode_packet(p) if i != bad else spoiled for i, p in enumerate(packets))
    return data, packets, bad, clean, reason


def _read(data: bytes, cuts: List[int]):
    """Feed ``data`` cut at ``cuts``: (packets delivered before the fault, clean part of the faulty one,
    its reason, packets delivered after it)."""
    reader = PacketReader()
    before: List[List[MOOSMsg]] = []
    after: List[List[MOOSMsg]] = []
    faults = []
    bounds = sorted({c % (len(data) + 1) for c in cuts} | {0, len(data)})
    pieces = [data[a:b] for a, b in zip(bounds, bounds[1:])] + [b""] * 8   # empty feeds drain the rest
    for piece in pieces:
        try:
            got = reader.feed(piece)
        except ProtocolError as exc:
            assert not faults, f"a second fault {exc.reason!r} after {faults[0].reason!r}"
            faults.append(exc)
            before += exc.packets
            continue
        (after if faults else before).extend(got)
    assert len(faults) == 1 and reader.broken is None and reader.pending == 0
    return before, faults[0].messages, faults[0].reason, after


@settings(max_examples=150, deadline=None)
@given(shape=packets_st, spoil=spoiling, cuts=st.lists(st.integers(0, 10 ** 6), max_size=6))
def test_reader_delivers_exactly_the_well_formed_messages_and_names_the_fault(shape, spoil, cuts):
    data, packets, bad, clean, reason = _stream("DLV_", shape, spoil)
    before, kept, why, after = _read(data, cuts)
    assert before == packets[:bad]
    assert kept == packets[bad][:clean]
    assert after == packets[bad + 1:]
    assert re.search(reason, why), f"reason {why!r} does not match {reason!r}"


def test_a_message_running_into_the_next_packet_is_refused_on_the_fast_path():
    """The issue's case: the second of two messages with the same head declares (consistently) a value
    that runs 20 bytes into the next packet. The decoder has that head cached, so this is the fast path."""
    first = [_message("NAV_X", b"1.0", "pub"), _message("NAV_X", b"2.0", "pub")]
    third = [_message("NAV_Y", b"next packet", "pub")]
    spoiled, clean, reason = _spoil(first, 1, "overrun", 19, 0)
    data = encode_packet(first) + spoiled + encode_packet(third)
    before, kept, why, after = _read(data, [])
    assert before == [first] and kept == first[:1] and after == [third]
    assert re.search(reason, why) and "declares length" in why
    delivered = b"".join(m.string for p in before + [kept] + after for m in p)
    assert b"next packet" not in delivered.replace(b"next packet", b"", 1)


# ---- the same streams through a real DB -------------------------------------------------------------

@pytest.fixture(scope="module")
def db():
    server = MOOSDB(port=0, community="delivery", handshake_timeout=1.0)
    with server.running_in_thread() as port:
        yield server, port


@pytest.fixture(scope="module")
def watcher(db):
    """A client subscribed to every variable of every app."""
    with RawClient(db[1], "watcher") as client:
        client.wildcard("AppPattern=*,VarPattern=*,Interval=0")
        client.sync()
        yield client


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(shape=packets_st, spoil=spoiling)
def test_db_passes_on_exactly_the_well_formed_messages(db, watcher, shape, spoil):
    server, port = db
    prefix = f"DLV{next(_examples)}_"
    data, packets, bad, clean, reason = _stream(prefix, shape, spoil)
    publisher = RawClient(port, "pub")
    try:
        publisher.send_raw(data)
        assert publisher.is_closed_by_peer(), "the DB kept a client that sent a bad packet"
    finally:
        publisher.close()
    seen = [m for m in watcher.sync() if m.key.startswith(prefix)]
    expected = [m for p in packets[:bad] for m in p] + packets[bad][:clean]
    assert [(m.key, m.data_type, m.string, m.src) for m in seen] == \
        [(m.key, m.data_type, m.string, m.src) for m in expected]
    label, why = server.drops[-1]
    assert "pub" in label and re.search("bad packet: " + reason.lstrip("^"), why), why


# ---- small contracts the mutation check found untested ------------------------------------------------

def test_protocol_error_keeps_what_it_is_given_and_defaults_to_nothing():
    m = _message("K", b"v", "pub")
    bare = ProtocolError("why")
    assert (str(bare), bare.reason, bare.messages, bare.packets) == ("why", "why", [], [])
    full = ProtocolError("why", [m], [[m], [m, m]])
    assert full.messages == [m] and full.packets == [[m], [m, m]]


def test_bad_type_characters_and_short_packets_are_named():
    with pytest.raises(ProtocolError, match=r"^msg_type must be a single byte-sized character, got 'NN'$"):
        encode_message(MOOSMsg("NN", "S", "K"))
    with pytest.raises(ProtocolError, match=r"^data_type must be a single byte-sized character, got ''$"):
        encode_message(MOOSMsg("N", "", "K"))
    with pytest.raises(ProtocolError, match=r"^packet truncated: 5 bytes, header needs 9$"):
        decode_packet(b"\0" * 5)
    with pytest.raises(ProtocolError, match=r"^refusing to encode an empty packet$"):
        encode_packet([])


def test_reader_rejects_a_bad_length_as_soon_as_its_four_bytes_are_in():
    reader = PacketReader()
    assert reader.feed(b"\x03\0") == [] and reader.pending == 2
    with pytest.raises(ProtocolError, match=r"^packet length 3 is below the 9-byte header$"):
        reader.feed(b"\0\0")
    assert reader.broken == "packet length 3 is below the 9-byte header"


@pytest.mark.parametrize("kind", [bytearray, memoryview])
def test_reader_takes_any_bytes_like_feed(kind):
    packets = [[_message("K", b"v1", "pub"), _message("K", b"v2", "pub")], [_message("K", b"v3", "pub")]]
    data = b"".join(encode_packet(p) for p in packets)
    reader = PacketReader()
    assert reader.feed(kind(data)) == packets
    got = reader.feed(kind(data[:20])) + reader.feed(kind(data[20:]))
    assert got == packets


# one message, empty src/aux/community, key "K", empty value: 55 bytes at byte 9 of its packet; its
# length fields sit at 10 (src), 14 (src_aux), 18 (community), 22 (key) and its value length (0) at 51.
# A string fits only if the next field's int32 length still does (the key: if it ends in the message).
@pytest.mark.parametrize("at, length, reason", [
    (10, 37, "src_aux length 0 does not fit"),      # src ends at 51: the value length, 0, is read as src_aux's
    (10, 38, "src length 38 does not fit"),         # src would leave 3 bytes: not room for a length
    (14, 33, "community length 0 does not fit"),
    (14, 34, "src_aux length 34 does not fit"),
    (18, 29, "message at byte 9 truncated in its doubles"),   # key length 0 read at 51, then no doubles
    (18, 30, "community length 30 does not fit"),
    (22, 29, "message at byte 9 truncated in its doubles"),
    (22, 30, "key length 30 does not fit"),
])
def test_a_string_length_is_refused_exactly_when_the_next_field_no_longer_fits(at, length, reason):
    packet = bytearray(encode_packet([MOOSMsg("N", "D", "K", double=1.0, src="", time=0.0)]))
    assert len(packet) == 9 + 55
    _INT.pack_into(packet, 9 + at, length)
    with pytest.raises(ProtocolError, match="^" + re.escape(f"message 1 of 1: {reason}")):
        decode_packet(bytes(packet))
