"""The browser viewer (viser): sequences and live refinement sessions in 3-D."""

from hoic.render.view.viewer import LiveSession, Viewer

__all__ = ["LiveSession", "Viewer"]
