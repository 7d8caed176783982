"""The shapes and poses of the FCL replay scripts (`completeness_fcl.py`, `fcl_compare.py`) as
python-fcl objects.

A shape is `{"kind": "capsule"|"cylinder", "radius_m", "half_length_m"}` (along z),
`{"kind": "box", "half_extents_m"}` or `{"kind": "sphere", "radius_m"}`; a pose is
`[x, y, z, qx, qy, qz, qw]`.
"""
import fcl
import numpy as np


def geometry(s):
    k = s["kind"]
    if k == "capsule":
        return fcl.Capsule(s["radius_m"], 2.0 * s["half_length_m"])
    if k == "cylinder":
        return fcl.Cylinder(s["radius_m"], 2.0 * s["half_length_m"])
    if k == "box":
        h = s["half_extents_m"]
        return fcl.Box(2.0 * h[0], 2.0 * h[1], 2.0 * h[2])
    if k == "sphere":
        return fcl.Sphere(s["radius_m"])
    raise ValueError(f"unknown shape kind {k!r}")


def transform(pose):
    """pose = [x, y, z, qx, qy, qz, qw] (a z-axis shape frame, as FCL's capsule/cylinder)."""
    x, y, z, qx, qy, qz, qw = pose
    return fcl.Transform(np.array([qw, qx, qy, qz]), np.array([x, y, z]))
