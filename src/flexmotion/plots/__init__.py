"""Figures of the package: pure functions that take results or parameters and return a
:class:`matplotlib.figure.Figure` (built without pyplot, so no global state and no display).

Modules: ``gantry`` (the design figures, after the paper's Figs. 4-11), ``gantry_dynamics``
(time histories, settling, sweeps), ``arm`` (a forward simulation), ``arm_ocp`` (Figs. 4-12 of
a solution). The result objects' ``.plot()`` call them; import them by name.
"""

__all__: list[str] = []
