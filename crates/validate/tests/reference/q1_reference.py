"""Independent Q1 (Ferrari-Canny epsilon) values for crates/validate/tests/q1.rs.

Written from the definition in crates/validate/src/q1.rs (DexGraspBench's q1.py convention:
unnormalised pyramid edges n + mu (sin t t1 + cos t t2), torques about the contacts' centroid
divided by their mean radius, hull of the wrenches plus the origin, epsilon = smallest facet
distance to the origin). The hull is scipy.spatial.ConvexHull (Qhull, options "Qt Qx").

Run: python3 crates/validate/tests/reference/q1_reference.py   (numpy, scipy)
Printed with scipy 1.17.1 (the values tests/q1.rs compares against):
    cube_faces_mu03 0.244948974278
    sphere_tetra_mu05 0.343027458568
"""

import numpy as np
from scipy.spatial import ConvexHull


def tangent_basis(n):
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t1 = np.cross(n, helper)
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(n, t1)
    return t1, t2


def q1(points, inward_normals, mu, edges=8):
    points = np.asarray(points, dtype=float)
    centroid = points.mean(axis=0)
    radius = np.linalg.norm(points - centroid, axis=1).mean()
    wrenches = []
    for p, n in zip(points, inward_normals):
        n = np.asarray(n, dtype=float)
        n = n / np.linalg.norm(n)
        t1, t2 = tangent_basis(n)
        lever = (p - centroid) / radius
        for k in range(edges):
            theta = 2.0 * np.pi * k / edges
            f = n + mu * (np.sin(theta) * t1 + np.cos(theta) * t2)
            wrenches.append(np.concatenate([f, np.cross(lever, f)]))
    wrenches.append(np.zeros(6))
    hull = ConvexHull(np.array(wrenches), qhull_options="Qt Qx")
    # scipy's facet equations are [unit normal, offset]; distance of the origin = |offset|.
    return min(abs(eq[6]) / np.linalg.norm(eq[:6]) for eq in hull.equations)


def main():
    h = 0.03
    cube_points = [(h, 0, 0), (-h, 0, 0), (0, h, 0), (0, -h, 0), (0, 0, h), (0, 0, -h)]
    cube_normals = [(-np.array(p) / h) for p in cube_points]
    print("cube_faces_mu03 %.12g" % q1(cube_points, cube_normals, 0.3))

    # Four contacts on a sphere of radius 5 cm at the vertices of a regular tetrahedron.
    r = 0.05
    tetra = np.array([(1, 1, 1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1)], dtype=float)
    tetra /= np.linalg.norm(tetra, axis=1, keepdims=True)
    print("sphere_tetra_mu05 %.12g" % q1(r * tetra, -tetra, 0.5))


if __name__ == "__main__":
    main()
