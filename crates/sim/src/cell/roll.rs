//! The rollers (`{x, y, z, theta}`): down over the dough, then 0.12 m along `theta`, turning freely.
use super::*;

/// A roller's radius and a point of its axis in the tool frame: its mesh is a cylinder along the tool's x, its lowest
/// point (the tip, along the tool's z) one radius from the axis.
pub(crate) fn roller_axis(tool: ToolKind) -> (f32, nalgebra::Point3<f32>) {
    let spec = tool_spec(tool);
    let ys = spec.parts.iter().flat_map(|p| p.mesh.vertices.iter().map(|v| v.y));
    let (lo, hi) = ys.fold((f32::MAX, f32::MIN), |(lo, hi), y| (lo.min(y), hi.max(y)));
    let radius = 0.5 * (hi - lo);
    (radius, nalgebra::Point3::new(0.0, 0.5 * (lo + hi), spec.tip_z_m - radius))
}

impl SimCell {
    /// A roller action `{x, y, z, theta}` with the held roller (fetch it first), as the reference parameterises
    /// it: the roller comes down over the dough's centre offset by (x, y) until its lowest point is `z` above the
    /// dough's lowest point (the first part presses), then rolls `roll.distance_m` along the direction `theta`
    /// (from world x towards y) at that height, its axis across the way, turning freely on its handle (the surface
    /// under it does not slide: it spins at speed / radius), and lifts. 15 keyframes, shared between the press and
    /// the roll in proportion to their lengths (at least one each).
    pub fn roll(&mut self, params: &[f32], mut each: impl FnMut(&RigidCell, &Mpm)) -> Result<ActionRecord, SimError> {
        let cfg = self.config;
        let (tool, centre, bottom) = self.ready_for("roll", &[ToolCategory::Roller], "a roller", params)?;
        let (x, y, z, theta) = (params[0], params[1], params[2], params[3]);
        let way = Vector3::new(theta.cos(), theta.sin(), 0.0);
        // the roller's axis is the tool's x: across the way (either way round: the spin follows the way)
        let yaw = half_turn_wrapped(theta + std::f32::consts::FRAC_PI_2);
        let (radius, axis_point) = roller_axis(tool);
        let top = self.dough.dough_positions().iter().map(|p| p.z).fold(f32::MIN, f32::max);
        let start = Vector3::new(centre.x + x, centre.y + y, 0.0);
        let at = |p: Vector3<f32>, tip_z: f32| Self::tool_with_tip_at(tool, Vector3::new(p.x, p.y, tip_z), yaw);
        self.travel(&at(start, cfg.motion.safe_height_m), cfg.motion.travel_speed, false, |_, _| ())?;
        self.travel(&at(start, top + cfg.motion.approach_m), cfg.motion.travel_speed, false, |_, _| ())?;
        let target = bottom + z;
        let press = (top + cfg.motion.approach_m - target).max(0.0);
        let press_frames =
            ((KEYFRAMES as f32 * press / (press + cfg.roll.distance_m)).round() as usize).clamp(1, KEYFRAMES - 1);
        let mut keyframes = Vec::with_capacity(KEYFRAMES);
        let mut substeps = 0;
        for k in 1..=press_frames {
            let tip = top + cfg.motion.approach_m - press * k as f32 / press_frames as f32;
            substeps += self.travel(&at(start, tip), cfg.motion.press_speed, true, &mut each)?;
            keyframes.push(self.keyframe());
        }
        // rolling without slipping along `way`: the spin about the axis is speed / radius about z x way
        let spin = Vector3::z().cross(&way) * (cfg.motion.press_speed / radius);
        self.rigid.spin_held(Some((axis_point, spin)));
        let roll_frames = KEYFRAMES - press_frames;
        let mut rolled = Ok(());
        for k in 1..=roll_frames {
            let p = start + way * (cfg.roll.distance_m * k as f32 / roll_frames as f32);
            match self.travel(&at(p, target), cfg.motion.press_speed, true, &mut each) {
                Ok(n) => substeps += n,
                Err(e) => {
                    rolled = Err(e);
                    break;
                }
            }
            keyframes.push(self.keyframe());
        }
        self.rigid.spin_held(None);
        rolled?;
        let end = start + way * cfg.roll.distance_m;
        substeps += self.travel(&at(end, top + cfg.motion.approach_m), cfg.motion.press_speed, true, &mut each)?;
        substeps += self.settle(cfg.motion.settle_substeps);
        self.travel(&at(end, cfg.motion.safe_height_m), cfg.motion.travel_speed, false, |_, _| ())?;
        Ok(ActionRecord { tool, params: params.to_vec(), keyframes, substeps })
    }
}
