"""Guidance: what the autopilot asks the controller for, decided at the guidance rate."""
