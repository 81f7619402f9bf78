//! The tool's motion for an action planned on a perceived dough: the simulated cell in kinematic mode
//! ([`robocook_sim::cell::SimCell::set_kinematic`]), whose arm and tool move as in the simulated action while the
//! dough stands still. The synthetic data ([`crate::synth`]) and the planners (through
//! [`robocook_planner::model::ToolMotion`]) take a dynamics model's tool keyframes from it.
use crate::collect::act_with_tool_keyframes;
use nalgebra::Point3;
use robocook_core::ToolKind;
use robocook_core::tool::tool_spec;
use robocook_planner::model::{ModelError, ToolMotion};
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
