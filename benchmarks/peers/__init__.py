"""Peer implementations of railjax's Monte Carlo crossing (issue 5, "Performance vs peers").

Each peer integrates the identical equations of motion as `railjax.VehicleDynamics.evaluate`
over the identical gauge realisations and records the Monte-Carlo quantity, the minimum flange
margin per wheelset over railjax's saved instants:

* `numba_rk4`: hand port of the right-hand side to numba, fixed-step RK4, `prange` over
  realisations (all cores).
* `solve_ivp_loop`: `scipy.integrate.solve_ivp` (RK45, railjax's Monte-Carlo tolerances) in a
  Python loop over realisations, calling the numba right-hand side.
* `scan_rk4`: railjax's own `VehicleDynamics` under a hand-written `jax.lax.scan` fixed-step
  RK4, vmapped over realisations and jitted (the JAX ceiling without solver bookkeeping).

`common` builds the shared numpy problem data. Used by benchmarks/monte_carlo.py and
tests/test_peers.py.
"""
