//! The supervisor: feeding only on completed steps, the silence limits
//! (each in isolation, at their edges, across the clock's wrap), recovery.

use robot_drivers::safety::{SafetyConfig, StopReason, Supervisor, Verdict};

const CFG: SafetyConfig = SafetyConfig {
    link_silence_ms: 500,
    camera_silence_ms: 1000,
};

#[test]
fn a_completed_step_with_fresh_inputs_feeds_and_drives() {
    let mut s = Supervisor::new(CFG, 0);
    s.link_frame(90);
    s.camera_frame(90);
    assert_eq!(
        s.step_done(100, true),
        Verdict {
            feed_watchdog: true,
            stop: None
        }
    );
}

#[test]
fn a_failed_step_stops_and_starves_the_watchdog() {
    let mut s = Supervisor::new(CFG, 0);
    for t in [100, 200, 300] {
        let v = s.step_done(t, false);
        assert!(!v.feed_watchdog);
        assert_eq!(v.stop, Some(StopReason::StepFailed));
    }
    // The next completed step feeds again.
    assert!(s.step_done(400, true).feed_watchdog);
}

#[test]
fn link_silence_stops_exactly_after_its_limit() {
    let mut s = Supervisor::new(CFG, 0);
    s.camera_frame(0);
    s.link_frame(1000);
    s.camera_frame(1000);
    assert_eq!(s.step_done(1500, true).stop, None); // 500 ms: at the limit
    assert_eq!(s.step_done(1501, true).stop, Some(StopReason::LinkSilent));
    // The link returns: the motors may drive again.
    s.link_frame(1600);
    assert_eq!(s.step_done(1601, true).stop, None);
}

#[test]
fn camera_silence_stops_after_its_limit() {
    let mut s = Supervisor::new(CFG, 0);
    for t in (0..=1000).step_by(100) {
        s.link_frame(t);
        assert_eq!(s.step_done(t, true).stop, None, "{t}");
    }
    s.link_frame(1001);
    let v = s.step_done(1001, true);
    assert_eq!(v.stop, Some(StopReason::CameraSilent));
    assert!(v.feed_watchdog, "silence is not a hang");
}

#[test]
fn a_zero_limit_is_not_checked() {
    let s = Supervisor::new(
        SafetyConfig {
            link_silence_ms: 0,
            camera_silence_ms: 0,
        },
        0,
    );
    assert_eq!(s.silence(u32::MAX / 2), None);
}

#[test]
fn silences_are_measured_across_the_clock_wrap() {
    let start = u32::MAX - 200;
    let mut s = Supervisor::new(CFG, start);
    s.camera_frame(start);
    s.link_frame(start);
    // 299 ms later, past the wrap.
    assert_eq!(s.silence(start.wrapping_add(299)), None);
    assert_eq!(
        s.silence(start.wrapping_add(501)),
        Some(StopReason::LinkSilent)
    );
}
