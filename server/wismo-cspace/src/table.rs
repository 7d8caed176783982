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

/// Where cached tables go when the application says so ([`OcmemTable::set_cache_dir`]).
static CACHE_DIR: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();

/// Stable 64-bit FNV-1a (std's hasher is not stable across releases, file keys must be).
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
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

/// Current file format version.
pub const FORMAT_VERSION: u32 = 2;
const MAGIC: &[u8; 8] = b"WISMOCM\0";

/// Result of building one c-space row.
struct RowResult {
    reason: Option<StaticReason>,
    /// (workspace ring, c-space run start, run length) for this c-space row.
    hits: Vec<(u32, u16, u16)>,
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

    fn assemble(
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
        let extra = u32::from(p_len.max(1)) - 1;
        for e in self.delta_entries(ring) {
            out.set_run(
                e.row as usize,
                u32::from(e.start) + u32::from(p_start),
                u32::from(e.len) + extra,
            );
        }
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
    /// loaded from or stored in `world_dir`'s cache when given. Returns the table and, when
    /// this call obtained it, whether it was loaded and the seconds it took.
    pub fn finer(
        &self,
        arm: &ArmModel,
        world_dir: Option<&Path>,
        progress: bool,
    ) -> Result<(Arc<OcmemTable>, Obtained), TableError> {
        let mut slot = self.finer.0.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(t) = &*slot {
            return Ok((Arc::clone(t), None));
        }
        let spec = self.finer_spec();
        let t0 = Instant::now();
        let (table, loaded) = match world_dir {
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
        let extra = u32::from(p_len.max(1)) - 1;
        for e in self.entries(ring) {
            out.set_run(
                e.row as usize,
                u32::from(e.start) + u32::from(p_start),
                u32::from(e.len) + extra,
            );
        }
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

    /// Path of the cached table for `key`: `<dir>/<file>` in the folder given to
    /// [`OcmemTable::set_cache_dir`], else `<world>/cache/<file>`.
    pub fn cache_path(world_dir: &Path, key: &TableKey) -> PathBuf {
        Self::cache_dir(world_dir).join(key.file_name())
    }

    /// The folder cached tables of a world go to: the process-wide one if set, else
    /// `<world>/cache/`.
    pub fn cache_dir(world_dir: &Path) -> PathBuf {
        CACHE_DIR
            .get()
            .cloned()
            .unwrap_or_else(|| world_dir.join("cache"))
    }

    /// Sends every cached table of this process to `dir` instead of `<world>/cache/`. The
    /// application sets it once at start (the `wismo` binary: the user's cache folder), so
    /// that a world folder is only read. Tables of any world may share a folder: the file name
    /// is the [`TableKey`] (arm, grid, padding), which is all a table depends on. Returns the
    /// folder already set, if one was.
    pub fn set_cache_dir(dir: PathBuf) -> Result<(), PathBuf> {
        CACHE_DIR.set(dir)
    }

    /// Loads the cached table for `key`, or builds and stores it. Returns the table and whether it
    /// was loaded from the cache.
    pub fn load_or_build(
        world_dir: &Path,
        arm: &ArmModel,
        spec: GridSpec,
        padding_m: f64,
        progress: bool,
    ) -> Result<(Self, bool), TableError> {
        let key = TableKey::new(arm, spec, padding_m);
        let path = Self::cache_path(world_dir, &key);
        if path.exists() {
            match Self::load(&path, Some(&key)) {
                Ok(t) => return Ok((t, true)),
                // A stale or corrupt cache is rebuilt, not fatal: it is derived data.
                Err(TableError::Invalid { .. } | TableError::KeyMismatch { .. }) => {}
                Err(e) => return Err(e),
            }
        }
        let t = Self::build(arm, spec, padding_m, progress);
        t.save(&path)?;
        Ok((t, false))
    }

    /// Writes the table (atomically: a temporary file renamed into place).
    pub fn save(&self, path: &Path) -> Result<(), TableError> {
        let io = |source| TableError::Io {
            path: path.to_path_buf(),
            source,
        };
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        // A name of its own per writer: parallel tests (threads and processes) may build the
        // same table at once, and each must rename a complete file of its own into place.
        static WRITERS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let n = WRITERS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let tmp = path.with_extension(format!("tmp.{}.{n}", std::process::id()));
        let mut f = std::fs::File::create(&tmp).map_err(io)?;
        f.write_all(&self.encode()).map_err(io)?;
        f.sync_all().map_err(io)?;
        std::fs::rename(&tmp, path).map_err(io)
    }

    /// Reads a table; with `expect` the key must match.
    pub fn load(path: &Path, expect: Option<&TableKey>) -> Result<Self, TableError> {
        let mut bytes = Vec::new();
        std::fs::File::open(path)
            .and_then(|mut f| f.read_to_end(&mut bytes))
            .map_err(|source| TableError::Io {
                path: path.to_path_buf(),
                source,
            })?;
        let t = Self::decode(&bytes).map_err(|reason| TableError::Invalid {
            path: path.to_path_buf(),
            reason,
        })?;
        if let Some(k) = expect
            && t.key != *k
        {
            return Err(TableError::KeyMismatch {
                path: path.to_path_buf(),
            });
        }
        Ok(t)
    }

    /// The file encoding: header, static mask, then per ring its runs grouped into blocks of
    /// consecutive c-space rows with equal (start, len), each field delta-coded against the previous
    /// block as zig-zag varints (the paper's difference coding between neighbouring cells), and a
    /// CRC-32 of everything before it.
    pub fn encode(&self) -> Vec<u8> {
        let s = &self.key.spec;
        let mut out = Vec::new();
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&self.key.arm_hash.to_le_bytes());
        for v in [s.dr_m, s.dz_m, s.z0_m, self.key.padding_m] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        for v in [s.n_phi, s.n_r, s.n_z] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.extend(self.row_reason.iter().map(|r| reason_code(*r)));
        out.extend_from_slice(&(self.phi_masks.len() as u16).to_le_bytes());
        for mask in &self.phi_masks {
            out.extend(mask.iter().map(|&a| u8::from(a)));
        }
        for m in &self.row_mask {
            out.extend_from_slice(&m.to_le_bytes());
        }
        let mut prev = [0i64; 3];
        for ring in 0..s.n_rows() {
            let mut sorted: Vec<Entry> = self.entries(ring).to_vec();
            sorted.sort_unstable_by_key(|e| (e.start, e.len, e.row));
            let mut blocks: Vec<(u32, u32, u16, u16)> = Vec::new();
            for e in sorted {
                match blocks.last_mut() {
                    Some(b) if b.2 == e.start && b.3 == e.len && b.0 + b.1 == e.row => b.1 += 1,
                    _ => blocks.push((e.row, 1, e.start, e.len)),
                }
            }
            put_varint(&mut out, blocks.len() as u64);
            for (row, count, start, len) in blocks {
                let cur = [i64::from(row), i64::from(start), i64::from(len)];
                for i in 0..3 {
                    put_varint(&mut out, zigzag(cur[i] - prev[i]));
                }
                put_varint(&mut out, u64::from(count - 1));
                prev = cur;
            }
        }
        let crc = crc32fast::hash(&out);
        out.extend_from_slice(&crc.to_le_bytes());
        out
    }

    /// Decodes [`OcmemTable::encode`]'s output.
    pub fn decode(bytes: &[u8]) -> Result<Self, String> {
        if bytes.len() < MAGIC.len() + 4 + 4 {
            return Err("truncated".into());
        }
        let (body, crc) = bytes.split_at(bytes.len() - 4);
        let crc = u32::from_le_bytes([crc[0], crc[1], crc[2], crc[3]]);
        if crc32fast::hash(body) != crc {
            return Err("checksum mismatch (truncated or corrupt)".into());
        }
        let mut rd = Reader { b: body, i: 0 };
        if rd.take(8)? != MAGIC {
            return Err("not an OCMEM table".into());
        }
        let version = u32::from_le_bytes(rd.arr()?);
        if version != FORMAT_VERSION {
            return Err(format!(
                "format version {version}, expected {FORMAT_VERSION}"
            ));
        }
        let arm_hash = u64::from_le_bytes(rd.arr()?);
        let dr_m = f64::from_le_bytes(rd.arr()?);
        let dz_m = f64::from_le_bytes(rd.arr()?);
        let z0_m = f64::from_le_bytes(rd.arr()?);
        let padding_m = f64::from_le_bytes(rd.arr()?);
        let n_phi = u16::from_le_bytes(rd.arr()?);
        let n_r = u16::from_le_bytes(rd.arr()?);
        let n_z = u16::from_le_bytes(rd.arr()?);
        if n_phi == 0 || n_r == 0 || n_z == 0 {
            return Err("empty grid".into());
        }
        let spec = GridSpec {
            dr_m,
            dz_m,
            n_phi,
            n_r,
            n_z,
            z0_m,
        };
        let n_rows = spec.n_rows();
        let row_reason = rd
            .take(n_rows)?
            .iter()
            .map(|&c| reason_from_code(c))
            .collect::<Result<Vec<_>, _>>()?;
        let n_masks = usize::from(u16::from_le_bytes(rd.arr()?));
        let mut phi_masks = Vec::with_capacity(n_masks);
        for _ in 0..n_masks {
            phi_masks.push(
                rd.take(usize::from(n_phi))?
                    .iter()
                    .map(|&a| a != 0)
                    .collect::<Vec<bool>>(),
            );
        }
        let mut row_mask = Vec::with_capacity(n_rows);
        for _ in 0..n_rows {
            let m = u16::from_le_bytes(rd.arr()?);
            if usize::from(m) >= n_masks {
                return Err("J1 mask index out of range".into());
            }
            row_mask.push(m);
        }
        let mut ring_start = Vec::with_capacity(n_rows + 1);
        let mut entries = Vec::new();
        let mut prev = [0i64; 3];
        for _ in 0..n_rows {
            ring_start.push(entries.len() as u32);
            let first = entries.len();
            let n_blocks = rd.varint()?;
            for _ in 0..n_blocks {
                let mut cur = [0i64; 3];
                for i in 0..3 {
                    cur[i] = prev[i] + unzigzag(rd.varint()?);
                }
                let count = rd.varint()? + 1;
                let (row, start, len) = (cur[0], cur[1], cur[2]);
                if row < 0
                    || row as u64 + count > n_rows as u64
                    || !(0..i64::from(n_phi)).contains(&start)
                    || !(1..=i64::from(n_phi)).contains(&len)
                {
                    return Err("entry out of range".into());
                }
                for k in 0..count {
                    entries.push(Entry {
                        row: (row as u64 + k) as u32,
                        start: start as u16,
                        len: len as u16,
                    });
                }
                prev = cur;
            }
            entries[first..].sort_unstable();
        }
        ring_start.push(entries.len() as u32);
        if rd.i != body.len() {
            return Err("trailing bytes".into());
        }
        Ok(Self::assemble(
            TableKey {
                arm_hash,
                spec,
                padding_m,
            },
            ring_start,
            entries,
            row_reason,
            phi_masks,
            row_mask,
        ))
    }
}

/// Builds one c-space row: its static reason, or the workspace rings its swept arm touches.
#[allow(clippy::too_many_arguments)]
fn build_row(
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

fn seg_dist3(a: [f64; 3], b: [f64; 3], p: [f64; 3]) -> f64 {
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

fn clear_row(set: &mut CellSet, row: usize) {
    // Clearing through the public API would need a mutable words accessor; rebuild via xor.
    set.clear_row(row);
}

/// Maximal cyclic runs of set bits in a row: (start, len); a full row is one run (0, n).
fn cyclic_runs(set: &CellSet, row: usize, n: u32) -> Vec<(u32, u32)> {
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
fn phi_within_j1(arm: &ArmModel, spec: &GridSpec, k: u16, delta: Interval) -> bool {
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

fn reason_code(r: Option<StaticReason>) -> u8 {
    match r {
        None => 0,
        Some(StaticReason::Unreachable) => 1,
        Some(StaticReason::JointLimit) => 2,
        Some(StaticReason::Floor) => 3,
        Some(StaticReason::Pedestal) => 4,
        Some(StaticReason::SelfCollision) => 5,
    }
}

fn reason_from_code(c: u8) -> Result<Option<StaticReason>, String> {
    Ok(match c {
        0 => None,
        1 => Some(StaticReason::Unreachable),
        2 => Some(StaticReason::JointLimit),
        3 => Some(StaticReason::Floor),
        4 => Some(StaticReason::Pedestal),
        5 => Some(StaticReason::SelfCollision),
        _ => return Err(format!("unknown static reason code {c}")),
    })
}

fn zigzag(v: i64) -> u64 {
    ((v << 1) ^ (v >> 63)) as u64
}

fn unzigzag(v: u64) -> i64 {
    ((v >> 1) as i64) ^ -((v & 1) as i64)
}

fn put_varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

struct Reader<'a> {
    b: &'a [u8],
    i: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self
            .i
            .checked_add(n)
            .filter(|&e| e <= self.b.len())
            .ok_or("truncated")?;
        let s = &self.b[self.i..end];
        self.i = end;
        Ok(s)
    }
    fn arr<const N: usize>(&mut self) -> Result<[u8; N], String> {
        let s = self.take(N)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        Ok(a)
    }
    fn varint(&mut self) -> Result<u64, String> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let b = self.take(1)?[0];
            v |= u64::from(b & 0x7f) << shift;
            if b & 0x80 == 0 {
                return Ok(v);
            }
        }
        Err("varint too long".into())
    }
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
