//! The cylindrical grid shared by c-space and workspace cells.

use std::f64::consts::TAU;

use wismo_robot::Cyl;

/// A c-space cell: the wrist-centre position in cylindrical coordinates of the robot base frame,
/// as indices into a [`GridSpec`].
///
/// `r` counts radial cells from the J1 axis, `phi` azimuth cells from φ = 0 counter-clockwise,
/// `z` height cells from the grid's lowest plane.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct CCell {
    /// Radial index.
    pub r: u16,
    /// Azimuth index (cyclic).
    pub phi: u16,
    /// Height index.
    pub z: u16,
}

/// A workspace elementary cell: a cylindrical volume element of the robot base frame, on the same
/// grid as the c-space so that the rotational symmetry is an index shift in φ.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct WCell {
    /// Radial index.
    pub r: u16,
    /// Azimuth index (cyclic).
    pub phi: u16,
    /// Height index.
    pub z: u16,
}

/// Resolution and extent of the cylindrical grid.
///
/// Cell `(r, phi, z)` covers `r ∈ [r·dr, (r+1)·dr]`, `φ ∈ [phi·dφ, (phi+1)·dφ]` and
/// `z ∈ [z0 + z·dz, z0 + (z+1)·dz]`, closed. φ wraps around: `n_phi · dφ = 2π`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridSpec {
    /// Radial cell size, metres.
    pub dr_m: f64,
    /// Height cell size, metres.
    pub dz_m: f64,
    /// Number of azimuth cells around the full circle.
    pub n_phi: u16,
    /// Number of radial cells.
    pub n_r: u16,
    /// Number of height cells.
    pub n_z: u16,
    /// Height of the grid's lowest plane in the base frame, metres.
    pub z0_m: f64,
}

impl GridSpec {
    /// The paper's resolution (5 cm × 5 cm × 2°) with the given extent.
    pub fn paper(n_r: u16, n_z: u16, z0_m: f64) -> Self {
        Self {
            dr_m: 0.05,
            dz_m: 0.05,
            n_phi: 180,
            n_r,
            n_z,
            z0_m,
        }
    }

    /// Azimuth cell size, radians.
    pub fn dphi_rad(&self) -> f64 {
        TAU / f64::from(self.n_phi)
    }

    /// Number of (r, z) rows; each row holds `n_phi` cells.
    pub fn n_rows(&self) -> usize {
        usize::from(self.n_r) * usize::from(self.n_z)
    }

    /// Total number of cells.
    pub fn n_cells(&self) -> usize {
        self.n_rows() * usize::from(self.n_phi)
    }

    /// Row index of an (r, z) pair: `z · n_r + r`.
    pub fn row(&self, r: u16, z: u16) -> usize {
        usize::from(z) * usize::from(self.n_r) + usize::from(r)
    }

    /// The (r, z) pair of a row index.
    pub fn row_rz(&self, row: usize) -> (u16, u16) {
        let n_r = usize::from(self.n_r);
        // Rows never exceed u16 × u16, so both fit.
        ((row % n_r) as u16, (row / n_r) as u16)
    }

    /// Linear index of a c-space cell (row-major, φ fastest).
    pub fn index(&self, c: CCell) -> usize {
        self.row(c.r, c.z) * usize::from(self.n_phi) + usize::from(c.phi)
    }

    /// The c-space cell of a linear index.
    pub fn cell(&self, index: usize) -> CCell {
        let n_phi = usize::from(self.n_phi);
        let (r, z) = self.row_rz(index / n_phi);
        CCell {
            r,
            phi: (index % n_phi) as u16,
            z,
        }
    }

    /// Whether the indices lie inside the grid.
    pub fn contains(&self, c: CCell) -> bool {
        c.r < self.n_r && c.phi < self.n_phi && c.z < self.n_z
    }

    /// The cell containing a cylindrical point, if inside the grid.
    pub fn ccell_at(&self, p: Cyl) -> Option<CCell> {
        let r = (p.r_m / self.dr_m).floor();
        let z = ((p.z_m - self.z0_m) / self.dz_m).floor();
        let phi = (p.phi_rad.rem_euclid(TAU) / self.dphi_rad()).floor();
        if r < 0.0 || z < 0.0 || r >= f64::from(self.n_r) || z >= f64::from(self.n_z) {
            return None;
        }
        let phi = (phi as u16).min(self.n_phi - 1);
        Some(CCell {
            r: r as u16,
            phi,
            z: z as u16,
        })
    }

    /// Centre of a cell in cylindrical coordinates.
    pub fn centre(&self, c: CCell) -> Cyl {
        Cyl {
            r_m: (f64::from(c.r) + 0.5) * self.dr_m,
            phi_rad: (f64::from(c.phi) + 0.5) * self.dphi_rad(),
            z_m: self.z0_m + (f64::from(c.z) + 0.5) * self.dz_m,
        }
    }

    /// Radial bounds of radial index `r`, metres.
    pub fn r_bounds(&self, r: u16) -> (f64, f64) {
        (f64::from(r) * self.dr_m, f64::from(r + 1) * self.dr_m)
    }

    /// Height bounds of height index `z`, metres.
    pub fn z_bounds(&self, z: u16) -> (f64, f64) {
        (
            self.z0_m + f64::from(z) * self.dz_m,
            self.z0_m + f64::from(z + 1) * self.dz_m,
        )
    }

    /// Azimuth bounds of azimuth index `phi`, radians (upper bound may reach 2π).
    pub fn phi_bounds(&self, phi: u16) -> (f64, f64) {
        (
            f64::from(phi) * self.dphi_rad(),
            f64::from(phi + 1) * self.dphi_rad(),
        )
    }

    /// The azimuth index `phi + delta`, wrapped.
    pub fn phi_add(&self, phi: u16, delta: i32) -> u16 {
        (i32::from(phi) + delta).rem_euclid(i32::from(self.n_phi)) as u16
    }

    /// The face neighbours of a cell (±r, ±φ, ±z) inside the grid, in a fixed order.
    pub fn neighbours(&self, c: CCell) -> impl Iterator<Item = CCell> + '_ {
        let n = [
            (c.r > 0).then(|| CCell { r: c.r - 1, ..c }),
            (c.r + 1 < self.n_r).then(|| CCell { r: c.r + 1, ..c }),
            Some(CCell {
                phi: self.phi_add(c.phi, -1),
                ..c
            }),
            Some(CCell {
                phi: self.phi_add(c.phi, 1),
                ..c
            }),
            (c.z > 0).then(|| CCell { z: c.z - 1, ..c }),
            (c.z + 1 < self.n_z).then(|| CCell { z: c.z + 1, ..c }),
        ];
        n.into_iter().flatten()
    }

    /// Straight-line distance between two cell centres in the workspace, metres.
    pub fn centre_distance_m(&self, a: CCell, b: CCell) -> f64 {
        let pa = self.centre(a).to_xyz();
        let pb = self.centre(b).to_xyz();
        ((pa[0] - pb[0]).powi(2) + (pa[1] - pb[1]).powi(2) + (pa[2] - pb[2]).powi(2)).sqrt()
    }

    /// Length of a cell path measured between consecutive cell centres, metres.
    pub fn path_length_m(&self, cells: &[CCell]) -> f64 {
        cells
            .windows(2)
            .map(|w| self.centre_distance_m(w[0], w[1]))
            .sum()
    }
}

/// A set of cells stored as one φ bitmask per (r, z) row.
///
/// Because φ is the fastest index and a row fits in a few words, a run of cells along φ (the
/// OCMEM entry shape) is one to three word ORs.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CellSet {
    n_phi: u16,
    words_per_row: usize,
    words: Vec<u64>,
}

impl CellSet {
    /// An empty set sized for `spec`.
    pub fn new(spec: &GridSpec) -> Self {
        let words_per_row = usize::from(spec.n_phi).div_ceil(64);
        Self {
            n_phi: spec.n_phi,
            words_per_row,
            words: vec![0; spec.n_rows() * words_per_row],
        }
    }

    /// Words per row.
    pub fn words_per_row(&self) -> usize {
        self.words_per_row
    }

    /// The raw words (row-major), for fast combination.
    pub fn words(&self) -> &[u64] {
        &self.words
    }

    /// Whether the cell at row `row`, azimuth `phi` is in the set.
    pub fn get(&self, row: usize, phi: u16) -> bool {
        let p = usize::from(phi);
        self.words[row * self.words_per_row + p / 64] >> (p % 64) & 1 == 1
    }

    /// Adds one cell.
    pub fn set(&mut self, row: usize, phi: u16) {
        let p = usize::from(phi);
        self.words[row * self.words_per_row + p / 64] |= 1 << (p % 64);
    }

    /// Adds the cyclic run of `len` cells starting at `start` in row `row`; `len ≥ n_phi` fills it.
    #[inline]
    pub fn set_run(&mut self, row: usize, start: u32, len: u32) {
        let n = u32::from(self.n_phi);
        if len >= n {
            self.fill_row(row);
            return;
        }
        // Callers pass start < 2n (an entry start plus an azimuth index), so one subtraction wraps.
        let mut start = start;
        while start >= n {
            start -= n;
        }
        let end = start + len;
        let base = row * self.words_per_row;
        if end <= n {
            self.set_linear(base, start, end);
        } else {
            self.set_linear(base, start, n);
            self.set_linear(base, 0, end - n);
        }
    }

    #[inline]
    fn set_linear(&mut self, base: usize, start: u32, end: u32) {
        // Sets bits [start, end) of the row starting at word `base`, one masked OR per word, with
        // no loop over bits.
        let first = (start / 64) as usize;
        let last = ((end - 1) / 64) as usize;
        for w in first..=last {
            let lo = start.saturating_sub(64 * w as u32).min(64);
            let hi = (end - 64 * w as u32).min(64);
            let width = hi - lo;
            let mask = if width == 64 {
                u64::MAX
            } else {
                ((1u64 << width) - 1) << lo
            };
            self.words[base + w] |= mask;
        }
    }

    /// Adds the whole row.
    pub fn fill_row(&mut self, row: usize) {
        let n = u32::from(self.n_phi);
        self.set_linear(row * self.words_per_row, 0, n);
    }

    /// Adds every cell of `other` (same grid).
    pub fn union_with(&mut self, other: &CellSet) {
        debug_assert_eq!(self.words.len(), other.words.len());
        for (a, b) in self.words.iter_mut().zip(&other.words) {
            *a |= *b;
        }
    }

    /// Removes every cell of one row.
    pub fn clear_row(&mut self, row: usize) {
        let w = self.words_per_row;
        self.words[row * w..(row + 1) * w].fill(0);
    }

    /// Removes every cell.
    pub fn clear(&mut self) {
        self.words.fill(0);
    }

    /// Number of cells in the set.
    pub fn count(&self) -> usize {
        self.words.iter().map(|w| w.count_ones() as usize).sum()
    }
}
