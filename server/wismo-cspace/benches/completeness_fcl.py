#!/usr/bin/env python3
"""Replays the workbench's planned motions against the same obstacles with FCL (python-fcl, the
collision library MoveIt uses) and prints one JSON line: how many configurations it replayed and
every motion in which FCL finds a collision.

Input (written by the completeness benchmark, `cargo run --release -p wismo-cspace --example
completeness`, and by `tests/completeness.rs`): JSON lines from the file named by the first
argument, or from stdin if it is `-`, so that thousands of motions stream through without a
file of gigabytes:

- `{"type": "robot", "colliders": [shape, ...]}`: the robot's moving primitives (each with its
  `link`), in the order of every pose list that follows;
- `{"type": "cell", "cell": name, "obstacles": [shape with "pose" and "name", ...]}`: the
  obstacles of the motions that follow;
- `{"type": "motion", "name": name, "control": bool, "poses": [[pose per collider], ...]}`: the
  primitives' world poses at every configuration the exact check tests. A control is a
  configuration known to penetrate an obstacle: FCL must report it (else the replay is blind).

Shapes are `{"kind": "capsule"|"cylinder", "radius_m", "half_length_m"}` (along z),
`{"kind": "box", "half_extents_m"}` or `{"kind": "sphere", "radius_m"}`; a pose is
`[x, y, z, qx, qy, qz, qw]`. Pairs whose bounding balls are apart (numpy, all configurations at
once) cannot collide and are not given to FCL; every other pair is tested with `fcl.collide`.
"""
import json
import sys

import fcl
import numpy as np
from fcl_shapes import geometry, transform


def bounding_radius(s):
    """The radius of a ball about the shape's origin that holds the shape."""
    k = s["kind"]
    if k == "capsule":
        return s["radius_m"] + s["half_length_m"]
    if k == "cylinder":
        return float(np.hypot(s["radius_m"], s["half_length_m"]))
    if k == "box":
        return float(np.linalg.norm(s["half_extents_m"]))
    return s["radius_m"]


def main():
    source = sys.stdin if sys.argv[1] == "-" else open(sys.argv[1])
    colliders = []
    links = []
    radii = None
    obstacles = []
    out = {
        "fcl_version": getattr(fcl, "__version__", "?"),
        "motions": 0,
        "samples": 0,
        "pair_tests": 0,
        "colliding": [],
        "controls": 0,
        "controls_missed": [],
    }
    request = fcl.CollisionRequest()
    for line in source:
        if not line.strip():
            continue
        doc = json.loads(line)
        kind = doc["type"]
        if kind == "robot":
            colliders = [fcl.CollisionObject(geometry(s), fcl.Transform()) for s in doc["colliders"]]
            links = [s.get("link", "?") for s in doc["colliders"]]
            radii = np.array([bounding_radius(s) for s in doc["colliders"]])
        elif kind == "cell":
            obstacles = [
                (o["name"], fcl.CollisionObject(geometry(o), transform(o["pose"])))
                for o in doc["obstacles"]
            ]
            o_centres = np.array([o["pose"][:3] for o in doc["obstacles"]]).reshape(-1, 3)
            o_radii = np.array([bounding_radius(o) for o in doc["obstacles"]])
        elif kind == "motion":
            poses = np.array(doc["poses"], dtype=float).reshape(-1, len(colliders), 7)
            control = doc.get("control", False)
            if control:
                out["controls"] += 1
            else:
                out["motions"] += 1
                out["samples"] += poses.shape[0]
            if not obstacles:
                if control:
                    out["controls_missed"].append(doc["name"])
                continue
            # Ball cull: (sample, collider, obstacle) triples whose balls overlap.
            gap = (
                np.linalg.norm(poses[:, :, None, :3] - o_centres[None, None, :, :], axis=-1)
                - radii[None, :, None]
                - o_radii[None, None, :]
            )
            found = None
            for s, c, o in zip(*np.nonzero(gap <= 0.0)):
                out["pair_tests"] += 1
                obj = colliders[c]
                obj.setTransform(transform(poses[s, c]))
                if fcl.collide(obj, obstacles[o][1], request, fcl.CollisionResult()) > 0:
                    found = (int(s), links[c], obstacles[o][0])
                    break
            if control:
                if found is None:
                    out["controls_missed"].append(doc["name"])
            elif found is not None:
                out["colliding"].append(
                    {"name": doc["name"], "sample": found[0], "link": found[1], "obstacle": found[2]}
                )
        else:
            raise ValueError(f"unknown line type {kind!r}")
    print(json.dumps(out))


if __name__ == "__main__":
    main()
