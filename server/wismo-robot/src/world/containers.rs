//! Containers that fill up: a container's capacity and the places where the objects it holds
//! stand, declared per class or per object and inherited like positions.
//!
//! A container is an object with a `capacity` attribute or a declared layout of places:
//! `slots` (a list of typed positions, usually relative to the container, in the order they
//! are filled) or `stack_offset_m` (each further object one offset from the one before,
//! starting at the container's `place`, in the container's frame). The container's `place`
//! position is the first place; its other positions keep their relation to the place they
//! serve (the pre-position above slot 2 is where `pre` is above `place`, moved with the slot).
//! A container that declares neither has one place, its `place` position.

use std::collections::BTreeSet;

use super::{
    Iso3, MAX_LENGTH_M, Object, PositionFile, PositionKind, PositionSpec, Problem, Value, Vec3,
    World, WorldError, is_length, lengths3, position,
};

/// The most objects a container may be declared to hold (a bound that keeps stacks and
/// plan checks finite, far above any work cell's needs).
pub const MAX_CAPACITY: usize = 10_000;

/// How a container's places are laid out.
#[derive(Clone, Debug, PartialEq)]
pub enum Layout {
    /// Declared places, in the order they are filled: each a typed position where the tool
    /// point is when an object is set down there (like the container's `place`).
    Slots(Vec<PositionSpec>),
    /// A stack: place `k` (from 0) is the container's `place` moved by `k × offset_m` in the
    /// container's frame.
    Stack {
        /// The step from one place to the next, metres, in the container's frame.
        offset_m: Vec3,
    },
}

/// A container as its classes and itself declare it, inheritance resolved.
#[derive(Clone, Debug, PartialEq)]
pub struct Container {
    /// The object.
    pub name: String,
    /// How many objects it may hold (its `capacity`; without one, its number of slots).
    pub capacity: usize,
    /// The class or object that declared the capacity, `None` when it is the slot count.
    pub capacity_from: Option<String>,
    /// Its places; `None` when it declares neither slots nor a stack (one place: `place`).
    pub layout: Option<Layout>,
    /// The class or object that declared the layout.
    pub layout_from: Option<String>,
}

impl Container {
    /// How many objects it can take: its capacity, bounded by the places it has.
    pub fn places(&self) -> usize {
        match &self.layout {
            None => self.capacity.min(1),
            Some(Layout::Slots(slots)) => self.capacity.min(slots.len()),
            Some(Layout::Stack { .. }) => self.capacity,
        }
    }

    /// Why it has fewer places than its capacity, if it has (for messages).
    pub fn fewer_places_reason(&self) -> Option<String> {
        (self.places() < self.capacity).then(|| match &self.layout {
            None => "only one place: it declares no `slots` or `stack_offset_m`".to_owned(),
            _ => format!("only {} places", self.places()),
        })
    }
}

/// The capacity an attribute value gives, if it is a whole number in range.
fn capacity_value(v: &Value) -> Option<usize> {
    match v {
        Value::Number(n) if n.fract() == 0.0 && *n >= 0.0 && *n <= MAX_CAPACITY as f64 => {
            Some(*n as usize)
        }
        _ => None,
    }
}

/// Converts the file's `slots` / `stack_offset_m` of a class or object (at JSON path `at`).
pub(super) fn layout(
    slots: Option<Vec<PositionFile>>,
    stack_offset_m: Option<[f64; 3]>,
    defined_by: &str,
    at: &str,
    object_names: &BTreeSet<String>,
    problems: &mut Vec<Problem>,
) -> Option<Layout> {
    let mut push = |json_path: String, reason: String| problems.push(Problem { json_path, reason });
    if slots.is_some() && stack_offset_m.is_some() {
        push(
            at.to_owned(),
            "declare either `slots` or `stack_offset_m`, not both".into(),
        );
    }
    if let Some(slots) = slots {
        let mut specs = Vec::with_capacity(slots.len());
        let mut local = Vec::new();
        for (k, p) in slots.into_iter().enumerate() {
            let path = format!("{at}.slots[{k}]");
            match &p {
                PositionFile::Relative { object, .. }
                    if !object_names.contains(object.as_str()) =>
                {
                    push(
                        format!("{path}.object"),
                        format!("unknown object `{object}`"),
                    );
                }
                PositionFile::ToolCorrection { .. } => push(
                    format!("{path}.type"),
                    "a slot is a place to set an object down, not a tool correction".into(),
                ),
                _ => {}
            }
            specs.push(position(p, defined_by, &path, &mut local));
        }
        problems.extend(local);
        return Some(Layout::Slots(specs));
    }
    let offset = stack_offset_m?;
    let v = Vec3::new(offset[0], offset[1], offset[2]);
    if !lengths3(&offset) {
        push(
            format!("{at}.stack_offset_m"),
            format!("the stacking offset must be finite numbers within ±{MAX_LENGTH_M} m"),
        );
    } else if v.norm() < 1e-6 {
        push(
            format!("{at}.stack_offset_m"),
            "the stacking offset must not be zero: every object would go to the same place".into(),
        );
    }
    Some(Layout::Stack { offset_m: v })
}

impl World {
    /// The container `object` is, if it is one: it has a `capacity` or declares (or inherits)
    /// `slots` or `stack_offset_m`.
    pub fn container(&self, object: &str) -> Option<Container> {
        let o = self.object(object)?;
        let chain = self.ancestors(&o.class);
        let classes = chain.iter().filter_map(|c| self.class(c));
        let capacity = o
            .attributes
            .get("capacity")
            .map(|v| (v, o.name.clone()))
            .or_else(|| {
                classes
                    .clone()
                    .find_map(|c| c.attributes.get("capacity").map(|v| (v, c.name.clone())))
            });
        let layout = o.layout.as_ref().map(|l| (l, o.name.clone())).or_else(|| {
            classes
                .clone()
                .find_map(|c| c.layout.as_ref().map(|l| (l, c.name.clone())))
        });
        if capacity.is_none() && layout.is_none() {
            return None;
        }
        let (capacity, capacity_from) = match (capacity, &layout) {
            (Some((v, from)), _) => (capacity_value(v).unwrap_or(0), Some(from)),
            (None, Some((Layout::Slots(s), _))) => (s.len(), None),
            (None, _) => (0, None),
        };
        let (layout, layout_from) = match layout {
            Some((l, from)) => (Some(l.clone()), Some(from)),
            None => (None, None),
        };
        Some(Container {
            name: o.name.clone(),
            capacity,
            capacity_from,
            layout,
            layout_from,
        })
    }

    /// Resolves `position` of a container for its place number `slot` (from 0): `place` is
    /// the slot itself, any other position (`pre`) keeps its relation to `place`, moved with
    /// the slot. `pose_of` gives tracked object poses as in [`World::resolve_with`].
    pub fn resolve_slot_with(
        &self,
        object: &str,
        position: &str,
        slot: usize,
        pose_of: impl Fn(&str) -> Option<Iso3>,
    ) -> Result<Iso3, WorldError> {
        let fail = |reason: String| WorldError::one(&self.file, "", reason);
        let c = self
            .container(object)
            .ok_or_else(|| fail(format!("`{object}` is not a container")))?;
        if slot >= c.places() {
            return Err(fail(format!(
                "`{object}` has {} places; there is no place {}",
                c.places(),
                slot + 1
            )));
        }
        let Some(layout) = &c.layout else {
            // One place: every position is the declared one.
            return self.resolve_with(object, position, &pose_of);
        };
        let place = self.resolve_with(object, "place", &pose_of)?;
        let slot_place = match layout {
            Layout::Slots(specs) => self.resolve_spec(
                object,
                &format!("slot {}", slot + 1),
                &specs[slot],
                &pose_of,
            )?,
            Layout::Stack { offset_m } => {
                let modelled = self.object(object).map(|o| o.world_from_object);
                let anchor = pose_of(object).or(modelled).unwrap_or_else(Iso3::identity);
                let shift = anchor.rotation * (offset_m * slot as f64);
                Iso3::from_parts((place.translation.vector + shift).into(), place.rotation)
            }
        };
        if position == "place" {
            return Ok(slot_place);
        }
        let other = self.resolve_with(object, position, &pose_of)?;
        Ok(slot_place * place.inverse() * other)
    }

    /// [`World::resolve_slot_with`] with the modelled poses.
    pub fn resolve_slot(
        &self,
        object: &str,
        position: &str,
        slot: usize,
    ) -> Result<Iso3, WorldError> {
        self.resolve_slot_with(object, position, slot, |_| None)
    }
}

/// "1 object", "2 objects".
fn count(n: usize) -> String {
    if n == 1 {
        "1 object".to_owned()
    } else {
        format!("{n} objects")
    }
}

/// The JSON path of the declaration of `from` (a class or an object) with `field` appended.
pub(super) fn path_of(world: &World, from: &str, field: &str) -> String {
    if let Some(i) = world.objects.iter().position(|o| o.name == from) {
        format!("objects[{i}]{field}")
    } else if let Some(i) = world.classes.iter().position(|c| c.name == from) {
        format!("classes[{i}]{field}")
    } else {
        String::new()
    }
}

/// Adds a problem unless it is there already (an inherited declaration is reported once).
pub(super) fn add(found: &mut Vec<Problem>, json_path: String, reason: String) {
    let p = Problem { json_path, reason };
    if !found.contains(&p) {
        found.push(p);
    }
}

/// Checks every container of an assembled world — capacities, slot counts, that every place
/// resolves, and the initial contents — and completes the initial state with each
/// container's `contents` (the number of objects it holds) where the file leaves it out.
pub(super) fn check(world: &mut World, problems: &mut Vec<Problem>) {
    let mut found = capacities(world);
    if found.is_empty() {
        found = layouts(world);
    }
    if found.is_empty() {
        found = contents(world);
    }
    problems.extend(found);
}

/// Every declared `capacity` is a whole number in range.
fn capacities(world: &World) -> Vec<Problem> {
    let mut found = Vec::new();
    let bad =
        |v: &Value| format!("capacity must be a whole number from 0 to {MAX_CAPACITY}, found {v}");
    for (i, c) in world.classes.iter().enumerate() {
        if let Some(v) = c.attributes.get("capacity")
            && capacity_value(v).is_none()
        {
            add(
                &mut found,
                format!("classes[{i}].attributes.capacity"),
                bad(v),
            );
        }
    }
    for (i, o) in world.objects.iter().enumerate() {
        if let Some(v) = o.attributes.get("capacity")
            && capacity_value(v).is_none()
        {
            add(
                &mut found,
                format!("objects[{i}].attributes.capacity"),
                bad(v),
            );
        }
    }
    found
}

/// The containers of the world with their index in `objects`.
fn containers(world: &World) -> Vec<(usize, Container)> {
    world
        .objects
        .iter()
        .enumerate()
        .filter_map(|(i, o)| world.container(&o.name).map(|c| (i, c)))
        .collect()
}

/// Slot counts agree with capacities, stacks have one, and every place resolves.
fn layouts(world: &World) -> Vec<Problem> {
    let mut found = Vec::new();
    for (i, c) in containers(world) {
        let o: &Object = &world.objects[i];
        // A mismatch inherited from classes is reported once, where the layout is declared.
        let own = o.layout.is_some() || o.attributes.contains_key("capacity");
        let at = |field: &str| {
            if own {
                format!("objects[{i}]{field}")
            } else {
                path_of(world, c.layout_from.as_deref().unwrap_or(&o.class), field)
            }
        };
        let from = |who: &Option<String>| who.clone().unwrap_or_default();
        match &c.layout {
            None => continue,
            Some(Layout::Slots(slots))
                if c.capacity_from.is_some() && slots.len() != c.capacity =>
            {
                let reason = format!(
                    "{} slots (declared by `{}`) but capacity {} (declared by `{}`): declare one \
                     slot per object it can hold",
                    slots.len(),
                    from(&c.layout_from),
                    c.capacity,
                    from(&c.capacity_from)
                );
                add(&mut found, at(".slots"), reason);
                continue;
            }
            Some(Layout::Stack { .. }) if c.capacity_from.is_none() => {
                let reason = format!(
                    "a stack (declared by `{}`) needs a `capacity`: it has no natural end",
                    from(&c.layout_from)
                );
                add(&mut found, at(".stack_offset_m"), reason);
                continue;
            }
            _ => {}
        }
        let positions = world.positions_of(&o.name);
        if !positions.contains_key("place") {
            let known: Vec<&str> = positions.keys().map(String::as_str).collect();
            let has = if known.is_empty() {
                "it has no positions".to_owned()
            } else {
                format!("it has: {}", known.join(", "))
            };
            let reason = format!(
                "container `{}` lays out its places from its `place` position, which it does not \
                 have ({has})",
                o.name
            );
            add(&mut found, format!("objects[{i}]"), reason);
            continue;
        }
        let field = match c.layout {
            Some(Layout::Slots(_)) => ".slots",
            _ => ".stack_offset_m",
        };
        for slot in 0..c.places() {
            for (name, spec) in &positions {
                if (name != "place" && name != "pre") || spec.kind == PositionKind::ToolCorrection {
                    continue;
                }
                let reason = match world.resolve_slot(&o.name, name, slot) {
                    Ok(pose) if pose.translation.vector.iter().all(|x| is_length(*x)) => continue,
                    Ok(_) => format!("lies beyond ±{MAX_LENGTH_M} m"),
                    Err(e) => e
                        .problems
                        .first()
                        .map(|p| p.reason.clone())
                        .unwrap_or_default(),
                };
                let reason = format!(
                    "`{name}` of place {} of `{}` does not resolve: {reason}",
                    slot + 1,
                    o.name
                );
                add(&mut found, at(field), reason);
            }
        }
    }
    found
}

/// The initial contents: named by the objects' locations (the held object is in the gripper);
/// `contents` counts them and is filled in where the file leaves it out.
fn contents(world: &mut World) -> Vec<Problem> {
    let mut found = Vec::new();
    let held = world
        .initial_state
        .get("gripper")
        .and_then(|g| g.get("holding"))
        .cloned();
    let mut missing: Vec<(String, usize)> = Vec::new();
    for (_, c) in containers(world) {
        let mut inside: Vec<&str> = world
            .initial_state
            .iter()
            .filter(|(subject, attrs)| {
                attrs.get("location") == Some(&Value::Symbol(c.name.clone()))
                    && held.as_ref() != Some(&Value::Symbol((*subject).clone()))
            })
            .map(|(subject, _)| subject.as_str())
            .collect();
        inside.sort_unstable();
        let path = format!("initial_state.{}", c.name);
        let named = if inside.is_empty() {
            String::new()
        } else {
            format!(" ({})", inside.join(", "))
        };
        if inside.len() > c.places() {
            let reason = format!(
                "`{}` holds {}{named} but has {} places",
                c.name,
                count(inside.len()),
                c.places()
            );
            add(&mut found, path.clone(), reason);
        }
        match world
            .initial_state
            .get(&c.name)
            .and_then(|a| a.get("contents"))
        {
            None => missing.push((c.name.clone(), inside.len())),
            Some(v) => match capacity_value(v) {
                Some(n) if n == inside.len() => {}
                Some(n) => {
                    let reason = format!(
                        "contents {n}, but the initial state puts {} there{named}: `contents` \
                         counts the objects whose `location` is `{}`",
                        count(inside.len()),
                        c.name
                    );
                    add(&mut found, format!("{path}.contents"), reason);
                }
                None => {
                    let reason = format!(
                        "contents must be a whole number from 0 to {MAX_CAPACITY}, found {v}"
                    );
                    add(&mut found, format!("{path}.contents"), reason);
                }
            },
        }
    }
    for (name, n) in missing {
        world
            .initial_state
            .entry(name)
            .or_default()
            .insert("contents".into(), Value::Number(n as f64));
    }
    found
}
