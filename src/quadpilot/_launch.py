"""The console entry point: loads the command line, so that a Ctrl-C while numba, scipy and
matplotlib are still loading is one line and exit 130, like a Ctrl-C at any other moment; and,
the command done, ends the process without taking the interpreter apart (:func:`run`)."""

import atexit
import gc
import os
import sys
import threading
from typing import NoReturn


def run() -> NoReturn:
    """The ``quadpilot`` console script: :func:`main`, then the process ends with its exit code
    at once.  The command has closed its files and ended its processes by then; what Python
    would still do is take apart every object of numba, LLVM, scipy and pyarrow, one by one,
    about 60 ms after a flight, which changes nothing.  The exit handlers (``atexit``) run all
    the same, and where a thread is still running, or the console cannot be flushed (a closed
    pipe), Python ends the process as usual, and says so.  (``python -m quadpilot`` is
    :func:`main` alone, ended by Python: a profiler, a tracer or a program that runs the module
    gets control back.)"""
    try:
        main()
        code = 0
    except SystemExit as stop:
        if stop.code is None or isinstance(stop.code, int):
            code = stop.code or 0
        else:  # sys.exit("message"): Python's own way, the message on stderr and exit 1
            raise
    if threading.active_count() > 1:
        raise SystemExit(code)
    atexit._run_exitfuncs()
    try:
        for stream in (sys.stdout, sys.stderr):
            if stream is not None:  # (None: started without that stream)
                stream.flush()
    except (OSError, ValueError):
        raise SystemExit(code) from None
    os._exit(code)


def main() -> None:
    """Run ``quadpilot`` (:func:`quadpilot.cli.main`)."""
    try:
        from quadpilot.cli import main as command_line
    except KeyboardInterrupt:
        sys.stderr.write("quadpilot: interrupted\n")
        raise SystemExit(130) from None
    # What is loaded stays loaded: the garbage collector need not go through numba's, numpy's
    # and pydantic's objects again at each collection of the oldest generation, nor at the
    # interpreter's exit (a warm `quadpilot fly` spent about 0.3 s of its 2.5 s on that).
    try:
        gc.freeze()
        try:
            command_line()
        finally:
            gc.freeze()  # the command's objects too: the process is about to end
    except KeyboardInterrupt:  # as the command ends, after its own handling of Ctrl-C
        sys.stderr.write("quadpilot: interrupted\n")
        raise SystemExit(130) from None
