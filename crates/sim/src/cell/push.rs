//! The pusher (`{x, y}`): the dough pushed along the table.
use super::*;

/// Half the pusher plate's thickness, m.
pub(crate) const PUSHER_HALF_THICKNESS_M: f32 = robocook_core::tool::PUSHER_PLATE.half_extents[1];

/// The shortest push the pusher makes, m.
pub const MIN_PUSH_M: f32 = 0.001;

impl SimCell {
    /// The held pusher's action `{x, y}` (fetch it first): the dough pushed along the table by (x, y). The pusher's
    /// plate (6 cm wide, its face across the way) comes down behind the dough, `push.start_gap_m` short of its
    /// rearmost particle, until its edge is `push.tip_m` above the dough's lowest point, moves (x, y) plus that gap
    /// at the press speed, backs off, and lifts. (The reference's planar tools take {x, y} at the dough's centre; a
    /// push by (x, y) is our reading of the pusher's.) 15 keyframes evenly over the push.
    pub fn push(&mut self, params: &[f32], mut each: impl FnMut(&RigidCell, &Mpm)) -> Result<ActionRecord, SimError> {
        let cfg = self.config;
        let (tool, centre, bottom) = self.ready_for("push", &[ToolCategory::Planar], "the pusher", params)?;
        if tool != ToolKind::Pusher {
            return Err(SimError::WrongTool { doing: "push", held: tool, wants: "the pusher" });
        }
        let way = Vector3::new(params[0], params[1], 0.0);
        let Some(dir) = way.try_normalize(0.5 * MIN_PUSH_M) else {
            return Err(SimError::PushTooShort { length_m: way.norm(), min_m: MIN_PUSH_M });
        };
        // the plate's normal (tool y, world (sin yaw, -cos yaw) once the tool points down) along the way; the plate
        // is the same either side, so the turn nearer the arm's comfortable wrist angle
        let yaw = half_turn_wrapped(dir.x.atan2(-dir.y));
        let back = self.dough.dough_positions().iter().map(|p| (p - centre).dot(&dir)).fold(f32::MAX, f32::min);
        let start = centre + dir * (back - cfg.push.start_gap_m - PUSHER_HALF_THICKNESS_M);
        let top = self.dough.dough_positions().iter().map(|p| p.z).fold(f32::MIN, f32::max);
        let at = |p: Vector3<f32>, tip_z: f32| Self::tool_with_tip_at(tool, Vector3::new(p.x, p.y, tip_z), yaw);
        let low = bottom + cfg.push.tip_m;
        let mut substeps = self.come_down_beside(at, start, (top, low), &mut each)?;
        let end = start + dir * (cfg.push.start_gap_m + way.norm());
        let mut keyframes = Vec::with_capacity(KEYFRAMES);
        for k in 1..=KEYFRAMES {
            let p = start.lerp(&end, k as f32 / KEYFRAMES as f32);
            substeps += self.travel(&at(p, low), cfg.motion.press_speed, true, &mut each)?;
            keyframes.push(self.keyframe());
        }
        let off = end - dir * cfg.push.start_gap_m;
        substeps += self.travel(&at(off, low), cfg.motion.press_speed, true, &mut each)?;
        substeps += self.travel(&at(off, top + cfg.motion.approach_m), cfg.motion.press_speed, true, &mut each)?;
        substeps += self.settle(cfg.motion.settle_substeps);
        self.travel(&at(off, cfg.motion.safe_height_m), cfg.motion.travel_speed, false, |_, _| ())?;
        Ok(ActionRecord { tool, params: params.to_vec(), keyframes, substeps })
    }
}
