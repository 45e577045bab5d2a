#!/usr/bin/python3
"""Independent reference for camera_test's Intrinsics.DistortionMatchesTextbookReference.

The Brown-Conrady projection written out from the textbook formula (Brown 1966; the
p1/p2 ordering of OpenCV's documentation), evaluated with numpy in long double. Not derived
from skyreg's code. Prints the C++ table the test holds; re-run with /usr/bin/python3.
"""
import numpy as np

CASES = {
    # name: (fx, fy, cx, cy, k1, k2, k3, p1, p2)
    "all": (1500.5, 1498.25, 640.3, 479.7, -0.21, 0.083, -0.027, 1.3e-3, -8.7e-4),
    "k2_only": (1500.5, 1498.25, 640.3, 479.7, 0.0, 0.083, 0.0, 0.0, 0.0),
    "k3_only": (1500.5, 1498.25, 640.3, 479.7, 0.0, 0.0, -0.027, 0.0, 0.0),
    "mirrored": (-2200.0, 2201.5, 1023.5, 767.5, 0.05, -0.31, 0.44, -2.0e-4, 6.0e-4),
}
POINTS = [(0.31, -0.22, 1.0), (-0.52, 0.41, 1.3), (0.05, 0.61, 0.9), (-0.7, -0.3, 1.1),
          (0.0, 0.0, 2.0)]

def project(params, p):
    fx, fy, cx, cy, k1, k2, k3, p1, p2 = (np.longdouble(v) for v in params)
    x, y, z = (np.longdouble(v) for v in p)
    xn, yn = x / z, y / z
    r2 = xn * xn + yn * yn
    radial = 1 + k1 * r2 + k2 * r2 ** 2 + k3 * r2 ** 3
    xd = xn * radial + 2 * p1 * xn * yn + p2 * (r2 + 2 * xn * xn)
    yd = yn * radial + p1 * (r2 + 2 * yn * yn) + 2 * p2 * xn * yn
    return fx * xd + cx, fy * yd + cy

for name, params in CASES.items():
    for p in POINTS:
        u, v = project(params, p)
        print('    {"%s", {%s}, {%r, %r, %r}, %.12f, %.12f},' % (
            name, ", ".join(repr(v) for v in params), p[0], p[1], p[2], u, v))
