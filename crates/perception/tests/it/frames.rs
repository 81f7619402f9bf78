//! A camera frame on disk, end to end: render a known dough into four depth/colour images, write the frame
//! directory, read it back and perceive it.
use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use robocook_core::frame::{CameraFrame, CameraIntrinsics, CameraView, read_frame, write_frame};
use robocook_perception::{Perception, PerceptionParams};

/// A dome of dough (half ellipsoid 3 x 2.5 x 2 cm) at the reference workspace centre, densely sampled.
fn dome() -> Vec<Point3<f32>> {
    let mut pts = Vec::new();
    let n = 400;
    for i in 0..n {
        for j in 0..n / 2 {
            let th = std::f32::consts::TAU * i as f32 / n as f32;
            let ph = std::f32::consts::FRAC_PI_2 * j as f32 / (n / 2) as f32;
            pts.push(Point3::new(
                0.40 + 0.03 * ph.cos() * th.cos(),
                -0.10 + 0.025 * ph.cos() * th.sin(),
                0.02 * ph.sin(),
            ));
        }
    }
    pts
}

fn look_at(cam: Point3<f32>, target: Point3<f32>) -> Isometry3<f32> {
    let z = (target - cam).normalize();
    let x = z.cross(&Vector3::z()).normalize();
    let y = z.cross(&x);
    let rot = Rotation3::from_basis_unchecked(&[x, y, z]);
    Isometry3::from_parts(Translation3::from(cam.coords), UnitQuaternion::from_rotation_matrix(&rot))
}

/// Splats world points into a camera with a z-buffer: beige dough, grey table behind it.
fn render(name: &str, world_from_camera: Isometry3<f32>, dough: &[Point3<f32>]) -> CameraView {
    let k = CameraIntrinsics::d415(320, 180);
    let (w, h) = (k.width as usize, k.height as usize);
    let mut depth = vec![u16::MAX; w * h];
    let mut color = vec![[0u8; 3]; w * h];
    let camera_from_world = world_from_camera.inverse();
    let mut splat = |p: &Point3<f32>, c: [u8; 3]| {
        let q = camera_from_world * p;
        if q.z <= 0.05 {
            return;
        }
        let (u, v) = (k.fx * q.x / q.z + k.cx - 0.5, k.fy * q.y / q.z + k.cy - 0.5);
        let (u, v) = (u.round(), v.round());
        if u < 0.0 || v < 0.0 || u >= w as f32 || v >= h as f32 {
            return;
        }
        let id = v as usize * w + u as usize;
        let d = (q.z * 1000.0).round() as u16;
        if d < depth[id] {
            depth[id] = d;
            color[id] = c;
        }
    };
    for x in 0..300 {
        for y in 0..300 {
            splat(&Point3::new(0.25 + 0.001 * x as f32, -0.25 + 0.001 * y as f32, 0.0), [128, 132, 148]);
        }
    }
    for p in dough {
        splat(p, [230, 194, 122]);
    }
    for d in depth.iter_mut() {
        if *d == u16::MAX {
            *d = 0;
        }
    }
    CameraView { name: name.into(), intrinsics: k, world_from_camera, depth_mm: depth, color }
}

#[test]
fn a_rendered_frame_round_trips_and_perceives() {
    let dough = dome();
    let target = Point3::new(0.40, -0.10, 0.01);
    let views: Vec<CameraView> = [(1.0f32, 1.0f32), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
        .iter()
        .enumerate()
        .map(|(i, (sx, sy))| {
            let cam = Point3::new(0.40 + 0.3 * sx, -0.10 + 0.3 * sy, 0.35);
            render(&format!("cam{i}"), look_at(cam, target), &dough)
        })
        .collect();
    let frame = CameraFrame { timestamp_s: 0.0, frame_id: 1, views, robot: None };
    let dir = tempfile::tempdir().unwrap();
    write_frame(dir.path(), &frame).unwrap();
    let back = read_frame(dir.path()).unwrap();
    assert_eq!(back.views.len(), 4);
    let out = Perception::new(PerceptionParams::default()).unwrap().perceive_frame(&back).unwrap();
    assert_eq!(out.particles.len(), 300);
    assert!(out.timings.iter().any(|t| t.stage == "depth_to_points"));
    // the particles lie on the dome (its top and sides) or its base, within a few millimetres
    let mut base_and_dome = dough.clone();
    for i in 0..60 {
        for j in 0..50 {
            let p = Point3::new(0.37 + 0.001 * i as f32, -0.125 + 0.001 * j as f32, 0.0);
            if ((p.x - 0.40) / 0.03).powi(2) + ((p.y + 0.10) / 0.025).powi(2) <= 1.0 {
                base_and_dome.push(p);
            }
        }
    }
    let d = robocook_graph::metrics::one_way_mean_nearest(&out.particles, &base_and_dome);
    println!("rendered frame: particles {d:.4} m from the dough on average");
    assert!(d < 0.003, "particles are {d} m from the rendered dough on average");
}
