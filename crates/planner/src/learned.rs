//! Planning through the learned dynamics models towards a target: for each tool of a sequence, an action from the
//! tool's policy (one forward pass), from CEM through its GNN (the reference's CEM+GNN) or from L-BFGS through it
//! (RoboCraft's, [`crate::lbfgs`]), the action's result
//! predicted by the GNN, and the stage's end decided as the reference decides it.
//!
//! A stage (one tool) ends when the mean-centred Chamfer distance to the target is under
//! [`STAGE_DONE_M`] (the reference's 0.015 m), when the tool's best action is not predicted to bring the dough
//! nearer the target (Chamfer + EMD), or after the tool's action budget (4; 5 for rollers). Each call plans from the
//! dough as perceived then, so every action is replanned from what the cameras saw (the reference replans when the
//! observation departs from the prediction; here it always does).
//!
//! The tools come in a given order ([`ToolChoice::Sequence`], a letter's `tools.txt`) or from the tool classifier
//! ([`ToolChoice::Classifier`]): at each tool decision its three likeliest tools and any other above
//! [`MIN_PROBABILITY`] are the candidates; each one with a dynamics model (and a policy, when the policies act) is
//! planned and its result predicted, and the one predicted nearest the target is the stage's tool. The plan ends
//! when no candidate is predicted to bring the dough nearer, or after the plan's action budget.
//!
//! With the classifier the target may be a sequence of subgoals ([`LearnedPlanner::with_goals`], the dumpling's
//! nine stages): the plan moves to the next subgoal when the dough is within [`STAGE_DONE_M`] of this one (centred)
//! after an action for it, when no candidate is predicted to bring it nearer, or when its action budget is spent.
//! Tools no learned model plans may be handed to [`PrecodedTools`] (the dumpling's knife, cutter, pusher, spatulas
//! and hook): when the likeliest of the classifier's candidates that can be planned here is one of them, its
//! precoded stage runs to its end, and that subgoal is done (nothing predicts a precoded tool's result, so it is not
//! weighed against the others).
use crate::cem::{CemSettings, cost, plan_action};
use crate::lbfgs::LbfgsSettings;
use crate::model::{ClassifierModel, DynamicsModel, ModelError, PolicyModel, ToolMotion};
use crate::{PlanError, Planner, Step};
use nalgebra::Point3;
use robocook_core::{Action, ToolKind};
use std::collections::BTreeMap;
use std::time::Instant;

/// A stage is done when the mean-centred Chamfer distance to the target is under this, m (the reference's).
pub const STAGE_DONE_M: f64 = 0.015;

/// The classifier's candidates at a tool decision: its likeliest this many tools...
pub const TOP_K: usize = 3;
/// ...and any other tool at least this likely (the reference's).
pub const MIN_PROBABILITY: f32 = 0.1;

/// How the stages' tools are chosen.
pub enum ToolChoice {
    /// These tools, in order, one stage each (a letter's recorded `tools.txt`).
    Sequence(Vec<ToolKind>),
    /// The tool classifier's candidates at each decision (see the module's docstring), until no candidate is
    /// predicted to help or `max_actions` actions are planned (for each subgoal).
    Classifier {
        /// The classifier.
        model: Box<dyn ClassifierModel>,
        /// The plan's action budget, all stages of a subgoal together (the precoded tools' actions not counted).
        max_actions: usize,
    },
}

/// Tools planned by rules rather than by a learned model (the reference's "precoded" tools): the classifier's
/// planner hands a stage to them when its likeliest tool is one of theirs.
pub trait PrecodedTools {
    /// Whether it plans `tool` now.
    fn plans(&self, tool: ToolKind) -> bool;
    /// Why it does not plan `tool` now, if it ever does (the decision's note).
    fn why_not(&self, _tool: ToolKind) -> Option<String> {
        None
    }
    /// Starts `tool`'s stage (one it plans).
    fn begin(&mut self, tool: ToolKind) -> Result<(), PlanError>;
    /// The stage's next step for the dough as perceived, or None once the stage is over.
    fn step(&mut self, particles: &[Point3<f32>]) -> Result<Option<Step>, PlanError>;
}

/// A tool weighed at a classifier's decision.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Candidate {
    /// The tool.
    pub tool: String,
    /// The classifier's probability.
    pub probability: f32,
    /// Chamfer + EMD to the target of its action's predicted result, m (None: not planned, see `note`).
    pub predicted_cost_m: Option<f64>,
    /// Why it was not planned (no learned model of it), or that a precoded planner has it.
    pub note: Option<String>,
}

/// Where a tool's actions come from.
pub enum ActionSource {
    /// The tools' policies, by tool; a tool without one is planned by CEM with `fallback` if given, else not at all.
    Policies {
        /// The policies.
        policies: BTreeMap<ToolKind, Box<dyn PolicyModel>>,
        /// CEM's settings for the tools without a policy.
        fallback: Option<CemSettings>,
    },
    /// CEM through each tool's GNN.
    Cem(CemSettings),
    /// L-BFGS through each tool's GNN (RoboCraft's planner, the paper's gradient baseline).
    Lbfgs(LbfgsSettings),
}

/// One decision: what was weighed and what was chosen.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Decision {
    /// The subgoal aimed at (0 for a single target).
    pub goal: usize,
    /// The tool (empty when the plan for the subgoal ended instead).
    pub tool: String,
    /// The action chosen (empty when the stage ended instead, or for a precoded step that is not an action).
    pub params: Vec<f32>,
    /// Chamfer + EMD to the target of the dough as perceived, m.
    pub current_cost_m: f64,
    /// Of the action's predicted result, m (None for a precoded tool's step: no model predicts it).
    pub predicted_cost_m: Option<f64>,
    /// The decision's time, s.
    pub seconds: f64,
    /// Why the stage ended, if it did.
    pub stage_end: Option<String>,
    /// The tools weighed, when the classifier chose this one (likeliest first).
    pub candidates: Vec<Candidate>,
    /// Chamfer + EMD to the target of the dough as perceived after the action, m (known at the next decision).
    pub observed_cost_m: Option<f64>,
    /// What planned the action: `policy`, `cem`, `lbfgs`, `precoded`, or `precoded: clear scraps` (empty when the
    /// stage ended instead).
    pub planned_by: String,
}

/// What the tool decision came to.
enum Next {
    /// This tool's stage, with the candidates weighed (empty when no new decision was made).
    Tool(ToolKind, Vec<Candidate>),
    /// The plan moved on to the next subgoal: decide again against it.
    Goal,
    /// The plan is done.
    Done,
}

/// The planner (see the module's docstring).
pub struct LearnedPlanner {
    goals: Vec<Vec<Point3<f32>>>,
    goal: usize,
    choice: ToolChoice,
    /// The stage's tool (with the classifier; the sequence's is `stage`'s).
    tool: Option<ToolKind>,
    /// Whether the stage under way is the precoded planner's.
    precoded_stage: bool,
    /// The proposal the classifier's decision made for the chosen tool, acted on first.
    chosen: Option<(Vec<f32>, f64, &'static str)>,
    /// Actions planned by the learned tools for the subgoal under way.
    acted: usize,
    dynamics: BTreeMap<ToolKind, Box<dyn DynamicsModel>>,
    source: ActionSource,
    motion: Box<dyn ToolMotion>,
    precoded: Option<Box<dyn PrecodedTools>>,
    /// How many of a policy's likeliest actions the GNN chooses among.
    proposals: usize,
    /// When no candidate is predicted nearer with `proposals`, how many to weigh again, while the plan's decisions
    /// have taken under the budget, s ([`LearnedPlanner::with_escalation`]).
    escalation: Option<(usize, f64)>,
    stage: usize,
    in_stage: usize,
    decisions: Vec<Decision>,
    /// What [`LearnedPlanner::warm_up`] took, s.
    warm_up_s: f64,
}

fn check_cloud(what: &str, cloud: &[Point3<f32>]) -> Result<(), ModelError> {
    if cloud.is_empty() || !cloud.iter().all(|p| p.iter().all(|v| v.is_finite())) {
        return Err(ModelError::Input(format!("{what} is empty or has a non-finite point")));
    }
    Ok(())
}

impl LearnedPlanner {
    /// A planner towards `target` (300 particles) with its tools chosen as `choice` says, each tool's GNN in
    /// `dynamics`, its actions from `source`, its motion from `motion`. Refused: a sequence's tool without a GNN, or
    /// without a policy when the source is the policies; a classifier with no tool it could plan.
    pub fn new(
        target: Vec<Point3<f32>>,
        choice: ToolChoice,
        dynamics: BTreeMap<ToolKind, Box<dyn DynamicsModel>>,
        source: ActionSource,
        motion: Box<dyn ToolMotion>,
    ) -> Result<Self, ModelError> {
        Self::with_goals(vec![target], choice, dynamics, source, motion, None)
    }

    /// A planner through the subgoals `goals` in order (see the module's docstring), the tools without a learned
    /// model handed to `precoded` when the classifier picks them. As [`LearnedPlanner::new`] otherwise; refused
    /// besides: no goal, a goal empty or not finite, several goals or a precoded planner without the classifier.
    pub fn with_goals(
        goals: Vec<Vec<Point3<f32>>>,
        choice: ToolChoice,
        dynamics: BTreeMap<ToolKind, Box<dyn DynamicsModel>>,
        source: ActionSource,
        motion: Box<dyn ToolMotion>,
        precoded: Option<Box<dyn PrecodedTools>>,
    ) -> Result<Self, ModelError> {
        let tools = match &choice {
            ToolChoice::Sequence(tools) => tools.clone(),
            ToolChoice::Classifier { .. } => Vec::new(),
        };
        if let ToolChoice::Classifier { .. } = &choice
            && precoded.is_none()
            && !dynamics.keys().any(|t| source.has(*t))
        {
            return Err(ModelError::Input(
                "the classifier's planner has no tool with a dynamics model and an action source".into(),
            ));
        }
        if let ToolChoice::Sequence(_) = &choice
            && (goals.len() > 1 || precoded.is_some())
        {
            return Err(ModelError::Input(
                "subgoals and precoded tools need the classifier to choose the tools".into(),
            ));
        }
        for t in &tools {
            if !dynamics.contains_key(t) {
                return Err(ModelError::Input(format!("no dynamics model of {}", t.name())));
            }
            if !source.has(*t) {
                return Err(ModelError::Input(format!("no policy of {}", t.name())));
            }
        }
        if goals.is_empty() {
            return Err(ModelError::Input("no target".into()));
        }
        for (k, g) in goals.iter().enumerate() {
            let what = if goals.len() == 1 { "the target".to_string() } else { format!("subgoal {}", k + 1) };
            check_cloud(&what, g)?;
        }
        Ok(Self {
            goals,
            goal: 0,
            choice,
            tool: None,
            precoded_stage: false,
            chosen: None,
            acted: 0,
            dynamics,
            source,
            motion,
            precoded,
            proposals: 1,
            escalation: None,
            stage: 0,
            in_stage: 0,
            decisions: Vec::new(),
            warm_up_s: 0.0,
        })
    }

    /// This planner with each policy's `k` likeliest actions weighed by the GNN, the nearest predicted taken
    /// ([`policy_proposal`]; 1, the default, is the policy's own action).
    pub fn with_proposals(mut self, k: usize) -> Self {
        self.proposals = k.max(1);
        self
    }

    /// This planner, when none of the classifier's candidates is predicted nearer with its proposals, weighing
    /// each learned candidate's `k` likeliest actions again before it ends the subgoal, as long as its decisions so
    /// far and the escalation's expected cost stay within `budget_s` seconds in all: the GNN's time spent where the
    /// policy's first guesses ran out, an anytime refinement within the planning budget. `k` at most the proposals
    /// is no escalation.
    pub fn with_escalation(mut self, k: usize, budget_s: f64) -> Self {
        self.escalation = (k > self.proposals && budget_s > 0.0).then_some((k, budget_s));
        self
    }

    /// Pays the models' and the tool motions' first-call costs before the plan's first decision, as loading them
    /// does, so that the decisions' time is the plan's own: TorchScript's profiling runs of each network at each
    /// batch size the plan uses, and the kinematic cell each tool's motion is computed in. For every tool that may
    /// be weighed, one proposal as a decision makes it, from the first subgoal towards itself (with the
    /// escalation's count too), and the classifier once. What fails here is left to the decisions to report.
    /// The seconds it took.
    pub fn warm_up(&mut self) -> f64 {
        let started = Instant::now();
        let goal = self.goals[0].clone();
        if let ToolChoice::Classifier { model, .. } = &self.choice {
            let _ = model.probabilities(&goal, &goal);
        }
        let tools: Vec<ToolKind> = match &self.choice {
            ToolChoice::Sequence(tools) => tools.clone(),
            ToolChoice::Classifier { .. } => self.dynamics.keys().copied().collect(),
        };
        let counts = [Some(self.proposals), self.escalation.map(|(k, _)| k)];
        for tool in tools {
            let Some(model) = self.dynamics.get(&tool) else { continue };
            match &self.source {
                ActionSource::Policies { policies, .. } if policies.contains_key(&tool) => {
                    for k in counts.iter().flatten() {
                        let _ = policy_proposal(
                            policies[&tool].as_ref(),
                            model.as_ref(),
                            self.motion.as_mut(),
                            &goal,
                            &goal,
                            *k,
                        );
                    }
                }
                _ => {
                    // CEM and L-BFGS: the tool's motion and a rollout of the middle of its action space
                    if let Ok(bounds) = self.motion.bounds(&goal, tool) {
                        let middle: Vec<f32> = bounds.iter().map(|[lo, hi]| 0.5 * (lo + hi)).collect();
                        if let Ok(keys) = self.motion.keyframes(&goal, tool, &middle) {
                            let _ = model.rollout(&goal, &keys);
                        }
                    }
                }
            }
        }
        self.warm_up_s = started.elapsed().as_secs_f64();
        self.warm_up_s
    }

    /// What [`LearnedPlanner::warm_up`] took, s (0 when it was not called): set-up, not in [`Self::planning_s`].
    pub fn warm_up_s(&self) -> f64 {
        self.warm_up_s
    }

    /// The plan's decision time so far, all decisions together, s.
    pub fn planning_s(&self) -> f64 {
        self.decisions.iter().fold(0.0, |t, d| t + d.seconds)
    }

    /// The escalation's count of proposals, when it is on and fits its budget: the plan's decisions so far (the
    /// one under way, since `started`, included) and the escalation's expected cost together within it. The
    /// escalation weighs again what the decision under way has weighed, with `k` proposals where it had
    /// `proposals`; its rollouts, most of the time spent, grow about as the proposals do, so it is expected to take
    /// `k / proposals` times what the decision has taken so far.
    fn escalation_now(&self, started: Instant) -> Option<usize> {
        let (k, budget) = self.escalation?;
        let spent = started.elapsed().as_secs_f64();
        let expected = spent * k as f64 / self.proposals as f64;
        (self.planning_s() + spent + expected <= budget).then_some(k)
    }

    /// The decisions so far, in order.
    pub fn decisions(&self) -> &[Decision] {
        &self.decisions
    }

    /// The subgoal aimed at now (0-based; the number of subgoals once all are done) and how many there are.
    pub fn goal(&self) -> (usize, usize) {
        (self.goal, self.goals.len())
    }

    fn record(&mut self, tool: Option<ToolKind>, current: f64, started: Instant, why: String, c: Vec<Candidate>) {
        self.decisions.push(Decision {
            goal: self.goal,
            tool: tool.map(|t| t.name().to_string()).unwrap_or_default(),
            params: Vec::new(),
            current_cost_m: current,
            predicted_cost_m: None,
            seconds: started.elapsed().as_secs_f64(),
            stage_end: Some(why),
            candidates: c,
            observed_cost_m: None,
            planned_by: String::new(),
        });
    }

    /// Records a step taken: `tool`'s action `params` (or none, for a precoded step that is not one), the distance
    /// now and the predicted one, the candidates weighed, what planned it.
    #[allow(clippy::too_many_arguments)]
    fn record_action(
        &mut self,
        tool: ToolKind,
        params: Vec<f32>,
        current: f64,
        predicted: Option<f64>,
        started: Instant,
        candidates: Vec<Candidate>,
        by: &str,
    ) {
        self.decisions.push(Decision {
            goal: self.goal,
            tool: tool.name().into(),
            params,
            current_cost_m: current,
            predicted_cost_m: predicted,
            seconds: started.elapsed().as_secs_f64(),
            stage_end: None,
            candidates,
            observed_cost_m: None,
            planned_by: by.into(),
        });
    }

    fn end_stage(&mut self, tool: ToolKind, current: f64, started: Instant, why: String) {
        self.record(Some(tool), current, started, why, Vec::new());
        self.stage += 1;
        self.in_stage = 0;
        self.tool = None;
        self.precoded_stage = false;
    }

    /// Ends the plan for the subgoal under way (why, the candidates weighed): the next subgoal's, or the plan's end.
    fn end_goal(&mut self, current: f64, started: Instant, why: String, candidates: Vec<Candidate>) -> Next {
        let why = if self.goals.len() > 1 {
            format!("subgoal {} of {}: {why}", self.goal + 1, self.goals.len())
        } else {
            why
        };
        self.record(None, current, started, why, candidates);
        self.goal += 1;
        self.acted = 0;
        self.tool = None;
        self.precoded_stage = false;
        self.in_stage = 0;
        if self.goal < self.goals.len() { Next::Goal } else { Next::Done }
    }

    /// The stage's tool: the sequence's, or the classifier's choice (made now if the last stage ended), with the
    /// candidates weighed; or the subgoal's or the plan's end (the reason recorded).
    fn stage_tool(&mut self, particles: &[Point3<f32>], current: f64, started: Instant) -> Result<Next, PlanError> {
        let max_actions = match &self.choice {
            ToolChoice::Sequence(tools) => {
                return Ok(tools.get(self.stage).map_or(Next::Done, |&t| Next::Tool(t, Vec::new())));
            }
            ToolChoice::Classifier { max_actions, .. } => *max_actions,
        };
        let fail = |e: ModelError| PlanError::Plan { tool: "classifier", reason: e.to_string() };
        if self.acted >= max_actions && !self.precoded_stage {
            return Ok(self.end_goal(current, started, format!("the plan's {max_actions} actions done"), Vec::new()));
        }
        if let Some(t) = self.tool {
            return Ok(Next::Tool(t, Vec::new()));
        }
        let ToolChoice::Classifier { model, .. } = &self.choice else { unreachable!("a sequence returned above") };
        let p = model.probabilities(particles, &self.goals[self.goal]).map_err(fail)?;
        let mut order: Vec<usize> = (0..p.len().min(ToolKind::ALL.len())).collect();
        order.sort_by(|&a, &b| p[b].total_cmp(&p[a]));
        let mut candidates = Vec::new();
        let mut best: Option<(ToolKind, Vec<f32>, f64, &'static str)> = None;
        // the likeliest candidate that can be planned here decides: a precoded one runs its stage, a learned one is
        // weighed with the other learned candidates
        let mut first_plannable: Option<(ToolKind, bool)> = None;
        // the learned candidates weighed, by their place in `candidates`
        let mut weighed: Vec<(usize, ToolKind)> = Vec::new();
        for (rank, &i) in order.iter().enumerate() {
            if rank >= TOP_K && p[i] < MIN_PROBABILITY {
                break;
            }
            let tool = ToolKind::ALL[i];
            let mut c = Candidate { tool: tool.name().into(), probability: p[i], predicted_cost_m: None, note: None };
            let learned = self.dynamics.contains_key(&tool) && self.source.has(tool);
            if learned && first_plannable.is_none() {
                first_plannable = Some((tool, false));
            }
            if !learned && self.precoded.as_ref().is_some_and(|pc| pc.plans(tool)) {
                c.note = Some("precoded".into());
                first_plannable.get_or_insert((tool, true));
            } else if let Some(why) = self.precoded.as_ref().and_then(|pc| pc.why_not(tool)) {
                c.note = Some(why);
            } else if !self.dynamics.contains_key(&tool) {
                c.note = Some("no dynamics model of it here".into());
            } else if !learned {
                c.note = Some("no policy of it here".into());
            } else if let Some((first, true)) = first_plannable {
                c.note = Some(format!("not weighed: {} is likelier and precoded", first.name()));
            } else {
                // a candidate that cannot be planned (its motion refused for this dough, say) is weighed no further
                match self.propose(tool, particles, self.proposals) {
                    Ok((params, predicted, by)) => {
                        c.predicted_cost_m = Some(predicted);
                        weighed.push((candidates.len(), tool));
                        if best.as_ref().is_none_or(|b| predicted < b.2) {
                            best = Some((tool, params, predicted, by));
                        }
                    }
                    Err(e) => c.note = Some(format!("not planned: {e}")),
                }
            }
            candidates.push(c);
        }
        if !matches!(first_plannable, Some((_, true)))
            && best.as_ref().is_none_or(|b| b.2 >= current)
            && let Some(k) = self.escalation_now(started)
        {
            for (i, tool) in weighed {
                // the first of the k likeliest is the one weighed already: more proposals never land further
                if let Ok((params, predicted, by)) = self.propose(tool, particles, k) {
                    candidates[i].predicted_cost_m = Some(predicted);
                    candidates[i].note = Some(format!("weighed again with {k} proposals"));
                    if best.as_ref().is_none_or(|b| predicted < b.2) {
                        best = Some((tool, params, predicted, by));
                    }
                }
            }
        }
        if let Some((tool, true)) = first_plannable {
            self.precoded.as_mut().expect("checked above").begin(tool)?;
            self.tool = Some(tool);
            self.precoded_stage = true;
            self.in_stage = 0;
            return Ok(Next::Tool(tool, candidates));
        }
        Ok(match best {
            Some((tool, params, predicted, by)) if predicted < current => {
                self.tool = Some(tool);
                self.in_stage = 0;
                self.chosen = Some((params, predicted, by));
                Next::Tool(tool, candidates)
            }
            Some((_, _, predicted, _)) => {
                let why = format!("no candidate predicted nearer ({predicted:.4} against {current:.4} m)");
                self.end_goal(current, started, why, candidates)
            }
            None => self.end_goal(
                current,
                started,
                "none of the classifier's candidates could be planned here".into(),
                candidates,
            ),
        })
    }

    /// The tool's best action for `dough`, its predicted result's cost, and what planned it (`policy`, `cem`).
    fn propose(
        &mut self,
        tool: ToolKind,
        dough: &[Point3<f32>],
        k: usize,
    ) -> Result<(Vec<f32>, f64, &'static str), ModelError> {
        let model = self.dynamics.get(&tool).expect("checked in new").as_ref();
        let target = &self.goals[self.goal];
        let (policy, cem) = match &self.source {
            ActionSource::Cem(settings) => (None, Some(settings)),
            ActionSource::Policies { policies, fallback } => (policies.get(&tool), fallback.as_ref()),
            ActionSource::Lbfgs(settings) => {
                let seed = settings.seed.wrapping_add(self.decisions.len() as u64);
                let settings = LbfgsSettings { seed, ..settings.clone() };
                let found = crate::lbfgs::plan_action(model, self.motion.as_mut(), dough, target, &settings)?;
                return Ok((found.params, found.cost, "lbfgs"));
            }
        };
        match (policy, cem) {
            (Some(policy), _) => {
                let best = policy_proposal(policy.as_ref(), model, self.motion.as_mut(), dough, target, k)?;
                Ok((best.params, best.cost, "policy"))
            }
            (None, Some(settings)) => {
                let seed = settings.seed.wrapping_add(self.decisions.len() as u64);
                let found =
                    plan_action(model, self.motion.as_mut(), dough, target, &CemSettings { seed, ..settings.clone() })?;
                Ok((found.params, found.cost, "cem"))
            }
            (None, None) => Err(ModelError::Input(format!("no policy of {}", tool.name()))),
        }
    }

    /// The precoded stage's next step, or None when it is over (the subgoal then done).
    fn precoded_step(
        &mut self,
        tool: ToolKind,
        particles: &[Point3<f32>],
        current: f64,
        started: Instant,
        candidates: Vec<Candidate>,
    ) -> Result<Option<Step>, PlanError> {
        let step = self.precoded.as_mut().expect("a precoded stage has its planner").step(particles)?;
        let Some(step) = step else { return Ok(None) };
        let (params, by) = match &step {
            Step::Act(a) if a.tool != tool => {
                let reason = format!("its precoded stage asked for {}", a.tool.name());
                return Err(PlanError::Plan { tool: tool.name(), reason });
            }
            Step::Act(a) => (a.params.clone(), "precoded"),
            Step::ClearScraps => (Vec::new(), "precoded: clear scraps"),
            Step::Done => return Ok(None),
        };
        self.in_stage += 1;
        self.record_action(tool, params, current, None, started, candidates, by);
        Ok(Some(step))
    }
}

impl ActionSource {
    /// Whether it has actions for `tool` (CEM has, for every tool with a dynamics model).
    fn has(&self, tool: ToolKind) -> bool {
        match self {
            ActionSource::Policies { policies, fallback } => fallback.is_some() || policies.contains_key(&tool),
            ActionSource::Cem(_) | ActionSource::Lbfgs(_) => true,
        }
    }
}

/// A policy's pick for a dough: the action, its predicted result and that result's Chamfer + EMD to the target.
#[derive(Clone, Debug)]
pub struct Proposal {
    /// The action.
    pub params: Vec<f32>,
    /// The dough the GNN predicts after it.
    pub predicted: Vec<Point3<f32>>,
    /// Chamfer + EMD of `predicted` to the target, m.
    pub cost: f64,
}

/// The best of the policy's `k` likeliest actions for `dough` towards `target` ([`PolicyModel::propose_batch`],
/// each clipped into the tool's action space for the dough, since the bins' offsets may reach past it; those the
/// cell cannot carry out dropped), by the GNN's prediction of each, rolled out together. With `k` 1 it is the
/// policy's own action. Refused when the cell can carry none of them out.
pub fn policy_proposal(
    policy: &dyn PolicyModel,
    model: &dyn DynamicsModel,
    motion: &mut dyn ToolMotion,
    dough: &[Point3<f32>],
    target: &[Point3<f32>],
    k: usize,
) -> Result<Proposal, ModelError> {
    let tool = policy.tool();
    let proposed = policy.propose_batch(&[dough.to_vec()], &[target.to_vec()], k.max(1))?;
    let bounds = motion.bounds(dough, tool)?;
    let (mut actions, mut keys) = (Vec::new(), Vec::new());
    let mut refused = None;
    for raw in proposed.into_iter().next().unwrap_or_default() {
        let a: Vec<f32> = raw.iter().zip(&bounds).map(|(v, [lo, hi])| v.clamp(*lo, *hi)).collect();
        if actions.contains(&a) {
            continue;
        }
        match motion.keyframes(dough, tool, &a) {
            Ok(k) => {
                actions.push(a);
                keys.push(k);
            }
            Err(e) => refused = Some(e),
        }
    }
    if actions.is_empty() {
        return Err(refused.unwrap_or_else(|| ModelError::Input(format!("{}'s policy proposed nothing", tool.name()))));
    }
    let outs = model.rollout_batch(&vec![dough.to_vec(); actions.len()], &keys)?;
    let mut best: Option<Proposal> = None;
    for (params, out) in actions.into_iter().zip(outs) {
        let predicted = out.into_iter().last().ok_or_else(|| ModelError::Input("an empty rollout".into()))?;
        let c = cost(&predicted, target)?;
        if best.as_ref().is_none_or(|b| c < b.cost) {
            best = Some(Proposal { params, predicted, cost: c });
        }
    }
    Ok(best.expect("at least one action"))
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
        let cost_to = |goal: &[Point3<f32>]| {
            cost(particles, goal).map_err(|e| PlanError::Plan { tool: "cost", reason: e.to_string() })
        };
        if self.goal >= self.goals.len() {
            return Ok(Step::Done);
        }
        let observed = cost_to(&self.goals[self.goal])?;
        if let Some(last) = self.decisions.iter_mut().rev().find(|d| d.stage_end.is_none())
            && last.observed_cost_m.is_none()
        {
            last.observed_cost_m = Some(observed);
        }
        let mut current = observed;
        loop {
            let started = Instant::now();
            let (tool, candidates) = match self.stage_tool(particles, current, started)? {
                Next::Tool(tool, candidates) => (tool, candidates),
                Next::Goal => {
                    current = cost_to(&self.goals[self.goal])?;
                    continue;
                }
                Next::Done => return Ok(Step::Done),
            };
            if self.precoded_stage {
                match self.precoded_step(tool, particles, current, started, candidates)? {
                    Some(step) => return Ok(step),
                    None => {
                        self.end_stage(tool, current, started, "its precoded stage is over".into());
                        if let Next::Goal =
                            self.end_goal(current, started, "done by a precoded tool".into(), Vec::new())
                        {
                            current = cost_to(&self.goals[self.goal])?;
                            continue;
                        }
                        return Ok(Step::Done);
                    }
                }
            }
            let budget = robocook_core::tool::tool_spec(tool).action_space.max_actions as usize;
            let centred = centred_chamfer(particles, &self.goals[self.goal]).map_err(|e| fail(tool, e))?;
            let last_goal = self.goal + 1 == self.goals.len();
            if centred < STAGE_DONE_M && self.in_stage > 0 {
                self.end_stage(tool, current, started, format!("{centred:.4} m from the target, centred"));
                if !last_goal {
                    // a waypoint reached: on to the next subgoal
                    self.end_goal(current, started, "reached".into(), Vec::new());
                    current = cost_to(&self.goals[self.goal])?;
                }
                continue;
            }
            if self.in_stage >= budget {
                self.end_stage(tool, current, started, format!("its {budget} actions done"));
                continue;
            }
            let (mut params, mut predicted, mut by) = match self.chosen.take() {
                Some(p) => p,
                None => self.propose(tool, particles, self.proposals).map_err(|e| fail(tool, e))?,
            };
            if predicted >= current
                && let Some(k) = self.escalation_now(started)
                && let Ok(again) = self.propose(tool, particles, k)
                && again.1 < predicted
            {
                (params, predicted, by) = again;
            }
            if predicted >= current {
                let why = format!("no action predicted nearer ({predicted:.4} against {current:.4} m)");
                self.end_stage(tool, current, started, why);
                continue;
            }
            self.in_stage += 1;
            self.acted += 1;
            self.record_action(tool, params.clone(), current, Some(predicted), started, candidates, by);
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
        let choice = ToolChoice::Sequence(vec![ToolKind::PressSquare]);
        LearnedPlanner::new(target, choice, dynamics, source, Box::new(Motion { asked: 0 })).unwrap()
    }

    /// A classifier that says the same whatever it sees: the large roller likeliest, then the hook, then the square
    /// press, the rest below 0.1.
    struct Fixed;

    impl ClassifierModel for Fixed {
        fn probabilities_batch(
            &self,
            current: &[Vec<Point3<f32>>],
            _target: &[Vec<Point3<f32>>],
        ) -> Result<Vec<Vec<f32>>, ModelError> {
            let mut p = vec![0.05 / 12.0; 15];
            p[ToolKind::RollerLarge.index()] = 0.5;
            p[ToolKind::Hook.index()] = 0.3;
            p[ToolKind::PressSquare.index()] = 0.15;
            Ok(vec![p; current.len()])
        }
    }

    fn classified(target: Vec<Point3<f32>>, max_actions: usize) -> LearnedPlanner {
        classified_by(target, max_actions, ActionSource::Cem(CemSettings::default()))
    }

    fn classified_by(target: Vec<Point3<f32>>, max_actions: usize, source: ActionSource) -> LearnedPlanner {
        let mut dynamics: BTreeMap<ToolKind, Box<dyn DynamicsModel>> = BTreeMap::new();
        dynamics.insert(ToolKind::PressSquare, Box::new(Shift));
        let choice = ToolChoice::Classifier { model: Box::new(Fixed), max_actions };
        LearnedPlanner::new(target, choice, dynamics, source, Box::new(Motion { asked: 0 })).unwrap()
    }

    /// A policy of the square press whose own action moves the dough 1 cm in -x, its next likeliest 1 cm in +x.
    struct WrongFirst;

    impl PolicyModel for WrongFirst {
        fn tool(&self) -> ToolKind {
            ToolKind::PressSquare
        }

        fn params(&self) -> &[String] {
            &[]
        }

        fn act_batch(&self, c: &[Vec<Point3<f32>>], _t: &[Vec<Point3<f32>>]) -> Result<Vec<Vec<f32>>, ModelError> {
            Ok(vec![vec![-0.01, 0.0, 0.005]; c.len()])
        }

        fn propose_batch(
            &self,
            c: &[Vec<Point3<f32>>],
            _t: &[Vec<Point3<f32>>],
            k: usize,
        ) -> Result<Vec<Vec<Vec<f32>>>, ModelError> {
            let all = vec![vec![-0.01, 0.0, 0.005], vec![0.01, 0.0, 0.005]];
            Ok(vec![all.into_iter().take(k).collect(); c.len()])
        }
    }

    #[test]
    fn with_escalation_the_policy_s_next_likeliest_actions_are_weighed_before_the_plan_ends() {
        let dough = blob();
        let target: Vec<Point3<f32>> = dough.iter().map(|p| Point3::new(p.x + 0.01, p.y, p.z)).collect();
        let policies = || {
            let mut m: BTreeMap<ToolKind, Box<dyn PolicyModel>> = BTreeMap::new();
            m.insert(ToolKind::PressSquare, Box::new(WrongFirst));
            ActionSource::Policies { policies: m, fallback: None }
        };
        let sequence = |escalation: Option<(usize, f64)>| {
            let mut dynamics: BTreeMap<ToolKind, Box<dyn DynamicsModel>> = BTreeMap::new();
            dynamics.insert(ToolKind::PressSquare, Box::new(Shift));
            let choice = ToolChoice::Sequence(vec![ToolKind::PressSquare]);
            let p = LearnedPlanner::new(target.clone(), choice, dynamics, policies(), Box::new(Motion { asked: 0 }));
            let p = p.unwrap();
            match escalation {
                Some((k, budget)) => p.with_escalation(k, budget),
                None => p,
            }
        };
        // the policy's own action is predicted further: without escalation, or with its budget spent, the stage ends
        for mut p in [sequence(None), sequence(Some((2, 1e-12)))] {
            assert!(matches!(p.plan(&dough, None).unwrap(), Step::Done));
            assert!(p.decisions()[0].stage_end.as_deref().unwrap().contains("no action predicted nearer"));
        }
        // with it, the next likeliest is weighed and taken
        let mut p = sequence(Some((2, 10.0)));
        let Step::Act(a) = p.plan(&dough, None).unwrap() else { panic!("an action") };
        assert_eq!(a.params, [0.01, 0.0, 0.005]);
        // the classifier's planner: the candidate weighed again, its note saying so
        let mut p = classified_by(target.clone(), 4, policies());
        assert!(matches!(p.plan(&dough, None).unwrap(), Step::Done), "no candidate predicted nearer");
        let mut p = classified_by(target, 4, policies()).with_escalation(2, 10.0);
        let Step::Act(a) = p.plan(&dough, None).unwrap() else { panic!("an action") };
        assert_eq!(a.params, [0.01, 0.0, 0.005]);
        let press = p.decisions()[0].candidates.iter().find(|c| c.tool == "press_square").unwrap();
        assert_eq!(press.note.as_deref(), Some("weighed again with 2 proposals"));
    }

    /// [`WrongFirst`], taking at least its duration to propose.
    struct SlowWrongFirst(std::time::Duration);

    impl PolicyModel for SlowWrongFirst {
        fn tool(&self) -> ToolKind {
            WrongFirst.tool()
        }

        fn params(&self) -> &[String] {
            &[]
        }

        fn act_batch(&self, c: &[Vec<Point3<f32>>], t: &[Vec<Point3<f32>>]) -> Result<Vec<Vec<f32>>, ModelError> {
            std::thread::sleep(self.0);
            WrongFirst.act_batch(c, t)
        }

        fn propose_batch(
            &self,
            c: &[Vec<Point3<f32>>],
            t: &[Vec<Point3<f32>>],
            k: usize,
        ) -> Result<Vec<Vec<Vec<f32>>>, ModelError> {
            std::thread::sleep(self.0);
            WrongFirst.propose_batch(c, t, k)
        }
    }

    #[test]
    fn the_escalation_is_not_begun_when_its_expected_cost_passes_the_budget() {
        let dough = blob();
        let target: Vec<Point3<f32>> = dough.iter().map(|p| Point3::new(p.x + 0.01, p.y, p.z)).collect();
        let pause = std::time::Duration::from_millis(30);
        let planner = |budget_s: f64| {
            let mut m: BTreeMap<ToolKind, Box<dyn PolicyModel>> = BTreeMap::new();
            m.insert(ToolKind::PressSquare, Box::new(SlowWrongFirst(pause)));
            let source = ActionSource::Policies { policies: m, fallback: None };
            classified_by(target.clone(), 4, source).with_escalation(4, budget_s)
        };
        // the first pass takes at least 30 ms, so four proposals are expected to take at least 120 ms more: 150 ms
        // in all, past a 75 ms budget that the first pass alone is within
        let mut p = planner(0.075);
        assert!(matches!(p.plan(&dough, None).unwrap(), Step::Done), "no escalation, no candidate nearer");
        let press = p.decisions()[0].candidates.iter().find(|c| c.tool == "press_square").unwrap();
        assert_eq!(press.note, None, "weighed once");
        // within a budget it fits, it is begun and finds the action
        let mut p = planner(10.0);
        assert!(matches!(p.plan(&dough, None).unwrap(), Step::Act(_)));
    }

    #[test]
    fn the_warm_up_runs_each_policy_before_the_plan_and_is_not_counted_as_planning() {
        let dough = blob();
        let target: Vec<Point3<f32>> = dough.iter().map(|p| Point3::new(p.x + 0.01, p.y, p.z)).collect();
        let pause = std::time::Duration::from_millis(20);
        let mut m: BTreeMap<ToolKind, Box<dyn PolicyModel>> = BTreeMap::new();
        m.insert(ToolKind::PressSquare, Box::new(SlowWrongFirst(pause)));
        let source = ActionSource::Policies { policies: m, fallback: None };
        // with the escalation, the policy is asked at both batch sizes: 1 and 4 proposals
        let mut p = classified_by(target, 4, source).with_escalation(4, 10.0);
        let spent = p.warm_up();
        assert!(spent >= 2.0 * pause.as_secs_f64(), "{spent}");
        assert_eq!(p.warm_up_s(), spent);
        assert_eq!((p.planning_s(), p.decisions().len()), (0.0, 0));
        assert!(matches!(p.plan(&dough, None).unwrap(), Step::Act(_)));
        assert!(p.planning_s() > 0.0 && p.warm_up_s() == spent);
    }

    #[test]
    fn a_tool_without_a_policy_is_planned_by_cem_only_with_the_fallback() {
        let dough = blob();
        let target: Vec<Point3<f32>> = dough.iter().map(|p| Point3::new(p.x + 0.01, p.y, p.z)).collect();
        let fallback = ActionSource::Policies { policies: BTreeMap::new(), fallback: Some(CemSettings::default()) };
        let mut p = classified_by(target.clone(), 4, fallback);
        assert!(matches!(p.plan(&dough, None).unwrap(), Step::Act(_)));
        assert_eq!(p.decisions()[0].planned_by, "cem");
        let mut dynamics: BTreeMap<ToolKind, Box<dyn DynamicsModel>> = BTreeMap::new();
        dynamics.insert(ToolKind::PressSquare, Box::new(Shift));
        let none = ActionSource::Policies { policies: BTreeMap::new(), fallback: None };
        let choice = ToolChoice::Classifier { model: Box::new(Fixed), max_actions: 4 };
        let e = LearnedPlanner::new(target, choice, dynamics, none, Box::new(Motion { asked: 0 })).err().unwrap();
        assert!(e.to_string().contains("no tool with a dynamics model and an action source"), "{e}");
    }

    #[test]
    fn the_classifier_s_candidates_are_planned_where_a_model_is_and_the_nearest_acts() {
        let dough = blob();
        let target: Vec<Point3<f32>> = dough.iter().map(|p| Point3::new(p.x + 0.01, p.y, p.z)).collect();
        let mut p = classified(target.clone(), 8);
        let Step::Act(a) = p.plan(&dough, None).unwrap() else { panic!("no action") };
        assert_eq!(a.tool, ToolKind::PressSquare, "the one candidate with a model");
        let first = &p.decisions()[0];
        let names: Vec<&str> = first.candidates.iter().map(|c| c.tool.as_str()).collect();
        assert_eq!(names, ["roller_large", "hook", "press_square"], "the top three, likeliest first");
        assert!(first.candidates[..2].iter().all(|c| c.predicted_cost_m.is_none()));
        assert_eq!(first.candidates[0].note.as_deref(), Some("no dynamics model of it here"));
        assert!(first.candidates[2].predicted_cost_m.unwrap() < first.current_cost_m);
        // at the target: the stage ends and no candidate is predicted nearer, so the plan is done; the action's
        // observed result is recorded
        assert_eq!(p.plan(&target, None).unwrap(), Step::Done);
        let d = p.decisions();
        assert!(d[0].observed_cost_m.unwrap() < d[0].current_cost_m);
        assert!(d.last().unwrap().stage_end.as_deref().unwrap().contains("no candidate predicted nearer"), "{d:?}");
    }

    #[test]
    fn the_classifier_s_plan_stops_after_its_action_budget() {
        let dough = blob();
        let target: Vec<Point3<f32>> =
            dough.iter().map(|p| Point3::new(0.39 + 4.0 * (p.x - 0.39) + 0.2, 4.0 * p.y, p.z)).collect();
        let mut p = classified(target, 2);
        let mut acts = 0;
        while let Step::Act(_) = p.plan(&dough, None).unwrap() {
            acts += 1;
            assert!(acts <= 2, "more than the plan's 2 actions");
        }
        assert_eq!(acts, 2);
        assert!(p.decisions().last().unwrap().stage_end.as_deref().unwrap().contains("the plan's 2 actions"));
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
        assert!(d[0].stage_end.is_none() && d[0].predicted_cost_m.unwrap() < d[0].current_cost_m);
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
            ToolChoice::Sequence(vec![ToolKind::RollerLarge]),
            BTreeMap::new(),
            ActionSource::Cem(CemSettings::default()),
            Box::new(Motion { asked: 0 }),
        )
        .err()
        .unwrap();
        assert!(e.to_string().contains("no dynamics model of roller_large"), "{e}");
    }
    /// A classifier that puts the hook first at its first call and the square press first after.
    struct HookThenPress(std::cell::Cell<usize>);

    impl ClassifierModel for HookThenPress {
        fn probabilities_batch(
            &self,
            current: &[Vec<Point3<f32>>],
            _target: &[Vec<Point3<f32>>],
        ) -> Result<Vec<Vec<f32>>, ModelError> {
            let calls = self.0.get();
            self.0.set(calls + 1);
            let mut p = vec![0.01; 15];
            p[if calls == 0 { ToolKind::Hook } else { ToolKind::PressSquare }.index()] = 0.8;
            Ok(vec![p; current.len()])
        }
    }

    /// A precoded hook: one action, then its stage is over.
    struct OneHook {
        left: usize,
    }

    impl PrecodedTools for OneHook {
        fn plans(&self, tool: ToolKind) -> bool {
            tool == ToolKind::Hook
        }

        fn begin(&mut self, _tool: ToolKind) -> Result<(), PlanError> {
            self.left = 1;
            Ok(())
        }

        fn step(&mut self, _particles: &[Point3<f32>]) -> Result<Option<Step>, PlanError> {
            if self.left == 0 {
                return Ok(None);
            }
            self.left -= 1;
            Ok(Some(Step::Act(Action { tool: ToolKind::Hook, params: Vec::new() })))
        }
    }

    fn through(goals: Vec<Vec<Point3<f32>>>) -> Result<LearnedPlanner, ModelError> {
        let mut dynamics: BTreeMap<ToolKind, Box<dyn DynamicsModel>> = BTreeMap::new();
        dynamics.insert(ToolKind::PressSquare, Box::new(Shift));
        let choice = ToolChoice::Classifier { model: Box::new(HookThenPress(Default::default())), max_actions: 4 };
        let source = ActionSource::Cem(CemSettings::default());
        let precoded: Box<dyn PrecodedTools> = Box::new(OneHook { left: 0 });
        LearnedPlanner::with_goals(goals, choice, dynamics, source, Box::new(Motion { asked: 0 }), Some(precoded))
    }

    #[test]
    fn subgoals_are_planned_in_turn_and_the_classifier_s_precoded_choice_runs_its_stage() {
        let dough = blob();
        let shifted =
            |d: &[Point3<f32>], dx: f32| d.iter().map(|p| Point3::new(p.x + dx, p.y, p.z)).collect::<Vec<_>>();
        // subgoal 1: whatever the hook does (the classifier's first choice, precoded: nothing predicts it); subgoal
        // 2: the dough 1 cm along x, the press's (learned) job
        let mut p = through(vec![dough.clone(), shifted(&dough, 0.01)]).unwrap();
        let Step::Act(a) = p.plan(&dough, None).unwrap() else { panic!("no action") };
        assert_eq!(a.tool, ToolKind::Hook);
        assert_eq!((p.decisions()[0].planned_by.as_str(), p.decisions()[0].predicted_cost_m), ("precoded", None));
        assert_eq!(p.decisions()[0].candidates[0].note.as_deref(), Some("precoded"));
        assert_eq!(p.goal(), (0, 2));
        // the hook's stage is over: subgoal 1 is done, the press acts towards subgoal 2
        let Step::Act(a) = p.plan(&dough, None).unwrap() else { panic!("no action") };
        assert_eq!(a.tool, ToolKind::PressSquare);
        assert!((a.params[0] - 0.01).abs() < 2e-3, "{:?}", a.params);
        assert_eq!(p.goal(), (1, 2));
        let d = p.decisions();
        assert!(d.iter().any(|x| x.stage_end.as_deref() == Some("subgoal 1 of 2: done by a precoded tool")), "{d:?}");
        let last = d.last().unwrap();
        assert_eq!((last.goal, last.planned_by.as_str()), (1, "cem"));
        assert!(last.predicted_cost_m.unwrap() < last.current_cost_m);
        // at subgoal 2, the last: nothing is predicted nearer and the plan is done
        assert_eq!(p.plan(&shifted(&dough, 0.01), None).unwrap(), Step::Done);
        assert_eq!(p.goal(), (2, 2));
        assert_eq!(p.plan(&dough, None).unwrap(), Step::Done, "and stays done");
    }

    #[test]
    fn bad_subgoals_and_plans_are_refused() {
        let dough = blob();
        let e = through(Vec::new()).err().unwrap().to_string();
        assert!(e.contains("no target"), "{e}");
        let mut nan = dough.clone();
        nan[7].y = f32::NAN;
        let e = through(vec![dough.clone(), nan]).err().unwrap().to_string();
        assert!(e.contains("subgoal 2 is empty or has a non-finite point"), "{e}");
        let mut dynamics: BTreeMap<ToolKind, Box<dyn DynamicsModel>> = BTreeMap::new();
        dynamics.insert(ToolKind::PressSquare, Box::new(Shift));
        let e = LearnedPlanner::with_goals(
            vec![dough.clone(), dough.clone()],
            ToolChoice::Sequence(vec![ToolKind::PressSquare]),
            dynamics,
            ActionSource::Cem(CemSettings::default()),
            Box::new(Motion { asked: 0 }),
            None,
        )
        .err()
        .unwrap()
        .to_string();
        assert!(e.contains("need the classifier"), "{e}");
    }
    #[test]
    fn the_likeliest_candidate_that_can_be_planned_decides_between_precoded_and_learned() {
        let dough = blob();
        let mut dynamics: BTreeMap<ToolKind, Box<dyn DynamicsModel>> = BTreeMap::new();
        dynamics.insert(ToolKind::PressSquare, Box::new(Shift));
        // Fixed: the large roller first (no model of it here, not precoded), the hook second (precoded), the press
        // third (learned): the hook's stage runs
        let choice = ToolChoice::Classifier { model: Box::new(Fixed), max_actions: 4 };
        let source = ActionSource::Cem(CemSettings::default());
        let shifted: Vec<Point3<f32>> = dough.iter().map(|p| Point3::new(p.x + 0.01, p.y, p.z)).collect();
        let precoded: Box<dyn PrecodedTools> = Box::new(OneHook { left: 0 });
        let mut p = LearnedPlanner::with_goals(
            vec![shifted],
            choice,
            dynamics,
            source,
            Box::new(Motion { asked: 0 }),
            Some(precoded),
        )
        .unwrap();
        let Step::Act(a) = p.plan(&dough, None).unwrap() else { panic!("no action") };
        assert_eq!(a.tool, ToolKind::Hook);
        let notes: Vec<_> = p.decisions()[0].candidates.iter().map(|c| c.note.clone()).collect();
        assert_eq!(notes[0].as_deref(), Some("no dynamics model of it here"));
        assert_eq!(notes[1].as_deref(), Some("precoded"));
        assert_eq!(notes[2].as_deref(), Some("not weighed: hook is likelier and precoded"));
    }
}
