//! `robocook soak`: many consecutive letter replays over IPC, each against a cell of its own, the executive's
//! memory, descriptors and shared memory measured after each ([`crate::soak`]).
use super::args::parse_size;
use crate::soak::{SoakSettings, soak};
use anyhow::{Context, Result, bail};
use clap::Args;
use std::path::PathBuf;

/// `robocook soak`'s arguments.
#[derive(Args, Debug)]
pub struct SoakArgs {
    /// The consecutive runs.
    #[arg(long, default_value_t = 100)]
    runs: usize,
    /// The letter replayed: R or O (the letters whose recorded actions the cell replays).
    #[arg(long, default_value = "R")]
    letter: String,
    /// The real RoboCook data (default: $ROBOCOOK_REAL_DATA, else the shipped assets/robocook-real).
    #[arg(long)]
    data: Option<PathBuf>,
    /// How many seeds the runs cycle through (from --seed); every run of a seed must end the same.
    #[arg(long, default_value_t = 2)]
    seeds: u64,
    /// The first seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The cells' MPM grid spacing, m (coarse, so that a run takes seconds).
    #[arg(long, default_value_t = 0.008)]
    dx: f32,
    /// The cameras' size, WIDTHxHEIGHT.
    #[arg(long, default_value = "160x90", value_parser = parse_size)]
    camera_size: (u32, u32),
    /// The memory growth allowed, %: the median resident memory of the last tenth of the runs against that of the
    /// tenth after the first.
    #[arg(long, default_value_t = 5.0)]
    max_memory_growth: f64,
    /// Prefix of the cells' IPC services (default: robocook-soak-PID).
    #[arg(long)]
    ipc_prefix: Option<String>,
    /// Write the report here as JSON (every run's figures).
    #[arg(long, value_name = "FILE.json")]
    out: Option<PathBuf>,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

/// Runs the subcommand: exits with an error when a verdict fails.
pub fn run(a: SoakArgs) -> Result<()> {
    let exe = std::env::current_exe().context("the robocook program's path (each run's cell is served by it)")?;
    let settings = SoakSettings {
        runs: a.runs,
        letter: a.letter.clone(),
        data: a.data.clone(),
        seeds: a.seeds,
        seed: a.seed,
        dx: a.dx,
        camera_size: a.camera_size,
        prefix: a.ipc_prefix.clone().unwrap_or_else(|| format!("robocook-soak-{}", std::process::id())),
        max_memory_growth: a.max_memory_growth / 100.0,
    };
    let bar = indicatif::ProgressBar::new(a.runs as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("soak {bar:30} {pos}/{len} runs, {elapsed} ({eta} left) {msg}")
            .expect("a valid template"),
    );
    if a.json {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let report = soak(&exe, &settings, |r| {
        bar.set_message(format!("run {}: {:.1} s, {} KiB", r.run, r.wall_s, r.rss_kib));
        bar.inc(1);
    });
    bar.finish_and_clear();
    let report = report?;
    let (first, last) = (&report.runs[0], &report.runs[report.runs.len() - 1]);
    if a.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        let mark = |ok: bool| if ok { "ok" } else { "FAILED" };
        println!(
            "| run | seed | actions | Chamfer (m) | EMD (m) | executive RSS (KiB) | fds | iceoryx2 files | cell peak RSS (KiB) | s |"
        );
        println!("|---|---|---|---|---|---|---|---|---|---|");
        let shown: Vec<_> = report.runs.iter().filter(|r| r.run < 3 || r.run + 3 >= report.runs.len()).collect();
        for r in shown {
            println!(
                "| {} | {} | {} | {:.6} | {:.6} | {} | {} | {} | {} | {:.1} |",
                r.run,
                r.seed,
                r.actions,
                r.chamfer_m,
                r.emd_m,
                r.rss_kib,
                r.fds,
                r.shm_files,
                r.cell_peak_rss_kib,
                r.wall_s
            );
        }
        println!(
            "soak of letter {} over IPC, {} runs (dx {} m, {}x{} cameras): memory {} -> {} KiB (the medians of the \
             tenth of the runs after the first and of the last tenth; {:+.2}%, at most {:+.1}%): {}; descriptors {} before, {} after the first, {} after the last: {}; iceoryx2 files {} before, \
             {} after: {}; every run of a seed the same: {}",
            report.letter,
            report.runs.len(),
            report.dx_m,
            report.camera_size.0,
            report.camera_size.1,
            report.rss_after_first_kib,
            report.rss_at_end_kib,
            100.0 * report.memory_growth,
            a.max_memory_growth,
            mark(report.memory_flat),
            report.fds_before,
            first.fds,
            last.fds,
            mark(report.fds_flat),
            report.shm_files_before,
            last.shm_files,
            mark(report.shm_clean),
            mark(report.same_per_seed),
        );
    }
    // written after the report is printed, so that a --out that cannot be written loses none of it
    if let Some(out) = &a.out {
        std::fs::write(out, serde_json::to_string_pretty(&report)? + "\n")
            .with_context(|| format!("writing --out {}", out.display()))?;
    }
    if !report.passed {
        bail!("the soak failed (see above)");
    }
    Ok(())
}
