//! How closely the dough's particles pack, beside the volume their deformation says they fill. The MPM keeps the
//! dough's volume as the sum of det F x V0 over its particles; a boundary that lets particles crowd together without
//! F knowing (a node that should hold them left free, a clamp in the gather) shows as a spacing and an occupied
//! volume that fall while that sum stays. [`Packing::of`] measures all three; two measures of one dough compare
//! through [`Packing::relative_to`]. The occupied volume is the one the cameras see (the dough's surface mesh): a
//! column or voxel count depends on the particles' spacing in the plane as much as on their volume.
use crate::Mpm;
use nalgebra::Point3;

/// The packing of the dough's particles (the filling left out).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Packing {
    /// The median over the particles of the distance to their 6th-nearest neighbour, m (on the initial lattice, the
    /// spacing of the particles: their six face neighbours).
    pub spacing_m: f32,
    /// The volume inside the dough's surface as the cameras see it ([`crate::surface::dough_surface`]: the
    /// particles' kernel density at half its lattice value), m^3: what the particles occupy.
    pub surface_volume_m3: f64,
    /// The sum over the particles of det F times their rest volume, m^3: what the solver takes the volume to be.
    pub j_volume_m3: f64,
}

/// How a [`Packing`] has changed against another of the same dough, each ratio over what the deformation
/// gradients' change accounts for (1 where the particles fill what F says they do).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PackingChange {
    /// The spacing's ratio over the cube root of the F-volume's.
    pub spacing: f64,
    /// The surface volume's ratio over the F-volume's.
    pub volume: f64,
}

impl Packing {
    /// The packing of `sim`'s dough now.
    pub fn of(sim: &Mpm) -> Self {
        let x = sim.dough_positions();
        let s = sim.particle_volume().cbrt();
        let points: Vec<Point3<f32>> = x.iter().map(|p| Point3::from(*p)).collect();
        let index = robocook_graph::PointIndex::new(&points);
        use rayon::prelude::*;
        let mut sixth: Vec<f32> =
            points.par_iter().map(|p| index.knn(p, 7).last().map_or(0.0, |&(_, d2)| d2.sqrt())).collect();
        sixth.sort_by(f32::total_cmp);
        let spacing_m = sixth.get(sixth.len() / 2).copied().unwrap_or(0.0);
        let surface_volume_m3 = crate::surface::dough_surface(x, s).signed_volume() as f64;
        let j: f64 = sim.deformation()[..x.len()].iter().map(|f| f.determinant() as f64).sum();
        Self { spacing_m, surface_volume_m3, j_volume_m3: j * sim.particle_volume() as f64 }
    }

    /// This packing against `before`'s.
    pub fn relative_to(&self, before: &Packing) -> PackingChange {
        let j = self.j_volume_m3 / before.j_volume_m3;
        PackingChange {
            spacing: (self.spacing_m / before.spacing_m) as f64 / j.cbrt(),
            volume: self.surface_volume_m3 / before.surface_volume_m3 / j,
        }
    }
}
