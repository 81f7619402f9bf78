//! MLS-MPM (Hu et al. 2018, "A moving least squares material point method") for the dough, as PlasticineLab runs it:
//! quadratic B-splines, APIC affine velocities, fixed-corotated elasticity, von Mises plasticity as a return mapping
//! on the logarithm of the singular values, grid-node contact with the table and the rigid bodies.
//!
//! A substep is four passes, each parallel and each deterministic whatever the thread count:
//! 1. particles: deformation update, plasticity, stress, and each particle's momentum and affine matrix;
//! 2. particle to grid: the grid is cut into slabs of `SLAB` planes along x, contiguous in memory. A particle writes
//!    only to the three planes from its base cell, so slabs two apart never touch the same nodes: the even slabs are
//!    scattered in parallel, then the odd ones, each as its own `&mut` chunk of the grid (no atomics, no locks), each
//!    slab's particles in index order, so every node sums the same contributions in the same order on any number of
//!    threads;
//! 3. grid: momentum to velocity, gravity, the table, the bodies, the walls, over the box the particles occupy only;
//! 4. grid to particle: new velocities, affine matrices and positions.
use crate::boundary::{RigidBoundary, Table};
use crate::error::SimError;
use crate::material::Material;
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

fn bad(what: &'static str, reason: impl Into<String>) -> SimError {
    SimError::BadInput { what, reason: reason.into() }
}

/// The background grid: nodes at `origin + dx * (i, j, k)`, `size` nodes per axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    /// Position of node (0, 0, 0), m.
    pub origin: Vector3<f32>,
    /// Node spacing, m.
    pub dx: f32,
    /// Nodes per axis.
    pub size: [usize; 3],
}

impl Grid {
    /// A grid of spacing `dx` whose interior (all but the `WALL` cells on each side) covers the box `lo..hi`.
    pub fn covering(lo: Vector3<f32>, hi: Vector3<f32>, dx: f32) -> Result<Self, SimError> {
        if !(dx > 0.0) || !dx.is_finite() || !(0..3).all(|a| lo[a].is_finite() && hi[a].is_finite() && hi[a] > lo[a]) {
            return Err(bad("grid", format!("need dx > 0 and a box with lo < hi, got dx {dx}, {lo:?} .. {hi:?}")));
        }
        let margin = WALL as f32 * dx;
        let size = std::array::from_fn(|a| ((hi[a] - lo[a] + 2.0 * margin) / dx).ceil() as usize + 1);
        Ok(Self { origin: lo.add_scalar(-margin), dx, size })
    }

    /// Refuses (as `what`) the first of `positions` outside [`Grid::particle_bounds`] (a NaN is outside too).
    pub fn check_inside(&self, what: &'static str, positions: &[Vector3<f32>]) -> Result<(), SimError> {
        let (lo, hi) = self.particle_bounds();
        match positions.iter().position(|p| !(0..3).all(|a| p[a] >= lo[a] && p[a] <= hi[a])) {
            Some(i) => Err(bad(
                what,
                format!("particle {i} at {:?} is outside the grid's usable box {lo:?} .. {hi:?}", positions[i]),
            )),
            None => Ok(()),
        }
    }

    /// The lowest and highest positions a particle may take: its 3x3x3 stencil stays inside the grid.
    pub fn particle_bounds(&self) -> (Vector3<f32>, Vector3<f32>) {
        let lo = self.origin.add_scalar(self.dx);
        let hi = Vector3::from_fn(|a, _| self.origin[a] + (self.size[a] as f32 - 3.0) * self.dx);
        (lo, hi)
    }

    fn nodes(&self) -> usize {
        self.size.iter().product()
    }
}

/// Cells next to each face of the grid where the walls act (inflow removed), as PlasticineLab's `bound`.
pub const WALL: usize = 3;

/// Particles per task of the first pass (a multiple of every SVD lane count).
const CHUNK: usize = 256;

/// Planes of the grid per slab of the particle-to-grid pass (at least 3: a particle writes three planes).
const SLAB: usize = 4;

/// The cell's mass scaling ([`MpmParams::mass_scale`]). The tools move the dough at a few cm/s, where its inertia is
/// negligible beside its yield stress (the inertial stress rho v^2 is ~3 Pa against 1500), so the standard
/// quasi-static device of explicit solvers applies: more inertia, the same weight, a 4x longer stable substep.
/// Measured on a rod pinch at 4 mm cells (`examples/bench_actions.rs`, `DUMP`): the final particles lie 0.29 mm
/// (mean; 1.1 mm at most) from the same pinch without scaling, a Chamfer distance of 0.57 mm between the two, well
/// under a cell and the ~5 mm between two perceptions of one surface; 32 and 64 gave 0.76 and 1.12 mm and saved
/// little more (the settling after an action takes the same substeps whatever the scale).
pub const QUASI_STATIC_MASS_SCALE: f32 = 16.0;

/// Solver settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MpmParams {
    /// Substep, s.
    pub dt: f32,
    /// Gravity, m/s^2.
    pub gravity: Vector3<f32>,
    /// PlasticineLab's contact softness, per metre: a node at distance `d` outside a body feels it with weight
    /// `min(exp(-d softness), 1)`, and only where that exceeds 0.1.
    pub contact_softness: f32,
    /// Mass scaling for quasi-static work: the dough's inertia is this many times its mass, and gravity acts on it
    /// as on the true mass (its weight, and so the stress it bears at rest, do not change). The stable substep grows
    /// with its square root. 1 is plain dynamics. See [`MpmParams::for_grid`].
    pub mass_scale: f32,
}

impl MpmParams {
    /// Gravity down, PlasticineLab's contact band (its softness 666 on a grid of 64 cells per unit, scaled to
    /// `dx`), [`QUASI_STATIC_MASS_SCALE`], and `dt` from [`MpmParams::stable_dt`].
    pub fn for_grid(material: &Material, dx: f32) -> Self {
        let mass_scale = QUASI_STATIC_MASS_SCALE;
        Self {
            dt: Self::stable_dt(material, dx, mass_scale),
            gravity: Vector3::new(0.0, 0.0, -9.81),
            contact_softness: 666.0 / (64.0 * dx),
            mass_scale,
        }
    }

    /// A substep the elastic waves cannot outrun: 0.3 dx over the P-wave speed (in the dough of `mass_scale`
    /// times its density).
    pub fn stable_dt(material: &Material, dx: f32, mass_scale: f32) -> f32 {
        let (mu, lam) = material.lame();
        0.3 * dx / ((lam + 2.0 * mu) / (material.density * mass_scale)).sqrt()
    }
}

/// A thin blade cutting the dough (the knife): where it is, the dough on its two sides exchanges no momentum through
/// the grid (a particle scatters to and gathers from only the nodes on its own side, its weights renormalised: the
/// compatible particle-in-cell transfer of Hu et al. 2018, the MLS-MPM paper, for cutting), and no particle comes
/// nearer its plane than `half_kerf`. A particle takes the side it is on when the blade first reaches it and keeps
/// it while the blade is there, so none crosses over. The blade's own mesh acts as a body besides
/// ([`Mpm::bodies`]); this is what a blade thinner than a cell cannot do through the nodes alone.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Blade {
    /// The middle of the cutting edge (of a ring: the centre of its circle), m.
    pub edge: Vector3<f32>,
    /// Unit direction from the edge up the blade.
    pub up: Vector3<f32>,
    /// The blade's height over its edge, m.
    pub height: f32,
    /// Its shape across.
    pub shape: BladeShape,
    /// Half the gap it leaves, m.
    pub half_kerf: f32,
    /// How far under its edge it already parts the dough, m (so that the last layer of particles over the table,
    /// which the edge stops short of, is cut too).
    pub below: f32,
    /// Whether every particle it reaches less than twice `half_kerf` under its plane takes the side its normal points to,
    /// not the side it is on: a spatula's blade sliding along the table lifts the bottom layer it reaches onto its
    /// top.
    pub one_sided: bool,
    /// Its velocity at `edge`, m/s, and its angular velocity, rad/s: a particle held off it moves with it along
    /// its normal.
    pub velocity: Vector3<f32>,
    /// Angular velocity, rad/s.
    pub angular_velocity: Vector3<f32>,
    /// Coulomb friction of the dough held off it (0: it slides along, as along the knife and the pusher).
    pub friction: f32,
}

/// The shape of a [`Blade`] across its height.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BladeShape {
    /// A flat blade (the knife): its plane's unit normal, the unit direction along its edge, half the edge's length.
    Flat {
        /// Unit normal of the plane.
        normal: Vector3<f32>,
        /// Unit direction along the edge.
        along: Vector3<f32>,
        /// Half the edge's length, m.
        half_length: f32,
    },
    /// A ring about the `up` axis through `edge` (the circle cutter's wall), of this radius, m.
    Ring {
        /// Radius of the wall's middle, m.
        radius: f32,
    },
}

impl Blade {
    /// The blade's velocity at `p`.
    #[inline]
    pub fn velocity_at(&self, p: &Vector3<f32>) -> Vector3<f32> {
        self.velocity + self.angular_velocity.cross(&(p - self.edge))
    }

    /// The side of the blade `p` is on (+1 along its normal: a flat blade's normal, a ring's outside; -1 the other
    /// side) where the blade is: over its edge (less `below`), under its top, within a flat blade's length, within
    /// `reach` of it; 0 elsewhere. Also the signed distance to its middle surface and the normal there.
    #[inline]
    fn side(&self, p: &Vector3<f32>, reach: f32) -> (i8, f32, Vector3<f32>) {
        let r = p - self.edge;
        let h = r.dot(&self.up);
        let (d, n, within) = match self.shape {
            BladeShape::Flat { normal, along, half_length } => {
                (r.dot(&normal), normal, r.dot(&along).abs() <= half_length)
            }
            BladeShape::Ring { radius } => {
                let radial = r - self.up * h;
                let rho = radial.norm();
                let n = if rho > 1e-9 { radial / rho } else { Vector3::x() };
                (rho - radius, n, true)
            }
        };
        let here = within && d.abs() <= reach && h >= -self.below && h <= self.height;
        (
            if !here {
                0
            } else if d >= 0.0 {
                1
            } else {
                -1
            },
            d,
            n,
        )
    }
}

/// How far from a blade the particles and nodes take sides, in cells (a particle reaches 1.5 cells).
const BLADE_REACH_CELLS: f32 = 2.0;

/// The dough: particles, the grid they move on, and what they touch.
pub struct Mpm {
    grid: Grid,
    /// Solver settings.
    pub params: MpmParams,
    material: Material,
    x: Vec<Vector3<f32>>,
    v: Vec<Vector3<f32>>,
    c: Vec<Matrix3<f32>>,
    f: Vec<Matrix3<f32>>,
    p_vol: f32,
    p_mass: f32,
    /// A second material (the dumpling's filling) and where its particles start: they follow the dough's in every
    /// per-particle array ([`Mpm::add_filling`]).
    filling: Option<(Material, usize)>,
    /// The table, if any.
    pub table: Option<Table>,
    /// The rigid bodies the dough touches (tools, fingers, mold), moved by their velocities each substep.
    pub bodies: Vec<RigidBoundary>,
    /// A blade cutting the dough, if any (set before a substep, like the bodies).
    pub blade: Option<Blade>,
    /// Each particle's side of the blade (0: none), kept from substep to substep while the blade is there.
    side: Vec<i8>,
    scratch: Scratch,
    time: f64,
}

/// Buffers reused by every substep.
#[derive(Default)]
struct Scratch {
    /// Per grid node: momentum (then velocity) and mass.
    nodes: Vec<[f32; 4]>,
    /// Per particle: base cell, momentum, and the affine matrix of its grid contribution.
    base: Vec<[u32; 3]>,
    momentum: Vec<Vector3<f32>>,
    affine: Vec<Matrix3<f32>>,
    /// Particles grouped by slab (index order within a slab) and where each slab's group starts.
    order: Vec<u32>,
    slab_start: Vec<u32>,
    /// The box of base cells of the last scatter (inclusive): only the nodes up to two cells beyond it are current;
    /// the rest of `nodes` may hold earlier substeps' values, never read.
    last_box: ([u32; 3], [u32; 3]),
}

impl Mpm {
    /// Dough particles at `positions`, at rest and undeformed, each of volume `particle_volume` (m^3).
    pub fn new(
        grid: Grid,
        params: MpmParams,
        material: Material,
        positions: Vec<Vector3<f32>>,
        particle_volume: f32,
    ) -> Result<Self, SimError> {
        material.validate()?;
        if positions.is_empty() {
            return Err(bad("particles", "no particles"));
        }
        if !(particle_volume > 0.0) || !particle_volume.is_finite() {
            return Err(bad("particle volume", format!("must be > 0, got {particle_volume}")));
        }
        let finite_dt = params.dt > 0.0 && params.dt.is_finite();
        let scale_ok = params.mass_scale >= 1.0 && params.mass_scale.is_finite();
        if !finite_dt || !params.gravity.iter().all(|g| g.is_finite()) || !scale_ok {
            return Err(bad(
                "parameters",
                format!("need a finite dt > 0, finite gravity and a finite mass scale >= 1, got {params:?}"),
            ));
        }
        if grid.size.iter().any(|&s| s < 2 * WALL + 2) || grid.nodes() > u32::MAX as usize {
            return Err(bad("grid", format!("each axis needs at least {} nodes, got {:?}", 2 * WALL + 2, grid.size)));
        }
        grid.check_inside("particles", &positions)?;
        let n = positions.len();
        let p_mass = material.density * particle_volume;
        Ok(Self {
            grid,
            params,
            material,
            v: vec![Vector3::zeros(); n],
            c: vec![Matrix3::zeros(); n],
            f: vec![Matrix3::identity(); n],
            x: positions,
            p_vol: particle_volume,
            p_mass,
            filling: None,
            table: None,
            bodies: Vec::new(),
            blade: None,
            side: Vec::new(),
            scratch: Scratch::default(),
            time: 0.0,
        })
    }

    /// Particle positions, m.
    pub fn positions(&self) -> &[Vector3<f32>] {
        &self.x
    }

    /// Particle velocities, m/s.
    pub fn velocities(&self) -> &[Vector3<f32>] {
        &self.v
    }

    /// Deformation gradients.
    pub fn deformation(&self) -> &[Matrix3<f32>] {
        &self.f
    }

    /// Mass of each particle, kg.
    pub fn particle_mass(&self) -> f32 {
        self.p_mass
    }

    /// The dough's and the filling's constants, indexed by whether a particle is the filling's: shear modulus,
    /// Lame's first parameter, yield strain and inertia (the mass times [`MpmParams::mass_scale`]: what the grid
    /// carries).
    fn constants(&self) -> [(f32, f32, f32, f32); 2] {
        let of = |m: &Material| {
            let (mu, lam) = m.lame();
            (mu, lam, m.yield_stress / (2.0 * mu), m.density * self.p_vol * self.params.mass_scale)
        };
        let dough = of(&self.material);
        [dough, self.filling.as_ref().map_or(dough, |(m, _)| of(m))]
    }

    /// The dough's particles' positions (the filling's left out).
    pub fn dough_positions(&self) -> &[Vector3<f32>] {
        &self.x[..self.filling_start()]
    }

    /// Where the filling's particles start (all the dough's before): the particle count without a filling.
    pub fn filling_start(&self) -> usize {
        self.filling.as_ref().map_or(self.x.len(), |(_, start)| *start)
    }

    /// The filling's material, if there is a filling.
    pub fn filling_material(&self) -> Option<&Material> {
        self.filling.as_ref().map(|(m, _)| m)
    }

    /// Adds particles of a second material, the dumpling's filling, at `positions`, at rest and undeformed, each of
    /// the dough particles' volume; more filling of the same material joins it. The substep shrinks if the filling
    /// needs a shorter one. Refused (and nothing changes): no particles, one outside the grid's usable box, a
    /// material that does not validate, or a filling of another material there already. Friction with the tools and
    /// the table stays the dough's.
    pub fn add_filling(&mut self, positions: Vec<Vector3<f32>>, material: Material) -> Result<(), SimError> {
        material.validate()?;
        if positions.is_empty() {
            return Err(bad("filling", "no particles"));
        }
        if let Some((m, _)) = &self.filling
            && m.name != material.name
        {
            return Err(bad("filling", format!("there is a filling of {} already, not {}", m.name, material.name)));
        }
        self.grid.check_inside("filling", &positions)?;
        let dx = self.grid.dx;
        self.params.dt = self.params.dt.min(MpmParams::stable_dt(&material, dx, self.params.mass_scale));
        let n = positions.len();
        let start = self.filling_start();
        self.filling = Some((material, start));
        self.x.extend(positions);
        self.v.extend(std::iter::repeat_n(Vector3::zeros(), n));
        self.c.extend(std::iter::repeat_n(Matrix3::zeros(), n));
        self.f.extend(std::iter::repeat_n(Matrix3::identity(), n));
        self.side.clear();
        Ok(())
    }

    /// Replaces the dough by particles at `positions`, at rest and undeformed, each standing for the same volume as
    /// before ([`Mpm::particle_volume`]): a perturbation of the dough between actions (folded, a piece added, a
    /// fresh blob). The filling, if any, goes with the old dough. The bodies and the blade stay as they were. Refused
    /// (and nothing changes): no particles, or one outside the grid's usable box or not finite.
    pub fn reshape(&mut self, positions: Vec<Vector3<f32>>) -> Result<(), SimError> {
        if positions.is_empty() {
            return Err(bad("particles", "no particles"));
        }
        self.grid.check_inside("particles", &positions)?;
        let n = positions.len();
        self.x = positions;
        self.v = vec![Vector3::zeros(); n];
        self.c = vec![Matrix3::zeros(); n];
        self.f = vec![Matrix3::identity(); n];
        self.side.clear();
        self.filling = None;
        Ok(())
    }

    /// Lets the stress of the dough (and the filling) at rest relax: every deformation gradient back to the
    /// identity, every velocity and affine velocity to zero, the particles where they are ([`Mpm::reshape`]'s
    /// undeformed state, the filling kept). The solver's only plasticity is von Mises, which keeps the volumetric
    /// strain, and over many actions `det F` drifts from what the particles' spacing says (after 14 rolls it spread
    /// over 0.83-1.12 across the sheet, 1st to 99th percentile); while the table holds every particle up the drift
    /// stays balanced, but a sheet lifted off it sprang apart into clumps. Real dough is viscoelastic and loses such
    /// stress at rest. Not for a dough that is still being pressed: with `F` reset before each roll, the rolls packed
    /// the sheet's particles ever closer (its volume from their spacing halved over 14 rolls).
    pub fn relax(&mut self) {
        self.v.iter_mut().for_each(|v| *v = Vector3::zeros());
        self.c.iter_mut().for_each(|c| *c = Matrix3::zeros());
        self.f.iter_mut().for_each(|f| *f = Matrix3::identity());
    }

    /// Takes away the dough's particles for which `remove` is true (the filling's stay), the others keeping their
    /// state: the scraps of a cut cleared off the table. `remove` sees each dough particle once, in order. Returns how
    /// many went. Refused (and nothing changes): taking away every dough particle.
    pub fn remove_dough(&mut self, mut remove: impl FnMut(&Vector3<f32>) -> bool) -> Result<usize, SimError> {
        let start = self.filling_start();
        let keep: Vec<bool> = self.x.iter().enumerate().map(|(i, p)| i >= start || !remove(p)).collect();
        let kept_dough = keep[..start].iter().filter(|k| **k).count();
        if kept_dough == 0 {
            return Err(bad("particles", "that would take away all of the dough"));
        }
        let removed = start - kept_dough;
        let mut k = keep.iter();
        self.x.retain(|_| *k.next().unwrap_or(&true));
        let mut k = keep.iter();
        self.v.retain(|_| *k.next().unwrap_or(&true));
        let mut k = keep.iter();
        self.c.retain(|_| *k.next().unwrap_or(&true));
        let mut k = keep.iter();
        self.f.retain(|_| *k.next().unwrap_or(&true));
        self.side.clear();
        if let Some((_, s)) = &mut self.filling {
            *s = kept_dough;
        }
        Ok(removed)
    }

    /// Total mass, kg: no substep creates or destroys a particle, so this changes only by [`Mpm::reshape`],
    /// [`Mpm::add_filling`] and [`Mpm::remove_dough`].
    pub fn total_mass(&self) -> f64 {
        let start = self.filling_start();
        let filling = self.filling.as_ref().map_or(0.0, |(m, _)| (m.density * self.p_vol) as f64);
        self.p_mass as f64 * start as f64 + filling * (self.x.len() - start) as f64
    }

    /// Rest volume each particle stands for, m^3 (its spacing is the cube root).
    pub fn particle_volume(&self) -> f32 {
        self.p_vol
    }

    /// Current volume, m^3: the sum of the particles' rest volumes times `det F`.
    pub fn volume(&self) -> f64 {
        self.f.iter().map(|f| f.determinant() as f64).sum::<f64>() * self.p_vol as f64
    }

    /// The grid.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The material.
    pub fn material(&self) -> &Material {
        &self.material
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The grid's mass after the last substep's particle-to-grid pass, kg, over the nodes that pass wrote, without the
    /// mass scaling (for checks: it equals the particles' mass up to rounding).
    pub fn grid_mass(&self) -> f64 {
        let s = &self.scratch;
        if s.nodes.is_empty() {
            return 0.0;
        }
        let [_, ny, nz] = self.grid.size;
        let (lo, hi) = s.last_box;
        let mut m = 0.0;
        for i in lo[0] as usize..hi[0] as usize + 3 {
            for j in lo[1] as usize..hi[1] as usize + 3 {
                let row = (i * ny + j) * nz;
                m += s.nodes[row + lo[2] as usize..row + hi[2] as usize + 3].iter().map(|n| n[3] as f64).sum::<f64>();
            }
        }
        m / self.params.mass_scale as f64
    }

    /// Advances `n` substeps.
    pub fn run(&mut self, n: usize) {
        for _ in 0..n {
            self.substep();
        }
    }

    /// One substep of `params.dt`.
    pub fn substep(&mut self) {
        self.take_sides();
        let (lo, hi) = self.particles_to_momentum();
        self.particles_to_grid(lo, hi);
        self.grid_update(lo, hi);
        self.grid_to_particles();
        for b in &mut self.bodies {
            b.advance(self.params.dt);
        }
        self.time += self.params.dt as f64;
    }

    /// Each particle's side of the blade: the side it is on where the blade has just reached it, the side it had
    /// while the blade stays, none elsewhere or without a blade.
    fn take_sides(&mut self) {
        let Some(blade) = self.blade else {
            self.side.clear();
            return;
        };
        let reach = BLADE_REACH_CELLS * self.grid.dx;
        self.side.resize(self.x.len(), 0);
        self.side.par_iter_mut().zip(self.x.par_iter()).for_each(|(s, x)| {
            let (now, d, _) = blade.side(x, reach);
            *s = if now == 0 {
                0
            } else if *s != 0 {
                *s
            } else if blade.one_sided && d > -2.0 * blade.half_kerf {
                1
            } else {
                now
            };
        });
    }

    /// Pass 1: each particle's deformation, plasticity and stress; its momentum and affine matrix for the grid.
    /// Returns the box of base cells the particles occupy (inclusive).
    fn particles_to_momentum(&mut self) -> ([u32; 3], [u32; 3]) {
        let n = self.x.len();
        let (consts, start, origin) = (self.constants(), self.filling_start(), self.grid.origin);
        let s = &mut self.scratch;
        s.base.resize(n, [0; 3]);
        s.momentum.resize(n, Vector3::zeros());
        s.affine.resize(n, Matrix3::zeros());
        let (dt, inv_dx) = (self.params.dt, 1.0 / self.grid.dx);
        let stress_scale = -dt * self.p_vol * 4.0 * inv_dx * inv_dx;
        // in chunks: the chunk's deformations first, their SVDs in vectors ([`svd3::svd_many`]), then the rest
        let chunks = (
            self.x.par_chunks(CHUNK),
            self.v.par_chunks(CHUNK),
            self.c.par_chunks(CHUNK),
            self.f.par_chunks_mut(CHUNK),
            s.base.par_chunks_mut(CHUNK),
            s.momentum.par_chunks_mut(CHUNK),
            s.affine.par_chunks_mut(CHUNK),
        );
        // boxes of base cells, (lo, hi) inclusive, and their union
        let empty = ([u32::MAX; 3], [0; 3]);
        let union = |a: ([u32; 3], [u32; 3]), b: ([u32; 3], [u32; 3])| {
            ([0, 1, 2].map(|k| a.0[k].min(b.0[k])), [0, 1, 2].map(|k| a.1[k].max(b.1[k])))
        };
        chunks
            .0
            .zip(chunks.1)
            .zip(chunks.2)
            .zip(chunks.3)
            .zip(chunks.4)
            .zip(chunks.5)
            .zip(chunks.6)
            .enumerate()
            .map(|(chunk, ((((((x, v), c), f), base), mom), aff))| {
                let n = x.len();
                let mut trial = [Matrix3::zeros(); CHUNK];
                for ((t, c), f) in trial.iter_mut().zip(c).zip(f.iter()) {
                    *t = (Matrix3::identity() + c * dt) * *f;
                }
                let mut svds = [(Matrix3::zeros(), Vector3::zeros(), Matrix3::zeros()); CHUNK];
                crate::svd3::svd_many(&trial[..n], &mut svds[..n]);
                for i in 0..n {
                    let g = (x[i] - origin) * inv_dx;
                    // g - 0.5 > 0 inside the usable box ([`Grid::particle_bounds`]): truncation is the floor
                    base[i] = [0, 1, 2].map(|a| (g[a] - 0.5) as u32);
                    let (mu, lam, yield_strain, p_mass) = consts[(chunk * CHUNK + i >= start) as usize];
                    let (new_f, r) = plastic_return(trial[i], &svds[i], yield_strain);
                    f[i] = new_f;
                    let j = new_f.determinant();
                    let tau =
                        (new_f - r) * new_f.transpose() * (2.0 * mu) + Matrix3::identity() * (lam * j * (j - 1.0));
                    aff[i] = tau * stress_scale + c[i] * p_mass;
                    mom[i] = v[i] * p_mass;
                }
                base.iter().fold(empty, |acc, &b| union(acc, (b, b)))
            })
            .reduce(|| empty, union)
    }

    /// Pass 2: scatter to the grid, even slabs then odd slabs, each slab a disjoint chunk of the node array.
    fn particles_to_grid(&mut self, lo: [u32; 3], hi: [u32; 3]) {
        let [_, ny, nz] = self.grid.size;
        let plane = ny * nz;
        let consts = self.constants();
        let masses = [consts[0].3, consts[1].3];
        let start_filling = self.filling_start();
        let s = &mut self.scratch;
        s.nodes.resize(self.grid.nodes(), [0.0; 4]);
        s.last_box = (lo, hi);
        // clear the box the particles can reach (their stencils span base .. base + 2)
        let (y0, y1, z0, z1) = (lo[1] as usize, hi[1] as usize + 3, lo[2] as usize, hi[2] as usize + 3);
        s.nodes[lo[0] as usize * plane..(hi[0] as usize + 3) * plane].par_chunks_mut(plane).for_each(|p| {
            for y in y0..y1 {
                p[y * nz + z0..y * nz + z1].fill([0.0; 4]);
            }
        });
        // group the particles by slab (a stable counting sort: index order within a slab)
        let slabs = self.grid.size[0].div_ceil(SLAB);
        s.slab_start.clear();
        s.slab_start.resize(slabs + 1, 0);
        for b in &s.base {
            s.slab_start[b[0] as usize / SLAB + 1] += 1;
        }
        for i in 0..slabs {
            s.slab_start[i + 1] += s.slab_start[i];
        }
        s.order.resize(self.x.len(), 0);
        let mut fill = s.slab_start.clone();
        for (p, b) in s.base.iter().enumerate() {
            let slab = b[0] as usize / SLAB;
            s.order[fill[slab] as usize] = p as u32;
            fill[slab] += 1;
        }
        let (inv_dx, dx, origin) = (1.0 / self.grid.dx, self.grid.dx, self.grid.origin);
        let (x, order, start) = (&self.x, &s.order, &s.slab_start);
        let (base, momentum, affine) = (&s.base, &s.momentum, &s.affine);
        let (side, blade, grid) = (&self.side, self.blade, self.grid);
        let scatter = |first_plane: usize, slab: usize, chunk: &mut [[f32; 4]]| {
            if slab >= slabs {
                return;
            }
            for &p in &order[start[slab] as usize..start[slab + 1] as usize] {
                let p = p as usize;
                let b = base[p];
                let fx = (x[p] - origin) * inv_dx - Vector3::new(b[0] as f32, b[1] as f32, b[2] as f32);
                let w = weights(&fx);
                // a particle on one side of a blade: the other side's nodes get nothing
                let sided = match (side.get(p).copied().unwrap_or(0), blade) {
                    (s, Some(blade)) if s != 0 => Some(compatible(&grid, &blade, s, b, &w)),
                    _ => None,
                };
                let (mv, aff) = (momentum[p], affine[p]);
                let p_mass = masses[(p >= start_filling) as usize];
                // mv + aff (node - x): the part at the base node, then steps of aff's columns per node along each axis
                let at_base = mv - aff * fx * dx;
                let step = [aff.column(0) * dx, aff.column(1) * dx, aff.column(2) * dx];
                let mut mi = at_base;
                for i in 0..3 {
                    let row = (b[0] as usize + i - first_plane) * plane;
                    let mut mj = mi;
                    for j in 0..3 {
                        let col = row + (b[1] as usize + j) * nz + b[2] as usize;
                        let wij = w[i][0] * w[j][1];
                        let mut m = mj;
                        for k in 0..3 {
                            let weight = match &sided {
                                Some(c) => c[i][j][k],
                                None => wij * w[k][2],
                            };
                            // momentum and mass as one 4-vector
                            let m4 = [m.x, m.y, m.z, p_mass];
                            for (n, m) in chunk[col + k].iter_mut().zip(m4) {
                                *n += m * weight;
                            }
                            m += step[2];
                        }
                        mj += step[1];
                    }
                    mi += step[0];
                }
            }
        };
        let span = 2 * SLAB * plane;
        s.nodes.par_chunks_mut(span).enumerate().for_each(|(c, chunk)| scatter(2 * c * SLAB, 2 * c, chunk));
        s.nodes[SLAB * plane..]
            .par_chunks_mut(span)
            .enumerate()
            .for_each(|(c, chunk)| scatter((2 * c + 1) * SLAB, 2 * c + 1, chunk));
    }

    /// Pass 3: node velocities, gravity and the boundaries, over the nodes the particles reached.
    fn grid_update(&mut self, lo: [u32; 3], hi: [u32; 3]) {
        let g = self.grid;
        let [nx, ny, nz] = g.size;
        let plane = ny * nz;
        let (dt, softness) = (self.params.dt, self.params.contact_softness);
        // the weight of the true mass on the scaled inertia
        let gravity = self.params.gravity / self.params.mass_scale;
        // a body acts on nodes closer than the distance where its contact weight falls to 0.1
        let band = std::f32::consts::LN_10 / softness;
        let shallow = 0.5 * self.grid.dx;
        let bodies: Vec<(&RigidBoundary, Vector3<f32>, Vector3<f32>, f32)> = self
            .bodies
            .iter()
            .map(|b| {
                let (blo, bhi) = b.bounds(band);
                (b, blo, bhi, b.friction.unwrap_or(self.material.tool_friction))
            })
            .collect();
        let table = self.table.map(|t| {
            let plane = if t.holds_plane { 0.5 * self.grid.dx } else { 0.0 };
            (t.height + plane, t.friction.unwrap_or(self.material.table_friction))
        });
        // a one-sided blade carries the dough on its top as the table does: the nodes within a cell over it take no
        // velocity into it, relative to it, and rub along it with its friction
        let (reach, dx) = (BLADE_REACH_CELLS * g.dx, g.dx);
        let carrier = self.blade.filter(|b| b.one_sided);
        let (y0, y1, z0, z1) = (lo[1] as usize, hi[1] as usize + 3, lo[2] as usize, hi[2] as usize + 3);
        let x0 = lo[0] as usize;
        self.scratch.nodes[x0 * plane..(hi[0] as usize + 3) * plane].par_chunks_mut(plane).enumerate().for_each(
            |(pi, p)| {
                let i = x0 + pi;
                for j in y0..y1 {
                    for k in z0..z1 {
                        let node = &mut p[j * nz + k];
                        if node[3] <= 0.0 {
                            continue;
                        }
                        let mut vg = Vector3::new(node[0], node[1], node[2]) / node[3] + gravity * dt;
                        let pos = g.origin + Vector3::new(i as f32, j as f32, k as f32) * g.dx;
                        for &(b, blo, bhi, friction) in &bodies {
                            if (0..3).all(|a| pos[a] >= blo[a] && pos[a] <= bhi[a]) {
                                vg = body_contact(b, pos, vg, softness, friction, shallow);
                            }
                        }
                        // under the table (and, holding its plane, the nodes on it: Table::holds_plane)
                        if let Some((height, friction)) = table
                            && pos.z < height
                            && vg.z < 0.0
                        {
                            vg = coulomb_floor(vg, friction);
                        }
                        if let Some(b) = &carrier
                            && let (1, d, n) = b.side(&pos, reach)
                            && d < dx
                        {
                            vg = coulomb_plane(vg, b.velocity_at(&pos), n, b.friction);
                        }
                        walls(&mut vg, [i, j, k], [nx, ny, nz]);
                        node[..3].copy_from_slice(vg.as_slice());
                    }
                }
            },
        );
    }

    /// Pass 4: velocities, affine matrices and positions from the grid.
    fn grid_to_particles(&mut self) {
        let g = self.grid;
        let [_, ny, nz] = g.size;
        let plane = ny * nz;
        let (dt, inv_dx) = (self.params.dt, 1.0 / g.dx);
        let (lo, hi) = g.particle_bounds();
        let (nodes, base) = (&self.scratch.nodes, &self.scratch.base);
        let (blade, side) = (self.blade, &self.side);
        // no particle goes under the table: its nodes hold it, but a particle half a cell under the lowest free
        // node feels held nodes only and stays there (pressed and rolled, a sheet's bottom quarter sank 2 mm into
        // the table at 4 mm cells, out of the cameras' sight, and the sheet would not spread)
        let floor = self.table.map_or(f32::MIN, |t| t.height);
        let sides = side.par_iter().copied().chain(rayon::iter::repeat_n(0i8, self.x.len() - side.len()));
        self.x
            .par_iter_mut()
            .zip(self.v.par_iter_mut())
            .zip(self.c.par_iter_mut())
            .zip(base.par_iter())
            .zip(sides)
            .for_each(|((((x, v), c), b), s)| {
                let fx = (*x - g.origin) * inv_dx - Vector3::new(b[0] as f32, b[1] as f32, b[2] as f32);
                let w = weights(&fx);
                let sided = blade.filter(|_| s != 0).map(|blade| (blade, compatible(&g, &blade, s, *b, &w)));
                // nv = sum w v_node; the affine sum w v_node (node - x)^T as sum w v_node (i, j, k)^T - nv fx^T,
                // the first part summed per plane, row and node
                let mut nv = Vector3::zeros();
                // the columns of sum w v_node (i, j, k)^T
                let mut by_node = [Vector3::zeros(); 3];
                for i in 0..3 {
                    let (mut plane_sum, mut plane_j, mut plane_k) =
                        (Vector3::zeros(), Vector3::zeros(), Vector3::zeros());
                    for j in 0..3 {
                        let col = (b[0] as usize + i) * plane + (b[1] as usize + j) * nz + b[2] as usize;
                        let wij = w[i][0] * w[j][1];
                        let wv = |k: usize| {
                            let n = &nodes[col + k];
                            let weight = match &sided {
                                Some((_, c)) => c[i][j][k],
                                None => wij * w[k][2],
                            };
                            Vector3::new(n[0], n[1], n[2]) * weight
                        };
                        let (w0, w1, w2) = (wv(0), wv(1), wv(2));
                        let row = w0 + w1 + w2;
                        plane_sum += row;
                        plane_j += row * j as f32;
                        plane_k += w1 + w2 * 2.0;
                    }
                    nv += plane_sum;
                    by_node[0] += plane_sum * i as f32;
                    by_node[1] += plane_j;
                    by_node[2] += plane_k;
                }
                let by_node = Matrix3::from_columns(&by_node);
                // by a blade the particle sees part of its stencil only, where the affine estimate with the
                // renormalised weights is unstable (the dough cut at 8 mm cells flew apart); with none at all (plain
                // PIC) F stops following the particles' motion and a skin carried on a spatula flows apart under the
                // stress it froze. So the velocity gradient there sums the full stencil's weights over the nodes it
                // sees, each node's velocity relative to the particle's (a node it does not see counts as moving
                // with it): bounded by the velocities' spread, and the full estimate wherever every node is seen.
                let nc = match &sided {
                    None => (by_node - nv * fx.transpose()) * (4.0 * inv_dx),
                    Some((_, seen)) => {
                        let mut grad = Matrix3::zeros();
                        for i in 0..3 {
                            for j in 0..3 {
                                let col = (b[0] as usize + i) * plane + (b[1] as usize + j) * nz + b[2] as usize;
                                for k in 0..3 {
                                    if seen[i][j][k] > 0.0 {
                                        let n = &nodes[col + k];
                                        let rel = Vector3::new(n[0], n[1], n[2]) - nv;
                                        let offset = Vector3::new(i as f32, j as f32, k as f32) - fx;
                                        grad += rel * offset.transpose() * (w[i][0] * w[j][1] * w[k][2]);
                                    }
                                }
                            }
                        }
                        grad * (4.0 * inv_dx)
                    }
                };
                *v = nv;
                *c = nc;
                let mut nx = *x + nv * dt;
                if let Some((blade, _)) = &sided {
                    // never nearer the plane than half the kerf, on its own side, and not moving into it relative
                    // to the blade (what it holds off rubs along it with its friction)
                    let (_, d, n) = blade.side(&nx, f32::INFINITY);
                    let (d, n) = (d * s as f32, n * s as f32);
                    if d < blade.half_kerf {
                        nx += n * (blade.half_kerf - d);
                        let vb = blade.velocity_at(&nx);
                        let rel = *v - vb;
                        let vn = rel.dot(&n);
                        if vn < 0.0 {
                            let mut vt = rel - n * vn;
                            let t = vt.norm();
                            if blade.friction > 0.0 && t > 1e-30 {
                                vt *= (t + blade.friction * vn).max(0.0) / t;
                            }
                            *v = vb + vt;
                        }
                    }
                }
                if nx.z < floor {
                    nx.z = floor;
                    v.z = v.z.max(0.0);
                }
                *x = nx.zip_zip_map(&lo, &hi, |p, l, h| p.clamp(l, h));
            });
    }
}

/// The weights of a particle on side `s` of `blade` with base cell `b` and per-axis weights `w`, each node's weight
/// kept only where the node is not on the blade's other side, renormalised to sum to one (all as they were when the
/// particle's own side has no node at all).
#[inline]
fn compatible(grid: &Grid, blade: &Blade, s: i8, b: [u32; 3], w: &[[f32; 3]; 3]) -> [[[f32; 3]; 3]; 3] {
    let reach = BLADE_REACH_CELLS * grid.dx;
    let mut out = [[[0.0f32; 3]; 3]; 3];
    let mut total = 0.0;
    for i in 0..3 {
        for j in 0..3 {
            for k in 0..3 {
                let node = [b[0] as usize + i, b[1] as usize + j, b[2] as usize + k];
                let pos = grid.origin + Vector3::new(node[0] as f32, node[1] as f32, node[2] as f32) * grid.dx;
                let (ns, _, _) = blade.side(&pos, reach);
                let weight = w[i][0] * w[j][1] * w[k][2];
                if ns == 0 || ns == s {
                    out[i][j][k] = weight;
                    total += weight;
                }
            }
        }
    }
    if total <= 1e-6 {
        return std::array::from_fn(|i| std::array::from_fn(|j| std::array::from_fn(|k| w[i][0] * w[j][1] * w[k][2])));
    }
    out.iter_mut().flatten().flatten().for_each(|x| *x /= total);
    out
}

/// Quadratic B-spline weights per axis for the offsets 0, 1, 2 from the base cell; `fx` in [0.5, 1.5).
#[inline(always)]
fn weights(fx: &Vector3<f32>) -> [[f32; 3]; 3] {
    let sq = |v: f32| v * v;
    [
        [0.5 * sq(1.5 - fx.x), 0.5 * sq(1.5 - fx.y), 0.5 * sq(1.5 - fx.z)],
        [0.75 - sq(fx.x - 1.0), 0.75 - sq(fx.y - 1.0), 0.75 - sq(fx.z - 1.0)],
        [0.5 * sq(fx.x - 0.5), 0.5 * sq(fx.y - 0.5), 0.5 * sq(fx.z - 0.5)],
    ]
}

/// Von Mises return mapping on the Hencky strain (PlasticineLab's `von_mises`): the deviatoric part of
/// `log(sigma)` is brought back to `yield_strain`. `svd` is the trial gradient `f`'s, with proper rotations
/// ([`crate::svd3`]: the smallest singular value takes the sign of `det f`, an inverted element shows as a negative
/// value, as Taichi's `svd`). Returns the new deformation gradient and the rotation `U V^T` of the trial one (for
/// the fixed-corotated stress).
#[inline]
fn plastic_return(f: Matrix3<f32>, svd: &crate::svd3::Svd, yield_strain: f32) -> (Matrix3<f32>, Matrix3<f32>) {
    let (u, sig, vt) = svd;
    let r = u * vt;
    let eps = sig.map(|s| s.max(0.05).ln());
    let mean = eps.sum() / 3.0;
    let dev = eps.add_scalar(-mean);
    let norm = dev.norm() + 1e-20;
    let dg = norm - yield_strain;
    if dg > 0.0 {
        let eps = eps - dev * (dg / norm);
        let s = Matrix3::from_diagonal(&eps.map(f32::exp));
        (u * s * vt, r)
    } else {
        (f, r)
    }
}

/// The contact of a grid node with a rigid body, after PlasticineLab's: in the thin band outside the body, and with
/// full weight in a skin of depth `shallow` inside it, the inflow of the node's velocity relative to the body is
/// removed, softly by the contact weight, and Coulomb friction slows the tangential part; a node moving away from the
/// body keeps its velocity. Deeper inside, the node moves with the body, as all inside nodes do in PlasticineLab.
/// The skin is what lets the dough come off a tool: with every inside node moving with the body, a press lifting
/// off pulled the block's top up by 3 mm at 4 mm cells. Only the skin: deep inside, the nearest face's normal says
/// nothing of where the dough comes from (in a finger thinner across than along its motion it points sideways, and
/// the dough went through).
#[inline]
fn body_contact(
    b: &RigidBoundary,
    pos: Vector3<f32>,
    vg: Vector3<f32>,
    softness: f32,
    friction: f32,
    shallow: f32,
) -> Vector3<f32> {
    let (dist, mut normal) = b.signed_distance(pos);
    let cv = b.velocity_at(pos);
    // inside a plate the dough lies on, a node whose nearest face looks away from the dough's side is in its skin
    // on that side
    let top = b.top.map(|t| {
        let r = b.pose.rotation;
        let w = r * parry3d::math::Vector::new(t.x, t.y, t.z);
        Vector3::new(w.x, w.y, w.z)
    });
    let through_top = matches!(top, Some(t) if dist < 0.0 && normal.dot(&t) < 0.0);
    if through_top {
        normal = top.unwrap_or(normal);
    } else if dist < -shallow {
        return cv;
    }
    let influence = if dist <= 0.0 { 1.0 } else { (-dist * softness).exp().min(1.0) };
    if influence <= 0.1 {
        return vg;
    }
    let iv = vg - cv;
    let nc = iv.dot(&normal);
    let mut vt = iv - normal * nc.min(0.0);
    let vtn = vt.norm();
    if nc < 0.0 && vtn > 1e-30 {
        vt = vt / vtn * (vtn + nc * friction).max(0.0);
    }
    cv + iv * (1.0 - influence) + vt * influence
}

/// A node below the table: no downward velocity, Coulomb friction on the rest.
#[inline]
fn coulomb_floor(mut vg: Vector3<f32>, friction: f32) -> Vector3<f32> {
    let vn = vg.z;
    vg.z = 0.0;
    let vt = vg.norm();
    if vt > 1e-30 { vg * ((vt + friction * vn).max(0.0) / vt) } else { Vector3::zeros() }
}

/// A node on a moving plane of unit normal `n` and velocity `vb`: no velocity into it relative to it, Coulomb
/// friction on the rest (the table's [`coulomb_floor`], for a plane in motion at any slope).
#[inline]
fn coulomb_plane(vg: Vector3<f32>, vb: Vector3<f32>, n: Vector3<f32>, friction: f32) -> Vector3<f32> {
    let rel = vg - vb;
    let vn = rel.dot(&n);
    if vn >= 0.0 {
        return vg;
    }
    let vt = rel - n * vn;
    let t = vt.norm();
    if t > 1e-30 { vb + vt * ((t + friction * vn).max(0.0) / t) } else { vb }
}

/// The grid's walls: no velocity out of the domain within `WALL` cells of a face (PlasticineLab's slip walls).
#[inline]
fn walls(vg: &mut Vector3<f32>, idx: [usize; 3], size: [usize; 3]) {
    for a in 0..3 {
        if (idx[a] < WALL && vg[a] < 0.0) || (idx[a] + WALL > size[a] && vg[a] > 0.0) {
            vg[a] = 0.0;
        }
    }
}
