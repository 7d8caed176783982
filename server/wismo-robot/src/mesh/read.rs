//! Reading a mesh file: binary and ASCII STL, Wavefront OBJ, into raw triangles in file units,
//! with the options checked first; every problem a `MeshError` naming the file.

use super::*;

/// Triangles as the file gives them, before welding and checks.
pub(super) struct RawMesh {
    /// Vertex positions, file units.
    pub(super) positions: Vec<[f64; 3]>,
    /// Triangles as indices into `positions`.
    pub(super) triangles: Vec<[u32; 3]>,
}

pub(super) fn check_options(name: &str, o: &MeshOptions) -> Result<(), MeshError> {
    let bad = |reason: String| MeshError::BadOptions {
        file: name.to_owned(),
        reason,
    };
    if !o
        .scale
        .iter()
        .all(|s| s.is_finite() && *s > 0.0 && *s <= 1e6)
    {
        return Err(bad(format!(
            "the scale must be positive and finite (at most 1e6), found {:?}",
            [o.scale.x, o.scale.y, o.scale.z]
        )));
    }
    if !o.offset_m.iter().all(|x| crate::math::is_length(*x)) {
        return Err(bad(format!(
            "the offset must be finite within ±{MAX_LENGTH_M} m"
        )));
    }
    Ok(())
}

/// Binary STL: 80-byte header, triangle count, 50 bytes per triangle. ASCII STL starts with
/// `solid` — but so do some binary files' headers, so a file whose size matches its count is
/// binary whatever its header says.
pub(super) fn read_stl(name: &str, bytes: &[u8]) -> Result<RawMesh, MeshError> {
    let malformed = |reason: String| MeshError::Malformed {
        file: name.to_owned(),
        format: "STL",
        reason,
    };
    let count = (bytes.len() >= 84)
        .then(|| u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64);
    let binary_size = count.map(|n| 84 + 50 * n);
    // Text has no NUL bytes; a binary file's count, normals and attributes nearly always do.
    let looks_ascii = bytes.starts_with(b"solid")
        && binary_size != Some(bytes.len() as u64)
        && !bytes[..bytes.len().min(1024)].contains(&0);
    if !looks_ascii {
        let (Some(n), Some(size)) = (count, binary_size) else {
            return Err(malformed(format!(
                "{} bytes: shorter than a binary STL's 84-byte header, and not ASCII STL \
                 (which starts with `solid`)",
                bytes.len()
            )));
        };
        if n > MAX_MESH_TRIANGLES as u64 {
            return Err(MeshError::TooManyTriangles {
                file: name.to_owned(),
                triangles: n,
                limit: MAX_MESH_TRIANGLES,
            });
        }
        if size != bytes.len() as u64 {
            return Err(malformed(format!(
                "binary STL whose header announces {n} triangles ({size} bytes), but the file \
                 has {} bytes (truncated or not an STL file)",
                bytes.len()
            )));
        }
    } else {
        // An ASCII facet takes at least ~100 bytes; refuse before parsing a huge one.
        let facets = count_occurrences(bytes, b"endfacet");
        if facets > MAX_MESH_TRIANGLES {
            return Err(MeshError::TooManyTriangles {
                file: name.to_owned(),
                triangles: facets as u64,
                limit: MAX_MESH_TRIANGLES,
            });
        }
    }
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    if !looks_ascii {
        // The size matches the count: 50 bytes per triangle (normal, three vertices, two bytes
        // of attributes) after the header. The normal is ignored (the winding decides).
        for (k, t) in bytes[84..].chunks_exact(50).enumerate() {
            let f = |o: usize| f32::from_le_bytes([t[o], t[o + 1], t[o + 2], t[o + 3]]);
            for v in 0..3 {
                let o = 12 + 12 * v;
                positions.push([f(o), f(o + 4), f(o + 8)].map(f64::from));
            }
            let base = 3 * k as u32;
            triangles.push([base, base + 1, base + 2]);
        }
        return Ok(RawMesh {
            positions,
            triangles,
        });
    }
    let mut cursor = Cursor::new(bytes);
    let reader = stl_io::create_stl_reader(&mut cursor).map_err(|e| malformed(e.to_string()))?;
    for (i, t) in reader.enumerate() {
        let t = t.map_err(|e| malformed(format!("facet {}: {e}", i + 1)))?;
        if triangles.len() >= MAX_MESH_TRIANGLES {
            return Err(MeshError::TooManyTriangles {
                file: name.to_owned(),
                triangles: (triangles.len() + 1) as u64,
                limit: MAX_MESH_TRIANGLES,
            });
        }
        let base = positions.len() as u32;
        for v in t.vertices {
            positions.push(v.0.map(f64::from));
        }
        triangles.push([base, base + 1, base + 2]);
    }
    Ok(RawMesh {
        positions,
        triangles,
    })
}

pub(super) fn count_occurrences(haystack: &[u8], needle: &[u8]) -> usize {
    haystack
        .windows(needle.len())
        .filter(|w| *w == needle)
        .count()
}

/// OBJ through `tobj`: faces triangulated, every object and group of the file in one mesh.
pub(super) fn read_obj(name: &str, bytes: &[u8]) -> Result<RawMesh, MeshError> {
    let malformed = |reason: String| MeshError::Malformed {
        file: name.to_owned(),
        format: "OBJ",
        reason,
    };
    let faces = bytes
        .split(|b| *b == b'\n')
        .filter(|l| l.trim_ascii_start().starts_with(b"f "))
        .count();
    if faces > MAX_MESH_TRIANGLES {
        return Err(MeshError::TooManyTriangles {
            file: name.to_owned(),
            triangles: faces as u64,
            limit: MAX_MESH_TRIANGLES,
        });
    }
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
    };
    let mut reader = BufReader::new(bytes);
    // Materials are not needed for collision or drawing: never open a `.mtl` file.
    let (models, _materials) = tobj::load_obj_buf(&mut reader, &options, |_| {
        Err(tobj::LoadError::OpenFileFailed)
    })
    .map_err(|e| malformed(e.to_string()))?;
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for m in &models {
        let mesh = &m.mesh;
        let base = positions.len();
        let n = mesh.positions.len() / 3;
        for k in 0..n {
            positions.push(
                [
                    mesh.positions[3 * k],
                    mesh.positions[3 * k + 1],
                    mesh.positions[3 * k + 2],
                ]
                .map(f64::from),
            );
        }
        for t in mesh.indices.chunks(3) {
            let &[a, b, c] = t else {
                return Err(malformed(format!(
                    "object `{}`: a face with fewer than three vertices",
                    m.name
                )));
            };
            if [a, b, c].iter().any(|i| *i as usize >= n) {
                return Err(malformed(format!(
                    "object `{}`: a face refers to a vertex that does not exist",
                    m.name
                )));
            }
            triangles.push([a, b, c].map(|i| (base + i as usize) as u32));
            if triangles.len() > MAX_MESH_TRIANGLES {
                return Err(MeshError::TooManyTriangles {
                    file: name.to_owned(),
                    triangles: triangles.len() as u64,
                    limit: MAX_MESH_TRIANGLES,
                });
            }
        }
    }
    Ok(RawMesh {
        positions,
        triangles,
    })
}
