//! The executive's end: [`IpcCell`], a [`Cell`] in another process, reached over the contract, watching that the
//! cell's process lives while it waits.
use super::frame::{header_views, read_frame};
use super::{
    FrameSubscriber, IpcError, LIVENESS_PERIOD, MAX_PARAMS, Names, Request, RequestKind, Response, RobotState,
    STATE_PERIOD, SampleUse, frames_service, ice, node, prepare, service_name, tool_index,
};
use crate::{Action, Cell, Failure};
use iceoryx2::node::NodeView;
use iceoryx2::port::client::Client;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use nalgebra::Isometry3;
use robocook_core::ToolKind;
use robocook_core::frame::{CameraFrame, FrameRef, RobotSnapshot};
use std::time::{Duration, Instant};

/// How long the client waits for each kind of command before it calls the cell unresponsive (while the cell's
/// process is alive: a dead one is noticed within [`LIVENESS_PERIOD`]).
#[derive(Clone, Copy, Debug)]
pub struct Deadlines {
    /// Observe (render and publish a frame).
    pub observe: Duration,
    /// Fetch, put back, lift.
    pub rack: Duration,
    /// One action (the simulated gripper's squeeze takes minutes on 2 cores).
    pub act: Duration,
}

impl Default for Deadlines {
    fn default() -> Self {
        Self { observe: Duration::from_secs(60), rack: Duration::from_secs(300), act: Duration::from_secs(1800) }
    }
}

/// A cell in another process, reached over the IPC contract.
pub struct IpcCell {
    node: Node<ipc::Service>,
    client: Client<ipc::Service, Request, (), Response, ()>,
    frames: FrameSubscriber,
    state: Subscriber<ipc::Service, RobotState, ()>,
    last_robot: RobotSnapshot,
    /// How long each command may take.
    pub deadlines: Deadlines,
    /// Set once the cell was found dead or unresponsive: every later command fails at once.
    lost: Option<Failure>,
    cell_node: String,
    last_busy: Duration,
}

impl IpcCell {
    /// Connects to a serving cell, waiting up to `wait` for one to appear.
    pub fn connect(names: &Names, wait: Duration) -> Result<Self, IpcError> {
        prepare();
        let node = node("robocook-executive")?;
        let t0 = Instant::now();
        // the cell creates the services; until it runs, opening fails
        let open = || -> Result<_, IpcError> {
            let command = node
                .service_builder(&service_name(&names.command())?)
                .request_response::<Request, Response>()
                .open()
                .map_err(ice("the command service"))?;
            let frames = frames_service(&node, names)?.open().map_err(ice("the frames service"))?;
            let state = node
                .service_builder(&service_name(&names.state())?)
                .publish_subscribe::<RobotState>()
                .open()
                .map_err(ice("the state service"))?;
            Ok((command, frames, state))
        };
        let (command, frames, state) = loop {
            match open() {
                Ok(s) if cell_alive(&names.cell_node()) => break s,
                _ if t0.elapsed() >= wait => {
                    return Err(IpcError::NoCell {
                        service: names.command(),
                        waited_ms: t0.elapsed().as_millis() as u64,
                    });
                }
                _ => std::thread::sleep(Duration::from_millis(20)),
            }
        };
        let client = command.client_builder().create().map_err(ice("the command client"))?;
        let frames = frames.subscriber_builder().create().map_err(ice("the frames subscriber"))?;
        let state = state.subscriber_builder().create().map_err(ice("the state subscriber"))?;
        let last_robot = RobotSnapshot { ee_pose: Isometry3::identity(), gripper_width_m: 0.0, tool: None };
        let cell_node = names.cell_node();
        let mut cell = Self {
            node,
            client,
            frames,
            state,
            last_robot,
            deadlines: Deadlines::default(),
            lost: None,
            cell_node,
            last_busy: Duration::ZERO,
        };
        // the cell publishes its state at least every STATE_PERIOD: the first one tells where the arm is
        while t0.elapsed() < wait + 4 * STATE_PERIOD {
            if cell.drain_state() {
                return Ok(cell);
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        Err(IpcError::NoCell { service: names.command(), waited_ms: t0.elapsed().as_millis() as u64 })
    }

    /// Takes the newest published state; whether there was one.
    fn drain_state(&mut self) -> bool {
        let mut got = false;
        while let Ok(Some(s)) = self.state.receive() {
            self.last_robot = s.payload().snapshot();
            got = true;
        }
        got
    }

    /// Sends one request and waits for its response, watching the cell's node. A termination request to this
    /// process (Ctrl-C, SIGTERM: iceoryx2's node catches them) ends the wait as [`Failure::Stopped`].
    fn call(&mut self, req: Request, deadline: Duration) -> Result<Response, Failure> {
        if let Some(f) = &self.lost {
            return Err(f.clone());
        }
        let t0 = Instant::now();
        let ms = || t0.elapsed().as_millis() as u64;
        let Ok(pending) = self.client.send_copy(req) else {
            return Err(self.lose(Failure::CellGone { noticed_ms: ms() }));
        };
        let mut last_check = Instant::now();
        loop {
            match pending.receive() {
                Ok(Some(r)) => {
                    let r = *r.payload();
                    self.last_robot = r.robot.snapshot();
                    self.last_busy = Duration::from_micros(r.busy_us);
                    return Ok(r);
                }
                Ok(None) => {}
                Err(_) => return Err(self.lose(Failure::CellGone { noticed_ms: ms() })),
            }
            if last_check.elapsed() >= LIVENESS_PERIOD {
                if !cell_alive(&self.cell_node) {
                    return Err(self.lose(Failure::CellGone { noticed_ms: ms() }));
                }
                if t0.elapsed() >= deadline {
                    return Err(self.lose(Failure::CellTimeout { waited_ms: ms() }));
                }
                last_check = Instant::now();
            }
            // a short sleep: the response comes within microseconds of the command's end
            if self.node.wait(Duration::from_micros(200)).is_err() {
                return Err(Failure::Stopped);
            }
        }
    }

    /// Remembers that the cell is lost: every later command fails at once with the same failure.
    fn lose(&mut self, f: Failure) -> Failure {
        self.lost = Some(f.clone());
        f
    }

    /// Asks for a frame and hands its sample, in the shared memory, to `f`.
    fn with_sample(&mut self, f: &mut SampleUse<'_>) -> Result<(), Failure> {
        let d = self.deadlines.observe;
        let r = self.call(Request { kind: RequestKind::Observe as u32, ..Request::default() }, d)?;
        if let Some(f) = r.failure() {
            return Err(f);
        }
        // the frame was published before the response was sent: it is in the subscriber's queue
        let t0 = Instant::now();
        loop {
            match self.frames.receive() {
                Ok(Some(s)) if s.user_header().frame_id == r.frame_id => {
                    return f(s.user_header(), s.payload()).map_err(|e| Failure::NoDough { reason: e.to_string() });
                }
                Ok(Some(_)) => continue, // an older frame
                Ok(None) if t0.elapsed() < Duration::from_secs(1) => std::thread::sleep(Duration::from_micros(100)),
                _ => {
                    let reason = format!("frame {} was announced but never arrived", r.frame_id);
                    return Err(Failure::NoDough { reason });
                }
            }
        }
    }

    /// Sends a request whose response carries no data.
    fn command(&mut self, req: Request, deadline: Duration) -> Result<(), Failure> {
        match self.call(req, deadline)?.failure() {
            None => Ok(()),
            Some(f) => Err(f),
        }
    }

    /// How long the cell itself spent on the last command it answered (for an observe: rendering the frame, not
    /// sending it): the rest of a command's time is the IPC's.
    pub fn last_busy(&self) -> Duration {
        self.last_busy
    }

    /// Asks the cell to stop serving.
    pub fn stop_cell(&mut self) -> Result<(), Failure> {
        let d = self.deadlines.rack;
        self.command(Request { kind: RequestKind::Stop as u32, ..Request::default() }, d)
    }
}

/// Whether a node named `cell_node` is alive.
fn cell_alive(cell_node: &str) -> bool {
    let mut alive = false;
    let _ = Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::Alive(view) = &state
            && view.details().as_ref().is_some_and(|d| d.name().as_str() == cell_node)
        {
            alive = true;
            return CallbackProgression::Stop;
        }
        CallbackProgression::Continue
    });
    alive
}

impl Cell for IpcCell {
    fn observe(&mut self) -> Result<CameraFrame, Failure> {
        let mut frame = None;
        self.with_sample(&mut |header, payload| {
            frame = Some(read_frame(header, payload)?);
            Ok(())
        })?;
        frame.ok_or_else(|| Failure::NoDough { reason: "no frame".into() })
    }

    fn observe_with(&mut self, use_frame: &mut dyn FnMut(&FrameRef<'_>)) -> Result<(), Failure> {
        self.with_sample(&mut |header, payload| {
            let mut spill = Vec::new();
            let views = header_views(header, payload, &mut spill)?;
            let frame = FrameRef {
                timestamp_s: header.timestamp_s,
                frame_id: header.frame_id,
                views,
                robot: (header.has_robot != 0).then(|| header.robot.snapshot()),
            };
            use_frame(&frame);
            Ok(())
        })
    }

    fn robot(&self) -> RobotSnapshot {
        self.last_robot.clone()
    }

    fn fetch(&mut self, tool: ToolKind) -> Result<(), Failure> {
        let d = self.deadlines.rack;
        self.command(
            Request { kind: RequestKind::Fetch as u32, tool: tool_index(tool) as u32, ..Request::default() },
            d,
        )
    }

    fn put_back(&mut self) -> Result<(), Failure> {
        let d = self.deadlines.rack;
        self.command(Request { kind: RequestKind::PutBack as u32, ..Request::default() }, d)
    }

    fn act(&mut self, action: &Action) -> Result<(), Failure> {
        if action.params.len() > MAX_PARAMS {
            let reason = format!("{} parameters, the IPC carries at most {MAX_PARAMS}", action.params.len());
            return Err(Failure::ActionFailed { tool: Some(action.tool), reason });
        }
        let mut req = Request {
            kind: RequestKind::Act as u32,
            tool: tool_index(action.tool) as u32,
            n_params: action.params.len() as u32,
            ..Request::default()
        };
        req.params[..action.params.len()].copy_from_slice(&action.params);
        let d = self.deadlines.act;
        self.command(req, d)
    }

    fn lift(&mut self) -> Result<(), Failure> {
        let d = self.deadlines.rack;
        self.command(Request { kind: RequestKind::Lift as u32, ..Request::default() }, d)
    }

    fn clear_scraps(&mut self) -> Result<(), Failure> {
        // a person's job in a real cell: the action's deadline
        let d = self.deadlines.act;
        self.command(Request { kind: RequestKind::ClearScraps as u32, ..Request::default() }, d)
    }
}
