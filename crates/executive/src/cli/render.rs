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
