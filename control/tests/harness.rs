//! `start` waits for the harness: caught mid-walk with `hold`, Hume is
//! raised back to its held height, and a `start` during the raise is refused
//! with the reason (lowered at once, the hand-over would begin from a
//! crouch). Once the harness is still, `start` walks again.

mod common;

use common::Walk;
use pointfoot_control::walking::{ModeCommand, Phase};

#[test]
fn start_is_refused_while_the_harness_raises_the_robot_and_walks_once_it_is_still() {
    let mut w = Walk::new();
    w.until(20_000, |w| w.stack.machine().steps() >= 3);
    w.stack.command(ModeCommand::Hold).unwrap();
    w.until(5_000, |w| w.stack.machine().phase() == Phase::Held);

    // Held, and raised from where it was caught: every `start` until the
    // harness is still is refused, and queues nothing.
    let mut refused = 0;
    for _ in 0..20_000 {
        w.sense();
        w.control();
        // Between ticks, as the loop takes commands: the state machine has
        // seen this tick's measurement.
        if w.m.harness_moving {
            let reason = w.stack.command(ModeCommand::Start).unwrap_err();
            assert!(reason.contains("harness is still raising"), "{reason}");
            refused += 1;
        } else if refused > 0 {
            break;
        }
        w.serve();
        assert_eq!(w.stack.machine().phase(), Phase::Held, "after {refused} refusals");
    }
    assert!(refused > 100, "the raise took {refused} ticks: the check saw no raise");
    assert!(!w.m.harness_moving, "still raising after 20 s");

    w.stack.command(ModeCommand::Start).unwrap();
    let steps = w.stack.machine().steps();
    w.until(20_000, |w| w.stack.machine().steps() >= steps + 3);
    assert!(w.stack.machine().fall().is_none(), "{:?}", w.stack.machine().fall());
}
