//! Obstacles in the workspace: boxes and their elementary cells, and obstacles with exact
//! (parry) geometry for the exact check and its bounds.

use nalgebra::{Isometry3, Point3, Vector3};
use parry3d_f64::shape::SharedShape;
use wismo_robot::Iso3;

use crate::grid::GridSpec;

/// A box obstacle given in the world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoxObstacle {
    /// Pose of the box centre in the world frame.
    pub world_from_box: Isometry3<f64>,
    /// Half extents along the box axes, metres.
    pub half_extents_m: Vector3<f64>,
}

/// The workspace elementary cells an obstacle touches, as azimuth runs per ring:
/// `(ring row, φ start, φ length)`, column by column (radius ascending, then height ascending).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ObstacleCells {
    /// Runs of workspace cells, one or more per touched ring.
    pub runs: Vec<(u32, u16, u16)>,
}

impl ObstacleCells {
    /// Number of workspace cells.
    pub fn n_cells(&self) -> usize {
        self.runs.iter().map(|r| usize::from(r.2)).sum()
    }
}

/// Every workspace cell the box touches (closed cells, so touching counts), conservatively.
///
/// Per height slab the box is replaced by its whole horizontal footprint (exact for boxes that
/// are only yawed), and per ring the azimuth range of footprint ∩ annulus is taken from its
/// extreme points: footprint vertices inside the annulus and edge–circle intersections.
pub fn box_cells(
    spec: &GridSpec,
    base_from_world: &Isometry3<f64>,
    obstacle: &BoxObstacle,
) -> ObstacleCells {
    let base_from_box = base_from_world * obstacle.world_from_box;
    let h = obstacle.half_extents_m;
    let mut verts = Vec::with_capacity(8);
    for sx in [-1.0, 1.0] {
        for sy in [-1.0, 1.0] {
            for sz in [-1.0, 1.0] {
                verts.push(base_from_box * Point3::new(sx * h.x, sy * h.y, sz * h.z));
            }
        }
    }
    let zmin = verts.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
    let zmax = verts.iter().map(|p| p.z).fold(f64::NEG_INFINITY, f64::max);
    let footprint =
        crate::cover::convex_hull(&verts.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>());
    let mut out = ObstacleCells::default();
    let eps = 1e-9;
    let z_lo = ((zmin - eps - spec.z0_m) / spec.dz_m).floor().max(0.0);
    let z_hi = ((zmax + eps - spec.z0_m) / spec.dz_m)
        .floor()
        .min(f64::from(spec.n_z) - 1.0);
    if z_hi < z_lo || footprint.is_empty() {
        return out;
    }
    let contains_origin = crate::cover::dist_to_hull(&footprint, [0.0, 0.0]) <= eps;
    let far = footprint
        .iter()
        .map(|p| p[0].hypot(p[1]))
        .fold(0.0, f64::max);
    let near = crate::cover::dist_to_hull(&footprint, [0.0, 0.0]);
    let n = u32::from(spec.n_phi);
    let dphi = spec.dphi_rad();
    let r_lo = ((near - eps) / spec.dr_m).floor().max(0.0) as u16;
    let r_hi = (((far + eps) / spec.dr_m).floor()).min(f64::from(spec.n_r) - 1.0);
    if r_hi < 0.0 {
        return out;
    }
    let mut ring_runs: Vec<(u16, u32, u32)> = Vec::new();
    for r in r_lo..=(r_hi as u16) {
        let (a0, a1) = spec.r_bounds(r);
        let (a0, a1) = (a0 - eps, a1 + eps);
        if contains_origin {
            ring_runs.push((r, 0, n));
            continue;
        }
        let c = footprint
            .iter()
            .fold([0.0, 0.0], |s, p| [s[0] + p[0], s[1] + p[1]]);
        let theta_ref = c[1].atan2(c[0]);
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        let mut add = |p: [f64; 2]| {
            let d = p[1].atan2(p[0]) - theta_ref;
            let d =
                (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
            lo = lo.min(d);
            hi = hi.max(d);
        };
        let m = footprint.len();
        for i in 0..m {
            let p = footprint[i];
            let rr = p[0].hypot(p[1]);
            if rr >= a0 && rr <= a1 {
                add(p);
            }
            if m > 1 {
                let q = footprint[(i + 1) % m];
                for radius in [a0.max(0.0), a1] {
                    for x in segment_circle(p, q, radius) {
                        add(x);
                    }
                }
            }
        }
        if lo > hi {
            continue;
        }
        let a = ((theta_ref + lo - eps) / dphi).floor() as i64;
        let b = ((theta_ref + hi + eps) / dphi).floor() as i64;
        let len = (b - a + 1).min(i64::from(n)) as u32;
        ring_runs.push((r, a.rem_euclid(i64::from(n)) as u32, len));
    }
    // Column by column, z ascending, so that mapping can use the difference coding.
    for &(r, start, len) in &ring_runs {
        for z in (z_lo as u16)..=(z_hi as u16) {
            out.runs
                .push((spec.row(r, z) as u32, start as u16, len as u16));
        }
    }
    out
}

/// Intersections of segment p–q with the circle of `radius` about the origin.
fn segment_circle(p: [f64; 2], q: [f64; 2], radius: f64) -> impl Iterator<Item = [f64; 2]> {
    let d = [q[0] - p[0], q[1] - p[1]];
    let a = d[0] * d[0] + d[1] * d[1];
    let b = 2.0 * (p[0] * d[0] + p[1] * d[1]);
    let c = p[0] * p[0] + p[1] * p[1] - radius * radius;
    let disc = b * b - 4.0 * a * c;
    let mut ts = Vec::new();
    if a > 0.0 && disc >= 0.0 {
        let s = disc.sqrt();
        ts.push((-b - s) / (2.0 * a));
        ts.push((-b + s) / (2.0 * a));
    }
    ts.into_iter()
        .filter(|t| (0.0..=1.0).contains(t))
        .map(move |t| [p[0] + t * d[0], p[1] + t * d[1]])
}

/// An obstacle with exact geometry, world frame.
#[derive(Clone)]
pub struct ExactObstacle {
    /// Name (for reports).
    pub name: String,
    /// Pose of the parry shape in the world.
    pub world_from_shape: Iso3,
    /// The shape.
    pub shape: SharedShape,
}

impl std::fmt::Debug for ExactObstacle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ExactObstacle")
            .field("name", &self.name)
            .field("world_from_shape", &self.world_from_shape)
            .finish_non_exhaustive()
    }
}

/// The obstacles with every compound (a concave mesh's boxes) replaced by its parts, each an
/// obstacle of the compound's name; `None` when there is no compound. The least distance to
/// the parts is the compound's; the branch checks (`check_free_motion`, the end motions'
/// clearance probe) cull each part by its bounding ball, and a few cuboid queries cost a
/// seventh of one query over hundreds of parts. The exact check keeps the compound: it bounds
/// every collider–obstacle pair at every sample, and hundreds of parts made it 3 × slower.
pub(crate) fn split_compounds(obstacles: &[ExactObstacle]) -> Option<Vec<ExactObstacle>> {
    if !obstacles.iter().any(|o| o.shape.as_compound().is_some()) {
        return None;
    }
    let mut out = Vec::new();
    for o in obstacles {
        match o.shape.as_compound() {
            Some(c) => out.extend(c.shapes().iter().map(|(part_pose, part)| ExactObstacle {
                name: o.name.clone(),
                world_from_shape: o.world_from_shape * part_pose,
                shape: part.clone(),
            })),
            None => out.push(o.clone()),
        }
    }
    Some(out)
}
