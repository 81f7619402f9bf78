//! Perception parameters: the reference's values as defaults, except three departures that each field's doc
//! states with its measurement; [`PerceptionParams::reference`] restores them.
use crate::PerceptionError;
use crate::consistency::ConsistencyParams;
use crate::poisson::PoissonParams;
use crate::rgbd::ColorThresholds;
use robocook_core::{ToolCategory, ToolKind};

/// Which watertight reconstruction to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Reconstruction {
    /// As the original: the alpha shape (alpha = 0.2) for rollers and presses, Poisson otherwise.
    Auto,
    /// Poisson (depth 6).
    Poisson,
    /// Alpha shape with `alpha_recon_m`.
    Alpha,
}

impl Reconstruction {
    /// The concrete method for a tool (None: no tool in hand).
    pub fn for_tool(self, tool: Option<ToolKind>) -> Reconstruction {
        match self {
            Reconstruction::Auto => match tool.map(|t| t.category()) {
                Some(ToolCategory::Roller | ToolCategory::Press) => Reconstruction::Alpha,
                _ => Reconstruction::Poisson,
            },
            other => other,
        }
    }
}

/// Every parameter of the pipeline. `Default` is the reference's value for each, stated in the field's doc, except
/// `outlier_max_passes`, `second_outlier_pass` and `surface_projection_m`: there the reference's choice pulls the
/// particles away from the dough (measured against the true surface of the Open3D peer's synthetic scene, and still
/// within the original's own run-to-run spread on the real captures; see each field). [`PerceptionParams::reference`]
/// gives the reference's values for those three.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PerceptionParams {
    /// Crop box minimum, world, m. Default: the reference's workspace centre (0.4, -0.1) - 0.1 in x and y, z 0.002.
    pub crop_min: [f32; 3],
    /// Crop box maximum, world, m. Default: centre + 0.1 in x and y, z 0.07.
    pub crop_max: [f32; 3],
    /// Depth readings beyond this are dropped, m. Default 2.0.
    pub max_depth_m: f32,
    /// Dough colour. Default: hue <= 80 degrees.
    pub color: ColorThresholds,
    /// Voxel down-sampling of the dough points, m. Default 0.001.
    pub voxel_m: f32,
    /// Statistical outlier removal: neighbours. Default 50.
    pub outlier_neighbors: usize,
    /// Scale the neighbour count of the first outlier removal to the cloud's density (see
    /// `outlier::density_adapted_neighbors`): the reference's 50 neighbours assume a dense 1 mm cloud. Default true.
    pub outlier_density_adaptive: bool,
    /// The fewest neighbours the density adaptation goes down to. Default 12, chosen on the seven real captures
    /// that have the original's output (8 and 16 each fail one of them by up to 0.0007 m of EMD).
    pub outlier_min_neighbors: usize,
    /// Statistical outlier removal: std ratio of the first pass. Default 1.5.
    pub outlier_std_ratio: f32,
    /// Added to the std ratio after each pass that removed something. Default 0.5.
    pub outlier_std_step: f32,
    /// Most passes of the repeated removal. Default 2. The reference repeats until a pass removes nothing (20 here
    /// bounds it; `reference()`). On a cloud whose density falls off towards its rim the later passes do not remove
    /// outliers but the sparse rim, a band at a time: on the peer's synthetic scene 20 passes took 2,100 points and
    /// the lowest observation from 3.3 to 10.3 mm above the table, 2 passes 820 points and 5.3 mm (Open3D's own
    /// removal, repeated so, erodes it alike: 2,245 points over 13 passes, the lowest from 2.6 to 10.6 mm). The
    /// particles' Chamfer distance to the true surface goes 0.0066 -> 0.0043 m (with the other two defaults below);
    /// on the real captures the distance to the original's output stays within the original's own run-to-run spread
    /// (the real-data test).
    pub outlier_max_passes: usize,
    /// The reference's second outlier pass (its `outlier_neighbors`, `outlier_std_ratio`) over the inside samples,
    /// before the surface. Default false. The samples are uniform in the solid, so the pass finds no outliers; it
    /// takes the skin of the sample set instead (a sample on the surface has half a neighbourhood, a larger mean
    /// distance): 9% of the samples on the synthetic scene, moving their outer layer 0.9 to 1.0 mm inward.
    pub second_outlier_pass: bool,
    /// Frame-consistency rule.
    pub consistency: ConsistencyParams,
    /// Uniform candidates in the dough's box for inside sampling. Default 15000.
    pub volume_samples: usize,
    /// Reconstruction method. Default auto (per tool, as the original).
    pub reconstruction: Reconstruction,
    /// Alpha of the alpha-shape reconstruction, m. Default 0.2.
    pub alpha_recon_m: f32,
    /// Poisson reconstruction. Default depth 6.
    pub poisson: PoissonParams,
    /// Close the unseen bottom for Poisson with the dough's contact patch (see `bottom_band_m`). Default true. The
    /// original's Poisson (Open3D's, screened) anchors the surface at the points; our unscreened solve leaks
    /// through the open bottom and loses the dough's lower part (the synthetic peer scene lost 1.2 cm). The dough
    /// rests on the table, which closes it.
    pub poisson_close_bottom: bool,
    /// The contact patch that closes the bottom: the convex hull, in plan, of the observations within this height
    /// of the lowest, filled at the observations' own spacing on the plane of the lowest (`poisson::contact_patch`).
    /// Default 0.008 m. Earlier the shadows of every observation closed it, the dough's whole plan outline: on a
    /// dough that narrows towards the table (the synthetic ellipsoid) that grew walls straight down from its widest
    /// part. Bands of 2, 4 and 8 mm gave Chamfer distances to the synthetic true surface of 0.0053, 0.0051 and
    /// 0.0050 m (2 mm fill, one outlier pass); the real-data test held with 4 and 8 mm.
    pub bottom_band_m: f32,
    /// Neighbours for the normals Poisson needs. Default 30 (Open3D's KNN default in the original).
    pub normal_neighbors: usize,
    /// Column size of the concavity filter, m. Default 0.001.
    pub concavity_voxel_m: f32,
    /// A sample may lie this far above its column's highest observation, m. Default 0.001 (one voxel).
    pub concavity_tolerance_m: f32,
    /// Alpha of the surface of the samples, m. Default 0.005.
    pub surface_alpha_m: f32,
    /// Grid cells per alpha of the small-alpha shape. Default 4.
    pub surface_cells_per_alpha: f32,
    /// Moves each surface particle along its normal onto the reconstruction's surface (the Poisson field's zero
    /// level), when one lies within this distance. Default 0.006 m; 0 turns it off, as the reference (`reference()`).
    /// The particles lie on the alpha shape of the inside samples, whose outermost samples sit up to a sample
    /// spacing (2.5 mm at 15,000 candidates) inside the surface and whose facets cut chords between them: on the
    /// synthetic scene the particles over the dough's upper half were 2.2 mm inside the true surface on average,
    /// 0.0 mm after. The alpha-shape reconstruction (rollers, presses: a convex hull) has no field and is left as is.
    pub surface_projection_m: f32,
    /// Surface particles. Default 300.
    pub n_particles: usize,
    /// Poisson-disk candidates per particle. Default 5 (Open3D's init factor).
    pub poisson_disk_init_factor: usize,
    /// Fewest dough points the reconstruction is attempted with. Default 50.
    pub min_dough_points: usize,
    /// Seed of every random choice. Default 0.
    pub seed: u64,
}

impl Default for PerceptionParams {
    fn default() -> Self {
        Self {
            crop_min: [0.3, -0.2, 0.002],
            crop_max: [0.5, 0.0, 0.07],
            max_depth_m: 2.0,
            color: ColorThresholds::default(),
            voxel_m: 0.001,
            outlier_neighbors: 50,
            outlier_density_adaptive: true,
            outlier_min_neighbors: 12,
            outlier_std_ratio: 1.5,
            outlier_std_step: 0.5,
            outlier_max_passes: 2,
            second_outlier_pass: false,
            consistency: ConsistencyParams::default(),
            volume_samples: 15000,
            reconstruction: Reconstruction::Auto,
            alpha_recon_m: 0.2,
            poisson: PoissonParams::default(),
            poisson_close_bottom: true,
            bottom_band_m: 0.008,
            normal_neighbors: 30,
            concavity_voxel_m: 0.001,
            concavity_tolerance_m: 0.001,
            surface_alpha_m: 0.005,
            surface_cells_per_alpha: 4.0,
            surface_projection_m: 0.006,
            n_particles: 300,
            poisson_disk_init_factor: 5,
            min_dough_points: 50,
            seed: 0,
        }
    }
}

impl PerceptionParams {
    /// The reference's values where the defaults depart from them: outlier passes until none is removed (at most
    /// 20), the second outlier pass, particles left on the samples' alpha shape. The rest as `default()`.
    pub fn reference() -> Self {
        Self { outlier_max_passes: 20, second_outlier_pass: true, surface_projection_m: 0.0, ..Self::default() }
    }

    /// Checks every range; the pipeline calls this before any work.
    pub fn validate(&self) -> Result<(), PerceptionError> {
        let pos = |name: &'static str, v: f32| {
            if v > 0.0 && v.is_finite() {
                Ok(())
            } else {
                Err(PerceptionError::BadParameter { name, value: v as f64, why: "must be > 0 and finite" })
            }
        };
        pos("voxel_m", self.voxel_m)?;
        pos("alpha_recon_m", self.alpha_recon_m)?;
        pos("surface_alpha_m", self.surface_alpha_m)?;
        pos("concavity_voxel_m", self.concavity_voxel_m)?;
        pos("max_depth_m", self.max_depth_m)?;
        pos("outlier_std_ratio", self.outlier_std_ratio)?;
        pos("consistency.tool_voxel_m", self.consistency.tool_voxel_m)?;
        pos("bottom_band_m", self.bottom_band_m)?;
        if !(self.surface_projection_m >= 0.0 && self.surface_projection_m.is_finite()) {
            return Err(PerceptionError::BadParameter {
                name: "surface_projection_m",
                value: self.surface_projection_m as f64,
                why: "must be >= 0 and finite",
            });
        }
        if self.n_particles == 0 {
            return Err(PerceptionError::BadParameter { name: "n_particles", value: 0.0, why: "must be >= 1" });
        }
        if self.volume_samples < self.n_particles {
            return Err(PerceptionError::BadParameter {
                name: "volume_samples",
                value: self.volume_samples as f64,
                why: "must be >= n_particles",
            });
        }
        if (0..3).any(|a| !(self.crop_min[a] < self.crop_max[a])) {
            return Err(PerceptionError::BadParameter {
                name: "crop_min/crop_max",
                value: self.crop_min[0] as f64,
                why: "min < max on each axis",
            });
        }
        Ok(())
    }

    /// Centres the crop box on `(x, y)` with half size `half_xy_m` in x and y, keeping its z range.
    pub fn with_crop_centre(mut self, x: f32, y: f32, half_xy_m: f32) -> Self {
        self.crop_min[0] = x - half_xy_m;
        self.crop_min[1] = y - half_xy_m;
        self.crop_max[0] = x + half_xy_m;
        self.crop_max[1] = y + half_xy_m;
        self
    }
}
