"""The compressed free beam between frictionless plates: buckling against
sulcification (issue 16). :mod:`.dispersion` the exact straight-beam spectrum,
:mod:`.problem` the FE scene, :mod:`.spectrum` the FE thresholds by inertia,
:mod:`.branches` the buckled branch and the sulcus on it."""
