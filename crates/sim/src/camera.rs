//! Four RGB-D cameras like the real cell's RealSense D415s: a depth-buffer rasteriser over the scene's triangle meshes
//! (the dough's true surface, the tools, the arm) and the table plane, then a sensor model that gives the depth the
//! errors of an active stereo camera. The result is a [`CameraFrame`] in the on-disk format perception reads.
//!
//! Written here rather than taken from a crate: the scene is a few tens of thousands of triangles seen by four small
//! cameras, which a z-buffer does in a few milliseconds on the CPU; the renderers in the Rust ecosystem are GPU-first
//! (wgpu) and there is no GPU in this project's machines.
//!
//! The sensor model, per pixel, deterministic for a seed (a hash of seed, camera and pixel: the same images whatever
//! the thread count):
//! - depth noise along the optical axis with the stereo error `sigma(z) = z^2 * subpixel / (fx * baseline)` (D415:
//!   baseline 55 mm, subpixel 0.08 px; at 640 x 360 and 0.64 m about 1.3 mm), then quantised to millimetres;
//! - holes where the surface is seen at a grazing angle (no stereo match), and random dropouts;
//! - flying pixels: at a depth edge some pixels take a depth between the two sides, as a real sensor's mixed pixels;
//! - no reading nearer than the minimum range or beyond the maximum.
use crate::surface::dough_surface;
use crate::{Mpm, RigidBoundary};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rayon::prelude::*;
use robocook_core::TriMeshData;
use robocook_core::frame::{CameraFrame, CameraIntrinsics, CameraView, RobotSnapshot};

/// One camera: name, intrinsics, pose of its optical frame (z forward, x right, y down) in the world.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    /// Name in the frame, e.g. `cam0`.
    pub name: String,
    /// Pinhole intrinsics.
    pub intrinsics: CameraIntrinsics,
    /// World from the optical frame.
    pub world_from_camera: Isometry3<f32>,
}

impl Camera {
    /// A camera at `eye` looking at `target`, the image's up as close to the world's +z as the view allows.
    pub fn look_at(name: &str, intrinsics: CameraIntrinsics, eye: Point3<f32>, target: Point3<f32>) -> Self {
        let z = (target - eye).normalize();
        let up = if z.cross(&Vector3::z()).norm() > 1e-6 { Vector3::z() } else { Vector3::y() };
        let x = z.cross(&up).normalize(); // right
        let y = z.cross(&x); // down
        let rot = nalgebra::Rotation3::from_basis_unchecked(&[x, y, z]);
        let world_from_camera =
            Isometry3::from_parts(Translation3::from(eye.coords), UnitQuaternion::from_rotation_matrix(&rot));
        Self { name: name.into(), intrinsics, world_from_camera }
    }
}

/// The cell's four cameras at the table corners: 0.38 m out along both diagonals from `centre` (the dough), 0.42 m
/// above the table, looking at `centre`, with D415 intrinsics at `width` x `height`.
pub fn corner_cameras(centre: Point3<f32>, width: u32, height: u32) -> Vec<Camera> {
    let intr = CameraIntrinsics::d415(width, height);
    [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
        .iter()
        .enumerate()
        .map(|(i, &(sx, sy))| {
            let eye = Point3::new(centre.x + sx * 0.38, centre.y + sy * 0.38, 0.42);
            Camera::look_at(&format!("cam{i}"), intr, eye, centre)
        })
        .collect()
}

/// A triangle mesh in the world with one colour.
#[derive(Clone, Debug)]
pub struct Painted {
    /// Vertices in the world and triangles.
    pub mesh: TriMeshData,
    /// Base colour (shaded by the angle to the camera).
    pub color: [u8; 3],
}

/// Colours of the cell. The dough is the only thing of hue <= 80 degrees, as perception's colour segmentation
/// expects of the real cell (the tools are printed in green and blue, the table a blue-grey mat).
pub mod colors {
    /// The dough: beige.
    pub const DOUGH: [u8; 3] = [222, 196, 150];
    /// A tool: green.
    pub const TOOL: [u8; 3] = [70, 160, 95];
    /// The arm: light blue-grey.
    pub const ARM: [u8; 3] = [200, 208, 220];
    /// The table: blue-grey.
    pub const TABLE: [u8; 3] = [92, 104, 128];
    /// The dumpling's filling: the purple of a taro or red-bean paste (of hue over 80 degrees: perception's dough
    /// segmentation leaves it out).
    pub const FILLING: [u8; 3] = [120, 60, 140];
}

/// The table as the cameras see it: a square plane; beyond it they see nothing (no reading).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TableTop {
    /// Height of the top, m.
    pub height: f32,
    /// Centre of the square in x, y, m.
    pub centre: [f32; 2],
    /// Half side of the square, m.
    pub half: f32,
}

impl Default for TableTop {
    /// The cell's table: a 1.2 m square around the dough, its top at z = 0.
    fn default() -> Self {
        Self { height: 0.0, centre: crate::scene::DOUGH_CENTRE, half: 0.6 }
    }
}

/// What moves in front of the cameras: coloured meshes (the dough's true surface, the tools, the arm).
#[derive(Clone, Debug, Default)]
pub struct View {
    /// The meshes.
    pub meshes: Vec<Painted>,
}

impl View {
    /// The dough's true surface from its particles (spaced about `spacing` apart).
    pub fn of_dough(positions: &[Vector3<f32>], spacing: f32) -> Self {
        Self::of_dough_and_bodies(positions, spacing, &[])
    }

    /// The dough of the solver `sim` and its rigid bodies (the tools) as green meshes.
    pub fn of_sim(sim: &Mpm) -> Self {
        Self::of_dough_and_bodies(sim.positions(), sim.particle_volume().cbrt(), &sim.bodies)
    }

    fn of_dough_and_bodies(positions: &[Vector3<f32>], spacing: f32, bodies: &[RigidBoundary]) -> Self {
        let mesh = dough_surface(positions, spacing);
        Self {
            meshes: std::iter::once(Painted { mesh, color: colors::DOUGH })
                .chain(bodies.iter().filter_map(body_mesh).map(|mesh| Painted { mesh, color: colors::TOOL }))
                .collect(),
        }
    }
}

/// The world-frame triangle mesh of a rigid body's shape (boxes, balls, cylinders, capsules, cones, convex
/// polyhedra, triangle meshes and compounds of them); `None` for a shape with no surface to draw (a half-space).
pub fn body_mesh(b: &RigidBoundary) -> Option<TriMeshData> {
    shape_mesh(b.shape.as_ref(), &b.pose)
}

fn shape_mesh(shape: &dyn parry3d::shape::Shape, pose: &parry3d::math::Pose) -> Option<TriMeshData> {
    use parry3d::shape::TypedShape;
    const SEGMENTS: u32 = 48;
    let (v, i) = match shape.as_typed_shape() {
        TypedShape::Cuboid(s) => s.to_trimesh(),
        TypedShape::Ball(s) => s.to_trimesh(SEGMENTS, SEGMENTS / 2),
        TypedShape::Cylinder(s) => s.to_trimesh(SEGMENTS),
        TypedShape::Capsule(s) => s.to_trimesh(SEGMENTS, SEGMENTS / 2),
        TypedShape::Cone(s) => s.to_trimesh(SEGMENTS),
        TypedShape::ConvexPolyhedron(s) => s.to_trimesh(),
        TypedShape::TriMesh(s) => (s.vertices().to_vec(), s.indices().to_vec()),
        TypedShape::Compound(c) => {
            let mut out = TriMeshData { vertices: Vec::new(), indices: Vec::new() };
            for (p, s) in c.shapes() {
                if let Some(m) = shape_mesh(s.as_ref(), &(*pose * *p)) {
                    out.append(&m);
                }
            }
            return (!out.indices.is_empty()).then_some(out);
        }
        _ => return None,
    };
    let vertices = v
        .iter()
        .map(|&p| {
            let w = pose.transform_point(p);
            Point3::new(w.x, w.y, w.z)
        })
        .collect();
    Some(TriMeshData { vertices, indices: i })
}

/// The errors of the depth sensor (see the module docs). [`DepthSensor::ideal`] has none.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DepthSensor {
    /// Stereo baseline, m.
    pub baseline_m: f32,
    /// Disparity error, px (0: no depth noise).
    pub subpixel: f32,
    /// Surfaces seen at a cosine below this are holes, with a probability rising to 1 at grazing.
    pub grazing_cos: f32,
    /// Probability of a random dropout per pixel.
    pub dropout: f32,
    /// Probability that a pixel on a depth edge (a jump over `edge_m`) reads a depth between its two sides.
    pub flying_pixels: f32,
    /// The depth jump that makes an edge, m.
    pub edge_m: f32,
    /// No reading nearer than this, m.
    pub min_range_m: f32,
    /// No reading beyond this, m.
    pub max_range_m: f32,
    /// Colour noise, +- this much per channel.
    pub color_noise: u8,
    /// Seed of every random draw.
    pub seed: u64,
}

impl DepthSensor {
    /// A RealSense D415 (baseline 55 mm, subpixel 0.08, minimum range 0.16 m).
    pub fn d415(seed: u64) -> Self {
        Self {
            baseline_m: 0.055,
            subpixel: 0.08,
            grazing_cos: 0.12,
            dropout: 0.003,
            flying_pixels: 0.3,
            edge_m: 0.02,
            min_range_m: 0.16,
            max_range_m: 3.0,
            color_noise: 6,
            seed,
        }
    }

    /// Exact depth (still quantised to millimetres in the frame) and colours: the ground-truth view.
    pub fn ideal() -> Self {
        Self { subpixel: 0.0, grazing_cos: 0.0, dropout: 0.0, flying_pixels: 0.0, color_noise: 0, ..Self::d415(0) }
    }

    /// Depth noise (standard deviation) at depth `z` for a camera of focal length `fx` px.
    pub fn sigma(&self, z: f32, fx: f32) -> f32 {
        z * z * self.subpixel / (fx * self.baseline_m)
    }
}

/// The cameras of a cell, with what each sees of the table when nothing is in front of it (drawn once: the
/// cameras and the table do not move).
#[derive(Clone)]
pub struct Rig {
    cameras: Vec<Camera>,
    table: TableTop,
    background: Vec<Buffers>,
}

impl std::fmt::Debug for Rig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Rig").field("cameras", &self.cameras).field("table", &self.table).finish()
    }
}

impl Rig {
    /// A rig of the given cameras over the table.
    pub fn new(cameras: Vec<Camera>, table: TableTop) -> Self {
        let background = cameras.par_iter().map(|c| table_buffers(c, &table)).collect();
        Self { cameras, table, background }
    }

    /// The cell's rig: [`corner_cameras`] around the dough's place over the cell's table.
    pub fn corners(width: u32, height: u32) -> Self {
        let c = crate::scene::DOUGH_CENTRE;
        Self::new(corner_cameras(Point3::new(c[0], c[1], 0.0), width, height), TableTop::default())
    }

    /// The cameras.
    pub fn cameras(&self) -> &[Camera] {
        &self.cameras
    }

    /// The table.
    pub fn table(&self) -> &TableTop {
        &self.table
    }

    /// Renders every camera (in parallel) and returns the frame.
    pub fn render(
        &self,
        view: &View,
        sensor: &DepthSensor,
        timestamp_s: f64,
        frame_id: u64,
        robot: Option<RobotSnapshot>,
    ) -> CameraFrame {
        let views = (&self.cameras, &self.background)
            .into_par_iter()
            .enumerate()
            .map(|(i, (cam, bg))| render_camera(i as u64, cam, bg.clone(), view, sensor))
            .collect();
        CameraFrame { timestamp_s, frame_id, views, robot }
    }
}

/// splitmix64: a well-mixed u64 from a key.
fn hash(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// Four uniforms in [0, 1) (16 bits each) from a key.
fn uniforms(key: u64) -> [f32; 4] {
    let h = hash(key);
    std::array::from_fn(|i| ((h >> (16 * i)) & 0xFFFF) as f32 * (1.0 / 65536.0))
}

/// A standard normal draw, near enough for sensor noise, and a fourth uniform: the sum of three 16-bit uniforms
/// (Irwin-Hall), centred and scaled to unit variance (no tails beyond 3 sigma).
fn gaussian_and_uniform(key: u64) -> (f32, f32) {
    let u = uniforms(key);
    ((u[0] + u[1] + u[2] - 1.5) * 2.0, u[3])
}

/// The z-buffer of one camera: depth along the optical axis (infinity: nothing), the shaded colour and the cosine
/// between the surface normal and the view ray.
#[derive(Clone)]
struct Buffers {
    depth: Vec<f32>,
    color: Vec<[u8; 3]>,
    cos: Vec<f32>,
}

fn shade(c: [u8; 3], cos: f32) -> [u8; 3] {
    let k = 0.45 + 0.55 * cos.clamp(0.0, 1.0);
    c.map(|v| (v as f32 * k + 0.5) as u8) // at most 255.5: the cast saturates
}

fn render_camera(index: u64, cam: &Camera, mut b: Buffers, view: &View, sensor: &DepthSensor) -> CameraView {
    let k = cam.intrinsics;
    let camera_from_world = cam.world_from_camera.inverse();
    for m in &view.meshes {
        let v: Vec<Point3<f32>> = m.mesh.vertices.iter().map(|p| camera_from_world * p).collect();
        for t in &m.mesh.indices {
            raster_triangle(&k, [v[t[0] as usize], v[t[1] as usize], v[t[2] as usize]], m.color, &mut b);
        }
    }
    let (depth_mm, color) = sense(index, &k, &b, sensor);
    CameraView { name: cam.name.clone(), intrinsics: k, world_from_camera: cam.world_from_camera, depth_mm, color }
}

/// What a camera sees of the table with nothing in front of it: the plane ray by ray (the ray of pixel (x, y) is
/// linear in x along a row), with a faint checker texture so that it is not one flat colour.
fn table_buffers(cam: &Camera, table: &TableTop) -> Buffers {
    let k = cam.intrinsics;
    let (w, h) = (k.width as usize, k.height as usize);
    let mut b = Buffers { depth: vec![f32::INFINITY; w * h], color: vec![[0; 3]; w * h], cos: vec![0.0; w * h] };
    let r = cam.world_from_camera.rotation.to_rotation_matrix();
    let o = cam.world_from_camera.translation.vector;
    let step = r * Vector3::new(1.0 / k.fx, 0.0, 0.0);
    for y in 0..h {
        let mut dw = r * Vector3::new((0.5 - k.cx) / k.fx, (y as f32 + 0.5 - k.cy) / k.fy, 1.0);
        for x in 0..w {
            let here = dw;
            dw += step;
            if here.z >= -1e-6 {
                continue;
            }
            let t = (table.height - o.z) / here.z; // the depth along the optical axis: the ray's camera z is 1
            let (u, v) = (o.x + here.x * t - table.centre[0], o.y + here.y * t - table.centre[1]);
            if !(t > 0.0 && u.abs() <= table.half && v.abs() <= table.half) {
                continue;
            }
            let i = y * w + x;
            let cos = (-here.z / here.norm()).min(1.0);
            // squares of 5 cm (u, v >= -half, so the truncation is a floor)
            let squares = ((u + table.half) * 20.0) as i64 + ((v + table.half) * 20.0) as i64;
            let base = if squares % 2 == 0 { colors::TABLE } else { TABLE_DARK };
            b.depth[i] = t;
            b.color[i] = shade(base, cos);
            b.cos[i] = cos;
        }
    }
    b
}

/// The table's darker squares.
const TABLE_DARK: [u8; 3] = [86, 98, 120];

/// One triangle in camera coordinates into the z-buffer: pixel centres inside it (edge functions), depth from the
/// interpolated 1 / z (perspective-correct). Triangles reaching behind the near plane are skipped.
fn raster_triangle(k: &CameraIntrinsics, t: [Point3<f32>; 3], color: [u8; 3], b: &mut Buffers) {
    const NEAR: f32 = 0.05;
    if t.iter().any(|p| !(p.z > NEAR)) {
        return;
    }
    let n = (t[1] - t[0]).cross(&(t[2] - t[0]));
    let centroid = (t[0].coords + t[1].coords + t[2].coords) / 3.0;
    let nn = n.norm() * centroid.norm();
    if !(nn > 0.0) {
        return;
    }
    let cos = (n.dot(&centroid).abs() / nn).min(1.0);
    let shaded = shade(color, cos);
    let s: [[f32; 3]; 3] = t.map(|p| [k.fx * p.x / p.z + k.cx, k.fy * p.y / p.z + k.cy, 1.0 / p.z]);
    let edge = |a: [f32; 3], b: [f32; 3], x: f32, y: f32| (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0]);
    let area = edge(s[0], s[1], s[2][0], s[2][1]);
    if area.abs() < 1e-9 {
        return;
    }
    let (w, h) = (k.width as f32, k.height as f32);
    let x0 = s.iter().map(|p| p[0]).fold(f32::MAX, f32::min).floor().max(0.0);
    let x1 = s.iter().map(|p| p[0]).fold(f32::MIN, f32::max).ceil().min(w - 1.0);
    let y0 = s.iter().map(|p| p[1]).fold(f32::MAX, f32::min).floor().max(0.0);
    let y1 = s.iter().map(|p| p[1]).fold(f32::MIN, f32::max).ceil().min(h - 1.0);
    if x0 > x1 || y0 > y1 {
        return;
    }
    let inv_area = 1.0 / area;
    let width = k.width as usize;
    for y in y0 as usize..=y1 as usize {
        let py = y as f32 + 0.5;
        for x in x0 as usize..=x1 as usize {
            let px = x as f32 + 0.5;
            let b0 = edge(s[1], s[2], px, py) * inv_area;
            let b1 = edge(s[2], s[0], px, py) * inv_area;
            let b2 = 1.0 - b0 - b1;
            if b0 < 0.0 || b1 < 0.0 || b2 < 0.0 {
                continue;
            }
            let z = 1.0 / (b0 * s[0][2] + b1 * s[1][2] + b2 * s[2][2]);
            let i = y * width + x;
            if z < b.depth[i] {
                b.depth[i] = z;
                b.color[i] = shaded;
                b.cos[i] = cos;
            }
        }
    }
}

/// The sensor model over a z-buffer: millimetre depth (0 = no reading) and colours.
fn sense(index: u64, k: &CameraIntrinsics, b: &Buffers, s: &DepthSensor) -> (Vec<u16>, Vec<[u8; 3]>) {
    let (w, h) = (k.width as usize, k.height as usize);
    let key0 = hash(s.seed ^ index.wrapping_mul(0xA24B_AED4_963E_E407));
    let mut depth = vec![0u16; w * h];
    let mut color = vec![[0u8; 3]; w * h];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let key = key0 ^ (i as u64).wrapping_mul(0x9FB2_1C65_1E98_DF25);
            let [u_hole, u_drop, u_fly, u_mix] = uniforms(key);
            let (gauss, u_color) = gaussian_and_uniform(key ^ 0x0F0F_0F0F_0F0F_0F0F);
            let noise = (u_color * (2 * s.color_noise as u32 + 1) as f32) as i32 - s.color_noise as i32;
            color[i] = b.color[i].map(|c| (c as i32 + noise).clamp(0, 255) as u8);
            let mut z = b.depth[i];
            if !z.is_finite() {
                continue;
            }
            // a mixed pixel on a depth edge, towards the far side of its right or lower neighbour
            if u_fly < s.flying_pixels {
                let far = [(x + 1 < w).then(|| b.depth[i + 1]), (y + 1 < h).then(|| b.depth[i + w])]
                    .into_iter()
                    .flatten()
                    .find(|&n| (n - z).abs() > s.edge_m);
                if let Some(n) = far {
                    z = if n.is_finite() { z + (n - z) * u_mix } else { z * (1.0 + 0.2 * u_mix) };
                }
            }
            let grazing = b.cos[i] < s.grazing_cos && u_hole * s.grazing_cos > b.cos[i];
            if grazing || u_drop < s.dropout {
                continue;
            }
            if s.subpixel > 0.0 {
                z += gauss * s.sigma(z, k.fx);
            }
            if z < s.min_range_m || z > s.max_range_m {
                continue;
            }
            depth[i] = (z * 1000.0 + 0.5) as u16; // at most 3000.5 mm
        }
    }
    (depth, color)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn down_camera(w: u32, h: u32) -> Camera {
        let c = Point3::new(0.39, -0.06, 0.0);
        Camera::look_at("top", CameraIntrinsics::d415(w, h), Point3::new(c.x, c.y, 0.5), c)
    }

    fn rig(cam: Camera) -> Rig {
        Rig::new(vec![cam], TableTop { height: 0.0, centre: [0.39, -0.06], half: 0.3 })
    }

    #[test]
    fn look_at_points_the_optical_axis_at_the_target() {
        let cam = &corner_cameras(Point3::new(0.39, -0.06, 0.0), 64, 36)[2];
        let axis = cam.world_from_camera * Vector3::z();
        let to = (Vector3::new(0.39, -0.06, 0.0) - cam.world_from_camera.translation.vector).normalize();
        assert!((axis - to).norm() < 1e-5, "{axis} vs {to}");
        // image down is world down-ish: the camera's +y has a negative world z
        assert!((cam.world_from_camera * Vector3::y()).z < 0.0);
    }

    #[test]
    fn a_box_seen_from_above_reads_its_top_and_the_table_around_it() {
        let cam = down_camera(160, 90);
        let top = 0.03;
        let mesh = TriMeshData::cuboid(Point3::new(0.39, -0.06, top / 2.0), Vector3::new(0.02, 0.02, top / 2.0));
        let view = View { meshes: vec![Painted { mesh, color: colors::TOOL }] };
        let f = rig(cam).render(&view, &DepthSensor::ideal(), 0.0, 0, None);
        let v = &f.views[0];
        let at = |x: usize, y: usize| v.depth_mm[y * 160 + x];
        assert_eq!(at(80, 45), 470, "the box top, 0.5 - 0.03 m");
        assert_eq!(at(20, 45), 500, "the table beside it");
        assert_eq!(at(2, 45), 0, "beyond the table: no reading");
        assert!(v.color[45 * 160 + 80][1] > v.color[45 * 160 + 80][0], "the box is green");
        // the box spans 4 cm at 0.47 m: 4 / 47 * fx px
        let across = (0..160).filter(|&x| at(x, 45) == 470).count() as f32;
        let want = 0.04 / 0.47 * v.intrinsics.fx;
        assert!((across - want).abs() <= 2.0, "{across} px vs {want}");
    }

    #[test]
    fn the_sensor_model_is_seeded_and_as_noisy_as_a_d415() {
        let cam = down_camera(160, 90);
        let (rig, view) = (rig(cam.clone()), View::default());
        let mut s = DepthSensor::d415(7);
        s.dropout = 0.0;
        let a = rig.render(&view, &s, 0.0, 0, None);
        let b = rig.render(&view, &s, 0.0, 0, None);
        assert_eq!(a, b, "same seed, same images");
        s.seed = 8;
        let c = rig.render(&view, &s, 0.0, 0, None);
        assert_ne!(a.views[0].depth_mm, c.views[0].depth_mm);
        // noise of the flat table at 0.5 m, against the exact depth
        let exact = rig.render(&view, &DepthSensor::ideal(), 0.0, 0, None);
        let d: Vec<f32> = a.views[0]
            .depth_mm
            .iter()
            .zip(&exact.views[0].depth_mm)
            .filter(|(a, e)| **a > 0 && **e > 0)
            .map(|(a, e)| *a as f32 - *e as f32)
            .collect();
        let rms = (d.iter().map(|x| x * x).sum::<f32>() / d.len() as f32).sqrt();
        let want = s.sigma(0.5, cam.intrinsics.fx) * 1000.0; // mm, plus the quantisation's own ~0.4 mm
        assert!(rms > 0.8 * want && rms < 1.3 * (want * want + 0.17).sqrt(), "rms {rms} mm vs sigma {want} mm");
    }
}
