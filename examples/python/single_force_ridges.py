"""Where one moving force's DIF peaks: the ratios alpha = omega_s / omega_b of the local maxima of
the mid-span deflection's and strain's dynamic increment over a crossing (docs/physics.md §6.1).

Closed-form modal responses of a simply supported beam (mode j: omega_j = j^2 omega_b, load
sin(j omega_s t), damping ratio zeta, from rest), summed at mid-span; the strain weighs mode j
by j^2 (curvature). Prints, per quantity and mode count, the four highest ratios with a local
maximum and their DIF.

    python3 examples/python/single_force_ridges.py
"""
import numpy as np
from scipy.signal import argrelmax


def dif(alpha, modes, zeta=0.02, quantity="u", steps=4000):
    """DIF (max over the crossing / static at mid-span, minus 1) of one force at ratio alpha."""
    t = np.linspace(0, np.pi / alpha, steps)  # omega_b = 1: omega_s t runs from 0 to pi
    total = np.zeros_like(t)
    static = 0.0
    for j in range(1, modes + 1):
        w, W = j * j, j * alpha
        D = (w * w - W * W) ** 2 + (2 * zeta * w * W) ** 2
        A, B = (w * w - W * W) / D, -2 * zeta * w * W / D
        wd = w * np.sqrt(1 - zeta * zeta)
        C1 = -B
        C2 = (zeta * w * C1 - A * W) / wd
        q = A * np.sin(W * t) + B * np.cos(W * t) + np.exp(-zeta * w * t) * (C1 * np.cos(wd * t) + C2 * np.sin(wd * t))
        s = np.sin(j * np.pi / 2)
        weight = (j * j if quantity == "strain" else 1.0) * s
        total += weight * q
        static += weight * s / (w * w)
    return total.max() / static - 1


alphas = np.linspace(0.03, 0.2, 3401)
for quantity, modes in [("deflection", 5), ("deflection", 50), ("strain", 5), ("strain", 200)]:
    d = np.array([dif(a, modes, quantity=quantity) for a in alphas])
    top = sorted(argrelmax(d)[0], key=lambda i: -alphas[i])[:4]
    print(f"{quantity}, {modes} modes: alpha = {[round(float(alphas[i]), 4) for i in top]}, "
          f"DIF = {[round(float(d[i]), 4) for i in top]}")
