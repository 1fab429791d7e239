"""The CNN/MLP trainings of one fit (five cross-validation folds and the final pair) run side by
side in worker processes.

Each training is a pure function of its inputs (the percepts, the fold's indices, its augmentation
draws and its seed, all drawn in the fit's order before any training starts), and every process
trains single-threaded, so the weights, the fold accuracies and thus every metric are the same
whether the jobs run in one process or in several: only the wall time changes.

Workers are forked (Linux, macOS: nothing is re-imported). Inside a Ray worker (``musician
sweep`` / ``verify``) or where ``fork`` is missing the jobs run one after another in this process.

:class:`Pending` runs one such pure call in a forked process while this one goes on with other work
(the fit hears its babbling there while it imports torch). :class:`Awaiting` forks its process
before the call's argument exists: the child does the work known in advance (imports, hearing the
target) while this process makes the argument (the babbling), then computes the call on it.
"""

from __future__ import annotations

import logging
import multiprocessing
import signal
import sys
import threading
import weakref
from typing import Any, Callable, Sequence

log = logging.getLogger(__name__)


def run_jobs(function: Callable[..., Any], jobs: Sequence[tuple[Any, ...]],
             processes: int, meanwhile: Callable[[], None] | None = None) -> list[Any]:
    """``[function(*job) for job in jobs]``, on up to ``processes`` forked worker processes
    (results in the jobs' order). ``meanwhile``: other work of the caller, done in this process
    while the workers run (or before the jobs, where they run here)."""
    if processes <= 1 or len(jobs) <= 1 or not _can_fork():
        if meanwhile is not None:
            meanwhile()
        return [function(*job) for job in jobs]
    from concurrent.futures import ProcessPoolExecutor

    context = multiprocessing.get_context("fork")
    pool = ProcessPoolExecutor(max_workers=min(processes, len(jobs)), mp_context=context)
    try:
        futures = [pool.submit(function, *job) for job in jobs]
        if meanwhile is not None:
            meanwhile()
        results = [f.result() for f in futures]
    except BaseException:
        # a failed training or Ctrl-C: drop the queued trainings instead of waiting for them
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
    return results


class Pending:
    """``function(*args)`` computed in a forked process while the caller goes on; :meth:`result`
    waits for its value (sent back pickled).

    The call must be a pure function of its arguments (the same value in the child as here) and
    must not use torch: a forked child that takes a lock torch's threads held in the parent can
    hang (the fit forks before it sets torch up, but a process may have run torch earlier).
    Without ``fork`` (or in a Ray worker) it runs in :meth:`result` instead. Should the child fail
    (an exception, a crash, a value that does not pickle) or give no value within
    ``TIMEOUT_S`` (a hung child: it is killed), the call is made again in this process, so its
    own exception is raised here as it would be without the fork. :meth:`cancel` kills a child
    whose value is no longer wanted."""

    TIMEOUT_S = 600.0
    """Seconds :meth:`result` waits for the child's value before it kills the child and makes the
    call here (the fit's babbling hearing takes a few CPU seconds; this only ends a hang)."""

    def __init__(self, function: Callable[..., Any], *args: Any,
                 timeout_s: float | None = None) -> None:
        """``function(*args)`` started in a forked process; ``timeout_s`` (s) replaces
        ``TIMEOUT_S`` for a call known to be short."""
        self._function, self._args = function, args
        self._timeout_s = self.TIMEOUT_S if timeout_s is None else float(timeout_s)
        self._process: Any = None
        self._receive: Any = None
        if not _can_fork():
            return
        context = multiprocessing.get_context("fork")
        receive, send = context.Pipe(duplex=False)
        process = context.Process(target=_send_result, args=(receive, send, function, args),
                                  daemon=True)
        try:
            process.start()
        except (AssertionError, OSError) as error:  # e.g. a daemonic process may not fork
            log.debug("no forked process (%s): the call runs here", error)
            receive.close()
            send.close()
            return
        send.close()
        self._process, self._receive = process, receive

    def result(self) -> Any:
        """The call's value (computed here if the forked process gave none)."""
        process, receive = self._process, self._receive
        if process is None:
            return self._function(*self._args)
        self._process = self._receive = None
        try:
            ok, value = _received(process, receive, self._timeout_s)
        finally:
            receive.close()
            process.join()
        if ok:
            return value
        log.debug("the forked call failed: it runs again here")
        return self._function(*self._args)

    def cancel(self) -> None:
        """Kill the child, if any, and drop its value (nothing is computed)."""
        process, receive = self._process, self._receive
        self._process = self._receive = None
        if process is not None:
            process.kill()
            process.join()
            receive.close()


class Awaiting:
    """A forked process started before its call's argument exists.

    The child runs ``prepare()`` at once (work known in advance: imports, a recording already
    given), then waits for one argument (:meth:`give`) and sends back ``(function(argument),
    prepared)``, where ``prepared`` is ``prepare()``'s value, or None where it raised. Both must
    be pure functions (the same values in the child as here) that do not use torch (see
    :class:`Pending`). :meth:`result` waits for that pair; should the child fail, die, be missing
    (no ``fork``, a Ray worker) or give nothing within ``TIMEOUT_S``, it returns
    ``(function(argument), None)`` computed here, so ``function``'s own exception is raised here
    as it would be without the fork. A child that is never given its argument ends when this
    process drops it (:meth:`cancel`, or when this process exits)."""

    TIMEOUT_S = Pending.TIMEOUT_S
    """Seconds :meth:`result` waits for the child's pair before it kills the child."""

    def __init__(self, prepare: Callable[[], Any], function: Callable[[Any], Any]) -> None:
        self._function = function
        self._process: Any = None
        self._receive: Any = None
        self._give: Any = None
        self._sender: threading.Thread | None = None
        self._argument: Any = None
        self._given = False
        if not _can_fork():
            return
        context = multiprocessing.get_context("fork")
        receive, send = context.Pipe(duplex=False)  # child -> here: the pair
        take, give = context.Pipe(duplex=False)  # here -> child: the argument
        process = context.Process(target=_serve, args=(receive, send, take, give, prepare,
                                                       function), daemon=True)
        try:
            process.start()
        except (AssertionError, OSError) as error:  # e.g. a daemonic process may not fork
            log.debug("no forked process (%s): the call runs here", error)
            for end in (receive, send, take, give):
                end.close()
            return
        send.close()
        take.close()
        self._process, self._receive, self._give = process, receive, give
        weakref.finalize(self, _end, process)  # dropped unused: the child ends too

    @property
    def forked(self) -> bool:
        """True while a child process waits for its argument (or computes with it)."""
        return self._process is not None

    def give(self, argument: Any) -> None:
        """Send ``argument`` to the child (from a thread: this process goes on at once while the
        child may still be preparing)."""
        if self._given:
            raise RuntimeError("Awaiting.give may be called once")
        self._given, self._argument = True, argument
        give = self._give
        if give is None:
            return

        def send() -> None:
            try:
                give.send(argument)
            except Exception:  # the child gone, or an argument that does not pickle: the child
                give.close()  # ends at the closed pipe, and result() computes the call here

        self._sender = threading.Thread(target=send, name="awaiting-give", daemon=True)
        self._sender.start()

    def result(self) -> tuple[Any, Any]:
        """``(function(argument), prepared)``; ``prepared`` is None where the child gave none."""
        if not self._given:
            raise RuntimeError("Awaiting.result before give")
        process, receive = self._process, self._receive
        argument, self._argument = self._argument, None
        if process is None:
            return self._function(argument), None
        self._process = self._receive = None
        try:
            ok, value = _received(process, receive, self.TIMEOUT_S)
        finally:
            self._close(process, receive)
        if ok:
            return value
        log.debug("the forked call failed: it runs again here")
        return self._function(argument), None

    def cancel(self) -> None:
        """Kill the child, if any (nothing more is computed)."""
        process, receive = self._process, self._receive
        self._process = self._receive = None
        self._argument = None
        if process is not None:
            process.kill()
            self._close(process, receive)

    def _close(self, process: Any, receive: Any) -> None:
        """Close both pipes, wait for the sending thread and the child."""
        receive.close()
        if self._give is not None:
            if self._sender is not None:
                self._sender.join(timeout=self.TIMEOUT_S)
            self._give.close()
            self._give = None
        process.join()


def _received(process: Any, receive: Any, timeout_s: float) -> tuple[bool, Any]:
    """The forked ``process``'s ``(ok, value)`` from ``receive``, waiting at most ``timeout_s``
    (s): ``(False, None)`` when it hangs (it is killed) or died before it sent anything. Ctrl-C
    while waiting kills it too, and is raised."""
    try:
        if receive.poll(timeout_s):
            return receive.recv()
        log.warning("the forked call gave no value in %.0f s: it runs again here", timeout_s)
        process.kill()
        return False, None
    except EOFError:  # the child died before it sent anything
        return False, None
    except BaseException:  # Ctrl-C while waiting: do not leave the child running
        process.kill()
        raise


def _end(process: Any) -> None:
    """Kill ``process`` if it still runs, and reap it."""
    if process.exitcode is None:
        process.kill()
        process.join(timeout=5.0)


def _serve(receive: Any, send: Any, take: Any, give: Any, prepare: Callable[[], Any],
           function: Callable[[Any], Any]) -> None:
    """:class:`Awaiting`'s child: ``prepare()``, then the argument from ``take``, then
    ``(True, (function(argument), prepared))`` or ``(False, None)`` through ``send``. It ends
    quietly when the parent closes ``take`` without an argument. It ignores Ctrl-C (SIGINT, which
    the terminal sends to the whole process group): the parent handles it and kills this child,
    so the user sees the CLI's one line, not this process's traceback."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    receive.close()
    give.close()
    try:
        try:
            prepared = prepare()
        except Exception:
            prepared = None
        try:
            argument = take.recv()
        except (EOFError, OSError):  # dropped before it was given an argument
            return
        try:
            value = function(argument)
        except BaseException:
            send.send((False, None))
            return
        try:
            send.send((True, (value, prepared)))
        except Exception:  # a value that does not pickle
            send.send((False, None))
    finally:
        take.close()
        send.close()


def _send_result(receive: Any, send: Any, function: Callable[..., Any],
                 args: tuple[Any, ...]) -> None:
    """The forked process's work: ``(True, value)`` or ``(False, None)`` through ``send``. It
    closes its copy of the pipe's read end first, so that its send fails instead of blocking
    once the parent has closed its own."""
    receive.close()
    try:
        value = function(*args)
    except BaseException:
        send.send((False, None))
    else:
        try:
            send.send((True, value))
        except Exception:  # a value that does not pickle
            send.send((False, None))
    finally:
        send.close()


def _can_fork() -> bool:
    """``fork`` exists and Ray is not running in this process: a Ray worker (``musician sweep``,
    ``verify``) or a driver after ``ray.init``, whose threads make forking unsafe. A process that
    only imported ray (a test or a notebook that used it earlier) still forks."""
    if "fork" not in multiprocessing.get_all_start_methods():
        return False
    ray = sys.modules.get("ray")
    if ray is None:
        return True
    is_initialized = getattr(ray, "is_initialized", None)  # None: ray half imported, be safe
    return is_initialized is not None and not is_initialized()
