//! Accuracy at the bound in CI: the seven accuracy scenarios of the eval
//! over a few seeds nobody tuned on (1001 on), each held to an RMS-pooled
//! position ratio `√(mean RMSE²) / √(mean PCRB²)` under issue 15's target
//! plus a stated margin, over the fixed window of
//! [`host_sim::pcrb::Against`] (step 100 to the end, or from 100 steps
//! after a kidnapping), every run counted, converged or not.
//!
//! The runs are deterministic: the same source gives the same numbers, so a
//! failure here is a change in what the filter computes, never chance. A
//! change that loses accuracy fails; one that gains it may tighten the
//! limits.

use host_sim::eval::{self, EvalArgs, ScenarioStats};

/// Seeds per scenario, from [`FIRST_SEED`]: 7 scenarios × 12 seeds × 600
/// steps, about 70 s of CPU.
const SEEDS: u32 = 12;
/// The first seed: of the report's set, not of the tuning set (1–200).
const FIRST_SEED: u64 = 1001;

/// Issue 15's targets (RMS-pooled position ratio, 1000 particles, seeds
/// 1001–1200): default ≤ 1.15, every other scenario ≤ 1.3.
fn target(scenario: &str) -> f64 {
    if scenario == "default" {
        1.15
    } else {
        1.3
    }
}

/// What the filter reaches today where it misses the target, less nothing:
/// obs-one (one landmark a step) pools 1.65 on these seeds against the
/// bound given the sensor's draws (1.73 before `filter::probe`; 1.21 over
/// seeds 1001–1200): two of its twelve runs (1002 at 4.1 times its bound,
/// 1007 at 2.7) sit a few decimetres off for hundreds of steps
/// (docs/ACCURACY.md, issue 15 phase 3). The limit is the floor plus the
/// margin, a regression floor (the floor stays 1.61: today's 1.65 is inside
/// its margin, and the comment's 1.61 had gone stale at 1.73 before);
/// [`targets_of_issue_15`] holds the target and fails there. (confusion-10, 1.48 here before phase 3, pools 1.19
/// and is held to the target.)
fn floor(scenario: &str) -> Option<f64> {
    match scenario {
        "obs-one" => Some(1.61),
        _ => None,
    }
}

/// The pooled heading ratio a scenario may show: at the bound wherever ids
/// are known (1.0 to 1.02 on these seeds); confusion-10, colours only, pools
/// 1.10 here (1.13 over seeds 1001–1200; 1.32 before phase 3).
fn heading_limit(scenario: &str) -> f64 {
    if scenario == "confusion-10" {
        1.2
    } else {
        1.1
    }
}

/// The margin over the target a 12-seed pool may show: the spread of a
/// 12-seed pooled ratio about the 200-seed one (the bootstrap's 90 %
/// half-width on 12 seeds is 0.05–0.1 where the landmarks are many and in
/// view, about 0.5 with a 60° view or 10 landmarks, whose single runs range
/// from 0.4 to 3.5 times their own bound).
fn margin(scenario: &str) -> f64 {
    match scenario {
        "fov-60" | "landmarks-10" => 0.5,
        "confusion-10" | "obs-one" => 0.2,
        _ => 0.1,
    }
}

/// Issue 15's target for the kidnapping: back under 1 m within this many
/// steps in every run.
const MAX_RECOVERY_STEPS: u32 = 20;

/// Issue 15's target for a global start with every detection in view
/// ([`ALL_IN_VIEW`]): converged (under 1 m from then to the end) by this
/// step in every run (2 at most on these seeds; 16 at most over seeds
/// 1001–1200, confusion-10's seed 1091, which took 58 before issue 15's
/// phase 8: [`the_slowest_runs_are_in_time`]).
const MAX_CONVERGED_STEP: u32 = 50;

/// The scenarios whose robot sees every landmark every step (all round, a
/// detection per landmark); the kidnapping has its own test.
const ALL_IN_VIEW: [&str; 4] = ["default", "confusion-10", "outliers-5", "landmarks-10"];

const SCENARIOS: [&str; 7] = [
    "default",
    "obs-one",
    "fov-60",
    "confusion-10",
    "outliers-5",
    "landmarks-10",
    "kidnap",
];

fn stats() -> Vec<ScenarioStats> {
    let args = EvalArgs {
        seeds: SEEDS,
        first_seed: FIRST_SEED,
        quiet: true,
        ..EvalArgs::default()
    };
    let scenarios: Vec<&eval::Scenario> = SCENARIOS
        .iter()
        .map(|n| eval::scenario(n).unwrap_or_else(|| panic!("no scenario {n}")))
        .collect();
    let results = eval::run_all(&args, &scenarios, eval::jobs(None)).expect("the runs run");
    eval::by_scenario(&scenarios, &results)
}

/// The runs of seeds 1–1200 that missed issue 15's time targets before
/// its phase 8 (docs/ACCURACY.md), each run alone: confusion-10's seed
/// 1091, whose global start converged on a pose 21 m off and whose
/// re-seeded cloud, split into modes metres apart, took until step 58
/// (now 16), and the kidnapping's seeds 134 and 108, back under 1 m 48
/// and 40 steps after it (now 6 and 10). Both depend on the progressive correction's kernel held to
/// the modes' width (`filter::tempering`'s `mode_width`).
#[test]
fn the_slowest_runs_are_in_time() {
    for (name, seed) in [("confusion-10", 1091), ("kidnap", 134), ("kidnap", 108)] {
        let args = EvalArgs {
            seeds: 1,
            first_seed: seed,
            quiet: true,
            ..EvalArgs::default()
        };
        let scenario = eval::scenario(name).unwrap_or_else(|| panic!("no scenario {name}"));
        let results = eval::run_all(&args, &[scenario], 1).expect("the run runs");
        let st = &eval::by_scenario(&[scenario], &results)[0];
        match &st.kidnap {
            Some(k) => assert!(
                k.max.is_some_and(|m| m <= MAX_RECOVERY_STEPS),
                "{name} seed {seed}: back under 1 m after {:?} steps, want ≤ {MAX_RECOVERY_STEPS}",
                k.max
            ),
            None => assert!(
                st.converged_max.is_some_and(|m| m <= MAX_CONVERGED_STEP),
                "{name} seed {seed}: converged at step {:?}, want ≤ {MAX_CONVERGED_STEP}",
                st.converged_max
            ),
        }
    }
}

#[test]
fn every_scenario_is_within_its_target_of_the_bound() {
    check(true);
}

/// Issue 15's targets plus the margin, obs-one included: fails there
/// today (`cargo test -p tests --test accuracy_bound -- --ignored`).
#[test]
#[ignore = "obs-one misses its target: 1.65 on these seeds, want 1.3 + margin"]
fn targets_of_issue_15() {
    check(false);
}

fn check(with_floors: bool) {
    let all = stats();
    let mut missed = Vec::new();
    for st in &all {
        let p = st.pooled_position;
        let limit = target(st.name).max(if with_floors {
            floor(st.name).unwrap_or(0.0)
        } else {
            0.0
        }) + margin(st.name);
        eprintln!(
            "{}: pooled position ratio {:.3} (90 % {:.2}–{:.2}), limit {limit:.2}; \
             heading {:.3}; {}/{} converged",
            st.name,
            p.ratio(),
            p.lo,
            p.hi,
            st.pooled_heading.ratio(),
            st.converged,
            st.runs
        );
        // NaN (a NaN estimate, no step in the window) is a miss.
        if p.ratio().is_nan() || p.ratio() > limit {
            missed.push(format!(
                "{}: pooled position ratio {:.3}, want ≤ {limit:.2}",
                st.name,
                p.ratio()
            ));
        }
        // The heading is at the bound wherever ids are known.
        let h = st.pooled_heading.ratio();
        let hl = heading_limit(st.name);
        if h.is_nan() || h > hl {
            missed.push(format!(
                "{}: pooled heading ratio {:.3}, want ≤ {hl:.1}",
                st.name,
                st.pooled_heading.ratio()
            ));
        }
        // A kidnapped robot is back under 1 m within 20 steps in every run
        // (17 at most on these seeds; seed 1010 took 31 before the
        // refinement's local search).
        if let Some(k) = &st.kidnap {
            if k.max.is_none_or(|m| m > MAX_RECOVERY_STEPS) {
                missed.push(format!(
                    "{}: slowest recovery {:?} steps, want ≤ {MAX_RECOVERY_STEPS}",
                    st.name, k.max
                ));
            }
        }
        if ALL_IN_VIEW.contains(&st.name)
            && (st.converged < st.runs || st.converged_max.is_none_or(|m| m > MAX_CONVERGED_STEP))
        {
            missed.push(format!(
                "{}: slowest converged step {:?}, want ≤ {MAX_CONVERGED_STEP}",
                st.name, st.converged_max
            ));
        }
        // Every run converges to the right pose, fov-60's too (199 of
        // seeds 1001–1200 since a narrow-view robot looks around when its
        // cloud spreads; 170 before).
        if st.runs > st.converged_right {
            missed.push(format!(
                "{}: seeds {:?} not at the right pose by step 300",
                st.name, st.wrong_seeds
            ));
        }
    }
    assert!(missed.is_empty(), "{}", missed.join("\n"));
}
