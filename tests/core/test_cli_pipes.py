"""`vgmvs ... | head`: a reader that closes the pipe early ends the command quietly, without a traceback."""

import subprocess
import sys


def test_closed_stdout_is_no_traceback():
    """The read end is closed before the child writes (as `head` does after its lines): no BrokenPipeError."""
    proc = subprocess.Popen([sys.executable, "-m", "vgmvs.cli", "configs", "list"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    proc.stderr.close()
    assert proc.wait(timeout=60) == 1
    assert "BrokenPipeError" not in err and "Traceback" not in err and "Exception ignored" not in err, err
    assert err == ""


def test_open_stdout_still_lists(tmp_path):
    out = subprocess.run([sys.executable, "-m", "vgmvs.cli", "configs", "list"], capture_output=True, text=True,
                         timeout=60, check=True)
    assert "bench/table1" in out.stdout and out.stderr == ""
