"""Shapes shared by the localized faults: angle wrapping and the raised-cosine dip of a defect.

A spall, a wheel flat and a cracked tooth all take away material over a short extent; each is
modelled by the same smooth dip d(s) = D·½(1 + cos(π s/w)) for |s| < w, 0 outside (D the depth,
w the half-width), which is C¹ (no force jump) and has the defect's full depth at its centre.
"""
import math

import numpy as np

TWO_PI = 2.0 * math.pi


def wrap_angle(a):
    """Angle(s) in rad wrapped to [−π, π)."""
    return (np.asarray(a, float) + math.pi) % TWO_PI - math.pi


def raised_cosine_dip(s, depth, halfwidth):
    """Depth (same unit as ``depth``) of a raised-cosine dip at offset(s) ``s`` from its centre."""
    s = np.asarray(s, float)
    if depth <= 0.0 or halfwidth <= 0.0:
        return np.zeros_like(s)
    inside = np.abs(s) < halfwidth
    return np.where(inside, depth * 0.5 * (1.0 + np.cos(math.pi * s / halfwidth)), 0.0)
