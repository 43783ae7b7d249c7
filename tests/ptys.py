"""A raw pseudo-terminal for the serial tests: a port that a driver opens like a real USB-serial one."""

from __future__ import annotations

import os
import tty
from contextlib import contextmanager


@contextmanager
def raw_pty():
    """(master fd, the slave's port name) of a pty in raw mode; both ends are closed afterwards."""
    master, slave = os.openpty()
    tty.setraw(slave)
    try:
        yield master, os.ttyname(slave)
    finally:
        os.close(master)
        os.close(slave)
