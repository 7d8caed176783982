//! The project's one math vocabulary: nalgebra aliases, cylindrical coordinates and every
//! conversion between nalgebra, parry and the plain arrays other crates (rerun, wire types) use.
//!
//! Keeping all conversions here means a change of math crate touches one file.

use nalgebra as na;
use parry3d_f64::shape::SharedShape;

/// A free vector in metres (or a direction), `f64`.
pub type Vec3 = na::Vector3<f64>;
/// A point in metres, `f64`.
pub type Point3 = na::Point3<f64>;
/// A rigid transform; named by frames, e.g. `world_from_link`.
pub type Iso3 = na::Isometry3<f64>;
/// A rotation as a unit quaternion.
pub type Rot3 = na::UnitQuaternion<f64>;
/// A 3×3 matrix (rotation matrices in the closed-form inverse kinematics).
pub type Mat3 = na::Matrix3<f64>;

/// A point in cylindrical coordinates about the world z axis (J1's axis).
///
/// `phi_rad` is measured from the world x axis towards the y axis, in `(-π, π]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cyl {
    /// Distance from the z axis, metres.
    pub r_m: f64,
    /// Azimuth, radians.
    pub phi_rad: f64,
    /// Height above the floor, metres.
    pub z_m: f64,
}

impl Cyl {
    /// Cylindrical coordinates of a world point.
    pub fn from_point(p: &Point3) -> Cyl {
        Cyl {
            r_m: p.x.hypot(p.y),
            phi_rad: p.y.atan2(p.x),
            z_m: p.z,
        }
    }

    /// The world point of these cylindrical coordinates.
    pub fn to_point(&self) -> Point3 {
        Point3::new(
            self.r_m * self.phi_rad.cos(),
            self.r_m * self.phi_rad.sin(),
            self.z_m,
        )
    }
}

/// Rotation about the world z axis by `angle_rad`.
pub fn rot_z(angle_rad: f64) -> Rot3 {
    Rot3::from_axis_angle(&Vec3::z_axis(), angle_rad)
}

/// Rotation about the y axis by `angle_rad`.
pub fn rot_y(angle_rad: f64) -> Rot3 {
    Rot3::from_axis_angle(&Vec3::y_axis(), angle_rad)
}

/// Rotation about an arbitrary unit axis.
pub fn rot_axis(axis: &na::Unit<Vec3>, angle_rad: f64) -> Rot3 {
    Rot3::from_axis_angle(axis, angle_rad)
}

/// The hand orientation the c-space assumes: gripper pointing straight down (tool z = −world z)
/// and the hand's yaw following the azimuth `phi_rad`, so that the arm shape at `(r, φ, z)` is
/// the shape at `(r, 0, z)` rotated by φ about the world z axis.
pub fn hand_down(phi_rad: f64) -> Rot3 {
    // The half turn about y, computed once (the same value as `rot_y(π)` each time): the
    // trajectory asks for a hand orientation at every one of its samples.
    static DOWN: std::sync::LazyLock<Rot3> =
        std::sync::LazyLock::new(|| rot_y(std::f64::consts::PI));
    rot_z(phi_rad) * *DOWN
}

/// The yaw θ of a hand pointing down (`rotation` = [`hand_down`]`(θ)`), read from its x axis,
/// which that rotation turns to −(cos θ, sin θ). Not the rotation's Euler yaw: that reads
/// `hand_down(θ)` as a roll of π with yaw θ + π, a half turn off.
pub fn hand_yaw(world_from_tool: &Iso3) -> f64 {
    let x = world_from_tool.rotation * Vec3::x();
    (-x.y).atan2(-x.x)
}

/// Wraps an angle into `(-π, π]`.
pub fn wrap_angle(angle_rad: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut a = angle_rad % two_pi;
    if a <= -std::f64::consts::PI {
        a += two_pi;
    } else if a > std::f64::consts::PI {
        a -= two_pi;
    }
    a
}

/// The largest length or coordinate a robot or world file may give, metres. A work cell is
/// metres across; the bound keeps every product, square and sum of lengths that geometry
/// computes finite (a 1e300 m box has an infinite diagonal).
pub const MAX_LENGTH_M: f64 = 1.0e3;

/// Whether `x` is a usable length or coordinate: finite and within ±[`MAX_LENGTH_M`].
pub fn is_length(x: f64) -> bool {
    x.is_finite() && x.abs() <= MAX_LENGTH_M
}

/// An isometry from a translation in metres and a yaw about z in radians.
pub fn iso_from_xyz_yaw(xyz_m: [f64; 3], yaw_rad: f64) -> Iso3 {
    Iso3::from_parts(
        na::Translation3::new(xyz_m[0], xyz_m[1], xyz_m[2]),
        rot_z(yaw_rad),
    )
}

/// An isometry from a URDF-style origin: translation and roll/pitch/yaw (fixed axes x, y, z).
pub fn iso_from_xyz_rpy(xyz_m: [f64; 3], rpy_rad: [f64; 3]) -> Iso3 {
    Iso3::from_parts(
        na::Translation3::new(xyz_m[0], xyz_m[1], xyz_m[2]),
        Rot3::from_euler_angles(rpy_rad[0], rpy_rad[1], rpy_rad[2]),
    )
}

/// A vector as an `f32` array, for rerun and other `f32` consumers.
pub fn f32x3(v: &Vec3) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// A point as an `f32` array.
pub fn point_f32x3(p: &Point3) -> [f32; 3] {
    [p.x as f32, p.y as f32, p.z as f32]
}

/// A rotation as an `f32` quaternion `[x, y, z, w]` (rerun's order).
pub fn quat_xyzw_f32(q: &Rot3) -> [f32; 4] {
    let c = q.coords;
    [c.x as f32, c.y as f32, c.z as f32, c.w as f32]
}

/// A vector as an `f64` array (wire types).
pub fn f64x3(v: &Vec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// A rotation as an `f64` quaternion `[x, y, z, w]` (wire types).
pub fn quat_xyzw(q: &Rot3) -> [f64; 4] {
    let c = q.coords;
    [c.x, c.y, c.z, c.w]
}

/// Converts a shape of ours into parry's, with the pose of the parry shape in the shape's frame.
///
/// Our capsules and cylinders have their axis along local z; parry's along y, hence the rotation.
pub(crate) fn parry_shape(shape: &Shape) -> (Iso3, SharedShape) {
    let y_to_z = Iso3::from_parts(
        na::Translation3::identity(),
        Rot3::from_axis_angle(&Vec3::x_axis(), std::f64::consts::FRAC_PI_2),
    );
    match *shape {
        Shape::Capsule {
            radius_m,
            half_length_m,
        } => (
            Iso3::identity(),
            SharedShape::capsule_z(half_length_m, radius_m),
        ),
        Shape::Cylinder {
            radius_m,
            half_length_m,
        } => (y_to_z, SharedShape::cylinder(half_length_m, radius_m)),
        Shape::Box { half_extents_m } => (
            Iso3::identity(),
            SharedShape::cuboid(half_extents_m.x, half_extents_m.y, half_extents_m.z),
        ),
        Shape::Sphere { radius_m } => (Iso3::identity(), SharedShape::ball(radius_m)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cylindrical_round_trip() {
        let p = Point3::new(-0.3, 0.4, 1.1);
        let c = Cyl::from_point(&p);
        assert!((c.r_m - 0.5).abs() < 1e-12);
        assert!((c.to_point() - p).norm() < 1e-12);
    }

    #[test]
    fn hand_down_points_tool_z_down() {
        let r = hand_down(0.7);
        let z = r * Vec3::z();
        assert!((z + Vec3::z()).norm() < 1e-12);
    }

    #[test]
    fn wrap_angle_stays_in_range() {
        for k in -20..20 {
            let a = wrap_angle(k as f64 * 0.9);
            assert!(a > -std::f64::consts::PI - 1e-12 && a <= std::f64::consts::PI + 1e-12);
        }
    }
}

/// A collision primitive in its own frame. Capsules and cylinders have their axis along local z
/// and are centred on the origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// A capsule: a segment of length `2 * half_length_m` along z, swept by a ball.
    Capsule {
        /// Radius of the swept ball, metres.
        radius_m: f64,
        /// Half the length of the core segment, metres.
        half_length_m: f64,
    },
    /// A solid cylinder along z.
    Cylinder {
        /// Radius, metres.
        radius_m: f64,
        /// Half the height, metres.
        half_length_m: f64,
    },
    /// A box centred on the origin.
    Box {
        /// Half the edge lengths, metres.
        half_extents_m: Vec3,
    },
    /// A ball.
    Sphere {
        /// Radius, metres.
        radius_m: f64,
    },
}

impl Shape {
    /// The parry shape, with the pose of the parry shape in this shape's frame.
    pub fn to_parry(&self) -> (Iso3, parry3d_f64::shape::SharedShape) {
        parry_shape(self)
    }

    /// Whether every size is positive (a capsule's length may be zero) and a usable length
    /// ([`is_length`]).
    pub fn is_valid(&self) -> bool {
        let ok = |v: f64| is_length(v) && v > 0.0;
        match *self {
            Shape::Capsule {
                radius_m,
                half_length_m,
            } => ok(radius_m) && is_length(half_length_m) && half_length_m >= 0.0,
            Shape::Cylinder {
                radius_m,
                half_length_m,
            } => ok(radius_m) && ok(half_length_m),
            Shape::Box { half_extents_m } => half_extents_m.iter().all(|v| ok(*v)),
            Shape::Sphere { radius_m } => ok(radius_m),
        }
    }

    /// The radius of the smallest ball about the shape's origin that contains the shape.
    pub fn bounding_radius_m(&self) -> f64 {
        match *self {
            Shape::Capsule {
                radius_m,
                half_length_m,
            } => radius_m + half_length_m,
            Shape::Cylinder {
                radius_m,
                half_length_m,
            } => radius_m.hypot(half_length_m),
            Shape::Box { half_extents_m } => half_extents_m.norm(),
            Shape::Sphere { radius_m } => radius_m,
        }
    }
}
