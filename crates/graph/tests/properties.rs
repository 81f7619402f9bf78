//! Property tests of the graph and metric invariants (issue 3): random scenes and clouds, never a panic.
use nalgebra::Point3;
use proptest::prelude::*;
use robocook_graph::metrics::{chamfer, emd};
use robocook_graph::{GraphError, GraphParams, Scene, radius_graph};

/// Uniform f32 in `lo..hi`, drawn as an integer: proptest's own f32 range sampler (1.10-1.12) trips a debug
/// assertion (`self.low - result < initial.step`, float_samplers.rs) on some seeds.
fn uniform(lo: f32, hi: f32) -> impl Strategy<Value = f32> {
    (0u32..1 << 20).prop_map(move |u| lo + (hi - lo) * u as f32 / (1u32 << 20) as f32)
}

fn cloud(max: usize, extent: f32) -> impl Strategy<Value = Vec<Point3<f32>>> {
    prop::collection::vec((uniform(-extent, extent), uniform(-extent, extent), uniform(-extent, extent)), 1..max)
        .prop_map(|v| v.into_iter().map(|(x, y, z)| Point3::new(x, y, z)).collect())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn radius_graph_invariants(
        dough in cloud(200, 0.03),
        tool in cloud(120, 0.04),
        floor in cloud(10, 0.05),
        dough_r in uniform(0.002, 0.02),
        tool_r in uniform(0.002, 0.02),
        k in 0usize..6,
        self_loops: bool,
    ) {
        let p = GraphParams { dough_radius_m: dough_r, tool_radius_m: tool_r, max_tool_neighbors: k, self_loops };
        let g = radius_graph(&Scene { dough: &dough, tool: &tool, floor: &floor }, &p).unwrap();
        let (n, f) = (dough.len(), floor.len());
        let node = |i: u32| -> Point3<f32> {
            let i = i as usize;
            if i < n { dough[i] } else if i < n + f { floor[i - n] } else { tool[i - n - f] }
        };
        let mut per_tool = vec![0usize; tool.len()];
        for e in 0..g.len() {
            let (s, r) = (g.senders[e], g.receivers[e]);
            prop_assert!((r as usize) < n, "receivers are dough");
            prop_assert!(!(n..n + f).contains(&(s as usize)), "floor particles have no edges");
            let d = (node(s) - node(r)).norm();
            if e < g.n_dough_edges {
                prop_assert!((s as usize) < n);
                prop_assert!(d <= dough_r * (1.0 + 1e-6), "dough edge of {d} > {dough_r}");
                prop_assert!(self_loops || s != r);
            } else {
                prop_assert!(s as usize >= n + f);
                prop_assert!(d <= tool_r * (1.0 + 1e-6), "tool edge of {d} > {tool_r}");
                per_tool[s as usize - n - f] += 1;
            }
        }
        // every pair within the dough radius is an edge
        let pairs = dough.iter().enumerate().flat_map(|(i, a)| dough.iter().enumerate().map(move |(j, b)| (i, j, (a - b).norm_squared())));
        let expected = pairs.filter(|&(i, j, d2)| d2 <= dough_r * dough_r && (self_loops || i != j)).count();
        prop_assert_eq!(expected, g.n_dough_edges);
        // tool particles: at most k receivers, and they are the nearest dough particles within reach
        for (t, q) in tool.iter().enumerate() {
            prop_assert!(per_tool[t] <= k);
            let mut d: Vec<f32> = dough.iter().map(|b| (b - q).norm_squared()).filter(|&d2| d2 <= tool_r * tool_r).collect();
            d.sort_by(f32::total_cmp);
            prop_assert_eq!(per_tool[t], d.len().min(k));
            let sender = (n + f + t) as u32;
            let mine: Vec<f32> = (g.n_dough_edges..g.len())
                .filter(|&e| g.senders[e] == sender)
                .map(|e| (dough[g.receivers[e] as usize] - q).norm_squared())
                .collect();
            if let (Some(worst), Some(&kth)) = (mine.iter().cloned().reduce(f32::max), d.get(per_tool[t].saturating_sub(1))) {
                prop_assert!(worst <= kth, "not the nearest: {worst} > {kth}");
            }
        }
    }

    #[test]
    fn emd_invariants(a in cloud(60, 0.05), shift in uniform(-0.01, 0.01)) {
        let b: Vec<Point3<f32>> = a.iter().rev().map(|p| Point3::new(p.y + shift, p.x, p.z * 0.5)).collect();
        let ab = emd(&a, &b).unwrap();
        let ba = emd(&b, &a).unwrap();
        prop_assert!(ab.mean_distance_m >= 0.0);
        prop_assert!((ab.mean_distance_m - ba.mean_distance_m).abs() <= 1e-9 * ab.mean_distance_m.max(1e-9));
        prop_assert!(emd(&a, &a).unwrap().mean_distance_m.abs() < 1e-12);
        // the matching is a permutation, and its cost is the reported value
        let mut seen = vec![false; a.len()];
        for &j in &ab.assignment { prop_assert!(!seen[j]); seen[j] = true; }
        let cost: f64 = ab.assignment.iter().enumerate().map(|(i, &j)| (a[i] - b[j]).norm() as f64).sum::<f64>() / a.len() as f64;
        prop_assert!((cost - ab.mean_distance_m).abs() < 1e-6 * cost.max(1e-9));
        // never below the Chamfer half of either direction
        prop_assert!(ab.mean_distance_m * (1.0 + 1e-6) + 1e-9 >= robocook_graph::metrics::one_way_mean_nearest(&a, &b));
    }

    #[test]
    fn chamfer_is_brute_force(a in cloud(150, 0.05), b in cloud(150, 0.05)) {
        let brute = |x: &[Point3<f32>], y: &[Point3<f32>]| {
            x.iter().map(|p| y.iter().map(|q| (p - q).norm() as f64).fold(f64::MAX, f64::min)).sum::<f64>() / x.len() as f64
        };
        let want = brute(&a, &b) + brute(&b, &a);
        prop_assert!((chamfer(&a, &b).unwrap() - want).abs() <= 1e-6 * want.max(1e-6));
    }

    #[test]
    fn bad_input_never_panics(
        mut a in cloud(40, 0.05),
        bad in 0usize..40,
        value in prop::sample::select(vec![f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 0.0]),
        r in prop::sample::select(vec![0.0f32, -0.01, f32::NAN, 0.01]),
    ) {
        let i = bad % a.len();
        a[i].y = value;
        let finite = value.is_finite();
        let p = GraphParams { dough_radius_m: r, tool_radius_m: 0.01, max_tool_neighbors: 4, self_loops: true };
        let g = radius_graph(&Scene { dough: &a, tool: &a, floor: &[] }, &p);
        prop_assert_eq!(g.is_ok(), finite && r > 0.0);
        let c = chamfer(&a, &a);
        prop_assert_eq!(c.is_ok(), finite);
        match emd(&a, &a[..a.len() - 1]) {
            Err(GraphError::SizeMismatch { .. }) | Err(GraphError::NonFinite { .. }) | Err(GraphError::Empty { .. }) => {}
            other => prop_assert!(false, "expected an error, got {other:?}"),
        }
        prop_assert!(robocook_graph::sampling::ball_query(&a, &a, r, 3).is_ok() == (finite && r > 0.0));
        let _ = robocook_graph::metrics::normal_chamfer(&a, &a);
        let _ = robocook_graph::sampling::poisson_disk(&a, 5, None);
        let _ = robocook_graph::fps::fps(&a, 5, 1);
    }
}
