//! The cell's IPC contract over iceoryx2 shared memory (`docs/ipc.md`): a cell process serves any [`Cell`] with
//! [`serve`]; the executive talks to it through [`IpcCell`], itself a [`Cell`], so that nothing above the trait
//! knows which one it drives.
//!
//! Three services, named as in `shared/DESIGN.md`:
//! - [`FRAMES`], publish-subscribe of byte slices with a [`FrameHeader`]: the four RGB-D images of one instant,
//!   depth (u16 millimetres, little-endian) then colour (RGB8) per camera at the offsets the header gives. The cell
//!   writes them straight into the shared memory the executive reads.
//! - [`STATE`], publish-subscribe of [`RobotState`]: published after every command and at least every
//!   [`STATE_PERIOD`] while the cell waits.
//! - [`COMMAND`], request-response of [`Request`] / [`Response`]: every request gets one response, done or the
//!   failure with its reason. An observe request's response names the frame id published just before it.
//!
//! Liveness: the cell's iceoryx2 node is named [`CELL_NODE`]. While it waits for a response the client checks every
//! [`LIVENESS_PERIOD`] that such a node is alive, so a killed cell is reported ([`Failure::CellGone`]) within that
//! period (iceoryx2 sees a dead process by its released node lock, also while it is a zombie); a cell that lives
//! but does not answer within the command's deadline is [`Failure::CellTimeout`]. Both sides remove the stale
//! resources of dead nodes when they start, so a run after a crash needs no manual clean-up.
use crate::cell::Cell;
use crate::state::{Action, Failure};
use iceoryx2::node::NodeView;
use iceoryx2::port::client::Client;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use robocook_core::ToolKind;
use robocook_core::frame::{CameraFrame, CameraIntrinsics, FrameRef, RobotSnapshot, ViewRef};
use std::time::{Duration, Instant};

/// Frames service.
pub const FRAMES: &str = "robocook/cell/frames";
/// Robot-state service.
pub const STATE: &str = "robocook/cell/state";
/// Command service.
pub const COMMAND: &str = "robocook/cell/command";
/// The name of the cell's iceoryx2 node, which the client watches.
pub const CELL_NODE: &str = "robocook-cell";

/// The services' and the cell node's names: [`FRAMES`], [`STATE`], [`COMMAND`] and [`CELL_NODE`] under the default
/// prefix `robocook`; another prefix runs a second cell (or a test) beside the first without crossing wires.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Names {
    prefix: String,
}

impl Default for Names {
    fn default() -> Self {
        Self { prefix: "robocook".into() }
    }
}

impl Names {
    /// Names under `prefix` (letters, digits, `-` and `_`).
    pub fn with_prefix(prefix: &str) -> Result<Self, IpcError> {
        let ok = !prefix.is_empty() && prefix.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
        if !ok {
            return Err(IpcError::BadPrefix { prefix: prefix.into() });
        }
        Ok(Self { prefix: prefix.into() })
    }

    /// The frames service.
    pub fn frames(&self) -> String {
        format!("{}/cell/frames", self.prefix)
    }

    /// The robot-state service.
    pub fn state(&self) -> String {
        format!("{}/cell/state", self.prefix)
    }

    /// The command service.
    pub fn command(&self) -> String {
        format!("{}/cell/command", self.prefix)
    }

    /// The cell's node.
    pub fn cell_node(&self) -> String {
        format!("{}-cell", self.prefix)
    }
}
/// Cameras a frame can carry.
pub const MAX_VIEWS: usize = 8;
/// Parameters an action can carry.
pub const MAX_PARAMS: usize = 16;
/// The longest failure reason carried, bytes (longer ones are cut at a character boundary).
pub const MAX_REASON: usize = 480;
/// The cell publishes its state at least this often while it waits for commands.
pub const STATE_PERIOD: Duration = Duration::from_millis(100);
/// The client checks the cell's node this often while it waits for a response.
pub const LIVENESS_PERIOD: Duration = Duration::from_millis(100);

/// A rigid pose: translation, m, and rotation as a unit quaternion (x, y, z, w).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
pub struct Pose {
    /// Translation, m.
    pub translation: [f32; 3],
    /// Rotation (x, y, z, w).
    pub rotation_xyzw: [f32; 4],
}

impl From<&Isometry3<f32>> for Pose {
    fn from(p: &Isometry3<f32>) -> Self {
        let q = p.rotation.quaternion();
        Self { translation: p.translation.vector.into(), rotation_xyzw: [q.i, q.j, q.k, q.w] }
    }
}

impl Pose {
    /// As an isometry (the quaternion normalised).
    pub fn isometry(&self) -> Isometry3<f32> {
        let [x, y, z, w] = self.rotation_xyzw;
        let q = UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z));
        Isometry3::from_parts(Translation3::from(self.translation), q)
    }
}

/// The robot's state.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
pub struct RobotState {
    /// `world_from_ee`.
    pub ee_pose: Pose,
    /// Gripper opening, m.
    pub gripper_width_m: f32,
    /// The tool held: its catalogue index, or -1.
    pub tool: i32,
    /// Counts the states published.
    pub seq: u64,
}

impl RobotState {
    fn from_snapshot(r: &RobotSnapshot, seq: u64) -> Self {
        let tool = r.tool.map_or(-1, |t| tool_index(t) as i32);
        Self { ee_pose: Pose::from(&r.ee_pose), gripper_width_m: r.gripper_width_m, tool, seq }
    }

    /// As the executive's snapshot (an unknown tool index reads as none).
    pub fn snapshot(&self) -> RobotSnapshot {
        let tool = usize::try_from(self.tool).ok().and_then(|i| ToolKind::ALL.get(i).copied());
        RobotSnapshot { ee_pose: self.ee_pose.isometry(), gripper_width_m: self.gripper_width_m, tool }
    }
}

/// One camera of a frame: where its images lie in the payload.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
pub struct ViewHeader {
    /// The camera's name, UTF-8, zero-padded.
    pub name: [u8; 16],
    /// Image width and height, px.
    pub size: [u32; 2],
    /// fx, fy, cx, cy, px.
    pub intrinsics: [f32; 4],
    /// `world_from_camera` (optical frame).
    pub world_from_camera: Pose,
    /// Byte offset of the depth image (u16 little-endian, mm, row-major) in the payload.
    pub depth_offset: u64,
    /// Byte offset of the colour image (RGB8, row-major) in the payload.
    pub color_offset: u64,
}

/// The header of a frame sample.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
pub struct FrameHeader {
    /// Sequence number.
    pub frame_id: u64,
    /// Time of capture, s.
    pub timestamp_s: f64,
    /// Cameras in use (the first `n_views` of `views`).
    pub n_views: u32,
    /// 1 when `robot` holds the robot's state at the frame's instant.
    pub has_robot: u32,
    /// The robot at the frame's instant.
    pub robot: RobotState,
    /// The cameras.
    pub views: [ViewHeader; MAX_VIEWS],
}

/// What a request asks for.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RequestKind {
    /// Publish a frame of the cameras.
    Observe = 1,
    /// Fetch `tool` from its rack slot.
    Fetch = 2,
    /// Put the held tool back.
    PutBack = 3,
    /// Run an action with the held tool.
    Act = 4,
    /// Lift the held tool clear of the cameras.
    Lift = 5,
    /// Stop serving (the cell answers, then exits).
    Stop = 6,
    /// Clear the scraps of the last cut off the table.
    ClearScraps = 7,
}

/// A command.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
pub struct Request {
    /// A [`RequestKind`].
    pub kind: u32,
    /// The tool's catalogue index (fetch, act).
    pub tool: u32,
    /// Parameters in use.
    pub n_params: u32,
    /// The action's parameters (act).
    pub params: [f32; MAX_PARAMS],
}

/// The answer to one request.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
pub struct Response {
    /// 0: done; else the failure's code ([`failure_code`]).
    pub failure: u32,
    /// The tool the failure names (catalogue index).
    pub tool: u32,
    /// For an observe request: the frame published.
    pub frame_id: u64,
    /// For a timeout failure: how long the cell waited, ms.
    pub waited_ms: u64,
    /// How long the cell itself spent on the command (rendering a frame, running an action), us.
    pub busy_us: u64,
    /// The robot after the command.
    pub robot: RobotState,
    /// The failure's reason: UTF-8, `reason_len` bytes.
    pub reason: [u8; MAX_REASON],
    /// Bytes of `reason` in use.
    pub reason_len: u32,
}

impl Default for Response {
    fn default() -> Self {
        Self {
            failure: 0,
            tool: 0,
            frame_id: 0,
            waited_ms: 0,
            busy_us: 0,
            robot: RobotState::default(),
            reason: [0; MAX_REASON],
            reason_len: 0,
        }
    }
}

fn tool_index(t: ToolKind) -> usize {
    ToolKind::ALL.iter().position(|&x| x == t).expect("every tool is in the catalogue")
}

fn tool_at(i: u32) -> Option<ToolKind> {
    ToolKind::ALL.get(i as usize).copied()
}

/// The wire code of a failure (0 is reserved for done).
pub fn failure_code(f: &Failure) -> u32 {
    match f {
        Failure::NoDough { .. } => 1,
        Failure::ToolMissing { .. } => 2,
        Failure::GraspFailed { .. } => 3,
        Failure::Unreachable { .. } => 4,
        Failure::ActionFailed { .. } => 5,
        Failure::CellTimeout { .. } => 6,
        Failure::PlanFailed { .. } => 7,
        Failure::Stopped => 8,
        Failure::CellGone { .. } => 9,
    }
}

impl Response {
    fn done(robot: RobotState) -> Self {
        Self { robot, ..Self::default() }
    }

    fn failed(f: &Failure, robot: RobotState) -> Self {
        let (tool, reason, waited_ms) = match f {
            Failure::NoDough { reason } | Failure::Unreachable { reason } | Failure::PlanFailed { reason } => {
                (None, reason.as_str(), 0)
            }
            Failure::ToolMissing { tool } => (Some(*tool), "", 0),
            Failure::GraspFailed { tool, reason } | Failure::ActionFailed { tool, reason } => {
                (Some(*tool), reason.as_str(), 0)
            }
            Failure::CellTimeout { waited_ms } | Failure::CellGone { noticed_ms: waited_ms } => (None, "", *waited_ms),
            Failure::Stopped => (None, "", 0),
        };
        let mut r = Self { failure: failure_code(f), waited_ms, robot, ..Self::default() };
        r.tool = tool.map_or(0, |t| tool_index(t) as u32);
        let mut n = reason.len().min(MAX_REASON);
        while !reason.is_char_boundary(n) {
            n -= 1;
        }
        r.reason[..n].copy_from_slice(&reason.as_bytes()[..n]);
        r.reason_len = n as u32;
        r
    }

    /// The failure this response carries, `None` when done.
    pub fn failure(&self) -> Option<Failure> {
        let n = (self.reason_len as usize).min(MAX_REASON);
        let reason = String::from_utf8_lossy(&self.reason[..n]).into_owned();
        let tool = || tool_at(self.tool).unwrap_or(ToolKind::ALL[0]);
        Some(match self.failure {
            0 => return None,
            1 => Failure::NoDough { reason },
            2 => Failure::ToolMissing { tool: tool() },
            3 => Failure::GraspFailed { tool: tool(), reason },
            4 => Failure::Unreachable { reason },
            5 => Failure::ActionFailed { tool: tool(), reason },
            6 => Failure::CellTimeout { waited_ms: self.waited_ms },
            8 => Failure::Stopped,
            9 => Failure::CellGone { noticed_ms: self.waited_ms },
            code => Failure::PlanFailed { reason: format!("the cell answered failure code {code}: {reason}") },
        })
    }
}

/// Why the IPC could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// An iceoryx2 call failed.
    #[error("iceoryx2: {what}: {detail}")]
    Iceoryx {
        /// What was being done.
        what: &'static str,
        /// iceoryx2's error.
        detail: String,
    },
    /// No cell served the services in time.
    #[error("no cell is serving {service} (waited {waited_ms} ms): start one with `robocook cell serve`")]
    NoCell {
        /// The command service looked for.
        service: String,
        /// How long the client waited, ms.
        waited_ms: u64,
    },
    /// The service names' prefix is not usable.
    #[error("IPC prefix '{prefix}': use letters, digits, - and _")]
    BadPrefix {
        /// The prefix given.
        prefix: String,
    },
    /// A frame does not fit the contract.
    #[error("frame {frame_id}: {reason}")]
    BadFrame {
        /// The frame.
        frame_id: u64,
        /// What is wrong.
        reason: String,
    },
}

fn ice<E: std::fmt::Debug>(what: &'static str) -> impl FnOnce(E) -> IpcError {
    move |e| IpcError::Iceoryx { what, detail: format!("{e:?}") }
}

/// Quietens iceoryx2's own logging (it warns when no config file exists) unless `IOX2_LOG_LEVEL` says otherwise,
/// and removes what dead nodes left behind.
fn prepare() {
    set_log_level_from_env_or(LogLevel::Error);
    let _ = Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::Dead(view) = state {
            let _ = view.try_remove_stale_resources();
        }
        CallbackProgression::Continue
    });
}

fn node(name: &str) -> Result<Node<ipc::Service>, IpcError> {
    let name = NodeName::new(name).map_err(ice("node name"))?;
    // signals stay with the program: the executive handles Ctrl-C itself, the server checks them each cycle
    NodeBuilder::new()
        .name(&name)
        .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
        .create::<ipc::Service>()
        .map_err(ice("creating the node"))
}

fn service_name(s: &str) -> Result<ServiceName, IpcError> {
    ServiceName::new(s).map_err(ice("service name"))
}

/// The frames service as both sides must see it: byte slices with a [`FrameHeader`], [`IMAGE_ALIGN`]-aligned.
fn frames_service(
    node: &Node<ipc::Service>,
    names: &Names,
) -> Result<iceoryx2::service::builder::publish_subscribe::Builder<[u8], FrameHeader, ipc::Service>, IpcError> {
    let align = Alignment::new(IMAGE_ALIGN).expect("a power of two");
    Ok(node
        .service_builder(&service_name(&names.frames())?)
        .publish_subscribe::<[u8]>()
        .user_header::<FrameHeader>()
        .payload_alignment(align))
}

type FramePublisher = Publisher<ipc::Service, [u8], FrameHeader>;
/// What reads a frame sample in place: its header and payload.
type SampleUse<'a> = dyn FnMut(&FrameHeader, &[u8]) -> Result<(), IpcError> + 'a;
type FrameSubscriber = Subscriber<ipc::Service, [u8], FrameHeader>;

/// Options of [`serve`].
#[derive(Clone, Debug)]
pub struct ServeOptions {
    /// Bytes of the first frames' shared memory (it grows by powers of two when a frame is bigger).
    pub initial_frame_bytes: usize,
    /// Print each command and how it ended, as it is answered.
    pub verbose: bool,
}

impl Default for ServeOptions {
    fn default() -> Self {
        Self { initial_frame_bytes: 4 * 640 * 360 * 5, verbose: false }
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
            let outcome = execute(cell, &r, &frame_pub, &mut report, &mut busy);
            let busy_us = busy.min(t_cmd.elapsed()).as_micros() as u64;
            let robot = publish_state(cell);
            last_state = Instant::now();
            let response = match &outcome {
                Ok(frame_id) => Response { frame_id: *frame_id, busy_us, ..Response::done(robot) },
                Err(f) => Response { busy_us, ..Response::failed(f, robot) },
            };
            if opts.verbose {
                match &outcome {
                    Ok(_) => eprintln!("cell: {:?} done", kind_of(r.kind)),
                    Err(f) => eprintln!("cell: {:?} failed: {f}", kind_of(r.kind)),
                }
            }
            req.send_copy(response).map_err(ice("sending a response"))?;
            report.requests += 1;
            if r.kind == RequestKind::Stop as u32 {
                report.stopped_by_request = true;
                return Ok(report);
            }
        }
    }
}

fn kind_of(k: u32) -> Option<RequestKind> {
    use RequestKind as K;
    [K::Observe, K::Fetch, K::PutBack, K::Act, K::Lift, K::Stop, K::ClearScraps].into_iter().find(|x| *x as u32 == k)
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
    let bad = |what: String| Failure::PlanFailed { reason: format!("the cell refused the request: {what}") };
    let tool = || tool_at(r.tool).ok_or_else(|| bad(format!("no tool has index {}", r.tool)));
    match kind_of(r.kind) {
        Some(RequestKind::Observe) => {
            let t = Instant::now();
            let frame = cell.observe();
            *busy = t.elapsed();
            let frame = frame?;
            publish_frame(frames, &frame).map_err(|e| bad(e.to_string()))?;
            report.frames += 1;
            Ok(frame.frame_id)
        }
        Some(RequestKind::Fetch) => cell.fetch(tool()?).map(|_| 0),
        Some(RequestKind::PutBack) => cell.put_back().map(|_| 0),
        Some(RequestKind::Act) => {
            let n = r.n_params as usize;
            if n > MAX_PARAMS {
                return Err(bad(format!("{n} parameters, at most {MAX_PARAMS}")));
            }
            cell.act(&Action { tool: tool()?, params: r.params[..n].to_vec() }).map(|_| 0)
        }
        Some(RequestKind::Lift) => cell.lift().map(|_| 0),
        Some(RequestKind::ClearScraps) => cell.clear_scraps().map(|_| 0),
        Some(RequestKind::Stop) => Ok(0),
        None => Err(bad(format!("unknown request kind {}", r.kind))),
    }
}

/// Each image starts at a multiple of this many bytes of the payload (whose start iceoryx2 aligns the same), so that
/// the executive can read a depth image in place as `u16`.
pub const IMAGE_ALIGN: usize = 8;

fn aligned(x: usize) -> usize {
    x.div_ceil(IMAGE_ALIGN) * IMAGE_ALIGN
}

/// Bytes a frame's images take on the wire (each image padded to [`IMAGE_ALIGN`]).
pub fn frame_bytes(frame: &CameraFrame) -> usize {
    frame.views.iter().map(|v| aligned(v.depth_mm.len() * 2) + aligned(v.color.len() * 3)).sum()
}

/// Writes `frame` into a loaned sample and publishes it.
pub fn publish_frame(publisher: &FramePublisher, frame: &CameraFrame) -> Result<(), IpcError> {
    let id = frame.frame_id;
    if frame.views.len() > MAX_VIEWS {
        return Err(IpcError::BadFrame {
            frame_id: id,
            reason: format!("{} cameras, at most {MAX_VIEWS}", frame.views.len()),
        });
    }
    let total = frame_bytes(frame);
    let mut sample = publisher.loan_slice_uninit(total).map_err(ice("loaning a frame"))?;
    let mut header = FrameHeader {
        frame_id: id,
        timestamp_s: frame.timestamp_s,
        n_views: frame.views.len() as u32,
        has_robot: frame.robot.is_some() as u32,
        robot: frame.robot.as_ref().map(|r| RobotState::from_snapshot(r, 0)).unwrap_or_default(),
        views: [ViewHeader::default(); MAX_VIEWS],
    };
    let payload = sample.payload_mut();
    let mut at = 0usize;
    for (v, h) in frame.views.iter().zip(header.views.iter_mut()) {
        let (w, hh) = (v.intrinsics.width as usize, v.intrinsics.height as usize);
        if v.depth_mm.len() != w * hh || v.color.len() != w * hh {
            let reason = format!("camera {}: images do not match its {w}x{hh} intrinsics", v.name);
            return Err(IpcError::BadFrame { frame_id: id, reason });
        }
        let n = v.name.len().min(16);
        h.name[..n].copy_from_slice(&v.name.as_bytes()[..n]);
        h.size = [v.intrinsics.width, v.intrinsics.height];
        h.intrinsics = [v.intrinsics.fx, v.intrinsics.fy, v.intrinsics.cx, v.intrinsics.cy];
        h.world_from_camera = Pose::from(&v.world_from_camera);
        h.depth_offset = at as u64;
        let end = at + write_bytes(&mut payload[at..], &depth_le_bytes(&v.depth_mm));
        at = pad(payload, end);
        h.color_offset = at as u64;
        let end = at + write_bytes(&mut payload[at..], v.color.as_flattened());
        at = pad(payload, end);
    }
    *sample.user_header_mut() = header;
    // SAFETY: the images and the padding after each cover all `total` bytes.
    let sample = unsafe { sample.assume_init() };
    sample.send().map_err(ice("sending a frame"))?;
    Ok(())
}

/// Copies `src` to the front of `dst` (one memcpy); how many bytes.
fn write_bytes(dst: &mut [std::mem::MaybeUninit<u8>], src: &[u8]) -> usize {
    let dst = &mut dst[..src.len()];
    // SAFETY: `dst` holds `src.len()` bytes that do not overlap `src`; writing initialises them.
    unsafe { std::ptr::copy_nonoverlapping(src.as_ptr(), dst.as_mut_ptr().cast::<u8>(), src.len()) };
    src.len()
}

/// Zeroes `payload[end..]` up to the next multiple of [`IMAGE_ALIGN`]; that multiple.
fn pad(payload: &mut [std::mem::MaybeUninit<u8>], end: usize) -> usize {
    let to = aligned(end);
    for b in &mut payload[end..to] {
        b.write(0);
    }
    to
}

/// A depth image as the wire's little-endian bytes: on a little-endian machine the image's own memory.
fn depth_le_bytes(d: &[u16]) -> std::borrow::Cow<'_, [u8]> {
    if cfg!(target_endian = "little") {
        // SAFETY: u16 has no padding and any byte pattern is a valid u8; the length covers the same memory.
        std::borrow::Cow::Borrowed(unsafe { std::slice::from_raw_parts(d.as_ptr().cast::<u8>(), 2 * d.len()) })
    } else {
        std::borrow::Cow::Owned(d.iter().flat_map(|x| x.to_le_bytes()).collect())
    }
}

/// A depth image from the wire's little-endian bytes (`b.len()` even).
fn depth_from_le_bytes(b: &[u8]) -> Vec<u16> {
    let n = b.len() / 2;
    if cfg!(target_endian = "little") {
        let mut v: Vec<u16> = Vec::with_capacity(n);
        // SAFETY: the capacity holds 2n bytes; every one is written before the length is set.
        unsafe {
            std::ptr::copy_nonoverlapping(b.as_ptr(), v.as_mut_ptr().cast::<u8>(), 2 * n);
            v.set_len(n);
        }
        v
    } else {
        b.chunks_exact(2).map(|x| u16::from_le_bytes([x[0], x[1]])).collect()
    }
}

/// Reads a frame sample back into a [`CameraFrame`], checking every offset against the payload.
pub fn read_frame(header: &FrameHeader, payload: &[u8]) -> Result<CameraFrame, IpcError> {
    let mut depth = Vec::new();
    let views = header_views(header, payload, &mut depth)?;
    let views = views.iter().map(ViewRef::to_view).collect();
    let robot = (header.has_robot != 0).then(|| header.robot.snapshot());
    Ok(CameraFrame { timestamp_s: header.timestamp_s, frame_id: header.frame_id, views, robot })
}

/// The cameras of a frame sample, their images borrowed from `payload`: in place where the depth image's bytes lie
/// aligned for `u16` on a little-endian machine (always, from [`publish_frame`]), else copied into `spill`.
fn header_views<'a>(
    header: &'a FrameHeader,
    payload: &'a [u8],
    spill: &'a mut Vec<Vec<u16>>,
) -> Result<Vec<ViewRef<'a>>, IpcError> {
    let id = header.frame_id;
    let bad = |reason: String| IpcError::BadFrame { frame_id: id, reason };
    let n = header.n_views as usize;
    if n > MAX_VIEWS {
        return Err(bad(format!("{n} cameras, at most {MAX_VIEWS}")));
    }
    let mut parts = Vec::with_capacity(n);
    for h in &header.views[..n] {
        let [w, hh] = h.size;
        let px = w as usize * hh as usize;
        let slice = |off: u64, len: usize| {
            let off = off as usize;
            payload.get(off..off.checked_add(len).ok_or(())?).ok_or(())
        };
        let depth = slice(h.depth_offset, 2 * px).map_err(|_| bad("depth image beyond the payload".into()))?;
        let color = slice(h.color_offset, 3 * px).map_err(|_| bad("colour image beyond the payload".into()))?;
        let name_len = h.name.iter().position(|&b| b == 0).unwrap_or(16);
        let name = std::str::from_utf8(&h.name[..name_len]).map_err(|_| bad("a camera name is not UTF-8".into()))?;
        // SAFETY: u16 has no invalid bit patterns; `align_to` only yields the aligned middle part.
        let (pre, mid, _) = unsafe { depth.align_to::<u16>() };
        let in_place = cfg!(target_endian = "little") && pre.is_empty() && mid.len() == px;
        parts.push((h, name, depth, color, in_place.then_some(mid)));
    }
    // copies first (they borrow `spill` mutably), then every view
    for (_, _, depth, _, mid) in &parts {
        if mid.is_none() {
            spill.push(depth_from_le_bytes(depth));
        }
    }
    let mut spilled = spill.iter();
    let views = parts
        .into_iter()
        .map(|(h, name, _, color, mid)| {
            let depth_mm: &[u16] = match mid {
                Some(m) => m,
                None => spilled.next().expect("one copy per view not in place"),
            };
            let [w, hh] = h.size;
            ViewRef {
                name,
                intrinsics: CameraIntrinsics {
                    width: w,
                    height: hh,
                    fx: h.intrinsics[0],
                    fy: h.intrinsics[1],
                    cx: h.intrinsics[2],
                    cy: h.intrinsics[3],
                },
                world_from_camera: h.world_from_camera.isometry(),
                depth_mm,
                color: color.as_chunks::<3>().0,
            }
        })
        .collect();
    Ok(views)
}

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
            return Err(Failure::ActionFailed { tool: action.tool, reason });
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
