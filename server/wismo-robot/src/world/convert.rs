//! From the world file to the domain types: every value checked (finite lengths, known classes
//! and objects, positions and placements, meshes read and checked, the radar), each problem a
//! `WorldError` at its JSON path; warnings for what is allowed but likely wrong.

use super::*;

/// Whether every coordinate is a usable length ([`is_length`]): finite, and small enough that
/// placements chained through parts stay finite.
pub(super) fn lengths3(v: &[f64; 3]) -> bool {
    v.iter().all(|x| is_length(*x))
}

/// Whether `x` is a positive usable length.
pub(super) fn positive_length(x: f64) -> bool {
    is_length(x) && x > 0.0
}

pub(super) fn value(v: ValueFile) -> Value {
    match v {
        ValueFile::Bool(b) => Value::Bool(b),
        ValueFile::Number(n) => Value::Number(n),
        ValueFile::Symbol(s) => Value::Symbol(s),
    }
}

pub(super) fn position(
    p: PositionFile,
    defined_by: &str,
    path: &str,
    problems: &mut Vec<Problem>,
) -> PositionSpec {
    let (kind, xyz, yaw_deg) = match p {
        PositionFile::Object { offset_m, yaw_deg } => (PositionKind::Object, offset_m, yaw_deg),
        PositionFile::World {
            position_m,
            yaw_deg,
        } => (PositionKind::World, position_m, yaw_deg),
        PositionFile::Relative {
            object,
            offset_m,
            yaw_deg,
        } => (PositionKind::Relative { object }, offset_m, yaw_deg),
        PositionFile::ToolCorrection { offset_m, yaw_deg } => {
            (PositionKind::ToolCorrection, offset_m, yaw_deg)
        }
    };
    if !lengths3(&xyz) || !yaw_deg.is_finite() {
        problems.push(Problem {
            json_path: path.into(),
            reason: coordinates_problem(),
        });
    }
    PositionSpec {
        kind,
        offset_m: Vec3::new(xyz[0], xyz[1], xyz[2]),
        yaw_rad: yaw_deg.to_radians(),
        defined_by: defined_by.to_owned(),
    }
}

pub(super) fn convert(
    f: WorldFile,
    robot: Robot,
    dir: PathBuf,
    file: PathBuf,
    problems: &mut Vec<Problem>,
) -> World {
    let mut push = |json_path: String, reason: String| problems.push(Problem { json_path, reason });

    // Classes: unique names, known parents, no cycles.
    let class_names: BTreeSet<String> = f.classes.iter().map(|c| c.name.clone()).collect();
    let mut seen = BTreeSet::new();
    for (i, c) in f.classes.iter().enumerate() {
        if !seen.insert(c.name.as_str()) {
            push(
                format!("classes[{i}].name"),
                format!("duplicate class `{}`", c.name),
            );
        }
        if let Some(p) = &c.parent
            && !class_names.contains(p.as_str())
        {
            push(
                format!("classes[{i}].parent"),
                format!("unknown class `{p}`"),
            );
        }
    }
    let parent_of: BTreeMap<String, String> = f
        .classes
        .iter()
        .filter_map(|c| c.parent.clone().map(|p| (c.name.clone(), p)))
        .collect();
    for (i, c) in f.classes.iter().enumerate() {
        let mut at = c.name.as_str();
        let mut steps = 0;
        while let Some(p) = parent_of.get(at) {
            at = p.as_str();
            steps += 1;
            if at == c.name || steps > f.classes.len() {
                push(
                    format!("classes[{i}].parent"),
                    format!("class `{}` inherits from itself", c.name),
                );
                break;
            }
        }
    }

    let object_names: BTreeSet<String> = f.objects.iter().map(|o| o.name.clone()).collect();
    let mut problems_local = Vec::new();

    let mut classes = Vec::with_capacity(f.classes.len());
    for (i, c) in f.classes.into_iter().enumerate() {
        let mut positions = BTreeMap::new();
        for (k, p) in c.positions {
            let path = format!("classes[{i}].positions.{k}");
            if let PositionFile::Relative { object, .. } = &p
                && !object_names.contains(object.as_str())
            {
                problems_local.push(Problem {
                    json_path: format!("{path}.object"),
                    reason: format!("unknown object `{object}`"),
                });
            }
            positions.insert(k, position(p, &c.name, &path, &mut problems_local));
        }
        let layout = containers::layout(
            c.slots,
            c.stack_offset_m,
            &c.name,
            &format!("classes[{i}]"),
            &object_names,
            &mut problems_local,
        );
        classes.push(Class {
            name: c.name,
            parent: c.parent,
            attributes: c
                .attributes
                .into_iter()
                .map(|(k, v)| (k, value(v)))
                .collect(),
            positions,
            layout,
        });
    }

    // Meshes named by several objects are read once.
    let mut mesh_cache: BTreeMap<(String, u64, [u64; 3]), SharedMesh> = BTreeMap::new();
    // Objects: unique names, known classes, placements resolved in order (parts after parents).
    let mut objects: Vec<Object> = Vec::with_capacity(f.objects.len());
    let mut seen = BTreeSet::new();
    for (i, o) in f.objects.into_iter().enumerate() {
        let at = |field: &str| format!("objects[{i}].{field}");
        if !seen.insert(o.name.clone()) {
            push(at("name"), format!("duplicate object `{}`", o.name));
        }
        if SYSTEM_SUBJECTS.contains(&o.name.as_str()) {
            push(
                at("name"),
                format!("`{}` is reserved for the symbolic state", o.name),
            );
        }
        if !class_names.contains(o.class.as_str()) {
            push(at("class"), format!("unknown class `{}`", o.class));
        }
        let mut mesh = None;
        let geometry = o.geometry.map(|g| match g {
            GeometryFile::Mesh(m) => {
                let (loaded, bound) = object_mesh(&m, &dir, &mut mesh_cache)
                    .map_err(|(field, reason)| push(at(&format!("geometry.mesh{field}")), reason))
                    .unwrap_or((
                        None,
                        Geometry::Box {
                            size_m: Vec3::repeat(0.1),
                        },
                    ));
                mesh = loaded;
                bound
            }
            GeometryFile::Box { size_m } => {
                if !size_m.iter().all(|s| positive_length(*s)) {
                    push(
                        at("geometry.box.size_m"),
                        format!(
                            "sizes must be positive finite numbers of at most {MAX_LENGTH_M} m"
                        ),
                    );
                }
                Geometry::Box {
                    size_m: Vec3::new(size_m[0], size_m[1], size_m[2]),
                }
            }
            GeometryFile::Cylinder { radius_m, height_m } => {
                if !(positive_length(radius_m) && positive_length(height_m)) {
                    push(
                        at("geometry.cylinder"),
                        format!(
                            "radius and height must be positive finite numbers of at most \
                             {MAX_LENGTH_M} m"
                        ),
                    );
                }
                Geometry::Cylinder { radius_m, height_m }
            }
        });
        let (world_from_object, part_of) = match o.placement {
            PlacementFile::World {
                position_m,
                yaw_deg,
            } => {
                if !lengths3(&position_m) || !yaw_deg.is_finite() {
                    push(at("placement"), coordinates_problem());
                }
                (iso_from_xyz_yaw(position_m, yaw_deg.to_radians()), None)
            }
            PlacementFile::PartOf {
                parent,
                offset_m,
                yaw_deg,
            } => {
                if !lengths3(&offset_m) || !yaw_deg.is_finite() {
                    push(at("placement"), coordinates_problem());
                }
                let base = match objects.iter().find(|p| p.name == parent) {
                    Some(p) => p.world_from_object,
                    None => {
                        let reason = if object_names.contains(parent.as_str()) {
                            format!("part of `{parent}`, which must come earlier in the file")
                        } else {
                            format!("unknown object `{parent}`")
                        };
                        push(at("placement.parent"), reason);
                        Iso3::identity()
                    }
                };
                (
                    base * iso_from_xyz_yaw(offset_m, yaw_deg.to_radians()),
                    Some(parent),
                )
            }
        };
        let mass_kg = o.mass_kg.unwrap_or(if o.fixed { 0.0 } else { 0.5 });
        if !(mass_kg.is_finite() && mass_kg >= 0.0) {
            push(
                at("mass_kg"),
                "mass must be a non-negative finite number".into(),
            );
        }
        let mut positions = BTreeMap::new();
        for (k, p) in o.positions {
            let path = at(&format!("positions.{k}"));
            if let PositionFile::Relative { object, .. } = &p
                && !object_names.contains(object.as_str())
            {
                push(
                    format!("{path}.object"),
                    format!("unknown object `{object}`"),
                );
            }
            positions.insert(k, position(p, &o.name, &path, &mut problems_local));
        }
        let layout = containers::layout(
            o.slots,
            o.stack_offset_m,
            &o.name,
            &format!("objects[{i}]"),
            &object_names,
            &mut problems_local,
        );
        objects.push(Object {
            name: o.name,
            class: o.class,
            geometry,
            mesh,
            world_from_object,
            part_of,
            mass_kg,
            fixed: o.fixed,
            attributes: o
                .attributes
                .into_iter()
                .map(|(k, v)| (k, value(v)))
                .collect(),
            positions,
            layout,
        });
    }

    // Initial state: subjects are objects or the system subjects.
    let mut initial_state = SymbolicState::new();
    for (subject, attrs) in f.initial_state {
        if !object_names.contains(subject.as_str()) && !SYSTEM_SUBJECTS.contains(&subject.as_str())
        {
            push(
                format!("initial_state.{subject}"),
                format!("unknown object `{subject}`"),
            );
        }
        initial_state.insert(
            subject,
            attrs.into_iter().map(|(k, v)| (k, value(v))).collect(),
        );
    }

    // Plans: every object named exists.
    let mut plans = Vec::new();
    for (i, p) in f.plans.into_iter().enumerate() {
        let mut operations = Vec::new();
        for (k, op) in p.operations.into_iter().enumerate() {
            for (field, name) in [("gripped", &op.gripped), ("target", &op.target)] {
                if !object_names.contains(name.as_str()) {
                    push(
                        format!("plans[{i}].operations[{k}].{field}"),
                        format!("unknown object `{name}`"),
                    );
                }
            }
            operations.push(Operation {
                operator: op.operator,
                gripped: op.gripped,
                target: op.target,
            });
        }
        plans.push(Plan {
            name: p.name,
            description: p.description,
            operations,
        });
    }
    let radar = f.radar.and_then(|r| {
        radar(r, &objects, &mut |p, m| {
            problems_local.push(Problem {
                json_path: p,
                reason: m,
            })
        })
    });
    problems.extend(problems_local);

    World {
        name: f.name,
        description: f.description,
        dir,
        tables_dir: None,
        file,
        robot,
        classes,
        objects,
        initial_state,
        plans,
        radar,
        branches: vec![KinematicState::default()],
        warnings: Vec::new(),
    }
}

/// Reads an object's mesh (relative to the world's folder) and the box about the object's z
/// axis that contains it; the error is a field below `geometry.mesh` and a reason.
pub(super) fn object_mesh(
    m: &MeshFile,
    dir: &Path,
    cache: &mut BTreeMap<(String, u64, [u64; 3]), SharedMesh>,
) -> Result<(Option<SharedMesh>, Geometry), (String, String)> {
    if !(m.scale.is_finite() && m.scale > 0.0 && m.scale <= 1e6) {
        return Err((
            ".scale".into(),
            "the scale must be a positive finite number (at most 1e6)".into(),
        ));
    }
    if !lengths3(&m.offset_m) {
        return Err((
            ".offset_m".into(),
            format!("the offset must be finite within ±{MAX_LENGTH_M} m"),
        ));
    }
    let rel = Path::new(&m.file);
    let inside = rel
        .components()
        .all(|c| matches!(c, std::path::Component::Normal(_)));
    if m.file.is_empty() || !inside || m.file.contains("://") {
        return Err((
            ".file".into(),
            format!(
                "`{}`: a mesh file is named relative to the world file's folder, inside it \
                 (no absolute path, no `..`)",
                m.file
            ),
        ));
    }
    let key = (
        m.file.clone(),
        m.scale.to_bits(),
        m.offset_m.map(f64::to_bits),
    );
    let mesh = match cache.get(&key) {
        Some(mesh) => mesh.clone(),
        None => {
            let options = MeshOptions {
                offset_m: Vec3::new(m.offset_m[0], m.offset_m[1], m.offset_m[2]),
                ..MeshOptions::scaled(m.scale)
            };
            let mesh = std::sync::Arc::new(
                Mesh::import_file_as(&dir.join(rel), &m.file, &options).map_err(|e| {
                    let field = match e {
                        MeshError::BadOptions { .. } => ".scale",
                        _ => ".file",
                    };
                    (field.to_owned(), e.to_string())
                })?,
            );
            cache.insert(key, mesh.clone());
            mesh
        }
    };
    let (lo, hi) = mesh.aabb_m();
    if lo.z < -1e-6 {
        return Err((
            String::new(),
            format!(
                "the mesh reaches {:.4} m below its object's frame, which is the object's bottom                  (z = 0): raise it with `offset_m`",
                -lo.z
            ),
        ));
    }
    let size_m = Vec3::new(
        2.0 * lo.x.abs().max(hi.x.abs()),
        2.0 * lo.y.abs().max(hi.y.abs()),
        hi.z,
    );
    if !size_m.iter().all(|s| positive_length(*s)) {
        return Err((
            String::new(),
            "the mesh has no height above its object's bottom (z = 0)".into(),
        ));
    }
    Ok((Some(mesh), Geometry::Box { size_m }))
}

/// Checks the radar section and derives its surveyed region from the surveyed object.
pub(super) fn radar(
    r: RadarFile,
    objects: &[Object],
    push: &mut impl FnMut(String, String),
) -> Option<RadarSpec> {
    let mut ok = true;
    let mut check = |field: &str, good: bool, reason: &str| {
        if !good {
            push(format!("radar.{field}"), reason.into());
            ok = false;
        }
    };
    let positive = |x: f64| x.is_finite() && x > 0.0;
    check(
        "scan_period_s",
        positive(r.scan_period_s),
        "the scan period must be a positive finite number",
    );
    check(
        "survey_height_m",
        positive_length(r.survey_height_m),
        &format!("the survey height must be a positive finite number of at most {MAX_LENGTH_M} m"),
    );
    check(
        "noise_m",
        is_length(r.noise_m) && r.noise_m >= 0.0,
        &format!(
            "the noise bound must be a non-negative finite number of at most {MAX_LENGTH_M} m"
        ),
    );
    let surveyed = objects.iter().find(|o| o.name == r.surveys);
    let Some((o, g)) = surveyed.and_then(|o| o.geometry.map(|g| (o, g))) else {
        let reason = if surveyed.is_some() {
            format!("`{}` has no geometry to survey", r.surveys)
        } else {
            format!("unknown object `{}`", r.surveys)
        };
        push("radar.surveys".into(), reason);
        return None;
    };
    if !ok {
        return None;
    }
    let (object_from_shape, shape) = g.to_parry();
    let aabb = shape.compute_aabb(&(o.world_from_object * object_from_shape));
    Some(RadarSpec {
        surveys: r.surveys,
        region_min_m: Point3::new(aabb.mins.x, aabb.mins.y, aabb.maxs.z),
        region_max_m: Point3::new(aabb.maxs.x, aabb.maxs.y, aabb.maxs.z + r.survey_height_m),
        scan_period_s: r.scan_period_s,
        noise_m: r.noise_m,
        seed: r.seed,
    })
}

impl World {
    /// The radar sensor, if the world has one.
    pub fn radar(&self) -> Option<&RadarSpec> {
        self.radar.as_ref()
    }
}
