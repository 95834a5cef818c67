"""``python -m quadpilot`` runs the command line."""

from quadpilot.cli import main

main()
