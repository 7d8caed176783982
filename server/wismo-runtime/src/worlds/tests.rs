//! Unit tests of the world store: names, copies, edits, undo and the history.

#![allow(clippy::unwrap_used)]

use super::*;

fn store() -> (tempfile::TempDir, WorldStore) {
    let dir = tempfile::tempdir().unwrap();
    let shipped = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../worlds");
    let store = WorldStore::new(shipped, Some(dir.path().to_path_buf()), None);
    (dir, store)
}

#[test]
fn names_are_checked() {
    for ok in ["a", "cell-2", "my_cell", "0lab"] {
        assert!(check_name(ok).is_ok(), "{ok}");
    }
    for bad in ["", "-a", "A", "a/b", "..", "a b", &"x".repeat(65)] {
        assert!(check_name(bad).is_err(), "{bad}");
    }
}

#[test]
fn a_copy_is_edited_undone_and_a_bad_edit_leaves_it_byte_identical() {
    let (_t, s) = store();
    let w = s
        .create("lab", NewWorld::CopyOf("space-lab".into()))
        .unwrap();
    assert_eq!(w.source, WorldSource::User);
    assert_eq!(w.document["robot"]["urdf"], "../robots/manutec_r3.urdf");
    let user = s.user_dir().unwrap().to_path_buf();
    assert!(user.join("robots/manutec_r3.urdf").is_file());
    let before = std::fs::read(&w.file).unwrap();
    let e = s
        .edit("lab", None, "bad", |d| {
            d["objects"][2]["class"] = Value::String("no_such_class".into());
            Ok(())
        })
        .unwrap_err();
    let WorldsError::Invalid { field, reason } = e else {
        panic!("{e}")
    };
    assert!(field.starts_with("objects[2]"), "{field}: {reason}");
    assert_eq!(std::fs::read(&w.file).unwrap(), before);
    let w2 = s
        .edit("lab", None, "describe", |d| {
            d["description"] = Value::String("mine".into());
            Ok(())
        })
        .unwrap();
    assert_eq!(w2.document["description"], "mine");
    let w3 = s.undo("lab", None).unwrap();
    assert_eq!(w3.document, w.document);
    assert!(matches!(
        s.undo("lab", None),
        Err(WorldsError::NothingToUndo(_))
    ));
    assert!(matches!(
        s.edit("space-lab", None, "x", |_| Ok(())),
        Err(WorldsError::ReadOnly(_))
    ));
    let loaded = World::load(&w.file).unwrap();
    assert_eq!(loaded.name(), "lab");
}
