//! C-space views: why a gross motion went where it went.
//!
//! Entity tree (the c-space root `cspace/` is a 3-D view of its own whose axes are r [m],
//! φ [rad], z [m]; the slices under `cspace_slices/` are 2-D views, so neither disturbs the
//! workspace view under `world/`):
//! - `cspace/forbidden/static/<k>`: the boundary of the cells forbidden regardless of
//!   obstacles, one entity per distinct static mask (no load, a part, a tool), its points as
//!   *static* data logged once per recording; the mask that applies has a non-zero radius on
//!   the timeline, the others zero.
//! - `cspace/forbidden/obstacles/<name>`: the boundary of each obstacle's layer (minus the
//!   static cells), on the timeline at the motion's start; logged again only when that layer
//!   changed, cleared when the obstacle is gone.
//! - `cspace/motion/{start,goal,path}`: the motion's ends and its MINPOT cell path (φ unwrapped
//!   along the path); `cspace/motion/replaced_path`: after a replan, the path it replaced.
//! - `world/motion/{start,goal,path,replaced_path}`: the same in the workspace (wrist centre).
//! - `cspace_slices/{start,goal}`: the start and goal φ-sectors as images (rows = z from the top,
//!   columns = r): MINPOT's distance field on free cells, static cells grey, obstacle cells red,
//!   the path white.
//! - `planner/expanded_cells`, `planner/planning_ms`: scalars at each motion's start.

use std::sync::Arc;

use wismo_cspace::{
    CCell, CSpaceMap, CellPath, CellSet, Cyl, GridSpec, MotionPlan, Planner, Splice, Waypoint,
};

use crate::VizError;
use crate::recording::Recording;

/// What kind of c-space view a [`CSpaceViz`] is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CSpaceKind {
    /// A snapshot (e.g. after a radar report, or of a plan asked for over the API).
    Snapshot,
    /// A gross motion, at its start.
    GrossMotion,
    /// An online replan: the new path replaces the motion's path from here on.
    Replan,
}

/// A gross motion as the planner produced it: read-only views of the map, the planner (whose
/// last search is this motion's field) and the plan.
#[derive(Clone, Copy, Debug)]
pub struct GrossMotion<'a> {
    /// The c-space map the motion was planned in.
    pub map: &'a CSpaceMap,
    /// The planner right after planning this motion (its distance field is shown).
    pub planner: &'a Planner,
    /// The cell path.
    pub path: &'a CellPath,
    /// The smoothed wrist-centre waypoints (base frame; φ unwrapped).
    pub waypoints: &'a [Waypoint],
    /// Time spent planning, seconds.
    pub planning_s: f64,
    /// Simulated time of the motion's start (or of the replan), seconds.
    pub start_time_s: f64,
    /// What the motion does (`operation 2: probe_1.pre → freezer.pre`).
    pub label: &'a str,
    /// Whether this is a replan of the motion under way.
    pub replan: bool,
}

impl<'a> GrossMotion<'a> {
    /// A motion planned by `Scene::plan_tool`/`plan_wrist` (`planner` is the scene's planner).
    pub fn from_plan(
        map: &'a CSpaceMap,
        planner: &'a Planner,
        plan: &'a MotionPlan,
        start_time_s: f64,
        label: &'a str,
    ) -> GrossMotion<'a> {
        let t = &plan.timings;
        GrossMotion {
            map,
            planner,
            path: &plan.path,
            waypoints: &plan.waypoints,
            planning_s: t.search_s + t.smooth_s + t.trajectory_s + t.exact_s,
            start_time_s,
            label,
            replan: false,
        }
    }

    /// An online replan spliced in at `time_s` (`planner` is the one `splice` used).
    pub fn from_splice(
        map: &'a CSpaceMap,
        planner: &'a Planner,
        splice: &'a Splice,
        planning_s: f64,
        time_s: f64,
        label: &'a str,
    ) -> GrossMotion<'a> {
        GrossMotion {
            map,
            planner,
            path: &splice.path,
            waypoints: &splice.waypoints,
            planning_s,
            start_time_s: time_s,
            label,
            replan: true,
        }
    }
}

/// One φ-sector of the grid as an RGB image.
#[derive(Clone, Debug, PartialEq)]
pub struct SectorImage {
    /// The sector.
    pub phi: u16,
    /// RGB pixels, `n_r` wide and `n_z` high, rows from the top (highest z first).
    pub rgb: Vec<u8>,
}

/// The motion part of a [`CSpaceViz`].
#[derive(Clone, Debug, PartialEq)]
pub struct MotionViz {
    /// Start and goal in c-space, (r m, φ rad, z m).
    pub start_cspace: [f32; 3],
    /// Goal in c-space.
    pub goal_cspace: [f32; 3],
    /// The cell path in c-space (cell centres, φ unwrapped along the path).
    pub path_cspace: Vec<[f32; 3]>,
    /// The smoothed wrist path in the workspace, world frame, metres.
    pub path_world: Vec<[f32; 3]>,
    /// Cells labelled or expanded while planning.
    pub expanded_cells: usize,
    /// Cells on the path.
    pub path_cells: usize,
    /// Length of the cell path, metres.
    pub path_length_m: f64,
    /// Time spent planning, seconds (`None` when not known).
    pub planning_s: Option<f64>,
}

/// Everything one c-space view shows; built on the caller's thread (the map and the planner
/// change right after), logged on the logger thread.
///
/// The layers are kept as cell sets, not points: the logger turns a layer into points only when
/// the recording does not hold it yet, so a motion costs the caller two small images and copies
/// of the layers' bit sets.
#[derive(Clone, Debug)]
pub struct CSpaceViz {
    /// What this view is.
    pub kind: CSpaceKind,
    /// Simulated time, seconds; `None` logs it at the recording's latest time.
    pub time_s: Option<f64>,
    /// What it shows (`probe_1.pre → freezer.pre`).
    pub label: String,
    spec: GridSpec,
    static_mask: Arc<CellSet>,
    /// Obstacle layers by name (sorted), each minus the static mask.
    obstacles: Vec<(String, CellSet)>,
    /// Start and goal sectors with MINPOT's field.
    pub start_sector: SectorImage,
    /// The goal sector.
    pub goal_sector: SectorImage,
    /// The motion, if the view has a path.
    pub motion: Option<MotionViz>,
}

fn cyl_f32(p: Cyl) -> [f32; 3] {
    [p.r_m as f32, p.phi_rad as f32, p.z_m as f32]
}

/// A small perceptual colour ramp (dark blue → yellow) for field values in [0, 1].
fn ramp(t: f32) -> [u8; 3] {
    let t = t.clamp(0.0, 1.0);
    let stops = [
        [48.0, 18.0, 59.0],
        [33.0, 145.0, 140.0],
        [253.0, 231.0, 37.0],
    ];
    let (a, b, u) = if t < 0.5 {
        (stops[0], stops[1], t * 2.0)
    } else {
        (stops[1], stops[2], t * 2.0 - 1.0)
    };
    [0, 1, 2].map(|i| (a[i] + (b[i] - a[i]) * u) as u8)
}

/// Colour of an obstacle's layer, stable across runs (FNV-1a of the name).
fn obstacle_color(name: &str) -> [u8; 4] {
    const PALETTE: [[u8; 4]; 5] = [
        [200, 60, 40, 200],
        [230, 130, 30, 200],
        [190, 40, 140, 200],
        [150, 90, 40, 200],
        [220, 40, 80, 200],
    ];
    PALETTE[fnv1a(name.bytes().map(u64::from)) as usize % PALETTE.len()]
}

fn fnv1a(values: impl Iterator<Item = u64>) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for v in values {
        for b in v.to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

fn set_fingerprint(set: &CellSet) -> u64 {
    fnv1a(set.words().iter().copied())
}

impl CSpaceViz {
    /// A snapshot of `map`, with the last MINPOT field of `planner` and `path` (if any), logged
    /// at the recording's latest time.
    pub fn new(
        map: &CSpaceMap,
        planner: &Planner,
        path: Option<&CellPath>,
        waypoints: &[Waypoint],
        label: &str,
    ) -> CSpaceViz {
        CSpaceViz::build(
            map,
            planner,
            path,
            waypoints,
            label,
            CSpaceKind::Snapshot,
            None,
            None,
        )
    }

    /// A gross motion (or a replan) at its start time, as the planner produced it.
    pub fn gross_motion(m: GrossMotion<'_>) -> CSpaceViz {
        let kind = if m.replan {
            CSpaceKind::Replan
        } else {
            CSpaceKind::GrossMotion
        };
        CSpaceViz::build(
            m.map,
            m.planner,
            Some(m.path),
            m.waypoints,
            m.label,
            kind,
            Some(m.start_time_s),
            Some(m.planning_s),
        )
    }

    #[allow(clippy::too_many_arguments)] // private: the two public constructors name them
    fn build(
        map: &CSpaceMap,
        planner: &Planner,
        path: Option<&CellPath>,
        waypoints: &[Waypoint],
        label: &str,
        kind: CSpaceKind,
        time_s: Option<f64>,
        planning_s: Option<f64>,
    ) -> CSpaceViz {
        let spec = *map.table().spec();
        let static_mask = map.static_mask().clone();
        let obstacles = map
            .obstacle_names()
            .filter_map(|name| {
                let layer = map.obstacle_layer(name)?;
                let mut only = CellSet::new(&spec);
                for row in 0..spec.n_rows() {
                    for phi in 0..spec.n_phi {
                        if layer.get(row, phi) && !static_mask.get(row, phi) {
                            only.set(row, phi);
                        }
                    }
                }
                Some((name.to_owned(), only))
            })
            .collect::<Vec<_>>();
        let cells = path.map(|p| p.cells.as_slice()).unwrap_or_default();
        let sector = |phi: u16| SectorImage {
            phi,
            rgb: sector_image(&spec, map, planner, cells, phi),
        };
        let start_phi = cells.first().map_or(0, |c| c.phi);
        let goal_phi = cells.last().map_or(0, |c| c.phi);
        let motion = path.map(|p| {
            let mut path_cspace: Vec<[f32; 3]> =
                p.cells.iter().map(|&c| cyl_f32(spec.centre(c))).collect();
            unwrap_phi(&mut path_cspace);
            // The exact ends (the waypoints) when known; the end cells' centres otherwise.
            let start_cspace = waypoints
                .first()
                .map(|w| cyl_f32(w.wrist))
                .or_else(|| path_cspace.first().copied())
                .unwrap_or_default();
            let goal_cspace = waypoints
                .last()
                .map(|w| cyl_f32(w.wrist))
                .or_else(|| path_cspace.last().copied())
                .unwrap_or_default();
            let world_from_base = map.base_from_world().inverse();
            let path_world = waypoints
                .iter()
                .map(|w| {
                    let [x, y, z] = w.wrist.to_xyz();
                    let p = world_from_base * wismo_robot::math::Point3::new(x, y, z);
                    [p.x as f32, p.y as f32, p.z as f32]
                })
                .collect();
            MotionViz {
                start_cspace,
                goal_cspace,
                path_cspace,
                path_world,
                expanded_cells: p.expanded,
                path_cells: p.cells.len(),
                path_length_m: p.length_m,
                planning_s,
            }
        });
        CSpaceViz {
            kind,
            time_s,
            label: label.to_owned(),
            spec,
            static_mask: Arc::new(static_mask),
            obstacles,
            start_sector: sector(start_phi),
            goal_sector: sector(goal_phi),
            motion,
        }
    }

    /// Image size `[width = n_r, height = n_z]`.
    pub fn image_size(&self) -> [u32; 2] {
        [self.spec.n_r.into(), self.spec.n_z.into()]
    }

    /// The names of the obstacles whose layers this view shows.
    pub fn obstacle_names(&self) -> impl Iterator<Item = &str> {
        self.obstacles.iter().map(|(n, _)| n.as_str())
    }
}

/// Unwraps φ along a path so consecutive points never differ by more than half a turn.
fn unwrap_phi(path: &mut [[f32; 3]]) {
    for i in 1..path.len() {
        let prev = path[i - 1][1];
        let d = (path[i][1] - prev + std::f32::consts::PI).rem_euclid(std::f32::consts::TAU)
            - std::f32::consts::PI;
        path[i][1] = prev + d;
    }
}

/// One φ-sector: field colours on free cells, grey static, red obstacle cells, white path.
fn sector_image(
    spec: &GridSpec,
    map: &CSpaceMap,
    planner: &Planner,
    path: &[CCell],
    phi: u16,
) -> Vec<u8> {
    let (w, h) = (usize::from(spec.n_r), usize::from(spec.n_z));
    let field: Vec<Option<f32>> = (0..spec.n_z)
        .flat_map(|z| (0..spec.n_r).map(move |r| (r, z)))
        .map(|(r, z)| planner.distance(spec, CCell { r, phi, z }))
        .collect();
    let max = field
        .iter()
        .flatten()
        .copied()
        .fold(0.0f32, f32::max)
        .max(1e-6);
    let forbidden = map.forbidden();
    let static_mask = map.static_mask();
    let mut rgb = vec![0u8; w * h * 3];
    for z in 0..spec.n_z {
        for r in 0..spec.n_r {
            let row = spec.row(r, z);
            let k = usize::from(z) * w + usize::from(r);
            let colour = if static_mask.get(row, phi) {
                [90, 90, 90]
            } else if forbidden.get(row, phi) {
                [200, 60, 40]
            } else {
                match field[k] {
                    Some(v) => ramp(v / max),
                    None => [235, 235, 235],
                }
            };
            let px = (h - 1 - usize::from(z)) * w + usize::from(r);
            rgb[px * 3..][..3].copy_from_slice(&colour);
        }
    }
    for c in path.iter().filter(|c| c.phi == phi && spec.contains(**c)) {
        let px = (h - 1 - usize::from(c.z)) * w + usize::from(c.r);
        rgb[px * 3..][..3].copy_from_slice(&[255, 255, 255]);
    }
    rgb
}

/// The cells of `set` with a face neighbour outside it (or on the grid's edge), as (r, φ, z)
/// centres: the interior adds points, not information.
fn boundary_points(spec: &GridSpec, set: &CellSet) -> Vec<[f32; 3]> {
    let mut out = Vec::new();
    for row in 0..spec.n_rows() {
        let (r, z) = spec.row_rz(row);
        for phi in 0..spec.n_phi {
            if !set.get(row, phi) {
                continue;
            }
            let c = CCell { r, phi, z };
            let mut inside = 0;
            let mut open = false;
            for n in spec.neighbours(c) {
                inside += 1;
                if !set.get(spec.row(n.r, n.z), n.phi) {
                    open = true;
                    break;
                }
            }
            // Fewer than six neighbours: the cell is on the grid's edge.
            if open || inside < 6 {
                out.push(cyl_f32(spec.centre(c)));
            }
        }
    }
    out
}

fn strip(points: &[[f32; 3]]) -> rerun::LineStrips3D {
    rerun::LineStrips3D::new([points.to_vec()])
}

fn point(p: [f32; 3], label: &str, colour: [u8; 4]) -> rerun::Points3D {
    rerun::Points3D::new([p])
        .with_colors([colour])
        .with_radii([0.03])
        .with_labels([label])
}

/// Radius of the static layer's points while it applies.
const STATIC_RADIUS_M: f32 = 0.01;

/// The entity of the `index`-th distinct static layer of a recording.
pub(crate) fn static_entity(index: usize) -> String {
    format!("cspace/forbidden/static/{index}")
}

const PATH_COLOR: [u8; 4] = [30, 120, 255, 255];
const REPLACED_COLOR: [u8; 4] = [150, 150, 150, 255];
const START_COLOR: [u8; 4] = [60, 200, 90, 255];
const GOAL_COLOR: [u8; 4] = [240, 200, 40, 255];

/// The entity of an obstacle's layer (`cspace/forbidden/obstacles/<name>`; the name is one
/// path part, whatever characters it has, e.g. `radar:box_1`).
pub fn obstacle_entity(name: &str) -> rerun::EntityPath {
    rerun::EntityPath::new(vec![
        "cspace".into(),
        "forbidden".into(),
        "obstacles".into(),
        rerun::EntityPathPart::new(name),
    ])
}

/// Logs a c-space view into one recording.
pub(crate) fn log_cspace(rec: &mut Recording, v: &CSpaceViz) -> Result<(), VizError> {
    let t = v.time_s.unwrap_or(rec.latest_time_s);
    rec.at(t);
    let spec = v.spec;

    // The static layers: each distinct one (the arm without a load, with a part, with a tool
    // has a mask of its own) is an entity of its own whose points are static data, logged once
    // per recording; which one applies is shown on the timeline by its radii alone (zero hides
    // a layer), so switching between loads costs a few bytes, not the points again.
    let static_key = set_fingerprint(&v.static_mask);
    let index = match rec.static_layers.iter().position(|k| *k == static_key) {
        Some(i) => i,
        None => {
            let points = boundary_points(&spec, &v.static_mask);
            let entity = static_entity(rec.static_layers.len());
            rec.log_bulky_static(
                entity.as_str(),
                &rerun::Points3D::new(points.iter().copied()).with_colors([[110, 110, 110, 90]]),
            )?;
            rec.static_layers.push(static_key);
            rec.static_layers.len() - 1
        }
    };
    if rec.static_shown != Some(index) {
        if let Some(old) = rec.static_shown {
            rec.log_state(
                static_entity(old).as_str(),
                &rerun::Points3D::update_fields().with_radii([0.0]),
            )?;
        }
        rec.log_state(
            static_entity(index).as_str(),
            &rerun::Points3D::update_fields().with_radii([STATIC_RADIUS_M]),
        )?;
        rec.static_shown = Some(index);
    }

    // The obstacle layers, one entity each: on the timeline, logged again only when that
    // obstacle's layer changed (the viewer shows the latest value at any time, so an unchanged
    // layer is still there at the start); an obstacle that is gone is cleared.
    let mut logged = std::collections::BTreeMap::new();
    for (name, set) in &v.obstacles {
        let key = set_fingerprint(set);
        logged.insert(name.clone(), key);
        if rec.obstacle_layers.get(name) == Some(&key) {
            continue;
        }
        let points = boundary_points(&spec, set);
        let path = obstacle_entity(name);
        rec.log_state(
            &path.to_string(),
            &rerun::Points3D::new(points.iter().copied())
                .with_colors([obstacle_color(name)])
                .with_radii([0.012]),
        )?;
    }
    let gone: Vec<String> = rec
        .obstacle_layers
        .keys()
        .filter(|name| !logged.contains_key(*name))
        .cloned()
        .collect();
    for name in gone {
        let path = obstacle_entity(&name);
        rec.clear_state(&path.to_string(), false)?;
    }
    rec.obstacle_layers = logged;

    let slices = [
        ("cspace_slices/start", &v.start_sector),
        ("cspace_slices/goal", &v.goal_sector),
    ];
    for (path, sector) in slices {
        rec.log_state(
            path,
            &rerun::Image::from_rgb24(sector.rgb.clone(), v.image_size()),
        )?;
    }

    let Some(m) = &v.motion else {
        return Ok(());
    };
    let replaced = match v.kind {
        CSpaceKind::Replan => rec.last_path.clone(),
        _ => None,
    };
    let world_start = m.path_world.first().copied();
    let world_goal = m.path_world.last().copied();
    let planning_ms = m.planning_s.map(|s| s * 1e3);
    let line = {
        let what = match v.kind {
            CSpaceKind::Replan => "replan",
            CSpaceKind::GrossMotion => "gross motion",
            CSpaceKind::Snapshot => "c-space",
        };
        let time = planning_ms.map_or(String::new(), |ms| format!(" in {ms:.1} ms"));
        format!(
            "{what} {}: MINPOT expanded {} cells{time}; path of {} cells, {:.2} m",
            v.label, m.expanded_cells, m.path_cells, m.path_length_m
        )
    };
    rec.log_state(
        "cspace/motion/path",
        &strip(&m.path_cspace)
            .with_colors([PATH_COLOR])
            .with_radii([0.015])
            .with_labels([v.label.as_str()]),
    )?;
    rec.log_state(
        "cspace/motion/start",
        &point(m.start_cspace, "start", START_COLOR),
    )?;
    rec.log_state(
        "cspace/motion/goal",
        &point(m.goal_cspace, "goal", GOAL_COLOR),
    )?;
    if !m.path_world.is_empty() {
        rec.log_state(
            "world/motion/path",
            &strip(&m.path_world)
                .with_colors([PATH_COLOR])
                .with_radii([0.008])
                .with_labels([v.label.as_str()]),
        )?;
    }
    if let (Some(s), Some(g)) = (world_start, world_goal) {
        rec.log_state("world/motion/start", &point(s, "start", START_COLOR))?;
        rec.log_state("world/motion/goal", &point(g, "goal", GOAL_COLOR))?;
    }
    match &replaced {
        Some((old_cspace, old_world)) => {
            rec.log_state(
                "cspace/motion/replaced_path",
                &strip(old_cspace)
                    .with_colors([REPLACED_COLOR])
                    .with_radii([0.01])
                    .with_labels(["replaced"]),
            )?;
            rec.log_state(
                "world/motion/replaced_path",
                &strip(old_world)
                    .with_colors([REPLACED_COLOR])
                    .with_radii([0.005])
                    .with_labels(["replaced"]),
            )?;
        }
        None if v.kind == CSpaceKind::GrossMotion => {
            // A fresh motion: the previous motion's replaced path no longer applies.
            rec.clear_state("cspace/motion/replaced_path", false)?;
            rec.clear_state("world/motion/replaced_path", false)?;
        }
        None => {}
    }
    rec.each(|r| {
        r.log(
            "planner/expanded_cells",
            &rerun::Scalars::single(m.expanded_cells as f64),
        )?;
        if let Some(ms) = planning_ms {
            r.log("planner/planning_ms", &rerun::Scalars::single(ms))?;
        }
        r.log("log", &rerun::TextLog::new(line.as_str()))
    })?;
    if v.kind != CSpaceKind::Snapshot {
        rec.last_path = Some((m.path_cspace.clone(), m.path_world.clone()));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phi_is_unwrapped_along_a_path_across_zero() {
        let tau = std::f32::consts::TAU;
        let mut p = [[1.0, tau - 0.1, 0.0], [1.0, 0.05, 0.0], [1.0, 0.2, 0.0]];
        unwrap_phi(&mut p);
        assert!((p[1][1] - (tau + 0.05)).abs() < 1e-5, "{p:?}");
        assert!((p[2][1] - (tau + 0.2)).abs() < 1e-5, "{p:?}");
    }

    #[test]
    fn the_boundary_of_a_solid_block_leaves_out_its_interior() {
        let spec = GridSpec::paper(6, 6, 0.0);
        let mut set = CellSet::new(&spec);
        // A 3 × 3 × 3 block in the middle of the grid: 26 boundary cells, 1 interior.
        for r in 1..4 {
            for z in 1..4 {
                for phi in 10..13 {
                    set.set(spec.row(r, z), phi);
                }
            }
        }
        let points = boundary_points(&spec, &set);
        assert_eq!(points.len(), 26);
        let centre = cyl_f32(spec.centre(CCell {
            r: 2,
            phi: 11,
            z: 2,
        }));
        assert!(!points.contains(&centre));
    }
}
