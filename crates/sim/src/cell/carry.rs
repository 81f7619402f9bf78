//! The spatulas (`{x, y}`): the dough lifted, carried and set down a peel's way.
use super::*;

impl SimCell {
    /// The held spatula's action `{x, y}` (fetch it first): the dough lifted off the table, carried by (x, y) and set
    /// down; the large spatula, as the reference's, carries the filling instead when there is one (its blade lifts
    /// whatever it reaches on the way, as a real one). The blade, level, comes down on the dough's far side from the
    /// robot (`push.start_gap_m` short of it) to `carry.clearance_m` over the table and slides under it towards
    /// the robot's base until its leading edge is `carry.scoop_beyond_m` past the far side (or, for a dough longer than the
    /// blade, until the stem is `carry.stem_clearance_m` from the near side); lifts `carry.lift_m`; carries the dough
    /// by (x, y) at `carry.speed`; comes down until its leading edge is `carry.set_down_edge_m` over the table (over the
    /// open mold: its rims) and sets the piece down. The dough it sets down a peel's way: the level blade pulls back
    /// out from under it along its plane at `motion.travel_speed`, and the dough comes down flat (the leading edge is
    /// carried `carry.peel_drag_m` past the piece's goal). The filling it lets roll off a turner's way: the blade tilts its leading edge
    /// down by `carry.set_down_tilt_deg` about that edge (its friction, [`crate::rigid::SPATULA_FRICTION`], is below the
    /// tilt's tangent), then pulls out along its plane. It then backs off and lifts. Refused for a dough the blade
    /// would hold less than three quarters of. (The reference's spatulas take {x, y} at the dough's centre and carry to
    /// the mold; a carry by (x, y) is our reading for the cell.) 15 keyframes: 5 sliding under, 2 lifting, 3 carrying,
    /// 1 coming down, 3 pulling out (or tilting), 1 when the piece has come off.
    pub fn carry(&mut self, params: &[f32], mut each: impl FnMut(&RigidCell, &Mpm)) -> Result<ActionRecord, SimError> {
        let cfg = self.config;
        let (tool, _, _) = self.ready_for("carry", &[ToolCategory::Planar], "a spatula", params)?;
        let Some(blade) = spatula_blade(tool) else {
            return Err(SimError::WrongTool { doing: "carry", held: tool, wants: "a spatula" });
        };
        // what it carries: the reference's large spatula the filling, when there is one; else the dough
        let start = self.dough.filling_start();
        let x = self.dough.positions();
        let carries_filling = tool == ToolKind::SpatulaLarge && start < x.len();
        let piece = if carries_filling { &x[start..] } else { &x[..start] };
        let centre = piece.iter().sum::<Vector3<f32>>() / piece.len().max(1) as f32;
        let piece_top = piece.iter().map(|p| p.z).fold(f32::MIN, f32::max);
        let way = Vector3::new(params[0], params[1], 0.0);
        // the blade slides under towards the robot's base, its stem on the far side: from the near side the stem
        // would stand a blade's length behind the dough, near the base, where the arm cannot reach down
        let dir = Vector3::new(-centre.x, -centre.y, 0.0).try_normalize(1e-6).unwrap_or(-Vector3::x());
        // the blade's forward (tool x, world (cos yaw, sin yaw) once the tool points down) along `dir`
        let yaw = dir.y.atan2(dir.x);
        let along = |p: &Vector3<f32>| (p - centre).dot(&dir);
        let back = piece.iter().map(along).fold(f32::MAX, f32::min);
        let front = piece.iter().map(along).fold(f32::MIN, f32::max);
        let length = front - back;
        let lead = blade.leading_x_m();
        // how far the leading edge slides from push.start_gap_m short of the near side
        let room = lead - robocook_core::tool::SPATULA_STEM_RADIUS_M - cfg.carry.stem_clearance_m;
        let slide = (length + cfg.carry.scoop_beyond_m).min(room) + cfg.push.start_gap_m;
        if room < 0.75 * length {
            let reason = format!(
                "the dough is {:.1} cm long along the carry: {}'s {:.0} cm blade would hold under three quarters of it",
                100.0 * length,
                tool.name(),
                100.0 * blade.side_m
            );
            return Err(SimError::BadInput { what: "carry", reason });
        }
        // the dough has lain at rest on the table: its stress relaxes before the blade lifts it (Mpm::relax)
        self.dough.relax();
        let table = self.dough.table.map_or(0.0, |t| t.height);
        let top = piece_top;
        // the tool frame with the leading edge's middle over `edge` (x, y) and the blade's underside at `tip_z`
        let at = |edge: Vector3<f32>, tip_z: f32| {
            let tip = edge - dir * lead;
            Self::tool_with_tip_at(tool, Vector3::new(tip.x, tip.y, tip_z), yaw)
        };
        let start = centre + dir * (back - cfg.push.start_gap_m);
        let low = table + cfg.carry.clearance_m;
        let mut substeps = self.come_down_beside(at, start, (top, low), &mut each)?;
        let mut keyframes = Vec::with_capacity(KEYFRAMES);
        // straight legs of the leading edge: (to, tip z, speed, keyframes)
        let under = start + dir * slide;
        // the edge is carried beyond where the piece's centre goes by how far setting it down drags it back: off the
        // tilted blade the filling slides down until it rests across the edge, its centre within a few mm of it, and
        // pulling out drags the part still on the blade back by about a cm (measured at 6 mm cells, carries of 4 cm
        // three ways); peeled, by `carry.peel_drag_m` (its doc says where the dough lands)
        let end = centre + way + dir * if carries_filling { cfg.carry.pull_out_drag_m } else { cfg.carry.peel_drag_m };
        let lifted = low + cfg.carry.lift_m;
        // over the open mold the edge comes down onto its rims, not the table
        let perp = Vector3::z().cross(&dir);
        let over_mold = self.rigid.mold_angle().is_some_and(|_| {
            let mold = robocook_core::tool::mold_spec();
            let c = mold.world_from_mold.translation.vector;
            (-5..=5).any(|k| {
                let q = end + perp * (0.1 * k as f32 * blade.side_m);
                (q.x - c.x).hypot(q.y - c.y) < mold.radius_m
            })
        });
        let floor = if over_mold { table.max(robocook_core::tool::MOLD_RIM_M) } else { table };
        let set = floor + cfg.carry.set_down_edge_m - blade.half_thickness_m;
        let legs = [
            (start, under, low, low, cfg.motion.press_speed, 5),
            (under, under, low, lifted, cfg.motion.press_speed, 2),
            (under, end, lifted, lifted, cfg.carry.speed, 3),
            (end, end, lifted, set, cfg.motion.press_speed, 1),
        ];
        for (from, to, z0, z1, speed, frames) in legs {
            for k in 1..=frames {
                let s = k as f32 / frames as f32;
                substeps += self.travel(&at(from.lerp(&to, s), z0 + (z1 - z0) * s), speed, true, &mut each)?;
                keyframes.push(self.keyframe());
            }
        }
        let level = self.rigid.tool_pose(tool);
        if carries_filling {
            // the tilt, about the leading edge, in steps of at most 3 degrees (straight legs between them stay near
            // the arc), the edge kept where it is
            let edge = (level * nalgebra::Point3::new(lead, 0.0, blade.z_top_m + 2.0 * blade.half_thickness_m)).coords;
            let tilt_axis = nalgebra::Unit::new_normalize(Vector3::z().cross(&dir));
            let tilted = |a: f32| {
                let r = nalgebra::UnitQuaternion::from_axis_angle(&tilt_axis, a);
                let t = edge + r * (level.translation.vector - edge);
                Isometry3::from_parts(Translation3::from(t), r * level.rotation)
            };
            let (tilt_frames, steps) = (3, (cfg.carry.set_down_tilt_rad() / 3f32.to_radians()).ceil() as usize);
            for k in 1..=steps {
                substeps += self.travel(
                    &tilted(cfg.carry.set_down_tilt_rad() * k as f32 / steps as f32),
                    cfg.motion.press_speed,
                    true,
                    &mut each,
                )?;
                if (k * tilt_frames).is_multiple_of(steps)
                    || (k * tilt_frames) / steps > ((k - 1) * tilt_frames) / steps
                {
                    keyframes.push(self.keyframe());
                }
            }
            // held tilted while the dough slides off and comes to rest
            substeps += self.hold(cfg.carry.slide_off_s, cfg.carry.slid_off_speed, &mut each)?;
            keyframes.push(self.keyframe());
            // out from under what still lies on it, quickly along its own plane (slowly, or straight up, it dragged
            // that part along by about a cm), then up, and level in the air
            let off = tilted(cfg.carry.set_down_tilt_rad());
            let forward = off.rotation * Vector3::x();
            let out = Isometry3::from_parts(
                Translation3::from(off.translation.vector - forward * cfg.carry.pull_out_m),
                off.rotation,
            );
            substeps += self.travel(&out, cfg.motion.travel_speed, true, &mut each)?;
            let back_off = lift(&out, cfg.motion.approach_m);
            substeps += self.travel(&back_off, cfg.motion.press_speed, true, &mut each)?;
        } else {
            // a peel's way: the level blade pulls out from under the dough along its own plane, backwards, at
            // `motion.travel_speed`, and the dough comes down onto what is under it as it was on the blade (slid off a
            // tilted blade, a rolled skin crumpled into three layers as its front met the mold)
            let pull = blade.side_m + cfg.carry.peel_beyond_m;
            for k in 1..=3 {
                let t = level.translation.vector - dir * (pull * k as f32 / 3.0);
                substeps += self.travel(
                    &Isometry3::from_parts(Translation3::from(t), level.rotation),
                    cfg.motion.travel_speed,
                    true,
                    &mut each,
                )?;
                keyframes.push(self.keyframe());
            }
            let fall = (cfg.carry.peel_fall_s / self.dough.params.dt).ceil() as usize;
            substeps += self.settle_after(fall, 2 * fall + cfg.motion.settle_substeps);
            keyframes.push(self.keyframe());
            let out = self.rigid.tool_pose(tool);
            substeps += self.travel(&lift(&out, cfg.motion.approach_m), cfg.motion.press_speed, true, &mut each)?;
        }
        substeps += self.settle(cfg.motion.settle_substeps);
        let up = [cfg.motion.safe_height_m, 0.09, 0.06]
            .map(|z| at(end - dir * cfg.push.start_gap_m, z.max(top + cfg.motion.approach_m)));
        // levelled on the way up (raised tilted, the wrist ran out of reach over the mold's side of the dough)
        if let Some(up) = up.iter().find(|p| self.reachable(p)) {
            self.travel(up, cfg.motion.travel_speed, false, |_, _| ())?;
        }
        debug_assert_eq!(keyframes.len(), KEYFRAMES);
        Ok(ActionRecord { tool, params: params.to_vec(), keyframes, substeps })
    }
}
