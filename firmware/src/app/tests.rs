//! Tests of the control step and its drive modes.
use super::*;

#[test]
fn the_guard_turns_back_at_the_edge() {
    let b = Bounds::square(10.0);
    let est = |x: f32, y: f32, theta: f32, sigma: f32| Estimate {
        pose: Pose { x, y, theta },
        cov: [sigma * sigma, 0.0, 0.0, sigma * sigma, 0.0, 0.01],
        n_eff: 100.0,
    };
    let ahead = BodyCommand {
        speed_mps: 1.0,
        turn_rate_rps: 0.0,
    };
    let g = |e: Estimate| guard(&b, &e, 0.5, 2.0, ahead, 0.1);
    // Heading out past the margin: turn toward the centre, on the spot
    // (the centre is to the right of a robot at (9.4, 1) facing +x).
    let back = g(est(9.4, 1.0, 0.0, 0.05)).unwrap();
    assert_eq!(back.speed_mps, 0.0);
    assert!(back.turn_rate_rps < 0.0);
    // ... and to the left when the centre is on the left.
    assert!(g(est(9.4, -1.0, 0.0, 0.05)).unwrap().turn_rate_rps > 0.0);
    // Heading back in, or along the edge, or well inside: no guard.
    assert_eq!(g(est(9.4, 1.0, PI_F, 0.05)), None);
    assert_eq!(g(est(9.4, 1.0, 0.5 * PI_F, 0.05)), None);
    assert_eq!(g(est(8.0, 1.0, 0.0, 0.05)), None);
    // The cloud's spread grows the estimate: 1 m of spread at 8 m.
    assert!(g(est(8.5, 1.0, 0.0, 1.0 / 2f32.sqrt())).is_some());
    // A cloud spread wider than the limit is still searching.
    assert_eq!(g(est(9.4, 1.0, 0.0, 3.0)), None);
    // Standing still or reversing is not guarded.
    let still = BodyCommand {
        speed_mps: 0.0,
        turn_rate_rps: 1.0,
    };
    assert_eq!(
        guard(&b, &est(9.9, 0.0, 0.0, 0.05), 0.5, 2.0, still, 0.1),
        None
    );
}

const PI_F: f32 = core::f32::consts::PI;
use core::error::Error;

#[test]
fn errors_are_core_errors_and_chain_their_cause() {
    let e = ConfigError::Filter(FilterError::NoParticles);
    let cause = e.source().expect("a wrapped filter error");
    assert_eq!(cause.to_string(), FilterError::NoParticles.to_string());
    assert!(ConfigError::EmptyMap.source().is_none());
    let step: StepError<ErrorKind, ErrorKind> = StepError::Encoders(ErrorKind::Timeout);
    assert_eq!(step.to_string(), "encoders: Timeout");
    let all: [&dyn Error; 5] = [
        &ModelError::InvalidGeometry,
        &MapError::InvalidBounds,
        &DriverError::Empty,
        &ErrorKind::Bus,
        &step,
    ];
    assert!(all.iter().all(|e| !e.to_string().is_empty()));
}

#[test]
fn set_up_builds_the_map_and_restart_refuses_an_empty_one() {
    let config = AppConfig {
        particles: 50,
        ..AppConfig::default()
    };
    let mut app: App<64, 4, 4> = App::unconfigured(Bounds::square(1.0));
    let lms = [Landmark::new(0, 1.0, 2.0, crate::map::Class::Red)];
    app.set_up(config, Bounds::square(5.0), &lms, Plan::Idle)
        .unwrap();
    assert!(app.is_ready());
    assert_eq!(app.map().len(), 1);
    assert_eq!(app.map().bounds(), &Bounds::square(5.0));
    assert_eq!(app.filter().len(), 50);
    let too_many = [lms[0]; 5].map(|mut l| {
        l.id += 1;
        l
    });
    assert!(app
        .set_up(config, Bounds::square(5.0), &too_many, Plan::Idle)
        .is_err());
    assert!(!app.is_ready());
    app.map_mut().reset(Bounds::square(5.0)).unwrap();
    assert_eq!(app.restart(Plan::Idle), Err(ConfigError::EmptyMap));
}

/// A world that stands still and reports the same detections every step.
struct Seen(Detections);

impl crate::hal::ErrorType for Seen {
    type Error = core::convert::Infallible;
}

impl crate::hal::WheelEncoders for Seen {
    fn read_counts(&mut self) -> Result<crate::hal::EncoderCounts, Self::Error> {
        Ok(crate::hal::EncoderCounts::default())
    }
}

impl BearingSensor for Seen {
    fn read_detections(&mut self, out: &mut Detections) -> Result<(), Self::Error> {
        out.clone_from(&self.0);
        Ok(())
    }
}

impl Motors for Seen {
    fn set_wheel_speeds(&mut self, _: WheelSpeeds) -> Result<(), Self::Error> {
        Ok(())
    }
}

/// The first step's drive mode of a robot at the origin facing +x, its
/// cloud drawn with position σ `sigma` per axis, that sees a red landmark
/// dead ahead (as a colour when `colour`, else by its id) in a view of
/// half-width `fov_half` (rad).
fn first_mode(sigma: f32, colour: bool, fov_half: f32) -> DriveMode {
    use crate::hal::Detection;
    use crate::map::Class;
    let mut config = AppConfig {
        particles: 200,
        init: InitMode::Around {
            pose: Pose::ORIGIN,
            sigma: [sigma, sigma, 0.01],
        },
        ..AppConfig::default()
    };
    config.filter.fov_half_rad = fov_half;
    let mut app: App<200, 4, 4> = App::unconfigured(Bounds::square(20.0));
    let lms = [
        Landmark::new(0, 8.0, 0.0, Class::Red),
        Landmark::new(1, -8.0, 5.0, Class::Blue),
    ];
    let plan = Plan::Waypoints([(10.0, 10.0)].into_iter().collect());
    app.set_up(config, Bounds::square(20.0), &lms, plan)
        .unwrap();
    let det = if colour {
        Detection::by_class(0.0, Class::Red)
    } else {
        Detection::with_id(0.0, Class::Red, 0)
    };
    let mut world = Seen([det].into_iter().collect());
    let out = app
        .step(
            0.1,
            &mut Seen(Detections::new()),
            &mut world,
            &mut Seen(Detections::new()),
        )
        .unwrap();
    assert!(out.localised);
    out.drive_mode
}

#[test]
fn a_camera_robot_whose_cloud_spread_looks_around() {
    let view_90 = 0.25 * PI_F;
    // Tight: it drives on.
    assert_eq!(first_mode(0.05, true, view_90), DriveMode::Tracking);
    assert_eq!(first_mode(0.05, false, view_90), DriveMode::Tracking);
    // Localised, but spread past LOOK_SPREAD_M: it scans where it stands,
    // with colours or with ids (a narrow view is the reason, not the ids).
    let wide = LOOK_SPREAD_M; // per axis: √2 × this in all
    assert_eq!(first_mode(wide, true, view_90), DriveMode::Scanning);
    assert_eq!(first_mode(wide, false, view_90), DriveMode::Scanning);
    // A view all round gains nothing by turning: it drives on, however wide.
    assert_eq!(first_mode(wide, true, PI_F), DriveMode::Tracking);
    assert_eq!(first_mode(wide, false, PI_F), DriveMode::Tracking);
}
