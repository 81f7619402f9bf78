//! RoboCraft's planner, the paper's gradient baseline: one action of one tool by L-BFGS with a strong-Wolfe line
//! search (argmin's `LBFGS` with the More-Thuente search), from random restarts. The cost (Chamfer + EMD of the
//! GNN's prediction to the target, [`crate::cem::cost`]) is differentiated through the network by autograd
//! ([`DynamicsModel::rollout_gradient`]) and through the tool's motion by forward differences: the kinematic cell
//! that turns an action into the tool's keyframes is not differentiable.
//!
//! The reference's settings (`shared/reference/robocook-parameters.md`, "Baselines"): L-BFGS, lr 0.1, strong Wolfe.
//! Here the action is searched in an unbounded space, each parameter the logistic of its variable over the action
//! space's range for the dough as it is (so that every iterate is an action the cell takes), and the cost is in mm,
//! so that the line search's first step of `lr` moves the variables by about a tenth of their scale as the
//! reference's normalised step does. The starts are the best `restarts` of `samples` random actions rolled out
//! together.
use crate::cem::{cost, score_actions};
use crate::model::{DynamicsModel, ModelError, ToolMotion};
use argmin::core::{CostFunction, Executor, Gradient};
use argmin::solver::linesearch::{LineSearch, MoreThuenteLineSearch};
use argmin::solver::quasinewton::LBFGS;
use nalgebra::Point3;
use rand::{Rng, SeedableRng};
use robocook_core::ToolKind;
use std::cell::{Cell, RefCell};

/// L-BFGS's settings; the default is the reference's where it has one.
#[derive(Clone, Debug, PartialEq)]
pub struct LbfgsSettings {
    /// Random actions rolled out (in one batch) to choose the starts from.
    pub samples: usize,
    /// Starts: the best of the samples, each optimised in turn.
    pub restarts: usize,
    /// L-BFGS iterations per start, at most.
    pub iterations: u64,
    /// The curvature pairs L-BFGS keeps.
    pub memory: usize,
    /// The line search's first step (the reference's lr).
    pub lr: f64,
    /// The forward difference through the tool's motion, of each parameter's range.
    pub difference: f64,
    /// The seed of the samples.
    pub seed: u64,
}

impl Default for LbfgsSettings {
    fn default() -> Self {
        Self { samples: 16, restarts: 3, iterations: 10, memory: 10, lr: 0.1, difference: 1e-3, seed: 0 }
    }
}

/// What L-BFGS found.
#[derive(Clone, Debug)]
pub struct LbfgsResult {
    /// The best action seen (a start's, an iterate's or a line search's trial).
    pub params: Vec<f32>,
    /// Its predicted dough.
    pub predicted: Vec<Point3<f32>>,
    /// Its cost (Chamfer + EMD to the target), m.
    pub cost: f64,
    /// The dough as it is's cost.
    pub start_cost: f64,
    /// Rollouts: the samples' and one per cost-and-gradient evaluation.
    pub evaluations: usize,
    /// Starts optimised.
    pub restarts: usize,
}

/// The best action of `tool` from `dough` towards `target` by L-BFGS through `model` (which must have gradients),
/// the tool's motion of each action from `motion`.
pub fn plan_action(
    model: &dyn DynamicsModel,
    motion: &mut dyn ToolMotion,
    dough: &[Point3<f32>],
    target: &[Point3<f32>],
    settings: &LbfgsSettings,
) -> Result<LbfgsResult, ModelError> {
    let tool = model.tool();
    if settings.samples == 0 || settings.restarts == 0 || settings.restarts > settings.samples {
        return Err(ModelError::Input(format!(
            "L-BFGS: {} samples and {} restarts (at least one start, no more than the samples)",
            settings.samples, settings.restarts
        )));
    }
    if !(settings.lr > 0.0 && settings.difference > 0.0 && settings.difference < 0.5) {
        return Err(ModelError::Input(format!(
            "L-BFGS: lr {} and difference {} (both positive, the difference under half the range)",
            settings.lr, settings.difference
        )));
    }
    let bounds = motion.bounds(dough, tool)?;
    let start_cost = cost(dough, target)?;
    let objective = Objective {
        model,
        tool,
        motion: RefCell::new(motion),
        dough,
        target,
        bounds: &bounds,
        difference: settings.difference,
        memo: RefCell::new(None),
        best: RefCell::new(None),
        evaluations: Cell::new(0),
        gradients: Cell::new(0),
    };
    let starts = objective.starts(settings)?;
    let mut restarts = 0;
    for unit in starts.iter().take(settings.restarts) {
        let u: Vec<f64> = unit.iter().map(|x| logit(x.clamp(0.02, 0.98))).collect();
        let mut search = MoreThuenteLineSearch::new().with_c(1e-4, 0.9).map_err(solver)?;
        search.initial_step_length(settings.lr).map_err(solver)?;
        let lbfgs = LBFGS::new(search, settings.memory);
        restarts += 1;
        // a start whose line search leaves the arm's reach ends there, the best seen kept; a model that takes no
        // gradient at all is refused
        let run = Executor::new(&objective, lbfgs).configure(|s| s.param(u).max_iters(settings.iterations)).run();
        if let Err(e) = run
            && objective.gradients.get() == 0
        {
            return Err(ModelError::Input(format!("L-BFGS of {}: {e}", tool.name())));
        }
    }
    let evaluations = objective.evaluations.get();
    let Some((cost, params, predicted)) = objective.best.into_inner() else {
        return Err(ModelError::Input(format!(
            "L-BFGS: no action of {} could be carried out on this dough",
            tool.name()
        )));
    };
    Ok(LbfgsResult { params, predicted, cost, start_cost, evaluations, restarts })
}

fn solver(e: argmin::core::Error) -> ModelError {
    ModelError::Input(format!("L-BFGS: {e}"))
}

fn logistic(u: f64) -> f64 {
    1.0 / (1.0 + (-u).exp())
}

fn logit(x: f64) -> f64 {
    (x / (1.0 - x)).ln()
}

/// An evaluation: the variables, the cost (mm) and its gradient.
type Evaluation = (Vec<f64>, f64, Vec<f64>);
/// The best action seen: its cost (m), parameters and predicted dough.
type Best = (f64, Vec<f32>, Vec<Point3<f32>>);

/// The cost in mm of the action whose variables are `u`, and its gradient; the best action seen.
struct Objective<'a> {
    model: &'a dyn DynamicsModel,
    tool: ToolKind,
    motion: RefCell<&'a mut dyn ToolMotion>,
    dough: &'a [Point3<f32>],
    target: &'a [Point3<f32>],
    bounds: &'a [[f32; 2]],
    difference: f64,
    /// The last evaluation (the line search asks for the cost and then the gradient at one point).
    memo: RefCell<Option<Evaluation>>,
    best: RefCell<Option<Best>>,
    evaluations: Cell<usize>,
    /// Of which gradients taken.
    gradients: Cell<usize>,
}

impl Objective<'_> {
    fn params(&self, unit: &[f64]) -> Vec<f32> {
        unit.iter().zip(self.bounds).map(|(x, [lo, hi])| lo + (hi - lo) * *x as f32).collect()
    }

    fn offer(&self, cost: f64, params: &[f32], predicted: &[Point3<f32>]) {
        let mut best = self.best.borrow_mut();
        if best.as_ref().is_none_or(|b| cost < b.0) {
            *best = Some((cost, params.to_vec(), predicted.to_vec()));
        }
    }

    /// The samples' unit points, best first (those the cell cannot carry out left out).
    fn starts(&self, settings: &LbfgsSettings) -> Result<Vec<Vec<f64>>, ModelError> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(settings.seed);
        let units: Vec<Vec<f64>> =
            (0..settings.samples).map(|_| self.bounds.iter().map(|_| rng.random_range(0.0..1.0)).collect()).collect();
        let params: Vec<Vec<f32>> = units.iter().map(|u| self.params(u)).collect();
        let scored = score_actions(self.model, *self.motion.borrow_mut(), self.dough, self.target, &params)?;
        if scored.is_empty() {
            return Err(ModelError::Input(format!(
                "L-BFGS: none of {} samples of {} could be carried out on this dough",
                settings.samples,
                self.tool.name()
            )));
        }
        self.evaluations.set(self.evaluations.get() + scored.len());
        let (c, i, last) = &scored[0];
        self.offer(*c, &params[*i], last);
        Ok(scored.iter().map(|(_, i, _)| units[*i].clone()).collect())
    }

    /// The cost (mm) at `u` and its gradient in `u`.
    fn evaluate(&self, u: &[f64]) -> Result<(f64, Vec<f64>), ModelError> {
        if let Some((at, c, g)) = self.memo.borrow().as_ref()
            && at.as_slice() == u
        {
            return Ok((*c, g.clone()));
        }
        let unit: Vec<f64> = u.iter().map(|&v| logistic(v)).collect();
        let params = self.params(&unit);
        let mut motion = self.motion.borrow_mut();
        let keys = motion.keyframes(self.dough, self.tool, &params)?;
        let g = self.model.rollout_gradient(self.dough, &keys, self.target)?;
        self.evaluations.set(self.evaluations.get() + 1);
        self.gradients.set(self.gradients.get() + 1);
        self.offer(g.cost, &params, &g.predicted);
        let mut grad = vec![0.0; u.len()];
        for (i, x) in unit.iter().enumerate() {
            let [lo, hi] = self.bounds[i];
            let range = (hi - lo) as f64;
            if range <= 0.0 {
                continue;
            }
            // a forward difference of the motion, backwards at the range's top
            let step = if x + self.difference <= 1.0 { self.difference } else { -self.difference };
            let mut moved = unit.clone();
            moved[i] += step;
            let p = self.params(&moved);
            let dp = (p[i] - params[i]) as f64;
            let Ok(k) = motion.keyframes(self.dough, self.tool, &p) else { continue };
            let along: f64 = k
                .iter()
                .zip(&keys)
                .zip(&g.tool_gradient)
                .flat_map(|((a, b), gf)| a.iter().zip(b).zip(gf).map(|((a, b), d)| d.dot(&(a - b)) as f64))
                .sum();
            grad[i] = 1e3 * along / dp * range * x * (1.0 - x);
        }
        let c = 1e3 * g.cost;
        *self.memo.borrow_mut() = Some((u.to_vec(), c, grad.clone()));
        Ok((c, grad))
    }
}

impl CostFunction for &Objective<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, u: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        Ok(self.evaluate(u)?.0)
    }
}

impl Gradient for &Objective<'_> {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;

    fn gradient(&self, u: &Vec<f64>) -> Result<Vec<f64>, argmin::core::Error> {
        Ok(self.evaluate(u)?.1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cem::tests::{Motion, Shift, blob};
    use crate::model::{RolloutGradient, Rollouts};
    use nalgebra::Vector3;

    /// [`Shift`] with its gradient: the dough moves by the first keyframe's first point's (x, y), so the cost's
    /// gradient there is the sum of the dough's.
    struct DifferentiableShift;

    impl DynamicsModel for DifferentiableShift {
        fn tool(&self) -> ToolKind {
            ToolKind::PressSquare
        }

        fn rollout_batch(
            &self,
            dough: &[Vec<Point3<f32>>],
            tool: &[Vec<Vec<Point3<f32>>>],
        ) -> Result<Rollouts, ModelError> {
            Shift.rollout_batch(dough, tool)
        }

        fn rollout_gradient(
            &self,
            dough: &[Point3<f32>],
            tool: &[Vec<Point3<f32>>],
            target: &[Point3<f32>],
        ) -> Result<RolloutGradient, ModelError> {
            let predicted = self.rollout(dough, tool)?.pop().expect("one step");
            let (cost, g) = crate::model::cost_gradient(&predicted, target)?;
            let sum: Vector3<f32> = g.iter().sum();
            let mut tool_gradient: Vec<Vec<Vector3<f32>>> =
                tool.iter().map(|f| vec![Vector3::zeros(); f.len()]).collect();
            tool_gradient[0][0] = Vector3::new(sum.x, sum.y, 0.0);
            Ok(RolloutGradient { predicted, cost, tool_gradient })
        }
    }

    #[test]
    fn lbfgs_follows_the_gradient_to_the_action_that_moves_the_dough_onto_its_target() {
        let dough = blob();
        let target: Vec<Point3<f32>> = dough.iter().map(|p| Point3::new(p.x + 0.012, p.y - 0.007, p.z)).collect();
        let mut motion = Motion { asked: 0 };
        let settings = LbfgsSettings { samples: 4, restarts: 1, ..LbfgsSettings::default() };
        let r = plan_action(&DifferentiableShift, &mut motion, &dough, &target, &settings).unwrap();
        assert!((r.params[0] - 0.012).abs() < 1e-3 && (r.params[1] + 0.007).abs() < 1e-3, "{:?}", r.params);
        assert!(r.cost < 0.1 * r.start_cost, "{} from {}", r.cost, r.start_cost);
        // the best of 4 random samples lies far from it: the gradient steps did the work
        assert!(r.evaluations > 4 && r.restarts == 1);
    }

    #[test]
    fn a_model_without_gradients_and_bad_settings_are_refused() {
        let dough = blob();
        let mut motion = Motion { asked: 0 };
        let e = plan_action(&Shift, &mut motion, &dough, &dough, &LbfgsSettings::default()).unwrap_err().to_string();
        assert!(e.contains("no gradients"), "{e}");
        let bad = LbfgsSettings { restarts: 20, ..LbfgsSettings::default() };
        let e = plan_action(&DifferentiableShift, &mut motion, &dough, &dough, &bad).unwrap_err().to_string();
        assert!(e.contains("restarts"), "{e}");
    }
}
