//! The cross-entropy method through a dynamics model (the reference's CEM+GNN baseline, and the yardstick the
//! policies are measured against): candidate actions of one tool are rolled out with its GNN, batched, and the
//! sampling distribution narrows to the elites of each iteration.
//!
//! The reference's settings (`shared/reference/robocook-parameters.md`, "Baselines"): 40 samples, 10 elites, at most
//! 20 iterations, the sample count halved each iteration down to twice the elites; the starting variance 0.1, 0.1,
//! 0.01 for a gripper's (r, theta, d) and 0.01 for translations, 0.1 for rotations otherwise; a stop when the first
//! iteration's gain over the dough as it is is under 5e-4, or when the best has gained under 3e-4 over 5
//! iterations. The reference does not say in what units its variances are; here they are of each parameter's range
//! scaled to [0, 1] (its action space's bounds for the dough as it is), the distribution starting at the range's
//! middle, every sample clipped into the range.
use crate::model::{DynamicsModel, ModelError, ToolMotion};
use nalgebra::Point3;
use rand::{Rng, SeedableRng};
use robocook_core::{ToolCategory, ToolKind};

/// The CEM's settings; the default is the reference's.
#[derive(Clone, Debug, PartialEq)]
pub struct CemSettings {
    /// Samples in the first iteration.
    pub samples: usize,
    /// Elites the distribution is refitted to.
    pub elites: usize,
    /// Iterations at most.
    pub iterations: usize,
    /// Stop after the first iteration when its best gains less than this over the dough as it is (the cost's
    /// units, m).
    pub min_first_gain: f64,
    /// Stop when the best has gained less than this over `plateau_iterations` iterations.
    pub plateau_gain: f64,
    /// See `plateau_gain`.
    pub plateau_iterations: usize,
    /// The seed of the samples.
    pub seed: u64,
}

impl Default for CemSettings {
    fn default() -> Self {
        Self {
            samples: 40,
            elites: 10,
            iterations: 20,
            min_first_gain: 5e-4,
            plateau_gain: 3e-4,
            plateau_iterations: 5,
            seed: 0,
        }
    }
}

/// The starting variance of each parameter of `tool`'s action, in its range scaled to [0, 1] (the reference's).
pub fn starting_variance(tool: ToolKind) -> Vec<f64> {
    let space = &robocook_core::tool::tool_spec(tool).action_space;
    if tool.category() == ToolCategory::Gripper {
        return vec![0.1, 0.1, 0.01];
    }
    space.params.iter().map(|p| if p.unit == "rad" { 0.1 } else { 0.01 }).collect()
}

/// What the CEM found.
#[derive(Clone, Debug)]
pub struct CemResult {
    /// The best action.
    pub params: Vec<f32>,
    /// Its predicted dough.
    pub predicted: Vec<Point3<f32>>,
    /// Its cost (Chamfer + EMD to the target), m.
    pub cost: f64,
    /// The dough as it is's cost.
    pub start_cost: f64,
    /// Actions rolled out.
    pub evaluations: usize,
    /// Iterations run.
    pub iterations: usize,
}

/// The cost a planner ranks predictions by: Chamfer distance plus exact EMD to the target, m.
pub fn cost(a: &[Point3<f32>], target: &[Point3<f32>]) -> Result<f64, ModelError> {
    let c = robocook_graph::metrics::chamfer(a, target)?;
    let e = robocook_graph::metrics::emd(a, target)?.mean_distance_m;
    Ok(c + e)
}

/// The best action of `tool` from `dough` towards `target` by CEM through `model`, the tool's motion of each sample
/// from `motion`.
pub fn plan_action(
    model: &dyn DynamicsModel,
    motion: &mut dyn ToolMotion,
    dough: &[Point3<f32>],
    target: &[Point3<f32>],
    settings: &CemSettings,
) -> Result<CemResult, ModelError> {
    let tool = model.tool();
    if settings.samples == 0 || settings.elites == 0 || settings.elites > settings.samples {
        return Err(ModelError::Input(format!(
            "CEM: {} samples and {} elites (at least one elite, no more than the samples)",
            settings.samples, settings.elites
        )));
    }
    let bounds = motion.bounds(dough, tool)?;
    let var = starting_variance(tool);
    if var.len() != bounds.len() {
        return Err(ModelError::Input(format!(
            "{}: {} bounds for {} parameters",
            tool.name(),
            bounds.len(),
            var.len()
        )));
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(settings.seed);
    let mut mean = vec![0.5f64; bounds.len()];
    let mut std: Vec<f64> = var.iter().map(|v| v.sqrt()).collect();
    let start_cost = cost(dough, target)?;
    let mut best: Option<(f64, Vec<f32>, Vec<Point3<f32>>)> = None;
    let mut history: Vec<f64> = Vec::new();
    let mut n = settings.samples;
    let mut evaluations = 0;
    let mut tried = 0;
    let mut iterations = 0;
    for it in 0..settings.iterations {
        iterations = it + 1;
        let unit: Vec<Vec<f64>> = (0..n)
            .map(|_| mean.iter().zip(&std).map(|(m, s)| (m + s * gaussian(&mut rng)).clamp(0.0, 1.0)).collect())
            .collect();
        let params: Vec<Vec<f32>> = unit
            .iter()
            .map(|u| u.iter().zip(&bounds).map(|(x, [lo, hi])| lo + (hi - lo) * *x as f32).collect())
            .collect();
        tried += n;
        // a sample the arm cannot carry out (out of its reach) is left out of the iteration
        let mut scored = score_actions(model, motion, dough, target, &params)?;
        if scored.is_empty() {
            continue;
        }
        evaluations += scored.len();
        let (c0, i0) = (scored[0].0, scored[0].1);
        if best.as_ref().is_none_or(|b| c0 < b.0) {
            best = Some((c0, params[i0].clone(), std::mem::take(&mut scored[0].2)));
        }
        let best_cost = best.as_ref().map_or(f64::MAX, |b| b.0);
        history.push(best_cost);
        // the distribution refitted to the elites
        let k = settings.elites.min(scored.len());
        let elites: Vec<&Vec<f64>> = scored[..k].iter().map(|(_, i, _)| &unit[*i]).collect();
        for d in 0..mean.len() {
            let m = elites.iter().map(|e| e[d]).sum::<f64>() / k as f64;
            let v = elites.iter().map(|e| (e[d] - m).powi(2)).sum::<f64>() / k as f64;
            mean[d] = m;
            std[d] = v.sqrt().max(1e-3);
        }
        if it == 0 && start_cost - best_cost < settings.min_first_gain {
            break;
        }
        let p = settings.plateau_iterations;
        if history.len() > p && history[history.len() - 1 - p] - best_cost < settings.plateau_gain {
            break;
        }
        n = (n / 2).max(2 * settings.elites);
    }
    let Some((cost, params, predicted)) = best else {
        return Err(ModelError::Input(format!(
            "CEM: none of {tried} samples of {} could be carried out on this dough",
            tool.name()
        )));
    };
    Ok(CemResult { params, predicted, cost, start_cost, evaluations, iterations })
}

/// A scored action: its cost (Chamfer + EMD to the target, m), its index among those asked, its predicted dough.
pub(crate) type Scored = (f64, usize, Vec<Point3<f32>>);

/// The actions `params` of `model`'s tool rolled out from `dough` together (those the cell cannot carry out left
/// out), each prediction's end scored against `target`, best first: (cost, index into `params`, predicted dough).
pub(crate) fn score_actions(
    model: &dyn DynamicsModel,
    motion: &mut dyn ToolMotion,
    dough: &[Point3<f32>],
    target: &[Point3<f32>],
    params: &[Vec<f32>],
) -> Result<Vec<Scored>, ModelError> {
    let (mut keys, mut valid) = (Vec::with_capacity(params.len()), Vec::with_capacity(params.len()));
    for (i, p) in params.iter().enumerate() {
        if let Ok(k) = motion.keyframes(dough, model.tool(), p) {
            keys.push(k);
            valid.push(i);
        }
    }
    if valid.is_empty() {
        return Ok(Vec::new());
    }
    let rolled = model.rollout_batch(&vec![dough.to_vec(); valid.len()], &keys)?;
    let mut scored = Vec::with_capacity(valid.len());
    for (i, r) in valid.into_iter().zip(rolled) {
        let last = r.into_iter().last().ok_or_else(|| ModelError::Input("an empty rollout".into()))?;
        scored.push((cost(&last, target)?, i, last));
    }
    scored.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(scored)
}

/// A standard normal draw (Box-Muller).
fn gaussian(rng: &mut impl Rng) -> f64 {
    let u1: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::model::Rollouts;

    /// A stand-in dynamics model of the square press: it moves the dough by the action's (x, y) offset, so the
    /// best action towards a shifted copy is that shift.
    pub(crate) struct Shift;

    impl DynamicsModel for Shift {
        fn tool(&self) -> ToolKind {
            ToolKind::PressSquare
        }

        fn rollout_batch(
            &self,
            dough: &[Vec<Point3<f32>>],
            tool: &[Vec<Vec<Point3<f32>>>],
        ) -> Result<Rollouts, ModelError> {
            // the motion below puts the action's parameters in the first keyframe's first point
            Ok(dough
                .iter()
                .zip(tool)
                .map(|(d, k)| {
                    let p = k[0][0];
                    vec![d.iter().map(|q| Point3::new(q.x + p.x, q.y + p.y, q.z)).collect()]
                })
                .collect())
        }
    }

    pub(crate) struct Motion {
        pub(crate) asked: usize,
    }

    impl ToolMotion for Motion {
        fn keyframes(
            &mut self,
            _dough: &[Point3<f32>],
            _tool: ToolKind,
            params: &[f32],
        ) -> Result<Vec<Vec<Point3<f32>>>, ModelError> {
            self.asked += 1;
            Ok(vec![vec![Point3::new(params[0], params[1], params[2])]; 16])
        }

        fn bounds(&mut self, _dough: &[Point3<f32>], _tool: ToolKind) -> Result<Vec<[f32; 2]>, ModelError> {
            Ok(vec![[-0.03, 0.03], [-0.03, 0.03], [0.0, 0.02]])
        }
    }

    pub(crate) fn blob() -> Vec<Point3<f32>> {
        (0..300)
            .map(|i| {
                let (a, b) = (i as f32 * 0.37, i as f32 * 0.61);
                Point3::new(0.39 + 0.02 * a.sin(), -0.06 + 0.015 * b.cos(), 0.01 + 0.005 * (a + b).sin())
            })
            .collect()
    }

    #[test]
    fn cem_finds_the_action_that_moves_the_dough_onto_its_target() {
        let dough = blob();
        let target: Vec<Point3<f32>> = dough.iter().map(|p| Point3::new(p.x + 0.012, p.y - 0.007, p.z)).collect();
        let mut motion = Motion { asked: 0 };
        let r = plan_action(&Shift, &mut motion, &dough, &target, &CemSettings::default()).unwrap();
        assert!((r.params[0] - 0.012).abs() < 2e-3 && (r.params[1] + 0.007).abs() < 2e-3, "{:?}", r.params);
        assert!(r.cost < 0.2 * r.start_cost, "{} from {}", r.cost, r.start_cost);
        // the sample count halves each iteration down to twice the elites: 40 + 20 + 20 ...
        assert_eq!(r.evaluations, 40 + 20 * (r.iterations - 1));
        assert_eq!(motion.asked, r.evaluations);
        assert!(r.iterations > 1 && r.iterations <= 20);
    }

    #[test]
    fn cem_stops_after_one_iteration_when_nothing_gains() {
        let dough = blob();
        let mut motion = Motion { asked: 0 };
        // the target is the dough itself: any shift only adds distance
        let r = plan_action(&Shift, &mut motion, &dough, &dough, &CemSettings::default()).unwrap();
        assert_eq!((r.iterations, r.evaluations), (1, 40));
        let bad = CemSettings { elites: 50, ..CemSettings::default() };
        assert!(plan_action(&Shift, &mut motion, &dough, &dough, &bad).unwrap_err().to_string().contains("elites"));
    }
}
