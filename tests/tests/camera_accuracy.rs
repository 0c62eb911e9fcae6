//! The camera's accuracy in CI: the six `camera-*` eval scenarios (colours
//! only, a 90°, 120° or 180° view, clean and with 10 % class confusion plus
//! 5 % outliers) over a few seeds, on the metrics that do not flatter
//! (`host_sim::eval::metrics`): held to a floor of what the camera filter
//! achieves today (a regression test), and, with `--ignored`, to issue
//! 17's targets, which it meets on these seeds since drift's estimated
//! offset (ignored until the issue is closed on the 200-seed sets).
//!
//! The runs are deterministic: the same source gives the same numbers, so a
//! failure here is a change in what the filter computes, never chance.

use host_sim::eval::{self, EvalArgs, ScenarioStats, CAMERA_SCENARIOS};

// Issue 17's targets. The ignored test holds each camera scenario to them over
// SEEDS seeds of STEPS steps: the issue's own table (seeds 1–10, 800
// steps), so its numbers are the issue's. Six scenarios × 10 seeds × 800
// steps take about 37 s of CPU, 20 s on two cores.
//
// - Converged to the right pose within 300 steps (error under 1 m from a
//   step ≤ 300 to the end): the issue asks ≥ 95 % of runs. Ten seeds
//   cannot show 95 % per scenario (it would mean 10/10; a filter that
//   meets 97 % gives 10/10 only three times in four), so each scenario may
//   miss one seed (≥ 9/10) and the six pooled must reach the 95 %.
// - Confidently wrong (σ < 0.5 m while the error is over 2 m): at most 1 %
//   of all steps of all runs of each scenario.
// - Runs whose true robot leaves the map: none.
// - Inside the covariance's 99 % ellipse from the converged step on: at
//   least 95 % of those steps, pooled over the runs of each scenario
//   (thousands of steps, so the share is not a small-sample number and
//   needs no margin).

/// Seeds per scenario (1 to `SEEDS`).
const SEEDS: u32 = 10;
/// Steps per run: the issue's 800. Long enough for a wrong belief to drive
/// the robot off the map (before the camera filter none had left it by
/// step 400, six of ten at 90° by step 800).
const STEPS: u32 = 800;

/// What a camera scenario is held to.
struct Thresholds {
    /// Least share of runs converged to the right pose, per scenario.
    right_per_scenario: f64,
    /// Least share of runs converged to the right pose, the six pooled.
    right_pooled: f64,
    /// Largest share of confidently-wrong steps, per scenario.
    confidently_wrong_max: f64,
    /// Most runs whose true robot leaves the map, per scenario.
    runs_off_map_max: usize,
    /// Least share of steps inside the 99 % ellipse once converged, per
    /// scenario.
    consistent_min: f64,
    /// Scenarios held to their own largest confidently-wrong share instead
    /// of `confidently_wrong_max` (name, share).
    wrong_exceptions: &'static [(&'static str, f64)],
}

/// Issue 17's targets (see above). Met on these seeds since a colour-only
/// track reports its window's estimated offset (`filter::refine::drift`,
/// `Offset::Estimated`): camera-120 95.7 % of converged steps inside the
/// 99 % ellipse is the lowest (93.3 % before); over seeds 1–200 and
/// 1001–1200 camera-90-noisy, the last below 95 % there, is at 95.8 /
/// 96.3 %.
const TARGETS: Thresholds = Thresholds {
    right_per_scenario: 0.9,
    right_pooled: 0.95,
    confidently_wrong_max: 0.01,
    runs_off_map_max: 0,
    consistent_min: 0.95,
    wrong_exceptions: &[],
};

/// What the camera filter achieves today on these seeds, less a margin: a
/// floor that fails on any change that loses ground. Today (the look-around
/// of `firmware::app::drive`, the refined estimate of
/// `firmware::filter::refine` with its match probabilities, a colour-only
/// detection's outlier density from the view and the landmarks in it, the
/// observed information of the match mixture as its covariance, a
/// colour-only track that fits better keeping its pose, the reported
/// covariance widened by the track's innovation window
/// (`filter::refine::drift`), and the encoder model's motion noise): every
/// scenario 10 of 10 right by step 300 (camera-90-noisy's seed 7, which
/// settled 2.5 m off with a tight cloud before issue 17's phase 7, is
/// right now), at most 0.09 % of steps confidently wrong (camera-90 and
/// camera-90-noisy), no run off the map, at least 95.7 % of converged steps
/// inside the ellipse (camera-120; camera-90-noisy 99.6 %).
const FLOOR: Thresholds = Thresholds {
    right_per_scenario: 1.0,
    right_pooled: 1.0,
    confidently_wrong_max: 0.005,
    runs_off_map_max: 0,
    consistent_min: 0.95,
    wrong_exceptions: &[],
};

fn camera_stats() -> Vec<ScenarioStats> {
    let args = EvalArgs {
        seeds: SEEDS,
        first_seed: 1,
        steps: STEPS,
        quiet: true,
        ..EvalArgs::default()
    };
    let scenarios: Vec<&eval::Scenario> = CAMERA_SCENARIOS
        .iter()
        .map(|n| eval::scenario(n).unwrap_or_else(|| panic!("no scenario {n}")))
        .collect();
    let results = eval::run_all(&args, &scenarios, eval::jobs(None)).expect("the runs run");
    eval::by_scenario(&scenarios, &results)
}

/// Every target a scenario misses, as sentences.
fn misses(st: &ScenarioStats, t: &Thresholds) -> Vec<String> {
    let mut out = Vec::new();
    let right = st.converged_right as f64 / st.runs as f64;
    if right < t.right_per_scenario {
        out.push(format!(
            "{}: {}/{} runs right by step 300 (seeds {:?} not), want ≥ {:.0} %",
            st.name,
            st.converged_right,
            st.runs,
            st.wrong_seeds,
            100.0 * t.right_per_scenario
        ));
    }
    let wrong = st.confidently_wrong.share();
    let wrong_max = t
        .wrong_exceptions
        .iter()
        .find(|(name, _)| *name == st.name)
        .map_or(t.confidently_wrong_max, |&(_, max)| max);
    if wrong.is_nan() || wrong > wrong_max {
        out.push(format!(
            "{}: {:.2} % of steps confidently wrong, want ≤ {:.1} %",
            st.name,
            100.0 * wrong,
            100.0 * wrong_max
        ));
    }
    if st.runs_off_map > t.runs_off_map_max {
        out.push(format!(
            "{}: {} runs left the map (seeds {:?}, {} steps outside), want ≤ {}",
            st.name, st.runs_off_map, st.off_map_seeds, st.off_map_steps, t.runs_off_map_max
        ));
    }
    // No converged step at all counts as a miss, not as a pass.
    let inside = st.consistent_converged.share();
    if inside.is_nan() || inside < t.consistent_min {
        out.push(format!(
            "{}: {:.1} % of converged steps inside the 99 % ellipse, want ≥ {:.0} %",
            st.name,
            100.0 * inside,
            100.0 * t.consistent_min
        ));
    }
    out
}

/// Every threshold the six camera scenarios miss, pooled check included.
fn all_misses(all: &[ScenarioStats], t: &Thresholds) -> Vec<String> {
    let mut missed: Vec<String> = all.iter().flat_map(|st| misses(st, t)).collect();
    let runs: usize = all.iter().map(|s| s.runs).sum();
    let right: usize = all.iter().map(|s| s.converged_right).sum();
    if (right as f64) < t.right_pooled * runs as f64 {
        missed.push(format!(
            "pooled: {right}/{runs} runs right by step 300, want ≥ {:.0} %",
            100.0 * t.right_pooled
        ));
    }
    missed
}

#[test]
fn camera_scenarios_hold_their_ground() {
    let all = camera_stats();
    assert_eq!(all.len(), CAMERA_SCENARIOS.len());
    let missed = all_misses(&all, &FLOOR);
    assert!(
        missed.is_empty(),
        "the camera lost ground:\n  {}\n\n{}",
        missed.join("\n  "),
        eval::report::tables(&all)
    );
}

#[test]
#[ignore = "issue 17's targets (met on these seeds; the issue is judged on 200 seeds); run with --ignored"]
fn camera_scenarios_meet_issue_17s_targets() {
    let all = camera_stats();
    let missed = all_misses(&all, &TARGETS);
    assert!(
        missed.is_empty(),
        "the camera misses issue 17's targets:\n  {}\n\n{}",
        missed.join("\n  "),
        eval::report::tables(&all)
    );
}

#[test]
fn the_targets_catch_a_confidently_wrong_scenario() {
    // The check itself must be able to fail: a scenario with every step
    // sure and wrong, off the map and never converged misses every target.
    let mut st = eval::stats("made-up", &[]);
    st.runs = 10;
    st.wrong_seeds = (1..=10).collect();
    st.confidently_wrong = eval::metrics::Count { hits: 10, of: 10 };
    st.runs_off_map = 1;
    st.off_map_seeds = vec![3];
    assert_eq!(
        misses(&st, &TARGETS).len(),
        4,
        "{:?}",
        misses(&st, &TARGETS)
    );
    // And one that meets them passes.
    st.converged_right = 10;
    st.wrong_seeds.clear();
    st.confidently_wrong = eval::metrics::Count { hits: 0, of: 10 };
    st.runs_off_map = 0;
    st.consistent_converged = eval::metrics::Count { hits: 99, of: 100 };
    assert!(
        misses(&st, &TARGETS).is_empty(),
        "{:?}",
        misses(&st, &TARGETS)
    );
}
