"""rpcl.files.write_atomic: a file is written whole or not at all."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import pytest

from rpcl.files import write_atomic


def test_a_write_replaces_the_file_whole(tmp_path):
    path = tmp_path / "out.json"
    write_atomic(path, "old")
    write_atomic(path, b"new bytes")
    assert path.read_bytes() == b"new bytes"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json"]


@pytest.mark.parametrize("data", ["text", b"bytes"])
def test_a_failed_write_keeps_the_earlier_file_and_leaves_no_tmp(tmp_path, monkeypatch, data):
    path = tmp_path / "summary.json"
    path.write_text("earlier")

    def full(self, content, *args, **kwargs):
        Path.open(self, "wb").write(b"par")  # a partial write, then the disk is full
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(Path, "write_text", full)
    monkeypatch.setattr(Path, "write_bytes", full)
    with pytest.raises(OSError, match=r"^cannot write report .*summary\.json: No space left"):
        write_atomic(path, data, what="report")
    assert path.read_text() == "earlier"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]
