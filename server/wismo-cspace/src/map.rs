//! The c-space map: static mask plus one layer per obstacle.

use std::collections::BTreeMap;
use std::sync::Arc;

use nalgebra::Isometry3;

use crate::arm::StaticReason;
use crate::grid::{CCell, CellSet, GridSpec};
use crate::obstacle::{BoxObstacle, ObstacleCells, box_cells};
use crate::plan::{Forbidden, GridView};
use crate::table::OcmemTable;

/// The c-space of one robot in one world: which cells are forbidden, and why.
///
/// Each obstacle keeps its own layer `C(O) = ∪ V_a(e_i)`, so removing or moving one obstacle never
/// disturbs another; `combined` is the union of the static mask and all layers.
#[derive(Clone, Debug)]
pub struct CSpaceMap {
    table: Arc<OcmemTable>,
    base_from_world: Isometry3<f64>,
    static_mask: CellSet,
    layers: BTreeMap<String, Layer>,
    combined: CellSet,
}

#[derive(Clone, Debug)]
struct Layer {
    /// The obstacle, or for a union of boxes (a mesh's cover) the box that bounds them, whose
    /// pose places the parts.
    obstacle: BoxObstacle,
    /// The boxes of a union, in the bounding box's frame (`world_from_box` = `box_from_part`).
    parts: Option<Arc<[BoxObstacle]>>,
    cells: CellSet,
}

impl CSpaceMap {
    /// An empty map (static mask only). `base_from_world` takes world points into the robot base.
    pub fn new(table: Arc<OcmemTable>, base_from_world: Isometry3<f64>) -> Self {
        let static_mask = table.static_mask();
        let combined = static_mask.clone();
        Self {
            table,
            base_from_world,
            static_mask,
            layers: BTreeMap::new(),
            combined,
        }
    }

    /// The table behind the map.
    pub fn table(&self) -> &OcmemTable {
        &self.table
    }

    /// World → robot base frame.
    pub fn base_from_world(&self) -> &Isometry3<f64> {
        &self.base_from_world
    }

    /// Maps `cells` into a fresh set: `C(O) = ∪ V_a(e_i)`.
    pub fn map_cells(&self, cells: &ObstacleCells, out: &mut CellSet) {
        let n_r = u32::from(self.table.spec().n_r);
        let mut prev: Option<(u32, u16, u16)> = None;
        for &(ring, start, len) in &cells.runs {
            // Runs come column by column (z ascending); a ring directly above the previous one
            // with the same azimuth run needs only its difference entries.
            let above_prev =
                prev.is_some_and(|(pr, ps, pl)| pr + n_r == ring && ps == start && pl == len);
            if above_prev {
                self.table
                    .map_ring_run_after_below(ring as usize, start, len, out);
            } else {
                self.table.map_ring_run(ring as usize, start, len, out);
            }
            prev = Some((ring, start, len));
        }
    }

    /// Adds (or replaces) the obstacle `name`.
    pub fn add_obstacle(&mut self, name: &str, obstacle: BoxObstacle) {
        self.add_layer(name, obstacle, None);
    }

    /// Adds (or replaces) the obstacle `name` as a union of boxes — a mesh's cover
    /// ([`wismo_robot::Mesh::cover`]) —: `bound` is a box containing them, whose pose places
    /// them (each part's `world_from_box` is its pose in `bound`'s frame). Every workspace cell
    /// a part touches is mapped, once. [`CSpaceMap::obstacle`] answers `bound`, and
    /// [`CSpaceMap::move_obstacle`] moves the parts with it.
    pub fn add_obstacle_parts(
        &mut self,
        name: &str,
        bound: BoxObstacle,
        parts: Arc<[BoxObstacle]>,
    ) {
        self.add_layer(name, bound, Some(parts));
    }

    fn add_layer(&mut self, name: &str, obstacle: BoxObstacle, parts: Option<Arc<[BoxObstacle]>>) {
        let spec = self.table.spec();
        let cells = match &parts {
            None => box_cells(spec, &self.base_from_world, &obstacle),
            Some(parts) => union_cells(
                spec,
                parts.iter().map(|p| {
                    box_cells(
                        spec,
                        &self.base_from_world,
                        &BoxObstacle {
                            world_from_box: obstacle.world_from_box * p.world_from_box,
                            half_extents_m: p.half_extents_m,
                        },
                    )
                }),
            ),
        };
        let mut set = CellSet::new(spec);
        self.map_cells(&cells, &mut set);
        let replaced = self
            .layers
            .insert(
                name.to_owned(),
                Layer {
                    obstacle,
                    parts,
                    cells: set,
                },
            )
            .is_some();
        if replaced {
            self.recombine();
        } else if let Some(layer) = self.layers.get(name) {
            self.combined.union_with(&layer.cells);
        }
    }

    /// Moves obstacle `name` to a new pose; returns false if there is no such obstacle.
    pub fn move_obstacle(&mut self, name: &str, world_from_box: Isometry3<f64>) -> bool {
        let Some(layer) = self.layers.get(name) else {
            return false;
        };
        let obstacle = BoxObstacle {
            world_from_box,
            ..layer.obstacle
        };
        let parts = layer.parts.clone();
        self.add_layer(name, obstacle, parts);
        true
    }

    /// Removes obstacle `name`; returns false if there is no such obstacle.
    pub fn remove_obstacle(&mut self, name: &str) -> bool {
        let removed = self.layers.remove(name).is_some();
        if removed {
            self.recombine();
        }
        removed
    }

    /// Names of the obstacles, sorted.
    pub fn obstacle_names(&self) -> impl Iterator<Item = &str> {
        self.layers.keys().map(String::as_str)
    }

    /// The obstacle `name`, if present.
    pub fn obstacle(&self, name: &str) -> Option<&BoxObstacle> {
        self.layers.get(name).map(|l| &l.obstacle)
    }

    /// The c-space cells obstacle `name` forbids.
    pub fn obstacle_layer(&self, name: &str) -> Option<&CellSet> {
        self.layers.get(name).map(|l| &l.cells)
    }

    /// All forbidden cells (static and obstacles).
    pub fn forbidden(&self) -> &CellSet {
        &self.combined
    }

    /// The static mask.
    pub fn static_mask(&self) -> &CellSet {
        &self.static_mask
    }

    fn recombine(&mut self) {
        self.combined = self.static_mask.clone();
        for layer in self.layers.values() {
            self.combined.union_with(&layer.cells);
        }
    }

    /// Why `c` is forbidden, or `None` if it is free.
    pub fn explain(&self, c: CCell) -> Option<Forbidden> {
        let spec = self.table.spec();
        if !spec.contains(c) {
            return Some(Forbidden::OutsideGrid);
        }
        let row = spec.row(c.r, c.z);
        if let Some(reason) = self.table.static_reason(row, c.phi) {
            return Some(Forbidden::Static(reason));
        }
        let names: Vec<String> = self
            .layers
            .iter()
            .filter(|(_, l)| l.cells.get(row, c.phi))
            .map(|(n, _)| n.clone())
            .collect();
        (!names.is_empty()).then_some(Forbidden::Obstacles(names))
    }

    /// The static reason of a cell, if any.
    pub fn static_reason(&self, c: CCell) -> Option<StaticReason> {
        let spec = self.table.spec();
        self.table.static_reason(spec.row(c.r, c.z), c.phi)
    }
}

/// The workspace cells of several obstacles, each once, as runs in the order mapping wants
/// (column by column: radius ascending, then height ascending).
fn union_cells(spec: &GridSpec, each: impl Iterator<Item = ObstacleCells>) -> ObstacleCells {
    let n_phi = usize::from(spec.n_phi);
    // Per touched ring (keyed column-major: radius, then height), which azimuth cells.
    let mut rings: BTreeMap<(u16, u16), Vec<bool>> = BTreeMap::new();
    for cells in each {
        for &(row, start, len) in &cells.runs {
            let (r, z) = spec.row_rz(row as usize);
            let phis = rings.entry((r, z)).or_insert_with(|| vec![false; n_phi]);
            for k in 0..usize::from(len) {
                phis[(usize::from(start) + k) % n_phi] = true;
            }
        }
    }
    let mut out = ObstacleCells::default();
    for ((r, z), phis) in &rings {
        let row = spec.row(*r, *z) as u32;
        if phis.iter().all(|p| *p) {
            out.runs.push((row, 0, spec.n_phi));
            continue;
        }
        let mut k = 0;
        while k < n_phi {
            if !phis[k] {
                k += 1;
                continue;
            }
            let start = k;
            while k < n_phi && phis[k] {
                k += 1;
            }
            out.runs.push((row, start as u16, (k - start) as u16));
        }
    }
    out
}

impl GridView for CSpaceMap {
    fn spec(&self) -> &GridSpec {
        self.table.spec()
    }

    #[inline]
    fn is_free(&self, c: CCell) -> bool {
        let spec = self.table.spec();
        !self.combined.get(spec.row(c.r, c.z), c.phi)
    }

    fn why_forbidden(&self, c: CCell) -> Forbidden {
        self.explain(c).unwrap_or(Forbidden::Blocked)
    }
}
