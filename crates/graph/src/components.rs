//! Connected components of a point set: points closer than a link distance belong together (what a cut leaves in
//! how many pieces, and which is the largest).
use nalgebra::Vector3;

/// Each of `points`' connected component, two points joined when closer than `r`, as the index of one point of it
/// (a union-find over a hash grid of cell `r`): e.g. what a cut leaves in how many pieces, which is the largest.
pub fn component_labels(points: &[Vector3<f32>], r: f32) -> Vec<usize> {
    use std::collections::HashMap;
    let mut parent: Vec<usize> = (0..points.len()).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    let cell = |p: &Vector3<f32>| [0, 1, 2].map(|a| (p[a] / r).floor() as i64);
    let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for (i, p) in points.iter().enumerate() {
        grid.entry(cell(p)).or_default().push(i);
    }
    for (i, p) in points.iter().enumerate() {
        let c = cell(p);
        for d in 0..27i64 {
            let n = [c[0] + d % 3 - 1, c[1] + d / 3 % 3 - 1, c[2] + d / 9 - 1];
            for &j in grid.get(&n).map_or(&[][..], |v| &v[..]) {
                if j > i && (points[j] - p).norm() < r {
                    let (a, b) = (root(&mut parent, i), root(&mut parent, j));
                    parent[a] = b;
                }
            }
        }
    }
    (0..points.len()).map(|i| root(&mut parent, i)).collect()
}

/// Which of `points` belong to their largest piece ([`component_labels`], joined when closer than `link`).
pub fn largest_piece(points: &[Vector3<f32>], link: f32) -> Vec<bool> {
    let labels = component_labels(points, link);
    let mut sizes = std::collections::HashMap::new();
    for &l in &labels {
        *sizes.entry(l).or_insert(0usize) += 1;
    }
    let biggest = sizes.into_iter().max_by_key(|&(l, n)| (n, std::cmp::Reverse(l))).map(|(l, _)| l);
    labels.iter().map(|&l| Some(l) == biggest).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_rows_apart_are_two_pieces_and_the_longer_is_the_largest() {
        let row = |y: f32, n: usize| (0..n).map(move |i| Vector3::new(0.002 * i as f32, y, 0.0));
        let points: Vec<Vector3<f32>> = row(0.0, 10).chain(row(0.01, 6)).collect();
        let labels = component_labels(&points, 0.003);
        assert!(labels[..10].iter().all(|&l| l == labels[0]) && labels[10..].iter().all(|&l| l == labels[10]));
        assert_ne!(labels[0], labels[10]);
        // joined when the link reaches across the gap
        let joined = component_labels(&points, 0.011);
        assert!(joined.iter().all(|&l| l == joined[0]));
        let largest = largest_piece(&points, 0.003);
        assert_eq!(largest.iter().filter(|&&b| b).count(), 10);
        assert!(largest[..10].iter().all(|&b| b));
        assert!(component_labels(&[], 0.003).is_empty());
    }
}
