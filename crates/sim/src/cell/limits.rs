//! What an action may be: the tool's bounds for the dough as it is, what the robot can do, the cell's settings.
use super::*;

/// The MPM cell sizes a [`SimCell`] accepts, m.
pub const DX_RANGE_M: std::ops::RangeInclusive<f32> = 0.002..=0.01;
/// The camera image sides a [`SimCell`] accepts, px.
pub const CAMERA_SIDE_RANGE: std::ops::RangeInclusive<u32> = 16..=4096;

/// How far off the simulated dough's size a planner's view of it may be, m: a planner plans from the cameras, and the
/// perceived surface stands about half a particle spacing outside the particles the cell measures (the volume they
/// stand for), plus the depth noise (measured on a rolled sheet: the perceived top 1.5-2 mm over the particles'; on
/// the pressed 1.8 cm piece, 1.2 mm under). [`check_params`] widens the bounds that depend on the dough's size by it.
pub const PERCEPTION_TOLERANCE_M: f32 = 0.002;

/// Checks an action's parameters against the tool's bounds for the dough as it is, those that depend on the dough's
/// size widened by [`PERCEPTION_TOLERANCE_M`] (fixed bounds are held exactly).
pub fn check_params(tool: ToolKind, params: &[f32], dough: DoughExtent) -> Result<(), SimError> {
    use robocook_core::tool::ParamBound;
    let space = &tool_spec(tool).action_space;
    check_count(tool, params)?;
    let t = PERCEPTION_TOLERANCE_M;
    let bounds = space.bounds(dough).into_iter().zip(&space.params).map(|([lo, hi], spec)| match spec.bound {
        ParamBound::Fixed(..) => [lo, hi],
        ParamBound::DoughHalfExtent => [lo - t, hi + t],
        // never into the table
        ParamBound::DoughHeight(..) => [(lo - t).max(0.0).min(lo), hi + t],
        // the gripper's widest stays exact
        ParamBound::FingerGap(_, widest) => [lo, (hi + t).min(widest).max(lo)],
    });
    for ((v, spec), [lo, hi]) in params.iter().zip(&space.params).zip(bounds) {
        if !v.is_finite() || *v < lo - 1e-6 || *v > hi + 1e-6 {
            return Err(SimError::ParamOutOfBounds {
                tool,
                name: spec.name,
                value: *v,
                lo,
                hi,
                bounds: crate::Bounds::Planner,
            });
        }
    }
    if tool == ToolKind::Pusher && params[0].hypot(params[1]) < MIN_PUSH_M {
        return Err(SimError::PushTooShort { length_m: params[0].hypot(params[1]), min_m: MIN_PUSH_M });
    }
    Ok(())
}

/// Whether `tool` cuts the dough with a blade ([`SimCell::cut`]): the knife and the circle cutter.
pub fn cuts(tool: ToolKind) -> bool {
    matches!(tool, ToolKind::CutterPlanar | ToolKind::CutterCircular)
}

/// Whether the cell simulates `tool`'s action ([`SimCell::act`]): grippers, presses, punches, rollers, the cutters and
/// the pusher so far.
pub fn is_simulated(tool: ToolKind) -> bool {
    cuts(tool)
        || tool == ToolKind::Pusher
        || spatula_blade(tool).is_some()
        || tool == ToolKind::Hook
        || matches!(
            tool.category(),
            ToolCategory::Gripper | ToolCategory::Press | ToolCategory::Punch | ToolCategory::Roller
        )
}

/// Why `tool`'s action cannot run in the cell.
pub fn not_simulated(tool: ToolKind) -> String {
    SimError::NotSimulated { tool }.to_string()
}

/// The parameter count of `tool`'s action.
pub(crate) fn check_count(tool: ToolKind, params: &[f32]) -> Result<(), SimError> {
    let space = &tool_spec(tool).action_space;
    if params.len() == space.params.len() {
        return Ok(());
    }
    let names = space.params.iter().map(|p| p.name).collect();
    Err(SimError::ParamCount { tool, names, got: params.len() })
}

/// `yaw` plus a whole number of half turns, in [-pi/2, pi/2): for tools that look the same turned by half a turn,
/// the wrist angle nearest the middle of the Panda's last joint's range.
pub(crate) fn half_turn_wrapped(yaw: f32) -> f32 {
    use std::f32::consts::{FRAC_PI_2, PI};
    (yaw + FRAC_PI_2).rem_euclid(PI) - FRAC_PI_2
}

/// Refuses a grid spacing outside [`DX_RANGE_M`].
pub fn check_dx(dx: f32) -> Result<(), SimError> {
    if DX_RANGE_M.contains(&dx) {
        return Ok(());
    }
    Err(SimError::SettingOutOfRange { what: "dx (m)", value: dx, lo: *DX_RANGE_M.start(), hi: *DX_RANGE_M.end() })
}

/// Checks an action's parameters against what the arm and the tool can do, looser than the planner's bounds: the
/// count and finiteness as [`check_params`]; offsets from the dough's centre within 5 cm; a gripper's final finger
/// distance from 0 (closed) to fully open; a press's, punch's or roller's tip from the dough's lowest point up to
/// its top.
pub fn check_robot_limits(tool: ToolKind, params: &[f32], dough: DoughExtent) -> Result<(), SimError> {
    check_count(tool, params)?;
    let space = &tool_spec(tool).action_space;
    let out = |name: &'static str, value: f32, lo: f32, hi: f32| SimError::ParamOutOfBounds {
        tool,
        name,
        value,
        lo,
        hi,
        bounds: crate::Bounds::Robot,
    };
    if let Some((v, spec)) = params.iter().zip(&space.params).find(|(v, _)| !v.is_finite()) {
        return Err(out(spec.name, *v, f32::NEG_INFINITY, f32::INFINITY));
    }
    let within = |name: &'static str, v: f32, lo: f32, hi: f32| {
        if v < lo - 1e-6 || v > hi + 1e-6 { Err(out(name, v, lo, hi)) } else { Ok(()) }
    };
    let reach = 0.05;
    match tool.category() {
        ToolCategory::Gripper => {
            within("r", params[0], -reach, reach)?;
            within("d", params[2], 0.0, crate::rigid::OPEN_WIDTH_M)
        }
        ToolCategory::Press | ToolCategory::Punch | ToolCategory::Roller => {
            within("x", params[0], -reach, reach)?;
            within("y", params[1], -reach, reach)?;
            within("z", params[2], 0.0, dough.height_m)
        }
        _ => Ok(()),
    }
}
