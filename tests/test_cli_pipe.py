"""A reader that closes the pipe early (``viscert ... | head``) gets no traceback."""

from __future__ import annotations

import subprocess
import sys

from viscert.cli.exit_codes import ExitCode

#: Wall-time budget [s] of the viscert process.
PROCESS_TIMEOUT = 120


def test_closed_stdout_is_a_quiet_broken_pipe() -> None:
    script = "import sys; from viscert.cli.main import main; sys.exit(main(sys.argv[1:]))"
    args = ["turn", "--r0", "0.2", "--rd", "1.5", "--width", "3", "--next-width", "3", "--json"]
    proc = subprocess.Popen(
        [sys.executable, "-c", script, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # before the interpreter has even started: every write fails
    stderr = proc.stderr.read().decode("utf-8", "replace")
    assert proc.wait(timeout=PROCESS_TIMEOUT) == ExitCode.BROKEN_PIPE, stderr
    assert "Traceback" not in stderr and "Exception ignored" not in stderr, stderr
