//! Faults a served cell injects on purpose ([`ServeOptions::faults`](super::ServeOptions)), so that the executive's
//! handling of each can be tested in every state: the cell's process killed while the executive waits on a command,
//! a camera frame dropped or delayed, a tool's grasp failing. Each names the request it strikes by kind and count:
//! `kill:act:1` (SIGKILL on the first act request, before it runs), `kill-after:observe:1` (SIGKILL right after
//! answering the first observe: while the executive perceives and plans), `drop:observe:2` (the second frame rendered
//! and announced but never published), `delay:observe:1:300` (its answer 300 ms late), `grasp:fetch:1` (the first
//! fetch fails to grasp, the tool left in its slot).
use super::RequestKind;
use std::time::Duration;

/// What an injected fault does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaultKind {
    /// The cell's process kills itself (SIGKILL: no clean-up, as a crash) on receiving the request.
    Kill,
    /// The process kills itself right after answering the request.
    KillAfter,
    /// The frame of an observe request is rendered and announced but never published.
    Drop,
    /// The answer comes this late.
    Delay(Duration),
    /// A fetch fails to grasp its tool, which stays in its slot.
    Grasp,
}

/// One fault: what it does, to the `nth` request (from 1) of `kind`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Fault {
    /// What it does.
    pub what: FaultKind,
    /// The kind of request it strikes.
    pub kind: RequestKind,
    /// Which of them, counted from 1.
    pub nth: u64,
}

/// The request kinds as a fault names them.
const KINDS: [(&str, RequestKind); 6] = [
    ("observe", RequestKind::Observe),
    ("fetch", RequestKind::Fetch),
    ("put-back", RequestKind::PutBack),
    ("act", RequestKind::Act),
    ("lift", RequestKind::Lift),
    ("clear-scraps", RequestKind::ClearScraps),
];

impl std::str::FromStr for Fault {
    type Err = String;

    /// `WHAT:KIND:N[:MS]`, WHAT one of kill, kill-after, drop, delay (with MS), grasp; KIND one of observe, fetch,
    /// put-back, act, lift, clear-scraps.
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = |why: &str| format!("fault '{s}': {why} (WHAT:KIND:N[:MS], e.g. kill:act:1, delay:observe:2:300)");
        let parts: Vec<&str> = s.split(':').collect();
        let (what, kind, nth, ms) = match parts[..] {
            [w, k, n] => (w, k, n, None),
            [w, k, n, ms] => (w, k, n, Some(ms)),
            _ => return Err(bad("three or four fields")),
        };
        let kind = KINDS
            .iter()
            .find(|(name, _)| *name == kind)
            .map(|&(_, k)| k)
            .ok_or_else(|| bad(&format!("unknown request '{kind}': {}", KINDS.map(|(n, _)| n).join(", "))))?;
        let nth = nth.parse::<u64>().ok().filter(|&n| n >= 1).ok_or_else(|| bad("N is a count from 1"))?;
        let what = match (what, ms) {
            ("kill", None) => FaultKind::Kill,
            ("kill-after", None) => FaultKind::KillAfter,
            ("drop", None) if kind == RequestKind::Observe => FaultKind::Drop,
            ("drop", None) => return Err(bad("only a frame (observe) can be dropped")),
            ("grasp", None) if kind == RequestKind::Fetch => FaultKind::Grasp,
            ("grasp", None) => return Err(bad("only a fetch grasps")),
            ("delay", Some(ms)) => {
                FaultKind::Delay(Duration::from_millis(ms.parse::<u64>().map_err(|_| bad("MS is whole milliseconds"))?))
            }
            ("delay", None) => return Err(bad("a delay needs MS")),
            ("kill" | "kill-after" | "drop" | "grasp", Some(_)) => return Err(bad("only a delay takes MS")),
            _ => return Err(bad(&format!("unknown fault '{what}': kill, kill-after, drop, delay, grasp"))),
        };
        Ok(Fault { what, kind, nth })
    }
}

/// The faults of a served cell and how many requests of each kind it has received.
#[derive(Clone, Debug, Default)]
pub(super) struct Faults {
    faults: Vec<Fault>,
    seen: [u64; 8],
}

impl Faults {
    pub(super) fn new(faults: &[Fault]) -> Self {
        Self { faults: faults.to_vec(), seen: [0; 8] }
    }

    /// Counts a request of `kind` and returns the faults that strike it.
    pub(super) fn strike(&mut self, kind: Option<RequestKind>) -> Vec<FaultKind> {
        let Some(kind) = kind else { return Vec::new() };
        let n = &mut self.seen[kind as usize];
        *n += 1;
        let n = *n;
        self.faults.iter().filter(|f| f.kind == kind && f.nth == n).map(|f| f.what).collect()
    }
}

/// Kills this process as a crash would (SIGKILL: no destructor runs, the shared memory is left as it is).
pub(super) fn kill_self() -> ! {
    eprintln!("cell: injected fault: killed");
    // SAFETY: kill(2) on this process's own id has no memory effects here; SIGKILL cannot be caught
    unsafe {
        libc::kill(libc::getpid(), libc::SIGKILL);
    }
    std::process::abort()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faults_parse_and_bad_ones_say_why() {
        let f: Fault = "delay:observe:2:300".parse().unwrap();
        assert_eq!(f, Fault { what: FaultKind::Delay(Duration::from_millis(300)), kind: RequestKind::Observe, nth: 2 });
        assert_eq!("kill-after:put-back:1".parse::<Fault>().unwrap().what, FaultKind::KillAfter);
        for (bad, says) in [
            ("kill:act", "three or four fields"),
            ("kill:jump:1", "unknown request 'jump'"),
            ("kill:act:0", "count from 1"),
            ("drop:act:1", "only a frame"),
            ("grasp:act:1", "only a fetch"),
            ("delay:observe:1", "needs MS"),
            ("delay:observe:1:soon", "whole milliseconds"),
            ("kill:act:1:5", "only a delay"),
            ("melt:act:1", "unknown fault 'melt'"),
        ] {
            let e = bad.parse::<Fault>().unwrap_err();
            assert!(e.contains(says), "{bad}: {e}");
        }
    }

    #[test]
    fn a_fault_strikes_only_its_request() {
        let mut f = Faults::new(&["grasp:fetch:2".parse().unwrap(), "kill:fetch:2".parse().unwrap()]);
        assert!(f.strike(Some(RequestKind::Fetch)).is_empty());
        assert!(f.strike(Some(RequestKind::Act)).is_empty());
        assert_eq!(f.strike(Some(RequestKind::Fetch)), vec![FaultKind::Grasp, FaultKind::Kill]);
        assert!(f.strike(Some(RequestKind::Fetch)).is_empty());
        assert!(f.strike(None).is_empty());
    }
}
