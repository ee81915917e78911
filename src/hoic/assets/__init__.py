"""Assets: the hand model, the built-in objects, mesh import and the convex-decomposition cache.

Import the submodules directly (e.g. `hoic.assets.catalog`); this package imports nothing heavy.
"""
