"""Atomic file writes for every file the Python package produces.

Each output is written to a temporary file in its own folder (a dot name, the same suffix, so a
library that infers the format from the name still does), flushed, and renamed onto its name
(``os.replace``, atomic on POSIX and Windows within one file system). A crash or an exception
therefore never leaves a half-written table or figure under the final name: either the old file
or the new one is there. The temporary name carries the process id and a random token, so that
two writers of one path never share it. The Rust side writes its files the same way.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
from collections.abc import Iterator
from pathlib import Path

from ._typing import PathLike

__all__ = ["atomic_path", "copy_file", "write_bytes", "write_text"]


@contextlib.contextmanager
def atomic_path(path: PathLike) -> Iterator[Path]:
    """Yields a temporary path beside ``path`` to write to; renames it onto ``path`` when the block
    completes, and removes it when the block raises. The folder is created if missing."""
    final = Path(path)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = final.with_name(f".{final.stem}.{os.getpid()}-{secrets.token_hex(4)}.tmp{final.suffix}")
    try:
        yield tmp
        os.replace(tmp, final)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def write_bytes(path: PathLike, data: bytes) -> None:
    """Writes ``data`` to ``path`` atomically, synced to disk before the rename (a file another
    process reads to decide what to do, such as a sweep's task record, is never seen empty)."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())


def write_text(path: PathLike, text: str) -> None:
    """Writes ``text`` (UTF-8) to ``path`` atomically."""
    write_bytes(path, text.encode("utf-8"))


def copy_file(src: PathLike, dst: PathLike) -> None:
    """Copies ``src`` to ``dst`` atomically."""
    with atomic_path(dst) as tmp:
        shutil.copyfile(src, tmp)
