//! Helpers of the data collection (`robocook collect`) and of the models' inputs: where the held tool's particles
//! are, how far they moved, and an action's tool keyframes run in the simulated cell.
use nalgebra::Point3;
use robocook_core::ToolKind;

/// The particles of `tool`, held by the arm as it stands in `rigid` (fingers at its gripper width), world, m.
pub fn held_tool_particles(rigid: &robocook_sim::rigid::RigidCell, tool: ToolKind) -> Vec<Point3<f32>> {
    let r = rigid.snapshot();
    robocook_perception::ToolState { tool, world_from_ee: r.ee_pose, gripper_width_m: r.gripper_width_m }
        .particles_in_world()
}

/// How far a tool moved between two poses of its particles: their mean displacement, m (the travel that spaces the
/// collection's frames and the keyframes).
pub fn mean_travel(before: &[Point3<f32>], after: &[Point3<f32>]) -> f32 {
    before.iter().zip(after).map(|(p, q)| (p - q).norm()).sum::<f32>() / before.len().max(1) as f32
}

/// Runs `params` with the cell's held tool and returns the tool's particles at `k` keyframes of it, spaced by equal
/// travel of the tool's particles over the steps the cell simulates the dough (the tool within its reach), the first
/// and last such steps included: the tool input a dynamics model takes for an action it has not seen performed (the
/// collection's frames and `robocook_record::episode_samples`' keyframes are spaced the same way). The dough is
/// simulated too (the
/// cell places an action from the dough as it is), so this costs a whole simulated action.
pub fn act_with_tool_keyframes(
    cell: &mut robocook_sim::cell::SimCell,
    params: &[f32],
    k: usize,
) -> Result<Vec<Vec<Point3<f32>>>, robocook_sim::SimError> {
    let Some(tool) = cell.rigid.held() else {
        return Err(robocook_sim::SimError::NoToolHeld { doing: "tool keyframes", wants: "one" });
    };
    let mut steps: Vec<Vec<Point3<f32>>> = Vec::new();
    let mut travel: Vec<f32> = Vec::new();
    cell.act(params, |rigid, _| {
        let now = held_tool_particles(rigid, tool);
        let moved = steps.last().map_or(0.0, |last| mean_travel(last, &now));
        travel.push(travel.last().copied().unwrap_or(0.0) + moved);
        steps.push(now);
    })?;
    if steps.is_empty() {
        return Err(robocook_sim::SimError::BadInput {
            what: "tool keyframes",
            reason: "the action never came within reach of the dough".into(),
        });
    }
    Ok(robocook_record::keyframe_indices(&travel, k).into_iter().map(|i| steps[i].clone()).collect())
}
