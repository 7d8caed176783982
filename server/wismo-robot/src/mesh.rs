//! CAD meshes: STL (binary and ASCII) and Wavefront OBJ files read into a checked triangle mesh,
//! with the collision shapes that cover the solid it bounds.
//!
//! A mesh is parsed once, here ([`Mesh::import_file`], [`Mesh::import_bytes`]): the format crates'
//! types (`stl_io`, `tobj`) are seen by this module only. The import scales and offsets the
//! vertices into the object (or link) frame, welds equal vertices, drops zero-area triangles,
//! and checks the surface: closed (every edge shared by exactly two triangles, in opposite
//! directions) or not. Then it derives two collision shapes, both *covering* the solid:
//!
//! - the **cover**: boxes of a voxelisation of the solid (every voxel the surface touches, by an
//!   exact triangle–box test, plus every voxel inside, found by flooding the outside), merged
//!   into larger boxes. Their union contains the solid and exceeds it by less than a voxel; the
//!   c-space maps a mesh through them, as it maps a box.
//! - the **exact shape** for parry: the convex hull when the solid is convex (its volume equals
//!   the hull's to 0.1 %), else the cover's boxes as one compound. Parry's own mesh shape is a
//!   surface, not a solid (a link wholly inside it would be "free"), and the parts of a
//!   convex decomposition (VHACD) need not contain the mesh, so neither is used for collision.
//!
//! A surface that is not closed bounds no solid: it is refused ([`OpenMesh::Refuse`]) or its
//! convex hull stands in for it with a warning that says so ([`OpenMesh::Hull`], the default).

use std::collections::HashMap;
use std::io::{BufReader, Cursor};
use std::path::Path;
use std::sync::Arc;

use parry3d_f64::shape::SharedShape;

use crate::math::{Iso3, MAX_LENGTH_M, Point3, Vec3};

mod build;
mod read;

use build::*;
use read::*;

/// The most triangles a mesh may have (after zero-area triangles are dropped: the file's count).
pub const MAX_MESH_TRIANGLES: usize = 200_000;

/// The largest mesh file, bytes: a binary STL of [`MAX_MESH_TRIANGLES`] is 10 MB, the ASCII
/// one about 50 MB.
pub const MAX_MESH_BYTES: usize = 64 << 20;

/// The most voxels along a mesh's longest side (the cover's resolution).
const MAX_VOXELS_PER_AXIS: f64 = 160.0;

/// The voxel edge the cover aims at: the longest side over this, within [`MIN_VOXEL_M`] and
/// [`MAX_VOXEL_M`] (a c-space cell is 5 cm: finer voxels would not change the map much).
const VOXELS_PER_LONGEST_SIDE: f64 = 48.0;
const MIN_VOXEL_M: f64 = 0.005;
const MAX_VOXEL_M: f64 = 0.025;

/// A mesh file's format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeshFormat {
    /// STL, binary or ASCII (told apart by the content).
    Stl,
    /// Wavefront OBJ (faces triangulated; materials ignored).
    Obj,
}

impl MeshFormat {
    /// The format a file name's extension names (`.stl`, `.obj`, any case).
    pub fn from_name(name: &str) -> Option<MeshFormat> {
        let ext = Path::new(name).extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "stl" => Some(MeshFormat::Stl),
            "obj" => Some(MeshFormat::Obj),
            _ => None,
        }
    }
}

/// What to do with a surface that is not closed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum OpenMesh {
    /// Use its convex hull, with a warning ([`Mesh::warnings`]).
    #[default]
    Hull,
    /// Refuse it ([`MeshError::NotWatertight`]).
    Refuse,
}

/// How a mesh file becomes a mesh in the object (or link) frame:
/// `point_in_object = offset_m + scale ⊙ point_in_file`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshOptions {
    /// Scale per axis (e.g. 0.001 for a file in millimetres).
    pub scale: Vec3,
    /// Translation after scaling, metres.
    pub offset_m: Vec3,
    /// What to do with a surface that is not closed.
    pub open: OpenMesh,
}

impl Default for MeshOptions {
    fn default() -> Self {
        Self {
            scale: Vec3::new(1.0, 1.0, 1.0),
            offset_m: Vec3::zeros(),
            open: OpenMesh::Hull,
        }
    }
}

impl MeshOptions {
    /// Options with a uniform scale.
    pub fn scaled(scale: f64) -> Self {
        Self {
            scale: Vec3::new(scale, scale, scale),
            ..Self::default()
        }
    }
}

/// A mesh that cannot be used. `file` names the source as the caller gave it (a path, or an
/// upload's name).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum MeshError {
    /// The file cannot be read.
    #[error("{file}: cannot read: {reason}")]
    Io {
        /// The source.
        file: String,
        /// The system's reason.
        reason: String,
    },
    /// The file is larger than [`MAX_MESH_BYTES`].
    #[error("{file}: {bytes} bytes; a mesh file may have at most {limit} bytes")]
    TooLarge {
        /// The source.
        file: String,
        /// Its size.
        bytes: u64,
        /// The limit.
        limit: usize,
    },
    /// More triangles than [`MAX_MESH_TRIANGLES`].
    #[error("{file}: {triangles} triangles; a mesh may have at most {limit}")]
    TooManyTriangles {
        /// The source.
        file: String,
        /// How many the file has (or its header claims).
        triangles: u64,
        /// The limit.
        limit: usize,
    },
    /// Neither `.stl` nor `.obj`.
    #[error("{file}: unknown mesh format (expected a `.stl` or `.obj` file)")]
    UnknownFormat {
        /// The source.
        file: String,
    },
    /// Not a readable STL or OBJ file (truncated, garbage, bad numbers, bad indices).
    #[error("{file}: not a valid {format} file: {reason}")]
    Malformed {
        /// The source.
        file: String,
        /// `STL` or `OBJ`.
        format: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// Readable, but no usable solid: no triangles, only zero-area ones, a flat mesh.
    #[error("{file}: degenerate mesh: {reason}")]
    Degenerate {
        /// The source.
        file: String,
        /// What is wrong.
        reason: String,
    },
    /// The surface is not closed, and [`OpenMesh::Refuse`] was asked.
    #[error("{file}: the mesh is not watertight ({reason}), so it bounds no solid")]
    NotWatertight {
        /// The source.
        file: String,
        /// Which edges are open.
        reason: String,
    },
    /// The scale or offset is unusable, or the scaled mesh too large.
    #[error("{file}: {reason}")]
    BadOptions {
        /// The source.
        file: String,
        /// What is wrong.
        reason: String,
    },
}

pub use crate::mesh_cover::CoverBox;

/// Which parry shape stands for the solid in the exact check ([`Mesh::exact_shape`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExactKind {
    /// The convex hull: the solid is convex (or the surface was open and hulled).
    ConvexHull,
    /// The cover's boxes as one compound (a concave solid).
    CoverBoxes,
}

/// A checked triangle mesh in the object (or link) frame with the collision shapes that cover
/// its solid. Cheap to share (`Arc`).
#[derive(Clone)]
pub struct Mesh {
    source: String,
    vertices_m: Vec<Point3>,
    triangles: Vec<[u32; 3]>,
    watertight: bool,
    warnings: Vec<String>,
    aabb_m: (Point3, Point3),
    volume_m3: f64,
    voxel_m: f64,
    cover: Vec<CoverBox>,
    exact_kind: ExactKind,
    exact: SharedShape,
}

impl std::fmt::Debug for Mesh {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Mesh")
            .field("source", &self.source)
            .field("vertices", &self.vertices_m.len())
            .field("triangles", &self.triangles.len())
            .field("watertight", &self.watertight)
            .field("cover_boxes", &self.cover.len())
            .field("exact_kind", &self.exact_kind)
            .finish_non_exhaustive()
    }
}

impl PartialEq for Mesh {
    fn eq(&self, other: &Self) -> bool {
        self.source == other.source
            && self.vertices_m == other.vertices_m
            && self.triangles == other.triangles
    }
}

impl Mesh {
    /// Reads a mesh file (format from the extension), at most [`MAX_MESH_BYTES`]; errors and
    /// [`Mesh::source`] name the path.
    pub fn import_file(path: &Path, options: &MeshOptions) -> Result<Mesh, MeshError> {
        Mesh::import_file_as(path, &path.display().to_string(), options)
    }

    /// Like [`Mesh::import_file`], with errors and [`Mesh::source`] naming the file as `name`
    /// (e.g. as a world document wrote it, so that no server path reaches an answer). Only a
    /// regular file is read, and never more than [`MAX_MESH_BYTES`] of it.
    pub fn import_file_as(
        path: &Path,
        name: &str,
        options: &MeshOptions,
    ) -> Result<Mesh, MeshError> {
        use std::io::Read;
        let io = |e: std::io::Error| MeshError::Io {
            file: name.to_owned(),
            reason: e.to_string(),
        };
        let meta = std::fs::metadata(path).map_err(io)?;
        if !meta.is_file() {
            return Err(MeshError::Io {
                file: name.to_owned(),
                reason: "not a regular file".into(),
            });
        }
        let too_large = |bytes: u64| MeshError::TooLarge {
            file: name.to_owned(),
            bytes,
            limit: MAX_MESH_BYTES,
        };
        if meta.len() > MAX_MESH_BYTES as u64 {
            return Err(too_large(meta.len()));
        }
        // The size may change between the look and the read: never read more than the limit.
        let mut bytes = Vec::with_capacity(meta.len() as usize);
        std::fs::File::open(path)
            .and_then(|f| f.take(MAX_MESH_BYTES as u64 + 1).read_to_end(&mut bytes))
            .map_err(io)?;
        if bytes.len() > MAX_MESH_BYTES {
            return Err(too_large(bytes.len() as u64));
        }
        let format = MeshFormat::from_name(name)
            .or_else(|| MeshFormat::from_name(&path.to_string_lossy()))
            .ok_or_else(|| MeshError::UnknownFormat {
                file: name.to_owned(),
            })?;
        Mesh::import_bytes_as(name, &bytes, format, options)
    }

    /// Reads a mesh from bytes (an upload); `name` gives the format by its extension and names
    /// the source in errors and in [`Mesh::source`].
    pub fn import_bytes(
        name: &str,
        bytes: &[u8],
        options: &MeshOptions,
    ) -> Result<Mesh, MeshError> {
        let format = MeshFormat::from_name(name).ok_or_else(|| MeshError::UnknownFormat {
            file: name.to_owned(),
        })?;
        Mesh::import_bytes_as(name, bytes, format, options)
    }

    /// Reads a mesh from bytes of a known format.
    pub fn import_bytes_as(
        name: &str,
        bytes: &[u8],
        format: MeshFormat,
        options: &MeshOptions,
    ) -> Result<Mesh, MeshError> {
        Mesh::import_bytes_reporting(name, bytes, format, options, &|_, _| {})
    }

    /// [`Mesh::import_bytes_as`], telling `report` how far it is: a stage in words
    /// (`reading`, `checking the surface`, `covering the solid`, `done`) and the fraction of
    /// the whole done, from 0 to 1.
    pub fn import_bytes_reporting(
        name: &str,
        bytes: &[u8],
        format: MeshFormat,
        options: &MeshOptions,
        report: &dyn Fn(&str, f64),
    ) -> Result<Mesh, MeshError> {
        report("reading", 0.0);
        if bytes.len() > MAX_MESH_BYTES {
            return Err(MeshError::TooLarge {
                file: name.to_owned(),
                bytes: bytes.len() as u64,
                limit: MAX_MESH_BYTES,
            });
        }
        check_options(name, options)?;
        let raw = match format {
            MeshFormat::Stl => read_stl(name, bytes)?,
            MeshFormat::Obj => read_obj(name, bytes)?,
        };
        report("checking the surface", 0.2);
        let mesh = build(name, raw, options, report)?;
        report("done", 1.0);
        Ok(mesh)
    }

    /// A mesh from triangles given in memory (generated shapes, other importers), checked as a
    /// file's: `vertices` in file units, `triangles` indexing them.
    pub fn from_triangles(
        name: &str,
        vertices: &[Point3],
        triangles: &[[u32; 3]],
        options: &MeshOptions,
    ) -> Result<Mesh, MeshError> {
        check_options(name, options)?;
        if triangles.len() > MAX_MESH_TRIANGLES {
            return Err(MeshError::TooManyTriangles {
                file: name.to_owned(),
                triangles: triangles.len() as u64,
                limit: MAX_MESH_TRIANGLES,
            });
        }
        if triangles
            .iter()
            .flatten()
            .any(|i| *i as usize >= vertices.len())
        {
            return Err(MeshError::Malformed {
                file: name.to_owned(),
                format: "triangle",
                reason: "a triangle refers to a vertex that does not exist".into(),
            });
        }
        let raw = RawMesh {
            positions: vertices.iter().map(|p| [p.x, p.y, p.z]).collect(),
            triangles: triangles.to_vec(),
        };
        build(name, raw, options, &|_, _| {})
    }

    /// The source, as given to the import.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// The welded vertices, object frame, metres.
    pub fn vertices_m(&self) -> &[Point3] {
        &self.vertices_m
    }

    /// The triangles (indices into [`Mesh::vertices_m`]), oriented outwards when watertight.
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// Whether the surface is closed (then it bounds the solid the shapes cover).
    pub fn watertight(&self) -> bool {
        self.watertight
    }

    /// What the import changed or assumed (dropped triangles, an open surface hulled).
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// Lower and upper corner of the bounding box, object frame, metres.
    pub fn aabb_m(&self) -> (Point3, Point3) {
        self.aabb_m
    }

    /// Volume of the solid (of the hull, for an open surface), m³.
    pub fn volume_m3(&self) -> f64 {
        self.volume_m3
    }

    /// The cover's voxel edge, metres.
    pub fn voxel_m(&self) -> f64 {
        self.voxel_m
    }

    /// Boxes whose union contains the solid (by less than a voxel more), object frame.
    pub fn cover(&self) -> &[CoverBox] {
        &self.cover
    }

    /// Which shape [`Mesh::exact_shape`] is.
    pub fn exact_kind(&self) -> ExactKind {
        self.exact_kind
    }

    /// The parry shape that stands for the solid in the exact check, in the object frame
    /// (identity pose): it contains the solid.
    pub fn exact_shape(&self) -> &SharedShape {
        &self.exact
    }

    /// The parry surface mesh itself, object frame: for distances to the surface (tests, the
    /// viewer). Not a solid: see the module's documentation.
    pub fn surface_shape(&self) -> Option<SharedShape> {
        SharedShape::trimesh(self.vertices_m.clone(), self.triangles.clone()).ok()
    }

    /// Whether `p` (object frame) lies inside the closed surface (ray parity along +x; a point
    /// on the surface may count either way). Always false for an open surface.
    pub fn contains_point(&self, p: &Point3) -> bool {
        if !self.watertight {
            return false;
        }
        // Parity of the crossings of the ray from `p` along a slightly skewed direction, so
        // that it meets no edge or vertex of a CAD mesh's axis-aligned features.
        let dir = Vec3::new(1.0, 0.000_123_7, 0.000_071_3).normalize();
        let mut inside = false;
        for t in &self.triangles {
            let [a, b, c] = t.map(|i| self.vertices_m[i as usize]);
            if ray_hits_triangle(p, &dir, &a, &b, &c) {
                inside = !inside;
            }
        }
        inside
    }
}

/// A closed torus about the z axis (major radius `major_m`, tube radius `minor_m`) with
/// `2 · n_major · n_minor` triangles, outward: a concave test and benchmark shape.
pub fn torus_triangles(
    major_m: f64,
    minor_m: f64,
    n_major: u32,
    n_minor: u32,
) -> (Vec<Point3>, Vec<[u32; 3]>) {
    let mut vertices = Vec::with_capacity((n_major * n_minor) as usize);
    for i in 0..n_major {
        let u = std::f64::consts::TAU * f64::from(i) / f64::from(n_major);
        for j in 0..n_minor {
            let v = std::f64::consts::TAU * f64::from(j) / f64::from(n_minor);
            let r = major_m + minor_m * v.cos();
            vertices.push(Point3::new(r * u.cos(), r * u.sin(), minor_m * v.sin()));
        }
    }
    let at = |i: u32, j: u32| (i % n_major) * n_minor + (j % n_minor);
    let mut triangles = Vec::with_capacity((2 * n_major * n_minor) as usize);
    for i in 0..n_major {
        for j in 0..n_minor {
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            triangles.push([a, b, c]);
            triangles.push([a, c, d]);
        }
    }
    (vertices, triangles)
}

/// A closed UV sphere about the origin (`n_lon` meridians, `n_lat` bands, poles at ±z) with
/// `2 · n_lon · (n_lat − 1)` triangles, outward: a convex test and benchmark shape.
pub fn sphere_triangles(radius_m: f64, n_lon: u32, n_lat: u32) -> (Vec<Point3>, Vec<[u32; 3]>) {
    let n_lat = n_lat.max(2);
    let mut v = vec![
        Point3::new(0.0, 0.0, radius_m),
        Point3::new(0.0, 0.0, -radius_m),
    ];
    for i in 1..n_lat {
        let theta = std::f64::consts::PI * f64::from(i) / f64::from(n_lat);
        for j in 0..n_lon {
            let phi = std::f64::consts::TAU * f64::from(j) / f64::from(n_lon);
            v.push(Point3::new(
                radius_m * theta.sin() * phi.cos(),
                radius_m * theta.sin() * phi.sin(),
                radius_m * theta.cos(),
            ));
        }
    }
    let ring = |i: u32, j: u32| 2 + (i - 1) * n_lon + (j % n_lon);
    let mut t = Vec::new();
    for j in 0..n_lon {
        t.push([0, ring(1, j), ring(1, j + 1)]);
        t.push([1, ring(n_lat - 1, j + 1), ring(n_lat - 1, j)]);
        for i in 1..n_lat - 1 {
            let (a, b, c, d) = (
                ring(i, j),
                ring(i + 1, j),
                ring(i + 1, j + 1),
                ring(i, j + 1),
            );
            t.push([a, b, c]);
            t.push([a, c, d]);
        }
    }
    (v, t)
}

/// Triangles as a binary STL file (80-byte header, count, 50 bytes a triangle; coordinates as
/// `f32`, normals zero: readers take the winding): for tests, benchmarks and exports.
pub fn binary_stl(vertices: &[Point3], triangles: &[[u32; 3]]) -> Vec<u8> {
    let mut out = vec![0u8; 80];
    out.extend_from_slice(&(triangles.len() as u32).to_le_bytes());
    for t in triangles {
        out.extend_from_slice(&[0u8; 12]);
        for i in t {
            let p = vertices
                .get(*i as usize)
                .copied()
                .unwrap_or_else(Point3::origin);
            for x in [p.x, p.y, p.z] {
                out.extend_from_slice(&(x as f32).to_le_bytes());
            }
        }
        out.extend_from_slice(&[0u8; 2]);
    }
    out
}

/// A shared mesh, as objects hold it.
pub type SharedMesh = Arc<Mesh>;
