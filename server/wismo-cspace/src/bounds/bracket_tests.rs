//! Unit test: the clearance bounds bracket parry's exact distance.

use super::*;
use nalgebra::Vector3;

/// Every lower bound is below parry's distance and every upper bound above it (to parry's
/// tolerance), for each robot primitive against boxes, cylinders, balls and capsules in
/// random poses, near and far.
#[test]
fn bounds_bracket_parrys_distance() {
    let mut seed = 11u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let shapes = [
        Shape::Capsule {
            radius_m: 0.09,
            half_length_m: 0.25,
        },
        Shape::Cylinder {
            radius_m: 0.16,
            half_length_m: 0.17,
        },
        Shape::Box {
            half_extents_m: Vector3::new(0.03, 0.08, 0.025),
        },
        Shape::Box {
            half_extents_m: Vector3::new(0.015, 0.01, 0.05),
        },
        Shape::Sphere { radius_m: 0.07 },
    ];
    let obstacles = [
        SharedShape::cuboid(0.3, 0.6, 0.36),
        SharedShape::cuboid(0.02, 0.2, 0.05),
        SharedShape::cylinder(0.27, 0.04),
        SharedShape::ball(0.1),
        SharedShape::capsule_z(0.2, 0.05),
    ];
    let (mut upper_tight, mut checked) = (0, 0);
    for _ in 0..3000 {
        let r: [f64; 6] = std::array::from_fn(|_| (rnd() - 0.5) * 7.0);
        let o_pose = Iso3::new(Vector3::zeros(), Vector3::new(r[0], r[1], r[2]));
        let spread = if rnd() < 0.5 { 0.5 } else { 1.6 };
        let s_pose = Iso3::new(
            Vector3::new(
                (rnd() - 0.5) * spread,
                (rnd() - 0.5) * spread,
                (rnd() - 0.5) * spread,
            ),
            Vector3::new(r[3], r[4], r[5]),
        );
        // Half the cases axis-aligned with the obstacle, as a jaw above a table is.
        let s_pose = if rnd() < 0.5 {
            Iso3::from_parts(s_pose.translation, o_pose.rotation)
        } else {
            s_pose
        };
        let shape = shapes[(rnd() * shapes.len() as f64) as usize % shapes.len()];
        let o = &obstacles[(rnd() * obstacles.len() as f64) as usize % obstacles.len()];
        let ob = ObstacleBound::from_parts(&o_pose, o);
        let (from_parry, parry) = shape.to_parry();
        let d = shape_distance(&(s_pose * from_parry), &parry, &o_pose, o);
        let balls = BallBatches::new(&cover(&shape), &Iso3::identity());
        let m = RigidMat::from_iso(&s_pose);
        let centres: Vec<Points4> = balls.centres.iter().map(|c| c.transformed(&m)).collect();
        let (lower, upper) = ob.cover_bounds(&centres, &balls);
        assert!(lower <= d, "{shape:?}: cover lower {lower} above parry {d}");
        assert!(
            upper * (1.0 + UPPER_REL) + UPPER_ABS_M >= d,
            "{shape:?} / {:?}: cover upper {upper} below parry {d}",
            o.shape_type()
        );
        if let Some((l, u)) = ob.axis_bounds_world(&shape, &m) {
            checked += 1;
            assert!(l <= d, "{shape:?}: box lower {l} above parry {d}");
            assert!(
                u * (1.0 + UPPER_REL) + UPPER_ABS_M >= d,
                "{shape:?}: box upper {u} below parry {d}"
            );
            if d > 0.0 && u - l < 1e-5 {
                upper_tight += 1;
            }
        }
    }
    assert!(
        checked > 500 && upper_tight > 50,
        "{checked} box cases, {upper_tight} tight"
    );
}
