//! What the cell answers: one [`Response`] per [`Request`](super::Request), done or the [`Failure`] with its
//! [`FailureCode`], and the robot's state after it (also published on the state service).
use super::{MAX_REASON, tool_at, tool_index};
use crate::{Failure, FailureCode};
use iceoryx2::prelude::*;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use robocook_core::ToolKind;
use robocook_core::frame::RobotSnapshot;

/// `Response::tool` when the failure names no tool.
pub const NO_TOOL: u32 = u32::MAX;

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
    pub(crate) fn from_snapshot(r: &RobotSnapshot, seq: u64) -> Self {
        let tool = r.tool.map_or(-1, |t| tool_index(t) as i32);
        Self { ee_pose: Pose::from(&r.ee_pose), gripper_width_m: r.gripper_width_m, tool, seq }
    }

    /// As the executive's snapshot (an unknown tool index reads as none).
    pub fn snapshot(&self) -> RobotSnapshot {
        let tool = usize::try_from(self.tool).ok().and_then(|i| ToolKind::ALL.get(i).copied());
        RobotSnapshot { ee_pose: self.ee_pose.isometry(), gripper_width_m: self.gripper_width_m, tool }
    }
}

/// The answer to one request.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
pub struct Response {
    /// A [`FailureCode`] (`as u32`): 0 done.
    pub failure: u32,
    /// The tool the failure names: its catalogue index, or [`NO_TOOL`].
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

impl Response {
    pub(crate) fn done(robot: RobotState) -> Self {
        Self { robot, ..Self::default() }
    }

    pub(crate) fn failed(f: &Failure, robot: RobotState) -> Self {
        let (tool, reason, waited_ms) = match f {
            Failure::NoDough { reason }
            | Failure::Unreachable { reason }
            | Failure::PlanFailed { reason }
            | Failure::Refused { reason } => (None, reason.as_str(), 0),
            Failure::ToolMissing { tool } => (Some(*tool), "", 0),
            Failure::GraspFailed { tool, reason } => (Some(*tool), reason.as_str(), 0),
            Failure::ActionFailed { tool, reason } => (*tool, reason.as_str(), 0),
            Failure::CellTimeout { waited_ms } | Failure::CellGone { noticed_ms: waited_ms } => (None, "", *waited_ms),
            Failure::Stopped => (None, "", 0),
        };
        let mut r = Self { failure: f.code() as u32, waited_ms, robot, ..Self::default() };
        r.tool = tool.map_or(NO_TOOL, |t| tool_index(t) as u32);
        let mut n = reason.len().min(MAX_REASON);
        while !reason.is_char_boundary(n) {
            n -= 1;
        }
        r.reason[..n].copy_from_slice(&reason.as_bytes()[..n]);
        r.reason_len = n as u32;
        r
    }

    /// The failure this response carries, `None` when done. A code this side does not know, or a failure that names
    /// a tool index outside the catalogue, reads as [`Failure::Refused`] saying so (the two ends disagree on the
    /// contract).
    pub fn failure(&self) -> Option<Failure> {
        let n = (self.reason_len as usize).min(MAX_REASON);
        let reason = String::from_utf8_lossy(&self.reason[..n]).into_owned();
        let Some(code) = FailureCode::from_code(self.failure) else {
            let reason = format!("the cell answered failure code {}, unknown here: {reason}", self.failure);
            return Some(Failure::Refused { reason });
        };
        let tool = tool_at(self.tool);
        let no_tool = || Failure::Refused {
            reason: format!(
                "the cell's {code:?} failure names tool index {}, not in the catalogue: {reason}",
                self.tool
            ),
        };
        Some(match code {
            FailureCode::Done => return None,
            FailureCode::NoDough => Failure::NoDough { reason },
            FailureCode::ToolMissing => match tool {
                Some(tool) => Failure::ToolMissing { tool },
                None => no_tool(),
            },
            FailureCode::GraspFailed => match tool {
                Some(tool) => Failure::GraspFailed { tool, reason },
                None => no_tool(),
            },
            FailureCode::Unreachable => Failure::Unreachable { reason },
            FailureCode::ActionFailed => {
                Failure::ActionFailed { tool: (self.tool != NO_TOOL).then_some(tool).flatten(), reason }
            }
            FailureCode::CellTimeout => Failure::CellTimeout { waited_ms: self.waited_ms },
            FailureCode::PlanFailed => Failure::PlanFailed { reason },
            FailureCode::Stopped => Failure::Stopped,
            FailureCode::CellGone => Failure::CellGone { noticed_ms: self.waited_ms },
            FailureCode::Refused => Failure::Refused { reason },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn answered(f: &Failure) -> Option<Failure> {
        Response::failed(f, RobotState::default()).failure()
    }

    #[test]
    fn every_failure_crosses_the_wire_as_itself() {
        let tool = ToolKind::RollerLarge;
        let all = [
            Failure::NoDough { reason: "no dough-coloured points".into() },
            Failure::ToolMissing { tool },
            Failure::GraspFailed { tool, reason: "slipped".into() },
            Failure::Unreachable { reason: "x = 0.9 m".into() },
            Failure::ActionFailed { tool: Some(tool), reason: "out of its bounds".into() },
            Failure::ActionFailed { tool: None, reason: "nothing was cut".into() },
            Failure::CellTimeout { waited_ms: 1200 },
            Failure::PlanFailed { reason: "no stages".into() },
            Failure::Stopped,
            Failure::CellGone { noticed_ms: 80 },
            Failure::Refused { reason: "no tool has index 99".into() },
        ];
        for f in all {
            assert_eq!(answered(&f), Some(f));
        }
        assert_eq!(Response::done(RobotState::default()).failure(), None);
    }

    #[test]
    fn a_code_or_tool_this_side_does_not_know_reads_as_refused() {
        let mut r = Response { failure: 77, ..Response::default() };
        assert!(matches!(r.failure(), Some(Failure::Refused { reason }) if reason.contains("failure code 77")));
        r.failure = FailureCode::ToolMissing as u32;
        r.tool = 99;
        assert!(matches!(r.failure(), Some(Failure::Refused { reason }) if reason.contains("tool index 99")));
    }
}
