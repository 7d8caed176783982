//! Leaving a start, or entering a goal, that is exactly free but lies in a conservatively
//! forbidden cell.
//!
//! The map is conservative: a cell is free only if the arm, padded, is free for *every* wrist
//! position in it, so a pose a few centimetres from an obstacle (exactly free) can lie in a
//! forbidden cell. Rather than refuse every motion from such a pose, the planner leaves it by a
//! short straight wrist motion (the hand keeps its orientation) into a nearby free cell, proven
//! free by the exact check (obstacles, floor, pedestal, self-contact), and plans the c-space path
//! from there; the goal is entered the same way from a free cell near it. Only these two end
//! pieces may cross forbidden cells, and the answer marks them ([`EndMotion`]).

use wismo_robot::math::wrap_angle;
use wismo_robot::{Joints, KinematicState, Point3};

use crate::branch::{ConfigurationClearance, configuration_clearance};
use crate::grid::{CCell, GridSpec};
use crate::lattice::{
    ExactWorld, Key, MAX_EXACT_EDGES, MAX_REPAIRS, NODE_MARGIN_M, SearchWorld, back_chain,
    continuous, lattice_point, neighbours, tool_at, xyz_dist,
};
use crate::plan::{Forbidden, GridView};
use wismo_robot::Cyl;

/// Which end of a motion.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum End {
    /// Where the motion begins.
    Start,
    /// Where it ends.
    Goal,
}

impl std::fmt::Display for End {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Start => "start",
            Self::Goal => "goal",
        })
    }
}

/// A short wrist motion (straight, or a polyline found on a lattice around the end) between an
/// exactly free start (or goal) that lies in a forbidden cell and a point inside a free cell
/// nearby, the hand pointing down as on the c-space path, proven free by the exact check.
#[derive(Clone, Debug, PartialEq)]
pub struct EndMotion {
    /// `Start`: an escape from the start; `Goal`: an approach into the goal.
    pub end: End,
    /// The exact start or goal, wrist centre in the world frame, metres.
    pub exact_wrist_m: [f64; 3],
    /// The point in the free cell where the c-space path begins (escape) or ends (approach),
    /// wrist centre in the world frame, metres.
    pub cell_wrist_m: [f64; 3],
    /// The free cell (of the grid the path was planned on).
    pub cell: CCell,
    /// The wrist positions between the two, in the order the arm passes them (world frame,
    /// metres; empty for a straight motion).
    pub via_m: Vec<[f64; 3]>,
    /// Length of the wrist motion, metres.
    pub length_m: f64,
    /// Least clearance along it (obstacles, floor, pedestal), from the exact check, metres.
    pub min_clearance_m: f64,
    /// Why the exact end's own cell is forbidden on the map.
    pub forbidden: Forbidden,
}

/// Why an end cannot be left or entered.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum EndRefusal {
    /// The end configuration itself collides (exactly): (link, what, signed distance).
    InCollision {
        link: String,
        with: String,
        distance_m: f64,
    },
    /// No configuration holds the hand there on this branch (reach or joint limits).
    OutOfReach { why: String },
    /// Exactly free, but no straight motion to a nearby free cell is: clearance at the end.
    NoEscape {
        clearance: ConfigurationClearance,
        radius_m: f64,
    },
}

/// How far (in cells of the grid, each way in r and z, and the same arc length in φ) free
/// cells are looked for around a forbidden end.
const SEARCH_CELLS: i32 = 6;

/// Within this much wrist travel of its exact end an end motion may pass as close to obstacles
/// as is exactly free (the reach of MoveIt's start-state repair); beyond, it keeps the map's
/// padding, as the gross path does. Straight end motions stay inside it.
pub const END_ZONE_M: f64 = 0.10;

/// The longest end motion, metres of wrist travel: out of the end zone (with the padding) to
/// the first free cell, which lies the padding, a cell and the links' sweep across a cell from
/// the obstacles.
pub const MAX_END_MOTION_M: f64 = 0.35;

/// Lattice nodes measured before the search gives up (each is one IK and one exact clearance;
/// they bound the time a hopeless end costs).
const MAX_LATTICE_NODES: usize = 3000;

/// The lattice's spacing: half the grid's smaller cell side, within these bounds, metres.
const MIN_LATTICE_STEP_M: f64 = 0.02;
const MAX_LATTICE_STEP_M: f64 = 0.05;

/// Exactly checked candidates tried before giving up on an end.
const MAX_CHECKED: usize = 16;

/// Fraction of a cell's size by which the entry point is moved inside the cell, so that it
/// lies in that cell whatever the rounding.
const INSET: f64 = 0.1;

/// What an end-motion search reads: the robot, the exact world, the hand's yaw and the branch.
pub(crate) struct EndContext<'a> {
    /// The motion's other end (escapes toward it are tried among the first).
    pub toward: Option<Cyl>,
    /// Whether to search the lattice where no straight end motion is free.
    pub lattice: bool,
    /// The robot, the exact world and the map's padding.
    pub world: SearchWorld<'a>,
    pub yaw_offset_rad: f64,
    pub branch: KinematicState,
}

impl EndContext<'_> {
    /// Free cells near `p` (whose own cell `cell` is forbidden) with the point of each nearest
    /// `p`, nearest first, and the first few whose straight motion to or from `p` the exact check
    /// proves free. Returns at most `wanted` end motions, or the refusal if there are none.
    pub(crate) fn end_motions(
        &self,
        view: &impl GridView,
        end: End,
        p: &Point3,
        cell: CCell,
        wanted: usize,
    ) -> Result<Vec<EndMotion>, EndRefusal> {
        let spec = *view.spec();
        let exact = Cyl::from_xyz([p.x, p.y, p.z]);
        let q_end = self
            .world
            .robot
            .ik_tool(
                &tool_at(self.world.robot, p, exact.phi_rad + self.yaw_offset_rad),
                self.branch,
            )
            .map_err(|e| EndRefusal::OutOfReach { why: e.to_string() })?;
        let clearance = configuration_clearance(
            self.world.robot,
            self.world.gripper_width_m,
            self.world.obstacles,
            self.world.floor_z_m,
            &q_end,
        );
        if let Some((a, b)) = &clearance.self_contact {
            return Err(EndRefusal::InCollision {
                link: a.clone(),
                with: b.clone(),
                distance_m: 0.0,
            });
        }
        if let Some((link, with, d)) = &clearance.nearest
            && *d <= 0.0
        {
            return Err(EndRefusal::InCollision {
                link: link.clone(),
                with: with.clone(),
                distance_m: *d,
            });
        }
        let forbidden = view.why_forbidden(cell);
        let world = self.exact_world();
        let mut found = Vec::new();
        let mut tries = candidates(view, &spec, exact, cell);
        tries.retain(|t| t.0 <= END_ZONE_M);
        tries.truncate(MAX_CHECKED);
        // The first free cells on the straight line toward the other end: where a person
        // would move the hand, and not all on the near side of the nearest obstacle.
        if let Some(t) = self.toward {
            let (a, b) = (exact.to_xyz(), t.to_xyz());
            let len = xyz_dist(a, b);
            let mut s = 0.5 * spec.dr_m.min(spec.dz_m);
            let mut taken = 0;
            while s < len.min(END_ZONE_M) && taken < 3 {
                let f = s / len;
                let mut q = Cyl::from_xyz([
                    a[0] + f * (b[0] - a[0]),
                    a[1] + f * (b[1] - a[1]),
                    a[2] + f * (b[2] - a[2]),
                ]);
                q.phi_rad = exact.phi_rad + wrap_angle(q.phi_rad - exact.phi_rad);
                if let Some(c) = spec.ccell_at(q)
                    && c != cell
                    && view.is_free(c)
                    && tries.iter().all(|t| t.1 != c)
                {
                    tries.insert(taken, (s, c, q));
                    taken += 1;
                }
                s += 0.5 * spec.dr_m.min(spec.dz_m);
            }
        }
        for (d, c, q) in tries {
            if let Some(clear) = self.line_clearance(&world, end, &[exact, q], 0.0) {
                found.push(EndMotion {
                    end,
                    exact_wrist_m: exact.to_xyz(),
                    cell_wrist_m: q.to_xyz(),
                    cell: c,
                    via_m: Vec::new(),
                    length_m: d,
                    min_clearance_m: clear,
                    forbidden: forbidden.clone(),
                });
                if found.len() >= wanted {
                    break;
                }
            }
        }
        if found.is_empty() && self.lattice {
            found = self.lattice_escapes(&world, view, end, exact, &forbidden, wanted);
        }
        if found.is_empty() {
            return Err(EndRefusal::NoEscape {
                clearance,
                radius_m: if self.lattice {
                    MAX_END_MOTION_M
                } else {
                    END_ZONE_M
                },
            });
        }
        Ok(found)
    }
}

impl EndContext<'_> {
    /// The least exact clearance of the wrist motion along `points` (from the end outwards;
    /// reversed for an approach), or `None` if it is not exactly free or not reachable.
    fn line_clearance(
        &self,
        world: &ExactWorld<'_>,
        end: End,
        points: &[Cyl],
        need_m: f64,
    ) -> Option<f64> {
        let mut pts: Vec<(Cyl, f64)> = points.iter().map(|&p| (p, self.yaw_offset_rad)).collect();
        if end == End::Goal {
            pts.reverse();
        }
        world.piece_clearance(&pts, need_m)
    }

    /// The exact world on the end's branch.
    fn exact_world(&self) -> ExactWorld<'_> {
        self.world.on(self.branch)
    }

    /// Where no straight motion leaves the end: a shortest-path search on a lattice of wrist
    /// positions around it (half a cell apart, the 26 neighbours of each) until it reaches
    /// points inside free cells. Nodes are single exact clearances (IK on the branch, then the
    /// obstacles, floor, pedestal and self-contact): more than zero within [`END_ZONE_M`] of
    /// the end, at least the map's padding beyond, as the gross path keeps it. An edge is taken
    /// when its ends are continuous in the joints and their clearances together exceed its
    /// length; a path found is then checked edge by edge with the continuous exact check, an
    /// edge that fails is struck out and the search runs again (the nodes stay measured).
    /// Each path found is shortened where a straight piece is exactly free. Deterministic (ties
    /// by lattice index).
    fn lattice_escapes(
        &self,
        world: &ExactWorld<'_>,
        view: &impl GridView,
        end: End,
        exact: Cyl,
        forbidden: &Forbidden,
        wanted: usize,
    ) -> Vec<EndMotion> {
        use std::cmp::Reverse;
        use std::collections::{BinaryHeap, HashMap, HashSet};
        let spec = *view.spec();
        let h = (0.5 * spec.dr_m.min(spec.dz_m)).clamp(MIN_LATTICE_STEP_M, MAX_LATTICE_STEP_M);
        let n = (MAX_END_MOTION_M / h).ceil() as i32;
        let origin = exact.to_xyz();
        let point = |k: Key| lattice_point(exact, h, k);
        let need = |k: [i32; 3]| {
            if xyz_dist(point(k).to_xyz(), origin) <= END_ZONE_M {
                0.0
            } else {
                self.world.padding_m
            }
        };
        let measure = |k: Key| {
            let margin = if need(k) > 0.0 { NODE_MARGIN_M } else { 0.0 };
            world.node(&point(k), self.yaw_offset_rad, need(k) + margin)
        };
        let mut nodes: HashMap<Key, Option<(Joints, f64)>> = HashMap::new();
        // The end itself is exactly free (checked before): the root, however small its clearance.
        let Some(root) = measure([0, 0, 0]) else {
            return Vec::new();
        };
        nodes.insert([0, 0, 0], Some(root));
        let mut blocked: HashSet<(Key, Key)> = HashSet::new();
        let mut proven: HashSet<(Key, Key)> = HashSet::new();
        let mut exact_edges = 0;
        let mut found: Vec<EndMotion> = Vec::new();
        for _ in 0..=MAX_REPAIRS {
            let mut best: HashMap<[i32; 3], (f64, Option<[i32; 3]>)> = HashMap::new();
            let mut heap = BinaryHeap::new();
            best.insert([0, 0, 0], (0.0, None));
            heap.push(Reverse((0u64, [0i32; 3])));
            let mut target = None;
            while let Some(Reverse((cost_bits, k))) = heap.pop() {
                let cost = f64::from_bits(cost_bits);
                if best.get(&k).is_some_and(|b| b.0 < cost) {
                    continue;
                }
                if k != [0, 0, 0]
                    && let Some(c) = spec.ccell_at(point(k))
                    && view.is_free(c)
                    && found.iter().all(|f| f.cell != c)
                {
                    target = Some((k, c));
                    break;
                }
                let Some(Some((q_here, d_here))) = nodes.get(&k).cloned() else {
                    continue;
                };
                {
                    {
                        for nk in neighbours(k) {
                            if nk.iter().any(|v| v.abs() > n) || blocked.contains(&(k, nk)) {
                                continue;
                            }
                            let step = xyz_dist(point(k).to_xyz(), point(nk).to_xyz());
                            let nc = cost + step;
                            if nc > MAX_END_MOTION_M || best.get(&nk).is_some_and(|b| b.0 <= nc) {
                                continue;
                            }
                            if !nodes.contains_key(&nk) {
                                if nodes.len() >= MAX_LATTICE_NODES {
                                    continue;
                                }
                                nodes.insert(nk, measure(nk));
                            }
                            let Some(Some((q_next, d_next))) = nodes.get(&nk) else {
                                continue;
                            };
                            if !continuous(&q_here, q_next) {
                                continue;
                            }
                            if d_here + d_next <= step && !proven.contains(&(k, nk)) {
                                // Out of a near contact the sum of clearances says nothing:
                                // inside the end zone, prove the edge itself, a few times.
                                let inside = xyz_dist(point(k).to_xyz(), origin) <= END_ZONE_M;
                                if !inside || exact_edges >= MAX_EXACT_EDGES {
                                    continue;
                                }
                                exact_edges += 1;
                                let edge_need = need(k).min(need(nk));
                                if self
                                    .line_clearance(
                                        world,
                                        End::Start,
                                        &[point(k), point(nk)],
                                        edge_need,
                                    )
                                    .is_none()
                                {
                                    blocked.insert((k, nk));
                                    continue;
                                }
                                proven.insert((k, nk));
                            }
                            best.insert(nk, (nc, Some(k)));
                            heap.push(Reverse((nc.to_bits(), nk)));
                        }
                    }
                }
            }
            let Some((k, cell)) = target else {
                break;
            };
            let chain = back_chain(&best, k);
            // Every edge as the arm will move along it, exactly.
            let mut clear = f64::INFINITY;
            let mut failed = None;
            for w in chain.windows(2) {
                if proven.contains(&(w[0], w[1])) {
                    continue;
                }
                let edge_need = need(w[0]).min(need(w[1]));
                match self.line_clearance(world, end, &[point(w[0]), point(w[1])], edge_need) {
                    Some(c) => clear = clear.min(c),
                    None => {
                        failed = Some((w[0], w[1]));
                        break;
                    }
                }
            }
            if let Some(edge) = failed {
                blocked.insert(edge);
                continue;
            }
            let zone = |p: &Cyl| xyz_dist(p.to_xyz(), origin) <= END_ZONE_M;
            let pts: Vec<Cyl> = chain.iter().map(|&k| point(k)).collect();
            let pts = self.shorten(world, end, pts, &zone, &mut clear);
            let length_m = pts
                .windows(2)
                .map(|w| xyz_dist(w[0].to_xyz(), w[1].to_xyz()))
                .sum();
            found.push(EndMotion {
                end,
                exact_wrist_m: exact.to_xyz(),
                cell_wrist_m: point(k).to_xyz(),
                cell,
                via_m: {
                    let mut via: Vec<[f64; 3]> =
                        pts[1..pts.len() - 1].iter().map(|p| p.to_xyz()).collect();
                    if end == End::Goal {
                        via.reverse();
                    }
                    via
                },
                length_m,
                min_clearance_m: clear,
                forbidden: forbidden.clone(),
            });
            if found.len() >= wanted {
                break;
            }
        }
        found
    }

    /// Drops lattice points where the straight motion past them is exactly free (and keeps the
    /// padding, unless it ends within the end zone `zone`); lowers `clear` to the least clearance
    /// of the pieces taken.
    fn shorten(
        &self,
        world: &ExactWorld<'_>,
        end: End,
        pts: Vec<Cyl>,
        zone: &impl Fn(&Cyl) -> bool,
        clear: &mut f64,
    ) -> Vec<Cyl> {
        let mut out = vec![pts[0]];
        let mut i = 0;
        while i + 1 < pts.len() {
            let mut j = pts.len() - 1;
            while j > i + 1 {
                let need = if zone(&pts[j]) {
                    0.0
                } else {
                    self.world.padding_m
                };
                if let Some(c) = self.line_clearance(world, end, &[pts[i], pts[j]], need) {
                    *clear = clear.min(c);
                    break;
                }
                j -= 1;
            }
            out.push(pts[j]);
            i = j;
        }
        out
    }
}

/// Free cells around `cell` within [`SEARCH_CELLS`] (the same arc length in φ), each with the
/// point of it nearest `p` (moved [`INSET`] of a cell inside, φ unwrapped near `p`'s) and that
/// point's distance from `p`; nearest first, ties by cell order (deterministic).
fn candidates(
    view: &impl GridView,
    spec: &GridSpec,
    p: Cyl,
    cell: CCell,
) -> Vec<(f64, CCell, Cyl)> {
    let dphi = spec.dphi_rad();
    let arc_m = f64::from(SEARCH_CELLS) * spec.dr_m.max(spec.dz_m);
    let n_phi = i32::from(spec.n_phi);
    let reach_phi = ((arc_m / (p.r_m.max(spec.dr_m) * dphi)).ceil() as i32).min(n_phi / 2);
    let mut out = Vec::new();
    for dz in -SEARCH_CELLS..=SEARCH_CELLS {
        for dr in -SEARCH_CELLS..=SEARCH_CELLS {
            let r = i32::from(cell.r) + dr;
            let z = i32::from(cell.z) + dz;
            if r < 0 || z < 0 || r >= i32::from(spec.n_r) || z >= i32::from(spec.n_z) {
                continue;
            }
            for dp in -reach_phi..=reach_phi {
                let c = CCell {
                    r: r as u16,
                    phi: (i32::from(cell.phi) + dp).rem_euclid(n_phi) as u16,
                    z: z as u16,
                };
                if c == cell || !view.is_free(c) {
                    continue;
                }
                let q = nearest_point_in(spec, c, p);
                let (a, b) = (p.to_xyz(), q.to_xyz());
                let d =
                    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
                out.push((d, c, q));
            }
        }
    }
    out.sort_by(|x, y| {
        x.0.total_cmp(&y.0)
            .then_with(|| spec.index(x.1).cmp(&spec.index(y.1)))
    });
    out
}

/// The point of cell `c` nearest `p` coordinate by coordinate in (r, φ, z), moved [`INSET`] of
/// the cell inside, with φ unwrapped to within half a turn of `p`'s.
fn nearest_point_in(spec: &GridSpec, c: CCell, p: Cyl) -> Cyl {
    let clamp = |v: f64, (lo, hi): (f64, f64)| {
        let inset = INSET * (hi - lo);
        v.clamp(lo + inset, hi - inset)
    };
    let (plo, phi_hi) = spec.phi_bounds(c.phi);
    // The cell's φ range, shifted by whole turns to lie nearest p.
    let mid = 0.5 * (plo + phi_hi);
    let shift = p.phi_rad + wrap_angle(mid - p.phi_rad) - mid;
    Cyl {
        r_m: clamp(p.r_m, spec.r_bounds(c.r)),
        phi_rad: clamp(p.phi_rad, (plo + shift, phi_hi + shift)),
        z_m: clamp(p.z_m, spec.z_bounds(c.z)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::FnGrid;

    #[test]
    fn the_nearest_point_lies_inside_its_cell_on_either_side_of_phi_zero() {
        let spec = GridSpec::paper(20, 20, 0.0);
        let free = FnGrid {
            spec,
            free: |c: CCell| c.phi == spec.n_phi - 1 && c.r == 10 && c.z == 10,
        };
        // Just past φ = 0, the free cell just before it (φ index n_phi - 1).
        let p = Cyl {
            r_m: 0.52,
            phi_rad: 0.001,
            z_m: 0.52,
        };
        let cell = spec.ccell_at(p).expect("inside");
        let found = candidates(&free, &spec, p, cell);
        assert_eq!(found.len(), 1);
        let (d, c, q) = found[0];
        assert_eq!(spec.ccell_at(q), Some(c));
        // The point is a fraction of a degree away, not a whole turn.
        assert!(d < 0.02, "distance {d}");
        assert!(q.phi_rad < 0.0 && q.phi_rad > -spec.dphi_rad());
    }
}
