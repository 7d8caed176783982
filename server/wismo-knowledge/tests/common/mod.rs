//! Shared setup of the engine tests: the small class hierarchy their rules test against.
#![allow(clippy::unwrap_used)]

use wismo_knowledge::Frames;

/// The classes object > part > probe and object > container, with one instance of each
/// `(name, class)` given.
pub fn frames_with(instances: &[(&str, &str)]) -> Frames {
    let mut f = Frames::new();
    f.add_class("object", None, &[], &[]).unwrap();
    f.add_class("part", Some("object"), &[], &[]).unwrap();
    f.add_class("probe", Some("part"), &[], &[]).unwrap();
    f.add_class("container", Some("object"), &[], &[]).unwrap();
    for (name, class) in instances {
        f.add_instance(name, class, &[], None).unwrap();
    }
    f
}
