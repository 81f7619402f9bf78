//! The dumpling's precoded planners (the reference's "Precoded" tools) and the scripted nine-stage pipeline that uses
//! them, [`Dumpling`]. The knife's: where to cut so that the piece on one side has the skin's volume.
//!
//! The reference's knife planner takes y at the dough's centre and finds x by binary search: the cut whose far side
//! holds the target volume (the original's 2.7e-5 m^3), stopping when a step changes that volume by under 1e-9 m^3.
//! The volume of a side is that of the convex hull of the perceived particles and their shadows on the table, clipped
//! by the cut's plane (exact for a convex dough, as the initial block the dumpling starts from; a hull over-fills a
//! concave one).
use nalgebra::Point3;
use robocook_core::point_cloud::{bounds, centroid, quantile_sorted};
use robocook_core::{Action, ToolKind};
use robocook_planner::learned::PrecodedTools;
use robocook_planner::{PlanError, Planner, Step};
use std::f32::consts::{FRAC_PI_2, FRAC_PI_4, PI};

/// The paper's nine stages of a dumpling, one tool each: cut a piece of the skin's volume, shape it with the planar
/// gripper, flatten it with the square press, roll it thin, cut the skin's circle, push the rest away, lift the skin
/// onto the mold, lift the filling onto the skin, close the mold with the hook.
pub const STAGES: [ToolKind; 9] = [
    ToolKind::CutterPlanar,
    ToolKind::GripperSymPlane,
    ToolKind::PressSquare,
    ToolKind::RollerLarge,
    ToolKind::CutterCircular,
    ToolKind::Pusher,
    ToolKind::SpatulaSmall,
    ToolKind::SpatulaLarge,
    ToolKind::Hook,
];

/// The skin's volume the knife cuts off, m^3 (the original's target).
pub const SKIN_VOLUME_M3: f32 = 2.7e-5;
/// The binary search stops when a step changes the volume by less than this, m^3 (the original's).
pub const VOLUME_TOLERANCE_M3: f32 = 1e-9;

/// The table's height in the world frame, m (the real cell's and the simulated one's).
pub const TABLE_Z_M: f32 = 0.0;

/// The volume of the dough the perceived `points` bound on the side x > `x` of the plane across world x there,
/// m^3: the convex hull of the points and their shadows on the table ([`TABLE_Z_M`]: the dough rests on it, and the
/// cameras never see its underside, so perception's particles stop some mm above it), clipped by the plane (the
/// hull of its vertices beyond the plane and the points where its edges cross it).
pub fn volume_beyond(points: &[Point3<f32>], x: f32) -> Result<f32, PlanError> {
    let with_shadows: Vec<Point3<f32>> =
        points.iter().flat_map(|p| [*p, Point3::new(p.x, p.y, TABLE_Z_M.min(p.z))]).collect();
    let (vertices, faces) = hull(&with_shadows)?;
    let mut kept: Vec<Point3<f32>> = vertices.iter().filter(|p| p.x > x).copied().collect();
    for f in &faces {
        for e in 0..3 {
            let (a, b) = (vertices[f[e] as usize], vertices[f[(e + 1) % 3] as usize]);
            if (a.x - x) * (b.x - x) < 0.0 {
                let s = (x - a.x) / (b.x - a.x);
                kept.push(a + (b - a) * s);
            }
        }
    }
    if kept.len() < 4 {
        return Ok(0.0);
    }
    match hull(&kept) {
        Ok((v, f)) => Ok(signed_volume(&v, &f).abs()),
        // all of it in the plane (a sliver): no volume
        Err(_) => Ok(0.0),
    }
}

/// The knife's cut for the dough's perceived `points`: the offset from their centre along world x (the knife's `x`
/// parameter) of the cut whose far side (larger x) holds `target` m^3, by binary search over the dough's extent.
/// Refused: fewer than four points, a flat set, or a dough smaller than the target.
pub fn knife_cut(points: &[Point3<f32>], target: f32) -> Result<f32, PlanError> {
    let total = volume_beyond(points, f32::MIN)?;
    if !(target > 0.0 && target < total) {
        return Err(PlanError::Plan {
            tool: "cutter_planar",
            reason: format!("a piece of {target:.3e} m^3 from a dough of {total:.3e} m^3"),
        });
    }
    let (mut lo, mut hi) = points.iter().fold((f32::MAX, f32::MIN), |(l, h), p| (l.min(p.x), h.max(p.x)));
    let mut last = total;
    // the volume beyond falls from `total` at lo to 0 at hi
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        let v = volume_beyond(points, mid)?;
        if v > target {
            lo = mid;
        } else {
            hi = mid;
        }
        if (v - last).abs() < VOLUME_TOLERANCE_M3 {
            break;
        }
        last = v;
    }
    let centre = points.iter().map(|p| p.x).sum::<f32>() / points.len() as f32;
    Ok(0.5 * (lo + hi) - centre)
}

/// The scripted dumpling's settings ([`Dumpling`]); `robocook run dumpling --config FILE` reads them from TOML, every
/// field optional, the defaults below.
#[derive(Clone, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct DumplingParams {
    /// The piece the knife cuts off for the skin, m^3 (the original's 2.7e-5).
    pub skin_volume_m3: f32,
    /// The planar gripper's final finger distance, m: it squeezes the cut piece across its long side (clamped to the
    /// tool's bound for the piece).
    pub grip_width_m: f32,
    /// The square press's tip over the piece's lowest point, m.
    pub press_height_m: f32,
    /// The lowest the large roller goes over the table, m: the sheet springs back about a millimetre over it, and
    /// the cameras see its top another millimetre higher.
    pub roll_height_m: f32,
    /// Rolling ends when the perceived sheet is no higher than this over the table (the 95th percentile of its
    /// particles' heights), m ...
    pub sheet_height_m: f32,
    /// ... and at least this wide both ways, m (the circle cutter's 8 cm and a margin) ...
    pub sheet_width_m: f32,
    /// ... or after this many rolls.
    pub max_rolls: usize,
    /// How near the mold's edge the pusher brings the skin's, m (at most the pusher's 5 cm push).
    pub push_gap_m: f32,
    /// Where the filling lies on the table, world x, y, m (the large spatula's precoded pick-up: the cameras'
    /// particles are the dough's alone).
    pub filling_xy: [f32; 2],
    /// Where the small spatula sets the skin down: the mold's hinge, world x, y, m.
    pub skin_xy: [f32; 2],
}

/// The mold's hinge in the world, x and y, m.
fn mold_xy() -> [f32; 2] {
    let t = robocook_core::tool::mold_spec().world_from_mold.translation;
    [t.x, t.y]
}

impl Default for DumplingParams {
    fn default() -> Self {
        let [mx, my] = mold_xy();
        Self {
            skin_volume_m3: SKIN_VOLUME_M3,
            grip_width_m: 0.01,
            press_height_m: 0.012,
            roll_height_m: 0.003,
            sheet_height_m: 0.0055,
            sheet_width_m: 0.085,
            max_rolls: 14,
            push_gap_m: 0.01,
            filling_xy: FILLING_XY,
            skin_xy: [mx, my],
        }
    }
}

/// Where the simulated dumpling cell lays the filling, world x, y, m: inside the cell's work area (x 0.29 to 0.49 m)
/// and out of every other tool's way: the rollers' (they roll 12 cm from the dough's centre along x and along y),
/// the pusher's, the small spatula's (it pulls back 12 cm along +x from the mold, where the filling lay before and
/// was flattened) and the mold's; the large spatula's blade has the table free behind it (+x).
pub const FILLING_XY: [f32; 2] = [0.31, -0.13];

/// The nine stages of [`STAGES`] as a [`Planner`]: each tool's precoded or fixed action from the dough as perceived,
/// the scraps cleared after the knife and after the circle cutter ([`Step::ClearScraps`]). Stage by stage:
/// - knife: [`knife_cut`] for the skin's volume, at the dough's centre in y; the piece beyond is the skin's;
/// - planar gripper: squeezes the piece across its longer side to [`DumplingParams::grip_width_m`];
/// - square press: down to [`DumplingParams::press_height_m`] at the centre;
/// - large roller: rolls from the centre in pairs (+x and -x, or -y and +y) along the way the sheet is narrower, each
///   time down to half the sheet's height (the tool's lower bound) or the target, until the sheet is thin and wide
///   enough;
/// - circle cutter: at the sheet's centre;
/// - pusher: the skin towards the mold, until its edge is [`DumplingParams::push_gap_m`] from the mold's;
/// - small spatula: the skin carried onto the mold's hinge; large spatula: the filling onto the skin, where the fold
///   will cover it ([`filling_spot`]);
/// - hook: closes the mold (no parameters).
#[derive(Clone, Debug)]
pub struct Dumpling {
    /// The settings.
    pub params: DumplingParams,
    stage: usize,
    /// Actions run in this stage.
    actions: usize,
    /// Whether the scraps of this stage's cut are still to clear.
    scraps: bool,
    /// Whether the roller's pair of rolls under way is along x (else y).
    roll_along_x: bool,
    /// The stage a learned planner began ([`PrecodedTools::begin`]), run alone.
    begun: Option<usize>,
    /// The stages a learned planner has begun.
    ran: [bool; STAGES.len()],
}

impl Dumpling {
    /// The pipeline from its first stage.
    pub fn new(params: DumplingParams) -> Self {
        Self {
            params,
            stage: 0,
            actions: 0,
            scraps: false,
            roll_along_x: true,
            begun: None,
            ran: [false; STAGES.len()],
        }
    }

    /// The stage it is in (0 to 8; 9 once done), and the actions run in it.
    pub fn stage(&self) -> (usize, usize) {
        (self.stage, self.actions)
    }

    fn act(&mut self, tool: ToolKind, params: Vec<f32>) -> Step {
        self.actions += 1;
        Step::Act(Action { tool, params })
    }

    fn next_stage(&mut self) {
        self.stage += 1;
        self.actions = 0;
    }
}

/// Where the large spatula sets the filling on the skin as perceived on the open mold (its bounds `lo`, `hi` and
/// centre): on the half over the mold's base (y under the hinge), in the middle of the part the lid's half will
/// cover when the hook folds it about the hinge (from the hinge to the nearer of the skin's edge and the folded
/// edge's mirror image), at the skin's centre in x. (Set where the skin was meant to go, the filling ended 2 cm
/// from the skin's centre as the skin landed, and out of the fold.)
pub fn filling_spot(lo: Point3<f32>, hi: Point3<f32>, centre: Point3<f32>) -> [f32; 2] {
    let [_, hinge] = mold_xy();
    let covered_from = lo.y.max(2.0 * hinge - hi.y).min(hinge);
    [centre.x, 0.5 * (covered_from + hinge)]
}

/// The 95th percentile of the points' heights over the table (a lump or a stray point does not decide), m.
pub fn top_95(points: &[Point3<f32>]) -> f32 {
    let mut z: Vec<f32> = points.iter().map(|p| p.z).collect();
    z.sort_by(f32::total_cmp);
    quantile_sorted(&z, 0.95).map_or(0.0, |z| z - TABLE_Z_M)
}

/// A safety margin inside the tools' bounds that depend on the dough's size: the cell measures the dough it
/// simulates, a few mm off what the cameras see.
const BOUND_MARGIN: f32 = 0.9;
/// How much half the perceived dough's width exceeds half the dough's own, at most, m (measured on the cut piece:
/// 2.5 cm perceived of 1.98 cm simulated): the gripper's bound, half the dough's smaller width, is taken this much
/// inside half the perceived one.
const PERCEIVED_EXCESS_M: f32 = 0.003;

impl Planner for Dumpling {
    fn plan(&mut self, particles: &[Point3<f32>], _held: Option<ToolKind>) -> Result<Step, PlanError> {
        loop {
            if self.stage >= STAGES.len() && !self.scraps {
                return Ok(Step::Done);
            }
            if let Some(step) = self.stage_step(particles)? {
                return Ok(step);
            }
        }
    }
}

/// The precoded planners of the nine stages' tools, one stage at a time, for the learned planner
/// (`run dumpling --planner learned`): [`PrecodedTools::begin`] starts a tool's stage from its first action (its
/// settings as the scripted run's), and the stage is over where the scripted run would go on to the next tool. Each
/// stage runs once: each does a one-off job (a cut, a carry, a fold, the rolling to the sheet's size) that a second
/// run would repeat or undo, so a tool whose stage has run is no longer offered.
impl PrecodedTools for Dumpling {
    fn plans(&self, tool: ToolKind) -> bool {
        STAGES.iter().position(|&t| t == tool).is_some_and(|i| !self.ran[i])
    }

    fn why_not(&self, tool: ToolKind) -> Option<String> {
        let i = STAGES.iter().position(|&t| t == tool)?;
        self.ran[i].then(|| "its precoded stage has run".to_string())
    }

    fn begin(&mut self, tool: ToolKind) -> Result<(), PlanError> {
        let stage = STAGES.iter().position(|&t| t == tool).ok_or_else(|| PlanError::Plan {
            tool: tool.name(),
            reason: "not one of the dumpling's precoded tools".into(),
        })?;
        (self.stage, self.actions, self.scraps, self.begun) = (stage, 0, false, Some(stage));
        self.ran[stage] = true;
        Ok(())
    }

    fn step(&mut self, particles: &[Point3<f32>]) -> Result<Option<Step>, PlanError> {
        match self.begun {
            Some(stage) if self.stage == stage => self.stage_step(particles),
            _ => Ok(None),
        }
    }
}

impl Dumpling {
    /// The stage under way's next step, or None when the stage is over (the stage moved on to the next; past the
    /// last, None).
    fn stage_step(&mut self, particles: &[Point3<f32>]) -> Result<Option<Step>, PlanError> {
        let p = self.params.clone();
        let (Some((lo, hi)), Some(centre), 4..) = (bounds(particles), centroid(particles), particles.len()) else {
            let tool = STAGES.get(self.stage).map_or("hook", |t| t.name());
            return Err(PlanError::Plan {
                tool,
                reason: format!("{} particles: no dough to plan for", particles.len()),
            });
        };
        let height = hi.z - TABLE_Z_M;
        let top = top_95(particles);
        let (wx, wy) = (hi.x - lo.x, hi.y - lo.y);
        if self.scraps {
            self.scraps = false;
            self.next_stage();
            return Ok(Some(Step::ClearScraps));
        }
        let Some(&tool) = STAGES.get(self.stage) else { return Ok(None) };
        let step = match (tool, self.actions) {
            (ToolKind::CutterPlanar, 0) => {
                let x = knife_cut(particles, p.skin_volume_m3)?;
                self.scraps = true;
                self.act(tool, vec![x, 0.0])
            }
            (ToolKind::GripperSymPlane, 0) => {
                // across the longer side: the fingers close along (-sin(theta + pi/4), cos(theta + pi/4))
                let theta = if wy >= wx { -FRAC_PI_4 } else { FRAC_PI_4 };
                let d = p.grip_width_m.min(0.5 * wx.min(wy) - PERCEIVED_EXCESS_M);
                self.act(tool, vec![0.0, theta, d])
            }
            (ToolKind::PressSquare, 0) => {
                let z = p.press_height_m.clamp(0.0, BOUND_MARGIN * height);
                self.act(tool, vec![0.0, 0.0, z])
            }
            (ToolKind::RollerLarge, n)
                if n < p.max_rolls && (n == 0 || top > p.sheet_height_m || wx.min(wy) < p.sheet_width_m) =>
            {
                // from the centre outwards, twice along the way the sheet is narrower (+x then -x, or -y then
                // +y): the roller is 7 cm long, so rolls along a way widen the sheet along it
                if n % 2 == 0 {
                    self.roll_along_x = wx <= wy;
                }
                let pair = if self.roll_along_x { [0.0, PI] } else { [-FRAC_PI_2, FRAC_PI_2] };
                let theta = pair[n % 2];
                // half the height is the tool's lower bound for the dough as it is, the height the 95th
                // percentile of the perceived particles' (a cell accepts it within the perception's error).
                // Measured in the simulated cell at 4 mm cells: the sheet stops thinning at about 5 mm (its
                // particles' 95th percentile; perceived 7.1 mm, the roller at 3.6 mm), 1.25 cells, where the
                // roller and the table act on every grid node across it
                let z = (0.5 * top).max(p.roll_height_m).min(height);
                self.act(tool, vec![0.0, 0.0, z, theta])
            }
            (ToolKind::CutterCircular, 0) => {
                self.scraps = true;
                self.act(tool, vec![0.0, 0.0])
            }
            (ToolKind::Pusher, 0) => {
                let [mx, my] = mold_xy();
                let radius = robocook_core::tool::mold_spec().radius_m;
                // along the line from the skin's centre to the mold's, until the gap between their edges is
                // push_gap_m; at most the pusher's bound
                let to = nalgebra::Vector2::new(mx - centre.x, my - centre.y);
                let skin_r = 0.5 * wx.max(wy);
                let gap = to.norm() - radius - skin_r;
                let push = (gap - p.push_gap_m).clamp(0.0, 0.05);
                if push < 0.002 {
                    self.next_stage();
                    return Ok(None);
                }
                let way = to.normalize() * push;
                self.act(tool, vec![way.x, way.y])
            }
            (ToolKind::SpatulaSmall, 0) => self.act(tool, vec![p.skin_xy[0] - centre.x, p.skin_xy[1] - centre.y]),
            (ToolKind::SpatulaLarge, 0) => {
                let to = filling_spot(lo, hi, centre);
                self.act(tool, vec![to[0] - p.filling_xy[0], to[1] - p.filling_xy[1]])
            }
            (ToolKind::Hook, 0) => self.act(tool, Vec::new()),
            _ => {
                self.next_stage();
                return Ok(None);
            }
        };
        Ok(Some(step))
    }
}

/// A convex hull: its vertices and its triangles.
type Hull = (Vec<Point3<f32>>, Vec<[u32; 3]>);

fn hull(points: &[Point3<f32>]) -> Result<Hull, PlanError> {
    let bad = |reason: String| PlanError::Plan { tool: "cutter_planar", reason };
    if points.len() < 4 || points.iter().any(|p| !p.coords.iter().all(|v| v.is_finite())) {
        return Err(bad(format!("{} points, or one not finite: no volume", points.len())));
    }
    let pts: Vec<parry3d::math::Vector> = points.iter().map(|p| parry3d::math::Vector::new(p.x, p.y, p.z)).collect();
    let (v, f) = parry3d::transformation::try_convex_hull(&pts).map_err(|e| bad(format!("convex hull: {e:?}")))?;
    Ok((v.iter().map(|q| Point3::new(q.x, q.y, q.z)).collect(), f))
}

fn signed_volume(v: &[Point3<f32>], faces: &[[u32; 3]]) -> f32 {
    faces
        .iter()
        .map(|f| {
            let [a, b, c] = f.map(|i| v[i as usize].coords);
            a.dot(&b.cross(&c)) / 6.0
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The corners and a lattice over the faces of a box, as perception's surface particles would lie.
    fn box_surface(lo: [f32; 3], hi: [f32; 3]) -> Vec<Point3<f32>> {
        let mut pts = Vec::new();
        let n = 8;
        for i in 0..=n {
            for j in 0..=n {
                for k in 0..=n {
                    let on_face = [i, j, k].iter().any(|&t| t == 0 || t == n);
                    if on_face {
                        let t = |a: usize, s: usize| lo[a] + (hi[a] - lo[a]) * s as f32 / n as f32;
                        pts.push(Point3::new(t(0, i), t(1, j), t(2, k)));
                    }
                }
            }
        }
        pts
    }

    #[test]
    fn the_knife_cuts_off_the_skins_volume_from_the_real_block() {
        // the real initial block: 6 x 5.5 x 2.4 cm at (0.39, -0.06)
        let pts = box_surface([0.36, -0.0875, 0.0], [0.42, -0.0325, 0.024]);
        let total = volume_beyond(&pts, f32::MIN).unwrap();
        assert!((total / (0.06 * 0.055 * 0.024) - 1.0).abs() < 1e-3, "block volume {total}");
        assert!((volume_beyond(&pts, 0.39).unwrap() / (total / 2.0) - 1.0).abs() < 1e-3);
        let x = knife_cut(&pts, SKIN_VOLUME_M3).unwrap();
        // the far side's length is the target over the cross-section: 2.7e-5 / (0.055 * 0.024) = 2.045 cm
        let expect = 0.42 - SKIN_VOLUME_M3 / (0.055 * 0.024) - 0.39;
        assert!((x - expect).abs() < 1e-4, "cut at centre + {x} m, expected {expect}");
        let cut = volume_beyond(&pts, 0.39 + x).unwrap();
        assert!((cut - SKIN_VOLUME_M3).abs() < 2e-8, "the far side holds {cut}");
    }

    #[test]
    fn the_nine_stages_use_nine_different_tools_and_end_with_the_hook() {
        let mut tools = STAGES.to_vec();
        tools.dedup();
        assert_eq!(tools.len(), 9);
        assert_eq!(STAGES[0], ToolKind::CutterPlanar);
        assert_eq!(STAGES[8], ToolKind::Hook);
    }

    #[test]
    fn the_filling_goes_where_the_folded_half_will_cover_it() {
        let [mx, hinge] = mold_xy();
        let p = |x: f32, y: f32| Point3::new(x, y, 0.01);
        // a skin 2.8 cm onto the base and 3.2 cm onto the lid: the lid's part, folded, reaches past the base part's
        // edge, so all of the base part is covered; the filling in its middle
        let spot = filling_spot(p(mx - 0.03, hinge - 0.028), p(mx + 0.04, hinge + 0.032), p(mx + 0.005, hinge));
        assert!((spot[0] - (mx + 0.005)).abs() < 1e-6 && (spot[1] - (hinge - 0.014)).abs() < 1e-6, "{spot:?}");
        // a skin mostly on the base: the folded half reaches 1 cm, the filling half a cm from the hinge
        let spot = filling_spot(p(mx - 0.03, hinge - 0.05), p(mx + 0.03, hinge + 0.01), p(mx, hinge - 0.02));
        assert!((spot[1] - (hinge - 0.005)).abs() < 1e-6, "{spot:?}");
        // a skin wholly off the lid: nothing folds over the base, the filling at the hinge
        let spot = filling_spot(p(mx - 0.03, hinge - 0.06), p(mx + 0.03, hinge - 0.01), p(mx, hinge - 0.035));
        assert!((spot[1] - hinge).abs() < 1e-6, "{spot:?}");
    }

    #[test]
    fn impossible_cuts_are_clear_errors() {
        let pts = box_surface([0.0, 0.0, 0.0], [0.01, 0.01, 0.01]);
        assert!(
            matches!(knife_cut(&pts, SKIN_VOLUME_M3), Err(PlanError::Plan { tool: "cutter_planar", .. })),
            "a 1 cm cube holds less than the skin"
        );
        assert!(matches!(knife_cut(&pts[..3], 1e-7), Err(PlanError::Plan { .. })));
        let flat: Vec<_> = pts.iter().map(|p| Point3::new(p.x, p.y, 0.0)).collect();
        assert!(matches!(knife_cut(&flat, 1e-7), Err(PlanError::Plan { .. })));
        let mut nan = pts.clone();
        nan[0].x = f32::NAN;
        assert!(matches!(knife_cut(&nan, 1e-7), Err(PlanError::Plan { .. })));
    }

    /// Plans one step for a box of dough, the action's tool and parameters (or the other step).
    fn step(planner: &mut Dumpling, lo: [f32; 3], hi: [f32; 3]) -> Step {
        planner.plan(&box_surface(lo, hi), None).unwrap()
    }

    /// The action the planner plans for the box `(lo, hi)`, which must be `what`'s.
    fn act(planner: &mut Dumpling, (lo, hi): ([f32; 3], [f32; 3]), what: &str) -> Action {
        match step(planner, lo, hi) {
            Step::Act(a) => a,
            other => panic!("expected {what}'s action, got {other:?}"),
        }
    }

    #[test]
    fn the_scripted_dumpling_walks_the_nine_stages_and_clears_the_scraps_of_both_cuts() {
        let mut planner = Dumpling::new(DumplingParams::default());
        let block = ([0.36, -0.0875, 0.0], [0.42, -0.0325, 0.024]);
        let knife = act(&mut planner, block, "the knife first");
        assert_eq!(knife.tool, ToolKind::CutterPlanar);
        assert_eq!(step(&mut planner, block.0, block.1), Step::ClearScraps);
        // the cut piece: 2 cm along x, 5.5 cm along y; the gripper squeezes it across y (theta -pi/4), and never
        // wider than half its 2 cm
        let piece = ([0.40, -0.0875, 0.0], [0.42, -0.0325, 0.024]);
        let grip = act(&mut planner, piece, "the gripper");
        assert_eq!(grip.tool, ToolKind::GripperSymPlane);
        assert_eq!(grip.params[1], -FRAC_PI_4);
        assert!(grip.params[2] <= 0.01 && grip.params[2] > 0.0, "{:?}", grip.params);
        let press = act(&mut planner, piece, "the press");
        assert_eq!(press.tool, ToolKind::PressSquare);
        assert_eq!(press.params, vec![0.0, 0.0, 0.012]);
        // a lump 4 x 5 x 1.8 cm: rolls in pairs along x (the narrower way), each down to half its height
        let lump = ([0.37, -0.085, 0.0], [0.41, -0.035, 0.018]);
        for theta in [0.0, PI] {
            let roll = act(&mut planner, lump, "the roller");
            assert_eq!(roll.tool, ToolKind::RollerLarge);
            assert_eq!(roll.params[3], theta);
            assert!((roll.params[2] - 0.009).abs() < 1e-6, "{:?}", roll.params);
        }
        // a sheet thin and wide enough: the rolling ends, the circle cutter cuts at its centre, then the scraps
        let sheet = ([0.35, -0.105, 0.0], [0.44, -0.015, 0.004]);
        let circle = act(&mut planner, sheet, "the circle cutter");
        assert_eq!(circle.tool, ToolKind::CutterCircular);
        assert_eq!(step(&mut planner, sheet.0, sheet.1), Step::ClearScraps);
        // the 8 cm skin at (0.395, -0.06): pushed towards the mold's hinge, then carried onto it
        let skin = ([0.355, -0.1, 0.0], [0.435, -0.02, 0.004]);
        let push = act(&mut planner, skin, "the pusher");
        assert_eq!(push.tool, ToolKind::Pusher);
        let [mx, my] = mold_xy();
        let to = nalgebra::Vector2::new(mx - 0.395, my + 0.06).normalize();
        let way = nalgebra::Vector2::new(push.params[0], push.params[1]);
        assert!(way.norm() > 0.002 && way.norm() <= 0.05 + 1e-6, "{way}");
        assert!(way.normalize().dot(&to) > 0.99, "pushed along {way}, the mold is along {to}");
        let small = act(&mut planner, skin, "the small spatula");
        assert_eq!(small.tool, ToolKind::SpatulaSmall);
        assert!((small.params[0] - (mx - 0.395)).abs() < 1e-4 && (small.params[1] - (my + 0.06)).abs() < 1e-4);
        let large = act(&mut planner, skin, "the large spatula");
        assert_eq!(large.tool, ToolKind::SpatulaLarge);
        let hook = act(&mut planner, skin, "the hook");
        assert_eq!((hook.tool, hook.params.len()), (ToolKind::Hook, 0));
        assert_eq!(step(&mut planner, skin.0, skin.1), Step::Done);
        assert_eq!(planner.stage().0, 9);
    }

    #[test]
    fn rolling_stops_after_the_most_rolls_and_no_dough_is_a_clear_error() {
        let params = DumplingParams { max_rolls: 3, ..DumplingParams::default() };
        let mut planner = Dumpling::new(params);
        planner.stage = 3;
        let lump = ([0.37, -0.085, 0.0], [0.41, -0.035, 0.018]);
        for _ in 0..3 {
            let a = act(&mut planner, lump, "a roll");
            assert_eq!(a.tool, ToolKind::RollerLarge);
        }
        let a = act(&mut planner, lump, "the circle cutter");
        assert_eq!(a.tool, ToolKind::CutterCircular);
        assert!(matches!(planner.plan(&[], None), Err(PlanError::Plan { .. })));
    }

    #[test]
    fn a_precoded_stage_runs_alone_and_ends_where_the_scripted_run_moves_on() {
        let mut planner = Dumpling::new(DumplingParams::default());
        let precoded: &mut dyn PrecodedTools = &mut planner;
        assert!(precoded.plans(ToolKind::Hook) && !precoded.plans(ToolKind::PunchCircle));
        let e = precoded.begin(ToolKind::PunchCircle).unwrap_err().to_string();
        assert!(e.contains("not one of the dumpling's precoded tools"), "{e}");
        let block = box_surface([0.36, -0.0875, 0.0], [0.42, -0.0325, 0.024]);
        assert_eq!(precoded.step(&block).unwrap(), None, "nothing begun");
        // the circle cutter, out of the scripted order: its cut, its scraps, then the stage is over (the scripted
        // run would go on to the pusher)
        precoded.begin(ToolKind::CutterCircular).unwrap();
        let cut = precoded.step(&block).unwrap().and_then(|s| s.action().cloned()).unwrap();
        assert_eq!(cut.tool, ToolKind::CutterCircular);
        assert_eq!(precoded.step(&block).unwrap(), Some(Step::ClearScraps));
        assert_eq!(precoded.step(&block).unwrap(), None);
        // the square press after it: one action
        precoded.begin(ToolKind::PressSquare).unwrap();
        let press = precoded.step(&block).unwrap().and_then(|s| s.action().cloned()).unwrap();
        assert_eq!((press.tool, press.params.clone()), (ToolKind::PressSquare, vec![0.0, 0.0, 0.012]));
        assert_eq!(precoded.step(&block).unwrap(), None);
        assert!(precoded.step(&[]).unwrap().is_none(), "over, whatever it sees");
        // a stage runs once
        assert!(!precoded.plans(ToolKind::CutterCircular) && !precoded.plans(ToolKind::PressSquare));
        assert!(precoded.plans(ToolKind::CutterPlanar) && precoded.plans(ToolKind::Hook));
        assert_eq!(precoded.why_not(ToolKind::PressSquare).as_deref(), Some("its precoded stage has run"));
        assert_eq!(precoded.why_not(ToolKind::Hook), None);
    }

    #[test]
    fn the_default_settings_read_back_from_toml_and_unknown_keys_are_refused() {
        let p = DumplingParams::default();
        let text = toml::to_string(&p).unwrap();
        assert_eq!(toml::from_str::<DumplingParams>(&text).unwrap(), p);
        assert_eq!(toml::from_str::<DumplingParams>("max_rolls = 4").unwrap().max_rolls, 4);
        assert!(toml::from_str::<DumplingParams>("max_roll = 4").unwrap_err().to_string().contains("max_roll"));
    }
}
