"""A pseudo-terminal pair made by the harness for ``serial:pty`` (Linux/POSIX).

The IUT gets the slave's path (``peer_path``, e.g. ``/dev/pts/4``) and opens it like any serial
port. The harness keeps the master (``master_fd``, non-blocking) for its own reads and writes, and
opens the slave once with pyserial, so the line is raw 8-bit with the requested baud rate before
the IUT arrives, and holds it open, so the master never sees a hang-up (EIO) while the IUT
reopens the port. A pty moves bytes at memory speed whatever baud rate is set; the rate is stored
and reported back by ``tcgetattr`` and nothing more.
"""

from __future__ import annotations

import array
import fcntl
import os
import stat
import termios
import tty
from typing import Any

import serial

# Linux asm-generic ioctl TCGETS2: struct termios2, whose c_ispeed / c_ospeed hold any rate.
_TCGETS2 = 0x802C542A

STANDARD_BAUDS = (9600, 115200, 460800, 921600, 1000000, 2000000, 3000000, 4000000)
PROBE_BAUDS = STANDARD_BAUDS + (5000000, 8000000, 10000000, 12000000, 16000000, 25000000, 50000000,
                                100000000, 1000000000, 2147483647)


class PtyPair:
    """Master for the harness, slave path for the IUT. ``close()`` is idempotent."""

    def __init__(self, baud: int = 4000000, **serial_options: Any) -> None:
        self.master_fd, slave_fd = os.openpty()
        try:
            self.peer_path = os.ttyname(slave_fd)
            tty.setraw(slave_fd)  # until pyserial takes over: no echo, no CR/LF translation
            self.slave = serial.Serial(self.peer_path, baud, timeout=0, **serial_options)
        except BaseException:
            os.close(self.master_fd)
            os.close(slave_fd)
            raise
        os.close(slave_fd)  # pyserial's handle keeps the slave open from here
        os.set_blocking(self.master_fd, False)
        self._closed = False

    def line_speed(self) -> int:
        """The baud rate the slave reports now (``termios2.c_ospeed``)."""
        return read_speed(self.slave.fileno())

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self.slave.close()
        finally:
            os.close(self.master_fd)


def is_pty_slave(path: str) -> bool:
    """True if ``path`` (symlinks followed) is the slave end of a Unix98 pseudo-terminal (Linux
    character devices of majors 136..143): not a real serial line. False if it cannot be seen."""
    try:
        st = os.stat(path)
    except OSError:
        return False
    return stat.S_ISCHR(st.st_mode) and 136 <= os.major(st.st_rdev) <= 143


def read_speed(fd: int) -> int:
    """The output baud rate of tty ``fd`` as the kernel stores it (any rate, via TCGETS2)."""
    buf = array.array("I", [0] * 11)
    fcntl.ioctl(fd, _TCGETS2, buf)
    return int(buf[10])


def probe_pty_baud(candidates: tuple[int, ...] = PROBE_BAUDS) -> dict[str, Any]:
    """Which rates a pty accepts: pyserial sets each on a fresh pty slave and it is read back.

    Returns ``{"accepted": [...], "rejected": {rate: reason}, "highest": rate,
    "highest_standard": rate}`` (standard: a B* constant of termios)."""
    accepted: list[int] = []
    rejected: dict[int, str] = {}
    for baud in candidates:
        try:
            pair = PtyPair(baud)
        except (serial.SerialException, OSError, ValueError) as exc:
            rejected[baud] = str(exc)
            continue
        try:
            got = pair.line_speed()
        finally:
            pair.close()
        if got == baud:
            accepted.append(baud)
        else:
            rejected[baud] = f"read back as {got}"
    std = [b for b in accepted if hasattr(termios, f"B{b}")]
    return {"accepted": accepted, "rejected": rejected, "highest": max(accepted, default=0),
            "highest_standard": max(std, default=0)}
