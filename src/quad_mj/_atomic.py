"""Files written whole: a temporary beside the target, renamed onto it (numpy-free, importable first).

A reader finds the old file or the new one, never part of one. ``durable`` also flushes the data to
the disk before the rename (results: log.npz, metrics.json); the compile cache's files skip it (a
lost one is compiled again). On any failure the temporary is removed and the target left as it was.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Callable
from pathlib import Path
from typing import IO

__all__ = ["write_with", "write_bytes"]


def write_with(path: str | os.PathLike[str], write: Callable[[IO[bytes]], None], *, durable: bool = True) -> None:
    """Call ``write(f)`` on a new temporary file next to ``path`` (its parent folders made), fsync it
    when ``durable``, then :func:`os.replace` it onto ``path``.

    Raises:
      OSError: the folder or the file could not be written (naming ``path`` when the OS named none:
        a write or fsync failing on a full disk).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.parent / f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"
    try:
        with open(tmp, "xb") as f:
            write(f)
            if durable:
                f.flush()
                os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as e:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(e, OSError) and e.filename is None:
            raise OSError(e.errno, e.strerror or str(e), str(path)) from None
        raise


def write_bytes(path: str | os.PathLike[str], data: bytes, *, durable: bool = True) -> None:
    """Write ``data`` to ``path`` whole (see :func:`write_with`)."""
    write_with(path, lambda f: f.write(data), durable=durable)
