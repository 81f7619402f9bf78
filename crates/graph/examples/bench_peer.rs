//! Times robocook-graph on the exact inputs of the Python peers (`bench/graph.sh` runs it beside them):
//! `cargo run --release -p robocook-graph --example bench_peer -- DIR [REPEATS]`, DIR holding the peers' DUMP_INPUTS.
//! Prints one JSON line of medians: per graph in microseconds, per metric pair in milliseconds.
use nalgebra::Point3;
use robocook_core::io::{npy_f32_from_bytes, read_npy_points};
use robocook_graph::metrics::{chamfer, emd};
use robocook_graph::{GraphParams, Scene, radius_graph, radius_graph_batch};
use std::path::Path;
use std::time::Instant;

/// The allocator the Python module ships (`robocook-pybridge`), so that the Rust and Python figures compare: with
/// glibc's, the kept graphs' pages go back to the OS when a batch is dropped and are faulted in again by the next
/// (measured: keeping the 64 graphs cost ~20% with glibc, nothing with mimalloc or with glibc's trimming off).
#[global_allocator]
static ALLOC: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time<T>(reps: usize, mut f: impl FnMut() -> T) -> f64 {
    f(); // warm-up
    median(
        (0..reps)
            .map(|_| {
                let t = Instant::now();
                std::hint::black_box(f());
                t.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

fn batch(path: &Path) -> Vec<Vec<Point3<f32>>> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let (shape, v) = npy_f32_from_bytes(&bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(shape.len(), 3, "{}: expected (B, N, 3)", path.display());
    v.chunks(shape[1] * 3).map(|c| c.chunks(3).map(|p| Point3::new(p[0], p[1], p[2])).collect()).collect()
}

fn main() {
    let mut args = std::env::args().skip(1);
    let dir = std::path::PathBuf::from(args.next().expect("usage: bench_peer DIR [REPEATS]"));
    let reps: usize = args.next().map_or(15, |s| s.parse().expect("REPEATS is a number"));
    let dough = batch(&dir.join("graph_dough_64x300x3.npy"));
    let tool = batch(&dir.join("graph_tool_64x200x3.npy"));
    // the peer's graph: r = 0.0155 both ways, 4 tool neighbours, self-loops removed
    let p = GraphParams { dough_radius_m: 0.0155, tool_radius_m: 0.0155, max_tool_neighbors: 4, self_loops: false };
    let scenes: Vec<Scene<'_>> =
        dough.iter().zip(&tool).map(|(d, t)| Scene { dough: d, tool: t, floor: &[] }).collect();
    // The batch's graphs are kept until it ends, as the peer keeps its outputs.
    let one = time(reps, || scenes.iter().map(|s| radius_graph(s, &p).unwrap()).collect::<Vec<_>>());
    let par = time(reps, || radius_graph_batch(&scenes, &p).unwrap());
    let g0 = radius_graph(&scenes[0], &p).unwrap();
    let edges: usize = scenes.iter().map(|s| radius_graph(s, &p).unwrap().n_dough_edges).sum();
    let mut out = format!(
        "{{\"bench\": \"robocook-graph\", \"repeats\": {reps}, \"radius_graph\": {{\"per_graph_us\": {:.2}, \"batch_parallel_per_graph_us\": {:.2}, \"mean_dd_edges\": {:.1}, \"graph0_tool_edges\": {}}}",
        one / 64.0 * 1e6,
        par / 64.0 * 1e6,
        edges as f64 / 64.0,
        g0.len() - g0.n_dough_edges
    );
    for n in [300, 2048] {
        let x = read_npy_points(&dir.join(format!("metrics_n{n}_x.npy"))).expect("metrics input");
        let y = read_npy_points(&dir.join(format!("metrics_n{n}_y.npy"))).expect("metrics input");
        let reps_n = if n > 1000 { reps.min(7) } else { reps };
        let cd = time(reps_n, || chamfer(&x, &y).unwrap());
        let em = time(reps_n, || emd(&x, &y).unwrap().mean_distance_m);
        out += &format!(
            ", \"n{n}\": {{\"chamfer_ms\": {:.4}, \"chamfer_m\": {:.7}, \"emd_ms\": {:.3}, \"emd_m\": {:.7}}}",
            cd * 1e3,
            chamfer(&x, &y).unwrap(),
            em * 1e3,
            emd(&x, &y).unwrap().mean_distance_m
        );
    }
    out += &format!(", \"threads\": {}}}", rayon::current_num_threads());
    println!("{out}");
}
