"""Compiled kernels on plain floats and arrays: atmosphere, mixer, dynamics, RK4 and the loops.

Nothing in here knows about the friendly API; :mod:`quadpilot.simulation` packs the validated
objects into flat arrays and calls in.
"""
