"""Output folders are checked before any work: a file in the way, no write permission, a full disk."""
from __future__ import annotations

import os
from collections import namedtuple
from pathlib import Path

import pytest

from ompl_lqr import output_dir
from ompl_lqr.errors import OutputError


def test_a_new_folder_is_accepted_and_not_created(tmp_path):
    target = tmp_path / "a" / "b"
    assert output_dir.check_output_dir(target) == target
    assert not (tmp_path / "a").exists()
    assert list(tmp_path.iterdir()) == []             # the probe file is gone


def test_an_existing_folder_is_accepted(tmp_path):
    assert output_dir.check_output_dir(tmp_path) == tmp_path


def test_a_file_in_the_way(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputError, match="is an existing file") as err:
        output_dir.check_output_dir(tmp_path / "f")
    assert err.value.field == "--out"
    with pytest.raises(OutputError, match="is a file, so the folder cannot be created"):
        output_dir.check_output_dir(tmp_path / "f" / "sub", field="out_dir")


def test_a_folder_without_write_permission(tmp_path):
    if os.geteuid() == 0:
        folder = Path("/sys")   # root writes through permission bits; sysfs refuses new files
        try:
            (folder / ".probe").write_text("x")
            pytest.skip("running as root and /sys is writable here: no unwritable folder to test with")
        except OSError:
            pass
    else:
        folder = tmp_path / "ro"
        folder.mkdir()
        folder.chmod(0o555)
    with pytest.raises(OutputError, match="cannot write in"):
        output_dir.check_output_dir(folder / "out")


def test_a_full_disk(tmp_path, monkeypatch):
    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(output_dir.shutil, "disk_usage", lambda p: usage(10**9, 10**9 - 1000, 1000))
    with pytest.raises(OutputError, match="MiB free"):
        output_dir.check_output_dir(tmp_path / "out")
