//! Nearest-neighbour search over a static point set (a k-d tree from `kiddo`).
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::Point3;
use std::num::NonZeroUsize;

/// A k-d tree over points, answering nearest, k-nearest and radius queries. Items are indices into the input.
pub struct PointIndex {
    tree: ImmutableKdTree<f32, 3>,
    len: usize,
}

impl PointIndex {
    /// Builds the index. An empty set gives an index that answers nothing.
    pub fn new(points: &[Point3<f32>]) -> Self {
        let rows: Vec<[f32; 3]> = points.iter().map(|p| [p.x, p.y, p.z]).collect();
        let tree = ImmutableKdTree::new_from_slice(&rows)
            .unwrap_or_else(|_| ImmutableKdTree::new_from_slice(&[[f32::MAX; 3]]).expect("one point builds"));
        Self { tree, len: points.len() }
    }

    /// Number of indexed points.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when nothing is indexed.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The nearest point: (index, squared distance). `None` for an empty index.
    pub fn nearest(&self, q: &Point3<f32>) -> Option<(usize, f32)> {
        if self.len == 0 {
            return None;
        }
        let r = self.tree.query(&[q.x, q.y, q.z]).nearest_one::<SquaredEuclidean<f32>>().execute();
        Some((r.item as usize, r.distance))
    }

    /// The `k` nearest points, closest first: (index, squared distance).
    pub fn knn(&self, q: &Point3<f32>, k: usize) -> Vec<(usize, f32)> {
        let Some(k) = NonZeroUsize::new(k.min(self.len)) else {
            return Vec::new();
        };
        self.tree
            .query(&[q.x, q.y, q.z])
            .nearest_n::<SquaredEuclidean<f32>>(k)
            .execute()
            .into_iter()
            .map(|r| (r.item as usize, r.distance))
            .collect()
    }

    /// All points within `radius_m` (inclusive), unordered: (index, squared distance).
    pub fn within(&self, q: &Point3<f32>, radius_m: f32) -> Vec<(usize, f32)> {
        if self.len == 0 {
            return Vec::new();
        }
        self.tree
            .query(&[q.x, q.y, q.z])
            .within::<SquaredEuclidean<f32>>(radius_m * radius_m)
            .unsorted()
            .execute()
            .into_iter()
            .map(|r| (r.item as usize, r.distance))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_brute_force() {
        let pts: Vec<Point3<f32>> = (0..500)
            .map(|i| {
                let f = i as f32;
                Point3::new((f * 0.37).sin(), (f * 0.71).cos(), (f * 1.13).sin() * 0.5)
            })
            .collect();
        let idx = PointIndex::new(&pts);
        let q = Point3::new(0.1, 0.2, 0.05);
        let mut d: Vec<(usize, f32)> = pts.iter().enumerate().map(|(i, p)| (i, (p - q).norm_squared())).collect();
        d.sort_by(|a, b| a.1.total_cmp(&b.1));
        assert_eq!(idx.nearest(&q).unwrap().0, d[0].0);
        let k: Vec<usize> = idx.knn(&q, 10).into_iter().map(|x| x.0).collect();
        assert_eq!(k, d[..10].iter().map(|x| x.0).collect::<Vec<_>>());
        let mut w: Vec<usize> = idx.within(&q, 0.3).into_iter().map(|x| x.0).collect();
        w.sort();
        let mut bw: Vec<usize> = d.iter().filter(|x| x.1 <= 0.09).map(|x| x.0).collect();
        bw.sort();
        assert_eq!(w, bw);
        assert!(PointIndex::new(&[]).nearest(&q).is_none());
        assert!(PointIndex::new(&[]).knn(&q, 3).is_empty());
    }
}
