//! Wall time of one whole action of each kind in the cell at the real dough's scale (the real initial block, 4 mm
//! cells unless `DX` says otherwise, 2 threads unless `RAYON_NUM_THREADS` says otherwise): the tool fetched first
//! (not timed), then the action from over the dough back to over the dough, the MPM substeps it ran and their mean
//! cost. Prints a table. `cargo run --release -p robocook-sim --example bench_actions [-- KIND...]`, KIND one of
//! grip, press, roll, cut, carry (all by default).
use robocook_core::ToolKind;
use robocook_sim::Material;
use robocook_sim::cell::SimCell;
use std::time::Instant;

fn main() {
    let dx: f32 = std::env::var("DX").ok().and_then(|s| s.parse().ok()).unwrap_or(0.004);
    let kinds: Vec<String> = std::env::args().skip(1).collect();
    let all = [
        ("grip", ToolKind::GripperSymRod, vec![0.0, std::f32::consts::FRAC_PI_4, 0.01]),
        ("press", ToolKind::PressSquare, vec![0.0, 0.0, 0.012]),
        ("roll", ToolKind::RollerLarge, vec![0.0, 0.0, 0.015, 0.0]),
        ("cut", ToolKind::CutterPlanar, vec![0.01, 0.0]),
        ("carry", ToolKind::SpatulaLarge, vec![0.0, -0.04]),
    ];
    println!("{:<7}{:<18}{:>10}{:>10}{:>14}{:>12}", "kind", "tool", "wall s", "substeps", "ms/substep", "particles");
    for (kind, tool, params) in all {
        if !kinds.is_empty() && !kinds.iter().any(|k| k == kind) {
            continue;
        }
        let mut cell = SimCell::new(Material::builtin("dough").expect("shipped"), dx, 0, (64, 36)).expect("cell");
        cell.fetch(tool).expect("fetch");
        let t = Instant::now();
        let record = cell.act(&params, |_, _| ()).expect("act");
        let wall = t.elapsed().as_secs_f64();
        println!(
            "{kind:<7}{:<18}{wall:>10.2}{:>10}{:>14.2}{:>12}",
            tool.name(),
            record.substeps,
            1e3 * wall / record.substeps.max(1) as f64,
            cell.dough().positions().len()
        );
        // DUMP=PREFIX writes the final particles to PREFIX_KIND.f32 (N x 3 little-endian f32), to compare settings
        if let Ok(prefix) = std::env::var("DUMP") {
            let bytes: Vec<u8> =
                cell.dough().positions().iter().flat_map(|p| p.iter().flat_map(|v| v.to_le_bytes())).collect();
            std::fs::write(format!("{prefix}_{kind}.f32"), bytes).expect("write the particles");
        }
    }
}
