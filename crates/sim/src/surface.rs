//! The dough's true surface: the iso-surface of the particles' smoothed density, the ground truth the cameras render
//! and that perception is held against.
//!
//! Each particle spreads a smooth kernel (`(1 - r^2 / R^2)^3`, R = 2 particle spacings) over a grid of cell 2/3 of the
//! spacing; the surface is where the density falls to half of what a full lattice gives, which puts it half a spacing
//! outside the outermost particles: where the volume the particles stand for ends. Extracted by surface nets
//! (`fast-surface-nets`, as perception's reconstruction), closed by construction, its triangles wound outwards.
use nalgebra::{Point3, Vector3};
use robocook_core::TriMeshData;

/// Kernel radius over particle spacing.
const KERNEL_SPACINGS: f32 = 2.0;
/// Grid cell over particle spacing.
const CELL_SPACINGS: f32 = 2.0 / 3.0;

fn kernel(r2_over_r2: f32) -> f32 {
    let t = 1.0 - r2_over_r2;
    if t > 0.0 { t * t * t } else { 0.0 }
}

/// The density a full cubic lattice of particles gives in its interior, in the units of [`kernel`].
fn lattice_density() -> f32 {
    let n = KERNEL_SPACINGS.ceil() as i32;
    let r2 = KERNEL_SPACINGS * KERNEL_SPACINGS;
    let mut s = 0.0;
    for i in -n..=n {
        for j in -n..=n {
            for k in -n..=n {
                s += kernel((i * i + j * j + k * k) as f32 / r2);
            }
        }
    }
    s
}

/// The closed surface of particles sampled at about `spacing` apart (the MPM's particle spacing), in the particles'
/// frame. Empty for no particles or a spacing that is not positive and finite.
pub fn dough_surface(positions: &[Vector3<f32>], spacing: f32) -> TriMeshData {
    let empty = TriMeshData { vertices: Vec::new(), indices: Vec::new() };
    if positions.is_empty() || !(spacing > 0.0 && spacing.is_finite()) {
        return empty;
    }
    let radius = KERNEL_SPACINGS * spacing;
    let cell = CELL_SPACINGS * spacing;
    let lo = positions.iter().fold(Vector3::repeat(f32::MAX), |m, p| m.inf(p));
    let hi = positions.iter().fold(Vector3::repeat(f32::MIN), |m, p| m.sup(p));
    if !(lo.iter().chain(hi.iter()).all(|c| c.is_finite())) {
        return empty;
    }
    // two cells of margin beyond the kernel's reach, so the field is outside (positive) on the grid's border
    let origin = lo.add_scalar(-(radius + 2.0 * cell));
    let dims: [usize; 3] =
        std::array::from_fn(|a| ((hi[a] - lo[a] + 2.0 * (radius + 2.0 * cell)) / cell).ceil() as usize + 1);
    if dims.iter().product::<usize>() > 64 << 20 {
        return empty; // a cloud spread over metres at millimetre spacing: not a piece of dough
    }
    let (sx, sxy) = (dims[0], dims[0] * dims[1]);
    let mut density = vec![0f32; dims.iter().product()];
    let reach = (radius / cell).ceil() as isize;
    let inv_r2 = 1.0 / (radius * radius);
    for p in positions {
        let g = (p - origin) / cell;
        let c: [isize; 3] = std::array::from_fn(|a| g[a].round() as isize);
        for k in c[2] - reach..=c[2] + reach {
            let dz = (k as f32 - g.z) * cell;
            for j in c[1] - reach..=c[1] + reach {
                let dy = (j as f32 - g.y) * cell;
                let dyz = dy * dy + dz * dz;
                if dyz * inv_r2 >= 1.0 {
                    continue;
                }
                let row = k as usize * sxy + j as usize * sx;
                for i in c[0] - reach..=c[0] + reach {
                    let dx = (i as f32 - g.x) * cell;
                    density[row + i as usize] += kernel((dx * dx + dyz) * inv_r2);
                }
            }
        }
    }
    // the kernel's sum over a lattice of spacing `spacing`, per unit of the density field
    let half = 0.5 * lattice_density();
    let sdf: Vec<f32> = density.iter().map(|&d| (half - d) / half).collect();
    robocook_core::mesh::zero_surface(&sdf, dims, Point3::from(origin), cell)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_block_surface_has_the_block_volume_and_extent() {
        let (lo, hi) = (Vector3::new(0.37, -0.08, 0.0), Vector3::new(0.43, -0.025, 0.024));
        let (pts, _) = crate::dough::block(lo, hi, 0.002, 3);
        let mesh = dough_surface(&pts, 0.002);
        let v = mesh.signed_volume();
        let want = (hi - lo).product();
        assert!((v - want).abs() / want < 0.05, "volume {v} vs {want}");
        let top = mesh.vertices.iter().map(|p| p.z).fold(f32::MIN, f32::max);
        let left = mesh.vertices.iter().map(|p| p.x).fold(f32::MAX, f32::min);
        assert!((top - hi.z).abs() < 0.001 && (left - lo.x).abs() < 0.001, "top {top} left {left}");
    }

    #[test]
    fn no_particles_no_surface() {
        assert!(dough_surface(&[], 0.002).indices.is_empty());
        assert!(dough_surface(&[Vector3::zeros()], f32::NAN).indices.is_empty());
        assert!(dough_surface(&[Vector3::new(f32::INFINITY, 0.0, 0.0)], 0.002).indices.is_empty());
    }
}
