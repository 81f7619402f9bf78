//! The tool's motion for an action planned on a perceived dough: the simulated cell in kinematic mode
//! ([`robocook_sim::cell::SimCell::set_kinematic`]), whose arm and tool move as in the simulated action while the
//! dough stands still. The synthetic data (`robocook synth`) and the planners (through
//! [`crate::model::ToolMotion`]) take a dynamics model's tool keyframes from it; the data collection and the real
//! check take theirs from a simulated action ([`act_with_tool_keyframes`]).
use crate::model::{ModelError, ToolMotion};
use nalgebra::Point3;
use robocook_core::ToolKind;
use robocook_core::tool::tool_spec;
use robocook_sim::SimError;
use robocook_sim::cell::{CellConfig, SimCell};
use std::collections::BTreeMap;

/// Keyframes per action (the dynamics models' 16).
pub const KEYFRAMES: usize = 16;

/// A kinematic cell with one tool in hand, and the arm's configuration every motion starts from (so that a motion
/// does not depend on the ones before it).
pub struct DryCell {
    cell: SimCell,
    home: [f32; robocook_sim::arm::DOF],
}

impl DryCell {
    /// A cell in kinematic mode, carrying actions out as `config` says, with `tool` fetched, on a grid over the work
    /// area (its dough is replaced by each dough's particles before an action is placed).
    pub fn new(tool: ToolKind, config: &CellConfig) -> Result<Self, SimError> {
        let material = robocook_sim::Material::builtin("dough")?;
        let dough = robocook_sim::scene::dough_block(material, 0.008, 0)?;
        let mut cell = SimCell::with_dough(dough, 0, (64, 36))?.with_config(*config)?;
        cell.set_kinematic(true);
        cell.fetch(tool)?;
        Ok(Self { home: cell.configuration(), cell })
    }

    /// The tool in hand.
    pub fn tool(&self) -> ToolKind {
        self.cell.rigid().held().expect("a dry cell holds its tool")
    }

    /// The tool's action space for `dough`.
    pub fn bounds(&mut self, dough: &[Point3<f32>]) -> Result<Vec<[f32; 2]>, SimError> {
        self.cell.reshape_dough(dough.iter().map(|p| p.coords).collect())?;
        let (extent, _, _) = self.cell.dough_extent();
        Ok(tool_spec(self.tool()).action_space.bounds(extent))
    }

    /// The tool's particles at the 16 keyframes of the action `params` on `dough`; refused as the cell refuses
    /// the action (out of its bounds for the dough, or of the arm's reach).
    pub fn keyframes(&mut self, dough: &[Point3<f32>], params: &[f32]) -> Result<Vec<Vec<Point3<f32>>>, SimError> {
        self.cell.reshape_dough(dough.iter().map(|p| p.coords).collect())?;
        self.cell.can_act(self.tool(), params)?;
        self.cell.put_arm(self.home)?;
        act_with_tool_keyframes(&mut self.cell, params, KEYFRAMES)
    }
}

/// [`ToolMotion`] from kinematic cells, one per tool, made when first asked for.
pub struct KinematicMotion {
    config: CellConfig,
    cells: BTreeMap<ToolKind, DryCell>,
}

impl KinematicMotion {
    /// Motions as a cell carrying actions out as `config` says makes them.
    pub fn new(config: CellConfig) -> Self {
        Self { config, cells: BTreeMap::new() }
    }

    fn cell(&mut self, tool: ToolKind) -> Result<&mut DryCell, ModelError> {
        if !self.cells.contains_key(&tool) {
            let c = DryCell::new(tool, &self.config).map_err(|e| ModelError::Input(format!("{}: {e}", tool.name())))?;
            self.cells.insert(tool, c);
        }
        Ok(self.cells.get_mut(&tool).expect("just made"))
    }
}

impl ToolMotion for KinematicMotion {
    fn keyframes(
        &mut self,
        dough: &[Point3<f32>],
        tool: ToolKind,
        params: &[f32],
    ) -> Result<Vec<Vec<Point3<f32>>>, ModelError> {
        self.cell(tool)?.keyframes(dough, params).map_err(|e| ModelError::Input(format!("{}: {e}", tool.name())))
    }

    fn bounds(&mut self, dough: &[Point3<f32>], tool: ToolKind) -> Result<Vec<[f32; 2]>, ModelError> {
        self.cell(tool)?.bounds(dough).map_err(|e| ModelError::Input(format!("{}: {e}", tool.name())))
    }
}

/// The particles of `tool`, held by the arm as it stands in `rigid` (fingers at its gripper width), world, m.
pub fn held_tool_particles(rigid: &robocook_sim::rigid::RigidCell, tool: ToolKind) -> Vec<Point3<f32>> {
    snapshot_particles(&rigid.snapshot(), tool)
}

/// The particles of `tool` held by the arm as `r` records it.
fn snapshot_particles(r: &robocook_core::frame::RobotSnapshot, tool: ToolKind) -> Vec<Point3<f32>> {
    robocook_perception::ToolState { tool, world_from_ee: r.ee_pose, gripper_width_m: r.gripper_width_m }
        .particles_in_world()
}

/// How far a tool moved between two poses of its particles: their mean displacement, m (the travel that spaces the
/// collection's frames and the keyframes).
pub fn mean_travel(before: &[Point3<f32>], after: &[Point3<f32>]) -> f32 {
    before.iter().zip(after).map(|(p, q)| (p - q).norm()).sum::<f32>() / before.len().max(1) as f32
}

/// Runs `params` with the cell's held tool and returns the tool's particles at `k` keyframes of it, spaced by equal
/// travel of the tool's particles over the steps the cell simulates the dough (the tool within its reach), the first
/// and last such steps included: the tool input a dynamics model takes for an action it has not seen performed (the
/// collection's frames and `robocook_record::episode_samples`' keyframes are spaced the same way). The dough is
/// simulated too (the
/// cell places an action from the dough as it is), so this costs a whole simulated action.
pub fn act_with_tool_keyframes(
    cell: &mut robocook_sim::cell::SimCell,
    params: &[f32],
    k: usize,
) -> Result<Vec<Vec<Point3<f32>>>, robocook_sim::SimError> {
    let Some(tool) = cell.rigid().held() else {
        return Err(robocook_sim::SimError::NoToolHeld { doing: "tool keyframes", wants: "one" });
    };
    // each step's arm state, and the tool's particles only at the last step (the travel's) and the keyframes
    let mut steps: Vec<robocook_core::frame::RobotSnapshot> = Vec::new();
    let mut last: Option<Vec<Point3<f32>>> = None;
    let mut travel: Vec<f32> = Vec::new();
    cell.act(params, |rigid, _| {
        let step = rigid.snapshot();
        let now = snapshot_particles(&step, tool);
        let moved = last.as_ref().map_or(0.0, |last| mean_travel(last, &now));
        travel.push(travel.last().copied().unwrap_or(0.0) + moved);
        steps.push(step);
        last = Some(now);
    })?;
    if steps.is_empty() {
        return Err(robocook_sim::SimError::BadInput {
            what: "tool keyframes",
            reason: "the action never came within reach of the dough".into(),
        });
    }
    Ok(robocook_record::keyframe_indices(&travel, k).into_iter().map(|i| snapshot_particles(&steps[i], tool)).collect())
}
