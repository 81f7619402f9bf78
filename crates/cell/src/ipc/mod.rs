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
//!
//! The contract by direction: [`request`] is what the executive sends, [`response`] what the cell answers (with the
//! robot's state), [`frame`] the camera frames the cell publishes and their codec; [`server`] and [`client`] are the
//! two ends.

mod client;
mod fault;
mod frame;
mod request;
mod response;
mod server;

pub use client::{Deadlines, IpcCell};
pub use fault::{Fault, FaultKind};
pub use frame::{FrameHeader, IMAGE_ALIGN, ViewHeader, frame_bytes, publish_frame, read_frame};
pub use request::{Command, Request, RequestKind};
pub use response::{Pose, Response, RobotState};
pub use server::{ServeOptions, ServeReport, serve};

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use robocook_core::ToolKind;
use std::time::Duration;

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

pub(crate) fn ice<E: std::fmt::Debug>(what: &'static str) -> impl FnOnce(E) -> IpcError {
    move |e| IpcError::Iceoryx { what, detail: format!("{e:?}") }
}

/// Quietens iceoryx2's own logging (it warns when no config file exists) unless `IOX2_LOG_LEVEL` says otherwise,
/// and removes what dead nodes left behind.
pub(crate) fn prepare() {
    set_log_level_from_env_or(LogLevel::Error);
    let _ = Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::Dead(view) = state {
            let _ = view.try_remove_stale_resources();
        }
        CallbackProgression::Continue
    });
}

pub(crate) fn node(name: &str) -> Result<Node<ipc::Service>, IpcError> {
    let name = NodeName::new(name).map_err(ice("node name"))?;
    // signals stay with the program: the executive handles Ctrl-C itself, the server checks them each cycle
    NodeBuilder::new()
        .name(&name)
        .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
        .create::<ipc::Service>()
        .map_err(ice("creating the node"))
}

pub(crate) fn service_name(s: &str) -> Result<ServiceName, IpcError> {
    ServiceName::new(s).map_err(ice("service name"))
}

/// The frames service as both sides must see it: byte slices with a [`FrameHeader`], [`IMAGE_ALIGN`]-aligned.
pub(crate) fn frames_service(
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

pub(crate) type FramePublisher = Publisher<ipc::Service, [u8], FrameHeader>;
/// What reads a frame sample in place: its header and payload.
pub(crate) type SampleUse<'a> = dyn FnMut(&FrameHeader, &[u8]) -> Result<(), IpcError> + 'a;
pub(crate) type FrameSubscriber = Subscriber<ipc::Service, [u8], FrameHeader>;

pub(crate) fn tool_index(t: ToolKind) -> usize {
    ToolKind::ALL.iter().position(|&x| x == t).expect("every tool is in the catalogue")
}

pub(crate) fn tool_at(i: u32) -> Option<ToolKind> {
    ToolKind::ALL.get(i as usize).copied()
}
