//! The boxes users put on the actual table, shared between whoever puts them there (the server's
//! REST handlers, the workbench page) and every simulated cell that runs a motion meanwhile.
//!
//! A [`SharedTable`] is the ground truth of the unmodelled boxes: a cell attached to it
//! ([`crate::SimulatedCell::attach_table`]) brings its actual bodies up to date at every 10 ms
//! control step, so a box dropped while the arm moves is in the cell at the next step, and the
//! radar reports it at its next scan. The planner never reads the table: only the radar tells it.
//!
//! Cells publish their arm's configuration to the table at every step, so a drop that would land
//! on an arm is refused when it is made, not discovered later.

use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use parry3d_f64::query;
use wismo_robot::{Geometry, Iso3, Joints, Point3, Robot, Vec3};

/// One box on the table: axis-aligned, centred at `centre_m` (world frame).
#[derive(Clone, Debug, PartialEq)]
pub struct TableBox {
    /// Its name.
    pub name: String,
    /// Edge lengths, metres.
    pub size_m: Vec3,
    /// Centre, world frame, metres.
    pub centre_m: Point3,
}

impl TableBox {
    /// The box's frame: at the centre of its bottom face, axis-aligned.
    pub fn world_from_object(&self) -> Iso3 {
        Iso3::translation(
            self.centre_m.x,
            self.centre_m.y,
            self.centre_m.z - 0.5 * self.size_m.z,
        )
    }
}

/// Why the table refused a change.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TableError {
    /// A box (or a modelled body) of that name exists.
    #[error("there is already a body named `{0}` in the cell")]
    Duplicate(String),
    /// No box of that name is on the table.
    #[error("no box named `{0}` is on the table")]
    Unknown(String),
    /// The box cannot be put there.
    #[error("cannot put `{name}` there: {reason}")]
    Rejected {
        /// The box's name.
        name: String,
        /// Why.
        reason: String,
    },
}

/// An arm's last published configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
struct ArmPose {
    q: Joints,
    width_m: f64,
}

#[derive(Debug, Default)]
struct Inner {
    /// Bumped by every change, so cells see at a glance whether to look.
    version: u64,
    boxes: Vec<TableBox>,
    /// The last configuration each attached cell published, by cell id.
    arms: Vec<(u64, ArmPose)>,
    next_cell: u64,
    /// Names no box may take (the modelled bodies).
    reserved: Vec<String>,
}

impl Inner {
    fn index_of(&self, name: &str) -> Result<usize, TableError> {
        self.boxes
            .iter()
            .position(|b| b.name == name)
            .ok_or_else(|| TableError::Unknown(name.to_owned()))
    }
}

/// The shared table; cheap to clone (all clones are the same table).
#[derive(Clone, Debug, Default)]
pub struct SharedTable {
    inner: Arc<Mutex<Inner>>,
}

impl SharedTable {
    /// An empty table on which no box may take one of the `reserved` names (the world's
    /// bodies).
    pub fn new(reserved: impl IntoIterator<Item = String>) -> SharedTable {
        let table = SharedTable::default();
        table.lock().reserved = reserved.into_iter().collect();
        table
    }

    fn lock(&self) -> MutexGuard<'_, Inner> {
        // Every change replaces whole values, so a poisoned lock still holds a good table.
        self.inner.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// The boxes, in the order they were put down.
    pub fn boxes(&self) -> Vec<TableBox> {
        self.lock().boxes.clone()
    }

    /// Increases with every change.
    pub fn version(&self) -> u64 {
        self.lock().version
    }

    /// Puts a new box down. Refused if the name is taken, the box is malformed, or it would
    /// land on an arm (`robot`, at the configuration its cell last published).
    pub fn drop_box(&self, robot: &Robot, b: TableBox) -> Result<(), TableError> {
        check_box(&b)?;
        let mut inner = self.lock();
        if inner.reserved.contains(&b.name) || inner.boxes.iter().any(|x| x.name == b.name) {
            return Err(TableError::Duplicate(b.name));
        }
        refuse_on_arm(robot, &inner.arms, &b)?;
        inner.boxes.push(b);
        inner.version += 1;
        Ok(())
    }

    /// Moves a box to a new centre (refused like [`SharedTable::drop_box`]).
    pub fn move_box(&self, robot: &Robot, name: &str, centre_m: Point3) -> Result<(), TableError> {
        let mut inner = self.lock();
        let i = inner.index_of(name)?;
        let moved = TableBox {
            centre_m,
            ..inner.boxes[i].clone()
        };
        check_box(&moved)?;
        refuse_on_arm(robot, &inner.arms, &moved)?;
        inner.boxes[i] = moved;
        inner.version += 1;
        Ok(())
    }

    /// Takes a box away.
    pub fn remove_box(&self, name: &str) -> Result<TableBox, TableError> {
        let mut inner = self.lock();
        let i = inner.index_of(name)?;
        let b = inner.boxes.remove(i);
        inner.version += 1;
        Ok(b)
    }

    /// A new id for a cell that will publish its arm here.
    pub(crate) fn register_cell(&self) -> u64 {
        let mut inner = self.lock();
        inner.next_cell += 1;
        inner.next_cell
    }

    /// A cell is gone: its arm no longer blocks drops.
    pub(crate) fn unregister_cell(&self, cell: u64) {
        self.lock().arms.retain(|(id, _)| *id != cell);
    }

    /// Publishes a cell's arm configuration; answers the table if it changed since `seen`.
    pub(crate) fn sync(
        &self,
        cell: u64,
        q: Joints,
        width_m: f64,
        seen: u64,
    ) -> Option<(u64, Vec<TableBox>)> {
        let mut inner = self.lock();
        let pose = ArmPose { q, width_m };
        match inner.arms.iter_mut().find(|(id, _)| *id == cell) {
            Some((_, p)) => *p = pose,
            None => inner.arms.push((cell, pose)),
        }
        (inner.version != seen).then(|| (inner.version, inner.boxes.clone()))
    }
}

fn check_box(b: &TableBox) -> Result<(), TableError> {
    let reject = |reason: &str| TableError::Rejected {
        name: b.name.clone(),
        reason: reason.to_owned(),
    };
    if !b.size_m.iter().all(|x| x.is_finite() && *x > 0.0) {
        return Err(reject("the edge lengths must be positive finite numbers"));
    }
    if !b.centre_m.iter().all(|x| x.is_finite()) {
        return Err(reject("the centre must be finite"));
    }
    Ok(())
}

fn refuse_on_arm(robot: &Robot, arms: &[(u64, ArmPose)], b: &TableBox) -> Result<(), TableError> {
    let geometry = Geometry::Box { size_m: b.size_m };
    let world_from_box = b.world_from_object();
    if arms
        .iter()
        .any(|(_, arm)| overlaps_arm(robot, &arm.q, arm.width_m, &geometry, &world_from_box))
    {
        return Err(TableError::Rejected {
            name: b.name.clone(),
            reason: "it would land on the arm".to_owned(),
        });
    }
    Ok(())
}

/// Whether a body (`geometry` at `world_from_object`) intersects any link of the arm at `q`.
pub(crate) fn overlaps_arm(
    robot: &Robot,
    q: &Joints,
    width_m: f64,
    geometry: &Geometry,
    world_from_object: &Iso3,
) -> bool {
    let (object_from_parry, shape) = geometry.to_parry();
    let pose = world_from_object * object_from_parry;
    robot.placed_shapes(q, width_m).iter().any(|s| {
        let (shape_from_parry, p) = s.shape.to_parry();
        query::intersection_test(
            &(s.world_from_shape * shape_from_parry),
            p.as_ref(),
            &pose,
            shape.as_ref(),
        )
        .unwrap_or(true)
    })
}
