"""Independent reference of the PIP (BRIEF §1) and the surfaces of issue 3,
written from the formulas alone, for checking `pointfoot plan` with scipy.

Only numpy and scipy are needed.
"""

import math

import numpy as np
from scipy.integrate import solve_ivp

G = 9.81


def surface(spec):
    """(h, hx, hy, hxx, hxy, hyy) as a function of (x, y) for a {kind, params} spec."""
    kind = spec["kind"]
    p = spec.get("params") or {}
    if kind == "flat":
        z0 = p.get("z0", 0.85)
        return lambda x, y: (z0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if kind == "plane":
        z0, a, b = p.get("z0", 0.85), p.get("slope_x", 0.0), p.get("slope_y", 0.0)
        return lambda x, y: (z0 + a * x + b * y, a, b, 0.0, 0.0, 0.0)
    if kind == "waves":
        z0, amp = p.get("z0", 0.85), p.get("amplitude", 0.03)
        kx, ky = p.get("kx", 3.0), p.get("ky", 3.0)
        fx, fy = p.get("phase_x", 0.0), p.get("phase_y", 1.0)

        def waves(x, y):
            sa, ca = math.sin(kx * x + fx), math.cos(kx * x + fx)
            sb, cb = math.sin(ky * y + fy), math.cos(ky * y + fy)
            return (
                z0 + amp * sa * sb,
                amp * kx * ca * sb,
                amp * ky * sa * cb,
                -amp * kx * kx * sa * sb,
                amp * kx * ky * ca * cb,
                -amp * ky * ky * sa * sb,
            )

        return waves
    if kind == "platform":
        z0, rise = p.get("z0", 0.85), p.get("rise", 0.07)
        d = np.array(p.get("direction", [1.0, 0.0]), dtype=float)
        d = d / np.linalg.norm(d)
        start, ramp, top = p.get("start", 0.5), p.get("ramp", 0.3), p.get("top", 0.6)
        k = math.pi / ramp

        def profile(s):
            if s <= start or s >= start + 2 * ramp + top:
                return 0.0, 0.0, 0.0
            if s < start + ramp:
                u = k * (s - start)
                return rise * (1 - math.cos(u)) / 2, rise * k * math.sin(u) / 2, rise * k * k * math.cos(u) / 2
            if s <= start + ramp + top:
                return rise, 0.0, 0.0
            u = k * (s - start - ramp - top)
            return rise * (1 + math.cos(u)) / 2, -rise * k * math.sin(u) / 2, -rise * k * k * math.cos(u) / 2

        def platform(x, y):
            f, f1, f2 = profile(d[0] * x + d[1] * y)
            return (z0 + f, f1 * d[0], f1 * d[1], f2 * d[0] ** 2, f2 * d[0] * d[1], f2 * d[1] ** 2)

        return platform
    raise ValueError(f"no reference for surface kind {kind}")


def integrate(surf, foot, state, duration):
    """Integrate the PIP from state (x, xd, y, yd) for `duration` s with scipy DOP853."""

    def rhs(_t, s):
        x, xd, y, yd = s
        h, hx, hy, hxx, hxy, hyy = surf(x, y)
        q = hxx * xd * xd + 2 * hxy * xd * yd + hyy * yd * yd
        lam = (G + q) / (h - foot[2] - hx * (x - foot[0]) - hy * (y - foot[1]))
        return [xd, lam * (x - foot[0]), yd, lam * (y - foot[1])]

    if duration <= 0:
        return np.array(state, dtype=float)
    sol = solve_ivp(rhs, (0.0, duration), state, method="DOP853", rtol=1e-12, atol=1e-13)
    assert sol.success, sol.message
    return sol.y[:, -1]


def reversal_velocities(surf, foot, switch, t_reversal):
    """[xd(t'x), yd(t'y)] after the switch with stance `foot`."""
    ax = integrate(surf, foot, switch, t_reversal[0])
    ay = integrate(surf, foot, switch, t_reversal[1])
    return np.array([ax[1], ay[3]])
