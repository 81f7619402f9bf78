//! One action in a fresh simulated cell, as `robocook sim act` runs it: the scene the tool needs ([`prepare`]: the
//! hook gets the open mold with a skin and a ball of filling on it), the one figure that says what the action changed
//! ([`Effect`]), and the instant its `during` frame is taken ([`Effect::deepest`]).
use nalgebra::{Point3, Vector2};
use robocook_core::tool::{spatula_blade, tool_spec};
use robocook_core::{ToolCategory, ToolKind};
use robocook_sim::cell::SimCell;
use robocook_sim::rigid::RigidCell;
use robocook_sim::{Material, Mpm, SimError};

/// The skin [`prepare`] lays on the open mold for the hook to fold: side and thickness, m.
pub const HOOK_SKIN_M: [f32; 2] = [0.054, 0.003];
/// The ball of filling [`prepare`] drops on the skin's half over the mold's base: its diameter, and its centre's
/// offset from the hinge, m.
pub const HOOK_FILLING_M: [f32; 2] = [0.012, -0.015];

/// Lays out `cell` for `tool`: for the hook, which closes the dumpling mold, the mold on the table, open, with a
/// [`HOOK_SKIN_M`] skin on it in place of the block and a [`HOOK_FILLING_M`] ball of filling on the skin's half over
/// the base; nothing for the other tools.
pub fn prepare(cell: &mut SimCell, tool: ToolKind) -> Result<(), SimError> {
    if tool != ToolKind::Hook {
        return Ok(());
    }
    cell.place_mold()?;
    let dx = cell.dough().grid().dx;
    cell.reshape_dough(robocook_sim::scene::skin_on_mold(HOOK_SKIN_M[0], HOOK_SKIN_M[1], dx / 2.0, cell.seed()))?;
    let c = robocook_core::tool::mold_spec().world_from_mold.translation.vector;
    cell.add_filling([c.x, c.y + HOOK_FILLING_M[1]], HOOK_FILLING_M[0], Material::builtin("filling")?)?;
    Ok(())
}

/// What an action changes, measured the same way before and after it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Measure {
    /// A gripper: the dough's width along the closing direction on the fingers' line (within 3 mm of it, above 6 mm).
    WidthBetweenFingers,
    /// The knife: the gap across the cut, from the last particle on the blade's near side to the first beyond it.
    GapAcrossCut,
    /// The pusher: how far the dough's centre moved along the push.
    CentreAlongPush,
    /// A spatula: how far the dough's centre moved.
    CentreMoved,
    /// The hook: the share of the skin on the mold base's half (a half before, all of it folded).
    ShareOnBaseHalf,
    /// The others: the dough's top under the tool's centre (within 1 cm of it).
    TopUnderTool,
}

impl Measure {
    /// The key a JSON report gives it.
    pub fn key(self) -> &'static str {
        match self {
            Measure::WidthBetweenFingers => "width_between_fingers_m",
            Measure::GapAcrossCut => "gap_across_cut_m",
            Measure::CentreAlongPush => "centre_moved_along_push_m",
            Measure::CentreMoved => "centre_moved_m",
            Measure::ShareOnBaseHalf => "share_on_base_half",
            Measure::TopUnderTool => "top_under_tool_m",
        }
    }

    /// What it is, in words, with its unit's suffix.
    pub fn describe(self) -> (&'static str, &'static str) {
        match self {
            Measure::WidthBetweenFingers => ("the dough's width between the fingers", " m"),
            Measure::GapAcrossCut => ("the gap across the cut", " m"),
            Measure::CentreAlongPush => ("how far the dough's centre moved along the push", " m"),
            Measure::CentreMoved => ("how far the dough's centre moved", " m"),
            Measure::ShareOnBaseHalf => ("the share of the skin on the mold's base half", ""),
            Measure::TopUnderTool => ("the dough's top under the tool", " m"),
        }
    }
}

/// The effect of `tool`'s action with `params` on the dough of a cell, fixed before the action: where the tool acts
/// and how the change is measured.
#[derive(Clone, Debug)]
pub struct Effect {
    /// What is measured.
    pub measure: Measure,
    tool: ToolKind,
    params: Vec<f32>,
    /// The dough's centre before the action (xy).
    c0: Vector2<f32>,
    /// Where the tool acts (xy), and its closing or cutting direction.
    centre: Vector2<f32>,
    axis: Vector2<f32>,
    /// The height (or the mold's angle) at which the action is at its deepest.
    target: f32,
}

impl Effect {
    /// The effect of `tool` acting with `params` on `cell`'s dough as it is now.
    pub fn new(cell: &SimCell, tool: ToolKind, params: &[f32]) -> Self {
        let measure = if tool.category() == ToolCategory::Gripper {
            Measure::WidthBetweenFingers
        } else if tool == ToolKind::CutterPlanar {
            Measure::GapAcrossCut
        } else if tool == ToolKind::Pusher {
            Measure::CentreAlongPush
        } else if spatula_blade(tool).is_some() {
            Measure::CentreMoved
        } else if tool == ToolKind::Hook {
            Measure::ShareOnBaseHalf
        } else {
            Measure::TopUnderTool
        };
        let (_, c0, bottom) = cell.dough_extent();
        let quarter = std::f32::consts::FRAC_PI_4;
        let (centre, axis) = match (measure, params) {
            (Measure::WidthBetweenFingers, [r, theta, ..]) => (
                Vector2::new(c0.x - r * (theta - quarter).sin(), c0.y + r * (theta - quarter).cos()),
                Vector2::new(-(theta + quarter).sin(), (theta + quarter).cos()),
            ),
            (_, [x, y, ..]) => (Vector2::new(c0.x + x, c0.y + y), Vector2::x()),
            _ => (c0.xy(), Vector2::x()),
        };
        let config = cell.config();
        let target = if robocook_sim::cell::cuts(tool) {
            config.cut.edge_clearance_m
        } else if tool == ToolKind::Pusher {
            bottom + config.grip.tip_m
        } else if measure == Measure::CentreMoved {
            0.5 * config.carry.lift_m
        } else if measure == Measure::ShareOnBaseHalf {
            std::f32::consts::PI - 1e-3
        } else {
            bottom + params.get(2).copied().unwrap_or(0.0)
        };
        Self { measure, tool, params: params.to_vec(), c0: c0.xy(), centre, axis, target }
    }

    /// The measure on `cell`'s dough now.
    pub fn measure(&self, cell: &SimCell) -> f32 {
        let x = cell.dough().positions();
        let mean_xy = || x.iter().map(|p| p.xy()).sum::<Vector2<f32>>() / x.len().max(1) as f32;
        match self.measure {
            Measure::WidthBetweenFingers => {
                let normal = Vector2::new(-self.axis.y, self.axis.x);
                let along: Vec<f32> = x
                    .iter()
                    .filter(|p| p.z > 0.006 && (p.xy() - self.centre).dot(&normal).abs() < 0.003)
                    .map(|p| (p.xy() - self.centre).dot(&self.axis))
                    .collect();
                along.iter().cloned().fold(f32::MIN, f32::max) - along.iter().cloned().fold(f32::MAX, f32::min)
            }
            Measure::CentreAlongPush => {
                let way = Vector2::new(self.params[0], self.params[1]).normalize();
                (mean_xy() - self.c0).dot(&way)
            }
            Measure::ShareOnBaseHalf => {
                let c = robocook_core::tool::mold_spec().world_from_mold.translation.y;
                let skin = &x[..cell.dough().filling_start()];
                skin.iter().filter(|p| p.y < c).count() as f32 / skin.len().max(1) as f32
            }
            Measure::CentreMoved => (mean_xy() - self.c0).norm(),
            Measure::GapAcrossCut => {
                let left = x.iter().filter(|p| p.x < self.centre.x).map(|p| p.x).fold(f32::MIN, f32::max);
                let right = x.iter().filter(|p| p.x >= self.centre.x).map(|p| p.x).fold(f32::MAX, f32::min);
                right - left
            }
            Measure::TopUnderTool => {
                let c = self.centre;
                let under = x.iter().filter(|p| (p.x - c.x).abs() < 0.01 && (p.y - c.y).abs() < 0.01);
                under.map(|p| p.z).fold(f32::MIN, f32::max)
            }
        }
    }

    /// Whether the action is at its deepest in this step of it: the tool's tip at its lowest, a gripper at its
    /// width, a spatula's dough lifted (its lowest point over half the lift), the hook's mold closed.
    pub fn deepest(&self, rigid: &RigidCell, dough: &Mpm) -> bool {
        match self.measure {
            Measure::WidthBetweenFingers => rigid.gripper_width() < self.params[2] + 1e-4,
            Measure::CentreMoved => dough.positions().iter().all(|p| p.z > self.target),
            Measure::ShareOnBaseHalf => rigid.mold_angle().is_some_and(|a| a > self.target),
            _ => (rigid.fingertip() * Point3::new(0.0, 0.0, tool_spec(self.tool).tip_z_m)).z < self.target + 1e-4,
        }
    }
}
