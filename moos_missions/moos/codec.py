"""MOOS v10 wire format: the protocol banner, CMOOSMsg and CMOOSCommPkt (moos_protocol.md §1.2, §2).

Everything is little-endian. A packet is ``int32 total length (incl. 9-byte header), int32 message
count, 1 byte compression flag (always 0, ignored on read)`` followed by the messages. Unlike the
C++ reader, which trusts every length field, decoding here is strict: every length is checked against
the bytes actually present, so a bogus packet raises :class:`ProtocolError` instead of driving an
allocation or a crash. The error keeps whatever was decoded before the fault, so good data is never
lost with the bad.
"""
import struct
from typing import List, Optional, Sequence, Union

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


def _char(value: str, field: str) -> bytes:
    raw = _CHAR_BYTES.get(value) if isinstance(value, str) else None
    if raw is None:
        raise ProtocolError(f"{field} must be a single byte-sized character, got {value!r}")
    return raw


def encode_message(msg: MOOSMsg) -> bytes:
    """Serialise one message exactly as CMOOSMsg::Serialize does."""
    src = msg.src.encode("utf-8", "surrogateescape")
    aux = msg.src_aux.encode("utf-8", "surrogateescape")
    com = msg.community.encode("utf-8", "surrogateescape")
    key = msg.key.encode("utf-8", "surrogateescape")
    value = msg.string
    size = MESSAGE_OVERHEAD + len(src) + len(aux) + len(com) + len(key) + len(value)
    mt = _CHAR_BYTES.get(msg.msg_type) or _char(msg.msg_type, "msg_type")
    dt = _CHAR_BYTES.get(msg.data_type) or _char(msg.data_type, "data_type")
    return b"".join((
        _MSG_HEAD.pack(size, msg.id, mt, dt, len(src)),
        src, _INT.pack(len(aux)), aux, _INT.pack(len(com)), com, _INT.pack(len(key)), key,
        _TAIL.pack(msg.time, msg.double, msg.double2, len(value)), value,
    ))


def encode_packet(msgs: Sequence[MOOSMsg]) -> bytes:
    """Frame messages into one packet. An empty packet is refused: no MOOS peer may send one (§2.2)."""
    if not msgs:
        raise ProtocolError("refusing to encode an empty packet")
    body = b"".join(encode_message(m) for m in msgs)
    return _PKT_HEADER.pack(HEADER_SIZE + len(body), len(msgs), 0) + body


def _decode_message(buf: bytes, pos: int, end: int) -> tuple:
    """Decode the message at ``pos`` of ``buf`` (bytes); return it and the offset after it.

    Written out flat, without helper calls: this is the hot path of every reader.
    """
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
    p += 28
    if n < 0 or p + n != stop:
        raise ProtocolError(f"string value length {n} does not fit the declared message length "
                            f"{size} at byte {pos}")
    msg = _new_msg(MOOSMsg)
    msg.msg_type = chr(msg_type[0])
    msg.data_type = chr(data_type[0])
    msg.id = msg_id
    msg.src = src.decode("utf-8", "surrogateescape")
    msg.src_aux = aux.decode("utf-8", "surrogateescape")
    msg.community = com.decode("utf-8", "surrogateescape")
    msg.key = key.decode("utf-8", "surrogateescape")
    msg.time = t
    msg.double = d
    msg.double2 = d2
    msg.string = buf[p:stop]
    return msg, stop


def _decode_body(buf: bytes, start: int, end: int) -> List[MOOSMsg]:
    """Decode the packet occupying ``buf[start:end]`` whose header length was already checked."""
    _, count, _ = _PKT_HEADER.unpack_from(buf, start)
    if count < 0:
        raise ProtocolError(f"packet declares {count} messages")
    msgs: List[MOOSMsg] = []
    pos = start + HEADER_SIZE
    try:
        for _ in range(count):
            msg, pos = _decode_message(buf, pos, end)
            msgs.append(msg)
    except ProtocolError as exc:
        raise ProtocolError(f"message {len(msgs) + 1} of {count}: {exc.reason}", msgs) from None
    if pos != end:
        raise ProtocolError(f"{end - pos} stray bytes after the {count} messages of the packet", msgs)
    return msgs


def _check_length(length: int, max_packet: int) -> None:
    if length < HEADER_SIZE:
        raise ProtocolError(f"packet length {length} is below the {HEADER_SIZE}-byte header")
    if length > max_packet:
        raise ProtocolError(f"packet length {length} exceeds the {max_packet}-byte limit")


def decode_packet(buf: bytes, max_packet: int = DEFAULT_MAX_PACKET) -> List[MOOSMsg]:
    """Decode exactly one whole packet; every length must agree with the bytes present."""
    if len(buf) < HEADER_SIZE:
        raise ProtocolError(f"packet truncated: {len(buf)} bytes, header needs {HEADER_SIZE}")
    (length,) = _INT.unpack_from(buf, 0)
    _check_length(length, max_packet)
    if length != len(buf):
        raise ProtocolError(f"packet declares {length} bytes but {len(buf)} were given")
    return _decode_body(buf, 0, length)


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

    @property
    def broken(self) -> Optional[str]:
        """Why the stream can no longer be framed, or None while it is healthy."""
        return self._broken

    @property
    def pending(self) -> int:
        """Bytes received but not yet part of a complete packet."""
        return len(self._buf)

    def feed(self, data: bytes) -> List[List[MOOSMsg]]:
        """Add bytes; return the packets completed by them (each a list of messages)."""
        if self._broken:
            raise ProtocolError(f"stream unusable after an earlier error: {self._broken}")
        buf = self._buf
        buf += data
        packets: List[List[MOOSMsg]] = []
        pos = 0
        try:
            while len(buf) - pos >= 4:
                (length,) = _INT.unpack_from(buf, pos)
                try:
                    _check_length(length, self.max_packet)
                except ProtocolError as exc:
                    self._broken = exc.reason
                    raise
                if len(buf) - pos < length:
                    break
                start, pos = pos, pos + length
                packets.append(_decode_body(bytes(buf[start:pos]), 0, length))
        except ProtocolError as exc:
            exc.packets = packets
            raise
        finally:
            del buf[:pos]
        return packets
