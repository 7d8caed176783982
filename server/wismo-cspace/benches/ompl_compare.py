"""OMPL RRT-Connect on the c-space grid exported by `examples/bench_table.rs`.

Usage: python3 ompl_compare.py grid.json  ->  prints one JSON line with per-query medians.

The state is the wrist centre (r [m], phi [rad] in (-pi, pi], z [m]); J1's limits make the free
c-space non-cyclic, so a plain real-vector space is exact here. A state is valid iff its grid cell
is free in the exported bitmap (the same map MINPOT plans on). Motions are checked by OMPL's
discrete validator at 0.2 % of the space extent (about 1.5 cm). Time is the wall-clock time of `solve()` after
`setup()` to the first solution (OMPL's own figure is reported too); length is the first path's wrist travel in metres (not simplified).
"""
import json
import math
import statistics
import sys
import time

from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

RUNS = 50


def main(path):
    g = json.load(open(path))
    n_r, n_phi, n_z = g["n_r"], g["n_phi"], g["n_z"]
    dr, dz, z0 = g["dr_m"], g["dz_m"], g["z0_m"]
    dphi = 2 * math.pi / n_phi
    free = bytes.fromhex(g["free_hex"])

    def is_free_cell(r, p, z):
        if r < 0 or z < 0 or r >= n_r or z >= n_z:
            return False
        i = (z * n_r + r) * n_phi + (p % n_phi)
        return (free[i >> 3] >> (i & 7)) & 1 == 1

    def valid(s):
        r = int(math.floor(s[0] / dr))
        p = int(math.floor((s[1] % (2 * math.pi)) / dphi))
        z = int(math.floor((s[2] - z0) / dz))
        return is_free_cell(r, p, z)

    def wrap(a):
        return (a + math.pi) % (2 * math.pi) - math.pi

    def centre(c):
        r, p, z = c
        return ((r + 0.5) * dr, wrap((p + 0.5) * dphi), z0 + (z + 0.5) * dz)

    def xyz(s):
        return (s[0] * math.cos(s[1]), s[0] * math.sin(s[1]), s[2])

    def length(states):
        total = 0.0
        for a, b in zip(states, states[1:]):
            for k in range(16):
                t0, t1 = k / 16, (k + 1) / 16
                pa = xyz([a[i] + t0 * (b[i] - a[i]) for i in range(3)])
                pb = xyz([a[i] + t1 * (b[i] - a[i]) for i in range(3)])
                total += math.dist(pa, pb)
        return total

    ou.setLogLevel(ou.LOG_NONE)
    results = []
    for q in g["queries"]:
        times, lengths, own = [], [], []
        for seed in range(RUNS):
            ou.RNG.setSeed(seed + 1)
            sp = ob.RealVectorStateSpace(3)
            b = ob.RealVectorBounds(3)
            b.setLow(0, 0.0)
            b.setHigh(0, n_r * dr)
            b.setLow(1, -math.pi)
            b.setHigh(1, math.pi)
            b.setLow(2, z0)
            b.setHigh(2, z0 + n_z * dz)
            sp.setBounds(b)
            ss = og.SimpleSetup(sp)
            ss.setStateValidityChecker(valid)
            ss.getSpaceInformation().setStateValidityCheckingResolution(0.002)
            s, t = sp.allocState(), sp.allocState()
            for i, v in enumerate(centre(q["start"])):
                s[i] = v
            for i, v in enumerate(centre(q["goal"])):
                t[i] = v
            ss.setStartAndGoalStates(s, t)
            ss.setPlanner(og.RRTConnect(ss.getSpaceInformation()))
            ss.setup()
            t0 = time.perf_counter()
            ss.solve(5.0)
            wall = time.perf_counter() - t0
            if not ss.haveExactSolutionPath():
                continue
            times.append(wall)
            own.append(ss.getLastPlanComputationTime())
            p = ss.getSolutionPath()
            states = [[p.getState(i)[k] for k in range(3)] for i in range(p.getStateCount())]
            lengths.append(length(states))
        results.append({
            "name": q["name"],
            "solved": len(times),
            "median_time_s": statistics.median(times) if times else None,
            "median_length_m": statistics.median(lengths) if lengths else None,
            "median_ompl_reported_s": statistics.median(own) if own else None,
            "min_time_s": min(times) if times else None,
        })
    import importlib.metadata as md
    print(json.dumps({"version": "ompl " + md.version("ompl"), "runs": RUNS, "queries": results}))


if __name__ == "__main__":
    main(sys.argv[1])
