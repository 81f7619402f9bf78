//! The knife and the circle cutter (`{x, y}`), and clearing a cut's scraps.
use super::*;

/// Where a cut went, and so which of the dough is the piece and which the scraps ([`SimCell::clear_scraps`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CutMark {
    /// The knife's plane across world x at `x`: the piece is beyond it (x larger, away from the robot's base: the
    /// side the knife's planner measures, [`robocook_core`]'s world frame has the base at the origin).
    Knife {
        /// The blade's plane, world x, m.
        x: f32,
    },
    /// The circle cutter's ring: the piece is inside it.
    Ring {
        /// The ring's centre, world x and y, m.
        centre: [f32; 2],
        /// Its inner radius, m.
        radius: f32,
    },
}

impl CutMark {
    /// Whether `p` is a scrap of this cut (not the piece).
    pub fn is_scrap(&self, p: &Vector3<f32>) -> bool {
        match *self {
            CutMark::Knife { x } => p.x < x,
            CutMark::Ring { centre, radius } => (p.x - centre[0]).hypot(p.y - centre[1]) > radius,
        }
    }
}

/// The blade of a cutting tool (the knife, the circle cutter), of the pusher's plate or of a spatula (`None` for
/// others) as the dough sees it, the tool at `world_from_tool` ([`robocook_core::tool::KNIFE_BLADE`],
/// [`robocook_core::tool::CIRCLE_CUTTER_WALL`]), on a grid of spacing `dx`: it parts the dough half a cell under its
/// edge, leaving a gap of `kerf`; a spatula's carries the dough on its top.
pub(crate) fn blade_of(tool: ToolKind, world_from_tool: &Isometry3<f32>, dx: f32, kerf: f32) -> Option<Blade> {
    let axis = |v: Vector3<f32>| world_from_tool.rotation * v;
    let at = |z: f32| (world_from_tool * nalgebra::Point3::new(0.0, 0.0, z)).coords;
    // a flat blade of the box `b`: its plane across tool y, its edge the box's bottom (the tip)
    let flat = |b: robocook_core::tool::BladeBox| {
        let [half_length, _, half_height] = b.half_extents;
        let shape = BladeShape::Flat { normal: axis(Vector3::y()), along: axis(Vector3::x()), half_length };
        (b.centre_z + half_height, 2.0 * half_height, shape)
    };
    let blade = |edge, up, height, shape, half_kerf| Blade {
        edge,
        up,
        height,
        shape,
        half_kerf,
        below: 0.5 * dx,
        one_sided: false,
        velocity: Vector3::zeros(),
        angular_velocity: Vector3::zeros(),
        friction: 0.0,
    };
    if let Some(s) = spatula_blade(tool) {
        // flat across tool z, its edge the leading edge, reaching back to the stem; what it reaches goes on top
        let middle = s.z_top_m + s.half_thickness_m;
        let edge = (world_from_tool * nalgebra::Point3::new(s.leading_x_m(), 0.0, middle)).coords;
        let shape =
            BladeShape::Flat { normal: axis(-Vector3::z()), along: axis(Vector3::y()), half_length: 0.5 * s.side_m };
        let half_kerf = s.half_thickness_m + 0.25 * dx;
        return Some(Blade {
            one_sided: true,
            friction: crate::rigid::SPATULA_FRICTION,
            ..blade(edge, axis(-Vector3::x()), s.side_m, shape, half_kerf)
        });
    }
    let ((edge_z, height, shape), half_kerf) = match tool {
        ToolKind::CutterPlanar => (flat(robocook_core::tool::KNIFE_BLADE), 0.5 * kerf),
        ToolKind::CutterCircular => {
            let w = robocook_core::tool::CIRCLE_CUTTER_WALL;
            let ring = BladeShape::Ring { radius: 0.5 * (w.inner_radius + w.outer_radius) };
            ((w.z1, w.z1 - w.z0, ring), 0.5 * kerf)
        }
        // not to cut: its plate is thinner than a cell, and a plate the grid alone holds lets the dough it pushes
        // through (measured: at 4 mm cells the dough ended behind it); as a blade, no particle crosses, and none
        // comes nearer its plane than the plate's own half thickness
        ToolKind::Pusher => (flat(robocook_core::tool::PUSHER_PLATE), PUSHER_HALF_THICKNESS_M),
        _ => return None,
    };
    Some(blade(at(edge_z), axis(-Vector3::z()), height, shape, half_kerf))
}

impl SimCell {
    /// The held knife's or circle cutter's action `{x, y}` (fetch it first). The knife: its blade across world x at
    /// the dough's centre + x, its middle at the centre's y + y. The circle cutter: centred on the dough's centre +
    /// (x, y). Either comes straight down through the dough until its edge is `cut.edge_clearance_m` over the
    /// table, and lifts. The dough feels the tool's mesh as every tool's, and the blade itself as a [`Blade`]: the
    /// dough on its two sides no longer moves as one (a 2 mm blade would slip between the nodes of a 4 mm grid), and
    /// it leaves a kerf of `cut.kerf_m`. 15 keyframes: 8 down, 7 up.
    pub fn cut(&mut self, params: &[f32], each: impl FnMut(&RigidCell, &Mpm)) -> Result<ActionRecord, SimError> {
        let cfg = self.config;
        let (tool, centre, _) =
            self.ready_for("cut", &[ToolCategory::Planar], "the knife or the circle cutter", params)?;
        // the knife's blade (tool x) along world y, its thin side (tool y) along world x; the ring looks the same
        // turned
        let yaw = match tool {
            ToolKind::CutterPlanar => std::f32::consts::FRAC_PI_2,
            ToolKind::CutterCircular => 0.0,
            _ => return Err(SimError::NotSimulated { tool }),
        };
        let at = [centre.x + params[0], centre.y + params[1]];
        let record = self.plunge(tool, params, at, cfg.cut.edge_clearance_m, yaw, each)?;
        self.last_cut = Some(match tool {
            ToolKind::CutterPlanar => CutMark::Knife { x: at[0] },
            _ => CutMark::Ring { centre: at, radius: robocook_core::tool::CIRCLE_CUTTER_WALL.inner_radius },
        });
        Ok(record)
    }

    /// Where the last cut went, if its scraps are still on the table.
    pub fn last_cut(&self) -> Option<CutMark> {
        self.last_cut
    }

    /// Clears away the scraps of the last cut ([`CutMark`]): the dough on the knife's near side, or outside the
    /// circle cutter's ring, and any crumb not joined to the piece. In the real cell a person does this between the
    /// robot's stages (the real dumpling's cloud after the knife holds the cut piece alone:
    /// `assets/robocook-real/dumpling/001_cutter_planar`).
    /// The piece is left as it lies. Refused: no cut since the last clearing, or nothing left of the dough. Returns
    /// how many particles went.
    pub fn clear_scraps(&mut self) -> Result<usize, SimError> {
        let Some(cut) = self.last_cut else {
            return Err(SimError::NothingCut);
        };
        // the scraps beyond the cut, and the crumbs the blade threw about (what is not joined to the piece)
        let link = 1.5 * self.dough.particle_volume().cbrt();
        let dough = self.dough.dough_positions();
        let kept: Vec<usize> = (0..dough.len()).filter(|&i| !cut.is_scrap(&dough[i])).collect();
        let points: Vec<Vector3<f32>> = kept.iter().map(|&i| dough[i]).collect();
        let mut gone = vec![true; dough.len()];
        for (&i, on_piece) in kept.iter().zip(robocook_graph::components::largest_piece(&points, link)) {
            gone[i] = !on_piece;
        }
        let mut gone = gone.into_iter();
        let removed = self.dough.remove_dough(|_| gone.next().unwrap_or(false))?;
        self.last_cut = None;
        Ok(removed)
    }
}
