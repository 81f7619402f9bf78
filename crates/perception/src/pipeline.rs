//! The whole perception pipeline, stage by stage, timed.
use crate::PerceptionError;
use crate::alpha_shape::{Solid, alpha_shape};
use crate::consistency::tool_touches_dough;
use crate::inside::sample_inside;
use crate::outlier::{remove_outliers_repeated, statistical_inliers};
use crate::params::{PerceptionParams, Reconstruction};
use crate::poisson::poisson_reconstruct;
use crate::rgbd::{crop, depth_to_points, fuse_cropped, segment_by_color};
use crate::surface::poisson_disk_on_mesh;
use crate::tool_removal::{PosedTool, remove_tool_penetration};
use nalgebra::{Isometry3, Point3, Vector3};
use robocook_core::frame::{CameraFrame, CameraView, FrameRef, ViewRef};
use robocook_core::mesh::voxel_downsample;
use robocook_core::tool::{ee_from_tool, tool_spec};
use robocook_core::{PointCloud, ToolCategory, ToolKind};
use std::time::Instant;

/// The tool in hand when a frame was taken.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ToolState {
    /// Which tool.
    pub tool: ToolKind,
    /// `world_from_ee`, the Panda flange.
    pub world_from_ee: Isometry3<f32>,
    /// Gripper opening, m.
    pub gripper_width_m: f32,
}

impl ToolState {
    /// `world_from_tool`.
    pub fn world_from_tool(&self) -> Isometry3<f32> {
        self.world_from_ee * ee_from_tool()
    }

    /// The tool's particles in the world.
    pub fn particles_in_world(&self) -> Vec<Point3<f32>> {
        let t = self.world_from_tool();
        let parts = &tool_spec(self.tool).parts;
        // part by part as `ToolSpec::particles_in_tool` places them, without its list of the tool frame's points
        let mut out = Vec::with_capacity(parts.iter().map(|p| p.particles.len()).sum());
        for part in parts {
            let placed = part.tool_from_part(self.gripper_width_m);
            out.extend(part.particles.iter().map(|p| t * (placed * p)));
        }
        out
    }
}

/// Wall time of one stage.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct StageTiming {
    /// Stage name.
    pub stage: &'static str,
    /// Seconds.
    pub seconds: f64,
    /// Points after the stage.
    pub points_out: usize,
}

/// What perception found.
#[derive(Clone, Debug)]
pub struct Perceived {
    /// The dough's surface particles (`n_particles`, 300 by default), world, m.
    pub particles: Vec<Point3<f32>>,
    /// Their outward unit normals.
    pub normals: Vec<Vector3<f32>>,
    /// The points sampled inside the reconstructed dough that the surface was made from (after the concavity
    /// filter, the tool's removal and the second outlier pass): what the original writes as `dense.npy`, and what
    /// fills a simulated dough's volume.
    pub dense: Vec<Point3<f32>>,
    /// The held tool's particles in the world (empty without a tool).
    pub tool_particles: Vec<Point3<f32>>,
    /// Per-stage wall times, in order.
    pub timings: Vec<StageTiming>,
    /// True when the frame-consistency rule reused the previous particles.
    pub reused_previous: bool,
    /// The reconstruction used.
    pub reconstruction: Reconstruction,
}

impl Perceived {
    /// Total wall time of the stages, s.
    pub fn total_seconds(&self) -> f64 {
        self.timings.iter().map(|t| t.seconds).sum()
    }
}

struct Previous {
    particles: Vec<Point3<f32>>,
    normals: Vec<Vector3<f32>>,
    dense: Vec<Point3<f32>>,
    gripper_width_m: Option<f32>,
}

/// The perception pipeline. Keeps the previous frame's result for the frame-consistency rule.
pub struct Perception {
    params: PerceptionParams,
    previous: Option<Previous>,
    tool_hint: Option<ToolKind>,
}

/// The workspace's points: the input cropped to `crop_min..=crop_max`, non-empty.
struct Cropped(PointCloud);

struct Timer {
    t: Instant,
    out: Vec<StageTiming>,
}

impl Timer {
    fn lap(&mut self, stage: &'static str, points_out: usize) {
        let now = Instant::now();
        self.out.push(StageTiming { stage, seconds: (now - self.t).as_secs_f64(), points_out });
        self.t = now;
    }
}

impl Perception {
    /// A pipeline with checked parameters.
    pub fn new(params: PerceptionParams) -> Result<Self, PerceptionError> {
        params.validate()?;
        Ok(Self { params, previous: None, tool_hint: None })
    }

    /// Its parameters.
    pub fn params(&self) -> &PerceptionParams {
        &self.params
    }

    /// Names the tool acting in the frames to come when its pose is not known (e.g. a recorded capture): it selects
    /// the original's per-tool variants (the reconstruction; no concavity filter for grippers) but no tool volume can
    /// be removed. A posed tool passed to a `perceive_*` call takes precedence.
    pub fn set_tool_hint(&mut self, tool: Option<ToolKind>) {
        self.tool_hint = tool;
    }

    /// Forgets the previous frame (the next frame is perceived from scratch).
    pub fn reset(&mut self) {
        self.previous = None;
    }

    /// Perceives a frame read from disk (robot state from its metadata).
    pub fn perceive_frame(&mut self, frame: &CameraFrame) -> Result<Perceived, PerceptionError> {
        self.perceive_frame_ref(&frame.as_frame_ref())
    }

    /// Perceives a frame whose images are borrowed (e.g. from the IPC cell's shared memory, without a copy).
    pub fn perceive_frame_ref(&mut self, frame: &FrameRef<'_>) -> Result<Perceived, PerceptionError> {
        let tool = frame.robot.as_ref().and_then(|r| {
            r.tool.map(|tool| ToolState { tool, world_from_ee: r.ee_pose, gripper_width_m: r.gripper_width_m })
        });
        self.perceive_view_refs(&frame.views, tool.as_ref())
    }

    /// Perceives from the cameras' depth and colour images.
    pub fn perceive_views(
        &mut self,
        views: &[CameraView],
        tool: Option<&ToolState>,
    ) -> Result<Perceived, PerceptionError> {
        let refs: Vec<ViewRef<'_>> = views.iter().map(CameraView::as_view_ref).collect();
        self.perceive_view_refs(&refs, tool)
    }

    /// [`Self::perceive_views`] over borrowed images.
    pub fn perceive_view_refs(
        &mut self,
        views: &[ViewRef<'_>],
        tool: Option<&ToolState>,
    ) -> Result<Perceived, PerceptionError> {
        let mut timer = Timer { t: Instant::now(), out: Vec::new() };
        let roi = self.views_cropped(views, &mut timer)?;
        self.run(&roi, tool, None, timer)
    }

    /// The cameras' depth images as points in the world, cropped to the workspace (the stages `depth_to_points`
    /// and `fuse_crop`).
    fn views_cropped(&self, views: &[ViewRef<'_>], timer: &mut Timer) -> Result<Cropped, PerceptionError> {
        if views.is_empty() {
            return Err(PerceptionError::EmptyCloud { stage: "input" });
        }
        let mut per_cam = Vec::with_capacity(views.len());
        for v in views {
            per_cam.push((depth_to_points(v, self.params.max_depth_m)?, v.world_from_camera));
        }
        timer.lap("depth_to_points", per_cam.iter().map(|c| c.0.len()).sum());
        self.fuse_cropped(&per_cam, timer)
    }

    /// Perceives from clouds already in each camera's frame with their `world_from_camera` (as the Open3D peer's
    /// input): fusion is timed as a stage.
    pub fn perceive_camera_clouds(
        &mut self,
        clouds: &[(PointCloud, Isometry3<f32>)],
        tool: Option<&ToolState>,
    ) -> Result<Perceived, PerceptionError> {
        self.perceive_camera_clouds_with_tool_mesh(clouds, tool, None)
    }

    /// As [`Self::perceive_camera_clouds`], with an extra tool given as world-frame meshes (a tool outside the
    /// catalogue, e.g. the Open3D peer's cylinder); its volume is removed from the dough too.
    pub fn perceive_camera_clouds_with_tool_mesh(
        &mut self,
        clouds: &[(PointCloud, Isometry3<f32>)],
        tool: Option<&ToolState>,
        extra_tool: Option<&[robocook_core::TriMeshData]>,
    ) -> Result<Perceived, PerceptionError> {
        let mut timer = Timer { t: Instant::now(), out: Vec::new() };
        for (c, _) in clouds {
            check_cloud(c)?;
        }
        let roi = self.fuse_cropped(clouds, &mut timer)?;
        self.run(&roi, tool, extra_tool, timer)
    }

    /// The cameras' points in the world frame, cropped to the workspace (one pass, timed as the stage
    /// `fuse_crop`).
    fn fuse_cropped(
        &self,
        clouds: &[(PointCloud, Isometry3<f32>)],
        timer: &mut Timer,
    ) -> Result<Cropped, PerceptionError> {
        if clouds.iter().all(|(c, _)| c.is_empty()) {
            return Err(PerceptionError::EmptyCloud { stage: "input" });
        }
        let mut first = 0; // the index in the merged cloud, as errors name it
        for (c, _) in clouds {
            if let Some(i) = c.first_non_finite() {
                return Err(PerceptionError::NonFinitePoint { index: first + i });
            }
            first += c.len();
        }
        let p = &self.params;
        let roi = fuse_cropped(clouds, Point3::from(p.crop_min), Point3::from(p.crop_max));
        timer.lap("fuse_crop", roi.len());
        if roi.is_empty() {
            return Err(PerceptionError::EmptyCloud { stage: "crop" });
        }
        Ok(Cropped(roi))
    }

    /// Perceives from one coloured cloud in the world frame (e.g. a merged capture).
    pub fn perceive_cloud(
        &mut self,
        cloud: &PointCloud,
        tool: Option<&ToolState>,
    ) -> Result<Perceived, PerceptionError> {
        check_cloud(cloud)?;
        let mut timer = Timer { t: Instant::now(), out: Vec::new() };
        if cloud.is_empty() {
            return Err(PerceptionError::EmptyCloud { stage: "input" });
        }
        if let Some(index) = cloud.first_non_finite() {
            return Err(PerceptionError::NonFinitePoint { index });
        }
        let p = &self.params;
        let roi = crop(cloud, Point3::from(p.crop_min), Point3::from(p.crop_max));
        timer.lap("crop", roi.len());
        if roi.is_empty() {
            return Err(PerceptionError::EmptyCloud { stage: "crop" });
        }
        self.run(&Cropped(roi), tool, None, timer)
    }

    /// The dough as the cameras see it, before any reconstruction: the frame's points (world, cropped to the
    /// workspace), the dough-coloured ones, voxel down-sampled (the stages `depth_to_points` to `voxel` of the
    /// pipeline, with the same parameters; not the outlier removal). Unlike the particles it is not closed, eroded
    /// or resampled, so it carries the sensor's noise but no reconstruction's bias. Measured on flat discs rendered
    /// by the simulated cameras (3 to 9 mm thick, 7.6 cm across, 3 and 4 mm cells): the median height of these
    /// points over the middle is the true top within 0.2 mm, where the 300 particles' top reads 1.2 to 1.7 mm high,
    /// and they span the disc within 3 mm, where the reference's repeated outlier removal takes about 5 mm off each
    /// side of a thin disc (7.8 to 6.8 cm). Errors as the pipeline's.
    pub fn dough_points(&self, frame: &FrameRef<'_>) -> Result<Vec<Point3<f32>>, PerceptionError> {
        let mut timer = Timer { t: Instant::now(), out: Vec::new() };
        let Cropped(roi) = self.views_cropped(&frame.views, &mut timer)?;
        self.dough_voxels(&roi, &mut timer)
    }

    /// Colour segmentation and voxel down-sampling of the cropped workspace cloud.
    fn dough_voxels(&self, roi: &PointCloud, timer: &mut Timer) -> Result<Vec<Point3<f32>>, PerceptionError> {
        let p = &self.params;
        let dough = segment_by_color(roi, &p.color)?;
        timer.lap("color_seg", dough.len());
        self.need("color_seg", dough.len())?;
        let (vox, _) = voxel_downsample(&dough.points, p.voxel_m);
        timer.lap("voxel", vox.len());
        Ok(vox)
    }

    /// Too few dough points after `stage` to go on is an error.
    fn need(&self, stage: &'static str, found: usize) -> Result<(), PerceptionError> {
        let needed = self.params.min_dough_points;
        if found < needed { Err(PerceptionError::TooFewDoughPoints { stage, found, needed }) } else { Ok(()) }
    }

    /// The pipeline from the cropped workspace cloud on.
    fn run(
        &mut self,
        Cropped(roi): &Cropped,
        tool: Option<&ToolState>,
        extra_tool: Option<&[robocook_core::TriMeshData]>,
        mut timer: Timer,
    ) -> Result<Perceived, PerceptionError> {
        let vox = self.dough_voxels(roi, &mut timer)?;
        let p = &self.params;
        // the cloud's spacing: for the outlier removal's neighbours and the fill of Poisson's closing bottom
        let spacing = crate::outlier::median_spacing(&vox);
        let k_out = if p.outlier_density_adaptive {
            crate::outlier::neighbors_for_spacing(spacing, p.outlier_neighbors, p.voxel_m, p.outlier_min_neighbors)
        } else {
            p.outlier_neighbors
        };
        let acting = tool.map(|t| t.tool).or(self.tool_hint);
        let method = p.reconstruction.for_tool(acting);
        // Poisson's normals come out of the outlier removal's own neighbour search, oriented below
        let (observed, unoriented) = match method {
            Reconstruction::Poisson | Reconstruction::Auto => {
                let (kept, n) = crate::outlier::remove_outliers_repeated_with_normals(
                    &vox,
                    k_out,
                    p.outlier_std_ratio,
                    p.outlier_std_step,
                    p.outlier_max_passes,
                    p.normal_neighbors.max(3),
                );
                (kept, Some(n))
            }
            Reconstruction::Alpha => {
                let kept = remove_outliers_repeated(
                    &vox,
                    k_out,
                    p.outlier_std_ratio,
                    p.outlier_std_step,
                    p.outlier_max_passes,
                );
                (kept, None)
            }
        };
        timer.lap("outlier", observed.len());
        self.need("outlier", observed.len())?;
        let tool_particles = tool.map(|t| t.particles_in_world()).unwrap_or_default();
        if let (Some(t), Some(prev)) = (tool, self.previous.as_ref()) {
            let opening = t.tool.category() == ToolCategory::Gripper
                && prev.gripper_width_m.is_some_and(|w| t.gripper_width_m > w + p.consistency.opening_m);
            let reuse = opening || !tool_touches_dough(&tool_particles, &observed, &p.consistency);
            timer.lap("consistency", observed.len());
            if reuse {
                let out = Perceived {
                    particles: prev.particles.clone(),
                    normals: prev.normals.clone(),
                    dense: prev.dense.clone(),
                    tool_particles,
                    timings: timer.out,
                    reused_previous: true,
                    reconstruction: p.reconstruction.for_tool(Some(t.tool)),
                };
                if let Some(prev) = self.previous.as_mut() {
                    prev.gripper_width_m = Some(t.gripper_width_m);
                }
                return Ok(out);
            }
        }

        let solid: Solid = match method {
            Reconstruction::Poisson | Reconstruction::Auto => {
                // PCA normals of `normal_neighbors` neighbours, oriented away from the centroid (as `pca_normals`)
                let center = robocook_core::point_cloud::centroid(&observed).expect("non-empty");
                let mut normals: Vec<Vector3<f32>> = unoriented
                    .expect("found with the outliers")
                    .iter()
                    .zip(&observed)
                    .map(|(n, q)| robocook_graph::normals::orient_normal(*n, q, &center))
                    .collect();
                timer.lap("normals", observed.len());
                // The cameras never see the bottom and an unscreened Poisson solve leaks through an open side; the
                // dough rests on the table, so its contact patch closes it, facing down (see
                // `PerceptionParams::poisson_close_bottom`).
                let mut oriented = observed.clone();
                if p.poisson_close_bottom {
                    let spacing = spacing.unwrap_or(p.voxel_m).max(p.voxel_m);
                    let patch = crate::poisson::contact_patch(&observed, p.bottom_band_m, spacing);
                    normals.extend(std::iter::repeat_n(-Vector3::z(), patch.len()));
                    oriented.extend(patch);
                }
                let sol = poisson_reconstruct(&oriented, &normals, &p.poisson)?;
                timer.lap("poisson", observed.len());
                Solid::Field(sol.field)
            }
            Reconstruction::Alpha => {
                let (_, solid) = alpha_shape(&observed, p.alpha_recon_m, 4.0)?;
                timer.lap("alpha_recon", observed.len());
                solid
            }
        };
        let (lo, hi) = robocook_core::point_cloud::bounds(&observed).expect("non-empty");
        let mut samples = sample_inside(&solid, lo, hi, p.volume_samples, p.seed);
        timer.lap("inside_sample", samples.len());
        let gripper = acting.is_some_and(|t| t.category() == ToolCategory::Gripper);
        if !gripper {
            samples =
                crate::concavity::concavity_filter(&samples, &observed, p.concavity_voxel_m, p.concavity_tolerance_m);
            timer.lap("concavity", samples.len());
        }
        let mut posed_tools = Vec::new();
        if let Some(t) = tool {
            posed_tools.push(PosedTool::new(tool_spec(t.tool), &t.world_from_tool(), t.gripper_width_m));
        }
        if let Some(meshes) = extra_tool {
            posed_tools.push(PosedTool::from_world_meshes(meshes.to_vec()));
        }
        for posed in &posed_tools {
            samples = remove_tool_penetration(&samples, posed);
        }
        if !posed_tools.is_empty() {
            timer.lap("tool_remove", samples.len());
        }
        if samples.len() < p.n_particles {
            return Err(PerceptionError::TooFewDoughPoints {
                stage: "tool_remove",
                found: samples.len(),
                needed: p.n_particles,
            });
        }
        if p.second_outlier_pass {
            let keep = statistical_inliers(&samples, p.outlier_neighbors, p.outlier_std_ratio);
            samples = samples.iter().zip(&keep).filter(|(_, k)| **k).map(|(s, _)| *s).collect();
            timer.lap("outlier2", samples.len());
        }

        let (particles, normals) = match alpha_shape(&samples, p.surface_alpha_m, p.surface_cells_per_alpha) {
            Ok((mesh, _)) if !mesh.indices.is_empty() => {
                let s = poisson_disk_on_mesh(&mesh, p.n_particles, p.poisson_disk_init_factor, p.seed);
                s.into_iter().unzip()
            }
            _ => (Vec::new(), Vec::new()),
        };
        let (particles, normals) = if particles.len() == p.n_particles {
            (particles, normals)
        } else {
            // fallback as the original: farthest-point sampling of the interior samples, normals by PCA
            let idx = robocook_graph::fps::farthest_point_sampling(&samples, p.n_particles, 0)
                .map_err(|e| PerceptionError::Reconstruction { method: "surface", reason: e.to_string() })?;
            let pts: Vec<Point3<f32>> = idx.into_iter().map(|i| samples[i]).collect();
            let c = robocook_core::point_cloud::centroid(&pts).expect("non-empty");
            let n = crate::normals::pca_normals(&pts, 10, &c);
            (pts, n)
        };
        // onto the reconstruction's own surface from the samples' hull, which lies inside it
        let particles = match &solid {
            Solid::Field(field) if p.surface_projection_m > 0.0 => {
                crate::surface::project_onto_zero_level(&particles, &normals, field, p.surface_projection_m)
            }
            _ => particles,
        };
        // The surface's alpha shape rounds the dough's concave edges with a radius of alpha, which can reach into
        // a tool pressed into the dough by up to alpha: such particles are moved onto the tool's surface.
        let particles: Vec<Point3<f32>> =
            particles.into_iter().map(|q| posed_tools.iter().find_map(|t| t.push_out(&q)).unwrap_or(q)).collect();
        timer.lap("surface", particles.len());
        self.previous = Some(Previous {
            particles: particles.clone(),
            normals: normals.clone(),
            dense: samples.clone(),
            gripper_width_m: tool.map(|t| t.gripper_width_m),
        });
        Ok(Perceived {
            particles,
            normals,
            dense: samples,
            tool_particles,
            timings: timer.out,
            reused_previous: false,
            reconstruction: method,
        })
    }
}

fn check_cloud(c: &PointCloud) -> Result<(), PerceptionError> {
    if let Some(cols) = &c.colors
        && cols.len() != c.len()
    {
        return Err(PerceptionError::LengthMismatch { what: "colors", got: cols.len(), points: c.len() });
    }
    Ok(()) // non-finite points are caught before the crop, which would drop them silently
}
