//! `robocook eval letters`: every (planner, letter, seed) run of the letters in the simulated cell, kept in a folder
//! that an interrupted evaluation resumes from, and the paper's table made from them (Markdown, CSV, a JSON of every
//! run, a figure of the final doughs beside their targets).
//!
//! The folder: `eval.json` (the settings; another evaluation's folder is refused), `runs/<planner>_<letter>_seed<N>.json`
//! (one finished run; its final dough beside it as `..._final.npy`), and what [`write_outputs`] makes from them:
//! `table.md`, `table.csv`, `runs.json`, `letters.svg`.
use crate::tasks::letter::{LETTERS, Score};
use anyhow::{Context, Result, bail};
use nalgebra::Point3;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The planners `robocook eval letters` runs, by name.
pub const PLANNERS: [&str; 4] = ["learned", "cem-gnn", "lbfgs-gnn", "replay"];
/// The paper's other baselines, named here so that asking for one says it is not built rather than unknown.
pub const PLANNERS_TO_COME: [&str; 2] = ["cem-mpm", "rl-gnn"];
/// The settings file's format.
pub const FORMAT: &str = "robocook-eval-letters/1";

/// The paper's letters table (real dough; its "CD of normals" is its own definition, and its recognition is 100
/// people's): method, CD, EMD, CD of normals, recognised, planning time per letter (s).
pub const PAPER: [(&str, f64, f64, f64, f64, f64); 5] = [
    ("RoboCook (learned)", 0.0062, 0.0042, 0.1933, 0.90, 9.3),
    ("RoboCraft (L-BFGS + GNN)", 0.0066, 0.0044, 0.2011, 0.54, 613.7),
    ("CEM + GNN", 0.0066, 0.0045, 0.2043, 0.52, 756.0),
    ("CEM + MPM", 0.0070, 0.0046, 0.1965, 0.48, 1486.7),
    ("RL + GNN", 0.0077, 0.0064, 0.2041, 0.17, 1867.9),
];

/// What an evaluation runs: its folder holds these, and a resumed one must ask for the same.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalSettings {
    /// [`FORMAT`].
    pub format: String,
    /// The planners, by name ([`PLANNERS`]).
    pub planners: Vec<String>,
    /// The letters.
    pub letters: Vec<String>,
    /// Seeds 0..n of each (planner, letter), per planner (in `planners`' order).
    pub seeds: Vec<u32>,
    /// Everything else that changes a run (the models, the cell, the planners' settings), as `key=value` lines.
    pub run_settings: Vec<String>,
}

/// `--planners`: a comma-separated list of [`PLANNERS`], each once.
pub fn parse_planners(s: &str) -> Result<Vec<String>> {
    parse_names(s, "--planners", "planner", &PLANNERS, str::to_lowercase, |name| {
        if PLANNERS_TO_COME.contains(&name) {
            bail!(
                "--planners: {name} is one of the paper's baselines not built yet (issue 30); the planners are {}",
                PLANNERS.join(", ")
            );
        }
        Ok(())
    })
}

/// A comma-separated list of `known` names (`what`s, given by `flag`), each as `norm` writes it, each once, at
/// least one; `check` may refuse a name before it is looked up.
fn parse_names(
    s: &str,
    flag: &str,
    what: &str,
    known: &[&str],
    norm: fn(&str) -> String,
    check: impl Fn(&str) -> Result<()>,
) -> Result<Vec<String>> {
    let mut out: Vec<String> = Vec::new();
    for name in s.split(',').map(str::trim).filter(|n| !n.is_empty()) {
        let name = norm(name);
        check(&name)?;
        if !known.contains(&name.as_str()) {
            bail!("{flag}: unknown {what} '{name}'; the {what}s are {}", known.join(", "));
        }
        if !out.contains(&name) {
            out.push(name);
        }
    }
    if out.is_empty() {
        bail!("{flag}: name at least one of {}", known.join(", "));
    }
    Ok(out)
}

/// `--seeds`: one count for every planner (`3`), or per planner (`learned=3,cem-gnn=1`, a planner left out gets 1);
/// each at least 1. Returned in `planners`' order.
pub fn parse_seeds(s: &str, planners: &[String]) -> Result<Vec<u32>> {
    let count = |v: &str| -> Result<u32> {
        match v.trim().parse::<u32>() {
            Ok(0) => bail!("--seeds: at least 1 a planner, got 0"),
            Ok(n) => Ok(n),
            Err(_) => bail!("--seeds: expected N or PLANNER=N,..., got '{s}'"),
        }
    };
    if !s.contains('=') {
        let n = count(s)?;
        return Ok(vec![n; planners.len()]);
    }
    let mut out = vec![1; planners.len()];
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let (name, n) = part.split_once('=').with_context(|| format!("--seeds: expected PLANNER=N, got '{part}'"))?;
        let name = name.trim().to_lowercase();
        let Some(i) = planners.iter().position(|p| *p == name) else {
            bail!("--seeds: {name} is not one of --planners ({})", planners.join(","));
        };
        out[i] = count(n)?;
    }
    Ok(out)
}

/// How many seeds each planner runs, as `learned 3, cem-gnn 1`.
pub fn seeds_text(settings: &EvalSettings) -> String {
    settings.planners.iter().zip(&settings.seeds).map(|(p, n)| format!("{p} {n}")).collect::<Vec<_>>().join(", ")
}

/// `--letters`: a comma-separated list of [`LETTERS`] (any case), each once.
pub fn parse_letters(s: &str) -> Result<Vec<String>> {
    parse_names(s, "--letters", "letter", &LETTERS, str::to_uppercase, |_| Ok(()))
}

/// One finished run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunRow {
    /// The planner's name.
    pub planner: String,
    /// The letter.
    pub letter: String,
    /// The seed of the cell (its particles, camera noise) and of the planner's draws.
    pub seed: u32,
    /// The perceived dough before any action, to the target.
    pub initial: Score,
    /// The perceived dough at the end, to the target.
    pub last: Score,
    /// Actions taken.
    pub actions: usize,
    /// The tools that acted, in the order first used.
    pub tools: Vec<String>,
    /// The planner's decision time, all decisions together, s (0 for a replay).
    pub planning_s: f64,
    /// The run's wall time (simulation included), s.
    pub wall_s: f64,
    /// The letter whose target the final dough is nearest (Chamfer, both centred): the first recognition measure.
    pub recognised_as: String,
    /// The letter whose target's silhouette from above the final dough's overlaps most ([`recognise_by_silhouette`]):
    /// the second (empty in a run kept before it was measured; the evaluation fills it from the final dough).
    #[serde(default)]
    pub recognised_by_silhouette: String,
    /// The planner's decisions (empty for a replay).
    pub decisions: serde_json::Value,
}

impl RunRow {
    /// (before, after) of the Chamfer distance, the EMD and the CD of normals: the table's and the CSV's columns.
    fn score_pairs(&self) -> [(f64, f64); 3] {
        let (a, b) = (&self.initial, &self.last);
        [(a.chamfer_m, b.chamfer_m), (a.emd_m, b.emd_m), (a.normal_chamfer, b.normal_chamfer)]
    }
}

/// The letter whose target `last` is nearest, by the Chamfer distance with both clouds centred (a letter is told by
/// its shape, not by where on the table it lies).
pub fn recognise(last: &[Point3<f32>], targets: &[(String, Vec<Point3<f32>>)]) -> Result<String> {
    let mut best: Option<(f64, &str)> = None;
    for (name, target) in targets {
        let d = robocook_planner::learned::centred_chamfer(last, target)?;
        if best.is_none_or(|(b, _)| d < b) {
            best = Some((d, name));
        }
    }
    Ok(best.map(|(_, n)| n.to_string()).unwrap_or_default())
}

/// The pixel of [`silhouette`], m.
pub const SILHOUETTE_PIXEL_M: f32 = 0.002;
/// How far from a point its silhouette reaches, m (about the perceived particles' spacing, so that a cloud's
/// silhouette has no holes between its points).
pub const SILHOUETTE_RADIUS_M: f32 = 0.004;

/// A cloud's silhouette seen from above, centred on its mean: the [`SILHOUETTE_PIXEL_M`] pixels whose centre lies
/// within [`SILHOUETTE_RADIUS_M`] of a point, as (column, row) pixel indices.
pub fn silhouette(points: &[Point3<f32>]) -> std::collections::HashSet<(i32, i32)> {
    let n = points.len().max(1) as f32;
    let (cx, cy) = (points.iter().map(|p| p.x).sum::<f32>() / n, points.iter().map(|p| p.y).sum::<f32>() / n);
    let (px, r) = (SILHOUETTE_PIXEL_M, SILHOUETTE_RADIUS_M);
    let reach = (r / px).ceil() as i32;
    let mut out = std::collections::HashSet::new();
    for p in points {
        let (x, y) = ((p.x - cx) / px, (p.y - cy) / px);
        let (i0, j0) = (x.round() as i32, y.round() as i32);
        for i in i0 - reach..=i0 + reach {
            for j in j0 - reach..=j0 + reach {
                let (dx, dy) = ((i as f32 - x) * px, (j as f32 - y) * px);
                if dx * dx + dy * dy <= r * r {
                    out.insert((i, j));
                }
            }
        }
    }
    out
}

/// The intersection over union of two silhouettes.
pub fn silhouette_iou(a: &std::collections::HashSet<(i32, i32)>, b: &std::collections::HashSet<(i32, i32)>) -> f64 {
    let both = a.intersection(b).count();
    let either = a.len() + b.len() - both;
    if either == 0 { 0.0 } else { both as f64 / either as f64 }
}

/// The second recognition measure: the letter whose target's silhouette from above overlaps `last`'s most
/// (intersection over union, both centred, [`silhouette`]). It is an area measure, blind to heights and to how the
/// points are spread within the shape, where the Chamfer distance weighs every point's distance to the other cloud.
pub fn recognise_by_silhouette(last: &[Point3<f32>], targets: &[(String, Vec<Point3<f32>>)]) -> Result<String> {
    if last.is_empty() || last.iter().any(|p| !p.iter().all(|v| v.is_finite())) {
        bail!("the final dough is empty or has a non-finite point");
    }
    let mine = silhouette(last);
    let mut best: Option<(f64, &str)> = None;
    for (name, target) in targets {
        let iou = silhouette_iou(&mine, &silhouette(target));
        if best.is_none_or(|(b, _)| iou > b) {
            best = Some((iou, name));
        }
    }
    Ok(best.map(|(_, n)| n.to_string()).unwrap_or_default())
}

/// An evaluation's folder.
pub struct EvalDir {
    dir: PathBuf,
}

impl EvalDir {
    /// Opens (or starts) the evaluation in `dir` for `settings`: a folder holding another evaluation's settings is
    /// refused, saying what differs.
    pub fn open(dir: &Path, settings: &EvalSettings) -> Result<Self> {
        std::fs::create_dir_all(dir.join("runs")).with_context(|| format!("making {}", dir.display()))?;
        let file = dir.join("eval.json");
        if file.is_file() {
            let text = std::fs::read_to_string(&file).with_context(|| format!("reading {}", file.display()))?;
            let held: EvalSettings = serde_json::from_str(&text)
                .with_context(|| format!("{}: not an evaluation's settings", file.display()))?;
            if &held != settings {
                bail!(
                    "{} holds another evaluation ({}); resume it with its settings, or choose another --out",
                    dir.display(),
                    differences(&held, settings).join("; ")
                );
            }
        } else {
            write_atomic(&file, serde_json::to_string_pretty(settings)?.as_bytes())?;
        }
        Ok(Self { dir: dir.to_path_buf() })
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// A run's files: its row (JSON) and its final dough (npy).
    fn files(&self, planner: &str, letter: &str, seed: u32) -> (PathBuf, PathBuf) {
        let stem = self.dir.join("runs").join(format!("{planner}_{letter}_seed{seed}"));
        (stem.with_extension("json"), stem.with_file_name(format!("{planner}_{letter}_seed{seed}_final.npy")))
    }

    /// The run, if it has finished before (its JSON is written last, so a run stopped half way is not one).
    pub fn finished(&self, planner: &str, letter: &str, seed: u32) -> Result<Option<RunRow>> {
        let (file, _) = self.files(planner, letter, seed);
        if !file.is_file() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&file).with_context(|| format!("reading {}", file.display()))?;
        let row = serde_json::from_str(&text).with_context(|| format!("{}: not a finished run", file.display()))?;
        Ok(Some(row))
    }

    /// The final dough of a finished run.
    pub fn final_dough(&self, planner: &str, letter: &str, seed: u32) -> Result<Vec<Point3<f32>>> {
        let (_, file) = self.files(planner, letter, seed);
        Ok(robocook_core::io::read_npy_points(&file)?)
    }

    /// Keeps a finished run: its final dough, then its row (the mark that it is done).
    pub fn save(&self, row: &RunRow, last: &[Point3<f32>]) -> Result<()> {
        let (json, npy) = self.files(&row.planner, &row.letter, row.seed);
        robocook_core::io::write_npy_points(&npy, last).with_context(|| format!("writing {}", npy.display()))?;
        write_atomic(&json, serde_json::to_string_pretty(row)?.as_bytes())
    }
}

/// What differs between two evaluations' settings, for the refusal.
fn differences(held: &EvalSettings, asked: &EvalSettings) -> Vec<String> {
    let mut out = Vec::new();
    if held.format != asked.format {
        out.push(format!("format {} against {}", held.format, asked.format));
    }
    if held.planners != asked.planners {
        out.push(format!("planners {} against {}", held.planners.join(","), asked.planners.join(",")));
    }
    if held.letters != asked.letters {
        out.push(format!("letters {} against {}", held.letters.join(","), asked.letters.join(",")));
    }
    if held.seeds != asked.seeds {
        out.push(format!("seeds {} against {}", seeds_text(held), seeds_text(asked)));
    }
    for s in held.run_settings.iter().filter(|s| !asked.run_settings.contains(s)) {
        out.push(format!("it has {s}"));
    }
    for s in asked.run_settings.iter().filter(|s| !held.run_settings.contains(s)) {
        out.push(format!("this asks {s}"));
    }
    out
}

/// Writes `file` through a temporary beside it, so that a reader never sees half of it.
fn write_atomic(file: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = file.with_extension("partial");
    std::fs::write(&tmp, bytes).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, file).with_context(|| format!("writing {}", file.display()))
}

/// One planner's figures over its runs.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// The planner.
    pub planner: String,
    /// Runs (letters x seeds).
    pub runs: usize,
    /// Mean final Chamfer distance, m.
    pub chamfer_m: f64,
    /// Mean final EMD, m.
    pub emd_m: f64,
    /// Mean final CD of normals.
    pub normal_chamfer: f64,
    /// The share of runs whose final dough is recognised as its letter (nearest target, Chamfer).
    pub recognised: f64,
    /// The same by the silhouettes' overlap ([`recognise_by_silhouette`]).
    pub recognised_by_silhouette: f64,
    /// Mean planning time per letter, s.
    pub planning_s: f64,
}

/// Each planner's means over its runs, in the order of `planners`.
pub fn summarise(rows: &[RunRow], planners: &[String]) -> Vec<Summary> {
    planners
        .iter()
        .filter_map(|p| {
            let mine: Vec<&RunRow> = rows.iter().filter(|r| &r.planner == p).collect();
            let n = mine.len();
            if n == 0 {
                return None;
            }
            let mean = |f: &dyn Fn(&RunRow) -> f64| mine.iter().map(|r| f(r)).sum::<f64>() / n as f64;
            Some(Summary {
                planner: p.clone(),
                runs: n,
                chamfer_m: mean(&|r| r.last.chamfer_m),
                emd_m: mean(&|r| r.last.emd_m),
                normal_chamfer: mean(&|r| r.last.normal_chamfer),
                recognised: mean(&|r| f64::from(u8::from(r.recognised_as == r.letter))),
                recognised_by_silhouette: mean(&|r| f64::from(u8::from(r.recognised_by_silhouette == r.letter))),
                planning_s: mean(&|r| r.planning_s),
            })
        })
        .collect()
}

/// The tables as Markdown: the methods' means beside the paper's, then each run.
pub fn markdown(rows: &[RunRow], settings: &EvalSettings) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "Letters {} in the simulated cell, seeds {}; means over the runs. Recognised, by Chamfer: the final \
         dough is nearer its own letter's target than any other's (both centred); by silhouette: its silhouette \
         from above overlaps its own letter's target's more than any other's (intersection over union, both \
         centred). The paper's recognition is 100 people's, and its CD of normals its own definition.\n\n",
        settings.letters.join(", "),
        seeds_text(settings)
    ));
    s.push_str(
        "| method | runs | CD (m) | EMD (m) | CD of normals | recognised: Chamfer | recognised: silhouette | \
         planning per letter (s) |\n",
    );
    s.push_str("|---|---|---|---|---|---|---|---|\n");
    for m in summarise(rows, &settings.planners) {
        s.push_str(&format!(
            "| {} | {} | {:.4} | {:.4} | {:.3} | {:.2} | {:.2} | {:.2} |\n",
            m.planner,
            m.runs,
            m.chamfer_m,
            m.emd_m,
            m.normal_chamfer,
            m.recognised,
            m.recognised_by_silhouette,
            m.planning_s
        ));
    }
    for (name, cd, emd, ncd, rec, t) in PAPER {
        s.push_str(&format!("| paper: {name} | | {cd:.4} | {emd:.4} | {ncd:.4} | {rec:.2} (people) | | {t:.1} |\n"));
    }
    s.push_str(
        "\n| planner | letter | seed | CD (m) | EMD (m) | CD of normals | actions | tools | recognised as \
         (Chamfer / silhouette) | planning (s) |\n",
    );
    s.push_str("|---|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        let [(c0, c1), (e0, e1), (n0, n1)] = r.score_pairs();
        s.push_str(&format!(
            "| {} | {} | {} | {c0:.4} -> {c1:.4} | {e0:.4} -> {e1:.4} | {n0:.3} -> {n1:.3} | {} | {} | {} / {} | {:.2} |\n",
            r.planner,
            r.letter,
            r.seed,
            r.actions,
            r.tools.join(", "),
            r.recognised_as,
            r.recognised_by_silhouette,
            r.planning_s
        ));
    }
    s
}

/// Every run as a CSV row.
pub fn csv(rows: &[RunRow]) -> String {
    let mut s = String::from(
        "planner,letter,seed,initial_chamfer_m,chamfer_m,initial_emd_m,emd_m,initial_normal_chamfer,normal_chamfer,\
         actions,tools,recognised_as,recognised_by_silhouette,planning_s,wall_s\n",
    );
    for r in rows {
        let [(c0, c1), (e0, e1), (n0, n1)] = r.score_pairs();
        s.push_str(&format!(
            "{},{},{},{c0:.6},{c1:.6},{e0:.6},{e1:.6},{n0:.5},{n1:.5},{},{},{},{},{:.4},{:.2}\n",
            r.planner,
            r.letter,
            r.seed,
            r.actions,
            r.tools.join(" "),
            r.recognised_as,
            r.recognised_by_silhouette,
            r.planning_s,
            r.wall_s
        ));
    }
    s
}

/// A planner's final dough on a letter (seed 0), if it ran: what the figure draws.
pub type FinalDough<'a> = &'a dyn Fn(&str, &str) -> Option<Vec<Point3<f32>>>;

/// The figure: a row per letter, its target then each planner's final dough (seed 0) from the top, each over the
/// target in grey, one scale for all, with a legend and a 2 cm bar.
pub fn figure_svg(
    letters: &[String],
    planners: &[String],
    targets: &[(String, Vec<Point3<f32>>)],
    finals: FinalDough<'_>,
) -> String {
    const CELL: f64 = 150.0;
    const HALF_M: f64 = 0.06; // each panel shows 12 cm around the target's centre
    let (left, top) = (40.0, 40.0);
    let cols = planners.len() + 1;
    let (w, h) = (left + CELL * cols as f64 + 10.0, top + CELL * letters.len() as f64 + 50.0);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w:.0}\" height=\"{h:.0}\" font-family=\"sans-serif\" \
         font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    );
    let heads = std::iter::once("target").chain(planners.iter().map(String::as_str));
    for (c, head) in heads.enumerate() {
        s.push_str(&format!(
            "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{head}</text>\n",
            left + CELL * (c as f64 + 0.5),
            top - 12.0
        ));
    }
    let dots = |s: &mut String, points: &[Point3<f32>], centre: (f64, f64), x0: f64, y0: f64, fill: &str| {
        s.push_str(&format!("<g fill=\"{fill}\">\n"));
        for p in points {
            let x = x0 + (f64::from(p.x) - centre.0 + HALF_M) / (2.0 * HALF_M) * CELL;
            let y = y0 + (HALF_M - (f64::from(p.y) - centre.1)) / (2.0 * HALF_M) * CELL;
            s.push_str(&format!("<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"2\"/>\n"));
        }
        s.push_str("</g>\n");
    };
    for (r, letter) in letters.iter().enumerate() {
        let y0 = top + CELL * r as f64;
        s.push_str(&format!("<text x=\"12\" y=\"{:.1}\" font-size=\"16\">{letter}</text>\n", y0 + CELL / 2.0));
        let Some((_, target)) = targets.iter().find(|(n, _)| n == letter) else { continue };
        let n = target.len().max(1) as f64;
        let centre = (
            target.iter().map(|p| f64::from(p.x)).sum::<f64>() / n,
            target.iter().map(|p| f64::from(p.y)).sum::<f64>() / n,
        );
        for c in 0..cols {
            let x0 = left + CELL * c as f64;
            s.push_str(&format!(
                "<rect x=\"{x0:.1}\" y=\"{y0:.1}\" width=\"{CELL}\" height=\"{CELL}\" fill=\"none\" stroke=\"#ccc\"/>\n"
            ));
            if c == 0 {
                dots(&mut s, target, centre, x0, y0, "#555");
                continue;
            }
            dots(&mut s, target, centre, x0, y0, "#ddd");
            match finals(&planners[c - 1], letter) {
                Some(last) => dots(&mut s, &last, centre, x0, y0, "#d08a2e"),
                None => s.push_str(&format!(
                    "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" fill=\"#999\">not run</text>\n",
                    x0 + CELL / 2.0,
                    y0 + CELL / 2.0
                )),
            }
        }
    }
    let yl = top + CELL * letters.len() as f64 + 25.0;
    let bar = 0.02 / (2.0 * HALF_M) * CELL;
    s.push_str(&format!(
        "<line x1=\"{left}\" y1=\"{yl}\" x2=\"{:.1}\" y2=\"{yl}\" stroke=\"black\" stroke-width=\"2\"/>\n\
         <text x=\"{:.1}\" y=\"{:.1}\">2 cm</text>\n\
         <circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"4\" fill=\"#d08a2e\"/><text x=\"{:.1}\" y=\"{:.1}\">final dough, seed 0, from the top</text>\n\
         <circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"4\" fill=\"#ddd\"/><text x=\"{:.1}\" y=\"{:.1}\">its target</text>\n</svg>\n",
        left + bar,
        left + bar + 6.0,
        yl + 4.0,
        left + bar + 60.0,
        yl,
        left + bar + 70.0,
        yl + 4.0,
        left + bar + 290.0,
        yl,
        left + bar + 300.0,
        yl + 4.0,
    ));
    s
}

/// Writes `table.md`, `table.csv`, `runs.json` and `letters.svg` from the finished runs of `dir`.
pub fn write_outputs(
    dir: &EvalDir,
    settings: &EvalSettings,
    rows: &[RunRow],
    targets: &[(String, Vec<Point3<f32>>)],
) -> Result<()> {
    let d = dir.dir();
    write_atomic(&d.join("table.md"), markdown(rows, settings).as_bytes())?;
    write_atomic(&d.join("table.csv"), csv(rows).as_bytes())?;
    write_atomic(&d.join("runs.json"), serde_json::to_string_pretty(rows)?.as_bytes())?;
    let finals = |planner: &str, letter: &str| dir.final_dough(planner, letter, 0).ok();
    let svg = figure_svg(&settings.letters, &settings.planners, targets, &finals);
    write_atomic(&d.join("letters.svg"), svg.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> EvalSettings {
        EvalSettings {
            format: FORMAT.into(),
            planners: vec!["learned".into(), "cem-gnn".into()],
            letters: vec!["R".into(), "O".into()],
            seeds: vec![2, 2],
            run_settings: vec!["models=models/dynamics".into()],
        }
    }

    fn row(planner: &str, letter: &str, seed: u32, cd: f64, recognised: &str) -> RunRow {
        let s = |c: f64| Score { chamfer_m: c, emd_m: c / 2.0, normal_chamfer: 1.0 };
        RunRow {
            planner: planner.into(),
            letter: letter.into(),
            seed,
            initial: s(0.01),
            last: s(cd),
            actions: 2,
            tools: vec!["gripper_asym".into()],
            planning_s: 0.5,
            wall_s: 10.0,
            recognised_as: recognised.into(),
            recognised_by_silhouette: recognised.into(),
            decisions: serde_json::json!([]),
        }
    }

    #[test]
    fn the_planner_and_letter_lists_are_checked() {
        assert_eq!(parse_planners("learned, cem-gnn,learned").unwrap(), ["learned", "cem-gnn"]);
        let e = parse_planners("learned,foo").unwrap_err().to_string();
        assert!(e.contains("unknown planner 'foo'") && e.contains("cem-gnn"), "{e}");
        let e = parse_planners("rl-gnn").unwrap_err().to_string();
        assert!(e.contains("not built yet"), "{e}");
        assert!(parse_planners(" , ").is_err());
        assert_eq!(parse_letters("r,K").unwrap(), ["R", "K"]);
        assert!(parse_letters("R,Z").unwrap_err().to_string().contains("unknown letter 'Z'"));
        let planners = parse_planners("learned,cem-gnn").unwrap();
        assert_eq!(parse_seeds("3", &planners).unwrap(), [3, 3]);
        assert_eq!(parse_seeds("learned=3", &planners).unwrap(), [3, 1]);
        assert_eq!(parse_seeds("cem-gnn=2, learned=5", &planners).unwrap(), [5, 2]);
        for (bad, want) in [
            ("0", "at least 1"),
            ("rl=2", "not one of --planners"),
            ("learned=x", "expected N"),
            ("learned=0", "at least 1"),
        ] {
            let e = parse_seeds(bad, &planners).unwrap_err().to_string();
            assert!(e.contains(want), "{bad}: {e}");
        }
    }

    #[test]
    fn a_folder_resumes_its_own_evaluation_and_refuses_another() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = EvalDir::open(tmp.path(), &settings()).unwrap();
        assert!(dir.finished("learned", "R", 0).unwrap().is_none());
        let last = vec![Point3::new(0.4, -0.06, 0.01); 300];
        // a float whose shortest form the fast parser read back a bit off (serde_json's float_roundtrip mends it)
        dir.save(&row("learned", "R", 0, 0.009271307967195561 * 2.0, "R"), &last).unwrap();
        // reopened with the same settings: the run is there, bit for bit, its dough too
        let again = EvalDir::open(tmp.path(), &settings()).unwrap();
        let done = again.finished("learned", "R", 0).unwrap().expect("saved");
        assert_eq!(done, row("learned", "R", 0, 0.009271307967195561 * 2.0, "R"));
        assert_eq!(again.final_dough("learned", "R", 0).unwrap(), last);
        assert!(again.finished("learned", "R", 1).unwrap().is_none());
        // another evaluation's settings are refused, saying what differs
        let mut other = settings();
        other.seeds = vec![3, 1];
        other.run_settings = vec!["models=elsewhere".into()];
        let e = EvalDir::open(tmp.path(), &other).err().expect("refused").to_string();
        assert!(
            e.contains("another evaluation") && e.contains("seeds learned 2, cem-gnn 2 against learned 3, cem-gnn 1"),
            "{e}"
        );
        assert!(e.contains("it has models=models/dynamics") && e.contains("this asks models=elsewhere"), "{e}");
        // a run whose JSON was cut short is not taken as finished silently
        std::fs::write(tmp.path().join("runs/learned_O_seed0.json"), "{\"planner\":").unwrap();
        assert!(again.finished("learned", "O", 0).is_err());
    }

    #[test]
    fn the_table_holds_each_planner_s_means_beside_the_paper() {
        let rows = vec![
            row("learned", "R", 0, 0.006, "R"),
            row("learned", "O", 0, 0.008, "R"),
            row("cem-gnn", "R", 0, 0.007, "R"),
        ];
        let sums = summarise(&rows, &settings().planners);
        assert_eq!(sums.len(), 2);
        assert!((sums[0].chamfer_m - 0.007).abs() < 1e-12 && (sums[0].recognised - 0.5).abs() < 1e-12);
        assert_eq!((sums[1].planner.as_str(), sums[1].runs), ("cem-gnn", 1));
        let md = markdown(&rows, &settings());
        assert!(md.contains("| learned | 2 | 0.0070 | 0.0035 | 1.000 | 0.50 | 0.50 |"), "{md}");
        assert!(md.contains("| paper: RoboCook (learned) | | 0.0062 | 0.0042 |"), "{md}");
        let csv = csv(&rows);
        assert_eq!(csv.lines().count(), 4);
        assert!(csv.lines().nth(2).unwrap().starts_with("learned,O,0,0.010000,0.008000,"), "{csv}");
    }

    #[test]
    fn the_nearest_target_names_the_letter() {
        let blob = |dx: f32, spread: f32| -> Vec<Point3<f32>> {
            (0..300).map(|i| Point3::new(dx + spread * (i % 17) as f32, spread * (i / 17) as f32, 0.0)).collect()
        };
        let targets = vec![("R".to_string(), blob(0.0, 0.001)), ("O".to_string(), blob(0.0, 0.003))];
        // shifted across the table: recognised by its shape all the same
        assert_eq!(recognise(&blob(0.2, 0.0011), &targets).unwrap(), "R");
        assert_eq!(recognise(&blob(-0.1, 0.0029), &targets).unwrap(), "O");
    }

    #[test]
    fn the_most_overlapping_silhouette_names_the_letter() {
        // an L (two bars) and an O (a ring), 300 points each, 6 cm across
        let l: Vec<Point3<f32>> = (0..300)
            .map(|i| {
                let f = (i % 150) as f32 / 150.0 * 0.06;
                if i < 150 { Point3::new(0.0, f, 0.01) } else { Point3::new(f, 0.0, 0.01) }
            })
            .collect();
        let o: Vec<Point3<f32>> = (0..300)
            .map(|i| {
                let a = i as f32 / 300.0 * std::f32::consts::TAU;
                Point3::new(0.03 * a.cos(), 0.03 * a.sin(), 0.01)
            })
            .collect();
        let targets = vec![("L".to_string(), l.clone()), ("O".to_string(), o.clone())];
        let at = |c: &[Point3<f32>], dx: f32, dz: f32| -> Vec<Point3<f32>> {
            c.iter().map(|p| Point3::new(p.x + dx, p.y - 0.1, p.z + dz)).collect()
        };
        // moved across the table and raised: its silhouette is its own
        assert!((silhouette_iou(&silhouette(&l), &silhouette(&at(&l, 0.3, 0.02))) - 1.0).abs() < 1e-9);
        assert_eq!(recognise_by_silhouette(&at(&l, 0.3, 0.0), &targets).unwrap(), "L");
        assert_eq!(recognise_by_silhouette(&at(&o, -0.2, 0.01), &targets).unwrap(), "O");
        // a ring a little wider overlaps the O more than the L
        let wide: Vec<Point3<f32>> = o.iter().map(|p| Point3::new(p.x * 1.1, p.y * 1.1, p.z)).collect();
        let (with_o, with_l) =
            (silhouette_iou(&silhouette(&wide), &silhouette(&o)), silhouette_iou(&silhouette(&wide), &silhouette(&l)));
        assert!(with_o > with_l && with_o < 1.0, "{with_o} {with_l}");
        assert!(recognise_by_silhouette(&[], &targets).is_err());
    }

    #[test]
    fn the_figure_has_a_panel_per_letter_and_method_with_a_legend() {
        let target: Vec<Point3<f32>> = (0..300).map(|i| Point3::new(0.4 + 1e-4 * i as f32, -0.06, 0.01)).collect();
        let targets = vec![("R".to_string(), target.clone())];
        let finals = |p: &str, _: &str| (p == "learned").then(|| target.clone());
        let svg = figure_svg(&["R".into()], &["learned".into(), "cem-gnn".into()], &targets, &finals);
        assert_eq!(svg.matches("<rect x=").count(), 3, "target, learned, cem-gnn");
        assert!(svg.contains("not run") && svg.contains("2 cm") && svg.contains("its target"));
        // the target's column, the target under each planner's, the one final dough, the legend's two
        assert_eq!(svg.matches("<circle").count(), 300 + 2 * 300 + 300 + 2);
        assert_eq!(svg.matches("<g fill=\"#d08a2e\">").count(), 1, "one final dough");
    }
}
