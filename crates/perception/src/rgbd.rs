//! From RGB-D images to one coloured cloud in the world: depth to points, fusion of the cameras, crop, colour
//! segmentation.
use crate::PerceptionError;
use nalgebra::{Point3, Vector3};
use rayon::prelude::*;
use robocook_core::PointCloud;
use robocook_core::frame::ViewRef;

/// Back-projects one depth image to points in the camera's optical frame, with the registered colours.
/// Pixels with depth 0 (no reading) or beyond `max_depth_m` are skipped.
pub fn depth_to_points(view: &ViewRef<'_>, max_depth_m: f32) -> Result<PointCloud, PerceptionError> {
    let k = view.intrinsics;
    let n = (k.width * k.height) as usize;
    if view.depth_mm.len() != n || view.color.len() != n {
        return Err(PerceptionError::BadCamera {
            camera: view.name.to_string(),
            reason: format!(
                "{} depth and {} colour pixels for {}x{}",
                view.depth_mm.len(),
                view.color.len(),
                k.width,
                k.height
            ),
        });
    }
    let w = k.width as usize;
    // per image row: its points and their colours
    type Row = (Vec<Point3<f32>>, Vec<[f32; 3]>);
    let rows: Vec<Row> = (0..k.height as usize)
        .into_par_iter()
        .map(|v| {
            let mut pts = Vec::new();
            let mut cols = Vec::new();
            for u in 0..w {
                let d = view.depth_mm[v * w + u];
                if d == 0 {
                    continue;
                }
                let z = d as f32 * 1e-3;
                if z > max_depth_m {
                    continue;
                }
                pts.push(Point3::new((u as f32 + 0.5 - k.cx) / k.fx * z, (v as f32 + 0.5 - k.cy) / k.fy * z, z));
                let c = view.color[v * w + u];
                cols.push([c[0] as f32 / 255.0, c[1] as f32 / 255.0, c[2] as f32 / 255.0]);
            }
            (pts, cols)
        })
        .collect();
    let mut points = Vec::new();
    let mut colors = Vec::new();
    for (p, c) in rows {
        points.extend(p);
        colors.extend(c);
    }
    Ok(PointCloud::with_colors(points, colors))
}

/// Fuses per-camera clouds (each in its optical frame) into one world cloud: `world_from_camera * p` for each.
pub fn fuse(clouds_in_camera: &[(PointCloud, nalgebra::Isometry3<f32>)]) -> PointCloud {
    use rayon::prelude::*;
    // Written once into buffers of the final size, in parallel: the merged cloud of four 1280x720 views is ~200k
    // points, and growing it view by view from transformed copies cost ~5x more.
    let total: usize = clouds_in_camera.iter().map(|(c, _)| c.len()).sum();
    let all = |f: fn(&PointCloud) -> bool| !clouds_in_camera.is_empty() && clouds_in_camera.iter().all(|(c, _)| f(c));
    let mut points = vec![Point3::origin(); total];
    let mut colors = all(|c| c.colors.is_some()).then(|| Vec::with_capacity(total));
    let mut normals = all(|c| c.normals.is_some()).then(|| vec![nalgebra::Vector3::zeros(); total]);
    let mut at = 0;
    for (c, world_from_camera) in clouds_in_camera {
        let n = c.len();
        points[at..at + n].par_chunks_mut(4096).zip(c.points.par_chunks(4096)).for_each(|(out, src)| {
            for (o, p) in out.iter_mut().zip(src) {
                *o = world_from_camera * p;
            }
        });
        if let (Some(out), Some(src)) = (colors.as_mut(), &c.colors) {
            out.extend_from_slice(src);
        }
        if let (Some(out), Some(src)) = (normals.as_mut(), &c.normals) {
            for (o, v) in out[at..at + n].iter_mut().zip(src) {
                *o = world_from_camera * v;
            }
        }
        at += n;
    }
    PointCloud { points, colors, normals }
}

/// [`fuse`] and then [`crop`] to `[lo, hi]` in one pass: each camera's points transformed and tested in parallel
/// chunks, only those inside the box written (the four views' ~200k points are never stored; about a fifth of them
/// lie in the workspace). The same points in the same order as `crop(&fuse(..), lo, hi)`.
pub fn fuse_cropped(
    clouds_in_camera: &[(PointCloud, nalgebra::Isometry3<f32>)],
    lo: Point3<f32>,
    hi: Point3<f32>,
) -> PointCloud {
    use rayon::prelude::*;
    const CHUNK: usize = 8192;
    let all = |f: fn(&PointCloud) -> bool| !clouds_in_camera.is_empty() && clouds_in_camera.iter().all(|(c, _)| f(c));
    let (with_colors, with_normals) = (all(|c| c.colors.is_some()), all(|c| c.normals.is_some()));
    let inside =
        |p: &Point3<f32>| (p.x >= lo.x) & (p.x <= hi.x) & (p.y >= lo.y) & (p.y <= hi.y) & (p.z >= lo.z) & (p.z <= hi.z);
    // (camera, first point) of every chunk, so that all chunks of all cameras share the pool
    let chunks: Vec<(usize, usize)> = clouds_in_camera
        .iter()
        .enumerate()
        .flat_map(|(c, (cloud, _))| (0..cloud.len()).step_by(CHUNK).map(move |s| (c, s)))
        .collect();
    let parts: Vec<PointCloud> = chunks
        .par_iter()
        .map(|&(c, s)| {
            let (cloud, world_from_camera) = &clouds_in_camera[c];
            let e = (s + CHUNK).min(cloud.len());
            let mut part = PointCloud {
                points: Vec::new(),
                colors: with_colors.then(Vec::new),
                normals: with_normals.then(Vec::new),
            };
            for i in s..e {
                let p = world_from_camera * cloud.points[i];
                if inside(&p) {
                    part.points.push(p);
                    if let (Some(out), Some(src)) = (part.colors.as_mut(), &cloud.colors) {
                        out.push(src[i]);
                    }
                    if let (Some(out), Some(src)) = (part.normals.as_mut(), &cloud.normals) {
                        out.push(world_from_camera * src[i]);
                    }
                }
            }
            part
        })
        .collect();
    let total = parts.iter().map(|p| p.len()).sum();
    let mut out = PointCloud {
        points: Vec::with_capacity(total),
        colors: with_colors.then(|| Vec::with_capacity(total)),
        normals: with_normals.then(|| Vec::with_capacity(total)),
    };
    for p in parts {
        out.points.extend_from_slice(&p.points);
        if let (Some(o), Some(c)) = (out.colors.as_mut(), &p.colors) {
            o.extend_from_slice(c);
        }
        if let (Some(o), Some(n)) = (out.normals.as_mut(), &p.normals) {
            o.extend_from_slice(n);
        }
    }
    out
}

/// Keeps the points inside the axis-aligned box `[lo, hi]` (inclusive).
pub fn crop(cloud: &PointCloud, lo: Point3<f32>, hi: Point3<f32>) -> PointCloud {
    use rayon::prelude::*;
    let keep: Vec<bool> = cloud
        .points
        .par_iter()
        .with_min_len(4096)
        .map(|p| (p.x >= lo.x) & (p.x <= hi.x) & (p.y >= lo.y) & (p.y <= hi.y) & (p.z >= lo.z) & (p.z <= hi.z))
        .collect();
    cloud.select(&keep)
}

/// HSV of an RGB colour in [0, 1]: hue in degrees [0, 360), saturation and value in [0, 1].
pub fn rgb_to_hsv(c: [f32; 3]) -> (f32, f32, f32) {
    let (r, g, b) = (c[0], c[1], c[2]);
    let mx = r.max(g).max(b);
    let mn = r.min(g).min(b);
    let d = mx - mn;
    let s = if mx > 0.0 { d / mx } else { 0.0 };
    let h = if d <= 0.0 {
        0.0
    } else if mx == r {
        60.0 * ((g - b) / d).rem_euclid(6.0)
    } else if mx == g {
        60.0 * ((b - r) / d + 2.0)
    } else {
        60.0 * ((r - g) / d + 4.0)
    };
    (h, s, mx)
}

/// Colour thresholds that pick the dough.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColorThresholds {
    /// Keep hue <= this, degrees (the reference's HSV range reduces to 80).
    pub hue_max_deg: f32,
    /// Keep saturation >= this (0 in the reference).
    pub saturation_min: f32,
    /// Keep value (brightness) >= this (0 in the reference).
    pub value_min: f32,
}

impl Default for ColorThresholds {
    fn default() -> Self {
        Self { hue_max_deg: 80.0, saturation_min: 0.0, value_min: 0.0 }
    }
}

/// Keeps the dough-coloured points; the result has no colours.
pub fn segment_by_color(cloud: &PointCloud, t: &ColorThresholds) -> Result<PointCloud, PerceptionError> {
    let colors = cloud.colors.as_ref().ok_or(PerceptionError::MissingColors)?;
    let keep: Vec<bool> = colors
        .iter()
        .map(|&c| {
            let (h, s, v) = rgb_to_hsv(c);
            h <= t.hue_max_deg && s >= t.saturation_min && v >= t.value_min
        })
        .collect();
    let mut out = cloud.select(&keep);
    out.colors = None;
    Ok(out)
}

/// Points of the unit normal `n` flipped, where needed, to point away from `center`.
pub fn orient_away(points: &[Point3<f32>], normals: &mut [Vector3<f32>], center: &Point3<f32>) {
    for (p, n) in points.iter().zip(normals.iter_mut()) {
        if n.dot(&(p - center)) < 0.0 {
            *n = -*n;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use robocook_core::frame::{CameraIntrinsics, CameraView};

    #[test]
    fn hsv_matches_known_values() {
        assert_eq!(rgb_to_hsv([1.0, 0.0, 0.0]).0, 0.0);
        assert!((rgb_to_hsv([0.0, 1.0, 0.0]).0 - 120.0).abs() < 1e-4);
        assert!((rgb_to_hsv([0.0, 0.0, 1.0]).0 - 240.0).abs() < 1e-4);
        let (h, s, v) = rgb_to_hsv([0.9, 0.76, 0.48]);
        assert!((h - 40.0).abs() < 0.1 && (s - 0.4667).abs() < 1e-3 && (v - 0.9).abs() < 1e-6);
    }

    #[test]
    fn fused_crop_is_crop_of_fuse() {
        // two cameras of 20k points each (more than one chunk), colours and normals along
        let cam = |seed: u32, n: usize| {
            let pts: Vec<Point3<f32>> = (0..n)
                .map(|i| {
                    let f = (i as u32 * 7 + seed * 131) as f32;
                    Point3::new((f * 0.37).sin() * 0.2, (f * 0.71).cos() * 0.2, 0.5 + (f * 1.13).sin() * 0.1)
                })
                .collect();
            let cols = (0..n).map(|i| [i as f32 / n as f32, 0.5, seed as f32]).collect();
            let mut c = PointCloud::with_colors(pts, cols);
            c.normals = Some((0..n).map(|i| Vector3::new(0.0, (i as f32).sin(), 1.0).normalize()).collect());
            let pose = nalgebra::Isometry3::new(Vector3::new(0.1, 0.0, 0.6), Vector3::new(3.0, 0.2, 0.1));
            (c, pose)
        };
        let clouds = [cam(1, 20_000), cam(2, 9_000)];
        let (lo, hi) = (Point3::new(-0.05, -0.1, 0.0), Point3::new(0.2, 0.15, 0.3));
        let want = crop(&fuse(&clouds), lo, hi);
        let got = fuse_cropped(&clouds, lo, hi);
        assert!(want.len() > 1000 && want.len() < 29_000, "{} points in the box", want.len());
        assert_eq!(got.points, want.points);
        assert_eq!(got.colors, want.colors);
        assert_eq!(got.normals, want.normals);
        // colours only where every camera has them
        let bare = [clouds[0].clone(), (PointCloud::from_points(clouds[1].0.points.clone()), clouds[1].1)];
        assert!(fuse_cropped(&bare, lo, hi).colors.is_none());
    }

    #[test]
    fn depth_pixel_back_projects_on_its_ray() {
        let k = CameraIntrinsics { width: 4, height: 2, fx: 100.0, fy: 100.0, cx: 2.0, cy: 1.0 };
        let mut depth = vec![0u16; 8];
        depth[3] = 500; // u = 3, v = 0
        let view = CameraView {
            name: "c".into(),
            intrinsics: k,
            world_from_camera: nalgebra::Isometry3::identity(),
            depth_mm: depth,
            color: vec![[255, 0, 0]; 8],
        };
        let c = depth_to_points(&view.as_view_ref(), 5.0).unwrap();
        assert_eq!(c.len(), 1);
        let p = c.points[0];
        assert!(
            (p.z - 0.5).abs() < 1e-6
                && (p.x - 1.5 / 100.0 * 0.5).abs() < 1e-6
                && (p.y + 0.5 / 100.0 * 0.5).abs() < 1e-6
        );
        let bad = CameraView { depth_mm: vec![0; 3], ..view };
        assert!(matches!(depth_to_points(&bad.as_view_ref(), 5.0), Err(PerceptionError::BadCamera { .. })));
    }
}
