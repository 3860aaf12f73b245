"""Over-damped dynamics (SI sec. E): the L² gradient flow of the strip's energy.

- :mod:`solver.flow.integrator`: backward Euler on a constrained problem with a
  metric (one Newton/active-set minimisation per step), adaptive Δt, the energy
  inequality checked at every step; an exact quadratic reference.
- :mod:`solver.flow.strip_flow`: the strip's flow problem, starts past the loading
  fold and the unloading corner, the sulcus size l(t), the endpoint check.
- :mod:`solver.flow.selfsimilar`: the l ∝ t^β fit and the data collapse.
"""
