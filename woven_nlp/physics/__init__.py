"""Closed forms on floats and CasADi, one paper equation each: Hertz, Kawabata, the beam series, contact points, strip sums, shear friction."""
