//! Pictures of particle sets: a top view (x right, y up) and a side view (x right, z up) side by side, as PNG.
use anyhow::{Context, Result};
use nalgebra::Point3;
use std::path::Path;

/// One set to draw and its colour.
pub struct Layer<'a> {
    /// Points, world frame, m.
    pub points: &'a [Point3<f32>],
    /// RGB.
    pub color: [u8; 3],
}

const PANEL: u32 = 480;
const MARGIN: f32 = 0.01;

/// Writes `top | side` views of the layers to `path`, with a shared scale (pixels per metre) so shapes compare.
pub fn write_views(path: &Path, layers: &[Layer<'_>]) -> Result<()> {
    let all: Vec<Point3<f32>> = layers.iter().flat_map(|l| l.points.iter().copied()).collect();
    let (lo, hi) = robocook_core::point_cloud::bounds(&all).context("nothing to draw")?;
    let span = (hi - lo).max() + 2.0 * MARGIN;
    let scale = (PANEL as f32 - 20.0) / span;
    let mut img = image::RgbImage::from_pixel(2 * PANEL, PANEL, image::Rgb([250, 250, 250]));
    for x in 0..PANEL {
        img.put_pixel(PANEL, x.min(PANEL - 1), image::Rgb([180, 180, 180]));
    }
    let cx = 0.5 * (lo.x + hi.x);
    let cy = 0.5 * (lo.y + hi.y);
    for layer in layers {
        for p in layer.points {
            // top view: x right, y up, centred
            let u = (PANEL as f32 / 2.0 + (p.x - cx) * scale) as i64;
            let v = (PANEL as f32 / 2.0 - (p.y - cy) * scale) as i64;
            dot(&mut img, u, v, layer.color);
            // side view: x right, z up, the table at the bottom
            let u = (PANEL as f32 * 1.5 + (p.x - cx) * scale) as i64;
            let v = (PANEL as f32 - 20.0 - (p.z - lo.z.min(0.0)) * scale) as i64;
            dot(&mut img, u, v, layer.color);
        }
    }
    img.save(path).with_context(|| format!("writing {}", path.display()))
}

fn dot(img: &mut image::RgbImage, u: i64, v: i64, c: [u8; 3]) {
    for dv in -2..=2i64 {
        for du in -2..=2i64 {
            if du * du + dv * dv > 5 {
                continue;
            }
            let (x, y) = (u + du, v + dv);
            if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
                img.put_pixel(x as u32, y as u32, image::Rgb(c));
            }
        }
    }
}

/// Writes a contact sheet of a camera frame to `path`: for each camera, a window around the dough (the reddish
/// pixels, a third of the image wide, half of it high) of its colour image above the same window of its depth image (near bright, far dark, no reading black),
/// side by side at full resolution.
pub fn write_contact_sheet(path: &Path, frame: &robocook_core::frame::CameraFrame) -> Result<()> {
    let (w, h) = frame
        .views
        .iter()
        .fold((u32::MAX, u32::MAX), |(w, h), v| (w.min(v.intrinsics.width / 3), h.min(v.intrinsics.height / 2)));
    let mut img = image::RgbImage::new(w * frame.views.len() as u32, 2 * h);
    for (c, v) in frame.views.iter().enumerate() {
        let (vw, vh) = (v.intrinsics.width, v.intrinsics.height);
        let dough: Vec<(u32, u32)> = (0..vw * vh)
            .filter(|&i| {
                let [r, _, b] = v.color[i as usize];
                r as i32 > b as i32 + 30
            })
            .map(|i| (i % vw, i / vw))
            .collect();
        let n = dough.len().max(1) as u64;
        let (mx, my) = dough.iter().fold((0u64, 0u64), |(a, b), &(x, y)| (a + x as u64, b + y as u64));
        let (cx, cy) = if dough.is_empty() { (vw / 2, vh / 2) } else { ((mx / n) as u32, (my / n) as u32) };
        // the dough a little below the middle: the tool and the arm come from above
        let (x0, y0) = (cx.saturating_sub(w / 2).min(vw - w), cy.saturating_sub(5 * h / 8).min(vh - h));
        let window = |x: u32, y: u32| ((y0 + y) * vw + x0 + x) as usize;
        let seen: Vec<u16> = (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .map(|(x, y)| v.depth_mm[window(x, y)])
            .filter(|&d| d > 0)
            .collect();
        let near = seen.iter().min().copied().unwrap_or(0) as f32;
        let far = seen.iter().max().copied().unwrap_or(1) as f32;
        for y in 0..h {
            for x in 0..w {
                let i = window(x, y);
                img.put_pixel(c as u32 * w + x, y, image::Rgb(v.color[i]));
                let d = v.depth_mm[i];
                let g = if d == 0 { 0 } else { (255.0 - 200.0 * (d as f32 - near) / (far - near).max(1.0)) as u8 };
                img.put_pixel(c as u32 * w + x, h + y, image::Rgb([g, g, g]));
            }
        }
    }
    img.save(path).with_context(|| format!("writing {}", path.display()))
}

/// One tile of a run's summary: a window half the size of the first camera's colour image, around where `focus`
/// (world, m) shows in it.
pub fn summary_tile(frame: &robocook_core::frame::FrameRef<'_>, focus: &Point3<f32>) -> Option<image::RgbImage> {
    window(frame.views.first()?, focus, 2)
}

/// A window `1 / shrink` of camera `v`'s colour image each way, around where `focus` (world, m) shows in it, scaled
/// up by `shrink / 2` (nearest pixel): half the image's size whatever the window's.
fn window(v: &robocook_core::frame::ViewRef<'_>, focus: &Point3<f32>, shrink: u32) -> Option<image::RgbImage> {
    let k = v.intrinsics;
    let (w, h) = (k.width, k.height);
    if v.color.len() != (w * h) as usize || w < 2 * shrink || h < 2 * shrink {
        return None;
    }
    let p = v.world_from_camera.inverse_transform_point(focus);
    let (u, t) = if p.z > 0.0 { (k.fx * p.x / p.z + k.cx, k.fy * p.y / p.z + k.cy) } else { (k.cx, k.cy) };
    let (tw, th) = (w / shrink, h / shrink);
    let x0 = (u - tw as f32 / 2.0).clamp(0.0, (w - tw) as f32) as u32;
    let y0 = (t - th as f32 / 2.0).clamp(0.0, (h - th) as f32) as u32;
    let scale = (shrink / 2).max(1);
    Some(image::RgbImage::from_fn(tw * scale, th * scale, |x, y| {
        image::Rgb(v.color[((y0 + y / scale) * w + x0 + x / scale) as usize])
    }))
}

/// The dough at the end of a run close up in every camera: a window a quarter of each camera's image each way around
/// `focus` (the perceived dough's centre), twice enlarged, side by side (`final.png` beside a run's summary).
pub fn write_close_up(path: &Path, frame: &robocook_core::frame::FrameRef<'_>, focus: &Point3<f32>) -> Result<()> {
    let tiles: Vec<image::RgbImage> = frame.views.iter().filter_map(|v| window(v, focus, 4)).collect();
    write_summary(path, &tiles)
}

/// Writes the tiles side by side, four to a row, in order (a run's summary: the cameras after each step), to `path`.
pub fn write_summary(path: &Path, tiles: &[image::RgbImage]) -> Result<()> {
    let Some(first) = tiles.first() else { return Ok(()) };
    let (w, h) = (first.width(), first.height());
    let cols = tiles.len().min(4) as u32;
    let rows = tiles.len().div_ceil(4) as u32;
    let gap = 4;
    let mut img = image::RgbImage::from_pixel(cols * (w + gap) - gap, rows * (h + gap) - gap, image::Rgb([255; 3]));
    for (k, tile) in tiles.iter().enumerate() {
        let (c, r) = (k as u32 % 4, k as u32 / 4);
        image::imageops::replace(&mut img, tile, (c * (w + gap)) as i64, (r * (h + gap)) as i64);
    }
    img.save(path).with_context(|| format!("writing {}", path.display()))
}
