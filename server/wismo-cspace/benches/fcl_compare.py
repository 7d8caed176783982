#!/usr/bin/env python3
"""Replays exported robot motions against the same shapes with FCL (python-fcl, the collision
library MoveIt uses) and prints one JSON line with FCL's verdicts, least clearances and times.

Input (written by `cargo run --release -p wismo-cspace --example exact_compare`): per motion the
moving robot primitives, their world poses at every configuration the exact check tests, and the
obstacles. Two replays per motion, both over the same configurations and pairs:

- `pairwise`: `fcl.distance` for every primitive × obstacle at every configuration (what the
  reference sampler does with parry);
- `managed`: FCL's broad phase, a `DynamicAABBTreeCollisionManager` per side, updated per
  configuration and queried with `manager.distance` (FCL's own culling; its callback is Python).

Distances of penetrating pairs (FCL reports -1 without signed distance) count as 0, as parry's do.
Times exclude building the FCL objects and transforms from JSON; they include Python's call cost.
"""
import json
import sys
import time

import fcl
import numpy as np
from fcl_shapes import geometry, transform


def replay(motion, obstacles, repeats):
    shapes = [geometry(s) for s in motion["colliders"]]
    robot = [fcl.CollisionObject(g, fcl.Transform()) for g in shapes]
    obs = [fcl.CollisionObject(geometry(o), transform(o["pose"])) for o in obstacles]
    frames = [[transform(p) for p in sample] for sample in motion["poses"]]
    req = fcl.DistanceRequest()

    def pairwise():
        least = float("inf")
        contacts = 0
        for sample in frames:
            for obj, tf in zip(robot, sample):
                obj.setTransform(tf)
                for o in obs:
                    d = fcl.distance(obj, o, req, fcl.DistanceResult())
                    if d <= 0.0:
                        d = 0.0
                        contacts += 1
                    least = min(least, d)
        return least, contacts

    rmgr = fcl.DynamicAABBTreeCollisionManager()
    rmgr.registerObjects(robot)
    rmgr.setup()
    omgr = fcl.DynamicAABBTreeCollisionManager()
    omgr.registerObjects(obs)
    omgr.setup()

    def managed():
        least = float("inf")
        for sample in frames:
            for obj, tf in zip(robot, sample):
                obj.setTransform(tf)
            rmgr.update()
            data = fcl.collision_data.DistanceData()
            rmgr.distance(omgr, data, fcl.defaultDistanceCallback)
            least = min(least, max(data.result.min_distance, 0.0))
        return least

    out = {"name": motion["name"]}
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        least, contacts = pairwise()
        times.append(time.perf_counter() - t)
    out["pairwise_s"] = sorted(times)[len(times) // 2]
    out["pairwise_min_clearance_m"] = least
    out["pairwise_free"] = contacts == 0
    out["queries"] = len(frames) * len(robot) * len(obs)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        least_m = managed()
        times.append(time.perf_counter() - t)
    out["managed_s"] = sorted(times)[len(times) // 2]
    out["managed_min_clearance_m"] = least_m
    out["managed_free"] = least_m > 0.0
    # FCL's own cost per query without the loop: one pair, many calls.
    obj, o = robot[0], obs[0]
    n = 2000
    t = time.perf_counter()
    for _ in range(n):
        fcl.distance(obj, o, req, fcl.DistanceResult())
    out["per_query_s"] = (time.perf_counter() - t) / n
    return out


def main():
    doc = json.load(open(sys.argv[1]))
    repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 5
    results = [replay(m, doc["obstacles"], repeats) for m in doc["motions"]]
    print(json.dumps({"fcl_version": getattr(fcl, "__version__", "?"), "motions": results}))


if __name__ == "__main__":
    main()
