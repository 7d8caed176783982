//! Conservative sampling of swept blobs and their cover of the cylindrical grid.

use crate::arm::Blob;
use crate::grid::{CellSet, GridSpec};

/// A sample point in the plane frame with the radius of the ball it stands for.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Sample {
    pub p: [f64; 3],
    pub eps: f64,
}

/// Convex hull (counter-clockwise, no repeated points) by the monotone chain.
pub(crate) fn convex_hull(pts: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p: Vec<[f64; 2]> = pts.to_vec();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut h: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for &q in &p {
        while h.len() >= 2 && cross(h[h.len() - 2], h[h.len() - 1], q) <= 0.0 {
            h.pop();
        }
        h.push(q);
    }
    let lower = h.len() + 1;
    for &q in p.iter().rev().skip(1) {
        while h.len() >= lower && cross(h[h.len() - 2], h[h.len() - 1], q) <= 0.0 {
            h.pop();
        }
        h.push(q);
    }
    h.pop();
    h
}

/// Distance from `q` to a convex polygon (0 inside). Works for points and segments too.
pub(crate) fn dist_to_hull(hull: &[[f64; 2]], q: [f64; 2]) -> f64 {
    match hull.len() {
        0 => f64::INFINITY,
        1 => (q[0] - hull[0][0]).hypot(q[1] - hull[0][1]),
        2 => seg_dist(hull[0], hull[1], q),
        n => {
            let mut inside = true;
            let mut best = f64::INFINITY;
            for i in 0..n {
                let a = hull[i];
                let b = hull[(i + 1) % n];
                let c = (b[0] - a[0]) * (q[1] - a[1]) - (b[1] - a[1]) * (q[0] - a[0]);
                if c < 0.0 {
                    inside = false;
                }
                best = best.min(seg_dist(a, b, q));
            }
            if inside { 0.0 } else { best }
        }
    }
}

fn seg_dist(a: [f64; 2], b: [f64; 2], q: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    let t = if l2 == 0.0 {
        0.0
    } else {
        (((q[0] - a[0]) * dx + (q[1] - a[1]) * dy) / l2).clamp(0.0, 1.0)
    };
    (q[0] - a[0] - t * dx).hypot(q[1] - a[1] - t * dy)
}

/// Samples `blob` on a lattice of spacing `h_m` so that the balls of the returned samples cover it.
///
/// Every point of the hull is within h/√2 of a lattice point, and that lattice point is then within
/// h/√2 of the hull, so keeping lattice points up to h/√2 from the hull loses no coverage.
pub(crate) fn sample_blob(blob: &Blob, h_m: f64, out: &mut Vec<Sample>) {
    let hull = convex_hull(&blob.pts_xz);
    let keep = h_m * std::f64::consts::FRAC_1_SQRT_2;
    let (mut x0, mut x1, mut z0, mut z1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for p in &hull {
        x0 = x0.min(p[0]);
        x1 = x1.max(p[0]);
        z0 = z0.min(p[1]);
        z1 = z1.max(p[1]);
    }
    let nx = ((x1 - x0) / h_m).ceil() as usize + 1;
    let nz = ((z1 - z0) / h_m).ceil() as usize + 1;
    let span_y = blob.y_hi - blob.y_lo;
    let (ny, hy) = if span_y <= 1e-12 {
        (1, 0.0)
    } else {
        let n = (span_y / h_m).ceil() as usize + 1;
        (n, span_y / (n - 1) as f64)
    };
    let eps = blob.radius_m + (keep * keep + (hy / 2.0).powi(2)).sqrt() + 1e-9;
    for i in 0..nx {
        let x = x0 + i as f64 * h_m;
        for j in 0..nz {
            let z = z0 + j as f64 * h_m;
            if dist_to_hull(&hull, [x, z]) > keep {
                continue;
            }
            for k in 0..ny {
                out.push(Sample {
                    p: [x, blob.y_lo + k as f64 * hy, z],
                    eps,
                });
            }
        }
    }
}

/// Inclusive index range `[floor(lo/d), floor(hi/d)]` clipped to `[0, n)`, or `None` if empty.
fn idx_range(lo: f64, hi: f64, d: f64, n: u16) -> Option<(u16, u16)> {
    let a = (lo / d).floor();
    let b = (hi / d).floor();
    if b < 0.0 || a >= f64::from(n) {
        return None;
    }
    Some((a.max(0.0) as u16, b.min(f64::from(n) - 1.0) as u16))
}

/// Marks in `rings` (a workspace cell set) every workspace cell that the ball of `s` touches while
/// the plane frame turns through the azimuths `turn_rad` (for the c-space cell at φ index 0:
/// `[0, dφ]` shifted by the row's δ range). Returns false if the ball leaves the grid.
pub(crate) fn mark_sample(
    spec: &GridSpec,
    s: Sample,
    turn_rad: (f64, f64),
    rings: &mut CellSet,
    touched: &mut Vec<u32>,
    seen: &mut [bool],
) -> bool {
    let rho = s.p[0].hypot(s.p[1]);
    let inside = rho + s.eps <= f64::from(spec.n_r) * spec.dr_m
        && s.p[2] - s.eps >= spec.z0_m
        && s.p[2] + s.eps <= spec.z0_m + f64::from(spec.n_z) * spec.dz_m;
    let Some((r_lo, r_hi)) = idx_range((rho - s.eps).max(0.0), rho + s.eps, spec.dr_m, spec.n_r)
    else {
        return inside;
    };
    let Some((z_lo, z_hi)) = idx_range(
        s.p[2] - s.eps - spec.z0_m,
        s.p[2] + s.eps - spec.z0_m,
        spec.dz_m,
        spec.n_z,
    ) else {
        return inside;
    };
    let n = u32::from(spec.n_phi);
    let dphi = spec.dphi_rad();
    let (start, len) = if s.eps >= rho {
        (0, n)
    } else {
        let delta = (s.eps / rho).asin();
        let alpha = s.p[1].atan2(s.p[0]);
        let a = ((alpha - delta + turn_rad.0) / dphi).floor() as i64;
        let b = ((alpha + delta + turn_rad.1) / dphi).floor() as i64;
        let len = (b - a + 1).min(i64::from(n)) as u32;
        (a.rem_euclid(i64::from(n)) as u32, len)
    };
    for z in z_lo..=z_hi {
        for r in r_lo..=r_hi {
            let row = spec.row(r, z);
            rings.set_run(row, start, len);
            if !seen[row] {
                seen[row] = true;
                touched.push(row as u32);
            }
        }
    }
    inside
}
