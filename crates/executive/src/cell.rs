//! The `Cell` trait: what the executive asks of a robot cell, simulated or real. Nothing above it knows which one it
//! talks to. Each command answers done or the [`Failure`] that ended it.
use crate::state::{Action, Failure};
use robocook_core::ToolKind;
use robocook_core::frame::{CameraFrame, FrameRef, RobotSnapshot};
use robocook_sim::SimError;

/// A robot cell: four RGB-D cameras, the arm, the tool rack.
pub trait Cell {
    /// The four cameras' frame of this instant.
    fn observe(&mut self) -> Result<CameraFrame, Failure>;
    /// The frame of this instant lent to `use_frame`, without a copy where the cell can (the IPC cell lends the
    /// shared memory the cell wrote; by default, [`Cell::observe`]'s frame).
    fn observe_with(&mut self, use_frame: &mut dyn FnMut(&FrameRef<'_>)) -> Result<(), Failure> {
        let frame = self.observe()?;
        use_frame(&frame.as_frame_ref());
        Ok(())
    }
    /// The arm's state.
    fn robot(&self) -> RobotSnapshot;
    /// Fetches `tool` from its rack slot (the gripper empty).
    fn fetch(&mut self, tool: ToolKind) -> Result<(), Failure>;
    /// Puts the held tool back in its slot.
    fn put_back(&mut self) -> Result<(), Failure>;
    /// Runs one action with the held tool.
    fn act(&mut self, action: &Action) -> Result<(), Failure>;
    /// Lifts the held tool clear of the cameras.
    fn lift(&mut self) -> Result<(), Failure>;
    /// Clears the scraps of the last cut off the table: the knife's excess, the ring around the circle cutter's
    /// skin (a person does it in the real cell; the robot waits, the tool lifted). A cell that cannot (none was
    /// cut) fails it as the action it follows.
    fn clear_scraps(&mut self) -> Result<(), Failure>;
}

/// The simulated cell in this process: its actions end with the tool lifted to the travel height; [`Cell::lift`]
/// then parks it over its rack slot, out of the cameras' view of the dough ([`robocook_sim::cell::Cell::park`]).
impl Cell for robocook_sim::cell::Cell {
    fn observe(&mut self) -> Result<CameraFrame, Failure> {
        Ok(robocook_sim::cell::Cell::observe(self))
    }

    fn robot(&self) -> RobotSnapshot {
        robocook_sim::cell::Cell::robot(self)
    }

    fn fetch(&mut self, tool: ToolKind) -> Result<(), Failure> {
        robocook_sim::cell::Cell::fetch(self, tool).map_err(|e| rack_failure(tool, e))
    }

    fn put_back(&mut self) -> Result<(), Failure> {
        let Some(tool) = self.rigid.held() else { return Ok(()) };
        robocook_sim::cell::Cell::put_back(self).map_err(|e| rack_failure(tool, e))
    }

    fn act(&mut self, action: &Action) -> Result<(), Failure> {
        let fail = |e: SimError| match e {
            SimError::Unreachable { .. } => Failure::Unreachable { reason: e.to_string() },
            e => Failure::ActionFailed { tool: action.tool, reason: e.to_string() },
        };
        if !robocook_sim::cell::is_simulated(action.tool) {
            return Err(Failure::ActionFailed {
                tool: action.tool,
                reason: robocook_sim::cell::not_simulated(action.tool),
            });
        }
        robocook_sim::cell::Cell::act(self, &action.params, |_, _| ()).map_err(fail)?;
        Ok(())
    }

    fn lift(&mut self) -> Result<(), Failure> {
        let tool = self.rigid.held().unwrap_or(ToolKind::PressSquare);
        robocook_sim::cell::Cell::park(self).map_err(|e| rack_failure(tool, e))
    }

    fn clear_scraps(&mut self) -> Result<(), Failure> {
        let tool = self.rigid.held().unwrap_or(ToolKind::CutterPlanar);
        robocook_sim::cell::Cell::clear_scraps(self)
            .map(|_| ())
            .map_err(|e| Failure::ActionFailed { tool, reason: e.to_string() })
    }
}

fn rack_failure(tool: ToolKind, e: SimError) -> Failure {
    match e {
        SimError::Unreachable { .. } => Failure::Unreachable { reason: e.to_string() },
        e => Failure::GraspFailed { tool, reason: e.to_string() },
    }
}

/// The simulated cell with its dough perturbed ([`robocook_sim::cell::Cell::perturb`]) after given actions, before
/// the cameras look again: RoboCook's robustness test (`robocook run letter R --perturb 1:fold`). The executive
/// does not know; it finds the dough changed at its next perception.
pub struct Perturbed<'a> {
    /// The cell.
    pub cell: &'a mut robocook_sim::cell::Cell,
    /// (after how many actions, what): each applied once.
    plan: Vec<(usize, robocook_sim::cell::Perturbation)>,
    seed: u64,
    actions: usize,
    last_tool: Option<ToolKind>,
    /// What was applied: (after how many actions, what, MPM substeps of its settling).
    pub applied: Vec<(usize, robocook_sim::cell::Perturbation, usize)>,
}

impl<'a> Perturbed<'a> {
    /// `cell`, perturbed as `plan` says (after how many actions, what), with `seed`.
    pub fn new(
        cell: &'a mut robocook_sim::cell::Cell,
        plan: Vec<(usize, robocook_sim::cell::Perturbation)>,
        seed: u64,
    ) -> Self {
        Self { cell, plan, seed, actions: 0, last_tool: None, applied: Vec::new() }
    }

    fn perturb_due(&mut self) -> Result<(), Failure> {
        let due: Vec<_> = self.plan.iter().copied().filter(|(n, _)| *n == self.actions).collect();
        self.plan.retain(|(n, _)| *n != self.actions);
        for (n, kind) in due {
            let seed = self.seed.wrapping_add(n as u64);
            let substeps = self.cell.perturb(kind, seed).map_err(|e| Failure::ActionFailed {
                tool: self.last_tool.unwrap_or(ToolKind::PressSquare),
                reason: format!("perturbing the dough ({}) after it: {e}", kind.name()),
            })?;
            self.applied.push((n, kind, substeps));
        }
        Ok(())
    }
}

impl Cell for Perturbed<'_> {
    fn observe(&mut self) -> Result<CameraFrame, Failure> {
        self.perturb_due()?;
        Cell::observe(self.cell)
    }

    fn robot(&self) -> RobotSnapshot {
        Cell::robot(self.cell)
    }

    fn fetch(&mut self, tool: ToolKind) -> Result<(), Failure> {
        Cell::fetch(self.cell, tool)
    }

    fn put_back(&mut self) -> Result<(), Failure> {
        Cell::put_back(self.cell)
    }

    fn act(&mut self, action: &Action) -> Result<(), Failure> {
        Cell::act(self.cell, action)?;
        self.actions += 1;
        self.last_tool = Some(action.tool);
        Ok(())
    }

    fn lift(&mut self) -> Result<(), Failure> {
        Cell::lift(self.cell)
    }

    fn clear_scraps(&mut self) -> Result<(), Failure> {
        Cell::clear_scraps(self.cell)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use robocook_sim::cell::Perturbation;

    #[test]
    fn the_dough_is_perturbed_after_the_planned_action_and_only_then() {
        let material = robocook_sim::Material::builtin("dough").unwrap();
        let mut sim = robocook_sim::cell::Cell::new(material, 0.008, 0, (32, 18)).unwrap();
        let n0 = sim.dough.positions().len();
        let mut cell = Perturbed::new(&mut sim, vec![(1, Perturbation::AddPiece)], 3);
        cell.observe().unwrap();
        assert!(cell.applied.is_empty(), "nothing before the first action");
        let press = Action { tool: ToolKind::PressSquare, params: vec![0.0, 0.0, 0.015] };
        cell.fetch(ToolKind::PressSquare).unwrap();
        cell.act(&press).unwrap();
        assert_eq!(cell.cell.dough.positions().len(), n0, "not yet: the cameras have not looked");
        cell.observe().unwrap();
        assert_eq!(cell.applied.len(), 1);
        assert!(cell.cell.dough.positions().len() > n0, "a piece was added");
        let n1 = cell.cell.dough.positions().len();
        cell.observe().unwrap();
        assert_eq!(cell.cell.dough.positions().len(), n1, "once only");
    }
}
