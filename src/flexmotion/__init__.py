"""flexmotion: dynamics and design of flexible precision-motion machines.

Subpackages
-----------
beam    Euler–Bernoulli finite elements shared by the gantry and the arm.
gantry  Dual-drive gantry closed forms (Park et al., KSME Int. J. 17(4), 2003), FE checks
        and the design procedure.
arm     Planar flexible multi-link arm (Kim & Lee): the reduced and the geometrically exact
        models, inverse kinematics by optimal control, inverse dynamics, verification.
io      Configuration schemas, loading and result writers.
plots   Figures (pure functions that return matplotlib figures).

Modules
-------
errors  FlexmotionError, the base of every error the package raises, and its main kinds.
blas    The library's calls run on one BLAS thread (FLEXMOTION_BLAS_THREADS to change it).
"""

__version__ = "0.1.0"
