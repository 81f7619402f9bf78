//! Normals by principal component analysis of each point's neighbourhood, oriented away from a centre: for
//! perception's dense clouds ([`pca_normals`], the k nearest) and for the GNN's particles ([`particle_normals`],
//! the reference's hybrid search: at most k neighbours within a radius), one implementation for both.
use crate::error::{GraphError, check_points};
use crate::grid_index::knn_map;
use nalgebra::{Matrix3, Point3, SymmetricEigen, Vector3};

/// Unit normal of each point from the covariance of its `k` nearest neighbours (the eigenvector of the smallest
/// eigenvalue), flipped to point away from `center` (the reference orients outward from the hull centre).
pub fn pca_normals(points: &[Point3<f32>], k: usize, center: &Point3<f32>) -> Vec<Vector3<f32>> {
    knn_map(points, points, k.max(3), |i, nn| normal_of(points, nn.iter().map(|&j| j as usize), &points[i], center))
}

/// Normals of a particle set as the GNN recomputes them each step (the reference: at most `k` = 8 neighbours within
/// `radius_m` = 1 cm), oriented away from the particles' centroid. A particle with fewer than 3 neighbours in reach
/// takes the direction from the centroid. The neighbourhoods come from the radius graph's own search
/// (`crate::radius_graph`); [`particle_normals_on_edges`] takes them from a graph already built.
pub fn particle_normals(points: &[Point3<f32>], radius_m: f32, k: usize) -> Result<Vec<Vector3<f32>>, GraphError> {
    let mut normals = ParticleNormals::new(points, radius_m, k)?;
    crate::radius_graph::for_each_neighbourhood(points, radius_m, |i, found| {
        normals.push(i, found.iter().map(|&j| j as usize));
    });
    Ok(normals.out)
}

/// [`particle_normals`] with the neighbourhoods read off dough->dough edges already built over `points` with a
/// radius of at least `radius_m` (a GNN step builds them with the normals' radius anyway): `senders[e]` and
/// `receivers[e]` are node ids, point `i` being node `first_node + i`, each receiver's edges together and the
/// receivers in increasing order (an [`crate::EdgeIndex`]'s dough edges of one scene). The same normals as
/// [`particle_normals`], without a second search.
pub fn particle_normals_on_edges(
    points: &[Point3<f32>],
    radius_m: f32,
    k: usize,
    senders: &[i64],
    receivers: &[i64],
    first_node: i64,
) -> Result<Vec<Vector3<f32>>, GraphError> {
    if senders.len() != receivers.len() {
        return Err(GraphError::LengthMismatch { what: "senders", got: senders.len(), expected: receivers.len() });
    }
    let mut normals = ParticleNormals::new(points, radius_m, k)?;
    let n = points.len() as i64;
    let ours = |id: i64| (0..n).contains(&(id - first_node));
    let foreign = |what, id: i64| GraphError::OutOfRange { what, value: id as f64, range: "a node of these points" };
    if let Some(&s) = senders.iter().find(|&&s| !ours(s)) {
        return Err(foreign("sender", s));
    }
    let mut e = 0;
    while e < receivers.len() {
        let id = receivers[e];
        if !ours(id) {
            return Err(foreign("receiver", id));
        }
        let r = (id - first_node) as usize;
        if r < normals.out.len() {
            return Err(GraphError::OutOfRange {
                what: "receiver order",
                value: id as f64,
                range: "grouped, increasing",
            });
        }
        let run = receivers[e..].iter().take_while(|&&x| x == id).count();
        normals.alone_up_to(r);
        normals.push(r, senders[e..e + run].iter().map(|&s| (s - first_node) as usize));
        e += run;
    }
    normals.alone_up_to(points.len());
    Ok(normals.out)
}

/// [`particle_normals`]' work, one point at a time in index order.
struct ParticleNormals<'a> {
    points: &'a [Point3<f32>],
    center: Point3<f32>,
    r2: f32,
    k: usize,
    /// The candidates within reach, (squared distance, index), sorted.
    best: Vec<(f32, usize)>,
    out: Vec<Vector3<f32>>,
}

impl<'a> ParticleNormals<'a> {
    fn new(points: &'a [Point3<f32>], radius_m: f32, k: usize) -> Result<Self, GraphError> {
        check_points("points", points)?;
        if !(radius_m > 0.0) || !radius_m.is_finite() {
            return Err(GraphError::NotPositive { what: "normal radius", value: radius_m as f64 });
        }
        if k < 3 {
            return Err(GraphError::OutOfRange { what: "normal neighbours", value: k as f64, range: ">= 3" });
        }
        let center = Point3::from(points.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / points.len() as f32);
        let (r2, best, out) = (radius_m * radius_m, Vec::with_capacity(k + 1), Vec::with_capacity(points.len()));
        Ok(Self { points, center, r2, k, best, out })
    }

    /// Point `i`'s normal from the candidates `found` (itself among them or not): the (at most) `k` of them nearest
    /// to it and within the radius, ties to the lower index, the k-d tree's k nearest filtered by the radius, as
    /// [`particle_normals`] has always chosen them.
    fn push(&mut self, i: usize, found: impl Iterator<Item = usize>) {
        let (points, p, k) = (self.points, &self.points[i], self.k);
        self.best.clear();
        self.best.push((0.0, i));
        for j in found.filter(|&j| j != i) {
            let d = (points[j] - p).norm_squared();
            if d <= self.r2 {
                self.best.push((d, j));
            }
        }
        // a neighbourhood within the radius is a dozen or so: an insertion sort, then the first k
        for a in 1..self.best.len() {
            let key = self.best[a];
            let mut b = a;
            while b > 0 && key < self.best[b - 1] {
                self.best[b] = self.best[b - 1];
                b -= 1;
            }
            self.best[b] = key;
        }
        self.best.truncate(k);
        let normal = if self.best.len() < 3 {
            (p - self.center).try_normalize(1e-9).unwrap_or_else(Vector3::z)
        } else {
            normal_of(points, self.best.iter().map(|b| b.1), p, &self.center)
        };
        self.out.push(normal);
    }

    /// The points before `end` not yet done have no edge: each is its only neighbour.
    fn alone_up_to(&mut self, end: usize) {
        while self.out.len() < end {
            self.push(self.out.len(), std::iter::empty());
        }
    }
}

/// The PCA normal at `p` from the neighbours `nn`, flipped away from `center`.
fn normal_of(
    points: &[Point3<f32>],
    nn: impl Iterator<Item = usize>,
    p: &Point3<f32>,
    center: &Point3<f32>,
) -> Vector3<f32> {
    orient_normal(unoriented_normal(points, nn, p), p, center)
}

/// The eigenvector of the smallest eigenvalue of the covariance of the neighbours `nn` of `p`, either sign; zero
/// where it is not defined. [`orient_normal`] makes it a normal.
pub fn unoriented_normal(points: &[Point3<f32>], nn: impl Iterator<Item = usize>, p: &Point3<f32>) -> Vector3<f32> {
    // one pass: the moments of the offsets from `p` (all within a neighbourhood's reach of it, so the covariance
    // does not come from the difference of two large sums), in f64
    let (mut count, mut sum, mut outer) = (0usize, Vector3::<f64>::zeros(), Matrix3::<f64>::zeros());
    for i in nn {
        let d = (points[i] - p).cast::<f64>();
        count += 1;
        sum += d;
        outer += d * d.transpose();
    }
    let cov = outer - sum * sum.transpose() / count.max(1) as f64;
    let n: Vector3<f32> = smallest_eigenvector(&cov).cast::<f32>();
    if n.norm() < 1e-6 || !n.iter().all(|c| c.is_finite()) { Vector3::zeros() } else { n }
}

/// An [`unoriented_normal`] of `p` as a unit normal pointing away from `center`; the direction from `center` where
/// it is zero.
pub fn orient_normal(n: Vector3<f32>, p: &Point3<f32>, center: &Point3<f32>) -> Vector3<f32> {
    let mut n = n;
    if n == Vector3::zeros() {
        n = (p - center).try_normalize(1e-9).unwrap_or_else(Vector3::z);
    }
    if n.dot(&(p - center)) < 0.0 {
        n = -n;
    }
    n.normalize()
}

/// The unit eigenvector of a symmetric 3x3 matrix's smallest eigenvalue. In closed form where that eigenvalue is
/// well apart from the others (a surface's neighbourhood: one small eigenvalue, two large): the eigenvalues by the
/// trigonometric method, the vector as the largest cross product of two rows of `A - lambda I`. Iterative
/// (nalgebra's `SymmetricEigen`) otherwise. Measured: the iterative solve was as costly as the neighbour search of
/// perception's 30-neighbour normals.
fn smallest_eigenvector(a: &Matrix3<f64>) -> Vector3<f64> {
    let iterative = || {
        let eig = SymmetricEigen::new(*a);
        let imin = (0..3).min_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j])).unwrap_or(0);
        eig.eigenvectors.column(imin).into_owned()
    };
    let q = a.trace() / 3.0;
    let b = a - Matrix3::from_diagonal_element(q);
    let p = (b.norm_squared() / 6.0).sqrt(); // trace(b b) of a symmetric b: the sum of its squared entries
    if !(p > 1e-300) {
        return iterative(); // a multiple of the identity: every direction is an eigenvector
    }
    let r = ((b / p).determinant() / 2.0).clamp(-1.0, 1.0);
    let (sin, cos) = (r.acos() / 3.0).sin_cos();
    // eigenvalues q + 2p cos(phi + 2k pi / 3), phi in [0, pi / 3]: k = 1 the smallest, q - p (cos + sqrt3 sin);
    // it is 2 sqrt3 p sin below the middle one (k = 2) and sqrt3 p (sin + sqrt3 cos) below the largest (k = 0)
    let sqrt3 = 3f64.sqrt();
    let lambda = q - p * (cos + sqrt3 * sin);
    if 2.0 * sin < 1e-3 * (sin + sqrt3 * cos) {
        return iterative(); // the two smallest nearly equal: the cross products lose their precision
    }
    let m = a - Matrix3::from_diagonal_element(lambda);
    let (r0, r1, r2) = (m.row(0).transpose(), m.row(1).transpose(), m.row(2).transpose());
    let c = [r0.cross(&r1), r0.cross(&r2), r1.cross(&r2)];
    let best = c.iter().max_by(|x, y| x.norm_squared().total_cmp(&y.norm_squared())).expect("three");
    best.try_normalize(1e-300).unwrap_or_else(iterative)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::knn::PointIndex;

    /// Seeded uniform numbers in [0, 0.05): coordinates within a 5 cm cube.
    fn uniform_5cm(mut seed: u64) -> impl FnMut() -> f32 {
        move || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 40) as f32 / (1u64 << 24) as f32 * 0.05
        }
    }

    #[test]
    fn closed_form_eigenvector_matches_the_iterative_one() {
        let mut seed = 1u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for round in 0..500 {
            // flat neighbourhoods (one small axis), near-isotropic ones, and a repeated smallest eigenvalue
            let scales = match round % 3 {
                0 => [1.0, 0.7, 0.01],
                1 => [1.0, 0.9, 0.8],
                _ => [1.0, 0.02, 0.02],
            };
            let mut cov = Matrix3::zeros();
            for _ in 0..30 {
                let d = Vector3::new(rnd() * scales[0], rnd() * scales[1], rnd() * scales[2]);
                let rot = nalgebra::Rotation3::from_euler_angles(round as f64 * 0.37, round as f64 * 0.11, 0.5);
                let d = rot * d;
                cov += d * d.transpose();
            }
            let eig = SymmetricEigen::new(cov);
            let imin = (0..3).min_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j])).unwrap();
            let want = eig.eigenvectors.column(imin).into_owned();
            let got = smallest_eigenvector(&cov);
            assert!((got.norm() - 1.0).abs() < 1e-9);
            // the same line, unless the smallest eigenvalue is (nearly) repeated, when any vector of its plane is
            let mut sorted = eig.eigenvalues.as_slice().to_vec();
            sorted.sort_by(f64::total_cmp);
            if sorted[1] - sorted[0] > 1e-2 * (sorted[2] - sorted[0]) {
                assert!(got.dot(&want).abs() > 1.0 - 1e-7, "round {round}: {got} vs {want}");
            }
            assert!((cov * got - got * sorted[0]).norm() <= 1e-6 * sorted[2].max(1e-12) + (sorted[1] - sorted[0]));
        }
    }

    #[test]
    fn the_neighbourhoods_are_the_k_d_trees() {
        let mut rnd = uniform_5cm(7);
        let pts: Vec<Point3<f32>> = (0..300).map(|_| Point3::new(rnd(), rnd(), rnd() * 0.4)).collect();
        let r2 = 0.01f32 * 0.01;
        let mut got = vec![Vec::new(); pts.len()];
        let mut normals = ParticleNormals::new(&pts, 0.01, 8).unwrap();
        crate::radius_graph::for_each_neighbourhood(&pts, 0.01, |i, found| {
            normals.push(i, found.iter().map(|&j| j as usize));
            got[i] = normals.best.iter().map(|b| b.1).collect::<Vec<usize>>();
        });
        let idx = PointIndex::new(&pts);
        let mut partial = 0;
        for (p, nn) in pts.iter().zip(&got) {
            let want: Vec<usize> = idx.knn(p, 8).into_iter().filter(|x| x.1 <= r2).map(|x| x.0).collect();
            assert_eq!(nn, &want);
            partial += usize::from(nn.len() < 8);
        }
        assert!(partial > 0 && partial < 300, "both full and radius-cut neighbourhoods are exercised");
    }

    #[test]
    fn normals_on_a_graphs_edges_are_the_searched_ones() {
        use crate::{GraphParams, Scene, edge_index};
        let mut rnd = uniform_5cm(11);
        let a: Vec<Point3<f32>> = (0..300).map(|_| Point3::new(rnd(), rnd(), rnd() * 0.4)).collect();
        let b: Vec<Point3<f32>> = (0..250).map(|_| Point3::new(rnd(), rnd(), rnd() * 0.3)).collect();
        let tool: Vec<Point3<f32>> = (0..40).map(|_| Point3::new(rnd(), rnd(), 0.02 + rnd() * 0.1)).collect();
        let scenes = [Scene { dough: &a, tool: &tool, floor: &[] }, Scene { dough: &b, tool: &tool, floor: &[] }];
        for self_loops in [true, false] {
            let params = GraphParams { self_loops, ..GraphParams::reference(0.005) };
            let ei = edge_index(&scenes, &params).unwrap();
            let mut first_node = 0;
            for (s, scene) in scenes.iter().enumerate() {
                let dough = ei.ptr[s]..ei.ptr[s] + ei.n_dough_edges[s];
                let (snd, rcv) = (&ei.senders()[dough.clone()], &ei.receivers()[dough]);
                let got = particle_normals_on_edges(scene.dough, 0.01, 8, snd, rcv, first_node).unwrap();
                assert_eq!(got, particle_normals(scene.dough, 0.01, 8).unwrap());
                // a smaller normal radius than the graph's: the edges are filtered by it
                let got = particle_normals_on_edges(scene.dough, 0.006, 8, snd, rcv, first_node).unwrap();
                assert_eq!(got, particle_normals(scene.dough, 0.006, 8).unwrap());
                first_node += (scene.dough.len() + scene.tool.len()) as i64;
            }
        }
        // edges that are not these points' or not grouped by receiver are refused
        assert!(matches!(
            particle_normals_on_edges(&a, 0.01, 8, &[0, 1], &[0], 0),
            Err(GraphError::LengthMismatch { .. })
        ));
        assert!(matches!(
            particle_normals_on_edges(&a, 0.01, 8, &[0], &[300], 0),
            Err(GraphError::OutOfRange { what: "receiver", .. })
        ));
        assert!(matches!(
            particle_normals_on_edges(&a, 0.01, 8, &[5], &[3], 10),
            Err(GraphError::OutOfRange { what: "sender", .. })
        ));
        assert!(matches!(
            particle_normals_on_edges(&a, 0.01, 8, &[1, 2, 3], &[2, 1, 2], 0),
            Err(GraphError::OutOfRange { what: "receiver order", .. })
        ));
        assert!(particle_normals_on_edges(&a, 0.01, 8, &[], &[], 0).is_ok());
    }

    #[test]
    fn sphere_normals_point_out() {
        let pts: Vec<Point3<f32>> = (0..2000)
            .map(|i| {
                let t = i as f32 * 2.399_963;
                let z = 1.0 - 2.0 * (i as f32 + 0.5) / 2000.0;
                let r = (1.0 - z * z).sqrt();
                Point3::new(r * t.cos(), r * t.sin(), z)
            })
            .collect();
        let n = pca_normals(&pts, 20, &Point3::origin());
        for (p, n) in pts.iter().zip(&n) {
            assert!(n.dot(&p.coords) > 0.98);
        }
        // 300 particles on a 3 cm sphere, the GNN's setting
        let small: Vec<Point3<f32>> = pts.iter().step_by(6).map(|p| Point3::from(p.coords * 0.03)).collect();
        let n = particle_normals(&small, 0.01, 8).unwrap();
        let good = small.iter().zip(&n).filter(|(p, n)| n.dot(&p.coords.normalize()) > 0.95).count();
        assert!(good as f32 >= 0.97 * small.len() as f32, "{good} of {}", small.len());
        assert!(matches!(particle_normals(&small, 0.0, 8), Err(GraphError::NotPositive { .. })));
        assert!(matches!(particle_normals(&small, 0.01, 2), Err(GraphError::OutOfRange { .. })));
        assert!(matches!(particle_normals(&[], 0.01, 8), Err(GraphError::Empty { .. })));
    }
}
