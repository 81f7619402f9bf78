//! The tasks `robocook run` drives, each in one module with its configuration: [`letter`] (a letter from the real
//! initial dough, its recorded actions replayed) and [`dumpling`] (the paper's nine tool stages with the precoded
//! planners, and its success check). A task says how its cell is laid out, how its dough is perceived, which planner
//! plans it and how its outcome is judged; [`crate::drive`] runs the closed loop for all of them.
pub mod dumpling;
pub mod letter;

use std::fmt;

/// The simulated dough and cell every task's cell is made with (`--material`, `--dx`, `--seed`, `--cell-config`).
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct SimScene {
    /// The dough's material: a shipped name (dough, play_doh, air_dry_clay, model_foam) or a TOML file.
    #[arg(long, default_value = "dough")]
    pub material: String,
    /// MPM grid spacing, m [default: 0.004; the dumpling's is its settings' `[scene] dx_m`, 0.003].
    #[arg(long)]
    pub dx: Option<f32>,
    /// Seed of everything drawn at random: the particles, the camera noise, a perturbation, the surface sampling.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// How the cell carries its actions out: a TOML file of the keys `crates/sim/cells/default.toml` lists (speeds,
    /// clearances, the spatulas' set-down); any key left out keeps its default, an unknown one is refused.
    #[arg(long, value_name = "FILE")]
    pub cell_config: Option<std::path::PathBuf>,
}

impl Default for SimScene {
    fn default() -> Self {
        Self { material: "dough".into(), dx: None, seed: 0, cell_config: None }
    }
}

/// The MPM grid spacing of a cell when `--dx` does not say (the dumpling's settings have their own), m.
pub const DEFAULT_DX_M: f32 = 0.004;

impl SimScene {
    /// The grid spacing: `--dx`, else [`DEFAULT_DX_M`].
    pub fn dx(&self) -> f32 {
        self.dx.unwrap_or(DEFAULT_DX_M)
    }

    /// The cell's configuration: `--cell-config`'s file, else the defaults.
    pub fn cell_config(&self) -> Result<robocook_sim::cell::CellConfig, robocook_sim::SimError> {
        robocook_sim::cell::CellConfig::load_or_default(self.cell_config.as_deref())
    }
}

/// A run that went to its end but whose task check failed (the dumpling's success check): `robocook` exits with
/// [`TaskCheckFailed::EXIT_CODE`], apart from an error's 1, so that a script can tell a finished run from a broken one.
#[derive(Debug)]
pub struct TaskCheckFailed(pub &'static str);

impl TaskCheckFailed {
    /// The exit status of a finished run whose check failed.
    pub const EXIT_CODE: u8 = 2;
}

impl fmt::Display for TaskCheckFailed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.0)
    }
}

impl std::error::Error for TaskCheckFailed {}
