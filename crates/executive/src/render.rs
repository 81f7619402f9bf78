//! Pictures of particle sets: a top view (x right, y up) and a side view (x right, z up) side by side, as PNG, each
//! with its title, a legend of the sets and a scale bar.
use anyhow::{Context, Result};
use nalgebra::Point3;
use std::path::Path;

/// One set to draw, its colour and its name in the legend.
pub struct Layer<'a> {
    /// Points, world frame, m.
    pub points: &'a [Point3<f32>],
    /// RGB.
    pub color: [u8; 3],
    /// What the set is ("target", "perceived dough"), written beside its colour in the legend.
    pub label: &'a str,
}

const INK: [u8; 3] = [60, 60, 60];
const PAPER: [u8; 3] = [250, 250, 250];

const PANEL: u32 = 480;
const MARGIN: f32 = 0.01;

/// Writes `top | side` views of the layers to `path`, with a shared scale (pixels per metre) so shapes compare.
pub fn write_views(path: &Path, layers: &[Layer<'_>]) -> Result<()> {
    let all: Vec<Point3<f32>> = layers.iter().flat_map(|l| l.points.iter().copied()).collect();
    let (lo, hi) = robocook_core::point_cloud::bounds(&all).context("nothing to draw")?;
    let span = (hi - lo).max() + 2.0 * MARGIN;
    let scale = (PANEL as f32 - 20.0) / span;
    let mut img = image::RgbImage::from_pixel(2 * PANEL, PANEL, image::Rgb(PAPER));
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
    text(&mut img, 8, 6, "top view (x right, y up)", INK);
    text(&mut img, PANEL + 8, 6, "side view (x right, z up)", INK);
    // the legend, on the background over whatever points lie under it; a set with no points is left out
    for (i, layer) in layers.iter().filter(|l| !l.points.is_empty()).enumerate() {
        let y = 22 + 14 * i as u32;
        let width = 8 * layer.label.chars().count() as u32;
        fill(&mut img, (6, y - 3), (18 + width, 14), PAPER);
        fill(&mut img, (8, y), (8, 8), layer.color);
        text(&mut img, 22, y, layer.label, INK);
    }
    scale_bar(&mut img, scale, span);
    img.save(path).with_context(|| format!("writing {}", path.display()))
}

/// The bar's length: the longest of 5 mm, 1, 2, 5 and 10 cm within a quarter of the drawn span, m.
fn bar_length(span_m: f32) -> f32 {
    [0.1, 0.05, 0.02, 0.01].into_iter().find(|&l| l <= 0.25 * span_m).unwrap_or(0.005)
}

/// A scale bar in the top view's lower left corner (both views share the scale), labelled with its length.
fn scale_bar(img: &mut image::RgbImage, pixels_per_m: f32, span_m: f32) {
    let length_m = bar_length(span_m);
    let (x0, y) = (8u32, PANEL - 10);
    let x1 = (x0 + (length_m * pixels_per_m).round() as u32).min(PANEL - 1);
    for x in x0..=x1 {
        for dy in 0..2 {
            img.put_pixel(x, y + dy, image::Rgb(INK));
        }
    }
    for x in [x0, x1] {
        for v in y - 4..y + 2 {
            img.put_pixel(x, v, image::Rgb(INK));
        }
    }
    let label = if length_m < 0.01 { format!("{:.0} mm", length_m * 1e3) } else { format!("{:.0} cm", length_m * 1e2) };
    text(img, x0, y - 14, &label, INK);
}

/// Paints the `size` (width, height) pixels from `corner` (what falls outside the image is dropped).
fn fill(img: &mut image::RgbImage, corner: (u32, u32), size: (u32, u32), c: [u8; 3]) {
    for y in corner.1..(corner.1 + size.1).min(img.height()) {
        for x in corner.0..(corner.0 + size.0).min(img.width()) {
            img.put_pixel(x, y, image::Rgb(c));
        }
    }
}

/// Writes `s` in 8 x 8 pixel glyphs with its top left corner at (x, y); what falls outside the image is dropped.
fn text(img: &mut image::RgbImage, x: u32, y: u32, s: &str, c: [u8; 3]) {
    use font8x8::UnicodeFonts;
    for (i, ch) in s.chars().enumerate() {
        let Some(glyph) = font8x8::BASIC_FONTS.get(ch) else { continue };
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..8u32 {
                let (px, py) = (x + 8 * i as u32 + col, y + row as u32);
                if bits >> col & 1 == 1 && px < img.width() && py < img.height() {
                    img.put_pixel(px, py, image::Rgb(c));
                }
            }
        }
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scale_bar_is_the_longest_round_length_within_a_quarter_of_the_span() {
        assert_eq!(bar_length(0.5), 0.1);
        assert_eq!(bar_length(0.1), 0.02);
        assert_eq!(bar_length(0.08), 0.02);
        assert_eq!(bar_length(0.079), 0.01);
        assert_eq!(bar_length(0.01), 0.005);
    }

    #[test]
    fn a_picture_holds_each_layers_colour_in_its_legend_and_the_scale_bar() {
        let dir = std::env::temp_dir().join(format!("robocook_render_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("views.png");
        let a = [Point3::new(0.0, 0.0, 0.0), Point3::new(0.08, 0.06, 0.02)];
        let b = [Point3::new(0.04, 0.03, 0.01)];
        let layers = [
            Layer { points: &a, color: [170, 170, 170], label: "target" },
            Layer { points: &[], color: [20, 20, 200], label: "nothing" },
            Layer { points: &b, color: [230, 120, 30], label: "dough" },
        ];
        write_views(&path, &layers).unwrap();
        let img = image::open(&path).unwrap().to_rgb8();
        // the legend's colour squares, one under the other, the empty set left out
        assert_eq!(img.get_pixel(12, 26).0, [170, 170, 170]);
        assert_eq!(img.get_pixel(12, 40).0, [230, 120, 30]);
        assert!(img.pixels().all(|p| p.0 != [20, 20, 200]), "an empty set has a legend entry");
        // the bar: 2 cm at the picture's scale (the span 0.08 m and the margins over 460 pixels), in ink
        let span = 0.08 + 2.0 * MARGIN;
        let end = 8 + (0.02 * (PANEL as f32 - 20.0) / span).round() as u32;
        assert_eq!(img.get_pixel(8, PANEL - 10).0, INK);
        assert_eq!(img.get_pixel(end, PANEL - 10).0, INK);
        assert_ne!(img.get_pixel(end + 2, PANEL - 10).0, INK);
        // a label's glyphs are drawn in ink
        let inked =
            (22..22 + 8 * 6).flat_map(|x| (22..30).map(move |y| (x, y))).filter(|&(x, y)| img.get_pixel(x, y).0 == INK);
        assert!(inked.count() > 20, "the legend's first label was not written");
        std::fs::remove_dir_all(&dir).ok();
    }
}
