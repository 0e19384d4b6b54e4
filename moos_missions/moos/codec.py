"""MOOS v10 wire format: the protocol banner, CMOOSMsg and CMOOSCommPkt (moos_protocol.md §1.2, §2).

Everything is little-endian. A packet is ``int32 total length (incl. 9-byte header), int32 message
count, 1 byte compression flag (always 0, ignored on read)`` followed by the messages. Unlike the
C++ reader, which trusts every length field, decoding here is strict: every length is checked against
the bytes actually present, so a bogus packet raises :class:`ProtocolError` instead of driving an
allocation or a crash. The error keeps whatever was decoded before the fault, so good data is never
lost with the bad.
"""
import struct
from typing import Dict, List, Optional, Sequence, Tuple, Union

BANNER = b"ELKS CAN'T DANCE 2/8/10".ljust(32, b"\0")
HEADER_SIZE = 9
MESSAGE_OVERHEAD = 54  # 2 ints, 2 chars, 5 length prefixes, 3 doubles
DEFAULT_MAX_PACKET = 64 * 2 ** 20  # MOOS binary payloads of several MB are legitimate

# message types (§3.1)
NOTIFY = "N"
REGISTER = "R"
UNREGISTER = "U"
WILDCARD_REGISTER = "*"
WILDCARD_UNREGISTER = "/"
SERVER_REQUEST = "Q"
TIMING = "T"
NULL = "."
WELCOME = "W"
POISON = "K"
DATA = "i"
COMMAND = "C"
# data types
DOUBLE = "D"
STRING = "S"
BINARY = "B"

SERVER_REQUEST_ID = -2
ASYNC_KEY = "asynchronous"
TIMING_KEY = "_async_timing"

_INT = struct.Struct("<i")
_PKT_HEADER = struct.Struct("<iiB")
_MSG_HEAD = struct.Struct("<iicci")  # length, id, type, data type, len(src)
_TAIL = struct.Struct("<dddi")  # time, double, double2, len(string)
_new_msg = object.__new__


class ProtocolError(ValueError):
    """Bytes that are not valid MOOS wire data.

    ``messages`` holds the messages of the faulty packet that decoded cleanly before the fault;
    ``packets`` (set by :class:`PacketReader`) the whole packets completed earlier in the same feed.
    """

    def __init__(self, reason: str, messages: Optional[List["MOOSMsg"]] = None,
                 packets: Optional[List[List["MOOSMsg"]]] = None) -> None:
        super().__init__(reason)
        self.reason = reason
        self.messages = messages if messages is not None else []
        self.packets = packets if packets is not None else []


class MOOSMsg:
    """One CMOOSMsg. Defaults are those of a default-constructed C++ message (NULL, all -1, empty).

    ``string`` is the raw bytes of the string/binary slot, so binary payloads survive intact;
    a ``str`` given to the constructor is UTF-8 encoded.
    """

    __slots__ = ("msg_type", "data_type", "id", "src", "src_aux", "community", "key",
                 "time", "double", "double2", "string")

    def __init__(self, msg_type: str = NULL, data_type: str = DOUBLE, key: str = "",
                 double: float = -1.0, string: Union[bytes, str] = b"", time: float = -1.0,
                 double2: float = -1.0, id: int = -1, src: str = "", src_aux: str = "",
                 community: str = "") -> None:
        self.msg_type = msg_type
        self.data_type = data_type
        self.id = id
        self.src = src
        self.src_aux = src_aux
        self.community = community
        self.key = key
        self.time = time
        self.double = double
        self.double2 = double2
        self.string = string.encode("utf-8") if isinstance(string, str) else bytes(string)

    @property
    def text(self) -> str:
        """The string slot decoded as UTF-8, strictly (as pymoos' ``string()`` does)."""
        return self.string.decode("utf-8")

    def is_double(self) -> bool:
        return self.data_type == DOUBLE

    def is_string(self) -> bool:
        """True for strings and binary strings, as in MOOS."""
        return self.data_type in (STRING, BINARY)

    def is_binary(self) -> bool:
        return self.data_type == BINARY

    def _fields(self) -> tuple:
        return tuple(getattr(self, name) for name in self.__slots__)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, MOOSMsg):
            return NotImplemented
        return self._fields() == other._fields()

    def __repr__(self) -> str:
        value = self.double if self.data_type == DOUBLE else self.string
        return (f"MOOSMsg({self.msg_type!r}/{self.data_type!r} {self.key!r}={value!r} id={self.id} "
                f"src={self.src!r} aux={self.src_aux!r} community={self.community!r} t={self.time!r})")


_CHAR_BYTES = {chr(i): bytes([i]) for i in range(256)}

# Encoded and decoded heads (type chars and the four strings) are cached: a stream repeats the same
# few (source, aux, community, key) over and over. Bounded in entries and in head size, so that
# hostile names cannot grow the caches past ~2 MB.
_HEAD_CACHE_ENTRIES = 4096
_HEAD_CACHE_BYTES = 256
_SIZE_ID = struct.Struct("<ii")
_encode_heads: Dict[tuple, tuple] = {}
_decode_heads: Dict[bytes, tuple] = {}


def _char(value: str, field: str) -> bytes:
    raw = _CHAR_BYTES.get(value) if isinstance(value, str) else None
    if raw is None:
        raise ProtocolError(f"{field} must be a single byte-sized character, got {value!r}")
    return raw


def _encode_head(ident: tuple) -> tuple:
    """(Struct packing size, id, head, 3 doubles and the value length; head; fixed size) for
    ``ident`` = (msg_type, data_type, src, src_aux, community, key), checked and cached."""
    msg_type, data_type, *names = ident
    parts = [_char(msg_type, "msg_type"), _char(data_type, "data_type")]
    for name in names:
        raw = name.encode("utf-8", "surrogateescape")
        parts += (_INT.pack(len(raw)), raw)
    head = b"".join(parts)
    entry = (struct.Struct(f"<ii{len(head)}sdddi"), head, MESSAGE_OVERHEAD - 18 + len(head))
    if len(head) <= _HEAD_CACHE_BYTES:
        if len(_encode_heads) >= _HEAD_CACHE_ENTRIES:
            _encode_heads.clear()
        _encode_heads[ident] = entry
    return entry


def encode_message(msg: MOOSMsg) -> bytes:
    """Serialise one message exactly as CMOOSMsg::Serialize does."""
    ident = (msg.msg_type, msg.data_type, msg.src, msg.src_aux, msg.community, msg.key)
    packer, head, fixed = _encode_heads.get(ident) or _encode_head(ident)
    value = msg.string
    n = len(value)
    return packer.pack(fixed + n, msg.id, head, msg.time, msg.double, msg.double2, n) + value


def encode_packet_from_encoded(parts: Sequence[bytes]) -> bytes:
    """Frame already-encoded messages into one packet; none is refused (no peer may send one)."""
    if not parts:
        raise ProtocolError("refusing to encode an empty packet")
    body = b"".join(parts)
    return _PKT_HEADER.pack(HEADER_SIZE + len(body), len(parts), 0) + body


def encode_packet(msgs: Sequence[MOOSMsg]) -> bytes:
    """Frame messages into one packet. An empty packet is refused: no MOOS peer may send one (§2.2)."""
    return encode_packet_from_encoded([encode_message(m) for m in msgs])


def _decode_message(buf: bytes, pos: int, end: int) -> tuple:
    """Decode the message at ``pos`` of ``buf`` (bytes), checking every length; return it, the
    offset after it and the length of its head, whose fields are cached for the fast path."""
    if pos + MESSAGE_OVERHEAD > end:
        raise ProtocolError(f"message at byte {pos} truncated: {end - pos} bytes left, need at least "
                            f"{MESSAGE_OVERHEAD}")
    size, msg_id, msg_type, data_type, n = _MSG_HEAD.unpack_from(buf, pos)
    stop = pos + size
    if size < MESSAGE_OVERHEAD or stop > end:
        raise ProtocolError(f"message at byte {pos} declares length {size}, but {end - pos} bytes "
                            f"are left (minimum {MESSAGE_OVERHEAD})")
    # four strings (int32 length, bytes), unrolled: each length must fit before the next field
    p = pos + 14
    if n < 0 or p + n + 4 > stop:
        raise ProtocolError(f"src length {n} does not fit in the message at byte {pos}")
    src = buf[p:p + n]
    p += n
    (n,) = _INT.unpack_from(buf, p)
    p += 4
    if n < 0 or p + n + 4 > stop:
        raise ProtocolError(f"src_aux length {n} does not fit in the message at byte {pos}")
    aux = buf[p:p + n]
    p += n
    (n,) = _INT.unpack_from(buf, p)
    p += 4
    if n < 0 or p + n + 4 > stop:
        raise ProtocolError(f"community length {n} does not fit in the message at byte {pos}")
    com = buf[p:p + n]
    p += n
    (n,) = _INT.unpack_from(buf, p)
    p += 4
    if n < 0 or p + n > stop:
        raise ProtocolError(f"key length {n} does not fit in the message at byte {pos}")
    key = buf[p:p + n]
    p += n
    if p + 28 > stop:
        raise ProtocolError(f"message at byte {pos} truncated in its doubles")
    t, d, d2, n = _TAIL.unpack_from(buf, p)
    if n < 0 or p + 28 + n != stop:
        raise ProtocolError(f"string value length {n} does not fit the declared message length "
                            f"{size} at byte {pos}")
    fields = (chr(msg_type[0]), chr(data_type[0]), src.decode("utf-8", "surrogateescape"),
              aux.decode("utf-8", "surrogateescape"), com.decode("utf-8", "surrogateescape"),
              key.decode("utf-8", "surrogateescape"))
    head_len = p - pos - 8
    if head_len <= _HEAD_CACHE_BYTES:
        if len(_decode_heads) >= _HEAD_CACHE_ENTRIES:
            _decode_heads.clear()
        _decode_heads[buf[pos + 8:p]] = fields
    msg = _new_msg(MOOSMsg)
    msg.msg_type, msg.data_type, msg.src, msg.src_aux, msg.community, msg.key = fields
    msg.id = msg_id
    msg.time = t
    msg.double = d
    msg.double2 = d2
    msg.string = buf[p + 28:stop]
    return msg, stop, head_len


def _decode_body(buf: bytes, start: int, end: int,
                 head_len: int = -1) -> Tuple[List[MOOSMsg], int]:
    """Decode the packet occupying ``buf[start:end]`` whose header length was already checked;
    return its messages and the head length of the last one, the hint for the next packet.

    The hot path of every reader. Fast path: when the ``head_len`` bytes where a head would stand
    (the previous message's length) are a head already decoded, only size, id and the tail are
    unpacked. Those bytes parse exactly as they did the first time, so every check of the strict
    path still holds as long as the tail fits; anything else goes the strict way.
    """
    _, count, _ = _PKT_HEADER.unpack_from(buf, start)
    if count < 0:
        raise ProtocolError(f"packet declares {count} messages")
    msgs: List[MOOSMsg] = []
    append = msgs.append
    heads = _decode_heads
    pos = start + HEADER_SIZE
    try:
        for _ in range(count):
            if head_len >= 0 and pos + MESSAGE_OVERHEAD <= end:
                size, msg_id = _SIZE_ID.unpack_from(buf, pos)
                stop = pos + size
                p = pos + 8 + head_len
                fields = heads.get(buf[pos + 8:p]) if p + 28 <= stop <= end else None
                if fields is not None:
                    t, d, d2, n = _TAIL.unpack_from(buf, p)
                    if n >= 0 and p + 28 + n == stop:
                        msg = _new_msg(MOOSMsg)
                        msg.msg_type, msg.data_type, msg.src, msg.src_aux, msg.community, \
                            msg.key = fields
                        msg.id = msg_id
                        msg.time = t
                        msg.double = d
                        msg.double2 = d2
                        msg.string = buf[p + 28:stop]
                        append(msg)
                        pos = stop
                        continue
            msg, pos, head_len = _decode_message(buf, pos, end)
            append(msg)
    except ProtocolError as exc:
        raise ProtocolError(f"message {len(msgs) + 1} of {count}: {exc.reason}", msgs) from None
    if pos != end:
        raise ProtocolError(f"{end - pos} stray bytes after the {count} messages of the packet", msgs)
    return msgs, head_len


def _check_length(length: int, max_packet: int) -> None:
    if length < HEADER_SIZE:
        raise ProtocolError(f"packet length {length} is below the {HEADER_SIZE}-byte header")
    if length > max_packet:
        raise ProtocolError(f"packet length {length} exceeds the {max_packet}-byte limit")


def decode_packet(buf: bytes, max_packet: int = DEFAULT_MAX_PACKET) -> List[MOOSMsg]:
    """Decode exactly one whole packet; every length must agree with the bytes present."""
    if len(buf) < HEADER_SIZE:
        raise ProtocolError(f"packet truncated: {len(buf)} bytes, header needs {HEADER_SIZE}")
    buf = bytes(buf)  # a bytearray would give bytearray values and unhashable head keys
    (length,) = _INT.unpack_from(buf, 0)
    _check_length(length, max_packet)
    if length != len(buf):
        raise ProtocolError(f"packet declares {length} bytes but {len(buf)} were given")
    return _decode_body(buf, 0, length)[0]


class PacketReader:
    """Incremental packet framing for a byte stream: feed it whatever recv() returned.

    A bad length field (below 9 or above ``max_packet``) means the stream can no longer be framed:
    the reader raises and stays broken. A well-framed packet with bad content is skipped, its error
    raised (carrying the good packets and messages before it), and the next ``feed`` carries on.
    """

    def __init__(self, max_packet: int = DEFAULT_MAX_PACKET) -> None:
        self.max_packet = max_packet
        self._buf = bytearray()
        self._broken: Optional[str] = None
        self._head_len = -1  # a stream repeats its heads: the last one's length is the hint

    @property
    def broken(self) -> Optional[str]:
        """Why the stream can no longer be framed, or None while it is healthy."""
        return self._broken

    @property
    def pending(self) -> int:
        """Bytes received but not yet part of a complete packet."""
        return len(self._buf)

    def feed(self, data: bytes) -> List[List[MOOSMsg]]:
        """Add bytes; return the packets completed by them (each a list of messages).

        Packets are decoded in place from the bytes given; only a packet cut across feeds is
        copied, once, when it completes (a large packet arriving in many pieces is not copied
        over and over).
        """
        if self._broken:
            raise ProtocolError(f"stream unusable after an earlier error: {self._broken}")
        buf = self._buf
        if buf:
            buf += data
            if len(buf) < 4:
                return []
            (length,) = _INT.unpack_from(buf, 0)
            if HEADER_SIZE <= length <= self.max_packet and len(buf) < length:
                return []  # still incomplete
            data = bytes(buf)
            buf.clear()
        elif not isinstance(data, bytes):
            data = bytes(data)  # decoded names are cached by their bytes, which must hash
        packets: List[List[MOOSMsg]] = []
        pos = 0
        end = len(data)
        try:
            while end - pos >= 4:
                (length,) = _INT.unpack_from(data, pos)
                try:
                    _check_length(length, self.max_packet)
                except ProtocolError as exc:
                    self._broken = exc.reason
                    raise
                if end - pos < length:
                    break
                start, pos = pos, pos + length
                msgs, self._head_len = _decode_body(data, start, pos, self._head_len)
                packets.append(msgs)
        except ProtocolError as exc:
            exc.packets = packets
            raise
        finally:
            if pos < end:
                buf += memoryview(data)[pos:]
        return packets
