//! Building the OCMEM table: per workspace ring at φ = 0, the c-space runs the ring's cell
//! forbids (rows in parallel with rayon), assembled into the table.

use super::*;

/// Result of building one c-space row.
pub(super) struct RowResult {
    reason: Option<StaticReason>,
    /// (workspace ring, c-space run start, run length) for this c-space row.
    hits: Vec<(u32, u16, u16)>,
}

/// Builds one c-space row: its static reason, or the workspace rings its swept arm touches.
#[allow(clippy::too_many_arguments)]
pub(super) fn build_row(
    arm: &ArmModel,
    spec: &GridSpec,
    padding_m: f64,
    h_m: f64,
    row: usize,
    rings: &mut CellSet,
    seen: &mut [bool],
    touched: &mut Vec<u32>,
    samples: &mut Vec<Sample>,
) -> RowResult {
    let (r, z) = spec.row_rz(row);
    let (r0, r1) = spec.r_bounds(r);
    let (z0, z1) = spec.z_bounds(z);
    let forbid = |reason| RowResult {
        reason: Some(reason),
        hits: Vec::new(),
    };
    let rect = match arm.plane_rect(Interval { lo: r0, hi: r1 }, Interval { lo: z0, hi: z1 }) {
        Ok(rect) => rect,
        Err(reason) => return forbid(reason),
    };
    let (x, zi) = (rect.x, rect.z);
    let bounds = match arm.cell_bounds(x, zi) {
        Ok(b) => b,
        Err(reason) => return forbid(reason),
    };
    if !arm.limits_hold(&bounds, rect.delta) {
        return forbid(StaticReason::JointLimit);
    }
    let blobs = arm.swept_blobs(x, zi, &bounds, padding_m);
    // Static checks use the same conservative samples as the table.
    // (hull in x-z, y range, radius) of each upper-arm blob.
    type UpperBlob = (Vec<[f64; 2]>, (f64, f64), f64);
    let upper: Vec<UpperBlob> = blobs
        .iter()
        .filter(|b| b.part == Part::UpperArm)
        .map(|b| (convex_hull(&b.pts_xz), (b.y_lo, b.y_hi), b.radius_m))
        .collect();
    let column: Vec<([f64; 3], [f64; 3], f64)> = arm
        .column
        .iter()
        .filter_map(|b| match *b {
            crate::arm::HandBody::Capsule { a_m, b_m, radius_m } => Some((a_m, b_m, radius_m)),
            crate::arm::HandBody::Cuboid { .. } => None,
        })
        .collect();
    samples.clear();
    let mut reason = None;
    for blob in &blobs {
        let first = samples.len();
        sample_blob(blob, h_m, samples);
        for s in &samples[first..] {
            if s.p[2] - s.eps < arm.floor_z_m {
                reason = reason.or(Some(StaticReason::Floor));
            }
            let attached = matches!(blob.part, Part::Column | Part::UpperArm);
            if !attached
                && s.p[0].hypot(s.p[1]) - s.eps < arm.pedestal_radius_m
                && s.p[2] - s.eps < arm.pedestal_top_z_m
            {
                reason = reason.or(Some(StaticReason::Pedestal));
            }
            if matches!(blob.part, Part::Forearm | Part::Wrist | Part::Hand) {
                for &(a, b, rad) in &column {
                    if seg_dist3(a, b, s.p) < s.eps - padding_m + rad {
                        reason = reason.or(Some(StaticReason::SelfCollision));
                    }
                }
            }
            if blob.part == Part::Hand {
                for (hull, (y_lo, y_hi), rad) in &upper {
                    // The upper arm's core lies in its y range; padding counts once, not twice.
                    let dy = (s.p[1] - s.p[1].clamp(*y_lo, *y_hi)).abs();
                    let d = dist_to_hull(hull, [s.p[0], s.p[2]]).hypot(dy);
                    if d < s.eps + rad - padding_m {
                        reason = reason.or(Some(StaticReason::SelfCollision));
                    }
                }
            }
        }
    }
    if let Some(reason) = reason {
        return forbid(reason);
    }
    touched.clear();
    // The plane frame's azimuth is the wrist's plus δ: the cell at φ index 0 turns the arm
    // through [δ_lo, dφ + δ_hi].
    let turn = (rect.delta.lo, spec.dphi_rad() + rect.delta.hi);
    for s in samples.iter() {
        if !mark_sample(spec, *s, turn, rings, touched, seen) {
            // The arm may leave the grid here, where obstacles cannot be represented.
            reason = Some(StaticReason::Unreachable);
        }
    }
    let mut hits = Vec::new();
    if reason.is_none() {
        touched.sort_unstable();
        let n = u32::from(spec.n_phi);
        for &ring in touched.iter() {
            // Offsets o covered by the arm at c-φ 0 mean the workspace cell at φ = 0 is hit by the
            // arm at c-φ −o; a run [o_a, o_b] becomes the run starting at −o_b.
            for (oa, len) in cyclic_runs(rings, ring as usize, n) {
                let start = (n - (oa + len - 1) % n) % n;
                hits.push((ring, start as u16, len as u16));
            }
        }
    }
    for &ring in touched.iter() {
        seen[ring as usize] = false;
        clear_row(rings, ring as usize);
    }
    RowResult { reason, hits }
}

pub(super) fn seg_dist3(a: [f64; 3], b: [f64; 3], p: [f64; 3]) -> f64 {
    let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let l2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    let t = if l2 == 0.0 {
        0.0
    } else {
        (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1] + (p[2] - a[2]) * d[2]) / l2).clamp(0.0, 1.0)
    };
    ((p[0] - a[0] - t * d[0]).powi(2)
        + (p[1] - a[1] - t * d[1]).powi(2)
        + (p[2] - a[2] - t * d[2]).powi(2))
    .sqrt()
}

pub(super) fn clear_row(set: &mut CellSet, row: usize) {
    // Clearing through the public API would need a mutable words accessor; rebuild via xor.
    set.clear_row(row);
}

/// Maximal cyclic runs of set bits in a row: (start, len); a full row is one run (0, n).
pub(super) fn cyclic_runs(set: &CellSet, row: usize, n: u32) -> Vec<(u32, u32)> {
    let bit = |k: u32| set.get(row, k as u16);
    let mut runs = Vec::new();
    let Some(first_gap) = (0..n).find(|&k| !bit(k)) else {
        return vec![(0, n)];
    };
    // Start scanning just after a gap so no run is split by the wrap.
    let mut k = 0;
    while k < n {
        let i = (first_gap + k) % n;
        if bit(i) {
            let start = i;
            let mut len = 0;
            while k < n && bit((first_gap + k) % n) {
                len += 1;
                k += 1;
            }
            runs.push((start, len));
        } else {
            k += 1;
        }
    }
    runs
}

/// Whether azimuth cell `k` of a row whose δ ranges over `delta` lies within the J1 limits over
/// its whole width: `q1 = s1·(φ + δ) + o1` must fit the limits as one interval (shifted by a
/// whole turn if need be, as the IK does); where the limits span a whole turn or more, the IK's
/// choice of turn jumps at ±π, so an interval across ±π is refused.
pub(super) fn phi_within_j1(arm: &ArmModel, spec: &GridSpec, k: u16, delta: Interval) -> bool {
    use std::f64::consts::{PI, TAU};
    let (lo, hi) = spec.phi_bounds(k);
    let (s, o) = (arm.joints.sign[0], arm.joints.offset_rad[0]);
    let (a, b) = (s * (lo + delta.lo) + o, s * (hi + delta.hi) + o);
    let (qlo, qhi) = (a.min(b), a.max(b));
    let (llo, lhi) = arm.limits_rad[0];
    let fits = [0.0, -TAU, TAU, -2.0 * TAU, 2.0 * TAU]
        .iter()
        .any(|t| qlo + t >= llo && qhi + t <= lhi);
    if lhi - llo < TAU {
        return fits;
    }
    let centre = wismo_robot::math::wrap_angle(0.5 * (qlo + qhi));
    let half = 0.5 * (qhi - qlo);
    fits && centre - half > -PI && centre + half <= PI
}

/// Wall-clock helper for the CLI and benches: builds and reports seconds.
pub fn timed_build(
    arm: &ArmModel,
    spec: GridSpec,
    padding_m: f64,
    progress: bool,
) -> (OcmemTable, f64) {
    let t = Instant::now();
    let table = OcmemTable::build(arm, spec, padding_m, progress);
    (table, t.elapsed().as_secs_f64())
}

impl OcmemTable {
    /// Builds the table for `arm` on `spec` with `padding_m` (in parallel; `progress` shows a bar).
    pub fn build(arm: &ArmModel, spec: GridSpec, padding_m: f64, progress: bool) -> Self {
        let key = TableKey::new(arm, spec, padding_m);
        let bar = if progress {
            let b = ProgressBar::new(spec.n_rows() as u64);
            if let Ok(style) =
                ProgressStyle::with_template("OCMEM {bar:40} {pos}/{len} rows {elapsed_precise}")
            {
                b.set_style(style);
            }
            b
        } else {
            ProgressBar::hidden()
        };
        // Lattice spacing of the conservative sampling: finer costs time, coarser costs free cells.
        let h_m = spec.dr_m.min(spec.dz_m) * 0.4;
        let results: Vec<RowResult> = (0..spec.n_rows())
            .into_par_iter()
            .map_init(
                || {
                    (
                        CellSet::new(&spec),
                        vec![false; spec.n_rows()],
                        Vec::new(),
                        Vec::new(),
                    )
                },
                |(rings, seen, touched, samples), row| {
                    let r = build_row(
                        arm, &spec, padding_m, h_m, row, rings, seen, touched, samples,
                    );
                    bar.inc(1);
                    r
                },
            )
            .collect();
        bar.finish_and_clear();
        let row_reason: Vec<Option<StaticReason>> = results.iter().map(|r| r.reason).collect();
        let mut per_ring: Vec<Vec<Entry>> = vec![Vec::new(); spec.n_rows()];
        for (row, res) in results.iter().enumerate() {
            for &(ring, start, len) in &res.hits {
                per_ring[ring as usize].push(Entry {
                    row: row as u32,
                    start,
                    len,
                });
            }
        }
        let mut ring_start = Vec::with_capacity(spec.n_rows() + 1);
        let mut entries = Vec::new();
        for mut list in per_ring {
            ring_start.push(entries.len() as u32);
            list.sort_unstable();
            entries.extend(list);
        }
        ring_start.push(entries.len() as u32);
        let mut phi_masks: Vec<Vec<bool>> = Vec::new();
        let mut row_mask = Vec::with_capacity(spec.n_rows());
        for row in 0..spec.n_rows() {
            let (r, z) = spec.row_rz(row);
            let (r0, r1) = spec.r_bounds(r);
            let (z0, z1) = spec.z_bounds(z);
            let delta = arm
                .plane_rect(Interval { lo: r0, hi: r1 }, Interval { lo: z0, hi: z1 })
                .map(|rect| rect.delta)
                .unwrap_or(Interval { lo: 0.0, hi: 0.0 });
            let mask: Vec<bool> = (0..spec.n_phi)
                .map(|k| phi_within_j1(arm, &spec, k, delta))
                .collect();
            let index = match phi_masks.iter().position(|m| *m == mask) {
                Some(i) => i,
                None => {
                    phi_masks.push(mask);
                    phi_masks.len() - 1
                }
            };
            row_mask.push(index as u16);
        }
        Self::assemble(key, ring_start, entries, row_reason, phi_masks, row_mask)
    }

    pub(super) fn assemble(
        key: TableKey,
        ring_start: Vec<u32>,
        entries: Vec<Entry>,
        row_reason: Vec<Option<StaticReason>>,
        phi_masks: Vec<Vec<bool>>,
        row_mask: Vec<u16>,
    ) -> Self {
        let mut t = Self {
            key,
            ring_start,
            entries,
            row_reason,
            phi_masks,
            row_mask,
            delta_start: Vec::new(),
            delta: Vec::new(),
            finer: Finer::default(),
        };
        let spec = t.key.spec;
        let n = u32::from(spec.n_phi);
        let mut delta_start = Vec::with_capacity(spec.n_rows() + 1);
        let mut delta = Vec::new();
        for ring in 0..spec.n_rows() {
            delta_start.push(delta.len() as u32);
            let (r, z) = spec.row_rz(ring);
            let below: &[Entry] = if z == 0 {
                &[]
            } else {
                t.entries(spec.row(r, z - 1))
            };
            let mut k = 0;
            for e in t.entries(ring) {
                // Both lists are sorted by row; walk `below` along.
                while k < below.len() && below[k].row < e.row {
                    k += 1;
                }
                let covered = below[k..].iter().take_while(|b| b.row == e.row).any(|b| {
                    let off = (u32::from(e.start) + n - u32::from(b.start)) % n;
                    u32::from(b.len) >= n || off + u32::from(e.len) <= u32::from(b.len)
                });
                if !covered {
                    delta.push(*e);
                }
            }
        }
        delta_start.push(delta.len() as u32);
        t.delta_start = delta_start;
        t.delta = delta;
        t
    }
}
