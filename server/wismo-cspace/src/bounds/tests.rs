//! Unit tests of the ball covers and point distances, against parry.

use super::*;
use nalgebra::Vector3;

fn shapes() -> [Shape; 8] {
    [
        Shape::Capsule {
            radius_m: 0.05,
            half_length_m: 0.3,
        },
        Shape::Capsule {
            radius_m: 0.09,
            half_length_m: 0.0,
        },
        Shape::Cylinder {
            radius_m: 0.2,
            half_length_m: 0.02,
        },
        Shape::Cylinder {
            radius_m: 0.05,
            half_length_m: 0.4,
        },
        Shape::Box {
            half_extents_m: Vector3::new(0.3, 0.05, 0.1),
        },
        Shape::Box {
            half_extents_m: Vector3::new(0.03, 0.08, 0.025),
        },
        Shape::Box {
            half_extents_m: Vector3::new(0.015, 0.01, 0.05),
        },
        Shape::Sphere { radius_m: 0.1 },
    ]
}

/// Every point of a primitive lies inside one of its balls, and every inner ball lies inside
/// the primitive.
#[test]
fn ball_covers_hold_their_shapes_and_inner_balls_lie_inside() {
    for shape in shapes() {
        let balls = cover(&shape);
        assert!(balls.len() <= MAX_BALLS, "{shape:?}: {} balls", balls.len());
        let (from_parry, parry) = shape.to_parry();
        let aabb = parry.compute_aabb(&from_parry);
        let n = 24;
        for i in 0..=n {
            for j in 0..=n {
                for k in 0..=n {
                    let t = |a: f64, b: f64, s: usize| a + (b - a) * s as f64 / n as f64;
                    let p = Point3::new(
                        t(aabb.mins.x, aabb.maxs.x, i),
                        t(aabb.mins.y, aabb.maxs.y, j),
                        t(aabb.mins.z, aabb.maxs.z, k),
                    );
                    if parry.contains_point(&from_parry, &p) {
                        assert!(
                            balls
                                .iter()
                                .any(|b| (p - b.centre).norm() <= b.outer_m + 1e-12),
                            "{shape:?}: {p} outside every ball"
                        );
                    }
                    for b in &balls {
                        if (p - b.centre).norm() < b.inner_m - 1e-12 {
                            assert!(
                                parry.contains_point(&from_parry, &p),
                                "{shape:?}: {p} in an inner ball but outside the shape"
                            );
                        }
                    }
                }
            }
        }
    }
}

/// The SIMD point distances equal parry's point queries on every supported shape.
#[test]
fn point_distances_equal_parrys() {
    let pose = Iso3::new(Vector3::new(0.4, -0.2, 0.9), Vector3::new(0.3, -1.1, 0.5));
    let obstacles = [
        SharedShape::cuboid(0.2, 0.1, 0.3),
        SharedShape::cylinder(0.25, 0.1),
        SharedShape::ball(0.15),
        SharedShape::capsule_z(0.2, 0.05),
    ];
    let mut seed = 3u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    for shape in &obstacles {
        let ob = ObstacleBound::from_parts(&pose, shape);
        assert!(ob.exact_points());
        for _ in 0..2000 {
            let p = Point3::new(
                0.4 + (rnd() - 0.5) * 1.2,
                -0.2 + (rnd() - 0.5) * 1.2,
                0.9 + (rnd() - 0.5) * 1.2,
            );
            let d = shape.distance_to_point(&pose, &p, true);
            let four = Points4 {
                x: f64x4::splat(p.x),
                y: f64x4::splat(p.y),
                z: f64x4::splat(p.z),
            };
            let batch = ob.point_distances_sq(&four).to_array()[0].sqrt();
            assert!((batch - d).abs() < 1e-12, "batch {batch} vs parry {d}");
            assert!(
                (ob.point_distance(&p) - d).abs() < 1e-12,
                "{:?}: {} vs parry {d}",
                shape.shape_type(),
                ob.point_distance(&p)
            );
        }
    }
}
