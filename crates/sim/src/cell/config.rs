//! How the cell carries its actions out: the arm's speeds and heights, each tool family's clearances, the spatulas'
//! set-down, the settling after a change. One [`CellConfig`] per cell ([`SimCell::with_config`]), its defaults the
//! values the shipped data and models were made with; a TOML file of the same sections and keys
//! (`crates/sim/cells/default.toml` lists them all) changes any of them ([`CellConfig::load`]). What an action may
//! be (the tools' bounds, the grid and camera settings a cell accepts) is not tuning: that lives in `limits.rs`.
use crate::SimError;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The cell's tuning, by action family.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CellConfig {
    /// The arm between and around the actions.
    pub motion: MotionConfig,
    /// The grippers.
    pub grip: GripConfig,
    /// The rollers.
    pub roll: RollConfig,
    /// The knife and the circle cutter.
    pub cut: CutConfig,
    /// The pusher.
    pub push: PushConfig,
    /// The spatulas.
    pub carry: CarryConfig,
    /// The mold's hook and the filling.
    pub mold: MoldConfig,
    /// The perturbations between actions.
    pub perturb: PerturbConfig,
    /// The table under the dough.
    pub table: TableConfig,
}

/// The table under the dough.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TableConfig {
    /// Whether the table holds the grid nodes on its plane as those under it ([`crate::Table::holds_plane`]): on,
    /// rolled and pressed dough keeps the volume det F gives it; off, the default the shipped material, plans and
    /// models were made with, it packs.
    pub holds_plane: bool,
}

/// The arm between and around the actions.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionConfig {
    /// How high the tool's tip travels over the table between the rack and the dough, m.
    pub safe_height_m: f32,
    /// Arm speed in free space, m/s.
    pub travel_speed: f32,
    /// Tool speed in and near the dough, m/s.
    pub press_speed: f32,
    /// How far above the dough's top an action starts and ends, m.
    pub approach_m: f32,
    /// Step of the arm in free space, s (in the dough the arm steps with the MPM substep).
    pub travel_dt_s: f32,
    /// How near the dough a collider must come for the dough to be simulated, m.
    pub contact_margin_m: f32,
    /// Below this speed of every particle the dough is at rest, m/s.
    pub rest_speed: f32,
    /// Substeps at most for the dough to come to rest after an action.
    pub settle_substeps: usize,
}

impl Default for MotionConfig {
    fn default() -> Self {
        Self {
            safe_height_m: 0.12,
            travel_speed: 0.25,
            press_speed: 0.05,
            approach_m: 0.01,
            travel_dt_s: 0.01,
            contact_margin_m: 0.005,
            rest_speed: 0.002,
            settle_substeps: 2000,
        }
    }
}

/// The grippers (`{r, theta, d}`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GripConfig {
    /// How far above the dough's lowest point a gripper's finger tips come down, m.
    pub tip_m: f32,
    /// How fast a gripper closes and opens (the rate of the finger frames' distance), m/s: the Franka Hand's fastest
    /// (at half of it a rod pinch ends within 0.5 mm Chamfer of this one, for twice the substeps).
    pub speed: f32,
}

impl Default for GripConfig {
    fn default() -> Self {
        Self { tip_m: 0.002, speed: 0.1 }
    }
}

/// The rollers (`{x, y, z, theta}`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RollConfig {
    /// How far a roller rolls after pressing (the reference's 0.12 m), m.
    pub distance_m: f32,
}

impl Default for RollConfig {
    fn default() -> Self {
        Self { distance_m: 0.12 }
    }
}

/// The knife and the circle cutter (`{x, y}`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CutConfig {
    /// How high over the table the cutting edge stops, m: through the dough, not into the table.
    pub edge_clearance_m: f32,
    /// The gap a cut leaves in the dough, m: the 2 mm blade and a little more, so that the two pieces stand apart by
    /// more than the particles' spacing at 4 mm cells (2 mm) plus its jitter.
    pub kerf_m: f32,
}

impl Default for CutConfig {
    fn default() -> Self {
        Self { edge_clearance_m: 0.0005, kerf_m: 0.004 }
    }
}

/// The pusher (`{x, y}`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PushConfig {
    /// How far behind the dough the plate (and a spatula's blade) comes down, m: more than the contact margin, so it
    /// comes down beside the dough, not on it.
    pub start_gap_m: f32,
    /// How far over the dough's lowest point the pusher's edge moves, m: low enough to take a 3 mm skin along whole.
    pub tip_m: f32,
}

impl Default for PushConfig {
    fn default() -> Self {
        Self { start_gap_m: 0.008, tip_m: 0.0005 }
    }
}

/// The spatulas (`{x, y}`): the dough lifted, carried and set down.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CarryConfig {
    /// How far over the table the blade slides under the dough, m.
    pub clearance_m: f32,
    /// How high the blade lifts the dough (its underside over the table), m.
    pub lift_m: f32,
    /// How far past the dough's far side the leading edge slides, m.
    pub scoop_beyond_m: f32,
    /// How near the stem the dough may come on the blade, m.
    pub stem_clearance_m: f32,
    /// How fast the dough is carried, m/s: slowly enough that the dough, held only by the blade's friction, keeps up
    /// (it slips by about v^2 / (2 mu g') at the start and the end, g' the gravity on the quasi-static inertia).
    pub speed: f32,
    /// How high over the table (over the open mold: its rims) the leading edge comes down to set the piece down, m.
    pub set_down_edge_m: f32,
    /// How far the blade tilts to let the filling slide off, degrees: the tangent of 30 degrees, 0.58, is over the
    /// blade's friction, 0.5, so it slides slowly and comes to rest across the edge (the arm reaches about 38).
    pub set_down_tilt_deg: f32,
    /// How far the filling comes back with a tilted blade pulling out from under it, m: the carry goes that much
    /// further.
    pub pull_out_drag_m: f32,
    /// How far a tilted blade pulls back out along itself after the filling has slid off, m.
    pub pull_out_m: f32,
    /// How far past the piece's goal the leading edge is carried before the level blade pulls out from under it, m.
    /// A 7 cm skin lies with its centre about 4 cm behind the edge, so it is carried 1.5 cm past its goal and comes
    /// back about that much: set on the open mold it lands within 0.5 cm of the hinge at 3 mm cells and 1 cm past it
    /// at 4 mm, the table's plane held or not. (Carried 0.5 cm further it lands 2.5 cm short, its far edge holding on
    /// the rim's step.)
    pub peel_drag_m: f32,
    /// How long the dough a level blade has left falls onto what is under it at least, s (a few mm under the
    /// quasi-static inertia's gravity take about 0.15 s).
    pub peel_fall_s: f32,
    /// How far past the blade's length a peeling blade pulls back, m.
    pub peel_beyond_m: f32,
    /// Below this speed of all but a hundredth of its particles the filling has stopped sliding off a tilted blade,
    /// m/s (it creeps on at the rest speed for seconds).
    pub slid_off_speed: f32,
    /// How long a tilted blade waits at most for the filling to slide off and come to rest, s.
    pub slide_off_s: f32,
}

impl Default for CarryConfig {
    fn default() -> Self {
        Self {
            clearance_m: 0.0005,
            lift_m: 0.03,
            scoop_beyond_m: 0.005,
            stem_clearance_m: 0.005,
            speed: 0.03,
            set_down_edge_m: 0.004,
            set_down_tilt_deg: 30.0,
            pull_out_drag_m: 0.01,
            pull_out_m: 0.04,
            peel_drag_m: 0.055,
            peel_fall_s: 0.3,
            peel_beyond_m: 0.02,
            slid_off_speed: 0.005,
            slide_off_s: 3.0,
        }
    }
}

impl CarryConfig {
    /// [`CarryConfig::set_down_tilt_deg`] in radians.
    pub fn set_down_tilt_rad(&self) -> f32 {
        self.set_down_tilt_deg * std::f32::consts::PI / 180.0
    }
}

/// The mold's hook and the filling.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MoldConfig {
    /// How long the hook holds the mold closed, s.
    pub press_s: f32,
    /// How high over what is under it the filling is dropped from, m.
    pub filling_drop_m: f32,
}

impl Default for MoldConfig {
    fn default() -> Self {
        Self { press_s: 0.5, filling_drop_m: 0.002 }
    }
}

/// The perturbations between actions.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PerturbConfig {
    /// The piece `add_piece` drops, m.
    pub piece_size_m: [f32; 3],
    /// Substeps at most for the dough (and a dropped filling) to come to rest after a change: at 4 mm cells a fold
    /// takes about 4,000, a blob 6,500 (an undeformed blob rings long, the solver having no damping but the grid's).
    pub settle_substeps: usize,
}

impl Default for PerturbConfig {
    fn default() -> Self {
        Self { piece_size_m: [0.024, 0.024, 0.012], settle_substeps: 8000 }
    }
}

impl CellConfig {
    /// Checks the values: every length, speed and duration finite and positive (the clearances and the drags may be
    /// zero), the tilt between 0 and 60 degrees, the settling budgets at least one substep.
    pub fn validate(&self) -> Result<(), SimError> {
        let (m, g, c, p, k, o) = (&self.motion, &self.grip, &self.cut, &self.push, &self.carry, &self.mold);
        let positive = [
            ("motion.safe_height_m", m.safe_height_m),
            ("motion.travel_speed", m.travel_speed),
            ("motion.press_speed", m.press_speed),
            ("motion.approach_m", m.approach_m),
            ("motion.travel_dt_s", m.travel_dt_s),
            ("motion.contact_margin_m", m.contact_margin_m),
            ("motion.rest_speed", m.rest_speed),
            ("grip.speed", g.speed),
            ("roll.distance_m", self.roll.distance_m),
            ("cut.kerf_m", c.kerf_m),
            ("push.start_gap_m", p.start_gap_m),
            ("carry.lift_m", k.lift_m),
            ("carry.speed", k.speed),
            ("carry.pull_out_m", k.pull_out_m),
            ("carry.slid_off_speed", k.slid_off_speed),
            ("carry.slide_off_s", k.slide_off_s),
            ("mold.press_s", o.press_s),
            ("perturb.piece_size_m[0]", self.perturb.piece_size_m[0]),
            ("perturb.piece_size_m[1]", self.perturb.piece_size_m[1]),
            ("perturb.piece_size_m[2]", self.perturb.piece_size_m[2]),
        ];
        let non_negative = [
            ("grip.tip_m", g.tip_m),
            ("cut.edge_clearance_m", c.edge_clearance_m),
            ("push.tip_m", p.tip_m),
            ("carry.clearance_m", k.clearance_m),
            ("carry.scoop_beyond_m", k.scoop_beyond_m),
            ("carry.stem_clearance_m", k.stem_clearance_m),
            ("carry.set_down_edge_m", k.set_down_edge_m),
            ("carry.pull_out_drag_m", k.pull_out_drag_m),
            ("carry.peel_drag_m", k.peel_drag_m),
            ("carry.peel_fall_s", k.peel_fall_s),
            ("carry.peel_beyond_m", k.peel_beyond_m),
            ("mold.filling_drop_m", o.filling_drop_m),
        ];
        let bad =
            |what: &'static str, value: f32, range: &'static str| Err(SimError::BadCellConfig { what, value, range });
        for (what, v) in positive {
            if !(v > 0.0 && v.is_finite()) {
                return bad(what, v, "> 0");
            }
        }
        for (what, v) in non_negative {
            if !(v >= 0.0 && v.is_finite()) {
                return bad(what, v, ">= 0");
            }
        }
        if !(0.0..=60.0).contains(&k.set_down_tilt_deg) {
            return bad("carry.set_down_tilt_deg", k.set_down_tilt_deg, "0 ..= 60");
        }
        for (what, n) in
            [("motion.settle_substeps", m.settle_substeps), ("perturb.settle_substeps", self.perturb.settle_substeps)]
        {
            if n == 0 {
                return bad(what, 0.0, ">= 1");
            }
        }
        Ok(())
    }

    /// Parses and validates TOML text (any section or key left out keeps its default); `source` names it in errors.
    pub fn from_toml(text: &str, source: &str) -> Result<Self, SimError> {
        let c: Self = toml::from_str(text)
            .map_err(|e| SimError::CellConfigFile { path: source.into(), reason: e.to_string() })?;
        c.validate()?;
        Ok(c)
    }

    /// The configuration in the file at `path`, or the defaults where there is none.
    pub fn load_or_default(path: Option<&Path>) -> Result<Self, SimError> {
        path.map_or(Ok(Self::default()), Self::load)
    }

    /// Reads a cell configuration file.
    pub fn load(path: &Path) -> Result<Self, SimError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| SimError::CellConfigFile { path: path.display().to_string(), reason: e.to_string() })?;
        Self::from_toml(&text, &path.display().to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_file_lists_every_default() {
        let text = include_str!("../../cells/default.toml");
        assert_eq!(CellConfig::from_toml(text, "default.toml").unwrap(), CellConfig::default());
        // every key is in it: a file of one section less parses to the same defaults, so count the keys instead
        let keys = text.lines().filter(|l| l.contains(" = ")).count();
        assert_eq!(keys, 8 + 2 + 1 + 2 + 2 + 14 + 2 + 2 + 1, "default.toml lists every key once");
    }

    #[test]
    fn unknown_keys_and_bad_values_are_refused() {
        let e = CellConfig::from_toml("[motion]\ntravel_sped = 0.3\n", "x.toml").unwrap_err();
        assert!(
            matches!(&e, SimError::CellConfigFile { path, reason } if path == "x.toml" && reason.contains("travel_sped")),
            "{e}"
        );
        let e = CellConfig::from_toml("[wobble]\n", "x.toml").unwrap_err();
        assert!(matches!(e, SimError::CellConfigFile { .. }), "{e}");
        let e = CellConfig::from_toml("[grip]\nspeed = -0.1\n", "x.toml").unwrap_err();
        assert!(matches!(e, SimError::BadCellConfig { what: "grip.speed", .. }), "{e}");
        let e = CellConfig::from_toml("[carry]\nset_down_tilt_deg = 80.0\n", "x").unwrap_err();
        assert!(matches!(e, SimError::BadCellConfig { what: "carry.set_down_tilt_deg", .. }), "{e}");
        let e = CellConfig::from_toml("[perturb]\nsettle_substeps = 0\n", "x").unwrap_err();
        assert!(matches!(e, SimError::BadCellConfig { what: "perturb.settle_substeps", .. }), "{e}");
        let e = CellConfig::load(Path::new("/nonexistent.toml")).unwrap_err();
        assert!(matches!(e, SimError::CellConfigFile { .. }), "{e}");
        // a part given keeps the rest at its defaults
        let c = CellConfig::from_toml("[roll]\ndistance_m = 0.1\n", "x").unwrap();
        assert_eq!(c.roll.distance_m, 0.1);
        assert_eq!(CellConfig { roll: RollConfig::default(), ..c }, CellConfig::default());
        let c = CellConfig::from_toml("[table]\nholds_plane = true\n", "x").unwrap();
        assert!(c.table.holds_plane);
        // the shipped cell with the table's fix on differs from the default in that alone
        let held = CellConfig::from_toml(include_str!("../../cells/plane_held.toml"), "plane_held.toml").unwrap();
        assert_eq!(held, CellConfig { table: TableConfig { holds_plane: true }, ..CellConfig::default() });
        assert_ne!(held, CellConfig::default());
        let e = CellConfig::from_toml("[table]\nholds_plane = 1\n", "x").unwrap_err();
        assert!(matches!(e, SimError::CellConfigFile { .. }), "{e}");
    }
}
