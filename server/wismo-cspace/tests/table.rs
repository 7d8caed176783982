//! The OCMEM table: bit-exact round trips, deterministic builds, cache keys and corrupt files.
#![allow(clippy::expect_used, clippy::unwrap_used)]

mod common;

use common::*;
use wismo_cspace::{BoxObstacle, CSpaceMap, CellSet, OcmemTable, TableError, TableKey, box_cells};

#[test]
fn encode_decode_round_trips_bit_exactly() {
    let t = coarse_table();
    let bytes = t.encode();
    let back = OcmemTable::decode(&bytes).expect("decodes");
    assert_eq!(*t, back);
    assert_eq!(bytes, back.encode(), "re-encoding gives the same bytes");
}

#[test]
fn save_load_round_trips_and_checks_the_key() {
    let dir = tempfile::tempdir().expect("tempdir");
    let t = coarse_table();
    let path = OcmemTable::cache_path(dir.path(), t.key());
    t.save(&path).expect("saves");
    let back = OcmemTable::load(&path, Some(t.key())).expect("loads");
    assert_eq!(*t, back);
    let other = TableKey {
        padding_m: 0.03,
        ..*t.key()
    };
    assert!(matches!(
        OcmemTable::load(&path, Some(&other)),
        Err(TableError::KeyMismatch { .. })
    ));
    assert_ne!(
        other.file_name(),
        t.key().file_name(),
        "the padding is part of the cache key"
    );
}

#[test]
fn corrupt_or_truncated_files_are_rejected() {
    let t = coarse_table();
    let bytes = t.encode();
    for cut in [0, 7, bytes.len() / 2, bytes.len() - 1] {
        assert!(
            OcmemTable::decode(&bytes[..cut]).is_err(),
            "truncated at {cut}"
        );
    }
    let mut flipped = bytes.clone();
    flipped[bytes.len() / 3] ^= 0x10;
    assert!(
        OcmemTable::decode(&flipped).is_err(),
        "a flipped bit is caught by the checksum"
    );
}

#[test]
fn builds_are_deterministic() {
    let spec = arm().default_grid(0.1, 0.1, 90);
    let a = OcmemTable::build(arm(), spec, PAD_M, false);
    assert_eq!(a, *coarse_table());
    assert_eq!(a.encode(), coarse_table().encode());
}

#[test]
fn load_or_build_uses_the_cache() {
    let dir = tempfile::tempdir().expect("tempdir");
    let spec = arm().default_grid(0.1, 0.1, 90);
    let (a, loaded_a) =
        OcmemTable::load_or_build(dir.path(), arm(), spec, PAD_M, false).expect("builds");
    let (b, loaded_b) =
        OcmemTable::load_or_build(dir.path(), arm(), spec, PAD_M, false).expect("loads");
    assert!(!loaded_a && loaded_b);
    assert_eq!(a, b);
    // A corrupt cache is derived data: it is rebuilt, not an error.
    std::fs::write(OcmemTable::cache_path(dir.path(), a.key()), b"garbage").expect("writes");
    let (c, loaded_c) =
        OcmemTable::load_or_build(dir.path(), arm(), spec, PAD_M, false).expect("rebuilds");
    assert!(!loaded_c);
    assert_eq!(a, c);
}

#[test]
fn symmetry_shift_equals_direct_mapping() {
    // Mapping a box, then the same box turned about J1 by k azimuth cells, gives the same forbidden
    // set shifted by k: the rotational symmetry the table relies on.
    let t = coarse_table();
    let spec = *t.spec();
    let map = CSpaceMap::new(t.clone(), nalgebra::Isometry3::identity());
    let k = 7u16;
    let dphi = spec.dphi_rad();
    let boxed = |yaw: f64| BoxObstacle {
        world_from_box: nalgebra::Isometry3::rotation(nalgebra::Vector3::z() * yaw)
            * nalgebra::Isometry3::translation(0.8, 0.1, 0.9),
        half_extents_m: nalgebra::Vector3::new(0.1, 0.05, 0.2),
    };
    // A small offset keeps the box edges off cell boundaries so rounding cannot differ.
    let mut a = CellSet::new(&spec);
    map.map_cells(
        &box_cells(&spec, &nalgebra::Isometry3::identity(), &boxed(0.013)),
        &mut a,
    );
    let mut b = CellSet::new(&spec);
    map.map_cells(
        &box_cells(
            &spec,
            &nalgebra::Isometry3::identity(),
            &boxed(0.013 + f64::from(k) * dphi),
        ),
        &mut b,
    );
    assert!(a.count() > 0);
    for row in 0..spec.n_rows() {
        for phi in 0..spec.n_phi {
            assert_eq!(
                a.get(row, phi),
                b.get(row, spec.phi_add(phi, i32::from(k))),
                "row {row} φ {phi}"
            );
        }
    }
}

#[test]
fn layers_add_move_and_remove() {
    let t = coarse_table();
    let mut map = CSpaceMap::new(t.clone(), nalgebra::Isometry3::identity());
    let empty = map.forbidden().clone();
    let b = BoxObstacle {
        world_from_box: nalgebra::Isometry3::translation(0.8, 0.0, 0.9),
        half_extents_m: nalgebra::Vector3::new(0.15, 0.15, 0.15),
    };
    map.add_obstacle("a", b);
    map.add_obstacle("b", b);
    let two = map.forbidden().clone();
    assert!(two.count() > empty.count());
    assert!(map.remove_obstacle("a"));
    assert_eq!(*map.forbidden(), two, "b still forbids the same cells");
    assert!(map.move_obstacle("b", nalgebra::Isometry3::translation(-0.8, 0.0, 0.9)));
    assert!(map.remove_obstacle("b"));
    assert_eq!(*map.forbidden(), empty);
    assert!(!map.remove_obstacle("b"));
}

#[test]
fn difference_coding_maps_the_same_cells_as_full_entries() {
    use rand::SeedableRng;
    for table in [coarse_table(), paper_table()] {
        let spec = *table.spec();
        let map = CSpaceMap::new(table.clone(), nalgebra::Isometry3::identity());
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..cases(200) {
            let b = random_box(&mut rng, false);
            let cells = box_cells(&spec, &nalgebra::Isometry3::identity(), &b);
            let mut fast = CellSet::new(&spec);
            map.map_cells(&cells, &mut fast);
            let mut full = CellSet::new(&spec);
            for &(ring, start, len) in &cells.runs {
                table.map_ring_run(ring as usize, start, len, &mut full);
            }
            assert_eq!(fast, full);
        }
    }
}
