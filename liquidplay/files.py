"""Reading small files that a stranger may have put in place: never block, never read too much.

A level, a solution or a progress file might be a FIFO (opening it for reading blocks until a
writer comes), a device (/dev/zero behind a symlink streams forever), a folder or a file of
gigabytes. ``read_small_file`` opens without blocking, checks with ``fstat`` that it is a regular
file no larger than the limit, and only then reads (at most limit + 1 bytes: it may grow).
"""

from __future__ import annotations

import os
import stat

__all__ = ["FileRefused", "read_small_file"]


class FileRefused(OSError):
    """The file is there but is not read: ``reason`` says why (not a regular file, too large)."""

    def __init__(self, path, reason: str) -> None:
        super().__init__(reason)
        self.path = str(path)
        self.reason = reason
        self.strerror = reason


def read_small_file(path, limit: int, follow_symlinks: bool = True) -> bytes:
    """The bytes of the regular file at ``path``; FileRefused when it is not a regular file or
    has more than ``limit`` bytes, OSError when it cannot be opened or read.

    ``follow_symlinks=False`` refuses a symlink as the last component (OSError, where the
    platform has ``O_NOFOLLOW``): for a path already resolved and checked, which must not be
    swapped for a link between the check and the read."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    if not follow_symlinks:
        flags |= getattr(os, "O_NOFOLLOW", 0)
    fd = os.open(path, flags)
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise FileRefused(path, "not a regular file (a FIFO, device or folder is not read)")
        if info.st_size > limit:
            raise FileRefused(path, f"{info.st_size} bytes, over the limit of {limit}")
        with os.fdopen(fd, "rb") as handle:
            fd = -1
            raw = handle.read(limit + 1)
    finally:
        if fd >= 0:
            os.close(fd)
    if len(raw) > limit:
        raise FileRefused(path, f"over the limit of {limit} bytes")
    return raw
