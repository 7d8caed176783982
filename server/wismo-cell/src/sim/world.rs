//! The actual cell's unmodelled boxes: those users drop, move and remove (from the workbench
//! or REST, through a [`SharedTable`] or directly), and changes scheduled for a simulated
//! time. Only the radar reports them to the planner.

use wismo_robot::{Geometry, Iso3, Point3, Vec3};

use super::{Body, SimController};
use crate::config::CellError;
use crate::table::{SharedTable, overlaps_arm};

/// A change users make to the actual cell: boxes dropped, moved and removed (the radar, not the
/// planner, then sees them).
#[derive(Clone, Debug, PartialEq)]
pub enum ObstacleChange {
    /// A box appears, axis-aligned, centred at `centre_m`.
    Drop {
        /// Its name.
        name: String,
        /// Edge lengths, metres.
        size_m: Vec3,
        /// Centre, world frame, metres.
        centre_m: Point3,
    },
    /// A dropped box is put elsewhere.
    Move {
        /// Its name.
        name: String,
        /// New centre, world frame, metres.
        centre_m: Point3,
    },
    /// A dropped box is taken away.
    Remove {
        /// Its name.
        name: String,
    },
}

/// A cell's link to a [`SharedTable`].
pub(super) struct Attached {
    pub(super) table: SharedTable,
    pub(super) id: u64,
    /// The table version the cell's bodies reflect.
    seen: u64,
    /// The names of the boxes that came from the table.
    names: Vec<String>,
}

impl SimController {
    /// Drops a box into the actual cell now (axis-aligned, centred at `centre_m`). Only the
    /// radar reports it to the planner. Refused if the name is taken, the size is not positive
    /// or the box would land on the arm.
    pub fn drop_obstacle(
        &mut self,
        name: &str,
        size_m: Vec3,
        centre_m: Point3,
    ) -> Result<(), CellError> {
        let bad = |reason: &str| CellError::BadObstacle {
            name: name.to_owned(),
            reason: reason.to_owned(),
        };
        if !size_m.iter().all(|x| x.is_finite() && *x > 0.0) {
            return Err(bad("sizes must be positive finite numbers"));
        }
        if !centre_m.iter().all(|x| x.is_finite()) {
            return Err(bad("the centre must be finite"));
        }
        let body = user_box(name, size_m, centre_m);
        if self.arm_overlaps(&body) {
            return Err(bad("it would land on the arm"));
        }
        self.apply(ObstacleChange::Drop {
            name: name.to_owned(),
            size_m,
            centre_m,
        })
    }

    /// Puts a dropped box elsewhere now; refused if unknown or if it would land on the arm.
    pub fn move_obstacle(&mut self, name: &str, centre_m: Point3) -> Result<(), CellError> {
        let Some(b) = self.user.iter().find(|b| b.name == name) else {
            return Err(CellError::UnknownObject(name.to_owned()));
        };
        let Geometry::Box { size_m } = b.geometry else {
            return Err(CellError::UnknownObject(name.to_owned()));
        };
        if !centre_m.iter().all(|x| x.is_finite()) {
            return Err(CellError::BadObstacle {
                name: name.to_owned(),
                reason: "the centre must be finite".into(),
            });
        }
        if self.arm_overlaps(&user_box(name, size_m, centre_m)) {
            return Err(CellError::BadObstacle {
                name: name.to_owned(),
                reason: "it would land on the arm".into(),
            });
        }
        self.apply(ObstacleChange::Move {
            name: name.to_owned(),
            centre_m,
        })
    }

    /// Takes a dropped box away now; refused if unknown.
    pub fn remove_obstacle(&mut self, name: &str) -> Result<(), CellError> {
        self.apply(ObstacleChange::Remove {
            name: name.to_owned(),
        })
    }

    /// The boxes users dropped: name, edge lengths and centre.
    pub fn dropped_obstacles(&self) -> impl Iterator<Item = (&str, Vec3, Point3)> {
        self.user.iter().filter_map(|b| match b.geometry {
            Geometry::Box { size_m } => Some((
                b.name.as_str(),
                size_m,
                b.world_from_object * Point3::new(0.0, 0.0, size_m.z * 0.5),
            )),
            Geometry::Cylinder { .. } => None,
        })
    }

    /// Schedules a change for simulated time `at_s` (applied at the first 10 ms step of a motion,
    /// or the start of an action, at or after it). For scripted scenarios and tests; the arm
    /// check of [`SimController::drop_obstacle`] is not made.
    pub fn schedule(&mut self, at_s: f64, change: ObstacleChange) {
        let i = self.scheduled.partition_point(|(t, _)| *t <= at_s);
        self.scheduled.insert(i, (at_s, change));
    }

    fn apply(&mut self, change: ObstacleChange) -> Result<(), CellError> {
        match change {
            ObstacleChange::Drop {
                name,
                size_m,
                centre_m,
            } => {
                if self.bodies.iter().chain(&self.user).any(|b| b.name == name) {
                    return Err(CellError::Duplicate(name));
                }
                self.user.push(user_box(&name, size_m, centre_m));
            }
            ObstacleChange::Move { name, centre_m } => {
                let b = self
                    .user
                    .iter_mut()
                    .find(|b| b.name == name)
                    .ok_or_else(|| CellError::UnknownObject(name.clone()))?;
                let h = b.geometry.height_m();
                b.world_from_object =
                    Iso3::translation(centre_m.x, centre_m.y, centre_m.z - 0.5 * h);
            }
            ObstacleChange::Remove { name } => {
                let i = self
                    .user
                    .iter()
                    .position(|b| b.name == name)
                    .ok_or_else(|| CellError::UnknownObject(name.clone()))?;
                self.user.remove(i);
            }
        }
        Ok(())
    }

    fn arm_overlaps(&self, body: &Body) -> bool {
        overlaps_arm(
            &self.robot,
            &self.q,
            self.width_m,
            &body.geometry,
            &body.world_from_object,
        )
    }

    /// Attaches the cell to a shared table: from now on its unmodelled boxes are the table's,
    /// brought up to date at the start of every action and every control step of a motion, and
    /// the cell publishes its arm there so that no box is put down on it.
    pub fn attach_table(&mut self, table: SharedTable) {
        if let Some(old) = self.table.take() {
            old.table.unregister_cell(old.id);
        }
        let id = table.register_cell();
        self.table = Some(Attached {
            table,
            id,
            seen: u64::MAX,
            names: Vec::new(),
        });
        self.sync_table();
    }

    /// Brings the boxes that came from the table up to date with it, and publishes the arm.
    fn sync_table(&mut self) {
        let Some(a) = self.table.as_mut() else {
            return;
        };
        let Some((version, boxes)) = a.table.sync(a.id, self.q, self.width_m, a.seen) else {
            return;
        };
        a.seen = version;
        let gone: Vec<String> = a
            .names
            .iter()
            .filter(|n| !boxes.iter().any(|b| &b.name == *n))
            .cloned()
            .collect();
        self.user.retain(|b| !gone.contains(&b.name) || b.modelled);
        for b in &boxes {
            let body = user_box(&b.name, b.size_m, b.centre_m);
            match self.user.iter_mut().find(|u| u.name == b.name) {
                Some(u) => *u = body,
                // A name the cell already has (a modelled body) is not the table's to change.
                None if self.bodies.iter().any(|x| x.name == b.name) => {}
                None => self.user.push(body),
            }
        }
        a.names = boxes.into_iter().map(|b| b.name).collect();
    }

    /// Applies the scheduled changes that are due, and the table's.
    pub(super) fn apply_due(&mut self) {
        self.sync_table();
        while self
            .scheduled
            .first()
            .is_some_and(|(t, _)| *t <= self.time_s + 1e-9)
        {
            let (_, change) = self.scheduled.remove(0);
            // A scripted change that does not apply (unknown name) changes nothing.
            let _ = self.apply(change);
        }
    }
}

/// A dropped box as a body: axis-aligned, its frame at the bottom face's centre.
fn user_box(name: &str, size_m: Vec3, centre_m: Point3) -> Body {
    Body::unmodelled_box(
        name.to_owned(),
        Iso3::translation(centre_m.x, centre_m.y, centre_m.z - 0.5 * size_m.z),
        size_m,
    )
}
