//! The dumpling's success check, measured from what the cameras see (so a real cell is checked as the simulated
//! one):
//! - the skin is thin enough: once the circle cutter's scraps are cleared, the perceived skin's top (the 95th
//!   percentile of its particles' height over the table) is at most [`SuccessCriteria::skin_max_height_m`], and it is
//!   a whole disc: at least [`SuccessCriteria::skin_min_width_m`] across both ways;
//! - the skin fully covers the filling: in the last frame, of the pixels that show the dough or the filling in all
//!   four cameras, at most [`SuccessCriteria::filling_visible_max`] show the filling.
use nalgebra::Point3;
use robocook_core::frame::FrameRef;

/// The thresholds of the success check.
#[derive(Clone, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct SuccessCriteria {
    /// The skin's top over the table at most, m.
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
    Some((robocook_planner::dumpling::top_95(particles), [hi.x - lo.x, hi.y - lo.y]))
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
    /// The skin's top over the table after the circle cutter, m.
    pub skin_height_m: f32,
    /// Its extent along x and y, m.
    pub skin_width_m: [f32; 2],
    /// The filling's share of the dough's and filling's pixels in the last frame.
    pub filling_visible: f32,
    /// Whether the skin is thin enough and whole.
    pub thin: bool,
    /// Whether the filling is covered.
    pub covered: bool,
}

impl Success {
    /// The check on the skin as perceived after the circle cutter (`skin`) and the last frame.
    pub fn check(skin: &[Point3<f32>], last: &FrameRef<'_>, c: &SuccessCriteria) -> Option<Self> {
        let (height, width) = skin_size(skin)?;
        let (share, seen) = filling_visible(last);
        let thin = height <= c.skin_max_height_m && width.iter().all(|w| *w >= c.skin_min_width_m);
        Some(Self {
            skin_height_m: height,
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
