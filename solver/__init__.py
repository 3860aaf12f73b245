"""Mechanics of the bent elastomer strip: meshes, mixed elements, energies, constraints,
continuation and stability (dimensionless, shear modulus mu0 = 1, lengths in L_s).

This package imports only numpy, scipy and scikit-fem; it never imports ``optics``,
``analysis`` or ``sulcus_lab``.
"""
