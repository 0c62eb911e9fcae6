//! Software-in-the-loop scenarios: the firmware core linked in-process
//! against the simulated world, in each of the seed's three modes.

use host_sim::config::{Mode, Obs, SimConfig};
use host_sim::output::trace_csv;
use tests::run_sil;

#[test]
fn default_random_runs_converge_from_a_global_start_for_seeds_1_to_10() {
    for seed in 1..=10 {
        let cfg = SimConfig {
            seed,
            steps: 600,
            ..SimConfig::default()
        };
        let (_, s) = run_sil(&cfg);
        let conv = s
            .converged_step
            .unwrap_or_else(|| panic!("seed {seed} never converged"));
        assert!(conv <= 100, "seed {seed}: converged at step {conv}");
        let p = s.position_rmse_m.unwrap();
        let h = s.heading_rmse_deg.unwrap();
        assert!(p <= 0.3, "seed {seed}: position RMSE {p} m");
        assert!(h <= 2.0, "seed {seed}: heading RMSE {h} deg");
    }
}

#[test]
fn obs_one_converges_for_most_seeds() {
    let mut converged = 0;
    for seed in 1..=10 {
        let cfg = SimConfig {
            seed,
            steps: 600,
            obs: Obs::One,
            ..SimConfig::default()
        };
        let (_, s) = run_sil(&cfg);
        converged += usize::from(s.converged_step.is_some());
    }
    assert!(
        converged >= 7,
        "only {converged}/10 seeds converged with --obs one"
    );
}

#[test]
fn chosen_mode_stops_on_the_last_waypoint() {
    let cfg = SimConfig {
        mode: Mode::Chosen,
        waypoints: vec![[10.0, 0.0], [10.0, 10.0], [-5.0, 12.0], [-8.0, -3.0]],
        steps: 5000,
        ..SimConfig::default()
    };
    let (rec, _) = run_sil(&cfg);
    assert!(rec.steps.len() < 5000, "the robot never stopped");
    let last = rec.steps.last().unwrap();
    let miss = ((last.truth.x + 8.0).powi(2) + (last.truth.y + 3.0).powi(2)).sqrt();
    // The driver stops within 5 cm of where the filter believes the
    // waypoint is; the filter is within a few cm of the truth.
    assert!(miss < 0.3, "stopped {miss} m from the last waypoint");
    // It went through the others in order (within the proximity radius).
    let mut next = 0;
    for s in &rec.steps {
        let [x, y] = cfg.waypoints[next];
        if ((s.truth.x - x).powi(2) + (s.truth.y - y).powi(2)).sqrt() < 1.3 {
            next += 1;
            if next == cfg.waypoints.len() {
                break;
            }
        }
    }
    assert_eq!(next, cfg.waypoints.len(), "waypoints not visited in order");
}

#[test]
fn specific_mode_drives_the_seeds_circle() {
    // 1 m/s at 0.2 rad/s for one full turn: a 5 m radius circle.
    let t = std::f32::consts::TAU / 0.2;
    let ideal = SimConfig {
        mode: Mode::Specific,
        commands: vec![[1.0, 0.2, t]],
        steps: 10_000,
        world: host_sim::config::WorldNoise {
            actuator_sigma: 0.0,
            slip_sigma: 0.0,
            tick_sigma: 0.0,
        },
        ..SimConfig::default()
    };
    let (rec, s) = run_sil(&ideal);
    assert_eq!(rec.steps.len() as u32, ideal.planned_steps());
    // Half way round the truth is 10 m to the left of the start...
    let mid = &rec.steps[rec.steps.len() / 2];
    assert!(
        (mid.truth.y - 10.0).abs() < 0.1 && mid.truth.x.abs() < 0.3,
        "{:?}",
        mid.truth
    );
    // ...and with ideal motors the circle closes.
    let end = rec.steps.last().unwrap();
    assert!(end.truth.x.hypot(end.truth.y) < 0.2, "{:?}", end.truth);
    assert!(s.position_rmse_m.unwrap() < 0.3);

    // With the default (noisy) motors the open-loop circle drifts, but the
    // filter follows it.
    let noisy = SimConfig {
        world: host_sim::config::WorldNoise::default(),
        ..ideal
    };
    let (rec, s) = run_sil(&noisy);
    let end = rec.steps.last().unwrap();
    assert!(end.truth.x.hypot(end.truth.y) < 5.0, "{:?}", end.truth);
    assert!(s.converged_step.is_some());
    assert!(s.position_rmse_m.unwrap() < 0.3);
}

#[test]
fn a_seed_fixes_the_run_and_another_seed_changes_it() {
    let cfg = SimConfig {
        steps: 100,
        ..SimConfig::default()
    };
    let a = trace_csv(&run_sil(&cfg).0);
    let b = trace_csv(&run_sil(&cfg).0);
    assert_eq!(a, b, "same seed, different traces");
    let other = SimConfig { seed: 2, ..cfg };
    assert_ne!(a, trace_csv(&run_sil(&other).0));
}

#[test]
fn large_particle_counts_use_the_large_capacity() {
    let cfg = SimConfig {
        steps: 3,
        particles: 100_000,
        ..SimConfig::default()
    };
    let (rec, _) = run_sil(&cfg);
    assert_eq!(rec.snapshots[0].x.len(), 100_000);
}
