//! Sampling particle sets: Poisson-disk (weighted sample elimination) and ball query. Farthest-point sampling is in
//! [`crate::fps`]. All deterministic: the same input gives the same output.
use crate::error::{GraphError, check_points};
use crate::knn::PointIndex;
use nalgebra::Point3;
use std::cmp::Ordering;

/// `n` well-spread points of a set sampling a surface: indices kept by weighted sample elimination (Yuksel 2015,
/// the method of Open3D's `sample_points_poisson_disk`). `area_m2` is the surface's area; `None` estimates it as the
/// sum of each point's share `pi r^2 / 8`, `r` its 8th-nearest-neighbour distance (robust to clumps and to both
/// random and blue-noise inputs).
/// Returns every index when `n >= points.len()`. Deterministic (no seed needed).
pub fn poisson_disk(points: &[Point3<f32>], n: usize, area_m2: Option<f32>) -> Result<Vec<usize>, GraphError> {
    check_points("points", points)?;
    if n == 0 {
        return Err(GraphError::NotPositive { what: "sample count", value: 0.0 });
    }
    let area = match area_m2 {
        Some(a) if a > 0.0 && a.is_finite() => a,
        Some(a) => return Err(GraphError::NotPositive { what: "area", value: a as f64 }),
        None => {
            const K: usize = 8;
            let idx = PointIndex::new(points);
            let share = |p: &Point3<f32>| {
                idx.knn(p, K + 1).last().map_or(0.0, |x| std::f64::consts::PI * x.1 as f64 / K as f64)
            };
            (points.iter().map(share).sum::<f64>() as f32).max(f32::MIN_POSITIVE)
        }
    };
    Ok(weighted_sample_elimination(points, n, area))
}

/// For each centre, `k` indices of points within `radius_m`, in index order (PointNet++'s ball query): when fewer
/// than `k` lie within reach the first one found repeats; when none does, the nearest point fills the row (the
/// original CUDA kernel would give index 0). Row-major `(centers.len(), k)`.
pub fn ball_query(
    points: &[Point3<f32>],
    centers: &[Point3<f32>],
    radius_m: f32,
    k: usize,
) -> Result<Vec<usize>, GraphError> {
    check_points("points", points)?;
    if let Some(index) = centers.iter().position(|p| !p.coords.iter().all(|c| c.is_finite())) {
        return Err(GraphError::NonFinite { what: "centers", index });
    }
    if !(radius_m > 0.0) || !radius_m.is_finite() {
        return Err(GraphError::NotPositive { what: "ball radius", value: radius_m as f64 });
    }
    if k == 0 {
        return Err(GraphError::NotPositive { what: "ball size", value: 0.0 });
    }
    let idx = PointIndex::new(points);
    let mut out = Vec::with_capacity(centers.len() * k);
    for c in centers {
        let mut inside: Vec<usize> = idx.within(c, radius_m).into_iter().map(|x| x.0).collect();
        inside.sort_unstable();
        inside.truncate(k);
        let fill = inside.first().copied().unwrap_or_else(|| idx.nearest(c).map_or(0, |x| x.0));
        out.extend_from_slice(&inside);
        out.extend(std::iter::repeat_n(fill, k - inside.len()));
    }
    Ok(out)
}

/// A max-heap of the points by weight (ties: the lower index first) whose weights can decrease in place: the
/// elimination lowers each removed point's neighbours, and a heap of stale copies (one push per lowering) cost
/// ~4 ms for the surface's 1,500 candidates, against ~0.5 ms now. Pops in the same order.
struct WeightHeap {
    heap: Vec<usize>,
    pos: Vec<usize>,
    w: Vec<f32>,
}

impl WeightHeap {
    fn new(w: Vec<f32>) -> Self {
        let n = w.len();
        let mut h = Self { heap: (0..n).collect(), pos: (0..n).collect(), w };
        for i in (0..n / 2).rev() {
            h.sift_down(i);
        }
        h
    }

    /// True when point `a` comes out before point `b`.
    fn before(&self, a: usize, b: usize) -> bool {
        match self.w[a].total_cmp(&self.w[b]) {
            Ordering::Greater => true,
            Ordering::Less => false,
            Ordering::Equal => a < b,
        }
    }

    fn swap(&mut self, i: usize, j: usize) {
        self.heap.swap(i, j);
        self.pos[self.heap[i]] = i;
        self.pos[self.heap[j]] = j;
    }

    fn sift_down(&mut self, mut i: usize) {
        loop {
            let (l, r) = (2 * i + 1, 2 * i + 2);
            let mut top = i;
            if l < self.heap.len() && self.before(self.heap[l], self.heap[top]) {
                top = l;
            }
            if r < self.heap.len() && self.before(self.heap[r], self.heap[top]) {
                top = r;
            }
            if top == i {
                return;
            }
            self.swap(i, top);
            i = top;
        }
    }

    fn pop(&mut self) -> Option<usize> {
        let top = *self.heap.first()?;
        let last = self.heap.len() - 1;
        self.swap(0, last);
        self.heap.pop();
        self.pos[top] = usize::MAX;
        if !self.heap.is_empty() {
            self.sift_down(0);
        }
        Some(top)
    }

    /// Lowers the weight of a point still in the heap by `by` (>= 0).
    fn lower(&mut self, j: usize, by: f32) {
        self.w[j] -= by;
        let p = self.pos[j];
        if p != usize::MAX {
            self.sift_down(p);
        }
    }
}

/// Per point, its neighbours: (index, squared distance).
type Neighbors = Vec<Vec<(usize, f32)>>;

/// Each point's neighbours within Yuksel's `r_max` (index, squared distance) and the weight of a neighbour at a squared
/// distance (his parameters: alpha 8, beta 0.65, gamma 1.5, and his 2D `r_max` for a surface).
fn elimination_weights(pts: &[Point3<f32>], n: usize, area_m2: f32) -> (Neighbors, impl Fn(f32) -> f32 + use<>) {
    let r_max = 2.0 * (area_m2 / n as f32 / (2.0 * 3f32.sqrt())).sqrt();
    let ratio = n as f32 / pts.len() as f32;
    let r_min = r_max * 0.65 * (1.0 - ratio.powf(1.5));
    let weight = move |d2: f32| {
        let d = d2.sqrt().max(r_min);
        (1.0 - d / r_max).max(0.0).powi(8)
    };
    let idx = PointIndex::new(pts);
    let nbrs = pts
        .iter()
        .enumerate()
        .map(|(i, p)| idx.within(p, r_max).into_iter().filter(|(j, _)| *j != i).collect())
        .collect();
    (nbrs, weight)
}

/// Indices of `n` points kept by weighted sample elimination over a surface of `area_m2`.
pub fn weighted_sample_elimination(pts: &[Point3<f32>], n: usize, area_m2: f32) -> Vec<usize> {
    let m = pts.len();
    if m <= n {
        return (0..m).collect();
    }
    let (nbrs, weight) = elimination_weights(pts, n, area_m2);
    let w: Vec<f32> = nbrs.iter().map(|l| l.iter().map(|(_, d2)| weight(*d2)).sum()).collect();
    let mut heap = WeightHeap::new(w);
    let mut removed = vec![false; m];
    let mut left = m;
    while left > n {
        let Some(i) = heap.pop() else {
            break;
        };
        removed[i] = true;
        left -= 1;
        for &(j, d2) in &nbrs[i] {
            if !removed[j] {
                heap.lower(j, weight(d2));
            }
        }
    }
    (0..m).filter(|&i| !removed[i]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The elimination with a heap of stale copies (the implementation before `WeightHeap`): the oracle of its
    /// order.
    fn lazy_elimination(pts: &[Point3<f32>], n: usize, area_m2: f32) -> Vec<usize> {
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
        let m = pts.len();
        let (nbrs, weight) = elimination_weights(pts, n, area_m2);
        let mut w: Vec<f32> = nbrs.iter().map(|l| l.iter().map(|(_, d2)| weight(*d2)).sum()).collect();
        let mut heap: std::collections::BinaryHeap<Entry> = w.iter().enumerate().map(|(i, &x)| Entry(x, i)).collect();
        let mut removed = vec![false; m];
        let mut left = m;
        while left > n {
            let Some(Entry(wi, i)) = heap.pop() else { break };
            if removed[i] || wi != w[i] {
                continue;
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

    #[test]
    fn indexed_heap_eliminates_in_the_lazy_heaps_order() {
        for (m, n, seed) in [(1500, 300, 1u32), (600, 100, 2), (300, 299, 3)] {
            // a jittered spiral: ties and near-ties in the weights
            let pts: Vec<Point3<f32>> = sphere(m, 0.03)
                .into_iter()
                .enumerate()
                .map(|(i, p)| {
                    p + nalgebra::Vector3::repeat((((i as u32).wrapping_mul(2654435761u32) ^ seed) % 97) as f32 * 1e-5)
                })
                .collect();
            let area = 4.0 * std::f32::consts::PI * 0.03f32.powi(2);
            assert_eq!(weighted_sample_elimination(&pts, n, area), lazy_elimination(&pts, n, area), "{m} -> {n}");
        }
    }

    fn sphere(n: usize, r: f32) -> Vec<Point3<f32>> {
        (0..n)
            .map(|i| {
                let t = i as f32 * 2.399_963;
                let z = 1.0 - 2.0 * (i as f32 + 0.5) / n as f32;
                let s = (1.0 - z * z).sqrt();
                Point3::new(r * s * t.cos(), r * s * t.sin(), r * z)
            })
            .collect()
    }

    #[test]
    fn poisson_disk_spreads_and_repeats() {
        // a clumpy set: a jittered spiral with every tenth point doubled nearby
        let mut pts = sphere(3000, 0.03);
        for i in (0..3000).step_by(10) {
            let p = pts[i];
            pts.push(p + nalgebra::Vector3::new(1e-4, 0.0, 0.0));
        }
        let keep = poisson_disk(&pts, 300, None).unwrap();
        assert_eq!(keep.len(), 300);
        assert_eq!(keep, poisson_disk(&pts, 300, None).unwrap(), "deterministic");
        let kept: Vec<_> = keep.iter().map(|&i| pts[i]).collect();
        let idx = PointIndex::new(&kept);
        let min_gap = kept.iter().map(|q| idx.knn(q, 2)[1].1.sqrt()).fold(f32::MAX, f32::min);
        // 300 points on a 3 cm sphere are ~3 mm apart; uniform picks would leave pairs 0.1 mm apart
        assert!(min_gap > 1.5e-3, "min gap {min_gap}");
        assert_eq!(poisson_disk(&pts[..10], 300, None).unwrap().len(), 10);
        assert!(matches!(poisson_disk(&pts, 0, None), Err(GraphError::NotPositive { what: "sample count", .. })));
        assert!(matches!(poisson_disk(&pts, 10, Some(-1.0)), Err(GraphError::NotPositive { what: "area", .. })));
    }

    #[test]
    fn ball_query_semantics() {
        let pts: Vec<Point3<f32>> = (0..10).map(|i| Point3::new(i as f32 * 0.01, 0.0, 0.0)).collect();
        let q = ball_query(&pts, &[Point3::new(0.0, 0.0, 0.0), Point3::new(1.0, 0.0, 0.0)], 0.015, 4).unwrap();
        assert_eq!(q, vec![0, 1, 0, 0, 9, 9, 9, 9]);
        let q = ball_query(&pts, &[Point3::new(0.045, 0.0, 0.0)], 0.03, 3).unwrap();
        assert_eq!(q, vec![2, 3, 4]);
        assert!(matches!(ball_query(&pts, &pts, 0.0, 3), Err(GraphError::NotPositive { what: "ball radius", .. })));
        assert!(matches!(ball_query(&pts, &pts, 0.01, 0), Err(GraphError::NotPositive { what: "ball size", .. })));
        assert!(matches!(ball_query(&[], &pts, 0.01, 1), Err(GraphError::Empty { .. })));
    }
}
