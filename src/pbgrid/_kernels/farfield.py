"""Numba kernel of the far-field representation (`pbgrid.farfield`).

For each mid-plane point r the potential phi(r) and its derivative along the mid-plane
direction e, from phi and dphi/dn on the contour's quadrature nodes:

    phi(r)     = sum_k w_k [G dphi/dn_k - phi_k dG/dn_k],   G = K0(rho) / (2 pi)
    e.grad phi = sum_k w_k [e.grad G dphi/dn_k - phi_k e.grad dG/dn_k]

with dG/dn' = K1 (d . n') / (2 pi rho), e.grad G = -K1 (d . e) / (2 pi rho) and
e.grad dG/dn' = [-K2 (d . e)(d . n') / rho^2 + K1 (e . n') / rho] / (2 pi), d = r - r'
(K2 = K0 + 2 K1 / rho). Every term is scaled by exp(rho_min) so that nothing underflows.
The Bessel functions come from tables of sqrt(rho) exp(rho) K_nu(rho) on a uniform grid
in 1/rho (rho >= 1), linearly interpolated.
"""

from __future__ import annotations

import math

from numba import prange

from ._config import pjit


@pjit
def midplane_field(rx, ry, ex, ey, px, py, nx, ny, w, phi, dphi_dn, rho_min, k0_table,
                   k1_table, out_phi, out_dphi):
    """Fill out_phi[i], out_dphi[i] (scaled by exp(rho_min)) at the points (rx, ry)."""
    m = rx.size
    n = px.size
    steps = k0_table.size - 1
    inv_two_pi = 1.0 / (2.0 * math.pi)
    for i in prange(m):
        acc = 0.0
        acc_d = 0.0
        for k in range(n):
            dx = rx[i] - px[k]
            dy = ry[i] - py[k]
            rho = math.sqrt(dx * dx + dy * dy)
            s = 1.0 / rho
            t = s * steps
            j = min(int(t), steps - 1)
            f = t - j
            scale = math.sqrt(s) * math.exp(rho_min - rho) * inv_two_pi
            k0 = (k0_table[j] * (1.0 - f) + k0_table[j + 1] * f) * scale
            k1 = (k1_table[j] * (1.0 - f) + k1_table[j + 1] * f) * scale
            k2 = k0 + 2.0 * k1 * s
            dn = dx * nx[k] + dy * ny[k]
            de = dx * ex + dy * ey
            en = nx[k] * ex + ny[k] * ey
            acc += w[k] * (k0 * dphi_dn[k] - k1 * dn * s * phi[k])
            acc_d += w[k] * (-k1 * de * s * dphi_dn[k]
                             - (-k2 * de * dn * s * s + k1 * en * s) * phi[k])
        out_phi[i] = acc
        out_dphi[i] = acc_d
