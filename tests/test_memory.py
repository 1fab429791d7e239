"""The memory policy for large arrays: transparent huge pages off for the calling process and
the processes it forks, the numbers unchanged."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

CHILD = """
import os, sys
import numpy as np
from musician.memory import no_transparent_huge_pages

def thp():
    for line in open("/proc/self/status"):
        if line.startswith("THP_enabled:"):
            return line.split()[1]
    return None

import ctypes
ctypes.CDLL(None).prctl(41, 0, 0, 0, 0)  # on, whatever the test process set (execve keeps it)
before = thp()
x = np.random.default_rng(0).normal(size=(2000, 1500))
first = (np.log10(np.abs(x) + 1e-3) * 10.0).sum()
done = no_transparent_huge_pages()
after = thp()
second = (np.log10(np.abs(x) + 1e-3) * 10.0).sum()
pid = os.fork()
if pid == 0:
    os._exit(0 if thp() == "0" else 1)
_, status = os.waitpid(pid, 0)
print(before, done, after, os.WEXITSTATUS(status), first == second)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux's prctl")
def test_huge_pages_turned_off_here_and_in_forked_processes_with_the_same_numbers():
    if "THP_enabled" not in Path("/proc/self/status").read_text():
        pytest.skip("this kernel does not report THP_enabled")
    out = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, check=True)
    before, done, after, child_status, same = out.stdout.split()
    assert before == "1"  # the default: on
    assert done == "True" and after == "0"
    assert child_status == "0"  # a forked process inherits it
    assert same == "True"
