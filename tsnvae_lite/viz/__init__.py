"""3D views of the cell in the browser, through meshcat: live, static HTML, and replays."""

from tsnvae_lite.viz.cell_view import CellView, ViewNames

__all__ = ["CellView", "ViewNames"]
