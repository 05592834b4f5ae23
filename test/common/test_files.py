"""Files written whole or not at all (common/files.py): on a full disk the old file stays (or
none appears, never an empty one) and no temporary is left; ct_controller's metrics file is
written that way."""

import errno
import os
import shutil
import stat
import subprocess
import sys

import pytest

from wmr_controller.common import files
from wmr_controller.common.files import write_text_atomically


def test_a_file_is_replaced_whole_with_the_mode_of_a_new_file(tmp_path):
    path = tmp_path / "out" / "metrics.json"  # its folder is made
    write_text_atomically(path, "first\n")
    write_text_atomically(path, "second\n")
    assert path.read_text() == "second\n" and os.listdir(path.parent) == ["metrics.json"]
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path, monkeypatch):
    path = tmp_path / "metrics.json"
    path.write_text("old\n")

    def full(_fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(files.os, "fsync", full)
    with pytest.raises(OSError, match="No space left"):
        write_text_atomically(path, "new\n" * 1000)
    assert path.read_text() == "old\n" and os.listdir(tmp_path) == ["metrics.json"]


FULL_DISK = """
import os, sys
from wmr_controller.common.files import write_text_atomically
folder = sys.argv[1]
with open(os.path.join(folder, "filler"), "wb") as f:  # the disk full
    try:
        f.write(b"x" * 1_000_000)
    except OSError:
        pass
try:
    write_text_atomically(os.path.join(folder, "metrics.json"), "{}" * 100_000)
except OSError as exc:
    print("refused:", exc.strerror)
print(sorted(os.listdir(folder)))
"""


@pytest.mark.skipif(
    os.geteuid() != 0 or shutil.which("unshare") is None, reason="needs root and unshare"
)
def test_on_a_full_disk_no_empty_file_appears(tmp_path):
    """A 64 KiB tmpfs filled up, in a mount namespace of its own: the write is refused and
    leaves nothing (before, ct_controller left a 0-byte controller_metrics.json)."""
    folder = tmp_path / "disk"
    folder.mkdir()
    script = f'mount -t tmpfs -o size=64k none "{folder}" && exec "$0" -c "$1" "{folder}"'
    proc = subprocess.run(
        ["unshare", "--mount", "sh", "-c", script, sys.executable, FULL_DISK],
        capture_output=True,
        text=True,
        timeout=60,
    )
    if proc.returncode != 0 and "mount" in proc.stderr:
        pytest.skip(f"cannot mount a tmpfs here: {proc.stderr.strip()}")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines() == ["refused: No space left on device", "['filler']"]
