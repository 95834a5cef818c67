"""The console entry point: loads the command line, so that a Ctrl-C while numba, scipy and
matplotlib are still loading is one line and exit 130, like a Ctrl-C at any other moment."""

import sys


def main() -> None:
    """Run ``quadpilot`` (:func:`quadpilot.cli.main`)."""
    try:
        from quadpilot.cli import main as command_line
    except KeyboardInterrupt:
        sys.stderr.write("quadpilot: interrupted\n")
        raise SystemExit(130) from None
    command_line()
