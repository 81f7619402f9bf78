//! The cell's end: [`serve`] answers the executive's requests with any [`Cell`] and publishes its frames and state.
use super::fault::{Fault, FaultKind, Faults, kill_self};
use super::frame::publish_frame;
use super::request::Command;
use super::{
    FramePublisher, IpcError, Names, Request, RequestKind, Response, RobotState, STATE_PERIOD, frames_service, ice,
    node, prepare, service_name,
};
use crate::{Cell, Failure};
use iceoryx2::port::server::Server;
use iceoryx2::prelude::*;
use std::time::{Duration, Instant};

/// Options of [`serve`].
#[derive(Clone, Debug)]
pub struct ServeOptions {
    /// Bytes of the first frames' shared memory (it grows by powers of two when a frame is bigger).
    pub initial_frame_bytes: usize,
    /// Print each command and how it ended, as it is answered.
    pub verbose: bool,
    /// Faults to inject, for testing the executive's handling of them ([`Fault`]); none in service.
    pub faults: Vec<Fault>,
}

impl Default for ServeOptions {
    fn default() -> Self {
        Self { initial_frame_bytes: 4 * 640 * 360 * 5, verbose: false, faults: Vec::new() }
    }
}

/// What [`serve`] did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ServeReport {
    /// Requests answered.
    pub requests: u64,
    /// Frames published.
    pub frames: u64,
    /// True when a stop request ended serving (else a termination signal).
    pub stopped_by_request: bool,
}

/// Serves `cell` over the IPC contract until a stop request or a termination signal (Ctrl-C, SIGTERM).
pub fn serve(cell: &mut dyn Cell, names: &Names, opts: &ServeOptions) -> Result<ServeReport, IpcError> {
    prepare();
    let node = node(&names.cell_node())?;
    let frames = frames_service(&node, names)?.open_or_create().map_err(ice("the frames service"))?;
    let frame_pub: FramePublisher = frames
        .publisher_builder()
        .initial_max_slice_len(opts.initial_frame_bytes)
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .create()
        .map_err(ice("the frames publisher"))?;
    let state = node
        .service_builder(&service_name(&names.state())?)
        .publish_subscribe::<RobotState>()
        .open_or_create()
        .map_err(ice("the state service"))?;
    let state_pub = state.publisher_builder().create().map_err(ice("the state publisher"))?;
    let command = node
        .service_builder(&service_name(&names.command())?)
        .request_response::<Request, Response>()
        .open_or_create()
        .map_err(ice("the command service"))?;
    let server: Server<ipc::Service, Request, (), Response, ()> =
        command.server_builder().create().map_err(ice("the command server"))?;

    let mut report = ServeReport::default();
    let mut seq = 0u64;
    let mut publish_state = |cell: &dyn Cell| -> RobotState {
        seq += 1;
        let s = RobotState::from_snapshot(&cell.robot(), seq);
        let _ = state_pub.send_copy(s);
        s
    };
    let mut last_state = Instant::now() - STATE_PERIOD;
    let mut faults = Faults::new(&opts.faults);
    loop {
        if node.wait(Duration::from_millis(1)).is_err() {
            return Ok(report); // termination request
        }
        if last_state.elapsed() >= STATE_PERIOD {
            publish_state(cell);
            last_state = Instant::now();
        }
        while let Some(req) = server.receive().map_err(ice("receiving a request"))? {
            let r = *req.payload();
            let t_cmd = Instant::now();
            let mut busy = Duration::MAX; // unless the command measures its own part
            let struck = faults.strike(RequestKind::from_code(r.kind));
            let mut outcome = None;
            for f in &struck {
                match f {
                    FaultKind::Kill => kill_self(),
                    FaultKind::Delay(d) => std::thread::sleep(*d),
                    // (a request naming no tool is left to be refused as it would be)
                    FaultKind::Grasp => {
                        if let Some(tool) = crate::ipc::tool_at(r.tool) {
                            outcome = Some(Err(Failure::GraspFailed { tool, reason: "injected fault".into() }));
                        }
                    }
                    FaultKind::Drop => {
                        // rendered and announced, never published: the executive waits for a frame that does not come
                        outcome = Some(cell.observe().map(|f| f.frame_id));
                    }
                    FaultKind::KillAfter => {}
                }
            }
            let outcome = outcome.unwrap_or_else(|| execute(cell, &r, &frame_pub, &mut report, &mut busy));
            let busy_us = busy.min(t_cmd.elapsed()).as_micros() as u64;
            let robot = publish_state(cell);
            last_state = Instant::now();
            let response = match &outcome {
                Ok(frame_id) => Response { frame_id: *frame_id, busy_us, ..Response::done(robot) },
                Err(f) => Response { busy_us, ..Response::failed(f, robot) },
            };
            if opts.verbose {
                match &outcome {
                    Ok(_) => eprintln!("cell: {:?} done", RequestKind::from_code(r.kind)),
                    Err(f) => eprintln!("cell: {:?} failed: {f}", RequestKind::from_code(r.kind)),
                }
            }
            req.send_copy(response).map_err(ice("sending a response"))?;
            report.requests += 1;
            if struck.contains(&FaultKind::KillAfter) {
                kill_self();
            }
            if r.kind == RequestKind::Stop as u32 {
                report.stopped_by_request = true;
                return Ok(report);
            }
        }
    }
}

/// Runs one request on the cell; for an observe request, the id of the frame published, and in `busy` how long the
/// cell took to render it (without publishing it).
fn execute(
    cell: &mut dyn Cell,
    r: &Request,
    frames: &FramePublisher,
    report: &mut ServeReport,
    busy: &mut Duration,
) -> Result<u64, Failure> {
    let bad = |what: String| Failure::Refused { reason: format!("the cell refused the request: {what}") };
    match r.command()? {
        Command::Observe => {
            let t = Instant::now();
            let frame = cell.observe();
            *busy = t.elapsed();
            let frame = frame?;
            publish_frame(frames, &frame).map_err(|e| bad(e.to_string()))?;
            report.frames += 1;
            Ok(frame.frame_id)
        }
        Command::Fetch(tool) => cell.fetch(tool).map(|_| 0),
        Command::PutBack => cell.put_back().map(|_| 0),
        Command::Act(action) => cell.act(&action).map(|_| 0),
        Command::Lift => cell.lift().map(|_| 0),
        Command::ClearScraps => cell.clear_scraps().map(|_| 0),
        Command::Stop => Ok(0),
    }
}
