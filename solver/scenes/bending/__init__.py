"""Pure bending of a neo-Hookean block along Rivlin's exact solution: its first
bifurcation (issue 24, part 4), an outside reference for instability in a bent
geometry. :mod:`.incremental` the 1D incremental eigenproblem across the thickness
(compound-matrix ODE), :mod:`.fe` the FE constrained-Hessian inertia with sliding
ends."""
