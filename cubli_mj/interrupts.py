"""SIGINT and SIGTERM for the command line: each stops a command the same way, at any moment.

:func:`take_over` makes both raise :class:`Interrupted` (a ``KeyboardInterrupt``) in the main thread, so that
the command unwinds through its ``finally`` blocks (an output folder keeps its previous files) and ends with one
line and exit status 128 + the signal (130 SIGINT, 143 SIGTERM); :func:`held` defers them over a block (the
start-up's imports, the swap of a run's files). :func:`cause` finds the interrupt behind the
error a library made of it (pybind11 turns one during a module's initialisation into ``ImportError:
initialization failed``), and :func:`check` raises again an interrupt a library swallowed. Once a command is
over, :func:`end_quietly` makes a signal end the process at once, and :func:`exit_with` its exit status final.

Standard library only and cheap to import: the program's entry (``cubli_mj.__main__``) takes the signals over
before anything heavy is imported.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import signal
import sys
import threading


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM (``signum``), raised where the signal is handled.

    Not a bare ``KeyboardInterrupt``: CPython marks a bare one that leaves code run by ``exec`` or ``eval`` of a
    string (dataclasses and namedtuple build their methods so, at import) as unhandled even when the program
    catches it later, and then, under ``python -m``, ends the process by SIGINT after its exit, whatever exit
    status the program chose (it tests the exception's type for identity: a subclass is not marked)."""

    def __init__(self, signum: int = signal.SIGINT):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)


#: whether the command is over: then a signal ends the process instead of raising
_over = False
#: the last signal handled while the command ran (its interrupt may have been swallowed on its way up)
_pending: int | None = None
#: the process's exit status once the command is over (see :func:`exit_with`)
_status: int | None = None


def _flush() -> None:
    for stream in (sys.stdout, sys.stderr):  # what the command printed into a pipe is not lost
        try:
            stream.flush()
        except (OSError, ValueError, RuntimeError):  # a closed pipe or file, a write the signal cut into
            pass


def _handle(signum, frame):
    global _pending
    if _over:
        _flush()
        os._exit(128 + signum)
    _pending = signum
    raise Interrupted(signum)


def _last_exit_handler() -> None:
    if _status is not None:
        _flush()
        os._exit(_status)


atexit.register(_last_exit_handler)  # at import, before (nearly) anything else: it runs last


def take_over() -> None:
    """SIGINT and SIGTERM raise :class:`Interrupted` from now on (in the main thread, where Python handles
    signals)."""
    global _over
    _over = False
    signal.signal(signal.SIGINT, _handle)
    signal.signal(signal.SIGTERM, _handle)


@contextlib.contextmanager
def held():
    """SIGINT and SIGTERM held back for the block and delivered when it ends, on the main thread where
    ``pthread_sigmask`` exists (elsewhere the block runs as it is). A process started in the block inherits
    the held signals: a helper process a library starts meanwhile (glfw probes its library in one while MuJoCo
    is imported) is not stopped halfway by a Ctrl-C meant for the command, with a traceback of its own."""
    if not hasattr(signal, "pthread_sigmask") or threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def check() -> None:
    """Raise :class:`Interrupted` again for a signal that came while the command ran if its interrupt never
    reached the command: library code that catches every exception swallows it (one that comes while MuJoCo's
    Python bindings initialise can be lost so), and the command then stops here instead of running on."""
    if _pending is not None:
        raise Interrupted(_pending)


def end_quietly() -> None:
    """From now to the process's end (the interpreter's exit handlers, rerun's flush) SIGINT and SIGTERM end the
    process at once with 128 + the signal and print nothing more: the command has said how it ended."""
    global _over, _pending
    _over, _pending = True, None
    signal.signal(signal.SIGINT, _handle)  # again: a library may have put its own handler in place meanwhile
    signal.signal(signal.SIGTERM, _handle)


def exit_with(status: int) -> None:
    """End the process with ``status`` at the interpreter's exit, once its exit handlers have run (this
    module's, registered on import, runs last) and the output is flushed, without the teardown of the modules
    that follows them: Python resets the signal handlers there, so that a signal would kill the process (exit
    status -2 or -15 instead of 130 or 143)."""
    global _status
    _status = status


def cause(exc: BaseException) -> KeyboardInterrupt | None:
    """The interrupt behind ``exc``, with the number of its signal as ``signum``: ``exc`` itself or what caused
    it (``__cause__``, ``__context__``) if that is a ``KeyboardInterrupt`` (a plain one, which a library raised
    in place of the one it caught, gets the signal handled last, or SIGINT); else, if a signal came while the
    command ran, its :class:`Interrupted` (what failed after it failed on its account or alongside it: the
    command was asked to stop); else None."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            if not hasattr(exc, "signum"):
                exc.signum = _pending or signal.SIGINT
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None if _pending is None else Interrupted(_pending)


def report(signum: int, detail: str = "") -> int:
    """Write the one line of an interrupted command (``detail`` appended) and return its exit status."""
    sys.stderr.write(f"cubli-mj: interrupted by {signal.Signals(signum).name}{detail}\n")
    return 128 + signum
