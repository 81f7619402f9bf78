//! The dumpling mold closed, pressed and opened with the hook, and the ball of filling.
use super::*;

/// The diameters of filling ball [`SimCell::add_filling`] takes, m.
pub const FILLING_DIAMETER_M: std::ops::RangeInclusive<f32> = 0.01..=0.04;

impl SimCell {
    /// The held hook's precoded action (fetch it first; no parameters): the reference's "hook the mold handle, close
    /// the mold, press the handle, open the mold". The mold must be on the table ([`RigidCell::place_mold`]) and
    /// open. The hook comes down onto the handle, catches it ([`RigidCell::hook_mold`]), turns the lid half a turn
    /// about the hinge onto the base (the handle along its arc at `motion.press_speed`), holds it closed for
    /// `mold.press_s` (the rims press the skin's edge), opens it again twice as fast, lets go and lifts. The dough
    /// feels both halves throughout. 15 keyframes: 8 closing, 1 pressed, 6 opening.
    pub fn close_mold(&mut self, mut each: impl FnMut(&RigidCell, &Mpm)) -> Result<ActionRecord, SimError> {
        let cfg = self.config;
        match self.rigid.held() {
            Some(ToolKind::Hook) => {}
            Some(held) => return Err(SimError::WrongTool { doing: "hook", held, wants: "the hook" }),
            None => return Err(SimError::NoToolHeld { doing: "hook", wants: "the hook" }),
        }
        self.can_act(ToolKind::Hook, &[])?;
        // the tool frame, pointing down, its hooked end along world x, with its grip point at `grip`
        let down = Self::tool_with_tip_at(ToolKind::Hook, Vector3::zeros(), 0.0).rotation;
        let at = |grip: nalgebra::Point3<f32>| {
            let g = down * Vector3::from(crate::rigid::HOOK_GRIP_IN_TOOL);
            Isometry3::from_parts(Translation3::from(grip.coords - g), down)
        };
        let handle = RigidCell::handle_at(0.0);
        let above = |p: nalgebra::Point3<f32>, dz: f32| p + Vector3::new(0.0, 0.0, dz);
        self.travel(&at(above(handle, cfg.motion.safe_height_m)), cfg.motion.travel_speed, false, |_, _| ())?;
        let mut substeps = self.travel(&at(handle), cfg.motion.press_speed, true, &mut each)?;
        self.rigid.hook_mold()?;
        let mut keyframes = Vec::with_capacity(KEYFRAMES);
        let pi = std::f32::consts::PI;
        // along the handle's arc in steps of 3 degrees, keyframes evenly among them
        let mut turn =
            |cell: &mut Self, from: f32, to: f32, speed: f32, frames: usize, keyframes: &mut Vec<Keyframe>| {
                let steps = ((to - from).abs() / 3f32.to_radians()).ceil() as usize;
                let mut n = 0;
                for k in 1..=steps {
                    let a = from + (to - from) * k as f32 / steps as f32;
                    n += cell.travel(&at(RigidCell::handle_at(a)), speed, true, &mut each)?;
                    if k * frames / steps > (k - 1) * frames / steps {
                        keyframes.push(cell.keyframe());
                    }
                }
                Ok::<usize, SimError>(n)
            };
        substeps += turn(self, 0.0, pi, cfg.motion.press_speed, KEYFRAMES.div_ceil(2), &mut keyframes)?;
        substeps += self.hold(cfg.mold.press_s, cfg.motion.rest_speed, |_, _| ())?;
        keyframes.push(self.keyframe());
        substeps += turn(self, pi, 0.0, 2.0 * cfg.motion.press_speed, KEYFRAMES / 2 - 1, &mut keyframes)?;
        self.rigid.unhook_mold();
        substeps += self.settle(cfg.motion.settle_substeps);
        self.travel(&at(above(handle, cfg.motion.safe_height_m)), cfg.motion.travel_speed, false, |_, _| ())?;
        debug_assert_eq!(keyframes.len(), KEYFRAMES);
        Ok(ActionRecord { tool: ToolKind::Hook, params: Vec::new(), keyframes, substeps })
    }

    /// Drops a ball of the dumpling's filling (`material`, e.g. the shipped `filling`) of `diameter` (m) with its
    /// centre over (x, y), its bottom `mold.filling_drop_m` over whatever is there (the table, the mold, the dough:
    /// the highest particle or mold point within its radius), and lets it come to rest ([`Mpm::add_filling`]).
    /// Refused (nothing changes): a diameter outside [`FILLING_DIAMETER_M`], a ball outside the grid, another
    /// filling material there already. Returns the substeps of the settling.
    pub fn add_filling(&mut self, xy: [f32; 2], diameter: f32, material: Material) -> Result<usize, SimError> {
        let cfg = self.config;
        if !FILLING_DIAMETER_M.contains(&diameter) {
            return Err(SimError::BadInput {
                what: "filling",
                reason: format!(
                    "a diameter of {diameter} m: {} to {} m",
                    FILLING_DIAMETER_M.start(),
                    FILLING_DIAMETER_M.end()
                ),
            });
        }
        let r = diameter / 2.0;
        let under = |p: &Vector3<f32>| (p.x - xy[0]).hypot(p.y - xy[1]) < r;
        let mut floor = self.dough.table.map_or(0.0, |t| t.height);
        floor = self.dough.positions().iter().filter(|p| under(p)).map(|p| p.z).fold(floor, f32::max);
        if let Some(mold) = self.rigid.mold_angle().map(|_| robocook_core::tool::mold_spec()) {
            let c = mold.world_from_mold.translation.vector;
            if (xy[0] - c.x).hypot(xy[1] - c.y) < mold.radius_m + r {
                floor = floor.max(robocook_core::tool::MOLD_FLOOR_M);
            }
        }
        let spacing = self.dough.particle_volume().cbrt();
        let centre = Vector3::new(xy[0], xy[1], floor + cfg.mold.filling_drop_m + r);
        let ball = crate::dough::block(centre.add_scalar(-r), centre.add_scalar(r), spacing, self.seed ^ 0xF111)
            .0
            .into_iter()
            .filter(|p| (p - centre).norm() <= r)
            .collect::<Vec<_>>();
        self.dough.add_filling(ball, material)?;
        // at least a tenth of a second for it to start falling, then until all is at rest, the colliders near it
        // (the mold) as boundaries
        let mut substeps = 0;
        let (q, w) = (self.rigid.configuration(), self.rigid.gripper_width());
        for k in 0..cfg.perturb.settle_substeps {
            if k as f32 * self.dough.params.dt > 0.1
                && self.dough.velocities().iter().all(|v| v.norm() < cfg.motion.rest_speed)
            {
                break;
            }
            self.rigid.move_arm(q, w, self.dough.params.dt)?;
            if !ContactWatch::step(&self.config, &self.rigid, &mut self.dough) {
                self.dough.substep();
            }
            substeps += 1;
        }
        Ok(substeps)
    }
}
