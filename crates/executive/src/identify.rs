//! `robocook identify`'s library side: the probe actions a cell is asked to make, what its cameras see of each
//! (perceived as a run perceives its frames), the search ([`robocook_sim::identify`]), and the check on five held-out
//! actions, where the identified material's predictions are held beside the true material's.
use robocook_core::ToolKind;
use robocook_perception::{Perception, PerceptionParams};
use robocook_sim::identify::{Observation, predict, probed_cell, score};
use robocook_sim::{Material, SimError};

/// The probe actions, in the order they are made (the first `--probes` of them): each on a fresh real initial block
/// (6 x 5.5 x 2.4 cm), in the tool's action space as the reference parameterises it.
pub const PROBES: [(ToolKind, &[f32]); 5] = [
    (ToolKind::PressSquare, &[0.0, 0.0, 0.012]),
    (ToolKind::GripperSymRod, &[0.0, 0.0, 0.02]),
    (ToolKind::PunchCircle, &[0.01, 0.0, 0.008]),
    (ToolKind::RollerLarge, &[0.0, 0.0, 0.015, 0.0]),
    (ToolKind::GripperSymPlane, &[0.0, 0.5, 0.025]),
];

/// The held-out actions the identified material is checked on: other tools and other placements than the probes'.
pub const HELD_OUT: [(ToolKind, &[f32]); 5] = [
    (ToolKind::PressCircle, &[-0.01, 0.01, 0.01]),
    (ToolKind::PunchSquare, &[0.0, -0.01, 0.01, 0.3]),
    (ToolKind::GripperAsym, &[0.005, -0.4, 0.02]),
    (ToolKind::RollerSmall, &[0.005, 0.0, 0.016, 1.57]),
    (ToolKind::GripperSymRod, &[0.01, 0.8, 0.015]),
];

/// What the cell of `material` (grid `dx`, particles and camera noise from `seed`) shows of the dough after
/// `tool` acts with `params` on a fresh real initial block: the cameras' frame, the tool parked out of their way,
/// perceived into 300 particles. Refused: an action the cell refuses, or perception finding no dough.
pub fn observe(
    material: &Material,
    dx: f32,
    seed: u64,
    tool: ToolKind,
    params: &[f32],
) -> Result<Observation, ObserveError> {
    let mut cell = probed_cell(material, (dx, seed), (640, 360), tool, params)?;
    cell.park()?;
    let frame = cell.observe();
    let mut perception = Perception::new(PerceptionParams::default())?;
    perception.set_tool_hint(Some(tool));
    let seen = perception.perceive_frame(&frame)?.particles;
    Ok(Observation { tool, params: params.to_vec(), seen })
}

/// Why an observation failed.
#[derive(Debug, thiserror::Error)]
pub enum ObserveError {
    /// The cell refused or failed the action.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// Perception found no dough in the frame.
    #[error("perceiving the probe's result: {0}")]
    Perception(#[from] robocook_perception::PerceptionError),
}

/// One held-out action's figures, m: how far what was seen lies from the identified material's prediction and from
/// the true material's (both simulated with the same other seed and grid as the search's candidates).
#[derive(Clone, Debug, serde::Serialize)]
pub struct CheckRow {
    /// The tool.
    pub tool: &'static str,
    /// Its parameters.
    pub params: Vec<f32>,
    /// The identified material's prediction.
    pub identified_m: f64,
    /// The true material's prediction.
    pub truth_m: f64,
}

/// Checks `identified` against `truth` on `actions`: each observed in `truth`'s cell (grid `dx`, `seed`) and
/// predicted in cells of grid `fit_dx` and seed `fit_seed` of either material.
pub fn check(
    identified: &Material,
    truth: &Material,
    actions: &[(ToolKind, &[f32])],
    (dx, seed): (f32, u64),
    (fit_dx, fit_seed): (f32, u64),
) -> Result<Vec<CheckRow>, ObserveError> {
    actions
        .iter()
        .map(|&(tool, params)| {
            let seen = observe(truth, dx, seed, tool, params)?.seen;
            let by = |m: &Material| -> Result<f64, SimError> {
                Ok(score(&seen, &predict(m, fit_dx, fit_seed, tool, params)?))
            };
            Ok(CheckRow {
                tool: tool.name(),
                params: params.to_vec(),
                identified_m: by(identified)?,
                truth_m: by(truth)?,
            })
        })
        .collect()
}

/// A material as a TOML file of the shipped materials' keys ([`Material::load`] reads it back).
pub fn material_toml(m: &Material) -> String {
    format!(
        "# {}\nname = {:?}\ndescription = {:?}\nyoungs_modulus = {:?}        # Pa\npoisson_ratio = {:?}\n\
         yield_stress = {:?}        # Pa\ndensity = {:?}            # kg/m^3\ntable_friction = {:?}\ntool_friction = {:?}\n",
        "identified by `robocook identify` from the cell's observations of probe actions",
        m.name,
        m.description,
        m.youngs_modulus,
        m.poisson_ratio,
        m.yield_stress,
        m.density,
        m.table_friction,
        m.tool_friction
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use robocook_sim::cell::SimCell;

    #[test]
    fn the_probes_and_held_out_actions_are_in_the_tools_bounds_for_the_block() {
        let cell = SimCell::new(Material::builtin("dough").unwrap(), 0.008, 0, (16, 16)).unwrap();
        for (tool, params) in PROBES.iter().chain(&HELD_OUT) {
            cell.can_act(*tool, params).unwrap_or_else(|e| panic!("{}: {e}", tool.name()));
        }
        // the held-out actions are not the probes
        assert!(HELD_OUT.iter().all(|h| !PROBES.contains(h)));
    }

    #[test]
    fn an_identified_material_written_out_reads_back_the_same() {
        let mut m = Material::builtin("play_doh").unwrap();
        m.name = "identified".into();
        m.youngs_modulus = 12345.679;
        m.tool_friction = 0.123_456_79;
        let back = Material::from_toml(&material_toml(&m), "x").unwrap();
        assert_eq!(back, m);
    }
}
