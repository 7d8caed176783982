//! Containers that fill up, as the S&P level sees them: which objects a container holds
//! (the objects whose `location` it is, the held one excepted), which of its places each
//! stands in, the place the next object goes to, and the refusal of an operation that would
//! put an object into a full container — in the plan check when the plan and the initial state
//! tell, and at run time before the operation moves anything otherwise.
//!
//! `contents` in the symbolic state is the rules' count (the update rules in
//! `rules/handling/` keep it); a container is full when either the count or the objects it is
//! known to hold fill its places.

use std::collections::BTreeMap;

use wismo_robot::{Container, Iso3, World};

use wismo_knowledge::{Operator, Role, Want};

/// An operation refused because its target container has no free place.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{}", self.text())]
pub struct ContainerFull {
    /// The container.
    pub container: String,
    /// Its capacity.
    pub capacity: usize,
    /// Why it has fewer places than its capacity, if it has.
    pub fewer_places: Option<String>,
    /// The objects it holds, sorted.
    pub holds: Vec<String>,
    /// Its `contents` count, where that says more than the objects named.
    pub contents: usize,
    /// The object that was to go in.
    pub object: String,
}

impl ContainerFull {
    fn text(&self) -> String {
        let places = match &self.fewer_places {
            Some(why) => format!("capacity {}, but {why}", self.capacity),
            None => format!("capacity {}", self.capacity),
        };
        let mut holds = if self.holds.is_empty() {
            String::from("nothing the model names")
        } else {
            self.holds.join(", ")
        };
        if self.contents > self.holds.len() {
            holds = format!(
                "{holds} (its contents count is {}: {} more than named)",
                self.contents,
                self.contents - self.holds.len()
            );
        }
        format!(
            "`{}` is full ({places}; it holds {holds}): no place for `{}`",
            self.container, self.object
        )
    }
}

/// Whether the operator's goal puts its gripped object into its target (`?g.location == ?t`).
pub(crate) fn puts_into_target(op: &Operator) -> bool {
    op.goal.iter().any(|g| {
        g.subject == Role::Gripped
            && g.attribute == "location"
            && g.value == Want::Object(Role::Target)
    })
}

/// Whether the operator's goal leaves its gripped object in the gripper.
pub(crate) fn takes_gripped(op: &Operator) -> bool {
    op.goal.iter().any(|g| {
        g.subject == Role::Subject("gripper".into())
            && g.attribute == "holding"
            && g.value == Want::Object(Role::Gripped)
    })
}

/// Where the model has the objects: what containers hold and which of their places.
pub(crate) struct Fill<'a> {
    world: &'a World,
    /// Each object's location, the held object left out.
    locations: BTreeMap<String, String>,
    /// The `contents` counts of the symbolic state.
    contents: BTreeMap<String, usize>,
    /// Object poses the S&P level has tracked (objects handling has moved).
    poses: &'a BTreeMap<String, Iso3>,
}

impl<'a> Fill<'a> {
    /// A view of the model: `location_of` / `contents_of` read the symbolic state, `held` is
    /// the object in the gripper.
    pub(crate) fn new(
        world: &'a World,
        location_of: impl Fn(&str) -> Option<String>,
        contents_of: impl Fn(&str) -> Option<usize>,
        held: Option<&str>,
        poses: &'a BTreeMap<String, Iso3>,
    ) -> Fill<'a> {
        let locations = world
            .objects()
            .iter()
            .filter(|o| Some(o.name.as_str()) != held)
            .filter_map(|o| location_of(&o.name).map(|l| (o.name.clone(), l)))
            .collect();
        let contents = world
            .objects()
            .iter()
            .filter_map(|o| contents_of(&o.name).map(|n| (o.name.clone(), n)))
            .collect();
        Fill {
            world,
            locations,
            contents,
            poses,
        }
    }

    fn pose_of(&self, name: &str) -> Option<Iso3> {
        self.poses.get(name).copied()
    }

    /// Records that `object` now stands in `container`.
    pub(crate) fn put(&mut self, object: &str, container: &str) {
        self.locations
            .insert(object.to_owned(), container.to_owned());
    }

    /// Records that `object` is in the gripper (in no container).
    pub(crate) fn take(&mut self, object: &str) {
        self.locations.remove(object);
    }

    /// The objects `container` holds, sorted.
    pub(crate) fn holds(&self, container: &str) -> Vec<String> {
        self.locations
            .iter()
            .filter(|(_, l)| *l == container)
            .map(|(o, _)| o.clone())
            .collect()
    }

    /// The place of each object the container holds (from 0): objects and places paired
    /// nearest first, an object's point being where the tool grips it.
    fn assignment(&self, c: &Container) -> BTreeMap<String, usize> {
        let holds = self.holds(&c.name);
        let pose_of = |n: &str| self.pose_of(n);
        let places: Vec<Option<Iso3>> = (0..c.places())
            .map(|k| {
                self.world
                    .resolve_slot_with(&c.name, "place", k, pose_of)
                    .ok()
            })
            .collect();
        let mut pairs: Vec<(f64, &str, usize)> = Vec::new();
        for o in &holds {
            let point = self
                .world
                .resolve_with(o, "grip", pose_of)
                .ok()
                .or_else(|| self.pose_of(o))
                .or_else(|| self.world.object(o).map(|m| m.world_from_object));
            for (k, place) in places.iter().enumerate() {
                if let (Some(p), Some(q)) = (point, place) {
                    let d = (p.translation.vector - q.translation.vector).norm();
                    pairs.push((d, o, k));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(b.1)).then(a.2.cmp(&b.2)));
        let mut out = BTreeMap::new();
        let mut taken = vec![false; places.len()];
        for (_, o, k) in pairs {
            if !out.contains_key(o) && !taken[k] {
                taken[k] = true;
                out.insert(o.to_owned(), k);
            }
        }
        out
    }

    /// Checks that `object` can go into `container`: it is in it already, or the container
    /// has a free place (by the objects it holds and by its `contents` count).
    pub(crate) fn room(&self, container: &str, object: &str) -> Result<(), ContainerFull> {
        let Some(c) = self.world.container(container) else {
            return Ok(());
        };
        let holds = self.holds(container);
        if holds.iter().any(|o| o == object) {
            return Ok(());
        }
        let contents = self.contents.get(container).copied().unwrap_or(0);
        if holds.len().max(contents) < c.places() {
            return Ok(());
        }
        Err(ContainerFull {
            container: container.to_owned(),
            capacity: c.capacity,
            fewer_places: c.fewer_places_reason(),
            holds,
            contents,
            object: object.to_owned(),
        })
    }

    /// The tool pose of a container's `place` or `pre` for the operation's gripped object:
    /// the place it stands in when the container holds it, else the first free place; a
    /// `place` in a full container is the refusal. `None` when the position does not follow
    /// places (not a container, another position, a full container's `pre`, or a container
    /// without slots or a stack, whose one `place` is the declared one).
    pub(crate) fn resolve(
        &self,
        container: &str,
        position: &str,
        gripped: &str,
    ) -> Option<Result<Iso3, String>> {
        if position != "place" && position != "pre" {
            return None;
        }
        let c = self.world.container(container)?;
        if c.layout.is_none() {
            // One place: only a full container changes anything.
            return match self.room(container, gripped) {
                Err(full) if position == "place" => Some(Err(full.to_string())),
                _ => None,
            };
        }
        let assigned = self.assignment(&c);
        let slot = match assigned.get(gripped) {
            Some(k) => *k,
            None => {
                if let Err(full) = self.room(container, gripped) {
                    // A full container's approach position is still a place to move to.
                    return (position == "place").then(|| Err(full.to_string()));
                }
                let free = (0..c.places()).find(|k| !assigned.values().any(|v| v == k));
                match free {
                    Some(k) => k,
                    None => {
                        return Some(Err(format!(
                            "`{container}` has no free place that resolves for `{gripped}`"
                        )));
                    }
                }
            }
        };
        let pose_of = |n: &str| self.pose_of(n);
        Some(
            self.world
                .resolve_slot_with(container, position, slot, pose_of)
                .map_err(|e| e.to_string()),
        )
    }
}
