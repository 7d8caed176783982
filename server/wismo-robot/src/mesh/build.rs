//! From raw triangles to a `Mesh`: welding, the checks (closed, consistently oriented,
//! not degenerate, within the limits), the voxelised solid and its boxes, and the exact
//! collision shape (the hull if the solid is convex, else the boxes).

use super::*;

pub(super) fn build(
    name: &str,
    raw: RawMesh,
    options: &MeshOptions,
    report: &dyn Fn(&str, f64),
) -> Result<Mesh, MeshError> {
    let degenerate = |reason: String| MeshError::Degenerate {
        file: name.to_owned(),
        reason,
    };
    if raw.triangles.is_empty() {
        return Err(degenerate("no triangles".into()));
    }
    if let Some(i) = raw
        .positions
        .iter()
        .position(|p| !p.iter().all(|x| x.is_finite()))
    {
        return Err(MeshError::Malformed {
            file: name.to_owned(),
            format: if MeshFormat::from_name(name) == Some(MeshFormat::Obj) {
                "OBJ"
            } else {
                "STL"
            },
            reason: format!("vertex {} is not a finite number", i + 1),
        });
    }
    // Weld exactly equal positions (STL repeats every vertex per triangle), in first-seen order.
    let mut index_of: HashMap<[u64; 3], u32> = HashMap::new();
    let mut vertices_m: Vec<Point3> = Vec::new();
    let mut remap = Vec::with_capacity(raw.positions.len());
    for p in &raw.positions {
        let key = p.map(|x| if x == 0.0 { 0 } else { x.to_bits() });
        let k = *index_of.entry(key).or_insert_with(|| {
            let v = Point3::new(
                options.offset_m.x + options.scale.x * p[0],
                options.offset_m.y + options.scale.y * p[1],
                options.offset_m.z + options.scale.z * p[2],
            );
            vertices_m.push(v);
            (vertices_m.len() - 1) as u32
        });
        remap.push(k);
    }
    let (lo, hi) = bounds(&vertices_m);
    let diagonal = (hi - lo).norm();
    if !(diagonal.is_finite() && lo.iter().chain(hi.iter()).all(|x| x.abs() <= MAX_LENGTH_M)) {
        return Err(MeshError::BadOptions {
            file: name.to_owned(),
            reason: format!("the scaled mesh reaches beyond ±{MAX_LENGTH_M} m"),
        });
    }
    // Zero-area triangles (collinear or repeated vertices) carry no surface: drop them.
    let min_area = (diagonal * 1e-9).powi(2);
    let mut triangles = Vec::with_capacity(raw.triangles.len());
    for t in &raw.triangles {
        let t = t.map(|i| remap[i as usize]);
        let [a, b, c] = t.map(|i| vertices_m[i as usize]);
        if (b - a).cross(&(c - a)).norm() * 0.5 > min_area {
            triangles.push(t);
        }
    }
    let dropped = raw.triangles.len() - triangles.len();
    if triangles.is_empty() {
        return Err(degenerate(format!(
            "all {} triangles have zero area",
            raw.triangles.len()
        )));
    }
    let mut warnings = Vec::new();
    if dropped > 0 {
        warnings.push(format!(
            "{dropped} of {} triangles have zero area and were dropped",
            raw.triangles.len()
        ));
    }
    // Keep only the vertices the remaining triangles use (so the hull and bounds are the
    // surface's), in first-use order.
    let mut used = vec![u32::MAX; vertices_m.len()];
    let mut kept = Vec::new();
    for t in &mut triangles {
        for i in t.iter_mut() {
            if used[*i as usize] == u32::MAX {
                used[*i as usize] = kept.len() as u32;
                kept.push(vertices_m[*i as usize]);
            }
            *i = used[*i as usize];
        }
    }
    let vertices_m = kept;
    let aabb_m = bounds(&vertices_m);

    let extent = aabb_m.1 - aabb_m.0;
    let longest = extent.x.max(extent.y).max(extent.z);
    let flat = |volume_m3: f64| volume_m3.abs() <= 1e-9 * longest.powi(3);
    let no_volume = || {
        degenerate(
            "the triangles lie in one plane (or on one line): the mesh encloses no volume".into(),
        )
    };
    let hull_of = |points: &[Point3]| {
        parry3d_f64::transformation::try_convex_hull(points)
            .ok()
            .filter(|(_, idx)| !idx.is_empty())
    };

    let open = open_edges(&triangles);
    let watertight = open == 0;
    let mut volume_m3 = signed_volume(&vertices_m, &triangles);
    // The hull, where it is needed: for an open surface (it stands in for the solid) and for
    // a closed one whose every edge is convex (then the solid is its hull, unless the surface
    // has several parts). The hull of 50 000 points takes most of an import's time, so a
    // concave solid is not hulled at all.
    let mut hull = None;
    let exact_kind = if !watertight {
        let Some(h) = hull_of(&vertices_m) else {
            return Err(no_volume());
        };
        let hull_volume = signed_volume(&h.0, &h.1).abs();
        if flat(hull_volume) {
            return Err(no_volume());
        }
        if options.open == OpenMesh::Refuse {
            return Err(MeshError::NotWatertight {
                file: name.to_owned(),
                reason: format!("{open} edges are not shared by exactly two triangles"),
            });
        }
        warnings.push(format!(
            "the mesh is not watertight ({open} edges are not shared by exactly two triangles), \
             so it bounds no solid: its convex hull stands in for it in the c-space and the \
             exact check"
        ));
        volume_m3 = hull_volume;
        hull = Some(h);
        ExactKind::ConvexHull
    } else {
        if volume_m3 < 0.0 {
            // Inside out (clockwise triangles): turn every triangle round.
            for t in &mut triangles {
                t.swap(1, 2);
            }
            volume_m3 = -volume_m3;
        }
        if flat(volume_m3) {
            return Err(no_volume());
        }
        let convex = edges_convex(&vertices_m, &triangles, longest)
            .then(|| hull_of(&vertices_m))
            .flatten()
            .filter(|h| volume_m3 >= signed_volume(&h.0, &h.1).abs() * (1.0 - 1e-3));
        match convex {
            Some(h) => {
                hull = Some(h);
                ExactKind::ConvexHull
            }
            None => ExactKind::CoverBoxes,
        }
    };
    let (solid_vertices, solid_triangles) = match (&hull, watertight) {
        (Some(h), false) => (h.0.clone(), h.1.clone()),
        _ => (vertices_m.clone(), triangles.clone()),
    };

    let mut voxel_m = (longest / VOXELS_PER_LONGEST_SIDE)
        .clamp(MIN_VOXEL_M, MAX_VOXEL_M)
        .max(longest / MAX_VOXELS_PER_AXIS);
    // Each triangle is tested against the voxels of its bounding box: a mesh of long slanted
    // triangles would make that cubic in the resolution, so coarser voxels (still a cover)
    // keep the work bounded.
    while voxel_tests(&solid_vertices, &solid_triangles, voxel_m) > MAX_VOXEL_TESTS
        && voxel_m < longest / 8.0
    {
        voxel_m *= 1.5;
    }
    report("covering the solid", 0.4);
    let cover = crate::mesh_cover::cover_boxes(&solid_vertices, &solid_triangles, voxel_m, &|f| {
        report("covering the solid", 0.4 + 0.55 * f);
    });
    let exact = hull
        .and_then(|(v, idx)| SharedShape::convex_mesh(v, &idx))
        .unwrap_or_else(|| {
            SharedShape::compound(
                cover
                    .iter()
                    .map(|b| {
                        let h = b.half_extents_m;
                        (
                            Iso3::translation(b.centre_m.x, b.centre_m.y, b.centre_m.z),
                            SharedShape::cuboid(h.x, h.y, h.z),
                        )
                    })
                    .collect(),
            )
        });
    let exact_kind = if exact.as_compound().is_some() {
        ExactKind::CoverBoxes
    } else {
        exact_kind
    };
    Ok(Mesh {
        source: name.to_owned(),
        vertices_m,
        triangles,
        watertight,
        warnings,
        aabb_m,
        volume_m3,
        voxel_m,
        cover,
        exact_kind,
        exact,
    })
}

/// The most triangle–voxel tests the cover may take (about a second).
pub(super) const MAX_VOXEL_TESTS: f64 = 6e7;

/// How many triangle–voxel tests the cover takes at voxels of `voxel_m`.
pub(super) fn voxel_tests(vertices: &[Point3], triangles: &[[u32; 3]], voxel_m: f64) -> f64 {
    triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| vertices[i as usize]);
            let e = a.sup(&b).sup(&c) - a.inf(&b).inf(&c);
            e.iter()
                .map(|x| (x / voxel_m).floor() + 3.0)
                .product::<f64>()
        })
        .sum()
}

pub(super) fn bounds(points: &[Point3]) -> (Point3, Point3) {
    let mut lo = Point3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
    let mut hi = -lo;
    for p in points {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    (lo, hi)
}

/// The signed volume a closed, consistently oriented surface bounds (positive when the
/// triangles turn anticlockwise seen from outside).
pub(super) fn signed_volume(vertices: &[Point3], triangles: &[[u32; 3]]) -> f64 {
    // About the first vertex, which keeps the terms small for a mesh far from the origin.
    let o = vertices.first().copied().unwrap_or_else(Point3::origin);
    triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| vertices[i as usize] - o);
            a.dot(&b.cross(&c))
        })
        .sum::<f64>()
        / 6.0
}

/// Whether every edge of a closed, outward surface is convex: the far vertex of the triangle
/// across it is not above the plane of the triangle on this side (to a tolerance relative to
/// the mesh's size `longest_m`).
pub(super) fn edges_convex(vertices: &[Point3], triangles: &[[u32; 3]], longest_m: f64) -> bool {
    let mut far: HashMap<(u32, u32), u32> = HashMap::with_capacity(triangles.len() * 3);
    for t in triangles {
        for k in 0..3 {
            far.insert((t[k], t[(k + 1) % 3]), t[(k + 2) % 3]);
        }
    }
    let tol = 1e-9 * longest_m;
    triangles.iter().all(|t| {
        let [a, b, c] = t.map(|i| vertices[i as usize]);
        let n = (b - a).cross(&(c - a));
        let n = n / n.norm();
        (0..3).all(|k| {
            far.get(&(t[(k + 1) % 3], t[k]))
                .is_some_and(|d| n.dot(&(vertices[*d as usize] - a)) <= tol)
        })
    })
}

/// The number of directed edges that do not meet their reverse exactly once (0 for a closed,
/// consistently oriented 2-manifold surface).
pub(super) fn open_edges(triangles: &[[u32; 3]]) -> usize {
    let mut count: HashMap<(u32, u32), i32> = HashMap::with_capacity(triangles.len() * 3);
    for t in triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            *count.entry((a, b)).or_insert(0) += 1;
        }
    }
    count
        .iter()
        .filter(|&(&(a, b), &n)| n != 1 || count.get(&(b, a)).copied() != Some(1))
        .count()
}

/// Whether the ray `p + t·dir`, t > 0, crosses triangle abc (Möller–Trumbore).
pub(super) fn ray_hits_triangle(
    p: &Point3,
    dir: &Vec3,
    a: &Point3,
    b: &Point3,
    c: &Point3,
) -> bool {
    let e1 = b - a;
    let e2 = c - a;
    let h = dir.cross(&e2);
    let det = e1.dot(&h);
    if det.abs() < 1e-300 {
        return false;
    }
    let inv = 1.0 / det;
    let s = p - a;
    let u = inv * s.dot(&h);
    if !(0.0..=1.0).contains(&u) {
        return false;
    }
    let q = s.cross(&e1);
    let v = inv * dir.dot(&q);
    if v < 0.0 || u + v > 1.0 {
        return false;
    }
    inv * e2.dot(&q) > 0.0
}
