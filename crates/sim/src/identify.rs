//! The dough's material identified from what a cell saw of a few probe actions (beyond the original, which takes
//! the dough's physics as known). Each probe is an action on the real initial block with what the cameras saw of the
//! dough after it; a candidate material is scored by simulating every probe in a fresh cell of that material and
//! measuring how far the seen points lie from its particles (the real-data check's figure: the mean distance from
//! each seen point to the nearest particle, one way, since the cameras never see the bottom). CMA-ES (the `cmaes`
//! crate, candidates simulated in parallel) searches Young's modulus and the yield stress on a log scale, Poisson's
//! ratio and the tools' friction within [`SearchSpace`]; the density and the table's friction stay the prior's.
use crate::cell::SimCell;
use crate::{Material, SimError};
use nalgebra::Point3;
use robocook_core::ToolKind;
use std::time::{Duration, Instant};

/// One probe: an action on the real initial block, and what was seen of the dough after it.
#[derive(Clone, Debug)]
pub struct Observation {
    /// The tool.
    pub tool: ToolKind,
    /// Its parameters, as the tool's action space has them.
    pub params: Vec<f32>,
    /// The dough's points as the cell's cameras saw them after the action (e.g. perception's 300 particles), m.
    pub seen: Vec<Point3<f32>>,
}

/// The ranges searched, each `[lo, hi]`: wide enough for the shipped materials (10 to 150 kPa, 0.8 to 10 kPa,
/// Poisson's ratio 0.1 to 0.45, friction 0.6 to 1.0) with room on both sides.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SearchSpace {
    /// Young's modulus, Pa (searched on a log scale).
    pub youngs_modulus: [f32; 2],
    /// The von Mises yield stress, Pa (log scale).
    pub yield_stress: [f32; 2],
    /// Poisson's ratio.
    pub poisson_ratio: [f32; 2],
    /// The dough's friction on the tools.
    pub tool_friction: [f32; 2],
}

impl Default for SearchSpace {
    fn default() -> Self {
        Self {
            youngs_modulus: [3.0e3, 5.0e5],
            yield_stress: [2.0e2, 3.0e4],
            poisson_ratio: [0.05, 0.48],
            tool_friction: [0.2, 1.5],
        }
    }
}

/// How the search runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IdentifyOptions {
    /// The grid spacing of the candidates' cells, m.
    pub dx: f32,
    /// The seed of the candidates' particles (another than the observed cell's: its sampling is not known).
    pub seed: u64,
    /// Candidates simulated at most.
    pub max_evaluations: usize,
    /// Wall time at most; the search stops after the generation that passes it.
    pub budget: Duration,
    /// Candidates per CMA-ES generation (simulated in parallel).
    pub population: usize,
}

impl IdentifyOptions {
    /// Checks the options: a grid spacing a cell accepts, a population of at least 2, room for one generation in
    /// the evaluations, and a budget of time.
    pub fn validate(&self) -> Result<(), SimError> {
        crate::cell::check_dx(self.dx)?;
        if self.population < 2 || self.max_evaluations < self.population || self.budget.is_zero() {
            return Err(SimError::BadInput {
                what: "identification",
                reason: format!(
                    "a population of {}, at most {} evaluations and {:?}: a population of at least 2, room for one \
                     generation and some time",
                    self.population, self.max_evaluations, self.budget
                ),
            });
        }
        Ok(())
    }
}

impl Default for IdentifyOptions {
    fn default() -> Self {
        Self { dx: 0.006, seed: 1, max_evaluations: 120, budget: Duration::from_secs(480), population: 8 }
    }
}

/// The outcome of [`identify`].
#[derive(Clone, Debug)]
pub struct Identified {
    /// The best material found (named `identified`).
    pub material: Material,
    /// Its score: the mean over the probes of the mean distance from the seen points to its particles, m.
    pub score_m: f64,
    /// The prior's score, m.
    pub prior_score_m: f64,
    /// Candidates simulated.
    pub evaluations: usize,
    /// Wall time, s.
    pub seconds: f64,
}

/// A fresh cell of `material` (grid `dx`, particles and camera noise from `seed`, cameras of `camera_size`) after
/// `tool`, fetched from the rack, has acted with `params` on the real initial block. Refused: an action the cell
/// refuses for the block (checked before anything moves).
pub fn probed_cell(
    material: &Material,
    (dx, seed): (f32, u64),
    camera_size: (u32, u32),
    tool: ToolKind,
    params: &[f32],
) -> Result<SimCell, SimError> {
    let mut cell = SimCell::new(material.clone(), dx, seed, camera_size)?;
    cell.can_act(tool, params)?;
    cell.fetch(tool)?;
    cell.act(params, |_, _| ())?;
    Ok(cell)
}

/// The dough's particles after `tool` acts with `params` on the real initial block of `material` in a fresh cell
/// ([`probed_cell`], small cameras: only the particles are read); the filling left out.
pub fn predict(
    material: &Material,
    dx: f32,
    seed: u64,
    tool: ToolKind,
    params: &[f32],
) -> Result<Vec<Point3<f32>>, SimError> {
    let cell = probed_cell(material, (dx, seed), (16, 16), tool, params)?;
    Ok(cell.dough().dough_positions().iter().map(|p| Point3::from(*p)).collect())
}

/// How far `seen` lies from `particles`: the mean distance from each seen point to its nearest particle, m.
pub fn score(seen: &[Point3<f32>], particles: &[Point3<f32>]) -> f64 {
    robocook_graph::metrics::one_way_mean_nearest(seen, particles)
}

/// The mean [`score`] of `material` over `observations`, each probe simulated as [`predict`] does.
pub fn material_score(material: &Material, observations: &[Observation], dx: f32, seed: u64) -> Result<f64, SimError> {
    let mut total = 0.0;
    for o in observations {
        total += score(&o.seen, &predict(material, dx, seed, o.tool, &o.params)?);
    }
    Ok(total / observations.len().max(1) as f64)
}

impl SearchSpace {
    /// The material of the unit-cube point `u` (each coordinate clamped to [0, 1]): `prior` with the searched
    /// parameters set.
    pub fn material(&self, prior: &Material, u: &[f64]) -> Material {
        let at = |k: usize| u.get(k).copied().unwrap_or(0.5).clamp(0.0, 1.0) as f32;
        let log = |[lo, hi]: [f32; 2], t: f32| (lo.ln() + t * (hi.ln() - lo.ln())).exp();
        let lin = |[lo, hi]: [f32; 2], t: f32| lo + t * (hi - lo);
        Material {
            name: "identified".into(),
            youngs_modulus: log(self.youngs_modulus, at(0)),
            yield_stress: log(self.yield_stress, at(1)),
            poisson_ratio: lin(self.poisson_ratio, at(2)),
            tool_friction: lin(self.tool_friction, at(3)),
            description: format!("identified from probe actions, the density and table friction of '{}'", prior.name),
            ..prior.clone()
        }
    }

    /// The unit-cube point of `m`'s searched parameters (clamped into the space).
    pub fn unit(&self, m: &Material) -> [f64; 4] {
        let log = |[lo, hi]: [f32; 2], v: f32| ((v.ln() - lo.ln()) / (hi.ln() - lo.ln())).clamp(0.0, 1.0) as f64;
        let lin = |[lo, hi]: [f32; 2], v: f32| ((v - lo) / (hi - lo)).clamp(0.0, 1.0) as f64;
        [
            log(self.youngs_modulus, m.youngs_modulus),
            log(self.yield_stress, m.yield_stress),
            lin(self.poisson_ratio, m.poisson_ratio),
            lin(self.tool_friction, m.tool_friction),
        ]
    }

    /// Checks the ranges: each `lo < hi`, finite, positive moduli, Poisson's ratio in [0, 0.5), friction >= 0.
    pub fn validate(&self) -> Result<(), SimError> {
        // (the parameter, its range, whether `lo` may be 0, the bound `hi` must stay under)
        let ranges = [
            ("youngs_modulus", self.youngs_modulus, false, f32::INFINITY),
            ("yield_stress", self.yield_stress, false, f32::INFINITY),
            ("poisson_ratio", self.poisson_ratio, true, 0.5),
            ("tool_friction", self.tool_friction, true, f32::INFINITY),
        ];
        for (what, [lo, hi], zero_allowed, max) in ranges {
            let above_zero = if zero_allowed { lo >= 0.0 } else { lo > 0.0 };
            if !(lo.is_finite() && hi.is_finite() && lo < hi && above_zero && hi < max) {
                let low = if zero_allowed { ">= 0" } else { "> 0" };
                return Err(SimError::BadInput {
                    what: "identification",
                    reason: format!("the {what} range {lo} ..= {hi} must increase from {low} to under {max}"),
                });
            }
        }
        Ok(())
    }
}

/// Identifies the material whose cell best reproduces `observations` (at least one), starting the search from
/// `prior` (which also gives the density and the table's friction). `progress` sees the evaluations done and the
/// best score so far after each generation. Refused: no observations, an observation with nothing seen, a probe
/// the cell refuses for the prior's block, or a bad search space.
pub fn identify(
    prior: &Material,
    observations: &[Observation],
    space: &SearchSpace,
    options: &IdentifyOptions,
    mut progress: impl FnMut(usize, f64),
) -> Result<Identified, SimError> {
    let bad = |reason: String| SimError::BadInput { what: "identification", reason };
    if observations.is_empty() {
        return Err(bad("no probe observations".into()));
    }
    if let Some(i) = observations.iter().position(|o| o.seen.is_empty()) {
        return Err(bad(format!("probe {i} ({}): nothing was seen of the dough", observations[i].tool.name())));
    }
    options.validate()?;
    space.validate()?;
    let started = Instant::now();
    let (dx, seed) = (options.dx, options.seed);
    // the prior first: a probe the cell refuses is the caller's error, not a bad candidate
    let prior_score_m = material_score(prior, observations, dx, seed)?;
    let objective = |x: &cmaes::DVector<f64>| -> f64 {
        // outside the unit cube: the nearest point's score and the distance out, so the search comes back
        let out: f64 = x.iter().map(|v| (v - v.clamp(0.0, 1.0)).abs()).sum();
        let m = space.material(prior, x.as_slice());
        material_score(&m, observations, dx, seed).unwrap_or(1.0) + 0.01 * out
    };
    let start = space.unit(prior);
    let mut state = cmaes::CMAESOptions::new(start.to_vec(), 0.25)
        .population_size(options.population)
        .max_function_evals(options.max_evaluations)
        .max_time(options.budget)
        .seed(seed)
        .build(objective)
        .map_err(|e| bad(format!("CMA-ES: {e:?}")))?;
    // the best candidate that beats the prior: its unit-cube point and score
    let mut best: Option<(Vec<f64>, f64)> = None;
    let mut evaluations;
    loop {
        // None while the search goes on; Some when CMA-ES stops (converged, out of evaluations or time)
        let stopped = state.next_parallel().is_some();
        evaluations = state.function_evals();
        let best_score = best.as_ref().map_or(prior_score_m, |b| b.1);
        if let Some(b) = state.overall_best_individual()
            && b.value < best_score
        {
            best = Some((b.point.iter().copied().collect(), b.value));
        }
        progress(evaluations, best.as_ref().map_or(prior_score_m, |b| b.1));
        if stopped || evaluations + options.population > options.max_evaluations || started.elapsed() >= options.budget
        {
            break;
        }
    }
    let (material, score_m) = match best {
        Some((x, score)) => (space.material(prior, &x), score),
        None => (Material { name: "identified".into(), ..prior.clone() }, prior_score_m),
    };
    material.validate()?;
    Ok(Identified { material, score_m, prior_score_m, evaluations, seconds: started.elapsed().as_secs_f64() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_search_space_maps_the_unit_cube_onto_materials_and_back() {
        let space = SearchSpace::default();
        let prior = Material::builtin("dough").unwrap();
        for name in ["dough", "play_doh", "air_dry_clay", "model_foam"] {
            let m = Material::builtin(name).unwrap();
            let u = space.unit(&m);
            assert!(u.iter().all(|v| *v > 0.0 && *v < 1.0), "{name} lies inside the space: {u:?}");
            let back = space.material(&prior, &u);
            assert!((back.youngs_modulus / m.youngs_modulus - 1.0).abs() < 1e-4, "{name}");
            assert!((back.yield_stress / m.yield_stress - 1.0).abs() < 1e-4, "{name}");
            assert!(
                (back.poisson_ratio - m.poisson_ratio).abs() < 1e-5
                    && (back.tool_friction - m.tool_friction).abs() < 1e-5
            );
            // the prior's density and table friction are kept
            assert_eq!((back.density, back.table_friction), (prior.density, prior.table_friction));
            back.validate().unwrap();
        }
        // outside the cube: clamped onto its faces
        let edge = space.material(&prior, &[-1.0, 2.0, 0.5, 0.5]);
        assert!((edge.youngs_modulus / space.youngs_modulus[0] - 1.0).abs() < 1e-5);
        assert!((edge.yield_stress - space.yield_stress[1]).abs() < 1.0);
    }

    #[test]
    fn a_search_with_nothing_to_fit_or_a_bad_space_is_refused() {
        let prior = Material::builtin("dough").unwrap();
        let options = IdentifyOptions::default();
        let space = SearchSpace::default();
        let none = identify(&prior, &[], &space, &options, |_, _| ());
        assert!(matches!(none, Err(SimError::BadInput { what: "identification", .. })));
        let unseen = Observation { tool: ToolKind::PressSquare, params: vec![0.0, 0.0, 0.012], seen: Vec::new() };
        let r = identify(&prior, std::slice::from_ref(&unseen), &space, &options, |_, _| ());
        assert!(matches!(r, Err(SimError::BadInput { reason, .. }) if reason.contains("nothing was seen")));
        let seen = Observation { seen: vec![Point3::new(0.39, -0.06, 0.01)], ..unseen };
        let bad = SearchSpace { poisson_ratio: [0.3, 0.2], ..space };
        assert!(matches!(
            identify(&prior, std::slice::from_ref(&seen), &bad, &options, |_, _| ()),
            Err(SimError::BadInput { .. })
        ));
        let tiny = IdentifyOptions { population: 1, ..options };
        assert!(matches!(identify(&prior, &[seen], &space, &tiny, |_, _| ()), Err(SimError::BadInput { .. })));
    }
}
