//! The world model as the rule engine sees it: frames (classes, instances, part-of) and the
//! symbolic state as facts.

use wismo_knowledge::{AttrValue, FrameError, Frames, Value as KValue};
use wismo_robot::{Value, World};

/// A world value as a frame attribute: integral numbers become integers so that rules may
/// compare them with integer literals; truth values become the symbols `true` / `false`.
pub fn attr_value(v: &Value) -> AttrValue {
    match v {
        Value::Symbol(s) => AttrValue::Symbol(s.clone()),
        Value::Bool(b) => AttrValue::Symbol(if *b { "true" } else { "false" }.to_owned()),
        Value::Number(n) if n.fract() == 0.0 && n.abs() < 1e15 => AttrValue::Int(*n as i64),
        Value::Number(n) => AttrValue::Float(*n),
    }
}

/// The frame model of a world: its class hierarchy with the classes' own attributes and
/// position names, and every object as an instance with its own attributes and part-of link.
pub fn frames_from_world(world: &World) -> Result<Frames, FrameError> {
    let mut frames = Frames::new();
    for c in world.classes() {
        let attrs: Vec<(&str, AttrValue)> = c
            .attributes
            .iter()
            .map(|(k, v)| (k.as_str(), attr_value(v)))
            .collect();
        let positions: Vec<&str> = c.positions.keys().map(String::as_str).collect();
        frames.add_class(&c.name, c.parent.as_deref(), &attrs, &positions)?;
    }
    for o in world.objects() {
        let attrs: Vec<(&str, AttrValue)> = o
            .attributes
            .iter()
            .map(|(k, v)| (k.as_str(), attr_value(v)))
            .collect();
        frames.add_instance(&o.name, &o.class, &attrs, o.part_of.as_deref())?;
    }
    Ok(frames)
}

/// A world value as an engine value (symbols interned in the engine).
pub fn engine_value(engine: &mut wismo_knowledge::Engine, v: &Value) -> KValue {
    match attr_value(v) {
        AttrValue::Symbol(s) => engine.sym(&s),
        AttrValue::Int(i) => KValue::Int(i),
        AttrValue::Float(f) => KValue::Float(f),
    }
}
