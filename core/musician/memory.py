"""The memory policy of a process that works on large arrays (plugins call this at run time)."""

from __future__ import annotations

import ctypes
import logging
import sys

log = logging.getLogger(__name__)

PR_SET_THP_DISABLE = 41
"""Linux's ``prctl`` option that turns transparent huge pages off for a process (``<linux/prctl.h>``)."""


def no_transparent_huge_pages() -> bool:
    """Turn transparent huge pages off for this process and the processes it forks afterwards
    (Linux's ``prctl(PR_SET_THP_DISABLE, 1)``, kernel >= 3.15); True where they are off now,
    False elsewhere (another system, an older kernel: nothing changes).

    numpy asks the kernel for huge pages (``madvise(MADV_HUGEPAGE)``) for every array of 4 MB or
    more. Where the kernel's ``transparent_hugepage/defrag`` setting is ``madvise`` (a common
    default), the first touch of such an array may stall while the kernel compacts memory to
    find 2 MB pages: on the project's 2-core VM the piano hand's evaluation (two 47 s
    spectrograms and their SSIM) took 1.6-2.3 s with them and about 0.5 s without (plugin README,
    speed, fifteenth pass). The numbers computed are the same: only where the pages come from
    changes."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        done = libc.prctl(PR_SET_THP_DISABLE, 1, 0, 0, 0) == 0
    except (OSError, AttributeError) as error:  # no libc symbols to call
        log.debug("transparent huge pages left as they are (%s)", error)
        return False
    if not done:
        log.debug("transparent huge pages left as they are (prctl errno %d)", ctypes.get_errno())
    return done
