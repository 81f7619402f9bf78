//! The simulated cell as a [`Cell`]: [`robocook_sim::cell::SimCell`] in this process, and [`Perturbed`], the same
//! with its dough perturbed between actions.
use crate::{Action, Cell, Failure};
use robocook_core::ToolKind;
use robocook_core::frame::{CameraFrame, RobotSnapshot};
use robocook_sim::SimError;

/// The simulated cell in this process: its actions end with the tool lifted to the travel height; [`Cell::lift`]
/// then parks it over its rack slot, out of the cameras' view of the dough ([`robocook_sim::cell::SimCell::park`]).
impl Cell for robocook_sim::cell::SimCell {
    fn observe(&mut self) -> Result<CameraFrame, Failure> {
        Ok(robocook_sim::cell::SimCell::observe(self))
    }

    fn robot(&self) -> RobotSnapshot {
        robocook_sim::cell::SimCell::robot(self)
    }

    fn fetch(&mut self, tool: ToolKind) -> Result<(), Failure> {
        robocook_sim::cell::SimCell::fetch(self, tool).map_err(|e| rack_failure(tool, e))
    }

    fn put_back(&mut self) -> Result<(), Failure> {
        let Some(tool) = self.rigid().held() else { return Ok(()) };
        robocook_sim::cell::SimCell::put_back(self).map_err(|e| rack_failure(tool, e))
    }

    fn act(&mut self, action: &Action) -> Result<(), Failure> {
        let fail = |e: SimError| match e {
            SimError::Unreachable { .. } => Failure::Unreachable { reason: e.to_string() },
            e => Failure::ActionFailed { tool: Some(action.tool), reason: e.to_string() },
        };
        if !robocook_sim::cell::is_simulated(action.tool) {
            return Err(Failure::ActionFailed {
                tool: Some(action.tool),
                reason: robocook_sim::cell::not_simulated(action.tool),
            });
        }
        robocook_sim::cell::SimCell::act(self, &action.params, |_, _| ()).map_err(fail)?;
        Ok(())
    }

    fn lift(&mut self) -> Result<(), Failure> {
        // nothing held: nothing to lift out of the way
        let Some(tool) = self.rigid().held() else { return Ok(()) };
        robocook_sim::cell::SimCell::park(self).map_err(|e| rack_failure(tool, e))
    }

    fn clear_scraps(&mut self) -> Result<(), Failure> {
        let tool = self.rigid().held();
        robocook_sim::cell::SimCell::clear_scraps(self)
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

/// The simulated cell with its dough perturbed ([`robocook_sim::cell::SimCell::perturb`]) after given actions, before
/// the cameras look again: RoboCook's robustness test (`robocook run letter R --perturb 1:fold`). The executive
/// does not know; it finds the dough changed at its next perception.
pub struct Perturbed<'a> {
    /// The cell.
    pub cell: &'a mut robocook_sim::cell::SimCell,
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
        cell: &'a mut robocook_sim::cell::SimCell,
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
                tool: self.last_tool,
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
        let mut sim = robocook_sim::cell::SimCell::new(material, 0.008, 0, (32, 18)).unwrap();
        let n0 = sim.dough().positions().len();
        let mut cell = Perturbed::new(&mut sim, vec![(1, Perturbation::AddPiece)], 3);
        cell.observe().unwrap();
        assert!(cell.applied.is_empty(), "nothing before the first action");
        let press = Action { tool: ToolKind::PressSquare, params: vec![0.0, 0.0, 0.015] };
        cell.fetch(ToolKind::PressSquare).unwrap();
        cell.act(&press).unwrap();
        assert_eq!(cell.cell.dough().positions().len(), n0, "not yet: the cameras have not looked");
        cell.observe().unwrap();
        assert_eq!(cell.applied.len(), 1);
        assert!(cell.cell.dough().positions().len() > n0, "a piece was added");
        let n1 = cell.cell.dough().positions().len();
        cell.observe().unwrap();
        assert_eq!(cell.cell.dough().positions().len(), n1, "once only");
    }
}
