"""Boxes the world's model lacks, scheduled on the cell's clock (the scene's `obstacles`), and
the cell's perception of the table (`perception_period_s`).

Each box is a MuJoCo mocap body: real in the physics (the arm collides with it and cannot push
it away), parked far above the cell until it appears, then moved at its velocity for its
`moves_for_s` and left where it stops. Every `perception_period_s` of simulated time the cell
reports the boxes that have appeared in `wismo_detected_boxes`, their poses read from MuJoCo.
"""

import sys

import mujoco
import numpy as np

# Where a box waits before it appears: far above anything the arm reaches.
PARKED_M = (0.0, 0.0, 50.0)


class Obstacles:
    def __init__(self, scene):
        self.boxes = list(scene.get("obstacles", []))
        self.period_s = scene.get("perception_period_s")
        if self.period_s is not None and not self.period_s > 0:
            raise ValueError(f"perception_period_s must be > 0, not {self.period_s}")
        for b in self.boxes:
            if any(s <= 0 for s in b["size_m"]) or b["moves_for_s"] < 0:
                raise ValueError(f"obstacle `{b['name']}`: sizes > 0 and moves_for_s >= 0")
        self.next_scan_s = 0.0
        self.mocap = []
        self.geoms = set()
        # The (robot link, box) pairs that touched.
        self.touched = set()

    def add_to(self, world):
        for b in self.boxes:
            body = world.add_body(name=b["name"], pos=list(PARKED_M), mocap=True)
            body.add_geom(
                name=b["name"],
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[s / 2 for s in b["size_m"]],
                condim=3,
            )

    def bind(self, model):
        self.mocap = [int(model.body_mocapid[model.body(b["name"]).id]) for b in self.boxes]
        self.body_ids = [model.body(b["name"]).id for b in self.boxes]
        self.geoms = {model.geom(b["name"]).id for b in self.boxes}

    def centre_at(self, b, t):
        if t < b["appear_s"]:
            return None
        moved = min(t - b["appear_s"], b["moves_for_s"])
        return np.asarray(b["centre_m"], dtype=float) + moved * np.asarray(b["velocity_m_s"], dtype=float)

    def update(self, data):
        """Puts every box where its schedule has it at the data's time."""
        for b, k in zip(self.boxes, self.mocap):
            c = self.centre_at(b, float(data.time))
            data.mocap_pos[k] = PARKED_M if c is None else c

    def record_touches(self, model, data, robot_ids):
        if not self.geoms:
            return
        for i in range(data.ncon):
            c = data.contact[i]
            for g, other in ((c.geom1, c.geom2), (c.geom2, c.geom1)):
                body = int(model.geom_bodyid[other])
                if g in self.geoms and body in robot_ids:
                    touch = (model.body(body).name, model.geom(g).name)
                    if touch not in self.touched:
                        # Said once per pair, on stderr (the test's log).
                        print(f"cell: {touch[0]} touched {touch[1]} at {data.time:.3f} s", file=sys.stderr)
                    self.touched.add(touch)

    def scan(self, model, data):
        """The `wismo_detected_boxes` message due at the data's time, or None."""
        t = float(data.time)
        if self.period_s is None or t + 1e-9 < self.next_scan_s:
            return None
        while self.next_scan_s <= t + 1e-9:
            self.next_scan_s += self.period_s
        boxes = []
        for b, body in zip(self.boxes, self.body_ids):
            if t < b["appear_s"]:
                continue
            g = model.geom(b["name"])
            boxes.append(
                {
                    "id": b["name"],
                    "centre_m": [float(x) for x in data.xpos[body]],
                    "half_extents_m": [float(x) for x in g.size],
                }
            )
        sec = int(t)
        return {
            "type": "wismo_detected_boxes",
            "header": {
                "stamp": {"sec": sec, "nanosec": min(int(round((t - sec) * 1e9)), 999_999_999)},
                "frame_id": "base_link",
            },
            "boxes": boxes,
        }
