"""Dual-drive gantry: closed forms of Park et al. (2003), their FE counterparts, carriage
forces and the design procedure (Fig. 10)."""
