//! Frames: the static factual knowledge (classes with inherited attributes and positions,
//! instances, part-of), built by the caller from its world model.

use std::collections::BTreeMap;

/// A constant attribute value in the frame model.
#[derive(Clone, Debug, PartialEq)]
pub enum AttrValue {
    /// An integer.
    Int(i64),
    /// A number.
    Float(f64),
    /// A symbol.
    Symbol(String),
}

impl From<i64> for AttrValue {
    fn from(v: i64) -> Self {
        AttrValue::Int(v)
    }
}

impl From<f64> for AttrValue {
    fn from(v: f64) -> Self {
        AttrValue::Float(v)
    }
}

impl From<&str> for AttrValue {
    fn from(v: &str) -> Self {
        AttrValue::Symbol(v.to_string())
    }
}

/// A class frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Class {
    /// Class name.
    pub name: String,
    /// Parent class, if any.
    pub parent: Option<String>,
    /// Attributes declared on this class (not inherited ones).
    pub attributes: BTreeMap<String, AttrValue>,
    /// Position names declared on this class (symbolic; geometry lives elsewhere).
    pub positions: Vec<String>,
}

/// An instance frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Instance {
    /// Instance name.
    pub name: String,
    /// Its class.
    pub class: String,
    /// Attributes overriding inherited ones.
    pub attributes: BTreeMap<String, AttrValue>,
    /// The object this one is part of.
    pub part_of: Option<String>,
}

/// Errors of the frame builder.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FrameError {
    /// A class or instance name is used twice.
    #[error("`{0}` is defined twice")]
    Duplicate(String),
    /// A parent class does not exist.
    #[error("class `{class}` names unknown parent `{parent}`")]
    UnknownParent {
        /// The class.
        class: String,
        /// The missing parent.
        parent: String,
    },
    /// An instance names a class that does not exist.
    #[error("instance `{instance}` names unknown class `{class}`")]
    UnknownClass {
        /// The instance.
        instance: String,
        /// The missing class.
        class: String,
    },
    /// `part_of` names an unknown instance.
    #[error("instance `{instance}` is part of unknown object `{whole}`")]
    UnknownWhole {
        /// The instance.
        instance: String,
        /// The missing whole.
        whole: String,
    },
}

/// The frame model: classes and instances. Static facts only; dynamic facts (state, positions
/// reached, interconnections changed by handling) live in the engine's working memory.
///
/// Classes must be added parent-first, and instances after their class, so the hierarchy is
/// acyclic by construction.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Frames {
    classes: BTreeMap<String, Class>,
    instances: BTreeMap<String, Instance>,
    /// Insertion order of instances, so that facts are asserted deterministically.
    order: Vec<String>,
}

impl Frames {
    /// An empty frame model.
    pub fn new() -> Frames {
        Frames::default()
    }

    /// Adds a class. `parent` must already exist.
    pub fn add_class(
        &mut self,
        name: &str,
        parent: Option<&str>,
        attributes: &[(&str, AttrValue)],
        positions: &[&str],
    ) -> Result<&mut Frames, FrameError> {
        if self.classes.contains_key(name) || self.instances.contains_key(name) {
            return Err(FrameError::Duplicate(name.to_string()));
        }
        if let Some(p) = parent
            && !self.classes.contains_key(p)
        {
            return Err(FrameError::UnknownParent {
                class: name.to_string(),
                parent: p.to_string(),
            });
        }
        self.classes.insert(
            name.to_string(),
            Class {
                name: name.to_string(),
                parent: parent.map(str::to_string),
                attributes: attributes
                    .iter()
                    .map(|(k, v)| (k.to_string(), v.clone()))
                    .collect(),
                positions: positions.iter().map(|p| p.to_string()).collect(),
            },
        );
        Ok(self)
    }

    /// Adds an instance of an existing class. `part_of`, if given, must already exist.
    pub fn add_instance(
        &mut self,
        name: &str,
        class: &str,
        attributes: &[(&str, AttrValue)],
        part_of: Option<&str>,
    ) -> Result<&mut Frames, FrameError> {
        if self.classes.contains_key(name) || self.instances.contains_key(name) {
            return Err(FrameError::Duplicate(name.to_string()));
        }
        if !self.classes.contains_key(class) {
            return Err(FrameError::UnknownClass {
                instance: name.to_string(),
                class: class.to_string(),
            });
        }
        if let Some(w) = part_of
            && !self.instances.contains_key(w)
        {
            return Err(FrameError::UnknownWhole {
                instance: name.to_string(),
                whole: w.to_string(),
            });
        }
        self.instances.insert(
            name.to_string(),
            Instance {
                name: name.to_string(),
                class: class.to_string(),
                attributes: attributes
                    .iter()
                    .map(|(k, v)| (k.to_string(), v.clone()))
                    .collect(),
                part_of: part_of.map(str::to_string),
            },
        );
        self.order.push(name.to_string());
        Ok(self)
    }

    /// The class chain of a class, from the class itself up to the root.
    pub fn ancestors<'a>(&'a self, class: &'a str) -> impl Iterator<Item = &'a str> + 'a {
        let mut next = self.classes.get(class).map(|c| c.name.as_str());
        std::iter::from_fn(move || {
            let cur = next?;
            next = self.classes.get(cur).and_then(|c| c.parent.as_deref());
            Some(cur)
        })
    }

    /// True if `class` is `ancestor` or inherits from it.
    pub fn is_subclass(&self, class: &str, ancestor: &str) -> bool {
        self.ancestors(class).any(|c| c == ancestor)
    }

    /// True if a class of that name exists.
    pub fn has_class(&self, class: &str) -> bool {
        self.classes.contains_key(class)
    }

    /// An attribute of an instance, looked up on the instance and then up its class chain.
    pub fn attribute(&self, instance: &str, attribute: &str) -> Option<&AttrValue> {
        let inst = self.instances.get(instance)?;
        if let Some(v) = inst.attributes.get(attribute) {
            return Some(v);
        }
        self.ancestors(&inst.class).find_map(|c| {
            self.classes
                .get(c)
                .and_then(|c| c.attributes.get(attribute))
        })
    }

    /// All attributes of an instance with inheritance applied, sorted by name.
    pub fn attributes(&self, instance: &str) -> BTreeMap<String, AttrValue> {
        let mut out = BTreeMap::new();
        let Some(inst) = self.instances.get(instance) else {
            return out;
        };
        let chain: Vec<&str> = self.ancestors(&inst.class).collect();
        for c in chain.iter().rev() {
            if let Some(c) = self.classes.get(*c) {
                out.extend(c.attributes.iter().map(|(k, v)| (k.clone(), v.clone())));
            }
        }
        out.extend(inst.attributes.iter().map(|(k, v)| (k.clone(), v.clone())));
        out
    }

    /// Position names of an instance, inherited along its class chain (root first, no duplicates).
    pub fn positions(&self, instance: &str) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        let Some(inst) = self.instances.get(instance) else {
            return out;
        };
        let chain: Vec<&str> = self.ancestors(&inst.class).collect();
        for c in chain.iter().rev() {
            if let Some(c) = self.classes.get(*c) {
                for p in &c.positions {
                    if !out.contains(p) {
                        out.push(p.clone());
                    }
                }
            }
        }
        out
    }

    /// The instance of that name.
    pub fn instance(&self, name: &str) -> Option<&Instance> {
        self.instances.get(name)
    }

    /// Instances in insertion order.
    pub fn instances(&self) -> impl Iterator<Item = &Instance> {
        self.order.iter().filter_map(|n| self.instances.get(n))
    }

    /// Classes sorted by name.
    pub fn classes(&self) -> impl Iterator<Item = &Class> {
        self.classes.values()
    }
}
