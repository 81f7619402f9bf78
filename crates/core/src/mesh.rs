//! Indexed triangle meshes: loading STL, primitive solids for the designed tools, area-weighted surface sampling.
use crate::CoreError;
use nalgebra::{Isometry3, Point3, Vector3};
use rand::Rng;
use rand::SeedableRng;

/// An indexed triangle mesh, counter-clockwise triangles seen from outside (outward normals). Metres.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriMeshData {
    /// Vertex positions.
    pub vertices: Vec<Point3<f32>>,
    /// Triangles as vertex indices.
    pub indices: Vec<[u32; 3]>,
}

impl TriMeshData {
    /// Parses a binary or ASCII STL file's bytes (the real RoboCook tool meshes are binary STL in metres).
    pub fn from_stl_bytes(name: &str, bytes: &[u8]) -> Result<Self, CoreError> {
        let mut cur = std::io::Cursor::new(bytes);
        let m = stl_io::read_stl(&mut cur).map_err(|e| CoreError::Stl { name: name.into(), reason: e.to_string() })?;
        let vertices = m.vertices.iter().map(|v| Point3::new(v.0[0], v.0[1], v.0[2])).collect();
        let indices = m.faces.iter().map(|f| f.vertices.map(|i| i as u32)).collect();
        let mesh = Self { vertices, indices };
        if mesh.indices.is_empty() {
            return Err(CoreError::Stl { name: name.into(), reason: "no triangle".into() });
        }
        Ok(mesh)
    }

    /// An axis-aligned box with the given half extents, centred at `center`.
    pub fn cuboid(center: Point3<f32>, half: Vector3<f32>) -> Self {
        let mut vertices = Vec::with_capacity(8);
        for i in 0..8 {
            let s = Vector3::new(
                if i & 1 == 0 { -1.0 } else { 1.0 },
                if i & 2 == 0 { -1.0 } else { 1.0 },
                if i & 4 == 0 { -1.0 } else { 1.0 },
            );
            vertices.push(center + half.component_mul(&s));
        }
        // two triangles per face, outward (counter-clockwise seen from outside)
        let indices = vec![
            [0, 2, 1],
            [1, 2, 3], // -z
            [4, 5, 6],
            [5, 7, 6], // +z
            [0, 1, 4],
            [1, 5, 4], // -y
            [2, 6, 3],
            [3, 6, 7], // +y
            [0, 4, 2],
            [2, 4, 6], // -x
            [1, 3, 5],
            [3, 7, 5], // +x
        ];
        Self { vertices, indices }
    }

    /// A closed cylinder about the z axis from `z0` to `z1`, radius `r`, `segments` facets around.
    pub fn cylinder_z(center_xy: [f32; 2], r: f32, z0: f32, z1: f32, segments: u32) -> Self {
        Self::tube_z(center_xy, 0.0, r, z0, z1, segments)
    }

    /// A closed tube (annulus extruded along z) with inner radius `r_in` (0 for a solid cylinder) and outer `r_out`.
    pub fn tube_z(center_xy: [f32; 2], r_in: f32, r_out: f32, z0: f32, z1: f32, segments: u32) -> Self {
        let n = segments.max(3);
        let mut vertices = Vec::new();
        let ring = |r: f32, z: f32, v: &mut Vec<Point3<f32>>| {
            for k in 0..n {
                let a = std::f32::consts::TAU * k as f32 / n as f32;
                v.push(Point3::new(center_xy[0] + r * a.cos(), center_xy[1] + r * a.sin(), z));
            }
        };
        let mut indices = Vec::new();
        ring(r_out, z0, &mut vertices); // 0..n
        ring(r_out, z1, &mut vertices); // n..2n
        for k in 0..n {
            let (a, b) = (k, (k + 1) % n);
            indices.push([a, b, n + b]);
            indices.push([a, n + b, n + a]);
        }
        if r_in > 0.0 {
            ring(r_in, z0, &mut vertices); // 2n..3n
            ring(r_in, z1, &mut vertices); // 3n..4n
            for k in 0..n {
                let (a, b) = (k, (k + 1) % n);
                // inner wall faces the axis
                indices.push([2 * n + a, 3 * n + b, 2 * n + b]);
                indices.push([2 * n + a, 3 * n + a, 3 * n + b]);
                // bottom annulus (faces -z) and top annulus (faces +z)
                indices.push([a, 2 * n + b, b]);
                indices.push([a, 2 * n + a, 2 * n + b]);
                indices.push([n + a, n + b, 3 * n + b]);
                indices.push([n + a, 3 * n + b, 3 * n + a]);
            }
        } else {
            let c0 = vertices.len() as u32;
            vertices.push(Point3::new(center_xy[0], center_xy[1], z0));
            vertices.push(Point3::new(center_xy[0], center_xy[1], z1));
            for k in 0..n {
                let (a, b) = (k, (k + 1) % n);
                indices.push([c0, b, a]);
                indices.push([c0 + 1, n + a, n + b]);
            }
        }
        Self { vertices, indices }
    }

    /// Appends another mesh (the union of disjoint or touching parts, as a triangle soup of closed shells).
    pub fn append(&mut self, other: &TriMeshData) {
        let off = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&other.vertices);
        self.indices.extend(other.indices.iter().map(|t| t.map(|i| i + off)));
    }

    /// The mesh with every vertex mapped by `b_from_a`.
    pub fn transformed(&self, b_from_a: &Isometry3<f32>) -> Self {
        Self { vertices: self.vertices.iter().map(|v| b_from_a * v).collect(), indices: self.indices.clone() }
    }

    /// The three corners of triangle `t`.
    pub fn triangle(&self, t: usize) -> [Point3<f32>; 3] {
        self.indices[t].map(|i| self.vertices[i as usize])
    }

    /// Total surface area, m^2.
    pub fn area(&self) -> f32 {
        (0..self.indices.len()).map(|t| tri_area(&self.triangle(t))).sum()
    }

    /// Enclosed volume (divergence theorem; positive for an outward-oriented closed mesh), m^3.
    pub fn signed_volume(&self) -> f32 {
        (0..self.indices.len())
            .map(|t| {
                let [a, b, c] = self.triangle(t);
                a.coords.dot(&b.coords.cross(&c.coords)) / 6.0
            })
            .sum()
    }

    /// `n` points uniformly distributed over the surface by area, with the unit normal of the triangle each lies on,
    /// and the triangle index. Seeded and deterministic.
    pub fn sample_surface(&self, n: usize, seed: u64) -> Vec<(Point3<f32>, Vector3<f32>, usize)> {
        let mut cdf = Vec::with_capacity(self.indices.len());
        let mut acc = 0.0f64;
        for t in 0..self.indices.len() {
            acc += tri_area(&self.triangle(t)) as f64;
            cdf.push(acc);
        }
        if acc <= 0.0 || n == 0 {
            return Vec::new();
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                let u: f64 = rng.random::<f64>() * acc;
                let t = cdf.partition_point(|&c| c < u).min(cdf.len() - 1);
                let [a, b, c] = self.triangle(t);
                let (mut r1, mut r2): (f32, f32) = (rng.random(), rng.random());
                if r1 + r2 > 1.0 {
                    r1 = 1.0 - r1;
                    r2 = 1.0 - r2;
                }
                let p = a + (b - a) * r1 + (c - a) * r2;
                (p, tri_normal(&[a, b, c]), t)
            })
            .collect()
    }
}

/// The closed surface where the scalar field `values` crosses zero (negative inside), outward-oriented, by surface
/// nets: the field is sampled on the nodes of a grid of `dims` (x fastest) with its first node at `origin` and `cell`
/// between nodes. The boundary nodes must be positive for the surface to be closed (pad the grid). Perception's
/// reconstruction and the simulated cameras' dough surface both mesh their fields with it.
pub fn zero_surface(values: &[f32], dims: [usize; 3], origin: Point3<f32>, cell: f32) -> TriMeshData {
    use fast_surface_nets::ndshape::RuntimeShape;
    let shape = RuntimeShape::<u32, 3>::new(dims.map(|d| d as u32));
    let mut buf = fast_surface_nets::SurfaceNetsBuffer::default();
    fast_surface_nets::surface_nets(values, &shape, [0; 3], dims.map(|d| d as u32 - 1), &mut buf);
    let vertices = buf.positions.iter().map(|q| origin + Vector3::new(q[0], q[1], q[2]) * cell).collect();
    let mut mesh = TriMeshData { vertices, indices: buf.indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect() };
    if mesh.signed_volume() < 0.0 {
        for t in &mut mesh.indices {
            t.swap(1, 2);
        }
    }
    mesh
}

/// Area of a triangle.
pub fn tri_area(t: &[Point3<f32>; 3]) -> f32 {
    0.5 * (t[1] - t[0]).cross(&(t[2] - t[0])).norm()
}

/// Unit normal of a counter-clockwise triangle (zero for a degenerate one).
pub fn tri_normal(t: &[Point3<f32>; 3]) -> Vector3<f32> {
    (t[1] - t[0]).cross(&(t[2] - t[0])).try_normalize(1e-12).unwrap_or_else(Vector3::zeros)
}

/// Voxel down-sampling: one point per occupied voxel of edge `voxel_m`, the mean of the points in it (as Open3D's
/// `voxel_down_sample`). Returns the kept means and, for each, the index of one input point in that voxel.
/// Output order follows the first appearance of each voxel, so it is deterministic.
pub fn voxel_downsample(points: &[Point3<f32>], voxel_m: f32) -> (Vec<Point3<f32>>, Vec<usize>) {
    assert!(voxel_m > 0.0, "voxel size must be positive");
    let mut slot: rustc_hash::FxHashMap<[i32; 3], usize> =
        rustc_hash::FxHashMap::with_capacity_and_hasher(points.len() / 2, Default::default());
    let mut sums: Vec<(Vector3<f64>, u32, usize)> = Vec::new();
    for (i, p) in points.iter().enumerate() {
        let key = [(p.x / voxel_m).floor() as i32, (p.y / voxel_m).floor() as i32, (p.z / voxel_m).floor() as i32];
        let s = *slot.entry(key).or_insert_with(|| {
            sums.push((Vector3::zeros(), 0, i));
            sums.len() - 1
        });
        sums[s].0 += p.coords.cast::<f64>();
        sums[s].1 += 1;
    }
    let means = sums.iter().map(|(s, n, _)| Point3::from((s / *n as f64).cast::<f32>())).collect();
    let reps = sums.iter().map(|(_, _, i)| *i).collect();
    (means, reps)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn primitives_are_closed_and_outward() {
        let b = TriMeshData::cuboid(Point3::origin(), Vector3::new(0.01, 0.02, 0.03));
        assert!((b.signed_volume() - 0.02 * 0.04 * 0.06).abs() < 1e-9);
        let c = TriMeshData::cylinder_z([0.0, 0.0], 0.01, 0.0, 0.02, 64);
        let v = std::f32::consts::PI * 1e-4 * 0.02;
        assert!((c.signed_volume() - v).abs() / v < 0.01);
        let t = TriMeshData::tube_z([0.0, 0.0], 0.008, 0.01, 0.0, 0.02, 64);
        let v = std::f32::consts::PI * (1e-4 - 0.64e-4) * 0.02;
        assert!((t.signed_volume() - v).abs() / v < 0.01, "{} vs {v}", t.signed_volume());
    }

    #[test]
    fn surface_samples_lie_on_mesh_and_are_seeded() {
        let b = TriMeshData::cuboid(Point3::origin(), Vector3::new(0.01, 0.01, 0.01));
        let s = b.sample_surface(500, 3);
        assert_eq!(s.len(), 500);
        for (p, n, _) in &s {
            let m = p.coords.abs().max();
            assert!((m - 0.01).abs() < 1e-6);
            assert!((n.norm() - 1.0).abs() < 1e-5);
        }
        assert_eq!(s, b.sample_surface(500, 3));
    }

    #[test]
    fn voxel_downsample_means() {
        let p = vec![Point3::new(0.1, 0.1, 0.1), Point3::new(0.3, 0.3, 0.3), Point3::new(1.5, 0.0, 0.0)];
        let (m, reps) = voxel_downsample(&p, 1.0);
        assert_eq!(m.len(), 2);
        assert!((m[0].x - 0.2).abs() < 1e-6);
        assert_eq!(reps, vec![0, 2]);
    }
}
