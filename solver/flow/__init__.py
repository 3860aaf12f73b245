"""Over-damped dynamics (SI sec. E): the L² gradient flow of the strip's energy.

- :mod:`solver.flow.integrator`: backward Euler on a constrained problem with a
  metric (one Newton/active-set minimisation per step), adaptive Δt, the energy
  inequality checked at every step; an exact quadratic reference.
- :mod:`solver.flow.strip_flow`: the strip's flow problem, starts past the loading
  fold and the unloading corner, the sulcus size l(t), the endpoint check.
- :mod:`solver.flow.selfsimilar`: the l ∝ t^β fit and the data collapse.
- :mod:`solver.flow.growth`: the growth rate Λ = d(l²)/dt, the local exponent β_Λ
  (no t0), c_eff = −E′/2l, the friction D/(l² l̇²) and the √t verdict.
- :mod:`solver.flow.halfspace_flow`: the gradient-free control, a uniformly
  compressed block with skin and self-contact, from a seeded crease.
"""
