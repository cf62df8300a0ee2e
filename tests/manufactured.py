"""Shared by the solver and constant-charge tests: a smooth manufactured solution and the
convergence-order fit."""

import numpy as np


def fitted_order(hs, errors):
    return np.polyfit(np.log(hs), np.log(errors), 1)[0]


def u_exact(x, y):
    return 1.0 + np.exp(-0.1 * ((x - 1) ** 2 + y**2)) * np.cos(0.7 * x)


def grad_exact(x, y):
    E = np.exp(-0.1 * ((x - 1) ** 2 + y**2))
    c, s = np.cos(0.7 * x), np.sin(0.7 * x)
    return -0.2 * (x - 1) * E * c - 0.7 * E * s, -0.2 * y * E * c


def laplacian_exact(x, y):
    E = np.exp(-0.1 * ((x - 1) ** 2 + y**2))
    c, s = np.cos(0.7 * x), np.sin(0.7 * x)
    Ex, Exx, Eyy = -0.2 * (x - 1) * E, (-0.2 + 0.04 * (x - 1) ** 2) * E, (-0.2 + 0.04 * y**2) * E
    return Exx * c - 1.4 * Ex * s - 0.49 * E * c + Eyy * c
