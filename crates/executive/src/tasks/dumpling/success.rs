//! The dumpling's success check, measured from what the cameras see (so a real cell is checked as the simulated
//! one):
//! - the skin is thin enough: once the circle cutter's scraps are cleared, its top over its middle as the cameras
//!   see it (the median height over the table of the dough's observed points within three quarters of the skin's
//!   radius of its centre, [`skin_seen`]) is at most [`SuccessCriteria::skin_max_height_m`], and it is a whole disc:
//!   the observed points reach at least [`SuccessCriteria::skin_min_width_m`] across both ways. (Read from the
//!   dough-coloured points, not from the 300 particles: the reconstruction reads a flat sheet's top 1.2 to 1.7 mm high,
//!   see `robocook_perception::Perception::dough_points`, where the points' median is within 0.2 mm of it, and
//!   takes a few mm off a thin disc's rim.)
//! - the skin fully covers the filling: in the last frame, of the pixels that show the dough or the filling in all
//!   four cameras, at most [`SuccessCriteria::filling_visible_max`] show the filling.
use nalgebra::Point3;
use robocook_core::frame::FrameRef;

/// The thresholds of the success check.
#[derive(Clone, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct SuccessCriteria {
    /// The skin's top over the table at most (over its middle, as the cameras see it), m.
    pub skin_max_height_m: f32,
    /// The skin's extent along x and along y at least, m (the circle cutter's ring is 7.7 cm inside).
    pub skin_min_width_m: f32,
    /// The filling's share of the dough's and filling's pixels in the last frame at most.
    pub filling_visible_max: f32,
}

impl Default for SuccessCriteria {
    fn default() -> Self {
        Self { skin_max_height_m: 0.006, skin_min_width_m: 0.06, filling_visible_max: 0.005 }
    }
}

/// The skin as perceived: its top's height over the table (the 95th percentile, so a stray particle does not decide)
/// and its extent along x and y, m.
pub fn skin_size(particles: &[Point3<f32>]) -> Option<(f32, [f32; 2])> {
    let (lo, hi) = robocook_core::point_cloud::bounds(particles)?;
    Some((super::plan::top_95(particles), [hi.x - lo.x, hi.y - lo.y]))
}

/// The skin as the cameras see it, from the `observed` dough points (perception's cloud before any reconstruction)
/// and the skin's perceived `particles`: its top over its middle, the median height over the table of the observed
/// points within three quarters of the skin's radius (half its smaller perceived width) of its perceived centre, and
/// its extent along x and y, between the 0.5th and 99.5th percentiles of the observed points (a stray point does not
/// decide; the particles take a few mm off a thin disc's rim), m. `None` without particles or with no observed
/// point over the middle.
pub fn skin_seen(observed: &[Point3<f32>], particles: &[Point3<f32>]) -> Option<(f32, [f32; 2])> {
    let (lo, hi) = robocook_core::point_cloud::bounds(particles)?;
    let centre = nalgebra::center(&lo, &hi);
    let reach = 0.375 * (hi.x - lo.x).min(hi.y - lo.y);
    let sorted = |f: &dyn Fn(&Point3<f32>) -> Option<f32>| {
        let mut v: Vec<f32> = observed.iter().filter_map(f).collect();
        v.sort_by(f32::total_cmp);
        v
    };
    let z = sorted(&|p| ((p.xy() - centre.xy()).norm() <= reach).then_some(p.z));
    let top = robocook_core::point_cloud::quantile_sorted(&z, 0.5)? - super::plan::TABLE_Z_M;
    let width = [0, 1].map(|a| {
        let v = sorted(&|p| Some(p[a]));
        let q = |f| robocook_core::point_cloud::quantile_sorted(&v, f).unwrap_or(0.0);
        q(0.995) - q(0.005)
    });
    Some((top, width))
}

/// The pixel classes the cameras tell apart by colour.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Shade {
    Dough,
    Filling,
    Other,
}

/// The colours of the cell's dough and filling and of what else the cameras see: the table, the tools and the mold,
/// the arm (the simulated cell's; a real cell's would be measured the same way).
const PALETTE: [([u8; 3], Shade); 5] = {
    use robocook_sim::camera::colors as c;
    [
        (c::DOUGH, Shade::Dough),
        (c::FILLING, Shade::Filling),
        (c::TABLE, Shade::Other),
        (c::TOOL, Shade::Other),
        (c::ARM, Shade::Other),
    ]
};

/// A pixel's class: the palette colour of the nearest chromaticity (shading scales a colour, it keeps its
/// proportions); black (no surface) is other.
fn shade(c: [u8; 3]) -> Shade {
    let sum = |c: [u8; 3]| c.iter().map(|&v| v as f32).sum::<f32>();
    let s = sum(c);
    if s < 30.0 {
        return Shade::Other;
    }
    let chroma = |c: [u8; 3], s: f32| [c[0] as f32 / s, c[1] as f32 / s];
    let [r, g] = chroma(c, s);
    PALETTE
        .iter()
        .map(|(p, class)| {
            let [pr, pg] = chroma(*p, sum(*p));
            ((r - pr).powi(2) + (g - pg).powi(2), *class)
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map_or(Shade::Other, |(_, class)| class)
}

/// The filling's share of the pixels that show the dough or the filling in all of the frame's cameras, and how many
/// such pixels there are.
pub fn filling_visible(frame: &FrameRef<'_>) -> (f32, usize) {
    let (mut dough, mut filling) = (0usize, 0usize);
    for v in &frame.views {
        for &c in v.color {
            match shade(c) {
                Shade::Dough => dough += 1,
                Shade::Filling => filling += 1,
                Shade::Other => {}
            }
        }
    }
    let seen = dough + filling;
    (if seen == 0 { 0.0 } else { filling as f32 / seen as f32 }, seen)
}

/// The success check's figures and verdict.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Success {
    /// The skin's top over its middle after the circle cutter, as the cameras see it ([`skin_seen`]), m.
    pub skin_height_m: f32,
    /// The 95th percentile of the perceived skin particles' heights, m (for comparison: the reconstruction's).
    pub skin_particles_top_95_m: f32,
    /// Its extent along x and y, as the cameras see it ([`skin_seen`]), m.
    pub skin_width_m: [f32; 2],
    /// The filling's share of the dough's and filling's pixels in the last frame.
    pub filling_visible: f32,
    /// Whether the skin is thin enough and whole.
    pub thin: bool,
    /// Whether the filling is covered.
    pub covered: bool,
}

impl Success {
    /// The check on the skin after the circle cutter, as perceived (`skin`) and as observed (`observed`, the
    /// dough's points in that frame: [`skin_seen`]), and on the last frame.
    pub fn check(
        skin: &[Point3<f32>],
        observed: &[Point3<f32>],
        last: &FrameRef<'_>,
        c: &SuccessCriteria,
    ) -> Option<Self> {
        let (top_95, _) = skin_size(skin)?;
        let (height, width) = skin_seen(observed, skin)?;
        let (share, seen) = filling_visible(last);
        let thin = height <= c.skin_max_height_m && width.iter().all(|w| *w >= c.skin_min_width_m);
        Some(Self {
            skin_height_m: height,
            skin_particles_top_95_m: top_95,
            skin_width_m: width,
            filling_visible: share,
            thin,
            covered: seen > 0 && share <= c.filling_visible_max,
        })
    }

    /// Both hold.
    pub fn passed(&self) -> bool {
        self.thin && self.covered
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colours_are_told_apart_however_lit() {
        for k in [0.3f32, 0.6, 1.0] {
            let lit = |c: [u8; 3]| c.map(|v| (v as f32 * k) as u8);
            use robocook_sim::camera::colors as c;
            assert_eq!(shade(lit(c::DOUGH)), Shade::Dough);
            assert_eq!(shade(lit(c::FILLING)), Shade::Filling);
            assert_eq!(shade(lit(c::TABLE)), Shade::Other);
            assert_eq!(shade(lit(c::TOOL)), Shade::Other);
        }
        assert_eq!(shade([0, 0, 0]), Shade::Other);
    }

    #[test]
    fn the_cameras_points_read_a_flat_sheets_top() {
        // flat 7.6 cm discs of dough in the simulated cell, rendered by its four cameras with the sensor's noise:
        // the observed points' median over the middle is the true surface's top there
        use robocook_sim::{Material, cell::SimCell};
        let (cx, cy) = (robocook_sim::scene::DOUGH_CENTRE[0], robocook_sim::scene::DOUGH_CENTRE[1]);
        let perception = robocook_perception::Perception::new(robocook_perception::PerceptionParams {
            crop_max: [0.5, 0.1, 0.07],
            ..Default::default()
        })
        .unwrap();
        for thick in [3, 6] {
            let cloud: Vec<nalgebra::Vector3<f32>> = (0..76)
                .flat_map(|i| (0..76).flat_map(move |j| (0..thick).map(move |k| (i, j, k))))
                .map(|(i, j, k)| {
                    let at = |c: f32, i: usize| c - 0.038 + 0.001 * (i as f32 + 0.5);
                    nalgebra::Vector3::new(at(cx, i), at(cy, j), 0.001 * (k as f32 + 0.5))
                })
                .filter(|p| (p.xy() - nalgebra::Vector2::new(cx, cy)).norm() < 0.038)
                .collect();
            let material = Material::builtin("dough").unwrap();
            let dough = robocook_sim::scene::dough_from_cloud(material, 0.004, 4, &cloud).unwrap();
            let mut cell = SimCell::with_dough(dough, 4, (640, 360)).unwrap();
            let spacing = cell.dough().particle_volume().cbrt();
            let truth = robocook_sim::surface::dough_surface(cell.dough().positions(), spacing);
            let mut top: Vec<f32> = truth
                .vertices
                .iter()
                .filter(|p| p.z > 0.001 && (p.xy() - nalgebra::Point2::new(cx, cy)).norm() < 0.019)
                .map(|p| p.z)
                .collect();
            top.sort_by(f32::total_cmp);
            let true_top = top[top.len() / 2];
            let frame = cell.observe();
            let observed = perception.dough_points(&frame.as_frame_ref()).unwrap();
            let particles = robocook_perception::Perception::new(perception.params().clone())
                .unwrap()
                .perceive_frame(&frame)
                .unwrap()
                .particles;
            let (seen, width) = skin_seen(&observed, &particles).unwrap();
            let (top_95, perceived_width) = skin_size(&particles).unwrap();
            let true_width = truth.vertices.iter().fold(f32::MIN, |m, p| m.max(p.x))
                - truth.vertices.iter().fold(f32::MAX, |m, p| m.min(p.x));
            eprintln!(
                "{thick} mm of particles: true top {:.2} mm, seen {:.2} mm, the particles' 95th percentile {:.2} mm; \
                 {:.1} cm across, seen {:.1} x {:.1}, the particles {:.1} x {:.1}",
                1e3 * true_top,
                1e3 * seen,
                1e3 * top_95,
                1e2 * true_width,
                1e2 * width[0],
                1e2 * width[1],
                1e2 * perceived_width[0],
                1e2 * perceived_width[1]
            );
            assert!((seen - true_top).abs() < 0.0005, "seen {seen}, true {true_top}");
            assert!(width.iter().all(|w| (w - true_width).abs() < 0.003), "{width:?} of {true_width}");
        }
        assert!(skin_seen(&[], &[Point3::origin()]).is_none());
        assert!(skin_seen(&[Point3::origin()], &[]).is_none());
    }

    #[test]
    fn a_thin_whole_skin_passes_and_a_thick_or_broken_one_does_not() {
        let disc = |r: f32, h: f32| -> Vec<Point3<f32>> {
            (0..300)
                .map(|i| {
                    let a = i as f32 * 2.399;
                    let s = r * ((i as f32 + 0.5) / 300.0).sqrt();
                    Point3::new(0.4 + s * a.cos(), -0.06 + s * a.sin(), h * (i % 3) as f32 / 2.0)
                })
                .collect()
        };
        let c = SuccessCriteria::default();
        let (h, w) = skin_size(&disc(0.038, 0.004)).unwrap();
        assert!((h - 0.004).abs() < 1e-6 && w.iter().all(|w| (*w - 0.076).abs() < 0.003), "{h} {w:?}");
        let ok = |p: &[Point3<f32>]| {
            let (h, w) = skin_size(p).unwrap();
            h <= c.skin_max_height_m && w.iter().all(|w| *w >= c.skin_min_width_m)
        };
        assert!(ok(&disc(0.038, 0.004)));
        assert!(!ok(&disc(0.038, 0.009)), "too thick");
        assert!(!ok(&disc(0.02, 0.004)), "a piece, not the disc");
        assert!(skin_size(&[]).is_none());
    }
}
