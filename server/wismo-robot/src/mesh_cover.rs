//! The cover of a closed mesh's solid: a voxelisation merged into boxes.
//!
//! A voxel is marked when a triangle meets it (the closed voxel, slightly grown, by the
//! separating-axis test of Akenine-Möller) or when it cannot be reached from outside the grid
//! through unmarked voxels (a flood fill over face neighbours). Every point of the solid lies in
//! a marked voxel: a voxel no triangle meets is wholly inside or wholly outside, and one wholly
//! inside is cut off from the outside by marked voxels, since any path out crosses the surface.
//! So the union of the marked voxels — and of the boxes they are merged into — contains the
//! solid, and exceeds it by less than a voxel.

use crate::math::{Point3, Vec3};

/// A box of a mesh's cover, in the object frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoverBox {
    /// Centre, metres.
    pub centre_m: Point3,
    /// Half extents along the object frame's axes, metres.
    pub half_extents_m: Vec3,
}

/// The boxes covering the solid that the closed surface `vertices`/`triangles` bounds, with
/// voxels of edge `voxel_m`. Deterministic: the same mesh gives the same boxes, in the same order.
/// `report` hears the fraction of the triangles marked so far, from 0 to 1.
pub(crate) fn cover_boxes(
    vertices: &[Point3],
    triangles: &[[u32; 3]],
    voxel_m: f64,
    report: &dyn Fn(f64),
) -> Vec<CoverBox> {
    if vertices.is_empty() || triangles.is_empty() {
        return Vec::new();
    }
    let mut lo = vertices[0];
    let mut hi = vertices[0];
    for v in vertices {
        lo = lo.inf(v);
        hi = hi.sup(v);
    }
    // Two voxels of margin on every side, so the flood fill starts in a voxel no triangle
    // touches, and reaches round the whole mesh.
    let origin = lo - Vec3::repeat(2.0 * voxel_m);
    let dims: [usize; 3] =
        std::array::from_fn(|k| (((hi[k] - lo[k]) / voxel_m).floor() as usize) + 5);
    let grid = Grid {
        origin,
        voxel_m,
        dims,
    };
    let mut marked = vec![false; dims[0] * dims[1] * dims[2]];
    // The voxels are grown by a little, so that rounding never lets a triangle slip between
    // two voxels it touches.
    let grow = voxel_m * 1e-6;
    let half = Vec3::repeat(voxel_m * 0.5 + grow);
    let every = (triangles.len() / 20).max(1);
    for (k, t) in triangles.iter().enumerate() {
        if k % every == 0 {
            report(k as f64 / triangles.len() as f64);
        }
        let [a, b, c] = t.map(|i| vertices[i as usize]);
        let tlo = a.inf(&b).inf(&c);
        let thi = a.sup(&b).sup(&c);
        let i0 = grid.index_range(&tlo, &thi);
        for z in i0[2].0..=i0[2].1 {
            for y in i0[1].0..=i0[1].1 {
                for x in i0[0].0..=i0[0].1 {
                    let id = grid.id(x, y, z);
                    if marked[id] {
                        continue;
                    }
                    let centre = grid.centre(x, y, z);
                    if triangle_box_overlap(&centre, &half, &a, &b, &c) {
                        marked[id] = true;
                    }
                }
            }
        }
    }
    // Flood the outside from the grid's corner (always outside: the margin).
    let mut outside = vec![false; marked.len()];
    let mut stack = vec![(0usize, 0usize, 0usize)];
    outside[0] = true;
    while let Some((x, y, z)) = stack.pop() {
        let mut visit = |x: usize, y: usize, z: usize| {
            let id = grid.id(x, y, z);
            if !marked[id] && !outside[id] {
                outside[id] = true;
                stack.push((x, y, z));
            }
        };
        if x > 0 {
            visit(x - 1, y, z);
        }
        if x + 1 < dims[0] {
            visit(x + 1, y, z);
        }
        if y > 0 {
            visit(x, y - 1, z);
        }
        if y + 1 < dims[1] {
            visit(x, y + 1, z);
        }
        if z > 0 {
            visit(x, y, z - 1);
        }
        if z + 1 < dims[2] {
            visit(x, y, z + 1);
        }
    }
    let filled: Vec<bool> = outside.iter().map(|o| !o).collect();
    merge_boxes(&grid, &filled, grow)
}

struct Grid {
    origin: Point3,
    voxel_m: f64,
    dims: [usize; 3],
}

impl Grid {
    fn id(&self, x: usize, y: usize, z: usize) -> usize {
        (z * self.dims[1] + y) * self.dims[0] + x
    }

    fn centre(&self, x: usize, y: usize, z: usize) -> Point3 {
        self.origin + Vec3::new(x as f64 + 0.5, y as f64 + 0.5, z as f64 + 0.5) * self.voxel_m
    }

    /// The voxel index ranges (inclusive) that the box lo–hi meets, one voxel wider each way.
    fn index_range(&self, lo: &Point3, hi: &Point3) -> [(usize, usize); 3] {
        std::array::from_fn(|k| {
            let f = |x: f64| ((x - self.origin[k]) / self.voxel_m).floor();
            let a = (f(lo[k]) - 1.0).max(0.0) as usize;
            let b = (f(hi[k]) + 1.0).max(0.0) as usize;
            (a.min(self.dims[k] - 1), b.min(self.dims[k] - 1))
        })
    }
}

/// Greedy merge of the filled voxels into boxes: a run along x, grown along y while the whole
/// run is filled, then along z while the whole rectangle is.
fn merge_boxes(grid: &Grid, filled: &[bool], grow: f64) -> Vec<CoverBox> {
    let [nx, ny, nz] = grid.dims;
    let mut taken = vec![false; filled.len()];
    let free = |taken: &[bool], x: usize, y: usize, z: usize| {
        let id = grid.id(x, y, z);
        filled[id] && !taken[id]
    };
    let mut out = Vec::new();
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                if !free(&taken, x, y, z) {
                    continue;
                }
                let mut x1 = x;
                while x1 + 1 < nx && free(&taken, x1 + 1, y, z) {
                    x1 += 1;
                }
                let mut y1 = y;
                while y1 + 1 < ny && (x..=x1).all(|xx| free(&taken, xx, y1 + 1, z)) {
                    y1 += 1;
                }
                let mut z1 = z;
                while z1 + 1 < nz
                    && (y..=y1).all(|yy| (x..=x1).all(|xx| free(&taken, xx, yy, z1 + 1)))
                {
                    z1 += 1;
                }
                for zz in z..=z1 {
                    for yy in y..=y1 {
                        for xx in x..=x1 {
                            taken[grid.id(xx, yy, zz)] = true;
                        }
                    }
                }
                let lo = grid.origin + Vec3::new(x as f64, y as f64, z as f64) * grid.voxel_m;
                let hi = grid.origin
                    + Vec3::new((x1 + 1) as f64, (y1 + 1) as f64, (z1 + 1) as f64) * grid.voxel_m;
                out.push(CoverBox {
                    centre_m: nalgebra::center(&lo, &hi),
                    half_extents_m: (hi - lo) * 0.5 + Vec3::repeat(grow),
                });
            }
        }
    }
    out
}

/// Whether triangle abc meets the axis-aligned box of `centre` and `half` extents (closed sets):
/// the 13 separating axes of Akenine-Möller's test.
fn triangle_box_overlap(centre: &Point3, half: &Vec3, a: &Point3, b: &Point3, c: &Point3) -> bool {
    let v = [a - centre, b - centre, c - centre];
    let e = [v[1] - v[0], v[2] - v[1], v[0] - v[2]];
    // The box's face normals.
    for k in 0..3 {
        let lo = v[0][k].min(v[1][k]).min(v[2][k]);
        let hi = v[0][k].max(v[1][k]).max(v[2][k]);
        if lo > half[k] || hi < -half[k] {
            return false;
        }
    }
    // The triangle's normal.
    let n = e[0].cross(&e[1]);
    let r = half.x * n.x.abs() + half.y * n.y.abs() + half.z * n.z.abs();
    if n.dot(&v[0]).abs() > r {
        return false;
    }
    // The nine cross products of box axes and triangle edges.
    for edge in &e {
        for k in 0..3 {
            let mut axis = Vec3::zeros();
            axis[k] = 1.0;
            let axis = axis.cross(edge);
            let p = [axis.dot(&v[0]), axis.dot(&v[1]), axis.dot(&v[2])];
            let lo = p[0].min(p[1]).min(p[2]);
            let hi = p[0].max(p[1]).max(p[2]);
            let r = half.x * axis.x.abs() + half.y * axis.y.abs() + half.z * axis.z.abs();
            if lo > r || hi < -r {
                return false;
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    #[test]
    fn the_overlap_test_sees_a_triangle_through_a_box_and_misses_one_beside_it() {
        let c = Point3::origin();
        let h = Vec3::repeat(0.5);
        let a = Point3::new(-2.0, -2.0, 0.1);
        let b = Point3::new(2.0, -2.0, 0.1);
        let d = Point3::new(0.0, 2.0, 0.1);
        assert!(triangle_box_overlap(&c, &h, &a, &b, &d));
        let up = Vec3::new(0.0, 0.0, 0.7);
        assert!(!triangle_box_overlap(
            &c,
            &h,
            &(a + up),
            &(b + up),
            &(d + up)
        ));
        // Across a corner, diagonally outside.
        let a = Point3::new(1.2, 0.0, 0.0);
        let b = Point3::new(0.0, 1.2, 0.0);
        let d = Point3::new(1.2, 1.2, 0.0);
        assert!(!triangle_box_overlap(&c, &h, &a, &b, &d));
    }
}
