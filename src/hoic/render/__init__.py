"""Offscreen rendering of scenes (EGL on machines without a display)."""
