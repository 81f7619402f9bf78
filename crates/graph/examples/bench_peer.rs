fn med(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}
fn main() {
    let dir = std::path::PathBuf::from(std::env::args().nth(1).unwrap());
    let sizes: Vec<usize> = std::env::var("N").map(|s| vec![s.parse().unwrap()]).unwrap_or(vec![300, 2048]);
    for n in sizes {
        let x = robocook_core::io::read_npy_points(&dir.join(format!("metrics_n{n}_x.npy"))).unwrap();
        let y = robocook_core::io::read_npy_points(&dir.join(format!("metrics_n{n}_y.npy"))).unwrap();
        let mut ts = vec![];
        let mut e = 0.0;
        for _ in 0..std::env::var("REPS").map(|s| s.parse().unwrap()).unwrap_or(7) {
            let t = std::time::Instant::now();
            e = robocook_graph::metrics::emd(&x, &y).unwrap().mean_distance_m;
            ts.push(t.elapsed().as_secs_f64() * 1e3);
        }
        let mn = ts.iter().cloned().fold(f64::MAX, f64::min);
        println!("n{n} emd {e:.7} median {:.3} ms min {mn:.3}", med(ts));
    }
}
