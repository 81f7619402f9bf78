//! The grippers (`{r, theta, d}`): the fingers come down open beside the dough, close until the finger frames are `d`
//! apart, and open.
use super::*;

impl SimCell {
    /// The arm held still for `seconds` with its tool, the dough simulated while a collider is near it, and after the
    /// first third of the time until it is at rest (all but a hundredth of its particles slower than `rest_speed`).
    /// Returns the MPM substeps run.
    pub(crate) fn hold(
        &mut self,
        seconds: f32,
        rest_speed: f32,
        mut each: impl FnMut(&RigidCell, &Mpm),
    ) -> Result<usize, SimError> {
        if self.kinematic {
            return Ok(0);
        }
        let dt = self.dough.params.dt;
        let n = (seconds / dt).ceil() as usize;
        let (q, w) = (self.rigid.configuration(), self.rigid.gripper_width());
        let mut substeps = 0;
        for k in 0..n {
            // at rest: all but a hundredth of the particles (a few stray ones ring on) slower than `rest_speed`
            let v = self.dough.velocities();
            if 3 * k > n && v.iter().filter(|v| v.norm() >= rest_speed).count() * 100 < v.len() {
                break;
            }
            self.rigid.move_arm(q, w, dt)?;
            if ContactWatch::step(&self.config, &self.rigid, &mut self.dough) {
                substeps += 1;
            }
            each(&self.rigid, &self.dough);
        }
        self.dough.bodies.clear();
        Ok(substeps)
    }

    /// Opens or closes the held gripper to `width` at `speed` (m/s of width), the arm still, the dough simulated
    /// along whenever a collider is within `motion.contact_margin_m` of it. Returns the MPM substeps run.
    pub(crate) fn squeeze(
        &mut self,
        width: f32,
        speed: f32,
        mut each: impl FnMut(&RigidCell, &Mpm),
    ) -> Result<usize, SimError> {
        let dt = self.motion_dt();
        let w0 = self.rigid.gripper_width();
        let n = (((width - w0).abs() / (speed * dt)).ceil() as usize).max(1);
        let q = self.rigid.configuration();
        let mut substeps = 0;
        for k in 1..=n {
            let w = w0 + (width - w0) * k as f32 / n as f32;
            self.rigid.move_arm(q, w, dt)?;
            if !self.kinematic && ContactWatch::step(&self.config, &self.rigid, &mut self.dough) {
                substeps += 1;
            }
            each(&self.rigid, &self.dough);
        }
        self.dough.bodies.clear();
        Ok(substeps)
    }

    /// A gripper action `{r, theta, d}` with the held gripper (fetch it first), as the reference's planner places it:
    /// the gripper's centre at the dough's centre + r (-sin(theta - pi/4), cos(theta - pi/4)), the fingers closing
    /// along (-sin(theta + pi/4), cos(theta + pi/4)) until the two finger frames are `d` apart, then opening. The
    /// fingers come down open beside the dough until their tips are `grip.tip_m` above its lowest point, close,
    /// open to where they started, and lift. 15 keyframes: 8 while closing, 7 while opening.
    pub fn grip(&mut self, params: &[f32], mut each: impl FnMut(&RigidCell, &Mpm)) -> Result<ActionRecord, SimError> {
        let cfg = self.config;
        let (tool, centre, bottom) = self.ready_for("grip", &[ToolCategory::Gripper], "a gripper", params)?;
        let (r, theta, d) = (params[0], params[1], params[2]);
        let quarter = std::f32::consts::FRAC_PI_4;
        let c = Vector3::new(centre.x - r * (theta - quarter).sin(), centre.y + r * (theta - quarter).cos(), 0.0);
        // the tool's x axis (its fingers' axis) along the closing direction; a symmetric gripper turned by half a
        // turn is the same gripper, so it takes the turn nearer the arm's comfortable wrist angle
        let yaw = theta + 3.0 * quarter;
        let yaw = if tool == ToolKind::GripperAsym { yaw } else { half_turn_wrapped(yaw) };
        let at = |tip_z: f32| Self::tool_with_tip_at(tool, Vector3::new(c.x, c.y, tip_z), yaw);
        // open wide enough to clear the dough along the closing direction (the inner gap is about width + 2.1 cm)
        let axis = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
        let reach = self.dough.dough_positions().iter().map(|p| ((p - c).dot(&axis)).abs()).fold(0.0f32, f32::max);
        let open = (2.0 * (reach + cfg.motion.approach_m) - robocook_core::tool::FINGER_INNER_OFFSET_M)
            .clamp(d, crate::rigid::OPEN_WIDTH_M);
        let top = self.dough.dough_positions().iter().map(|p| p.z).fold(f32::MIN, f32::max);
        self.travel(&at(cfg.motion.safe_height_m), cfg.motion.travel_speed, false, |_, _| ())?;
        self.squeeze(open, cfg.motion.travel_speed, |_, _| ())?;
        self.travel(&at(top + cfg.motion.approach_m), cfg.motion.travel_speed, false, |_, _| ())?;
        // beside the dough, not on it: down and back up at the travel speed's half, the dough simulated along
        let beside = 0.5 * cfg.motion.travel_speed;
        let mut substeps = self.travel(&at(bottom + cfg.grip.tip_m), beside, true, &mut each)?;
        let mut keyframes = Vec::with_capacity(KEYFRAMES);
        // closing and opening at grip.speed
        for (goal, frames) in [(d, KEYFRAMES.div_ceil(2)), (open, KEYFRAMES / 2)] {
            let from = self.rigid.gripper_width();
            for k in 1..=frames {
                let w = from + (goal - from) * k as f32 / frames as f32;
                substeps += self.squeeze(w, cfg.grip.speed, &mut each)?;
                keyframes.push(self.keyframe());
            }
        }
        substeps += self.travel(&at(top + cfg.motion.approach_m), beside, true, &mut each)?;
        substeps += self.settle(cfg.motion.settle_substeps);
        self.travel(&at(cfg.motion.safe_height_m), cfg.motion.travel_speed, false, |_, _| ())?;
        Ok(ActionRecord { tool, params: params.to_vec(), keyframes, substeps })
    }
}
