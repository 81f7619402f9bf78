//! What the executive sends the cell: one [`Request`] per command, answered by one
//! [`Response`](super::Response).
use super::{MAX_PARAMS, tool_at};
use crate::{Action, Failure};
use iceoryx2::prelude::*;
use robocook_core::ToolKind;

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

/// A request as the cell carries it out, checked: its kind known, its tool in the catalogue, its parameters within
/// the wire's room.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// Publish a frame of the cameras.
    Observe,
    /// Fetch this tool from its rack slot.
    Fetch(ToolKind),
    /// Put the held tool back.
    PutBack,
    /// Run this action with the held tool.
    Act(Action),
    /// Lift the held tool clear of the cameras.
    Lift,
    /// Stop serving.
    Stop,
    /// Clear the scraps of the last cut.
    ClearScraps,
}

impl Request {
    /// The command this request carries, or the refusal the cell answers it with (an unknown kind, a tool index
    /// outside the catalogue, more parameters than the wire holds).
    pub fn command(&self) -> Result<Command, Failure> {
        let bad = |what: String| Failure::Refused { reason: format!("the cell refused the request: {what}") };
        let tool = || tool_at(self.tool).ok_or_else(|| bad(format!("no tool has index {}", self.tool)));
        Ok(match RequestKind::from_code(self.kind) {
            Some(RequestKind::Observe) => Command::Observe,
            Some(RequestKind::Fetch) => Command::Fetch(tool()?),
            Some(RequestKind::PutBack) => Command::PutBack,
            Some(RequestKind::Act) => {
                let n = self.n_params as usize;
                if n > MAX_PARAMS {
                    return Err(bad(format!("{n} parameters, at most {MAX_PARAMS}")));
                }
                Command::Act(Action { tool: tool()?, params: self.params[..n].to_vec() })
            }
            Some(RequestKind::Lift) => Command::Lift,
            Some(RequestKind::Stop) => Command::Stop,
            Some(RequestKind::ClearScraps) => Command::ClearScraps,
            None => return Err(bad(format!("unknown request kind {}", self.kind))),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_request_decodes_to_its_command_or_is_refused_saying_why() {
        let act = Request { kind: RequestKind::Act as u32, tool: 3, n_params: 3, params: [0.5; MAX_PARAMS] };
        let want = Action { tool: ToolKind::ALL[3], params: vec![0.5; 3] };
        assert_eq!(act.command().unwrap(), Command::Act(want));
        let refused = |r: Request| match r.command() {
            Err(Failure::Refused { reason }) => reason,
            other => panic!("{other:?}"),
        };
        assert!(refused(Request { kind: 99, ..act }).contains("unknown request kind 99"));
        assert!(refused(Request { tool: 15, ..act }).contains("no tool has index 15"));
        assert!(refused(Request { n_params: MAX_PARAMS as u32 + 1, ..act }).contains("parameters, at most"));
        let fetch = Request { kind: RequestKind::Fetch as u32, tool: 0, ..Request::default() };
        assert_eq!(fetch.command().unwrap(), Command::Fetch(ToolKind::ALL[0]));
        assert_eq!(Request { kind: RequestKind::Stop as u32, ..act }.command().unwrap(), Command::Stop);
    }
}
