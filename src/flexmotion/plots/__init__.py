"""Figures of the package: pure functions that take results or parameters and return a
:class:`matplotlib.figure.Figure` (built without pyplot, so no global state and no display)."""
