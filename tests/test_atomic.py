"""Atomic writes (``siloflow.atomic``): the final name holds the old file or the complete new one,
never a part, and no temporary file is left behind."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from siloflow.atomic import atomic_path, copy_file, write_text


def _leftovers(d: Path) -> list[str]:
    return sorted(p.name for p in d.iterdir() if p.name.startswith("."))


def test_write_replaces_the_file_and_leaves_no_temporary(tmp_path: Path) -> None:
    out = tmp_path / "sub" / "fits.json"
    write_text(out, "old\n")
    write_text(out, "new\n")
    assert out.read_text() == "new\n"
    assert _leftovers(out.parent) == []


def test_a_failed_write_keeps_the_old_file(tmp_path: Path) -> None:
    out = tmp_path / "table.parquet"
    write_text(out, "complete")
    with pytest.raises(RuntimeError, match="crash"):
        with atomic_path(out) as tmp:
            tmp.write_text("half a ta")
            raise RuntimeError("crash while writing")
    assert out.read_text() == "complete"
    assert _leftovers(tmp_path) == []


def test_the_temporary_keeps_the_suffix_and_lies_beside_the_target(tmp_path: Path) -> None:
    # Libraries that infer the format from the name (matplotlib's savefig) must see ".png".
    with atomic_path(tmp_path / "w_of_R.png") as tmp:
        assert tmp.suffix == ".png"
        assert tmp.parent == tmp_path
        assert tmp.name.startswith(".")
        tmp.write_bytes(b"x")
    assert (tmp_path / "w_of_R.png").read_bytes() == b"x"


def test_permissions_are_those_of_a_plainly_created_file(tmp_path: Path) -> None:
    plain = tmp_path / "plain.txt"
    plain.write_text("x")
    out = tmp_path / "atomic.txt"
    write_text(out, "x")
    copy_file(out, tmp_path / "copied.txt")
    mode = stat.S_IMODE(os.stat(plain).st_mode)
    assert stat.S_IMODE(os.stat(out).st_mode) == mode
    assert stat.S_IMODE(os.stat(tmp_path / "copied.txt").st_mode) == mode
