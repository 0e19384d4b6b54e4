"""The codec against the spec's captured traffic byte for byte, round trips, and strict decoding."""
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from moos_missions.moos.codec import (
    BANNER, MOOSMsg, PacketReader, ProtocolError, decode_packet, encode_message, encode_packet,
    encode_packet_from_encoded,
)


def hexdump(text: str) -> bytes:
    """Bytes from the spec's hex notation: hex pairs, "quoted ascii", `|` separators."""
    out = bytearray()
    for i, part in enumerate(text.split('"')):
        if i % 2:
            out += part.encode("ascii")
        else:
            out += bytes.fromhex(part.replace("|", " "))
    return bytes(out)


def f64(hex8: str) -> float:
    return struct.unpack("<d", bytes.fromhex(hex8))[0]


# moos_protocol.md §1.3, the handshake of client "probe_a" (82 bytes)
HANDSHAKE = hexdump("""
52 00 00 00  01 00 00 00  00
49 00 00 00  ff ff ff ff  69  53
00 00 00 00  00 00 00 00  00 00 00 00
0c 00 00 00  61 73 79 6e 63 68 72 6f 6e 6f 75 73
bf 9d c2 f7 a2 c7 da 41
00 00 00 00 00 00 f0 bf  00 00 00 00 00 00 f0 bf
07 00 00 00  70 72 6f 62 65 5f 61
""")

# §1.4, the Welcome for community "probecomm" on host "vm" (95 bytes)
WELCOME = hexdump("""
5f 00 00 00 01 00 00 00 00 | 56 00 00 00 ff ff ff ff 57 44 | 00 00 00 00 |
0b 00 00 00 "hostname=vm" | 09 00 00 00 "probecomm" | 00 00 00 00 |
00 3a 89 f8 a2 c7 da 41 | 00 00 00 80 86 d3 08 40 | 00 00 00 00 00 00 f0 bf | 0c 00 00 00 "asynchronous"
""")

# §2.3, a NULL reply (63 bytes); the capture leaves the DB's local time open, so we pick one
NULL_DB_TIME = "00 00 00 a0 aa c7 da 41"
NULL_REPLY = hexdump(f"""
3f 00 00 00 01 00 00 00 00 | 36 00 00 00 ff ff ff ff 2e 44 | 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 |
00 00 00 00 00 00 f0 bf | {NULL_DB_TIME} | 00 00 00 00 00 00 f0 bf | 00 00 00 00
""")

# §2.3, mail pushed to an async subscriber (82 bytes); sender time left open in the capture
PUSH_TIME = "00 00 40 f9 a2 c7 da 41"
PUSHED = hexdump(f"""
52 00 00 00 01 00 00 00 00 | 49 00 00 00 00 00 00 00 4e 44 | 07 00 00 00 "probe_b" | 00 00 00 00 |
09 00 00 00 "probecomm" | 03 00 00 00 "FOO" | {PUSH_TIME} | 00 00 00 00 00 00 0a 40 | 00 00 00 00 00 00 f0 bf | 00 00 00 00
""")


def test_banner_is_the_padded_protocol_string():
    assert len(BANNER) == 32
    assert BANNER.hex(" ") == ("45 4c 4b 53 20 43 41 4e 27 54 20 44 41 4e 43 45 20 32 2f 38 2f 31 30"
                               + " 00" * 9)


def test_handshake_capture_byte_for_byte():
    assert len(HANDSHAKE) == 82
    msg = MOOSMsg("i", "S", key="asynchronous", string="probe_a", time=f64("bf9dc2f7a2c7da41"))
    assert encode_packet([msg]) == HANDSHAKE
    (back,) = decode_packet(HANDSHAKE)
    assert back == msg and back.text == "probe_a" and back.id == -1


def test_welcome_capture_byte_for_byte():
    assert len(WELCOME) == 95
    msg = MOOSMsg("W", "D", double=f64("0000008086d30840"), string="asynchronous",
                  time=f64("003a89f8a2c7da41"), src_aux="hostname=vm", community="probecomm")
    assert encode_packet([msg]) == WELCOME
    (back,) = decode_packet(WELCOME)
    assert back.community == "probecomm" and back.src_aux == "hostname=vm"
    assert back.double == pytest.approx(3.1033, abs=1e-4)


def test_null_capture_byte_for_byte():
    assert len(NULL_REPLY) == 63
    msg = MOOSMsg(double=f64(NULL_DB_TIME.replace(" ", "")))
    assert len(encode_message(msg)) == 54
    assert encode_packet([msg]) == NULL_REPLY
    (back,) = decode_packet(NULL_REPLY)
    assert (back.msg_type, back.data_type, back.time, back.double2) == (".", "D", -1.0, -1.0)


def test_pushed_mail_capture_byte_for_byte():
    assert len(PUSHED) == 82
    msg = MOOSMsg("N", "D", key="FOO", double=3.25, time=f64(PUSH_TIME.replace(" ", "")), id=0,
                  src="probe_b", community="probecomm")
    assert encode_packet([msg]) == PUSHED
    assert decode_packet(PUSHED) == [msg]


names = st.text(max_size=40)
messages = st.builds(
    MOOSMsg,
    msg_type=st.sampled_from("NRU*/QT.WKiC"),
    data_type=st.sampled_from("DSB"),
    key=names, double=st.floats(allow_nan=False), string=st.binary(max_size=300),
    time=st.floats(allow_nan=False), double2=st.floats(allow_nan=False),
    id=st.integers(-2 ** 31, 2 ** 31 - 1), src=names, src_aux=names, community=names,
)


@settings(max_examples=150, deadline=None)
@given(st.lists(messages, min_size=1, max_size=6))
def test_packet_round_trip(msgs):
    pkt = encode_packet(msgs)
    assert decode_packet(pkt) == msgs
    assert encode_packet(decode_packet(pkt)) == pkt


@settings(max_examples=60, deadline=None)
@given(st.lists(st.lists(messages, min_size=1, max_size=3), min_size=1, max_size=5),
       st.lists(st.integers(1, 200), min_size=1, max_size=20))
def test_reader_reassembles_any_split(packets, cuts):
    stream = b"".join(encode_packet(p) for p in packets)
    reader, got, pos = PacketReader(), [], 0
    for cut in cuts * (len(stream) // max(1, sum(cuts)) + 1):
        got += reader.feed(stream[pos:pos + cut])
        pos += cut
        if pos >= len(stream):
            break
    got += reader.feed(stream[pos:])
    assert got == packets and reader.pending == 0


def test_binary_payload_survives_and_text_is_strict():
    (msg,) = decode_packet(encode_packet([MOOSMsg("N", "B", key="X", string=b"\xff\x00\x01")]))
    assert msg.string == b"\xff\x00\x01" and msg.is_binary() and msg.is_string()
    with pytest.raises(UnicodeDecodeError):
        msg.text


def test_truncated_packets_are_rejected_at_every_cut():
    for cut in range(len(PUSHED)):
        with pytest.raises(ProtocolError):
            decode_packet(PUSHED[:cut])


@pytest.mark.parametrize("offset,value,needle", [
    (0, 0, "below"), (0, -100, "below"), (0, 2 ** 30, "exceeds"),  # packet length
    (4, 2, "message 2 of 2"), (4, -1, "declares -1 messages"),  # message count
    (9, 20, "declares length 20"), (9, 1000, "declares length 1000"),  # message length
    (19, -1, "src length -1"), (19, 0x7FFFFFF0, "src length"),  # string lengths
    (78, 5, "string value length 5"),
])
def test_bogus_fields_raise(offset, value, needle):
    bad = bytearray(PUSHED)
    struct.pack_into("<i", bad, offset, value)
    with pytest.raises(ProtocolError, match=needle):
        decode_packet(bytes(bad))


def test_error_keeps_messages_decoded_before_the_fault():
    good = MOOSMsg("N", "S", key="A", string="kept")
    pkt = bytearray(encode_packet([good, good]))
    struct.pack_into("<i", pkt, 4, 3)  # claims 3, holds 2
    with pytest.raises(ProtocolError, match="message 3 of 3") as info:
        decode_packet(bytes(pkt))
    assert info.value.messages == [good, good]


def test_stray_bytes_and_lengths_that_disagree():
    pkt = bytearray(encode_packet([MOOSMsg()]) + b"\0\0")
    struct.pack_into("<i", pkt, 0, len(pkt))
    with pytest.raises(ProtocolError, match="2 stray bytes"):
        decode_packet(bytes(pkt))
    with pytest.raises(ProtocolError, match="declares 63 bytes but 64"):
        decode_packet(encode_packet([MOOSMsg()]) + b"\0")


def test_reader_skips_a_bad_packet_and_keeps_the_good_ones():
    good = encode_packet([MOOSMsg("N", "D", key="A", double=1.0)])
    bad = bytearray(good)
    struct.pack_into("<i", bad, 9 + 10, 99)  # src length beyond the message
    reader = PacketReader()
    with pytest.raises(ProtocolError) as info:
        reader.feed(good + bytes(bad) + good)
    assert len(info.value.packets) == 1
    assert reader.feed(b"") == [decode_packet(good)]


def test_reader_breaks_on_a_bogus_length_and_says_why():
    reader = PacketReader(max_packet=1000)
    with pytest.raises(ProtocolError, match="exceeds the 1000-byte limit"):
        reader.feed(struct.pack("<i", 5000) + b"x" * 20)
    with pytest.raises(ProtocolError, match="earlier error"):
        reader.feed(b"")
    with pytest.raises(ProtocolError, match="below"):
        PacketReader().feed(struct.pack("<i", 4))


def test_empty_packet_and_bad_type_chars_are_refused():
    with pytest.raises(ProtocolError, match="empty"):
        encode_packet([])
    with pytest.raises(ProtocolError, match="msg_type"):
        encode_message(MOOSMsg("NN"))
    with pytest.raises(ProtocolError, match="data_type"):
        encode_message(MOOSMsg("N", "€"))
    # a zero-message packet is well formed on read (the DB decides what to do with it)
    assert decode_packet(struct.pack("<iiB", 9, 0, 0)) == []


def _strict_decode(pkt: bytes):
    """Reference decode: every message through the strict parser, no cached heads."""
    from moos_missions.moos import codec
    (length, count, _), pos, msgs = struct.unpack_from("<iiB", pkt), 9, []
    try:
        for _ in range(count):
            msg, pos, _ = codec._decode_message(pkt, pos, length)
            msgs.append(msg)
    except ProtocolError as exc:
        return msgs, f"message {len(msgs) + 1} of {count}: {exc.reason}"
    if pos != length:
        return msgs, f"{length - pos} stray bytes after the {count} messages of the packet"
    return msgs, None


def _outcome(pkt: bytes, reader=None):
    """(messages, error reason) of decoding one packet, alone or as the next one of a stream."""
    try:
        return (reader.feed(pkt)[0] if reader else decode_packet(pkt)), None
    except ProtocolError as exc:
        return exc.messages, exc.reason


@settings(max_examples=200, deadline=None)
@given(st.lists(messages, min_size=1, max_size=3), st.integers(2, 6), st.data())
def test_cached_heads_decode_as_the_strict_parser(distinct, repeats, data):
    """A packet repeating a few heads (the fast path), then one byte changed anywhere: messages,
    and errors with what was kept, are those of decoding every message the strict way."""
    msgs = [distinct[i % len(distinct)] for i in range(repeats * len(distinct))]
    pkt = bytearray(encode_packet(msgs))
    assert _outcome(bytes(pkt)) == (msgs, None)
    offset = data.draw(st.integers(9, len(pkt) - 1))
    pkt[offset] = data.draw(st.integers(0, 255))
    want, want_reason = _strict_decode(bytes(pkt))
    stream = PacketReader()  # has seen the good packet: its first message takes the fast path too
    stream.feed(encode_packet(msgs))
    for got, reason in (_outcome(bytes(pkt)), _outcome(bytes(pkt), stream)):
        # compared as bytes: a changed byte in a double may make it a NaN, which equals nothing
        assert ([encode_message(m) for m in got], reason) == ([encode_message(m) for m in want],
                                                               want_reason)


def test_a_wrong_tail_behind_a_cached_head_gives_the_strict_error():
    msg = MOOSMsg("N", "S", key="NAV_X", string="abc", src="pub", community="c")
    pkt = bytearray(encode_packet([msg, msg]))
    struct.pack_into("<i", pkt, len(pkt) - 3 - 4, 2)  # the second value claims 2 bytes, not 3
    with pytest.raises(ProtocolError, match="message 2 of 2: string value length 2") as info:
        decode_packet(bytes(pkt))
    assert info.value.messages == [msg]


def test_framing_encoded_messages_is_encode_packet():
    msgs = [MOOSMsg("N", "D", key="A", double=1.0), MOOSMsg("N", "S", key="B", string="x")]
    assert encode_packet_from_encoded([encode_message(m) for m in msgs]) == encode_packet(msgs)
    with pytest.raises(ProtocolError, match="empty"):
        encode_packet_from_encoded([])


def test_long_names_are_decoded_but_never_cached():
    from moos_missions.moos import codec
    before = len(codec._decode_heads)
    long_key = "K" * 300
    msgs = [MOOSMsg("N", "D", key=long_key + str(i), double=float(i)) for i in range(50)]
    assert decode_packet(encode_packet(msgs)) == msgs
    assert len(codec._decode_heads) <= before
    assert all(len(head) <= 256 for head in codec._decode_heads)
    assert len(codec._encode_heads) <= 4096 and len(codec._decode_heads) <= 4096


def test_a_large_packet_in_small_pieces_is_held_then_decoded_with_what_follows():
    big = MOOSMsg("N", "B", key="IMG", string=bytes(range(256)) * 4096)  # 1 MiB
    small = MOOSMsg("N", "D", key="X", double=2.0)
    stream = encode_packet([big]) + encode_packet([small])
    cut = len(stream) - len(encode_packet([small])) // 2  # the small packet is split too
    reader, got = PacketReader(), []
    for pos in range(0, cut, 4096):
        piece = stream[pos:min(pos + 4096, cut)]
        got += reader.feed(bytearray(piece))  # any bytes-like input
        assert reader.pending == (min(pos + 4096, cut) if not got else
                                  min(pos + 4096, cut) - len(encode_packet([big])))
    got += reader.feed(stream[cut:])
    assert got == [[big], [small]] and reader.pending == 0


def test_a_message_shows_its_value_by_type_and_says_whether_it_is_a_double():
    number = MOOSMsg("N", "D", "X", double=2.5, src="a", time=1.0)
    text = MOOSMsg("N", "S", "Y", string=b"hi", double=7.0, src="a", src_aux="x", community="c", time=1.0, id=3)
    assert repr(number) == "MOOSMsg('N'/'D' 'X'=2.5 id=-1 src='a' aux='' community='' t=1.0)"
    assert repr(text) == "MOOSMsg('N'/'S' 'Y'=b'hi' id=3 src='a' aux='x' community='c' t=1.0)"
    assert (number.is_double(), text.is_double(), number.is_string(), text.is_string()) == (True, False, False, True)


def test_the_fast_path_looks_a_head_up_by_the_head_bytes_alone():
    """A cached head that equals the 16 bytes before a message's head plus that head (crafted: the
    end of the previous value, the message's size and id, its head) must not lend its names: the
    fast path keys on the head's own bytes."""
    def msg(src, string, msg_type="N", data_type="S"):
        return MOOSMsg(msg_type, data_type, "K", string=string, time=1.0, id=7, src=src, src_aux="a",
                       community="c")

    second = msg("abc", b"v")
    enc = encode_message(second)
    size_id, head = enc[:8], enc[8:8 + 2 + 4 * 4 + 3 + 1 + 1 + 1]   # type, data type, 4 names
    assert head == b"NS" + b"\x03\x00\x00\x00abc" + b"\x01\x00\x00\x00a" + b"\x01\x00\x00\x00c" + b"\x01\x00\x00\x00K"
    # a head G = X + size/id + head: X = type, data type, a src length swallowing the rest of X,
    # size/id and the second head's own type, data type and src; G's aux/community/key are the head's
    swallowed = 2 + 8 + 2 + 4 + 3
    x = b"NS" + struct.pack("<i", swallowed) + b"zz"
    lure_src = (x[6:] + size_id + head[:2 + 4 + 3]).decode("utf-8", "surrogateescape")
    lure = msg(lure_src, b"")
    assert encode_message(lure)[8:8 + len(x) + 8 + len(head)] == x + size_id + head
    decode_packet(encode_packet([lure]))                       # G is now a cached head
    first = msg("xyz", b"hello" + x)                           # same head length as the second's
    out = decode_packet(encode_packet([first, second]))
    assert [(m.src, m.string) for m in out] == [("xyz", b"hello" + x), ("abc", b"v")]


def test_a_packet_of_exactly_the_limit_is_read_and_one_byte_more_is_not():
    packet = encode_packet([MOOSMsg("N", "S", "K", string=b"v" * 40, time=1.0, src="a")])
    assert decode_packet(packet, max_packet=len(packet))[0].string == b"v" * 40
    with pytest.raises(ProtocolError, match=f"packet length {len(packet)} exceeds the {len(packet) - 1}-byte limit"):
        decode_packet(packet, max_packet=len(packet) - 1)


def test_the_fast_path_refuses_a_string_length_that_disagrees_with_the_message_size():
    # two messages with one head: the second is read by the fast path (head known from the first);
    # its string length field is raised by 56, which the message size no longer holds
    msgs = [MOOSMsg("N", "S", "K", string=b"abcd", time=1.0, src="a") for _ in range(2)]
    good = encode_packet(msgs)
    assert [m.string for m in decode_packet(good)] == [b"abcd", b"abcd"]
    enc = encode_message(msgs[0])
    head_len = len(enc) - 8 - 28 - 4
    n_at = len(good) - len(enc) + 8 + head_len + 24          # the second message's string length
    assert struct.unpack_from("<i", good, n_at) == (4,)
    bad = bytearray(good)
    struct.pack_into("<i", bad, n_at, 4 + 56)
    with pytest.raises(ProtocolError, match="message 2 of 2"):
        decode_packet(bytes(bad))
