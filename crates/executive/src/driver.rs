//! The closed loop: the state machine ([`crate::state`]) driven by a [`Cell`], perception and a [`Planner`].
use crate::state::{Event, Failure, State, next};
use nalgebra::Point3;
use robocook_cell::Cell;
use robocook_core::frame::FrameRef;
use robocook_perception::Perception;
use robocook_planner::{Planner, Step};

/// The dough's particles from a frame, or why there are none.
pub type Perceived = Result<Vec<Point3<f32>>, String>;

/// One transition of a run.
#[derive(Clone, Debug)]
pub struct Transition {
    /// The state before.
    pub from: State,
    /// What happened.
    pub event: Event,
    /// The state after.
    pub to: State,
}

impl Transition {
    /// As the recording writes it (`robocook_record::Recorder::transition`).
    pub fn record(&self) -> robocook_record::TransitionRecord<'_> {
        let failure = match &self.to {
            State::Failed { failure, .. } => Some(failure.to_string()),
            _ => None,
        };
        let planned = match &self.event {
            Event::Planned(a) => Some(a),
            _ => None,
        };
        robocook_record::TransitionRecord {
            from: self.from.name(),
            event: self.event.name(),
            to: self.to.name(),
            failure,
            planned,
        }
    }
}

/// How a run ended.
#[derive(Clone, Debug)]
pub struct RunReport {
    /// `Done`, or `Failed` with the reason.
    pub end: State,
    /// The first particles perceived (the dough before any action).
    pub first_particles: Vec<Point3<f32>>,
    /// The last particles perceived.
    pub last_particles: Vec<Point3<f32>>,
    /// Actions run.
    pub actions: usize,
    /// After a failure with a tool in the gripper: whether the clean-up put it back in its slot (`None`: nothing to
    /// put back, or the cell stopped answering).
    pub returned_after_failure: Option<bool>,
}

impl RunReport {
    /// Where the tools are at the end, in words: every one on the rack, or the one the gripper held at a failure and
    /// whether the clean-up put it back.
    pub fn tools(&self) -> String {
        match (&self.end, self.returned_after_failure) {
            (State::Failed { held: Some(t), .. }, Some(true)) => format!("{} put back in its slot", t.name()),
            (State::Failed { held: Some(t), .. }, Some(false)) => {
                format!("{} still in the gripper: putting it back failed", t.name())
            }
            (State::Failed { held: Some(t), .. }, None) => {
                format!("{} still in the gripper of the lost cell", t.name())
            }
            _ => "every tool on the rack".into(),
        }
    }
}

/// The dough's particles from a frame with the perception pipeline, a fresh estimate each time: the
/// frame-consistency rule (reuse the last particles while the tool is away from the dough) is for the frames during
/// an action, and in the loop the tool is always lifted away when the cameras look.
pub fn perceive_with(perception: &mut Perception) -> impl FnMut(&FrameRef<'_>) -> Perceived + '_ {
    move |frame| {
        perception.reset();
        perception.perceive_frame_ref(frame).map(|p| p.particles).map_err(|e| e.to_string())
    }
}

/// How many times a state asks the cell again after a failure that asking again may mend ([`Event::Retry`]: a frame
/// that never arrived, a grasp that did not hold) before the run fails with it.
pub const MAX_RETRIES: usize = 2;

/// Runs the loop from idle until done or failed: perceive the cell's frame (`perceive`: e.g. [`perceive_with`]), ask
/// the planner, fetch / return tools, act, lift, perceive again. `on_transition` sees every transition as it happens
/// (progress, recording). A transition the state machine refuses would be a bug of this loop; it is returned as an
/// error.
pub fn run(
    cell: &mut dyn Cell,
    planner: &mut dyn Planner,
    perceive: &mut dyn FnMut(&FrameRef<'_>) -> Perceived,
    on_transition: impl FnMut(&Transition),
) -> Result<RunReport, crate::state::TransitionError> {
    run_until(cell, planner, perceive, on_transition, &|| false)
}

/// [`run`], stopped ([`Failure::Stopped`]) at the first state after `stop()` turns true (Ctrl-C): a command the
/// cell is running is not interrupted, and the tool it holds stays in the gripper.
pub fn run_until(
    cell: &mut dyn Cell,
    planner: &mut dyn Planner,
    perceive: &mut dyn FnMut(&FrameRef<'_>) -> Perceived,
    mut on_transition: impl FnMut(&Transition),
    stop: &dyn Fn() -> bool,
) -> Result<RunReport, crate::state::TransitionError> {
    let mut state = State::Idle;
    let mut event = Event::Start;
    let (mut first, mut last) = (Vec::new(), Vec::new());
    let mut actions = 0;
    // asks again in this state so far (a frame, a grasp); reset by every other transition
    let mut retries = 0;
    loop {
        let to = next(&state, &event)?;
        retries = if matches!(event, Event::Retry(_)) { retries + 1 } else { 0 };
        let t = Transition { from: state, event, to };
        on_transition(&t);
        state = t.to;
        if !state.is_terminal() && stop() {
            event = Event::Stop;
            continue;
        }
        event = match &state {
            State::Idle => Event::Start,
            State::Perceiving { .. } => {
                // a cell that cannot give a frame has failed (gone, stopped); perception that finds nothing in it
                // is the dough's failure
                let mut perceived = None;
                let observed = cell.observe_with(&mut |frame| perceived = Some(perceive(frame)));
                match observed.map(|()| perceived.unwrap_or_else(|| Err("the cell lent no frame".into()))) {
                    Ok(Ok(p)) => {
                        if first.is_empty() {
                            first = p.clone();
                        }
                        last = p;
                        Event::Perceived
                    }
                    Ok(Err(reason)) => Event::PerceptionFailed { reason },
                    // a frame announced that never arrived: the cell is there, ask again
                    Err(f @ Failure::NoDough { .. }) if retries < MAX_RETRIES => Event::Retry(f),
                    Err(f) => Event::CellFailed(f),
                }
            }
            State::Planning { held } => match planner.plan(&last, *held) {
                Ok(Step::Act(action)) => Event::Planned(action),
                Ok(Step::ClearScraps) => Event::ScrapsToClear,
                Ok(Step::Done) => Event::GoalReached,
                Err(e) => Event::PlanFailed { reason: e.to_string() },
            },
            State::ClearingScraps { .. } => {
                cell.clear_scraps().map_or_else(Event::CellFailed, |_| Event::ScrapsCleared)
            }
            State::FetchingTool { action } => match cell.fetch(action.tool) {
                Ok(()) => Event::ToolFetched,
                // the tool did not come with the gripper and is still in its slot: grasp it again
                Err(f @ Failure::GraspFailed { .. }) if retries < MAX_RETRIES => Event::Retry(f),
                Err(f) => Event::CellFailed(f),
            },
            State::Acting { action } => match cell.act(action) {
                Ok(()) => {
                    actions += 1;
                    Event::ActionDone
                }
                Err(f) => Event::CellFailed(f),
            },
            State::Lifting { .. } => cell.lift().map_or_else(Event::CellFailed, |_| Event::Lifted),
            State::ReturningTool { .. } => cell.put_back().map_or_else(Event::CellFailed, |_| Event::ToolReturned),
            State::Done | State::Failed { .. } => break,
        };
    }
    // a failed run still returns the tool it holds, if the cell answers
    let returned_after_failure = match &state {
        State::Failed {
            failure: Failure::CellTimeout { .. } | Failure::CellGone { .. } | Failure::Stopped, ..
        } => None,
        State::Failed { held: Some(_), .. } => Some(cell.put_back().is_ok()),
        _ => None,
    };
    Ok(RunReport { end: state, first_particles: first, last_particles: last, actions, returned_after_failure })
}

#[cfg(test)]
mod tests {
    use super::*;
    use robocook_core::frame::{CameraFrame, RobotSnapshot};
    use robocook_core::{Action, ToolKind};
    use robocook_planner::Replay;

    /// A cell that fails where told and checks the tool accounting itself.
    #[derive(Default)]
    struct FakeCell {
        held: Option<ToolKind>,
        fail_fetch: bool,
        fail_act: bool,
        fetched: Vec<ToolKind>,
        returned: Vec<ToolKind>,
        acted: usize,
        cleared: usize,
    }

    impl Cell for FakeCell {
        fn observe(&mut self) -> Result<CameraFrame, Failure> {
            Ok(CameraFrame { timestamp_s: 0.0, frame_id: 0, views: Vec::new(), robot: Some(self.robot()) })
        }
        fn robot(&self) -> RobotSnapshot {
            RobotSnapshot { ee_pose: nalgebra::Isometry3::identity(), gripper_width_m: 0.08, tool: self.held }
        }
        fn fetch(&mut self, tool: ToolKind) -> Result<(), Failure> {
            assert_eq!(self.held, None, "fetching while holding");
            if self.fail_fetch {
                return Err(Failure::ToolMissing { tool });
            }
            self.held = Some(tool);
            self.fetched.push(tool);
            Ok(())
        }
        fn put_back(&mut self) -> Result<(), Failure> {
            if let Some(t) = self.held.take() {
                self.returned.push(t);
            }
            Ok(())
        }
        fn act(&mut self, action: &Action) -> Result<(), Failure> {
            assert_eq!(self.held, Some(action.tool), "acting without the tool");
            if self.fail_act {
                return Err(Failure::ActionFailed { tool: Some(action.tool), reason: "told to".into() });
            }
            self.acted += 1;
            Ok(())
        }
        fn lift(&mut self) -> Result<(), Failure> {
            Ok(())
        }
        fn clear_scraps(&mut self) -> Result<(), Failure> {
            self.cleared += 1;
            Ok(())
        }
    }

    fn replay() -> Replay {
        let a = |tool| Action { tool, params: vec![0.0, 0.0, 0.01] };
        Replay::new(vec![a(ToolKind::PressSquare), a(ToolKind::PressSquare), a(ToolKind::PunchCircle)])
    }

    fn dough(_: &FrameRef<'_>) -> Perceived {
        Ok(vec![Point3::origin(); 300])
    }

    #[test]
    fn a_replay_runs_every_action_and_returns_every_tool() {
        let mut cell = FakeCell::default();
        let mut names = Vec::new();
        let r = run(&mut cell, &mut replay(), &mut dough, |t| names.push(t.to.name())).unwrap();
        assert_eq!(r.end, State::Done);
        assert_eq!((r.actions, cell.acted), (3, 3));
        // the press is fetched once for its two actions, then swapped for the punch
        assert_eq!(cell.fetched, [ToolKind::PressSquare, ToolKind::PunchCircle]);
        assert_eq!(cell.returned, [ToolKind::PressSquare, ToolKind::PunchCircle]);
        assert_eq!(cell.held, None);
        assert_eq!(names.iter().filter(|n| **n == "perceiving").count(), 4);
        assert_eq!(r.returned_after_failure, None);
    }

    /// The knife, then "clear the scraps", then done.
    struct CutThenClear(usize);

    impl Planner for CutThenClear {
        fn plan(&mut self, _: &[Point3<f32>], _: Option<ToolKind>) -> Result<Step, robocook_planner::PlanError> {
            self.0 += 1;
            Ok(match self.0 {
                1 => Step::Act(Action { tool: ToolKind::CutterPlanar, params: vec![0.0, 0.0] }),
                2 => Step::ClearScraps,
                _ => Step::Done,
            })
        }
    }

    #[test]
    fn scraps_are_cleared_when_the_planner_asks_and_the_dough_is_perceived_again() {
        let mut cell = FakeCell::default();
        let mut names = Vec::new();
        let r = run(&mut cell, &mut CutThenClear(0), &mut dough, |t| names.push(t.to.name())).unwrap();
        assert_eq!(r.end, State::Done);
        assert_eq!((cell.acted, cell.cleared), (1, 1));
        assert_eq!(cell.returned, [ToolKind::CutterPlanar]);
        let at = names.iter().position(|n| *n == "clearing_scraps").expect("the scraps were cleared");
        assert_eq!(names[at + 1], "perceiving", "{names:?}");
        // start, after the cut, after the clearing
        assert_eq!(names.iter().filter(|n| **n == "perceiving").count(), 3);
    }

    #[test]
    fn perception_that_finds_nothing_ends_the_run_before_any_tool_moves() {
        let mut cell = FakeCell::default();
        let mut nothing = |_: &FrameRef<'_>| Err("no dough-coloured points".to_string());
        let r = run(&mut cell, &mut replay(), &mut nothing, |_| ()).unwrap();
        assert!(matches!(r.end, State::Failed { failure: Failure::NoDough { .. }, held: None }), "{:?}", r.end);
        assert!(cell.fetched.is_empty());
    }

    #[test]
    fn a_missing_tool_ends_the_run_with_the_gripper_empty() {
        let mut cell = FakeCell { fail_fetch: true, ..Default::default() };
        let r = run(&mut cell, &mut replay(), &mut dough, |_| ()).unwrap();
        assert_eq!(r.end, State::Failed { failure: Failure::ToolMissing { tool: ToolKind::PressSquare }, held: None });
        assert_eq!(r.returned_after_failure, None);
    }

    #[test]
    fn a_stop_request_ends_the_run_at_the_next_state() {
        let mut cell = FakeCell::default();
        let acted = std::cell::Cell::new(0);
        let mut names = Vec::new();
        // stop once the first action is done
        let r = run_until(
            &mut cell,
            &mut replay(),
            &mut dough,
            |t| {
                if t.to.name() == "lifting" {
                    acted.set(acted.get() + 1);
                }
                names.push(t.to.name());
            },
            &|| acted.get() > 0,
        )
        .unwrap();
        assert_eq!(r.end, State::Failed { failure: Failure::Stopped, held: Some(ToolKind::PressSquare) });
        assert_eq!(cell.acted, 1);
        assert_eq!(names.last(), Some(&"failed"));
        assert_eq!(r.returned_after_failure, None);
    }

    #[test]
    fn a_failed_action_still_puts_the_tool_back() {
        let mut cell = FakeCell { fail_act: true, ..Default::default() };
        let r = run(&mut cell, &mut replay(), &mut dough, |_| ()).unwrap();
        assert!(matches!(r.end, State::Failed { held: Some(ToolKind::PressSquare), .. }), "{:?}", r.end);
        assert_eq!(r.returned_after_failure, Some(true));
        assert_eq!((cell.held, cell.returned.as_slice()), (None, &[ToolKind::PressSquare][..]));
    }
}
