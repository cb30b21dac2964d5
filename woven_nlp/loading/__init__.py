"""The load path: the tension sweep loop and the in-plane shear path."""
