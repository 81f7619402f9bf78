//! The surface particles: Poisson-disk sampling of a closed mesh (weighted sample elimination, Yuksel 2015, as
//! Open3D's `sample_points_poisson_disk`), with a farthest-point fallback.
use nalgebra::{Point3, Vector3};
use robocook_core::TriMeshData;
use robocook_graph::PointIndex;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// `n` well-spread points on the mesh with the outward normal of the triangle each lies on. Starts from
/// `init_factor * n` uniform samples (seeded) and removes the most crowded one at a time.
pub fn poisson_disk_on_mesh(
    mesh: &TriMeshData,
    n: usize,
    init_factor: usize,
    seed: u64,
) -> Vec<(Point3<f32>, Vector3<f32>)> {
    let cand: Vec<(Point3<f32>, Vector3<f32>)> =
        mesh.sample_surface(n * init_factor.max(1), seed).into_iter().map(|(p, nrm, _)| (p, nrm)).collect();
    if cand.len() <= n {
        return cand;
    }
    let pts: Vec<Point3<f32>> = cand.iter().map(|c| c.0).collect();
    let keep = weighted_sample_elimination(&pts, n, mesh.area());
    keep.into_iter().map(|i| cand[i]).collect()
}

#[derive(PartialEq)]
struct Entry(f32, usize);
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Entry {
    fn cmp(&self, o: &Self) -> Ordering {
        self.0.total_cmp(&o.0).then(o.1.cmp(&self.1))
    }
}

/// Indices of `n` points kept by weighted sample elimination over a surface of `area_m2`.
pub fn weighted_sample_elimination(pts: &[Point3<f32>], n: usize, area_m2: f32) -> Vec<usize> {
    let m = pts.len();
    if m <= n {
        return (0..m).collect();
    }
    // Yuksel's parameters (alpha 8, beta 0.65, gamma 1.5) and his 2D r_max for a surface.
    let r_max = 2.0 * (area_m2 / n as f32 / (2.0 * 3f32.sqrt())).sqrt();
    let ratio = n as f32 / m as f32;
    let r_min = r_max * 0.65 * (1.0 - ratio.powf(1.5));
    let weight = |d2: f32| {
        let d = d2.sqrt().max(r_min);
        (1.0 - d / r_max).max(0.0).powi(8)
    };
    let idx = PointIndex::new(pts);
    let nbrs: Vec<Vec<(usize, f32)>> = pts
        .iter()
        .enumerate()
        .map(|(i, p)| idx.within(p, r_max).into_iter().filter(|(j, _)| *j != i).collect())
        .collect();
    let mut w: Vec<f32> = nbrs.iter().map(|l| l.iter().map(|(_, d2)| weight(*d2)).sum()).collect();
    let mut heap: BinaryHeap<Entry> = w.iter().enumerate().map(|(i, &x)| Entry(x, i)).collect();
    let mut removed = vec![false; m];
    let mut left = m;
    while left > n {
        let Some(Entry(wi, i)) = heap.pop() else {
            break;
        };
        if removed[i] || wi != w[i] {
            continue; // stale entry
        }
        removed[i] = true;
        left -= 1;
        for &(j, d2) in &nbrs[i] {
            if !removed[j] {
                w[j] -= weight(d2);
                heap.push(Entry(w[j], j));
            }
        }
    }
    (0..m).filter(|&i| !removed[i]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spreads_points_more_evenly_than_uniform() {
        let mesh = TriMeshData::cuboid(Point3::origin(), Vector3::new(0.03, 0.03, 0.01));
        let s = poisson_disk_on_mesh(&mesh, 300, 5, 0);
        assert_eq!(s.len(), 300);
        let min_gap = |p: &[Point3<f32>]| {
            let idx = PointIndex::new(p);
            p.iter().map(|q| idx.knn(q, 2)[1].1.sqrt()).fold(f32::MAX, f32::min)
        };
        let pd: Vec<_> = s.iter().map(|x| x.0).collect();
        let uni: Vec<_> = mesh.sample_surface(300, 0).into_iter().map(|x| x.0).collect();
        assert!(min_gap(&pd) > 3.0 * min_gap(&uni), "{} vs {}", min_gap(&pd), min_gap(&uni));
        for (p, n) in &s {
            assert!(n.dot(&p.coords) > 0.0, "outward");
        }
    }
}
