//! The OCMEM table on disk: the cache folder, load-or-build, and the compact file format
//! (magic, version, key, varint-encoded runs), checked when read.

use super::*;

/// Stable 64-bit FNV-1a (std's hasher is not stable across releases, file keys must be).
pub(super) fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Current file format version.
pub const FORMAT_VERSION: u32 = 2;

pub(super) const MAGIC: &[u8; 8] = b"WISMOCM\0";

pub(super) fn reason_code(r: Option<StaticReason>) -> u8 {
    match r {
        None => 0,
        Some(StaticReason::Unreachable) => 1,
        Some(StaticReason::JointLimit) => 2,
        Some(StaticReason::Floor) => 3,
        Some(StaticReason::Pedestal) => 4,
        Some(StaticReason::SelfCollision) => 5,
    }
}

pub(super) fn reason_from_code(c: u8) -> Result<Option<StaticReason>, String> {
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

pub(super) fn zigzag(v: i64) -> u64 {
    ((v << 1) ^ (v >> 63)) as u64
}

pub(super) fn unzigzag(v: u64) -> i64 {
    ((v >> 1) as i64) ^ -((v & 1) as i64)
}

pub(super) fn put_varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

pub(super) struct Reader<'a> {
    b: &'a [u8],
    i: usize,
}

impl OcmemTable {
    /// Path of the cached table for `key` in the folder `tables_dir` (a world's
    /// [`World::tables_dir`](wismo_robot::World::tables_dir)): the file name is the
    /// [`TableKey`] (arm, grid, padding), which is all a table depends on.
    pub fn cache_path(tables_dir: &Path, key: &TableKey) -> PathBuf {
        tables_dir.join(key.file_name())
    }

    /// Loads the cached table for `key` from the folder `tables_dir`, or builds and stores it
    /// there. Returns the table and whether it was loaded from the cache.
    pub fn load_or_build(
        tables_dir: &Path,
        arm: &ArmModel,
        spec: GridSpec,
        padding_m: f64,
        progress: bool,
    ) -> Result<(Self, bool), TableError> {
        let key = TableKey::new(arm, spec, padding_m);
        let path = Self::cache_path(tables_dir, &key);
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

impl<'a> Reader<'a> {
    pub(super) fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self
            .i
            .checked_add(n)
            .filter(|&e| e <= self.b.len())
            .ok_or("truncated")?;
        let s = &self.b[self.i..end];
        self.i = end;
        Ok(s)
    }
    pub(super) fn arr<const N: usize>(&mut self) -> Result<[u8; N], String> {
        let s = self.take(N)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        Ok(a)
    }
    pub(super) fn varint(&mut self) -> Result<u64, String> {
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
