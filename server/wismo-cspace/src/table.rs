//! The OCMEM table: for each workspace ring at φ = 0, the c-space runs its cell forbids.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

use crate::arm::{ArmModel, Interval, Part, StaticReason};
use crate::cover::{Sample, convex_hull, dist_to_hull, mark_sample, sample_blob};
use crate::grid::{CellSet, GridSpec};

mod build;
mod file;

pub use build::timed_build;
pub use file::FORMAT_VERSION;
use file::*;

/// One OCMEM entry: c-space cells `(row, start .. start+len)` (φ cyclic) that a workspace cell at
/// φ = 0 forbids. For a workspace cell at azimuth index p the run starts at `start + p`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Entry {
    /// C-space row `(r, z)` as [`GridSpec::row`].
    pub row: u32,
    /// First azimuth index of the run.
    pub start: u16,
    /// Run length in cells.
    pub len: u16,
}

/// What a table depends on; two tables with equal keys are interchangeable.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TableKey {
    /// Stable hash of the arm model (geometry, limits, hand, load).
    pub arm_hash: u64,
    /// The grid.
    pub spec: GridSpec,
    /// Safety padding added around every link, metres.
    pub padding_m: f64,
}

impl TableKey {
    /// The key for an arm, grid and padding.
    pub fn new(arm: &ArmModel, spec: GridSpec, padding_m: f64) -> Self {
        Self {
            arm_hash: fnv1a(format!("{arm:?}").as_bytes()),
            spec,
            padding_m,
        }
    }

    /// File name of the cached table, unique per key.
    pub fn file_name(&self) -> String {
        let s = &self.spec;
        format!(
            "ocmem-v{FORMAT_VERSION}-{:016x}-{}x{}x{}-{}x{}-z{}-p{}.bin",
            self.arm_hash,
            (s.dr_m * 1e4).round() as i64,
            (s.dz_m * 1e4).round() as i64,
            s.n_phi,
            s.n_r,
            s.n_z,
            (s.z0_m * 1e4).round() as i64,
            (self.padding_m * 1e4).round() as i64,
        )
    }
}

/// Errors loading or storing a table.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    /// Reading or writing the file failed.
    #[error("OCMEM table file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not a table of this format version, is truncated or corrupt.
    #[error("OCMEM table file {path} is invalid: {reason}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What was wrong.
        reason: String,
    },
    /// The file holds a table for another robot, grid or padding.
    #[error("OCMEM table file {path} was built for another key")]
    KeyMismatch {
        /// The file.
        path: PathBuf,
    },
}

/// Size figures of a table, bytes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TableStats {
    /// Workspace rings (cells at φ = 0) with at least one entry.
    pub rings_used: usize,
    /// Total OCMEM runs.
    pub entries: usize,
    /// Naive table without symmetry: one c-space bitmap per workspace cell.
    pub naive_bytes: u64,
    /// One c-space bitmap per workspace ring (symmetry only).
    pub symmetric_bitmap_bytes: u64,
    /// Runs in memory (8 bytes each).
    pub runs_bytes: u64,
    /// The encoded file.
    pub file_bytes: u64,
}

/// The OCMEM table with the static mask it was built with.
#[derive(Clone, Debug, PartialEq)]
pub struct OcmemTable {
    key: TableKey,
    /// CSR offsets into `entries` per workspace ring (`n_rows + 1`).
    ring_start: Vec<u32>,
    entries: Vec<Entry>,
    /// Static reason per c-space row, if every cell of the row is forbidden.
    row_reason: Vec<Option<StaticReason>>,
    /// Distinct masks of the azimuth indices within the J1 limits (with a lateral offset J1
    /// depends on the row as well as on φ).
    phi_masks: Vec<Vec<bool>>,
    /// Per c-space row, its index into `phi_masks`.
    row_mask: Vec<u16>,
    /// Difference coding between neighbouring cells: per ring, the entries not already covered by
    /// an entry of the ring one cell below (same row, containing run). Derived, not stored.
    delta_start: Vec<u32>,
    delta: Vec<Entry>,
    /// The table of the finer grid the planner falls back on, once built or loaded (derived:
    /// shared by every scene that shares this table, and no part of its identity).
    finer: Finer,
}

/// The slot of a table's finer table.
#[derive(Debug, Default)]
struct Finer(Mutex<Option<Arc<OcmemTable>>>);

impl Clone for Finer {
    fn clone(&self) -> Self {
        Self(Mutex::new(self.get()))
    }
}

impl PartialEq for Finer {
    /// Derived data: two tables are equal whatever their finer tables.
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl Finer {
    fn get(&self) -> Option<Arc<OcmemTable>> {
        // A poisoned slot only means a build panicked; it still holds a whole table or none.
        self.0.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }
}

/// How a call obtained a finer table, if it did: (loaded from the cache, else built; seconds).
pub type Obtained = Option<(bool, f64)>;

impl OcmemTable {
    /// The entries of `ring` not covered by the ring one cell below it (see
    /// [`OcmemTable::map_ring_run_after_below`]).
    pub fn delta_entries(&self, ring: usize) -> &[Entry] {
        &self.delta[self.delta_start[ring] as usize..self.delta_start[ring + 1] as usize]
    }

    /// As [`OcmemTable::map_ring_run`], for a ring whose neighbour one cell below was just mapped
    /// with the same azimuth run: only the entries that neighbour did not already cover are
    /// applied. A shifted and widened run of a covered entry stays inside the shifted and widened
    /// run of its cover, so the union is unchanged — the paper's difference coding.
    #[inline]
    pub fn map_ring_run_after_below(
        &self,
        ring: usize,
        p_start: u16,
        p_len: u16,
        out: &mut CellSet,
    ) {
        set_shifted_runs(self.delta_entries(ring), p_start, p_len, out);
    }

    /// The key the table was built for.
    pub fn key(&self) -> &TableKey {
        &self.key
    }

    /// The grid.
    pub fn spec(&self) -> &GridSpec {
        &self.key.spec
    }

    /// The finer grid of this table's grid: half the cell size in r, z and φ over the same
    /// extent (8 times the cells), on which the planner falls back when this grid is closed.
    pub fn finer_spec(&self) -> GridSpec {
        let c = self.spec();
        GridSpec {
            dr_m: c.dr_m * 0.5,
            dz_m: c.dz_m * 0.5,
            n_phi: c.n_phi.saturating_mul(2),
            n_r: c.n_r.saturating_mul(2),
            n_z: c.n_z.saturating_mul(2),
            z0_m: c.z0_m,
        }
    }

    /// The table of [`OcmemTable::finer_spec`] for the same arm (`arm` must be the one this
    /// table was built for) and padding: built once per table (and shared by its clones),
    /// loaded from or stored in the folder `tables_dir` when given. Returns the table and, when
    /// this call obtained it, whether it was loaded and the seconds it took.
    pub fn finer(
        &self,
        arm: &ArmModel,
        tables_dir: Option<&Path>,
        progress: bool,
    ) -> Result<(Arc<OcmemTable>, Obtained), TableError> {
        let mut slot = self.finer.0.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(t) = &*slot {
            return Ok((Arc::clone(t), None));
        }
        let spec = self.finer_spec();
        let t0 = Instant::now();
        let (table, loaded) = match tables_dir {
            Some(dir) => Self::load_or_build(dir, arm, spec, self.key.padding_m, progress)?,
            None => (Self::build(arm, spec, self.key.padding_m, progress), false),
        };
        let table = Arc::new(table);
        *slot = Some(Arc::clone(&table));
        Ok((table, Some((loaded, t0.elapsed().as_secs_f64()))))
    }

    /// The entries V_a(e) of the workspace cell at ring `ring` (row index), φ = 0.
    pub fn entries(&self, ring: usize) -> &[Entry] {
        &self.entries[self.ring_start[ring] as usize..self.ring_start[ring + 1] as usize]
    }

    /// The static reason of a c-space cell, if it is forbidden regardless of obstacles.
    pub fn static_reason(&self, row: usize, phi: u16) -> Option<StaticReason> {
        self.row_reason[row].or((!self.phi_masks[usize::from(self.row_mask[row])]
            [usize::from(phi)])
        .then_some(StaticReason::JointLimit))
    }

    /// The static mask as a cell set.
    pub fn static_mask(&self) -> CellSet {
        let spec = self.spec();
        let mut set = CellSet::new(spec);
        for row in 0..spec.n_rows() {
            if self.row_reason[row].is_some() {
                set.fill_row(row);
            } else {
                for k in 0..spec.n_phi {
                    if !self.phi_masks[usize::from(self.row_mask[row])][usize::from(k)] {
                        set.set(row, k);
                    }
                }
            }
        }
        set
    }

    /// Adds the c-space cells forbidden by the workspace cells of ring `ring` at azimuth indices
    /// `p_start .. p_start + p_len` (cyclic) to `out`. The union of shifted runs is again one run
    /// per entry, which is why the table stores runs along φ.
    #[inline]
    pub fn map_ring_run(&self, ring: usize, p_start: u16, p_len: u16, out: &mut CellSet) {
        set_shifted_runs(self.entries(ring), p_start, p_len, out);
    }

    /// Size figures, with the encoded file size.
    pub fn stats(&self) -> TableStats {
        let s = self.spec();
        let cells = s.n_cells() as u64;
        let rings = s.n_rows() as u64;
        TableStats {
            rings_used: (0..s.n_rows())
                .filter(|&r| !self.entries(r).is_empty())
                .count(),
            entries: self.entries.len(),
            naive_bytes: cells * cells.div_ceil(8),
            symmetric_bitmap_bytes: rings * cells.div_ceil(8),
            runs_bytes: self.entries.len() as u64 * 8,
            file_bytes: self.encode().len() as u64,
        }
    }
}

/// Adds each entry's run of c-space cells, shifted by the azimuth run's start `p_start` and
/// widened by its length `p_len` less one, to `out`.
#[inline]
fn set_shifted_runs(entries: &[Entry], p_start: u16, p_len: u16, out: &mut CellSet) {
    let extra = u32::from(p_len.max(1)) - 1;
    for e in entries {
        out.set_run(
            e.row as usize,
            u32::from(e.start) + u32::from(p_start),
            u32::from(e.len) + extra,
        );
    }
}
