//! Why a cell command (or a run) failed: [`Failure`], and its code on the IPC's wire, [`FailureCode`].
use robocook_core::ToolKind;
use std::fmt;

/// Why a run stopped before its goal.
#[derive(Clone, Debug, PartialEq)]
pub enum Failure {
    /// Perception found no dough (or too little) in the frame.
    NoDough {
        /// The perception error.
        reason: String,
    },
    /// The wanted tool is not in its rack slot.
    ToolMissing {
        /// The tool.
        tool: ToolKind,
    },
    /// The gripper did not get hold of the tool (or could not let go of it at its slot).
    GraspFailed {
        /// The tool.
        tool: ToolKind,
        /// What the cell reported.
        reason: String,
    },
    /// A pose on the way is out of the arm's reach.
    Unreachable {
        /// What the cell reported.
        reason: String,
    },
    /// The cell refused or failed the action.
    ActionFailed {
        /// The action's tool (none for a step that is no tool's action, such as clearing the scraps with nothing
        /// held).
        tool: Option<ToolKind>,
        /// What the cell reported.
        reason: String,
    },
    /// The cell stopped answering.
    CellTimeout {
        /// How long the executive waited, ms.
        waited_ms: u64,
    },
    /// The cell's process is gone (it crashed or was killed).
    CellGone {
        /// How long into the command the executive noticed, ms.
        noticed_ms: u64,
    },
    /// The planner could not plan.
    PlanFailed {
        /// The planner's error.
        reason: String,
    },
    /// Stopped on request (Ctrl-C).
    Stopped,
    /// The cell refused the request itself: it names no tool of the catalogue, carries too many parameters, or is
    /// of a kind the cell does not know (the two ends of the IPC disagree on the contract).
    Refused {
        /// What the cell said.
        reason: String,
    },
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Failure::NoDough { reason } => write!(f, "no dough perceived: {reason}"),
            Failure::ToolMissing { tool } => write!(f, "{} is not in its rack slot", tool.name()),
            Failure::GraspFailed { tool, reason } => write!(f, "grasping {} failed: {reason}", tool.name()),
            Failure::Unreachable { reason } => write!(f, "out of the arm's reach: {reason}"),
            Failure::ActionFailed { tool: Some(tool), reason } => {
                write!(f, "the {} action failed: {reason}", tool.name())
            }
            Failure::ActionFailed { tool: None, reason } => write!(f, "the cell's step failed: {reason}"),
            Failure::CellTimeout { waited_ms } => write!(f, "the cell stopped answering (waited {waited_ms} ms)"),
            Failure::CellGone { noticed_ms } => {
                write!(f, "the cell's process is gone (noticed {noticed_ms} ms into the command)")
            }
            Failure::PlanFailed { reason } => write!(f, "the planner failed: {reason}"),
            Failure::Stopped => write!(f, "stopped on request"),
            Failure::Refused { reason } => write!(f, "the cell refused the request: {reason}"),
        }
    }
}

impl Failure {
    /// Its wire code.
    pub fn code(&self) -> FailureCode {
        match self {
            Failure::NoDough { .. } => FailureCode::NoDough,
            Failure::ToolMissing { .. } => FailureCode::ToolMissing,
            Failure::GraspFailed { .. } => FailureCode::GraspFailed,
            Failure::Unreachable { .. } => FailureCode::Unreachable,
            Failure::ActionFailed { .. } => FailureCode::ActionFailed,
            Failure::CellTimeout { .. } => FailureCode::CellTimeout,
            Failure::PlanFailed { .. } => FailureCode::PlanFailed,
            Failure::Stopped => FailureCode::Stopped,
            Failure::CellGone { .. } => FailureCode::CellGone,
            Failure::Refused { .. } => FailureCode::Refused,
        }
    }
}

/// A [`Failure`]'s code on the IPC's wire (`Response::failure`); 0 is done.
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FailureCode {
    /// No failure: the command was done.
    Done = 0,
    /// [`Failure::NoDough`].
    NoDough = 1,
    /// [`Failure::ToolMissing`].
    ToolMissing = 2,
    /// [`Failure::GraspFailed`].
    GraspFailed = 3,
    /// [`Failure::Unreachable`].
    Unreachable = 4,
    /// [`Failure::ActionFailed`].
    ActionFailed = 5,
    /// [`Failure::CellTimeout`].
    CellTimeout = 6,
    /// [`Failure::PlanFailed`].
    PlanFailed = 7,
    /// [`Failure::Stopped`].
    Stopped = 8,
    /// [`Failure::CellGone`].
    CellGone = 9,
    /// [`Failure::Refused`].
    Refused = 10,
}

impl FailureCode {
    /// Every code, in order.
    pub const ALL: [FailureCode; 11] = [
        FailureCode::Done,
        FailureCode::NoDough,
        FailureCode::ToolMissing,
        FailureCode::GraspFailed,
        FailureCode::Unreachable,
        FailureCode::ActionFailed,
        FailureCode::CellTimeout,
        FailureCode::PlanFailed,
        FailureCode::Stopped,
        FailureCode::CellGone,
        FailureCode::Refused,
    ];

    /// The code a wire value names, if any.
    pub fn from_code(code: u32) -> Option<Self> {
        Self::ALL.into_iter().find(|c| *c as u32 == code)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_code_reads_back_as_itself_and_no_other_value_reads() {
        for c in FailureCode::ALL {
            assert_eq!(FailureCode::from_code(c as u32), Some(c));
        }
        assert_eq!(FailureCode::from_code(FailureCode::ALL.len() as u32), None);
        let refused = Failure::Refused { reason: "no tool has index 99".into() };
        assert_eq!(refused.code(), FailureCode::Refused);
        assert_eq!(refused.to_string(), "the cell refused the request: no tool has index 99");
    }
}
