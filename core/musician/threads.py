"""Thread limits for the numeric libraries a process has loaded (plugins call these at run time).

threadpoolctl is imported inside the function: it is an optional dependency, named by the
plugins that call it in their ``requires``.
"""

from __future__ import annotations


def single_threaded_blas() -> None:
    """Limit every BLAS library loaded in this process (numpy's and scipy's OpenBLAS) to one
    thread, for the rest of the process; a library loaded later is limited at the next call
    (about 2 ms each), and a process forked afterwards inherits the limit.

    Small matrix products (a hearing block's filterbank, mel bands) gain
    nothing from a second BLAS thread, and after each one that thread spins waiting for the next
    on a core that the simulation, the training or a forked worker needs; the numbers are the
    same with one thread, to float32 rounding (``tests/test_piano_hand_speed.py``)."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1, user_api="blas")
