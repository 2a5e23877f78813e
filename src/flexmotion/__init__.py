"""flexmotion: dynamics and design of flexible precision-motion machines.

Subpackages
-----------
beam    Euler–Bernoulli finite elements shared by the gantry and the arm.
gantry  Dual-drive gantry closed forms (Park et al., KSME Int. J. 17(4), 2003), FE checks
        and the design procedure.
io      Configuration schemas, loading and result writers.
plots   Figures (pure functions that return matplotlib figures).
"""

__version__ = "0.1.0"
