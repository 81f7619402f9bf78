//! Planning through the learned dynamics models towards a target: for each tool of a sequence, an action from the
//! tool's policy (one forward pass) or from CEM through its GNN (the reference's CEM+GNN), the action's result
//! predicted by the GNN, and the stage's end decided as the reference decides it.
//!
//! A stage (one tool) ends when the mean-centred Chamfer distance to the target is under
//! [`STAGE_DONE_M`] (the reference's 0.015 m), when the tool's best action is not predicted to bring the dough
//! nearer the target (Chamfer + EMD), or after the tool's action budget (4; 5 for rollers). Each call plans from the
//! dough as perceived then, so every action is replanned from what the cameras saw. The tools come in the given
//! order (a letter's `tools.txt`); the tool classifier that picks them from the dough and the target is not built
//! yet.
use crate::cem::{CemSettings, cost, plan_action};
use crate::model::{DynamicsModel, ModelError, PolicyModel, ToolMotion};
use crate::{PlanError, Planner, Step};
use nalgebra::Point3;
use robocook_core::{Action, ToolKind};
use std::collections::BTreeMap;
use std::time::Instant;

/// A stage is done when the mean-centred Chamfer distance to the target is under this, m (the reference's).
pub const STAGE_DONE_M: f64 = 0.015;

/// Where a tool's actions come from.
pub enum ActionSource {
    /// The tools' policies, by tool.
    Policies(BTreeMap<ToolKind, Box<dyn PolicyModel>>),
    /// CEM through each tool's GNN.
    Cem(CemSettings),
}

/// One decision: what was weighed and what was chosen.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Decision {
    /// The tool.
    pub tool: String,
    /// The action chosen (empty when the stage ended instead).
    pub params: Vec<f32>,
    /// Chamfer + EMD to the target of the dough as perceived, m.
    pub current_cost_m: f64,
    /// Of the action's predicted result, m.
    pub predicted_cost_m: f64,
    /// The decision's time, s.
    pub seconds: f64,
    /// Why the stage ended, if it did.
    pub stage_end: Option<String>,
}

/// The planner (see the module's docstring).
pub struct LearnedPlanner {
    target: Vec<Point3<f32>>,
    tools: Vec<ToolKind>,
    dynamics: BTreeMap<ToolKind, Box<dyn DynamicsModel>>,
    source: ActionSource,
    motion: Box<dyn ToolMotion>,
    stage: usize,
    in_stage: usize,
    decisions: Vec<Decision>,
}

impl LearnedPlanner {
    /// A planner of `tools` in order towards `target` (300 particles), each tool's GNN in `dynamics`, its actions
    /// from `source`, its motion from `motion`. Refused: a tool without a GNN, or without a policy when the source
    /// is the policies.
    pub fn new(
        target: Vec<Point3<f32>>,
        tools: Vec<ToolKind>,
        dynamics: BTreeMap<ToolKind, Box<dyn DynamicsModel>>,
        source: ActionSource,
        motion: Box<dyn ToolMotion>,
    ) -> Result<Self, ModelError> {
        for t in &tools {
            if !dynamics.contains_key(t) {
                return Err(ModelError::Input(format!("no dynamics model of {}", t.name())));
            }
            if let ActionSource::Policies(p) = &source
                && !p.contains_key(t)
            {
                return Err(ModelError::Input(format!("no policy of {}", t.name())));
            }
        }
        if target.is_empty() || !target.iter().all(|p| p.iter().all(|v| v.is_finite())) {
            return Err(ModelError::Input("the target is empty or has a non-finite point".into()));
        }
        Ok(Self { target, tools, dynamics, source, motion, stage: 0, in_stage: 0, decisions: Vec::new() })
    }

    /// The decisions so far, in order.
    pub fn decisions(&self) -> &[Decision] {
        &self.decisions
    }

    fn end_stage(&mut self, tool: ToolKind, current: f64, predicted: f64, started: Instant, why: String) {
        self.decisions.push(Decision {
            tool: tool.name().into(),
            params: Vec::new(),
            current_cost_m: current,
            predicted_cost_m: predicted,
            seconds: started.elapsed().as_secs_f64(),
            stage_end: Some(why),
        });
        self.stage += 1;
        self.in_stage = 0;
    }

    /// The tool's best action for `dough` and its predicted result's cost.
    fn propose(&mut self, tool: ToolKind, dough: &[Point3<f32>]) -> Result<(Vec<f32>, f64), ModelError> {
        let model = self.dynamics.get(&tool).expect("checked in new").as_ref();
        match &self.source {
            ActionSource::Cem(settings) => {
                let seed = settings.seed.wrapping_add(self.decisions.len() as u64);
                let found = plan_action(
                    model,
                    self.motion.as_mut(),
                    dough,
                    &self.target,
                    &CemSettings { seed, ..settings.clone() },
                )?;
                Ok((found.params, found.cost))
            }
            ActionSource::Policies(p) => {
                let params = policy_action(
                    p.get(&tool).expect("checked in new").as_ref(),
                    self.motion.as_mut(),
                    dough,
                    &self.target,
                )?;
                let keys = self.motion.keyframes(dough, tool, &params)?;
                let out = model.rollout(dough, &keys)?;
                let last = out.last().ok_or_else(|| ModelError::Input("an empty rollout".into()))?;
                Ok((params, cost(last, &self.target)?))
            }
        }
    }
}

/// The policy's action for `dough` towards `target`, clipped into the tool's action space for that dough (the bins'
/// offsets may reach past it).
pub fn policy_action(
    policy: &dyn PolicyModel,
    motion: &mut dyn ToolMotion,
    dough: &[Point3<f32>],
    target: &[Point3<f32>],
) -> Result<Vec<f32>, ModelError> {
    let raw = policy.act(dough, target)?;
    let bounds = motion.bounds(dough, policy.tool())?;
    Ok(raw.iter().zip(&bounds).map(|(v, [lo, hi])| v.clamp(*lo, *hi)).collect())
}

/// The mean-centred Chamfer distance between two clouds, m.
pub fn centred_chamfer(a: &[Point3<f32>], b: &[Point3<f32>]) -> Result<f64, ModelError> {
    let centre = |c: &[Point3<f32>]| c.iter().map(|p| p.coords).sum::<nalgebra::Vector3<f32>>() / c.len().max(1) as f32;
    let (ca, cb) = (centre(a), centre(b));
    let a: Vec<Point3<f32>> = a.iter().map(|p| p - ca).collect();
    let b: Vec<Point3<f32>> = b.iter().map(|p| p - cb).collect();
    Ok(robocook_graph::metrics::chamfer(&a, &b)?)
}

impl Planner for LearnedPlanner {
    fn plan(&mut self, particles: &[Point3<f32>], _held: Option<ToolKind>) -> Result<Step, PlanError> {
        let fail = |tool: ToolKind, e: ModelError| PlanError::Plan { tool: tool.name(), reason: e.to_string() };
        loop {
            let Some(&tool) = self.tools.get(self.stage) else { return Ok(Step::Done) };
            let started = Instant::now();
            let current = cost(particles, &self.target).map_err(|e| fail(tool, e))?;
            let budget = robocook_core::tool::tool_spec(tool).action_space.max_actions as usize;
            if self.in_stage >= budget {
                self.end_stage(tool, current, current, started, format!("its {budget} actions done"));
                continue;
            }
            let centred = centred_chamfer(particles, &self.target).map_err(|e| fail(tool, e))?;
            if centred < STAGE_DONE_M && self.in_stage > 0 {
                self.end_stage(tool, current, current, started, format!("{centred:.4} m from the target, centred"));
                continue;
            }
            let (params, predicted) = self.propose(tool, particles).map_err(|e| fail(tool, e))?;
            if predicted >= current {
                let why = format!("no action predicted nearer ({predicted:.4} against {current:.4} m)");
                self.end_stage(tool, current, predicted, started, why);
                continue;
            }
            self.in_stage += 1;
            self.decisions.push(Decision {
                tool: tool.name().into(),
                params: params.clone(),
                current_cost_m: current,
                predicted_cost_m: predicted,
                seconds: started.elapsed().as_secs_f64(),
                stage_end: None,
            });
            return Ok(Step::Act(Action { tool, params }));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cem::tests::{Motion, Shift, blob};

    fn planner(target: Vec<Point3<f32>>) -> LearnedPlanner {
        let mut dynamics: BTreeMap<ToolKind, Box<dyn DynamicsModel>> = BTreeMap::new();
        dynamics.insert(ToolKind::PressSquare, Box::new(Shift));
        let source = ActionSource::Cem(CemSettings::default());
        LearnedPlanner::new(target, vec![ToolKind::PressSquare], dynamics, source, Box::new(Motion { asked: 0 }))
            .unwrap()
    }

    #[test]
    fn the_planner_acts_while_an_action_is_predicted_to_help_then_ends_the_stage() {
        let dough = blob();
        let target: Vec<Point3<f32>> = dough.iter().map(|p| Point3::new(p.x + 0.01, p.y, p.z)).collect();
        let mut p = planner(target.clone());
        let Step::Act(a) = p.plan(&dough, None).unwrap() else { panic!("no action") };
        assert_eq!(a.tool, ToolKind::PressSquare);
        assert!((a.params[0] - 0.01).abs() < 2e-3, "{:?}", a.params);
        // at the target: nothing is predicted to bring it nearer, and with one tool the plan is done
        assert_eq!(p.plan(&target, None).unwrap(), Step::Done);
        let d = p.decisions();
        assert_eq!(d.len(), 2);
        assert!(d[0].stage_end.is_none() && d[0].predicted_cost_m < d[0].current_cost_m);
        assert!(d[1].stage_end.as_deref().is_some_and(|w| w.contains("m from the target") || w.contains("no action")));
    }

    #[test]
    fn the_planner_stops_a_tool_after_its_budget_and_refuses_a_missing_model() {
        let dough = blob();
        // a target of another shape and far beyond one action's reach (the dough as planned from stays as it is):
        // the press acts until its 4 actions are spent
        let target: Vec<Point3<f32>> =
            dough.iter().map(|p| Point3::new(0.39 + 4.0 * (p.x - 0.39) + 0.2, 4.0 * p.y, p.z)).collect();
        let mut p = planner(target);
        let mut acts = 0;
        while let Step::Act(_) = p.plan(&dough, None).unwrap() {
            acts += 1;
            assert!(acts <= 4, "more than the press's 4 actions");
        }
        assert_eq!(acts, 4, "{:?}", p.decisions());
        assert!(p.decisions().last().unwrap().stage_end.as_deref().unwrap().contains("4 actions"));
        let e = LearnedPlanner::new(
            blob(),
            vec![ToolKind::RollerLarge],
            BTreeMap::new(),
            ActionSource::Cem(CemSettings::default()),
            Box::new(Motion { asked: 0 }),
        )
        .err()
        .unwrap();
        assert!(e.to_string().contains("no dynamics model of roller_large"), "{e}");
    }
}
