"""Fits of scene constants to measured curves: data, least squares, statistics, the shear friction fit."""
