//! Grid planners: MINPOT (the paper's) and an optimal reference (A* on the same grid).
//!
//! Both see the c-space only through [`GridView`]; they know nothing of geometry.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, VecDeque};

use crate::arm::StaticReason;
use crate::grid::{CCell, GridSpec};

/// A read-only view of a c-space grid: the planners' only contact with the world.
pub trait GridView {
    /// The grid.
    fn spec(&self) -> &GridSpec;
    /// Whether the cell may be entered.
    fn is_free(&self, c: CCell) -> bool;
    /// Why a cell is forbidden (for error messages).
    fn why_forbidden(&self, _c: CCell) -> Forbidden {
        Forbidden::Blocked
    }
}

/// Why a cell may not be entered.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Forbidden {
    /// The position is outside the grid.
    OutsideGrid,
    /// Forbidden regardless of obstacles.
    Static(StaticReason),
    /// Forbidden by these obstacles (sorted names).
    Obstacles(Vec<String>),
    /// Forbidden in a grid that gives no reason.
    Blocked,
}

impl std::fmt::Display for Forbidden {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::OutsideGrid => f.write_str("outside the c-space grid"),
            Self::Static(r) => write!(f, "unreachable: {r}"),
            Self::Obstacles(names) => write!(f, "the arm would collide with {}", names.join(", ")),
            Self::Blocked => f.write_str("blocked"),
        }
    }
}

/// Why planning failed.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum PlanError {
    /// The start cell is forbidden.
    #[error("the start lies in a forbidden c-space cell: {reason}")]
    StartForbidden {
        /// The start cell.
        cell: CCell,
        /// Why.
        reason: Forbidden,
    },
    /// The goal cell is forbidden.
    #[error("the goal lies in a forbidden c-space cell: {reason}")]
    GoalForbidden {
        /// The goal cell.
        cell: CCell,
        /// Why.
        reason: Forbidden,
    },
    /// No path was found.
    #[error("no path: {why} ({expanded} cells labelled)")]
    Unreachable {
        /// Start cell.
        start: CCell,
        /// Goal cell.
        goal: CCell,
        /// Cells labelled before giving up.
        expanded: usize,
        /// What the planner ran out of.
        why: String,
    },
}

/// A planned cell path from start to goal (both included; face neighbours in sequence).
#[derive(Clone, Debug, PartialEq)]
pub struct CellPath {
    /// The cells.
    pub cells: Vec<CCell>,
    /// Length between consecutive cell centres in the workspace, metres.
    pub length_m: f64,
    /// Cells labelled or expanded while planning.
    pub expanded: usize,
    /// Azimuth sectors in which MINPOT grew its field, in order (empty for the reference).
    pub sectors: Vec<u16>,
}

/// Which planner to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlannerKind {
    /// The paper's MINPOT.
    Minpot,
    /// MINPOT with the field continued until no later φ-expansion can do better.
    MinpotRefined,
    /// A* with workspace distance as cost: optimal on the grid.
    Optimal,
    /// The last fallback, without a grid: A* on a lattice of wrist positions in the exact
    /// geometry (`direct.rs`). Asked to plan on a grid, it plans as [`PlannerKind::Optimal`].
    ExactLattice,
}

/// Reusable planner scratch (generation-stamped, so a plan never clears the whole grid).
#[derive(Clone, Debug, Default)]
pub struct Planner {
    stamp: Vec<u32>,
    epoch: u32,
    dist: Vec<f32>,
    cost: Vec<f64>,
    parent: Vec<u32>,
    closed: Vec<u32>,
    queue: VecDeque<u32>,
    /// Whether the last search was MINPOT (only then is `dist` a distance field).
    field_valid: bool,
}

fn check_ends(view: &impl GridView, start: CCell, goal: CCell) -> Result<(), PlanError> {
    let spec = view.spec();
    if !spec.contains(start) {
        return Err(PlanError::StartForbidden {
            cell: start,
            reason: Forbidden::OutsideGrid,
        });
    }
    if !spec.contains(goal) {
        return Err(PlanError::GoalForbidden {
            cell: goal,
            reason: Forbidden::OutsideGrid,
        });
    }
    if !view.is_free(start) {
        return Err(PlanError::StartForbidden {
            cell: start,
            reason: view.why_forbidden(start),
        });
    }
    if !view.is_free(goal) {
        return Err(PlanError::GoalForbidden {
            cell: goal,
            reason: view.why_forbidden(goal),
        });
    }
    Ok(())
}

impl Planner {
    /// A planner with empty scratch.
    pub fn new() -> Self {
        Self::default()
    }

    fn begin(&mut self, n: usize) {
        if self.stamp.len() != n {
            self.stamp = vec![0; n];
            self.dist = vec![0.0; n];
            self.cost = vec![0.0; n];
            self.parent = vec![0; n];
            self.closed = vec![0; n];
            self.epoch = 0;
        }
        self.epoch = self.epoch.wrapping_add(1);
        if self.epoch == 0 {
            self.stamp.fill(0);
            self.closed.fill(0);
            self.epoch = 1;
        }
    }

    /// MINPOT's distance value of a cell (metres to the goal along the field) from the last
    /// search, if that search was MINPOT and gave the cell a value.
    pub fn distance(&self, spec: &GridSpec, c: CCell) -> Option<f32> {
        let i = spec.index(c);
        (self.field_valid && self.stamp.get(i) == Some(&self.epoch)).then(|| self.dist[i])
    }

    /// Plans with the chosen planner.
    pub fn plan(
        &mut self,
        kind: PlannerKind,
        view: &impl GridView,
        start: CCell,
        goal: CCell,
    ) -> Result<CellPath, PlanError> {
        match kind {
            PlannerKind::Minpot => self.minpot(view, start, goal),
            PlannerKind::MinpotRefined => self.minpot_refined(view, start, goal),
            PlannerKind::Optimal | PlannerKind::ExactLattice => self.optimal(view, start, goal),
        }
    }

    /// MINPOT refined: as [`Planner::minpot`], but once a φ-expansion reaches the start sector the
    /// field keeps growing in the current sector until no later expansion could reach the start
    /// with a lower value (its value plus the Manhattan distance to the start in the start sector is
    /// a lower bound), and the start-sector field grows from every arrival, cheapest first. The
    /// path is then the shortest among those the paper's field structure allows (one φ sweep per
    /// sector stage), at a somewhat higher cost.
    pub fn minpot_refined(
        &mut self,
        view: &impl GridView,
        start: CCell,
        goal: CCell,
    ) -> Result<CellPath, PlanError> {
        self.minpot_impl(view, start, goal, true)
    }

    /// The paper's MINPOT.
    ///
    /// 1. A breadth-first distance field grows from the goal inside the goal's φ-sector (an
    ///    (r, z)-slice, 4-neighbour steps).
    /// 2. Every cell that gets a value starts a linear expansion along φ towards the start's
    ///    sector, labelling free cells with value + steps until blocked.
    /// 3. The first expansion to reach the start sector seeds a breadth-first field there, which
    ///    runs until the start is labelled.
    /// 4. If the goal sector's field is exhausted first, the farthest sector reached by any
    ///    expansion becomes an intermediate sector: its labelled cells seed a new field (step 1
    ///    again), and so on towards the start. Both directions around J1 are tried, the shorter first.
    /// 5. The path descends the field from the start (steepest neighbour, fixed tie order).
    pub fn minpot(
        &mut self,
        view: &impl GridView,
        start: CCell,
        goal: CCell,
    ) -> Result<CellPath, PlanError> {
        self.minpot_impl(view, start, goal, false)
    }

    fn minpot_impl(
        &mut self,
        view: &impl GridView,
        start: CCell,
        goal: CCell,
        refine: bool,
    ) -> Result<CellPath, PlanError> {
        check_ends(view, start, goal)?;
        self.field_valid = true;
        let spec = *view.spec();
        let n = i32::from(spec.n_phi);
        let fwd = (i32::from(start.phi) - i32::from(goal.phi)).rem_euclid(n);
        let dirs: Vec<i32> = if fwd == 0 {
            vec![1]
        } else if fwd <= n - fwd {
            vec![1, -1]
        } else {
            vec![-1, 1]
        };
        let mut expanded_total = 0;
        for dir in dirs {
            let steps = if dir == 1 { fwd } else { (n - fwd) % n };
            match self.minpot_dir(view, &spec, start, goal, dir, steps, refine) {
                Ok((expanded, sectors)) => {
                    let cells = self.descend(view, &spec, start)?;
                    let length_m = spec.path_length_m(&cells);
                    return Ok(CellPath {
                        cells,
                        length_m,
                        expanded: expanded_total + expanded,
                        sectors,
                    });
                }
                Err(expanded) => expanded_total += expanded,
            }
        }
        Err(PlanError::Unreachable {
            start,
            goal,
            expanded: expanded_total,
            why: "MINPOT's sector fields found no monotone sweep in φ towards the start sector"
                .into(),
        })
    }

    /// One direction of MINPOT; Ok((labelled, sectors)) when the start got a value.
    #[allow(clippy::too_many_arguments)]
    fn minpot_dir(
        &mut self,
        view: &impl GridView,
        spec: &GridSpec,
        start: CCell,
        goal: CCell,
        dir: i32,
        steps: i32,
        refine: bool,
    ) -> Result<(usize, Vec<u16>), usize> {
        self.begin(spec.n_cells());
        let epoch = self.epoch;
        let mut labelled = 0usize;
        let gi = spec.index(goal);
        self.stamp[gi] = epoch;
        self.dist[gi] = 0.0;
        labelled += 1;
        let mut sectors = vec![goal.phi];
        let mut seeds = vec![gi as u32];
        let mut done_sector = vec![false; usize::from(spec.n_phi)];
        let mut step_of_sector = 0i32;
        loop {
            done_sector[usize::from(spec.phi_add(goal.phi, dir * step_of_sector))] = true;
            if self.sector_field(
                view,
                spec,
                start,
                dir,
                steps,
                step_of_sector,
                &seeds,
                &mut labelled,
                refine,
            ) {
                return Ok((labelled, sectors));
            }
            if steps == 0 {
                return Err(labelled);
            }
            // Choose the next intermediate sector: the farthest one any expansion reached that has
            // not been a field sector yet; its labelled cells seed the next field.
            let mut next = None;
            for s in (step_of_sector + 1..steps).rev() {
                let phi = spec.phi_add(goal.phi, dir * s);
                if done_sector[usize::from(phi)] {
                    continue;
                }
                let cells = self.labelled_in_sector(spec, phi);
                if !cells.is_empty() {
                    next = Some((s, cells));
                    break;
                }
            }
            let Some((s, cells)) = next else {
                return Err(labelled);
            };
            step_of_sector = s;
            sectors.push(spec.phi_add(goal.phi, dir * s));
            seeds = cells;
        }
    }

    fn labelled_in_sector(&self, spec: &GridSpec, phi: u16) -> Vec<u32> {
        let mut cells: Vec<u32> = (0..spec.n_rows())
            .map(|row| (row * usize::from(spec.n_phi) + usize::from(phi)) as u32)
            .filter(|&i| self.stamp[i as usize] == self.epoch)
            .collect();
        cells.sort_by(|&a, &b| {
            self.dist[a as usize]
                .total_cmp(&self.dist[b as usize])
                .then(a.cmp(&b))
        });
        cells
    }

    /// Grows the field in the sector `goal.phi + dir·at` from `seeds`, shooting φ expansions.
    /// Returns true once the start has a value.
    #[allow(clippy::too_many_arguments)]
    fn sector_field(
        &mut self,
        view: &impl GridView,
        spec: &GridSpec,
        start: CCell,
        dir: i32,
        steps: i32,
        at: i32,
        seeds: &[u32],
        labelled: &mut usize,
        refine: bool,
    ) -> bool {
        let epoch = self.epoch;
        self.queue.clear();
        let mut arrivals: Vec<u32> = Vec::new();
        let mut bound = f32::INFINITY;
        self.queue.extend(seeds.iter().copied());
        let start_i = spec.index(start) as u32;
        while let Some(i) = self.queue.pop_front() {
            if i == start_i {
                return true;
            }
            let c = spec.cell(i as usize);
            let d = self.dist[i as usize];
            if refine && d >= bound {
                // No later expansion can beat the arrivals so far: grow the start sector from them.
                // If the start is not in their part of the sector, carry on as plain MINPOT would.
                if self.start_field_multi(view, spec, start_i, &arrivals, labelled) {
                    return true;
                }
                bound = f32::INFINITY;
                arrivals.clear();
            }
            // Linear expansion along φ towards the start sector.
            let mut reached_start_sector = None;
            let ray_step = phi_step_m(spec, c.r);
            for k in 1..=(steps - at) {
                let cc = CCell {
                    phi: spec.phi_add(c.phi, dir * k),
                    ..c
                };
                let j = spec.index(cc);
                if self.stamp[j] == epoch || !view.is_free(cc) {
                    break;
                }
                self.stamp[j] = epoch;
                self.dist[j] = d + ray_step * k as f32;
                *labelled += 1;
                if at + k == steps {
                    reached_start_sector = Some(j as u32);
                }
            }
            if let Some(j) = reached_start_sector {
                if refine {
                    let a = spec.cell(j as usize);
                    let lb = f32::from(a.r.abs_diff(start.r)) * spec.dr_m as f32
                        + f32::from(a.z.abs_diff(start.z)) * spec.dz_m as f32;
                    bound = bound.min(self.dist[j as usize] + lb);
                    arrivals.push(j);
                } else if self.start_field(view, spec, start_i, j, labelled) {
                    return true;
                }
            }
            // Breadth-first step inside the sector (r and z neighbours only).
            for (nb, w) in slice_neighbours(spec, c) {
                let j = spec.index(nb);
                if self.stamp[j] != epoch && view.is_free(nb) {
                    self.stamp[j] = epoch;
                    self.dist[j] = d + w;
                    *labelled += 1;
                    self.queue.push_back(j as u32);
                }
            }
        }
        if refine && !arrivals.is_empty() {
            return self.start_field_multi(view, spec, start_i, &arrivals, labelled);
        }
        false
    }

    /// Cheapest-first field in the start sector from several arrivals until the start is settled.
    fn start_field_multi(
        &mut self,
        view: &impl GridView,
        spec: &GridSpec,
        start_i: u32,
        seeds: &[u32],
        labelled: &mut usize,
    ) -> bool {
        let epoch = self.epoch;
        let mut heap: BinaryHeap<Reverse<(u32, u32)>> = seeds
            .iter()
            .map(|&j| Reverse((self.dist[j as usize].to_bits(), j)))
            .collect();
        while let Some(Reverse((bits, i))) = heap.pop() {
            let d = f32::from_bits(bits);
            if d > self.dist[i as usize] {
                continue;
            }
            if i == start_i {
                return true;
            }
            let c = spec.cell(i as usize);
            for (nb, w) in slice_neighbours(spec, c) {
                let j = spec.index(nb);
                let nd = d + w;
                if (self.stamp[j] != epoch || nd < self.dist[j]) && view.is_free(nb) {
                    if self.stamp[j] != epoch {
                        *labelled += 1;
                    }
                    self.stamp[j] = epoch;
                    self.dist[j] = nd;
                    heap.push(Reverse((nd.to_bits(), j as u32)));
                }
            }
        }
        false
    }

    /// Breadth-first field in the start sector from `seed` until the start is labelled.
    fn start_field(
        &mut self,
        view: &impl GridView,
        spec: &GridSpec,
        start_i: u32,
        seed: u32,
        labelled: &mut usize,
    ) -> bool {
        let epoch = self.epoch;
        let mut q = VecDeque::new();
        q.push_back(seed);
        while let Some(i) = q.pop_front() {
            if i == start_i {
                return true;
            }
            let c = spec.cell(i as usize);
            let d = self.dist[i as usize];
            for (nb, w) in slice_neighbours(spec, c) {
                let j = spec.index(nb);
                if self.stamp[j] != epoch && view.is_free(nb) {
                    self.stamp[j] = epoch;
                    self.dist[j] = d + w;
                    *labelled += 1;
                    q.push_back(j as u32);
                }
            }
        }
        false
    }

    /// Follows the negative gradient from `start` to the 0-valued goal.
    fn descend(
        &self,
        view: &impl GridView,
        spec: &GridSpec,
        start: CCell,
    ) -> Result<Vec<CCell>, PlanError> {
        let mut cells = vec![start];
        let mut cur = start;
        let mut d = self.dist[spec.index(start)];
        while d > 0.0 {
            // The discrete negative gradient: the neighbour that minimises step length plus value
            // (so the path is never longer than the start's value), among strictly lower ones.
            let mut best: Option<(f32, f32, CCell)> = None;
            for nb in spec.neighbours(cur) {
                let j = spec.index(nb);
                if self.stamp[j] == self.epoch && view.is_free(nb) && self.dist[j] < d {
                    let via = self.dist[j] + spec.centre_distance_m(cur, nb) as f32;
                    if best.is_none_or(|(bv, _, _)| via < bv) {
                        best = Some((via, self.dist[j], nb));
                    }
                }
            }
            // Every labelled cell except the goal has a lower-valued neighbour (the cell it was
            // labelled from), so descent cannot get stuck; this is an invariant, not a fallback.
            let Some((_, bd, nb)) = best else {
                return Err(PlanError::Unreachable {
                    start,
                    goal: cur,
                    expanded: 0,
                    why: "distance field has a local minimum (bug)".into(),
                });
            };
            cells.push(nb);
            cur = nb;
            d = bd;
        }
        Ok(cells)
    }

    /// The optimal path on the grid: A* over face neighbours with the workspace distance between
    /// cell centres as edge cost and the straight-line distance to the goal as heuristic
    /// (consistent by the triangle inequality).
    pub fn optimal(
        &mut self,
        view: &impl GridView,
        start: CCell,
        goal: CCell,
    ) -> Result<CellPath, PlanError> {
        check_ends(view, start, goal)?;
        self.field_valid = false;
        let spec = *view.spec();
        self.begin(spec.n_cells());
        let epoch = self.epoch;
        let goal_xyz = spec.centre(goal).to_xyz();
        let h = |c: CCell| {
            let p = spec.centre(c).to_xyz();
            ((p[0] - goal_xyz[0]).powi(2)
                + (p[1] - goal_xyz[1]).powi(2)
                + (p[2] - goal_xyz[2]).powi(2))
            .sqrt()
        };
        let mut heap = BinaryHeap::new();
        let si = spec.index(start);
        self.stamp[si] = epoch;
        self.cost[si] = 0.0;
        self.parent[si] = si as u32;
        heap.push(Reverse((h(start).to_bits(), si as u32)));
        let gi = spec.index(goal);
        let mut expanded = 0;
        while let Some(Reverse((_, i))) = heap.pop() {
            let i = i as usize;
            if self.closed[i] == epoch {
                continue;
            }
            self.closed[i] = epoch;
            expanded += 1;
            if i == gi {
                let mut cells = vec![goal];
                let mut k = gi;
                while k != si {
                    k = self.parent[k] as usize;
                    cells.push(spec.cell(k));
                }
                cells.reverse();
                let length_m = spec.path_length_m(&cells);
                return Ok(CellPath {
                    cells,
                    length_m,
                    expanded,
                    sectors: Vec::new(),
                });
            }
            let c = spec.cell(i);
            let g = self.cost[i];
            for nb in spec.neighbours(c) {
                let j = spec.index(nb);
                if self.closed[j] == epoch || !view.is_free(nb) {
                    continue;
                }
                let ng = g + spec.centre_distance_m(c, nb);
                if self.stamp[j] != epoch || ng < self.cost[j] {
                    self.stamp[j] = epoch;
                    self.cost[j] = ng;
                    self.parent[j] = i as u32;
                    heap.push(Reverse(((ng + h(nb)).to_bits(), j as u32)));
                }
            }
        }
        Err(PlanError::Unreachable {
            start,
            goal,
            expanded,
            why: "the goal is not connected to the start in the free c-space".into(),
        })
    }
}

/// Neighbours inside an (r, z)-slice with their step lengths, metres.
fn slice_neighbours(spec: &GridSpec, c: CCell) -> impl Iterator<Item = (CCell, f32)> {
    let (dr, dz) = (spec.dr_m as f32, spec.dz_m as f32);
    [
        (c.r > 0).then(|| (CCell { r: c.r - 1, ..c }, dr)),
        (c.r + 1 < spec.n_r).then(|| (CCell { r: c.r + 1, ..c }, dr)),
        (c.z > 0).then(|| (CCell { z: c.z - 1, ..c }, dz)),
        (c.z + 1 < spec.n_z).then(|| (CCell { z: c.z + 1, ..c }, dz)),
    ]
    .into_iter()
    .flatten()
}

/// Length of one φ step at radial index `r` (chord between cell centres), metres.
fn phi_step_m(spec: &GridSpec, r: u16) -> f32 {
    let rc = (f64::from(r) + 0.5) * spec.dr_m;
    (2.0 * rc * (spec.dphi_rad() / 2.0).sin()) as f32
}

/// A grid given by a predicate, for tests and synthetic benchmarks.
pub struct FnGrid<F: Fn(CCell) -> bool> {
    /// The grid.
    pub spec: GridSpec,
    /// Free-cell predicate.
    pub free: F,
}

impl<F: Fn(CCell) -> bool> GridView for FnGrid<F> {
    fn spec(&self) -> &GridSpec {
        &self.spec
    }
    fn is_free(&self, c: CCell) -> bool {
        (self.free)(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> GridSpec {
        GridSpec {
            dr_m: 0.05,
            dz_m: 0.05,
            n_phi: 60,
            n_r: 12,
            n_z: 10,
            z0_m: 0.0,
        }
    }

    fn check_path(view: &impl GridView, p: &CellPath, start: CCell, goal: CCell) {
        assert_eq!(p.cells.first(), Some(&start));
        assert_eq!(p.cells.last(), Some(&goal));
        for c in &p.cells {
            assert!(view.is_free(*c), "{c:?} is blocked");
        }
        for w in p.cells.windows(2) {
            assert!(view.spec().neighbours(w[0]).any(|n| n == w[1]));
        }
    }

    #[test]
    fn free_grid_minpot_is_optimal_at_equal_radius() {
        let g = FnGrid {
            spec: spec(),
            free: |_| true,
        };
        let mut pl = Planner::new();
        let s = CCell { r: 6, phi: 5, z: 3 };
        let t = CCell {
            r: 6,
            phi: 15,
            z: 3,
        };
        let m = pl.minpot(&g, s, t).expect("path");
        let o = pl.optimal(&g, s, t).expect("path");
        check_path(&g, &m, s, t);
        assert_eq!(m.cells.len(), 11);
        assert!((m.length_m - o.length_m).abs() < 1e-9);
    }

    #[test]
    fn wall_with_a_gap_up_high_is_passed_over() {
        // A wall at φ = 10 everywhere except z = 9: the field must climb in the goal's sector.
        let g = FnGrid {
            spec: spec(),
            free: |c: CCell| c.phi != 10 || c.z == 9,
        };
        let mut pl = Planner::new();
        let s = CCell { r: 6, phi: 5, z: 2 };
        let t = CCell {
            r: 6,
            phi: 15,
            z: 2,
        };
        let m = pl.minpot(&g, s, t).expect("path");
        check_path(&g, &m, s, t);
        assert!(m.cells.iter().any(|c| c.phi == 10 && c.z == 9));
    }

    #[test]
    fn two_staggered_walls_need_an_intermediate_sector() {
        // Wall A (φ = 10) open only at r = 11, wall B (φ = 20) open only at r = 0, and the goal
        // sector itself split so that no single ray from it passes both walls.
        let g = FnGrid {
            spec: spec(),
            free: |c: CCell| !((c.phi == 10 && c.r != 11) || (c.phi == 20 && c.r != 0)),
        };
        let mut pl = Planner::new();
        let s = CCell {
            r: 5,
            phi: 25,
            z: 4,
        };
        let t = CCell { r: 5, phi: 5, z: 4 };
        let m = pl.minpot(&g, s, t).expect("path");
        check_path(&g, &m, s, t);
        assert!(
            m.sectors.len() >= 2,
            "intermediate sectors used: {:?}",
            m.sectors
        );
        let o = pl.optimal(&g, s, t).expect("path");
        assert!(o.length_m <= m.length_m + 1e-9);
    }

    #[test]
    fn enclosed_goal_is_unreachable_for_both() {
        let t = CCell {
            r: 5,
            phi: 30,
            z: 5,
        };
        let g = FnGrid {
            spec: spec(),
            free: move |c: CCell| {
                c == t || (c.r.abs_diff(t.r) + c.phi.abs_diff(t.phi) + c.z.abs_diff(t.z)) != 1
            },
        };
        let mut pl = Planner::new();
        let s = CCell { r: 1, phi: 1, z: 1 };
        assert!(matches!(
            pl.minpot(&g, s, t),
            Err(PlanError::Unreachable { .. })
        ));
        assert!(matches!(
            pl.optimal(&g, s, t),
            Err(PlanError::Unreachable { .. })
        ));
    }

    #[test]
    fn blocked_ends_are_reported_first() {
        let g = FnGrid {
            spec: spec(),
            free: |c: CCell| c.z != 0,
        };
        let mut pl = Planner::new();
        let bad = CCell { r: 1, phi: 1, z: 0 };
        let ok = CCell { r: 1, phi: 1, z: 1 };
        assert!(matches!(
            pl.minpot(&g, bad, ok),
            Err(PlanError::StartForbidden { .. })
        ));
        assert!(matches!(
            pl.optimal(&g, ok, bad),
            Err(PlanError::GoalForbidden { .. })
        ));
    }
}
