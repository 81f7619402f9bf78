//! [`drive`]: one task's closed loop as `robocook run` shows it: the driver's loop ([`crate::driver::run_until`]) with
//! progress lines, the MCAP recording, a picture of the perceived dough after each step and the cameras' summary, and
//! Ctrl-C handling. Every task runs through it.
use crate::driver::{RunReport, Transition, perceive_with, run_until};
use crate::render::{Layer, summary_tile, write_close_up, write_summary, write_views};
use crate::state::{Event, State};
use anyhow::{Context, Result, bail};
use nalgebra::Point3;
use robocook_cell::Cell;
use robocook_core::ToolKind;
use robocook_perception::{Perception, PerceptionParams};
use robocook_planner::Planner;
use robocook_record::Recorder;
use std::cell::RefCell;
use std::path::Path;
use std::time::Instant;

/// What the person running a task asks to keep of it (`robocook run`'s `--record`, `--png`, `--json`).
#[derive(Clone, Copy, Debug, Default)]
pub struct Outputs<'a> {
    /// The MCAP file to record into.
    pub record: Option<&'a Path>,
    /// The folder for the pictures.
    pub png: Option<&'a Path>,
    /// One JSON object at the end instead of progress lines.
    pub json: bool,
}

impl<'a> Outputs<'a> {
    /// The options of [`drive`]: these outputs, and the task's own settings.
    pub fn options(
        self,
        backdrop: &'a [Point3<f32>],
        stages: &'a [ToolKind],
        perception: PerceptionParams,
        focus: Point3<f32>,
    ) -> DriveOptions<'a> {
        DriveOptions { outputs: self, backdrop, stages, perception, focus, close_ups: &[] }
    }
}

/// How [`drive`] reports and records a run.
pub struct DriveOptions<'a> {
    /// What to keep: the recording, the pictures (`stage_NN.png` after each action, the camera summary
    /// `summary.png`, the close-ups), one JSON object instead of progress lines.
    pub outputs: Outputs<'a>,
    /// Drawn grey under each stage's picture (a letter's target).
    pub backdrop: &'a [Point3<f32>],
    /// The task's stages (the dumpling's nine tools), for the progress lines: "stage k/n".
    pub stages: &'a [ToolKind],
    /// The perception's settings (the dumpling's crop box takes in the mold).
    pub perception: PerceptionParams,
    /// What the summary's camera windows centre on, world, m.
    pub focus: Point3<f32>,
    /// The tools after whose actions the pictures include a close-up of the cameras' frame around the dough,
    /// `after_<tool>.png` (the dumpling: the skin on the mold before the fold).
    pub close_ups: &'a [ToolKind],
}

impl<'a> DriveOptions<'a> {
    /// These options with close-ups after the actions of `tools` ([`DriveOptions::close_ups`]).
    pub fn with_close_ups(self, tools: &'a [ToolKind]) -> Self {
        Self { close_ups: tools, ..self }
    }
}

/// One perception of a run: the transition that led to it ("start", "action_done", "scraps_cleared"), the tool
/// last used, and the particles.
pub type PerceivedStep = (&'static str, Option<ToolKind>, Vec<Point3<f32>>);

/// A run's outcome as [`drive`] saw it.
pub struct Driven {
    /// How the loop ended.
    pub report: RunReport,
    /// Wall time of the whole run, s.
    pub wall_s: f64,
    /// Every transition as the `--json` report lists it: time, from, event, to.
    pub transitions: Vec<serde_json::Value>,
    /// Every perception: the transition that led to it ("start", "action_done", "scraps_cleared"), the tool last
    /// used, and the particles.
    pub perceived: Vec<PerceivedStep>,
    /// The last frame's camera images (the success checks look at them).
    pub last_frame: Option<robocook_core::frame::CameraFrame>,
    /// The frame perceived after each clearing of scraps, with the tool whose cut it was (the dumpling's skin check
    /// looks at the one after the circle cutter).
    pub cleared_frames: Vec<(Option<ToolKind>, robocook_core::frame::CameraFrame)>,
}

/// Runs the closed loop on `cell` with `planner`: progress lines (or none with `json`), the recording, the pictures,
/// Ctrl-C handling. A recording or picture that fails to write fails the run after it ends (the recording then
/// holds what came before).
pub fn drive(cell: &mut dyn Cell, planner: &mut dyn Planner, o: &DriveOptions<'_>) -> Result<Driven> {
    let mut perception = Perception::new(o.perception.clone())?;
    let t0 = Instant::now();
    let mut transitions = Vec::new();
    let recorder = match o.outputs.record {
        Some(p) => Some(Recorder::create(p)?),
        None => None,
    };
    let recorder = RefCell::new(recorder);
    let record_error: RefCell<Option<anyhow::Error>> = Default::default();
    let keep = |r: Result<(), robocook_record::RecordError>| {
        if let Err(e) = r {
            record_error.borrow_mut().get_or_insert(e.into());
        }
    };
    if let Some(dir) = o.outputs.png {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let png_error: RefCell<Option<anyhow::Error>> = Default::default();
    let tiles: RefCell<Vec<image::RgbImage>> = Default::default();
    let last_event: RefCell<(&'static str, Option<ToolKind>)> = RefCell::new(("start", None));
    let perceived: RefCell<Vec<PerceivedStep>> = Default::default();
    let last_frame: RefCell<Option<robocook_core::frame::CameraFrame>> = Default::default();
    let cleared_frames: RefCell<Vec<(Option<ToolKind>, robocook_core::frame::CameraFrame)>> = Default::default();
    let mut stage = 0;
    let mut perceive_frame = perceive_with(&mut perception);
    let mut perceive = |frame: &robocook_core::frame::FrameRef<'_>| {
        let p = perceive_frame(frame);
        let t = t0.elapsed().as_secs_f64();
        if let Some(r) = recorder.borrow_mut().as_mut() {
            keep(r.frame(frame, t));
            if let Ok(points) = &p {
                keep(r.particles(points, t));
            }
            if let Some(robot) = &frame.robot {
                keep(r.robot(robot, t));
            }
        }
        if let (Ok(points), false) = (&p, o.outputs.json)
            && let Some((lo, hi)) = robocook_core::point_cloud::bounds(points)
        {
            let e = hi - lo;
            eprintln!(
                "            the dough as perceived: {:.1} x {:.1} cm, {:.1} cm high, around ({:.3}, {:.3}) m",
                1e2 * e.x,
                1e2 * e.y,
                1e2 * hi.z,
                0.5 * (lo.x + hi.x),
                0.5 * (lo.y + hi.y)
            );
        }
        let (event, tool) = *last_event.borrow();
        if let Ok(points) = &p {
            perceived.borrow_mut().push((event, tool, points.clone()));
        }
        if event == "scraps_cleared" {
            cleared_frames.borrow_mut().push((tool, frame.to_frame()));
        }
        *last_frame.borrow_mut() = Some(frame.to_frame());
        if let Some(dir) = o.outputs.png {
            if let Ok(points) = &p {
                // the dough after each action (orange) over the backdrop (grey), top and side views
                let path = dir.join(format!("stage_{stage:02}.png"));
                let layers = [
                    Layer { points: o.backdrop, color: [170, 170, 170], label: "target" },
                    Layer { points, color: [230, 120, 30], label: "dough as perceived" },
                ];
                if let Err(e) = write_views(&path, &layers) {
                    png_error.borrow_mut().get_or_insert(e);
                }
            }
            if let Some(tile) = summary_tile(frame, &o.focus) {
                tiles.borrow_mut().push(tile);
            }
            // a close-up after the actions of the tools asked for, around the perceived dough
            if let ("action_done", Some(tool)) = (event, tool)
                && o.close_ups.contains(&tool)
                && let Some(centre) = p.as_ref().ok().and_then(|points| robocook_core::point_cloud::centroid(points))
            {
                let path = dir.join(format!("after_{}.png", tool.name()));
                if let Err(e) = write_close_up(&path, frame, &centre) {
                    png_error.borrow_mut().get_or_insert(e);
                }
            }
            stage += 1;
        }
        p
    };
    // Ctrl-C: the run stops at the next state (the command the cell is running finishes), the recording is
    // finished; a second Ctrl-C quits at once. (With --cell ipc, iceoryx2 catches the signal while the executive
    // waits on the cell: the wait ends as "stopped on request".)
    let interrupted = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flag = interrupted.clone();
    let _ = ctrlc::set_handler(move || {
        if flag.swap(true, std::sync::atomic::Ordering::SeqCst) {
            std::process::exit(130);
        }
        eprintln!("stopping after the current step (Ctrl-C again to quit at once)");
    });
    let stop = || interrupted.load(std::sync::atomic::Ordering::SeqCst);
    let mut acting_since = t0.elapsed();
    let report = run_until(
        cell,
        planner,
        &mut perceive,
        |t: &Transition| {
            let now = t0.elapsed();
            if let Some(r) = recorder.borrow_mut().as_mut() {
                keep(r.transition(&t.record(), now.as_secs_f64()));
            }
            match (&t.event, &t.from) {
                (Event::ActionDone, State::Acting { action }) => {
                    *last_event.borrow_mut() = ("action_done", Some(action.tool))
                }
                (Event::ScrapsCleared, _) => last_event.borrow_mut().0 = "scraps_cleared",
                _ => {}
            }
            if !o.outputs.json {
                let stage_of = |tool: ToolKind| match o.stages.iter().position(|s| *s == tool) {
                    Some(k) => format!(" (stage {}/{})", k + 1, o.stages.len()),
                    None => String::new(),
                };
                let what = if let Event::Retry(f) = &t.event {
                    format!(" again: {f}")
                } else {
                    match &t.to {
                        State::FetchingTool { action } => format!(" {}{}", action.tool.name(), stage_of(action.tool)),
                        State::Acting { action } => {
                            acting_since = now;
                            let p: Vec<String> = action.params.iter().map(|v| format!("{v:.4}")).collect();
                            format!(" {}{} [{}]", action.tool.name(), stage_of(action.tool), p.join(", "))
                        }
                        State::Lifting { .. } => {
                            format!(" (the action took {:.1} s)", (now - acting_since).as_secs_f64())
                        }
                        State::Failed { failure, .. } => format!(": {failure}"),
                        _ => String::new(),
                    }
                };
                eprintln!("[{:7.1} s] {:>17} -> {}{what}", now.as_secs_f64(), t.event.name(), t.to.name());
            }
            transitions.push(serde_json::json!({
                "t_s": now.as_secs_f64(), "from": t.from.name(), "event": t.event.name(), "to": t.to.name(),
            }));
        },
        &stop,
    )?;
    let wall_s = t0.elapsed().as_secs_f64();
    if let Some(e) = record_error.into_inner() {
        bail!("recording failed: {e:#}");
    }
    if let Some(r) = recorder.into_inner() {
        r.finish()?;
    }
    if let Some(e) = png_error.into_inner() {
        bail!("writing the pictures failed: {e:#}");
    }
    if let Some(dir) = o.outputs.png {
        write_summary(&dir.join("summary.png"), &tiles.into_inner())?;
        // the end close up, around the last perceived dough
        let last = perceived.borrow().last().and_then(|(_, _, p)| robocook_core::point_cloud::centroid(p));
        if let (Some(frame), Some(centre)) = (last_frame.borrow().as_ref(), last) {
            write_close_up(&dir.join("final.png"), &frame.as_frame_ref(), &centre)?;
        }
    }
    Ok(Driven {
        report,
        wall_s,
        transitions,
        perceived: perceived.into_inner(),
        last_frame: last_frame.into_inner(),
        cleared_frames: cleared_frames.into_inner(),
    })
}
