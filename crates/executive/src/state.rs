//! The tool-switching state machine: explicit states and events, and one pure transition function, [`next`], that
//! a driver calls with what the cell and the planner report. Nothing here talks to a cell, so every path (the
//! failures included) is tested without one.
//!
//! One closed-loop step: perceive, plan (the planner names a tool and its action, or says the goal is reached),
//! return the held tool if another is wanted, fetch the wanted one if none is held, act, lift clear of the cameras,
//! perceive again. The tool accounting is the machine's own: at most one tool is held, a tool is fetched only with
//! the gripper empty, and [`State::Done`] is reached only with every tool back on the rack. A failure ends the run in
//! [`State::Failed`], which says why and what the gripper may still hold (the driver's clean-up returns it).
pub use robocook_cell::Failure;
pub use robocook_core::Action;
use robocook_core::ToolKind;

/// What to do once the held tool is back on the rack.
#[derive(Clone, Debug, PartialEq)]
pub enum AfterReturn {
    /// Fetch the next tool for this action.
    Fetch(Action),
    /// The goal is reached: the run is done.
    Finish,
}

/// Where a run is. `held` is the tool in the gripper.
#[derive(Clone, Debug, PartialEq)]
pub enum State {
    /// Not started.
    Idle,
    /// Waiting for the dough's particles from a fresh frame.
    Perceiving {
        /// The tool in the gripper.
        held: Option<ToolKind>,
    },
    /// Waiting for the planner.
    Planning {
        /// The tool in the gripper.
        held: Option<ToolKind>,
    },
    /// Fetching the action's tool from its rack slot (the gripper empty).
    FetchingTool {
        /// The action the tool is for.
        action: Action,
    },
    /// Running the action with its tool held.
    Acting {
        /// The action.
        action: Action,
    },
    /// The scraps of the last cut being cleared off the table (a person's job in the real cell), the held tool
    /// lifted clear.
    ClearingScraps {
        /// The tool in the gripper.
        held: Option<ToolKind>,
    },
    /// Lifting the held tool clear of the cameras.
    Lifting {
        /// The tool in the gripper.
        tool: ToolKind,
    },
    /// Putting the held tool back in its slot.
    ReturningTool {
        /// The tool in the gripper.
        tool: ToolKind,
        /// What comes next.
        then: AfterReturn,
    },
    /// The goal is reached and every tool is on the rack.
    Done,
    /// The run stopped before its goal.
    Failed {
        /// Why.
        failure: Failure,
        /// What the gripper may still hold.
        held: Option<ToolKind>,
    },
}

impl State {
    /// The tool in the gripper in this state (for [`State::FetchingTool`]: none yet).
    pub fn held(&self) -> Option<ToolKind> {
        match self {
            State::Idle | State::Done | State::FetchingTool { .. } => None,
            State::Perceiving { held }
            | State::Planning { held }
            | State::ClearingScraps { held }
            | State::Failed { held, .. } => *held,
            State::Acting { action } => Some(action.tool),
            State::Lifting { tool } | State::ReturningTool { tool, .. } => Some(*tool),
        }
    }

    /// Whether the run is over.
    pub fn is_terminal(&self) -> bool {
        matches!(self, State::Done | State::Failed { .. })
    }

    /// The state's name, for logs and recordings.
    pub fn name(&self) -> &'static str {
        match self {
            State::Idle => "idle",
            State::Perceiving { .. } => "perceiving",
            State::Planning { .. } => "planning",
            State::FetchingTool { .. } => "fetching_tool",
            State::Acting { .. } => "acting",
            State::ClearingScraps { .. } => "clearing_scraps",
            State::Lifting { .. } => "lifting",
            State::ReturningTool { .. } => "returning_tool",
            State::Done => "done",
            State::Failed { .. } => "failed",
        }
    }
}

/// What the cell, the perception or the planner reported.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// Begin the run.
    Start,
    /// Perception produced the dough's particles.
    Perceived,
    /// Perception found no usable dough.
    PerceptionFailed {
        /// The perception error.
        reason: String,
    },
    /// The planner chose the next action.
    Planned(Action),
    /// The planner wants the scraps of the last cut cleared away.
    ScrapsToClear,
    /// The scraps are cleared.
    ScrapsCleared,
    /// The planner says the goal is reached.
    GoalReached,
    /// The planner could not plan.
    PlanFailed {
        /// The planner's error.
        reason: String,
    },
    /// The cell has the tool in the gripper.
    ToolFetched,
    /// The cell put the tool back in its slot.
    ToolReturned,
    /// The cell finished the action.
    ActionDone,
    /// The tool is clear of the cameras.
    Lifted,
    /// A cell command failed.
    CellFailed(Failure),
    /// A cell command failed in a way that asking again may mend (a frame that never arrived, a grasp that did not
    /// hold, the tool still in its slot): the state asks again.
    Retry(Failure),
    /// No answer from the cell within the deadline.
    Timeout {
        /// How long the executive waited, ms.
        waited_ms: u64,
    },
    /// Stop the run (Ctrl-C).
    Stop,
}

impl Event {
    /// The event's name, for logs and recordings.
    pub fn name(&self) -> &'static str {
        match self {
            Event::Start => "start",
            Event::Perceived => "perceived",
            Event::PerceptionFailed { .. } => "perception_failed",
            Event::Planned(_) => "planned",
            Event::ScrapsToClear => "scraps_to_clear",
            Event::ScrapsCleared => "scraps_cleared",
            Event::GoalReached => "goal_reached",
            Event::PlanFailed { .. } => "plan_failed",
            Event::ToolFetched => "tool_fetched",
            Event::ToolReturned => "tool_returned",
            Event::ActionDone => "action_done",
            Event::Lifted => "lifted",
            Event::CellFailed(_) => "cell_failed",
            Event::Retry(_) => "retry",
            Event::Timeout { .. } => "timeout",
            Event::Stop => "stop",
        }
    }
}

/// An event that the state cannot take. The state is unchanged (the caller keeps it).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TransitionError {
    /// The run is over; nothing more happens.
    #[error("the run is over ({state}); '{event}' is ignored")]
    Finished {
        /// The terminal state's name.
        state: &'static str,
        /// The event's name.
        event: &'static str,
    },
    /// The event does not belong to this state (e.g. `tool_fetched` while acting).
    #[error("'{event}' cannot happen while {state}")]
    Unexpected {
        /// The state's name.
        state: &'static str,
        /// The event's name.
        event: &'static str,
    },
}

/// The transition function: the state after `event` in `state`, or why the event cannot happen there.
///
/// `Timeout` and `Stop` end any running state; a cell failure ends the state that waited on the cell. The tool held at
/// a failure is recorded in [`State::Failed`]: for a failed fetch none (the cell reports a fetch done only with the
/// tool in the gripper), for a failed return the tool (it is still in the gripper).
pub fn next(state: &State, event: &Event) -> Result<State, TransitionError> {
    use Event as E;
    use State as S;
    let unexpected = || TransitionError::Unexpected { state: state.name(), event: event.name() };
    if state.is_terminal() {
        return Err(TransitionError::Finished { state: state.name(), event: event.name() });
    }
    let fail = |failure: Failure| S::Failed { failure, held: state.held() };
    match (state, event) {
        (S::Idle, E::Start) => Ok(S::Perceiving { held: None }),
        (S::Idle, E::Stop) => Ok(fail(Failure::Stopped)),
        (S::Idle, _) => Err(unexpected()),
        (_, E::Stop) => Ok(fail(Failure::Stopped)),
        (_, E::Timeout { waited_ms }) => Ok(fail(Failure::CellTimeout { waited_ms: *waited_ms })),

        (S::Perceiving { held }, E::Perceived) => Ok(S::Planning { held: *held }),
        (S::Perceiving { .. }, E::PerceptionFailed { reason }) => Ok(fail(Failure::NoDough { reason: reason.clone() })),

        (S::Planning { held }, E::Planned(action)) => Ok(match held {
            Some(t) if *t == action.tool => S::Acting { action: action.clone() },
            Some(t) => S::ReturningTool { tool: *t, then: AfterReturn::Fetch(action.clone()) },
            None => S::FetchingTool { action: action.clone() },
        }),
        (S::Planning { held }, E::ScrapsToClear) => Ok(S::ClearingScraps { held: *held }),
        (S::ClearingScraps { held }, E::ScrapsCleared) => Ok(S::Perceiving { held: *held }),
        (S::Planning { held }, E::GoalReached) => Ok(match held {
            Some(t) => S::ReturningTool { tool: *t, then: AfterReturn::Finish },
            None => S::Done,
        }),

        (S::Planning { .. }, E::PlanFailed { reason }) => Ok(fail(Failure::PlanFailed { reason: reason.clone() })),

        (S::FetchingTool { action }, E::ToolFetched) => Ok(S::Acting { action: action.clone() }),
        (S::Perceiving { .. } | S::FetchingTool { .. }, E::Retry(_)) => Ok(state.clone()),
        (S::Acting { action }, E::ActionDone) => Ok(S::Lifting { tool: action.tool }),
        (S::Lifting { tool }, E::Lifted) => Ok(S::Perceiving { held: Some(*tool) }),
        (S::ReturningTool { then, .. }, E::ToolReturned) => Ok(match then {
            AfterReturn::Fetch(action) => S::FetchingTool { action: action.clone() },
            AfterReturn::Finish => S::Done,
        }),

        (
            S::Perceiving { .. }
            | S::FetchingTool { .. }
            | S::Acting { .. }
            | S::Lifting { .. }
            | S::ClearingScraps { .. }
            | S::ReturningTool { .. },
            E::CellFailed(f),
        ) => Ok(fail(f.clone())),
        _ => Err(unexpected()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn action(tool: ToolKind) -> Action {
        Action { tool, params: vec![0.0, 0.0, 0.01] }
    }

    /// Runs `events` from idle, each one required to be taken.
    fn run(events: &[Event]) -> State {
        events.iter().fold(State::Idle, |s, e| next(&s, e).unwrap_or_else(|err| panic!("{err}")))
    }

    #[test]
    fn a_run_with_a_tool_switch_returns_every_tool() {
        let press = action(ToolKind::PressSquare);
        let roller = action(ToolKind::RollerLarge);
        let mut s = State::Idle;
        let steps = [
            (Event::Start, "perceiving"),
            (Event::Perceived, "planning"),
            (Event::Planned(press.clone()), "fetching_tool"),
            (Event::ToolFetched, "acting"),
            (Event::ActionDone, "lifting"),
            (Event::Lifted, "perceiving"),
            (Event::Perceived, "planning"),
            (Event::Planned(press.clone()), "acting"), // the same tool again: no trip to the rack
            (Event::ActionDone, "lifting"),
            (Event::Lifted, "perceiving"),
            (Event::Perceived, "planning"),
            (Event::Planned(roller.clone()), "returning_tool"), // another tool: the press goes back first
            (Event::ToolReturned, "fetching_tool"),
            (Event::ToolFetched, "acting"),
            (Event::ActionDone, "lifting"),
            (Event::Lifted, "perceiving"),
            (Event::Perceived, "planning"),
            (Event::GoalReached, "returning_tool"),
            (Event::ToolReturned, "done"),
        ];
        for (e, want) in steps {
            s = next(&s, &e).unwrap();
            assert_eq!(s.name(), want, "after {}", e.name());
        }
        assert_eq!(s, State::Done);
        assert_eq!(s.held(), None);
    }

    #[test]
    fn clearing_the_scraps_keeps_the_knife_in_hand_and_looks_again() {
        let knife = action(ToolKind::CutterPlanar);
        let cut = [Event::Start, Event::Perceived, Event::Planned(knife), Event::ToolFetched, Event::ActionDone];
        let planning = run(&[&cut[..], &[Event::Lifted, Event::Perceived]].concat());
        let clearing = next(&planning, &Event::ScrapsToClear).unwrap();
        assert_eq!(clearing, State::ClearingScraps { held: Some(ToolKind::CutterPlanar) });
        assert_eq!(
            next(&clearing, &Event::ScrapsCleared).unwrap(),
            State::Perceiving { held: Some(ToolKind::CutterPlanar) }
        );
        // the cell that cannot clear them ends the run with the knife still held
        let failure = Failure::ActionFailed { tool: Some(ToolKind::CutterPlanar), reason: "nothing was cut".into() };
        assert_eq!(
            next(&clearing, &Event::CellFailed(failure.clone())).unwrap(),
            State::Failed { failure, held: Some(ToolKind::CutterPlanar) }
        );
        assert!(matches!(next(&clearing, &Event::Perceived), Err(TransitionError::Unexpected { .. })));
        assert!(matches!(next(&run(&cut), &Event::ScrapsToClear), Err(TransitionError::Unexpected { .. })));
    }

    #[test]
    fn a_retry_asks_again_in_the_same_state_and_nowhere_else() {
        let press = action(ToolKind::PressSquare);
        let lost = Event::Retry(Failure::NoDough { reason: "frame 3 was announced but never arrived".into() });
        let perceiving = run(&[Event::Start]);
        assert_eq!(next(&perceiving, &lost).unwrap(), perceiving);
        let fetching = run(&[Event::Start, Event::Perceived, Event::Planned(press.clone())]);
        let slipped = Event::Retry(Failure::GraspFailed { tool: ToolKind::PressSquare, reason: "slipped".into() });
        assert_eq!(next(&fetching, &slipped).unwrap(), fetching);
        assert_eq!(next(&fetching, &slipped).unwrap().held(), None, "the tool stays in its slot");
        // an action half done, a tool half returned, a lift: asking again could repeat what the cell did
        let acting = run(&[Event::Start, Event::Perceived, Event::Planned(press), Event::ToolFetched]);
        for s in [acting.clone(), next(&acting, &Event::ActionDone).unwrap()] {
            assert!(matches!(next(&s, &slipped), Err(TransitionError::Unexpected { .. })), "{}", s.name());
        }
    }

    #[test]
    fn the_goal_reached_with_an_empty_gripper_is_done_at_once() {
        assert_eq!(run(&[Event::Start, Event::Perceived, Event::GoalReached]), State::Done);
    }

    #[test]
    fn each_failure_path_ends_the_run_saying_why_and_what_is_held() {
        let press = action(ToolKind::PressSquare);
        let to_fetch = [Event::Start, Event::Perceived, Event::Planned(press.clone())];
        let holding = [Event::Start, Event::Perceived, Event::Planned(press.clone()), Event::ToolFetched];
        let cases: Vec<(Vec<Event>, Event, Failure, Option<ToolKind>)> = vec![
            // perception finds no dough
            (
                vec![Event::Start],
                Event::PerceptionFailed { reason: "no dough-coloured points".into() },
                Failure::NoDough { reason: "no dough-coloured points".into() },
                None,
            ),
            // the tool is missing from the rack
            (
                to_fetch.to_vec(),
                Event::CellFailed(Failure::ToolMissing { tool: ToolKind::PressSquare }),
                Failure::ToolMissing { tool: ToolKind::PressSquare },
                None,
            ),
            // the grasp fails
            (
                to_fetch.to_vec(),
                Event::CellFailed(Failure::GraspFailed { tool: ToolKind::PressSquare, reason: "slipped".into() }),
                Failure::GraspFailed { tool: ToolKind::PressSquare, reason: "slipped".into() },
                None,
            ),
            // an unreachable pose during the action: the tool is still held
            (
                holding.to_vec(),
                Event::CellFailed(Failure::Unreachable { reason: "x = 0.9 m".into() }),
                Failure::Unreachable { reason: "x = 0.9 m".into() },
                Some(ToolKind::PressSquare),
            ),
            // the cell stops answering while acting
            (holding.to_vec(), Event::Timeout { waited_ms: 1000 }, Failure::CellTimeout { waited_ms: 1000 }, {
                Some(ToolKind::PressSquare)
            }),
            // Ctrl-C while planning with nothing held
            (vec![Event::Start, Event::Perceived], Event::Stop, Failure::Stopped, None),
            // the planner fails
            (
                vec![Event::Start, Event::Perceived],
                Event::PlanFailed { reason: "no stages".into() },
                Failure::PlanFailed { reason: "no stages".into() },
                None,
            ),
        ];
        for (before, e, failure, held) in cases {
            let s = next(&run(&before), &e).unwrap();
            assert_eq!(s, State::Failed { failure: failure.clone(), held }, "{}", failure);
            assert!(s.is_terminal());
            assert!(matches!(next(&s, &Event::Start), Err(TransitionError::Finished { .. })));
        }
        // a failed return leaves the tool in the gripper
        let returning = [
            Event::Start,
            Event::Perceived,
            Event::Planned(press),
            Event::ToolFetched,
            Event::ActionDone,
            Event::Lifted,
            Event::Perceived,
            Event::GoalReached,
        ];
        let failure = Failure::GraspFailed { tool: ToolKind::PressSquare, reason: "did not let go".into() };
        let s = next(&run(&returning), &Event::CellFailed(failure.clone())).unwrap();
        assert_eq!(s, State::Failed { failure, held: Some(ToolKind::PressSquare) });
    }

    #[test]
    fn events_out_of_place_are_refused() {
        assert!(matches!(next(&State::Idle, &Event::ToolFetched), Err(TransitionError::Unexpected { .. })));
        let acting = run(&[Event::Start, Event::Perceived, Event::Planned(action(ToolKind::PressSquare))]);
        assert!(matches!(next(&acting, &Event::Lifted), Err(TransitionError::Unexpected { .. })));
        let perceiving = run(&[Event::Start]);
        let planning = run(&[Event::Start, Event::Perceived]);
        assert!(
            matches!(next(&planning, &Event::CellFailed(Failure::Stopped)), Err(TransitionError::Unexpected { .. })),
            "planning is not a cell op"
        );
        // observing is: a cell gone while the cameras were asked ends the run there, the tool accounted for
        let gone = Failure::CellGone { noticed_ms: 80 };
        assert_eq!(
            next(&perceiving, &Event::CellFailed(gone.clone())),
            Ok(State::Failed { failure: gone, held: None })
        );
        assert!(
            matches!(next(&perceiving, &Event::GoalReached), Err(TransitionError::Unexpected { .. })),
            "the planner has not run"
        );
    }

    fn tool() -> impl Strategy<Value = ToolKind> {
        (0..ToolKind::ALL.len()).prop_map(|i| ToolKind::ALL[i])
    }

    fn event() -> impl Strategy<Value = Event> {
        prop_oneof![
            20 => Just(Event::Perceived),
            20 => tool().prop_map(|t| Event::Planned(action(t))),
            1 => Just(Event::GoalReached),
            20 => Just(Event::ToolFetched),
            20 => Just(Event::ToolReturned),
            20 => Just(Event::ActionDone),
            20 => Just(Event::Lifted),
            5 => Just(Event::ScrapsToClear),
            5 => Just(Event::ScrapsCleared),
            1 => Just(Event::Start),
            1 => Just(Event::PerceptionFailed { reason: "none".into() }),
            1 => tool().prop_map(|tool| Event::CellFailed(Failure::ToolMissing { tool })),
            1 => (0..2000u64).prop_map(|waited_ms| Event::Timeout { waited_ms }),
            1 => Just(Event::Stop),
            5 => tool().prop_map(|tool| Event::Retry(Failure::GraspFailed { tool, reason: "slipped".into() })),
        ]
    }

    proptest! {
        /// Random event sequences: refused events change nothing; the rack (a model kept beside the machine) loses a
        /// tool only on a fetch with the gripper empty and gets it back only on a return; at most one tool is ever
        /// held; `done` means every tool is on the rack.
        #[test]
        fn the_tool_accounting_holds_over_random_events(events in proptest::collection::vec(event(), 0..120)) {
            let mut s = next(&State::Idle, &Event::Start).unwrap();
            let mut on_rack: Vec<ToolKind> = ToolKind::ALL.to_vec();
            for e in &events {
                let before = s.held();
                match next(&s, e) {
                    Err(_) => continue, // the state stays as it was
                    Ok(after) => {
                        match (e, &s, &after) {
                            (Event::ToolFetched, State::FetchingTool { action }, _) => {
                                prop_assert_eq!(before, None, "fetched while holding");
                                let at = on_rack.iter().position(|t| *t == action.tool);
                                prop_assert!(at.is_some(), "{} fetched twice", action.tool.name());
                                on_rack.remove(at.unwrap());
                            }
                            (Event::ToolReturned, State::ReturningTool { tool, .. }, _) => {
                                prop_assert!(!on_rack.contains(tool));
                                on_rack.push(*tool);
                            }
                            _ => prop_assert_eq!(after.held(), before, "{} -> {} changed the held tool", s.name(), after.name()),
                        }
                        // every tool is on the rack or in the gripper, never both, never neither
                        prop_assert_eq!(on_rack.len() + usize::from(after.held().is_some()), ToolKind::ALL.len());
                        if let Some(t) = after.held() {
                            prop_assert!(!on_rack.contains(&t));
                        }
                        if after == State::Done {
                            prop_assert_eq!(on_rack.len(), ToolKind::ALL.len());
                        }
                        s = after;
                    }
                }
            }
        }
    }
}
