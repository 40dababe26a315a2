"""Files written whole (quad_mj._atomic): a reader sees the old file or the new one, and a failed
write leaves the old one and no temporary behind."""

from __future__ import annotations

import errno
from pathlib import Path

import pytest

from quad_mj._atomic import write_bytes, write_with


@pytest.mark.parametrize("durable", [True, False])
def test_a_file_is_replaced_whole_and_its_folders_made(tmp_path: Path, durable: bool) -> None:
    p = tmp_path / "a" / "b" / "f.bin"
    write_bytes(p, b"old", durable=durable)
    write_bytes(p, b"new", durable=durable)
    assert p.read_bytes() == b"new"
    assert sorted(x.name for x in p.parent.iterdir()) == ["f.bin"]


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path: Path) -> None:
    p = tmp_path / "f.txt"
    p.write_text("old")

    def half(f) -> None:
        f.write(b"half of it")
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(OSError) as e:
        write_with(p, half)
    assert e.value.filename == str(p) and e.value.errno == errno.ENOSPC  # the disk's error names the file
    assert p.read_text() == "old"
    assert [x.name for x in tmp_path.iterdir()] == ["f.txt"]
    with pytest.raises(KeyboardInterrupt):  # interrupted mid-write: the same
        write_with(p, lambda f: (_ for _ in ()).throw(KeyboardInterrupt()))
    assert p.read_text() == "old" and [x.name for x in tmp_path.iterdir()] == ["f.txt"]
