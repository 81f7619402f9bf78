//! Presses and punches (`{x, y, z(, theta)}`), and the plunge down and up the cutters share.
use super::*;

impl SimCell {
    /// A press or punch action `{x, y, z(, theta)}` with the held tool (fetch it first): over the dough's centre
    /// offset by (x, y), down until the tip is `z` above the dough's lowest point, back up. Parameters out of the
    /// tool's bounds (for the dough as it is now), of the wrong count or not finite are refused before anything
    /// moves.
    pub fn press(&mut self, params: &[f32], each: impl FnMut(&RigidCell, &Mpm)) -> Result<ActionRecord, SimError> {
        let (tool, centre, bottom) =
            self.ready_for("press", &[ToolCategory::Press, ToolCategory::Punch], "a press or a punch", params)?;
        let (x, y, z) = (params[0], params[1], params[2]);
        let theta = params.get(3).copied().unwrap_or(0.0);
        // the rack holds each tool at a yaw of its own; the press keeps the reference's: the tool's x along world x
        let (cx, cy) = (centre.x + x, centre.y + y);
        self.plunge(tool, params, [cx, cy], bottom + z, theta, each)
    }

    /// Straight down over (x, y) until the tool's tip is at `tip_z`, and back up, the tool turned by `yaw`: presses,
    /// punches, the knife and the circle cutter.
    pub(crate) fn plunge(
        &mut self,
        tool: ToolKind,
        params: &[f32],
        [cx, cy]: [f32; 2],
        tip_z: f32,
        yaw: f32,
        mut each: impl FnMut(&RigidCell, &Mpm),
    ) -> Result<ActionRecord, SimError> {
        let cfg = self.config;
        let top = self.dough.dough_positions().iter().map(|p| p.z).fold(f32::MIN, f32::max);
        let at = |tip_z: f32| Self::tool_with_tip_at(tool, Vector3::new(cx, cy, tip_z), yaw);
        self.travel(&at(cfg.motion.safe_height_m), cfg.motion.travel_speed, false, |_, _| ())?;
        self.travel(&at(top + cfg.motion.approach_m), cfg.motion.travel_speed, false, |_, _| ())?;
        // down and up in the dough: keyframes evenly over the way
        let mut keyframes = Vec::with_capacity(KEYFRAMES);
        let mut substeps = 0;
        let legs = [at(tip_z), at(top + cfg.motion.approach_m)];
        let per_leg = [KEYFRAMES.div_ceil(2), KEYFRAMES / 2];
        for (goal, &frames) in legs.iter().zip(&per_leg) {
            let from = self.rigid.fingertip();
            for k in 1..=frames {
                let s = k as f32 / frames as f32;
                let p = from.translation.vector.lerp(&goal.translation.vector, s);
                let waypoint = Isometry3::from_parts(Translation3::from(p), goal.rotation);
                substeps += self.travel(&waypoint, cfg.motion.press_speed, true, &mut each)?;
                keyframes.push(self.keyframe());
            }
        }
        substeps += self.settle(cfg.motion.settle_substeps);
        self.travel(&at(cfg.motion.safe_height_m), cfg.motion.travel_speed, false, |_, _| ())?;
        Ok(ActionRecord { tool, params: params.to_vec(), keyframes, substeps })
    }
}
