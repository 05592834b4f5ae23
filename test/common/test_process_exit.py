"""exit_without_teardown: the exit code, and nothing written is lost on the way out."""

import os
import subprocess
import sys

import pytest

PROGRAM = """
import ctypes, sys
from wmr_controller.common.process import exit_without_teardown
sys.stdout.write("python stdout, no newline")
sys.stderr.write("python stderr")
ctypes.CDLL(None).printf(b"C stdout, no newline")  # buffered: the output is a pipe
exit_without_teardown({code})
"""


@pytest.mark.parametrize("code", [0, 2, 130])
def test_the_code_and_every_buffered_line_reach_the_parent(code):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}  # buffered streams
    proc = subprocess.run(
        [sys.executable, "-c", PROGRAM.format(code=code)], capture_output=True, env=env, timeout=60
    )
    assert proc.returncode == code
    assert b"python stdout, no newline" in proc.stdout
    assert b"C stdout, no newline" in proc.stdout
    assert proc.stderr == b"python stderr"
