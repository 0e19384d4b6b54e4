"""Run a command in a private network namespace whose only interface is loopback.

Every real MOOS app joins the UDP multicast "suicide" channel 224.1.1.3:4000 and a simulated game
opens the conventional ports (9000, 9300, 9011...): in a namespace of its own (``unshare -n``; as
non-root ``unshare -rn``, where user namespaces are allowed) neither meets any other game on the
machine and no packet leaves it. The command brings ``lo`` up itself (:func:`loopback_up`, an ioctl:
no ``ip`` binary needed) when it sees ``SPLASH_NETNS=1``.
"""
import fcntl
import os
import shutil
import socket
import struct
from typing import List, Sequence

MARK = "SPLASH_NETNS"
_SIOCGIFFLAGS, _SIOCSIFFLAGS, _IFF_UP = 0x8913, 0x8914, 0x1


class NetnsError(RuntimeError):
    """No private network namespace here; says why."""


def inside() -> bool:
    """True in a namespace this module made (the child of :func:`wrap`)."""
    return os.environ.get(MARK) == "1"


def loopback_up() -> None:
    """Bring ``lo`` up (a fresh namespace has it down); a no-op when it already is."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        request = struct.pack("16sH14s", b"lo", 0, b"")
        flags = struct.unpack("16sH", fcntl.ioctl(s, _SIOCGIFFLAGS, request)[:18])[1]
        if not flags & _IFF_UP:
            fcntl.ioctl(s, _SIOCSIFFLAGS, struct.pack("16sH14s", b"lo", flags | _IFF_UP, b""))


def wrap(argv: Sequence[str]) -> List[str]:
    """``argv`` run by ``unshare`` in a new network namespace (set ``SPLASH_NETNS=1`` in its env)."""
    unshare = shutil.which("unshare")
    if unshare is None:
        raise NetnsError("--netns: no `unshare` on PATH (util-linux), so no private network namespace")
    flags = ["-n"] if os.geteuid() == 0 else ["-r", "-n"]
    return [unshare] + flags + ["--"] + list(argv)


def environment() -> dict:
    env = dict(os.environ)
    env[MARK] = "1"
    return env
