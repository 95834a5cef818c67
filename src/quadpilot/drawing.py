"""A mission's figures drawn beside the flight, in forked processes.

``quadpilot fly`` used to spend longer on its figures than on everything else: importing
matplotlib, then drawing four or five figures one after the other, after the log was written.
:class:`FigureProcesses` forks, as the command starts, a process that imports matplotlib and
draws a small figure (the fonts, the 3-D axes) while this one reads the scenario and flies it.
Given the flown mission, that process forks helpers that share its loaded matplotlib (one
process a core but the command's, two at least: :func:`drawing_processes`), each draws its share
of the figures, and the command writes the log meanwhile.  Where a process cannot be forked (not
Linux: forking a process with matplotlib or numba loaded is not safe everywhere), the figures are
drawn here, as before, when they are asked for.

A figure that fails is told as it was (``"time.png not drawn: ..."``) and the others are drawn.
A Ctrl-C is the command's: the drawing processes ignore it, and the command stops them with
SIGTERM, which each turns into a KeyboardInterrupt, so that a figure half written is removed
(:func:`quadpilot.io.atomic_write`) and those written are kept whole.  A drawing process that
dies leaves its figures to the process that forked it, which draws the ones missing.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import signal
import sys
import threading
import time
from multiprocessing.connection import Connection, Pipe
from pathlib import Path
from types import FrameType, TracebackType
from typing import TYPE_CHECKING, NoReturn

from quadpilot._signals import sigint_ignored

if TYPE_CHECKING:
    from quadpilot.mission import Mission

# how long the drawing processes are given to stop after SIGTERM before they are killed
STOP_WAIT_S = 10.0
# how long the figures are waited for before the drawing processes are given up (killed, a
# process of theirs stuck) and the figures still missing drawn here
DRAWING_TIMEOUT_S = 300.0
# the helpers a drawing process has forked, to be stopped with it (none in a helper)
_helpers: list[int] = []


def can_fork() -> bool:
    """Whether the figures are drawn in forked processes on this platform."""
    return sys.platform.startswith("linux") and hasattr(os, "fork")


class FigureProcesses:
    """The figures of one mission, drawn in forked processes (see the module's text)::

        with FigureProcesses() as figures:      # forks: matplotlib loads meanwhile
            mission = fly(...)
            figures.draw(mission, folder)       # starts them
            ...                                 # write the log
            failures = figures.result()         # waits; a KeyboardInterrupt if stopped

    Leaving the block stops drawing that has not finished."""

    def __init__(self) -> None:
        self._pid: int | None = None
        self._connection: Connection | None = None
        self._job: tuple[Mission, Path, list[str]] | None = None
        self._sent = False
        self._sending: threading.Thread | None = None

    def __enter__(self) -> FigureProcesses:
        if can_fork():
            ours, theirs = Pipe()
            pid = os.fork()
            if pid == 0:  # the drawing process: it never returns from here
                ours.close()
                _serve(theirs)
            # a process group of its own (it sets it too, whichever comes first), which its
            # helpers join: the terminal's Ctrl-C is not theirs, and stopping them stops all
            with contextlib.suppress(OSError):
                os.setpgid(pid, pid)
            theirs.close()
            self._pid, self._connection = pid, ours
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.stop()

    def draw(self, mission: Mission, folder: Path) -> None:
        """Start drawing ``mission``'s figures into ``folder``."""
        from quadpilot.plots import mission_figure_names, thinned_mission

        self._job = (thinned_mission(mission), Path(folder), mission_figure_names(mission))
        if self._connection is not None:
            # sent from a thread: the drawing process may still be loading matplotlib, and the
            # mission (about 2 MB) fills the pipe; the log is written meanwhile
            self._sending = threading.Thread(target=self._send, args=(self._connection,),
                                             name="quadpilot-figures", daemon=True)
            self._sending.start()

    def _send(self, connection: Connection) -> None:
        with contextlib.suppress(OSError):  # the drawing process is gone: result() draws here
            connection.send(self._job)
            self._sent = True

    def result(self) -> list[str]:
        """Wait for the figures: what could not be drawn, in the order they are drawn.  A
        KeyboardInterrupt if the drawing was interrupted (the figures written are whole)."""
        if self._job is None:
            raise RuntimeError("FigureProcesses.result() before draw()")
        from quadpilot.plots import mission_figures

        mission, folder, names = self._job
        if self._sending is not None:
            self._sending.join()
        if self._sent and self._connection is not None:
            received: tuple[list[str], bool] | None = None
            try:
                if self._connection.poll(DRAWING_TIMEOUT_S):
                    received = self._connection.recv()
            except EOFError:  # the drawing process died
                pass
            except KeyboardInterrupt:
                self.stop()
                raise
            self.stop()  # ended (or, stuck or dead, stopped)
            if received is not None:
                failures, interrupted = received
                if interrupted:
                    raise KeyboardInterrupt
                return list(failures)
            names = [name for name in names if not (folder / name).exists()]  # drawn here
        failures = []
        mission_figures(mission, folder, failures, names)
        return failures

    def stop(self) -> None:
        """Stop the drawing processes, if they run, and wait until they have ended: SIGTERM to
        their process group, SIGKILL after :data:`STOP_WAIT_S`.  A Ctrl-C meanwhile is ignored,
        so that none is left behind, writing into a folder that is being put away."""
        if self._pid is None:
            return
        with sigint_ignored():
            _signal_group(self._pid, signal.SIGTERM)
            deadline = time.monotonic() + STOP_WAIT_S
            with contextlib.suppress(ChildProcessError):  # (already reaped)
                while os.waitpid(self._pid, os.WNOHANG) == (0, 0):
                    if time.monotonic() > deadline:
                        _signal_group(self._pid, signal.SIGKILL)  # its helpers with it
                        os.waitpid(self._pid, 0)
                        break
                    time.sleep(0.005)
            self._pid = None
            if self._sending is not None:  # its peer has ended: the send returned or failed
                self._sending.join()
            if self._connection is not None:
                self._connection.close()
                self._connection = None


def _signal_group(pid: int, number: int) -> None:
    """Send ``number`` to the drawing process ``pid``'s group (to it alone if it has none)."""
    try:
        os.killpg(pid, number)
    except OSError:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, number)


def _stopped(signum: int, frame: FrameType | None) -> None:
    """SIGTERM in a drawing process: stop its helpers too, and stop drawing.  Once: the next
    (the group's and the one passed on may both reach a helper) must not cut short the removal
    of a figure half written."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    for helper in _helpers:
        with contextlib.suppress(ProcessLookupError):
            os.kill(helper, signal.SIGTERM)
    raise KeyboardInterrupt


def drawing_processes() -> int:
    """How many processes draw a mission's figures: one a core but the command's own (it writes
    the log meanwhile), and two at least."""
    return max(2, (os.cpu_count() or 2) - 1)


def _serve(connection: Connection) -> None:
    """The drawing process: load matplotlib, wait for a mission, draw it, send what failed and
    whether it was interrupted.  It ends here, by ``os._exit``: nothing of the command (its
    output folder, its console) is cleaned up or flushed twice."""
    code = 0
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the command's to pass on
        signal.signal(signal.SIGTERM, _stopped)
        with contextlib.suppress(OSError):
            os.setpgid(0, 0)  # (see FigureProcesses.__enter__)
        import gc

        import quadpilot.plots

        quadpilot.plots.warm_up()
        gc.freeze()  # matplotlib loaded: its objects are not gone through at every collection
        mission, folder, names = connection.recv()
        connection.send(_draw_shared(mission, folder, names, drawing_processes(), connection))
    except (EOFError, KeyboardInterrupt, BrokenPipeError):  # not wanted, or stopped
        code = 1
    except BaseException:  # an error of its own: the command draws what is missing
        code = 2
    finally:
        os._exit(code)


def _draw_shared(mission: Mission, folder: Path, names: list[str], processes: int,
                 connection: Connection) -> tuple[list[str], bool]:
    """Draw the figures ``names`` in ``processes`` processes, this one and helpers forked from
    it: part k is every ``processes``-th figure from the k-th.  A helper that dies leaves its
    figures to this process.  (``connection``, to the command, is closed in the helpers: that
    this process died is seen when it dies.)"""
    global _helpers

    parts = [names[k::processes] for k in range(processes)]
    parts = [part for part in parts if part]
    pipes: list[tuple[int, list[str]]] = []
    # a SIGTERM waits until every helper is known, so that it is always passed on
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})
    try:
        for part in parts[1:]:
            reading, writing = os.pipe()
            pid = os.fork()
            if pid == 0:  # a helper
                connection.close()
                _helper(mission, folder, part, writing, [fd for fd, _ in pipes] + [reading])
            os.close(writing)
            _helpers.append(pid)
            pipes.append((reading, part))
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGTERM})
    try:
        failures, interrupted = _draw(mission, folder, parts[0] if parts else [])
        for reading, part in pipes:
            with os.fdopen(reading, "rb") as received:
                data = received.read()
            their_failures, their_interruption = (  # (a helper died: its figures drawn here)
                pickle.loads(data) if data else
                _draw(mission, folder, [name for name in part if not (folder / name).exists()]))
            failures += their_failures
            interrupted = interrupted or their_interruption
    finally:
        for helper in _helpers:
            os.waitpid(helper, 0)
        _helpers = []
    order = {name: index for index, name in enumerate(names)}
    failures.sort(key=lambda failure: order.get(failure.split(" ", 1)[0], len(order)))
    return failures, interrupted


def _helper(mission: Mission, folder: Path, names: list[str], writing: int,
            others: list[int]) -> NoReturn:
    """A helper drawing process: draw ``names``, send what failed through ``writing``, end."""
    global _helpers

    code = 0
    try:
        _helpers = []
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGTERM})
        for descriptor in others:  # the other helpers' pipes: not this one's to hold open
            os.close(descriptor)
        with os.fdopen(writing, "wb") as sending:
            pickle.dump(_draw(mission, folder, names), sending)
    except BaseException:
        code = 1
    finally:
        os._exit(code)


def _draw(mission: Mission, folder: Path, names: list[str]) -> tuple[list[str], bool]:
    from quadpilot.plots import mission_figures

    failures: list[str] = []
    try:
        mission_figures(mission, folder, failures, names)
    except KeyboardInterrupt:
        return failures, True
    return failures, False
