//! The soak (`robocook soak`): many consecutive letter replays over IPC, each against a simulated cell served by a
//! child process of its own (`robocook cell serve`), with what the executive's process holds measured after each
//! run: its resident memory, its open file descriptors, and iceoryx2's files in shared memory (`/dev/shm/iox2_*`,
//! `/tmp/iceoryx2`). The executive is the process that lives through every run, so a leak in the IPC client, the
//! perception or the loop shows in it; each cell's peak memory is reported beside it. The runs cycle through a few
//! seeds, and every run of a seed must end with the same perceived dough (its Chamfer distance and EMD to the target,
//! bit for bit): the cell and the loop are deterministic for a seed whatever ran before.
use crate::drive::Outputs;
use crate::tasks::letter::{self, Letter};
use anyhow::{Context, Result, bail};
use robocook_cell::ipc::{IpcCell, Names};
use serde::Serialize;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// What a soak runs.
#[derive(Clone, Debug)]
pub struct SoakSettings {
    /// The consecutive runs.
    pub runs: usize,
    /// The letter replayed (R or O: the letters with recorded actions the cell can replay).
    pub letter: String,
    /// The real data (None: the shipped assets).
    pub data: Option<PathBuf>,
    /// How many seeds the runs cycle through, from `seed`.
    pub seeds: u64,
    /// The first seed.
    pub seed: u64,
    /// The MPM grid spacing of the cells, m.
    pub dx: f32,
    /// The cameras' size, px.
    pub camera_size: (u32, u32),
    /// The IPC services' prefix (one per soak, so that it runs beside other cells).
    pub prefix: String,
    /// Memory growth allowed from after the first run to after the last, a fraction.
    pub max_memory_growth: f64,
}

/// One run of the soak: its result and what the executive held after it.
#[derive(Clone, Debug, Serialize)]
pub struct SoakRun {
    /// Its place in the soak, from 0.
    pub run: usize,
    /// Its cell's seed.
    pub seed: u64,
    /// The actions replayed.
    pub actions: usize,
    /// The perceived dough at the end to the letter's target: Chamfer distance and EMD, m.
    pub chamfer_m: f64,
    /// See `chamfer_m`.
    pub emd_m: f64,
    /// The executive's resident memory after the run, KiB.
    pub rss_kib: u64,
    /// The executive's open file descriptors after the run.
    pub fds: usize,
    /// iceoryx2's files in shared memory after the run and its cell's exit.
    pub shm_files: usize,
    /// The cell process's peak resident memory, KiB (0 where it could not be read).
    pub cell_peak_rss_kib: u64,
    /// The run's wall time, its cell's start and exit included, s.
    pub wall_s: f64,
}

/// A soak's runs and its verdicts.
#[derive(Clone, Debug, Serialize)]
pub struct SoakReport {
    /// The letter replayed.
    pub letter: String,
    /// The cells' grid spacing, m.
    pub dx_m: f32,
    /// The cameras' size, px.
    pub camera_size: (u32, u32),
    /// Open file descriptors before the first run.
    pub fds_before: usize,
    /// iceoryx2's files in shared memory before the first run.
    pub shm_files_before: usize,
    /// Every run, in order.
    pub runs: Vec<SoakRun>,
    /// The executive's resident memory after the first run: the median over the tenth of the runs after it, KiB.
    pub rss_after_first_kib: u64,
    /// Its memory at the end: the median over the last tenth of the runs, KiB.
    pub rss_at_end_kib: u64,
    /// The memory at the end over after the first, minus one.
    pub memory_growth: f64,
    /// The growth within the allowed.
    pub memory_flat: bool,
    /// No more open descriptors after the last run than after the first.
    pub fds_flat: bool,
    /// No more iceoryx2 files in shared memory after the last run than before the first or after it.
    pub shm_clean: bool,
    /// Every run of a seed ended with the same distances to the target, bit for bit.
    pub same_per_seed: bool,
    /// All four.
    pub passed: bool,
}

/// The process's resident memory, KiB, from `/proc/PID/status` (`VmRSS`, or `VmHWM` for the peak).
fn status_kib(pid: &str, field: &str) -> u64 {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    text.lines().find_map(|l| l.strip_prefix(field)?.trim().trim_end_matches("kB").trim().parse().ok()).unwrap_or(0)
}

/// The executive's resident memory, KiB, once mimalloc (the `robocook` program's allocator) has handed the pages it
/// keeps for reuse back to the system: what is left is what the process still holds.
fn resident_kib() -> u64 {
    // SAFETY: mi_collect takes no pointers and touches only mimalloc's own heaps (of which it frees what they no
    // longer use)
    unsafe { libmimalloc_sys::mi_collect(true) };
    status_kib("self", "VmRSS:")
}

/// The process's open file descriptors.
fn open_fds() -> usize {
    std::fs::read_dir("/proc/self/fd").map(|d| d.count()).unwrap_or(0)
}

/// iceoryx2's files: `/dev/shm/iox2_*` and everything under `/tmp/iceoryx2`, but for its machine-wide bookkeeping
/// (`*.global_mgmt`, 16 bytes made by the first node on a machine and kept for every later one, by design).
fn iceoryx2_files() -> usize {
    fn count(dir: &Path, only: Option<&str>) -> usize {
        let Ok(entries) = std::fs::read_dir(dir) else { return 0 };
        entries
            .flatten()
            .map(|e| {
                let path = e.path();
                if path.is_dir() {
                    count(&path, None)
                } else {
                    let name = e.file_name().to_string_lossy().into_owned();
                    usize::from(only.is_none_or(|p| name.starts_with(p)) && !name.ends_with(".global_mgmt"))
                }
            })
            .sum()
    }
    count(Path::new("/dev/shm"), Some("iox2_")) + count(Path::new("/tmp/iceoryx2"), None)
}

/// A cell served by a child process; killed if it is still there when dropped.
struct ServedCell {
    child: Child,
    /// Reads the cell's stderr to its end (the cell's exit) and gives it; holds the pipe until then.
    stderr: Option<std::thread::JoinHandle<String>>,
}

impl ServedCell {
    fn start(exe: &Path, s: &SoakSettings, seed: u64) -> Result<Self> {
        let mut cmd = Command::new(exe);
        cmd.args(["cell", "serve", "--letter", &s.letter, "--ipc-prefix", &s.prefix])
            .args(["--seed", &seed.to_string(), "--dx", &s.dx.to_string()])
            .args(["--camera-size", &format!("{}x{}", s.camera_size.0, s.camera_size.1)]);
        if let Some(d) = &s.data {
            cmd.arg("--data").arg(d);
        }
        let mut child = cmd
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .with_context(|| format!("starting the cell: {}", exe.display()))?;
        // the cell's lines are kept for the error that needs them; a reader thread keeps its pipe from filling
        let mut err = child.stderr.take().context("the cell's stderr")?;
        let reader = std::thread::spawn(move || {
            let mut text = String::new();
            let _ = err.read_to_string(&mut text);
            text
        });
        Ok(Self { child, stderr: Some(reader) })
    }

    /// What the cell wrote to stderr, once it has exited (killed here if it has not): the reader thread joined, so
    /// that its end of the pipe is closed before the soak counts descriptors.
    fn stderr(&mut self) -> String {
        let _ = self.child.kill();
        let _ = self.child.wait();
        self.stderr.take().and_then(|r| r.join().ok()).unwrap_or_default()
    }

    /// Waits up to `wait` for the cell to exit after a stop request; killed after that.
    fn finish(&mut self, wait: Duration) -> Result<()> {
        let t0 = Instant::now();
        while t0.elapsed() < wait {
            if let Some(status) = self.child.try_wait()? {
                let said = self.stderr();
                if !status.success() {
                    bail!("the cell exited with {status}: {said}");
                }
                return Ok(());
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        bail!("the cell did not exit within {wait:?} of the stop request: {}", self.stderr())
    }
}

impl Drop for ServedCell {
    fn drop(&mut self) {
        if matches!(self.child.try_wait(), Ok(None)) {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// One run: a cell served for it, the letter replayed over IPC, the cell stopped.
fn one_run(exe: &Path, s: &SoakSettings, names: &Names, letter: &Letter, run: usize, seed: u64) -> Result<SoakRun> {
    let t0 = Instant::now();
    let mut served = ServedCell::start(exe, s, seed)?;
    let mut ipc = match IpcCell::connect(names, Duration::from_secs(120)) {
        Ok(c) => c,
        Err(e) => bail!("run {run}: connecting to its cell: {e}; the cell said: {}", served.stderr()),
    };
    let done = letter::run(letter, &mut ipc, Outputs { record: None, png: None, json: true });
    let cell_peak_rss_kib = status_kib(&served.child.id().to_string(), "VmHWM:");
    let stopped = ipc.stop_cell();
    drop(ipc);
    let done = match done {
        Ok(d) => d,
        Err(e) => bail!("run {run} (seed {seed}): {e:#}; the cell said: {}", served.stderr()),
    };
    if let Err(f) = stopped {
        bail!("run {run}: the cell refused to stop: {f}; it said: {}", served.stderr());
    }
    served.finish(Duration::from_secs(30)).with_context(|| format!("run {run}"))?;
    Ok(SoakRun {
        run,
        seed,
        actions: done.driven.report.actions,
        chamfer_m: done.last.chamfer_m,
        emd_m: done.last.emd_m,
        rss_kib: resident_kib(),
        fds: open_fds(),
        shm_files: iceoryx2_files(),
        cell_peak_rss_kib,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

/// Runs the soak: `exe` is the `robocook` program that serves each cell; `progress` sees each run as it ends.
pub fn soak(exe: &Path, s: &SoakSettings, mut progress: impl FnMut(&SoakRun)) -> Result<SoakReport> {
    if s.runs < 2 {
        bail!("--runs: at least 2 (the first run is the baseline the others are held to)");
    }
    if s.seeds == 0 {
        bail!("--seeds: at least 1");
    }
    if !(s.max_memory_growth.is_finite() && s.max_memory_growth >= 0.0) {
        bail!("the memory growth allowed: a fraction, 0 or more");
    }
    robocook_sim::cell::check_dx(s.dx)?;
    let names = Names::with_prefix(&s.prefix)?;
    let letter = Letter::new(&s.letter, s.data.as_deref())?;
    letter.replay()?;
    let (fds_before, shm_files_before) = (open_fds(), iceoryx2_files());
    let mut runs = Vec::with_capacity(s.runs);
    for run in 0..s.runs {
        let seed = s.seed + run as u64 % s.seeds;
        let r = one_run(exe, s, &names, &letter, run, seed)?;
        progress(&r);
        runs.push(r);
    }
    let (first, last) = (&runs[0], &runs[runs.len() - 1]);
    // one sample of resident memory swings by a tenth or more from run to run without a trend, so the soak holds
    // the median of the last tenth of the runs to the median of the tenth after the first
    let k = (runs.len() / 10).max(1);
    let median = |rs: &[SoakRun]| {
        let mut v: Vec<u64> = rs.iter().map(|r| r.rss_kib).collect();
        v.sort_unstable();
        v[v.len() / 2]
    };
    let (rss_after_first_kib, rss_at_end_kib) = (median(&runs[1..=k]), median(&runs[runs.len() - k..]));
    let memory_growth = rss_at_end_kib as f64 / rss_after_first_kib.max(1) as f64 - 1.0;
    let same_per_seed = runs.iter().all(|r| {
        let f = &runs[(r.seed - s.seed) as usize];
        (r.chamfer_m.to_bits(), r.emd_m.to_bits(), r.actions) == (f.chamfer_m.to_bits(), f.emd_m.to_bits(), f.actions)
    });
    let memory_flat = memory_growth <= s.max_memory_growth;
    let fds_flat = last.fds <= first.fds;
    // what the first run's cell found left by dead processes it cleared away: the last run may hold no more than
    // the fewer of before and after the first
    let shm_clean = last.shm_files <= shm_files_before.min(first.shm_files);
    Ok(SoakReport {
        letter: letter.name.clone(),
        dx_m: s.dx,
        camera_size: s.camera_size,
        fds_before,
        shm_files_before,
        rss_after_first_kib,
        rss_at_end_kib,
        memory_growth,
        memory_flat,
        fds_flat,
        shm_clean,
        same_per_seed,
        passed: memory_flat && fds_flat && shm_clean && same_per_seed,
        runs,
    })
}
