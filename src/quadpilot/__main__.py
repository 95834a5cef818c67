"""``python -m quadpilot`` runs the command line."""

from quadpilot._launch import main

main()
