"""The console entry point: loads the command line, so that a Ctrl-C while numba, scipy and
matplotlib are still loading is one line and exit 130, like a Ctrl-C at any other moment."""

import gc
import sys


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
