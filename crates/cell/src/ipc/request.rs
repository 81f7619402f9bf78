//! What the executive sends the cell: one [`Request`] per command, answered by one
//! [`Response`](super::Response).
use super::MAX_PARAMS;
use iceoryx2::prelude::*;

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
    /// A [`RequestKind`] (`as u32`).
    pub kind: u32,
    /// The tool's catalogue index (fetch, act).
    pub tool: u32,
    /// Parameters in use.
    pub n_params: u32,
    /// The action's parameters (act).
    pub params: [f32; MAX_PARAMS],
}

impl RequestKind {
    /// Every kind, in wire-code order.
    pub const ALL: [RequestKind; 7] = [
        RequestKind::Observe,
        RequestKind::Fetch,
        RequestKind::PutBack,
        RequestKind::Act,
        RequestKind::Lift,
        RequestKind::Stop,
        RequestKind::ClearScraps,
    ];

    /// The kind a wire code names, if any.
    pub fn from_code(code: u32) -> Option<Self> {
        Self::ALL.into_iter().find(|k| *k as u32 == code)
    }
}
