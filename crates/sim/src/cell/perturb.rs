//! Perturbations of the dough between actions: fold, add a piece, replace by a blob.
use super::*;

/// A change to the dough between actions ([`SimCell::perturb`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Perturbation {
    /// Fold the dough in two.
    Fold,
    /// Drop a piece of dough onto it.
    AddPiece,
    /// Replace it by a random blob.
    Blob,
}

impl Perturbation {
    /// Every kind, by name.
    pub const ALL: [(&'static str, Perturbation); 3] =
        [("fold", Perturbation::Fold), ("add_piece", Perturbation::AddPiece), ("blob", Perturbation::Blob)];

    /// The kind named `name` (`fold`, `add_piece`, `blob`).
    pub fn from_name(name: &str) -> Result<Self, SimError> {
        Self::ALL.iter().find(|(n, _)| *n == name).map(|(_, k)| *k).ok_or_else(|| SimError::BadInput {
            what: "perturbation",
            reason: format!("unknown kind '{name}' (the kinds are fold, add_piece, blob)"),
        })
    }

    /// Its name.
    pub fn name(self) -> &'static str {
        Self::ALL.iter().find(|(_, k)| *k == self).map(|(n, _)| *n).unwrap_or("?")
    }
}

impl SimCell {
    /// Perturbs the dough between actions, as RoboCook's robustness experiments do behind the planner's back, and
    /// lets it come to rest: [`Perturbation::Fold`] folds the half beyond a seeded line through the dough's centre
    /// over onto the other half (a turn of half a circle about the line at the top), [`Perturbation::AddPiece`] drops a
    /// 2.4 x 2.4 x 1.2 cm piece onto a seeded spot of the top, [`Perturbation::Blob`] replaces the dough by a random
    /// lumpy blob of about the same volume where the dough was. The dough comes out undeformed (it is plastic: it
    /// keeps no memory of the shape it had); the arm stays where it is (at its travel height between actions).
    /// Returns the substeps of the settling.
    pub fn perturb(&mut self, kind: Perturbation, seed: u64) -> Result<usize, SimError> {
        let cfg = self.config;
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let spacing = self.dough.particle_volume().cbrt();
        let (_, centre, _) = self.dough_extent();
        let x = self.dough.positions();
        let top = x.iter().map(|p| p.z).fold(f32::MIN, f32::max);
        let new: Vec<Vector3<f32>> = match kind {
            Perturbation::Fold => {
                let angle = std::f32::consts::TAU * rng.random::<f32>();
                let u = Vector3::new(angle.cos(), angle.sin(), 0.0);
                x.iter()
                    .map(|p| {
                        let s = (p - centre).dot(&u);
                        if s > 0.0 {
                            Vector3::new(p.x - 2.0 * s * u.x, p.y - 2.0 * s * u.y, 2.0 * top - p.z)
                        } else {
                            *p
                        }
                    })
                    .collect()
            }
            Perturbation::AddPiece => {
                let lo = x.iter().fold(Vector3::repeat(f32::MAX), |m, p| m.inf(p));
                let hi = x.iter().fold(Vector3::repeat(f32::MIN), |m, p| m.sup(p));
                let counts = cfg.perturb.piece_size_m.map(|s| (s / spacing).round().max(1.0));
                let size = Vector3::from_fn(|a, _| counts[a] * spacing);
                // the piece's centre over the dough's footprint, at least half the piece inside it
                let mut at = |a: usize| {
                    let (l, h) = (lo[a] + 0.5 * size[a].min(hi[a] - lo[a]), hi[a] - 0.5 * size[a].min(hi[a] - lo[a]));
                    l + (h - l).max(0.0) * rng.random::<f32>()
                };
                let c = Vector3::new(at(0), at(1), top + spacing + 0.5 * size.z);
                let (piece, _) = crate::dough::block(c - size / 2.0, c + size / 2.0, spacing, seed);
                x.iter().copied().chain(piece).collect()
            }
            Perturbation::Blob => {
                let volume = x.len() as f64 * self.dough.particle_volume() as f64;
                let half = Vector3::from(scene::BLOCK_SIZE) / 2.0;
                let ellipsoid = 4.0 / 3.0 * std::f64::consts::PI * half.product() as f64;
                let half = half * (volume / ellipsoid).cbrt() as f32;
                crate::dough::blob([centre.x, centre.y], half, spacing, seed).0
            }
        };
        self.dough.bodies.clear();
        self.dough.blade = None;
        // the reshaped dough has no scraps of its own to clear
        self.reshape_dough(new)?;
        // at least a tenth of a second, so that what fell has started to fall before the rest check
        let first = (0.1 / self.dough.params.dt).ceil() as usize;
        for _ in 0..first {
            self.dough.substep();
        }
        Ok(first + self.settle(cfg.perturb.settle_substeps))
    }
}
