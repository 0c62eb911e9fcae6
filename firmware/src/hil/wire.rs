//! Conversions between the wire types of `hil-protocol` and the core's own:
//! each `wire_*` function gives a core value's wire form, and its partner
//! ([`app_config`], [`landmark`], [`detection`]) reads one back, `None` for
//! a code the core does not know (ranges are checked where the value is
//! used). The round trips are exact.

use crate::app::{AppConfig, InitMode, SteerSource, StepOutput as AppOutput};
use crate::driver::{DriverConfig, Progress, Segment};
use crate::filter::{Arith, Camera, FilterConfig, Fixed, Kld, Recovery, Resampler};
use crate::hal::Detection;
use crate::map::{Class, Landmark};
use crate::model::{DiffDrive, Integration, MotionNoise, Pose};
use hil_protocol::{
    Arithmetic, StepOutput, WireConfig, WireDetection, WireInit, WireLandmark, WireSegment,
};

/// The wire's name of the arithmetic `A` (what a node's `Hello` reports).
///
/// ```
/// use firmware::filter::{Fixed, Float};
/// use firmware::hil::arithmetic;
/// use hil_protocol::Arithmetic;
/// assert_eq!(arithmetic::<Float>(), Arithmetic::Float);
/// assert_eq!(arithmetic::<Fixed>(), Arithmetic::Fixed);
/// ```
pub fn arithmetic<A: Arith>() -> Arithmetic {
    // The names are the same on both sides (`Arith::NAME`,
    // `Arithmetic::name`): the doctest above holds the pairing.
    if A::NAME == Fixed::NAME {
        Arithmetic::Fixed
    } else {
        Arithmetic::Float
    }
}

/// The wire form of a configuration.
pub fn wire_config(c: &AppConfig) -> WireConfig {
    let f = &c.filter;
    WireConfig {
        wheel_radius_m: c.robot.wheel_radius_m,
        wheel_base_m: c.robot.wheel_base_m,
        ticks_per_rev: c.robot.ticks_per_rev,
        max_speed_mps: c.robot.max_speed_mps,
        max_turn_rate_rps: c.robot.max_turn_rate_rps,
        bearing_sigma_rad: f.bearing_sigma_rad,
        outlier_prob: f.outlier_prob,
        fov_half_rad: f.fov_half_rad,
        motion_d_per_m: f.motion.d_per_m,
        motion_d_per_rad: f.motion.d_per_rad,
        motion_rad_per_rad: f.motion.rad_per_rad,
        motion_rad_per_m: f.motion.rad_per_m,
        motion_floor_m: f.motion.floor_m,
        motion_floor_rad: f.motion.floor_rad,
        integration: match f.integration {
            Integration::Euler => 0,
            Integration::Midpoint => 1,
        },
        resampler: match f.resampler {
            Resampler::Systematic => 0,
            Resampler::Stratified => 1,
            Resampler::Multinomial => 2,
            Resampler::Residual => 3,
        },
        resample_ess: f.resample_ess,
        temper_ess: f.temper_ess,
        stage_ess: f.stage_ess,
        max_stages: f.max_stages,
        roughening: f.roughening,
        robust_stages_below_m: f.robust_stages_below_m,
        class_confusion: f.class_confusion,
        recovery_alpha_slow: f.recovery.alpha_slow,
        recovery_alpha_fast: f.recovery.alpha_fast,
        recovery_ratio: f.recovery.ratio,
        recovery_max_fraction: f.recovery.max_fraction,
        kld_enabled: u8::from(f.kld.enabled),
        kld_epsilon: f.kld.epsilon,
        kld_z: f.kld.z,
        kld_bin_xy_m: f.kld.bin_xy_m,
        kld_bin_theta_rad: f.kld.bin_theta_rad,
        kld_min_particles: f.kld.min_particles,
        kld_max_particles: f.kld.max_particles,
        camera_enabled: u8::from(f.camera.enabled),
        camera_miss_prob: f.camera.miss_prob,
        camera_extra_prob: f.camera.extra_prob,
        camera_edge_margin_rad: f.camera.edge_margin_rad,
        camera_outside_ll: f.camera.outside_ll,
        camera_lik_reference: f.camera.lik_reference,
        camera_lost_spread_m: f.camera.lost_spread_m,
        driver_speed_mps: c.driver.speed_mps,
        driver_proximity_m: c.driver.proximity_m,
        driver_stop_radius_m: c.driver.stop_radius_m,
        driver_heading_gain: c.driver.heading_gain,
        driver_max_turn_rate_rps: c.driver.max_turn_rate_rps,
        driver_approach_gain: c.driver.approach_gain,
        particles: c.particles,
        init: match c.init {
            InitMode::Global => WireInit::Global,
            InitMode::Around { pose, sigma } => WireInit::Around {
                pose: [pose.x, pose.y, pose.theta],
                sigma,
            },
        },
        start_pose: [c.start_pose.x, c.start_pose.y, c.start_pose.theta],
        steer: match c.steer {
            SteerSource::Auto => 0,
            SteerSource::Estimate => 1,
            SteerSource::Odometry => 2,
        },
        confident_position_m: c.confident_position_m,
        confident_heading_rad: c.confident_heading_rad,
        guard_margin_m: c.guard_margin_m,
        seed: c.seed,
    }
}

/// The configuration a wire record describes, or `None` for an unknown
/// code (ranges are checked later, by [`AppConfig::validate`]).
pub fn app_config(w: &WireConfig) -> Option<AppConfig> {
    let pose = |p: [f32; 3]| Pose {
        x: p[0],
        y: p[1],
        theta: p[2],
    };
    Some(AppConfig {
        robot: DiffDrive {
            wheel_radius_m: w.wheel_radius_m,
            wheel_base_m: w.wheel_base_m,
            ticks_per_rev: w.ticks_per_rev,
            max_speed_mps: w.max_speed_mps,
            max_turn_rate_rps: w.max_turn_rate_rps,
        },
        filter: FilterConfig {
            bearing_sigma_rad: w.bearing_sigma_rad,
            outlier_prob: w.outlier_prob,
            fov_half_rad: w.fov_half_rad,
            motion: MotionNoise {
                d_per_m: w.motion_d_per_m,
                d_per_rad: w.motion_d_per_rad,
                rad_per_rad: w.motion_rad_per_rad,
                rad_per_m: w.motion_rad_per_m,
                floor_m: w.motion_floor_m,
                floor_rad: w.motion_floor_rad,
            },
            integration: match w.integration {
                0 => Integration::Euler,
                1 => Integration::Midpoint,
                _ => return None,
            },
            resampler: match w.resampler {
                0 => Resampler::Systematic,
                1 => Resampler::Stratified,
                2 => Resampler::Multinomial,
                3 => Resampler::Residual,
                _ => return None,
            },
            resample_ess: w.resample_ess,
            temper_ess: w.temper_ess,
            stage_ess: w.stage_ess,
            max_stages: w.max_stages,
            roughening: w.roughening,
            robust_stages_below_m: w.robust_stages_below_m,
            class_confusion: w.class_confusion,
            recovery: Recovery {
                alpha_slow: w.recovery_alpha_slow,
                alpha_fast: w.recovery_alpha_fast,
                ratio: w.recovery_ratio,
                max_fraction: w.recovery_max_fraction,
            },
            kld: Kld {
                enabled: match w.kld_enabled {
                    0 => false,
                    1 => true,
                    _ => return None,
                },
                epsilon: w.kld_epsilon,
                z: w.kld_z,
                bin_xy_m: w.kld_bin_xy_m,
                bin_theta_rad: w.kld_bin_theta_rad,
                min_particles: w.kld_min_particles,
                max_particles: w.kld_max_particles,
            },
            camera: Camera {
                enabled: match w.camera_enabled {
                    0 => false,
                    1 => true,
                    _ => return None,
                },
                miss_prob: w.camera_miss_prob,
                extra_prob: w.camera_extra_prob,
                edge_margin_rad: w.camera_edge_margin_rad,
                outside_ll: w.camera_outside_ll,
                lik_reference: w.camera_lik_reference,
                lost_spread_m: w.camera_lost_spread_m,
            },
        },
        driver: DriverConfig {
            speed_mps: w.driver_speed_mps,
            proximity_m: w.driver_proximity_m,
            stop_radius_m: w.driver_stop_radius_m,
            heading_gain: w.driver_heading_gain,
            max_turn_rate_rps: w.driver_max_turn_rate_rps,
            approach_gain: w.driver_approach_gain,
        },
        particles: w.particles,
        init: match w.init {
            WireInit::Global => InitMode::Global,
            WireInit::Around { pose: p, sigma } => InitMode::Around {
                pose: pose(p),
                sigma,
            },
        },
        start_pose: pose(w.start_pose),
        steer: match w.steer {
            0 => SteerSource::Auto,
            1 => SteerSource::Estimate,
            2 => SteerSource::Odometry,
            _ => return None,
        },
        confident_position_m: w.confident_position_m,
        confident_heading_rad: w.confident_heading_rad,
        guard_margin_m: w.guard_margin_m,
        seed: w.seed,
    })
}

/// The wire form of a landmark.
pub fn wire_landmark(l: &Landmark) -> WireLandmark {
    WireLandmark {
        id: l.id,
        x: l.x,
        y: l.y,
        class: l.class.code(),
    }
}

/// The landmark a wire record describes, or `None` for an unknown class.
pub fn landmark(w: &WireLandmark) -> Option<Landmark> {
    Class::from_u8(w.class).map(|class| Landmark::new(w.id, w.x, w.y, class))
}

/// The wire form of a detection.
pub fn wire_detection(d: &Detection) -> WireDetection {
    WireDetection {
        bearing_rad: d.bearing_rad,
        class: d.class.code(),
        landmark_id: d.landmark_id,
    }
}

/// The detection a wire record describes, or `None` for an unknown class.
pub fn detection(w: &WireDetection) -> Option<Detection> {
    Class::from_u8(w.class).map(|class| Detection {
        bearing_rad: w.bearing_rad,
        class,
        landmark_id: w.landmark_id,
    })
}

/// The wire form of a segment.
pub fn wire_segment(s: &Segment) -> WireSegment {
    WireSegment {
        speed_mps: s.speed_mps,
        turn_rate_rps: s.turn_rate_rps,
        duration_s: s.duration_s,
    }
}

/// The plan index a step output reports: the driver's index while the
/// plan is active, `u32::MAX` once it is done.
pub fn plan_index(progress: Progress) -> u32 {
    match progress {
        Progress::Active { index } => index,
        Progress::Done => u32::MAX,
    }
}

/// The wire form of one step's output (its plan index by [`plan_index`]).
pub fn wire_output(seq: u32, o: &AppOutput, dropped_frames: u32) -> StepOutput {
    let e = &o.estimate;
    let mut flags = 0u8;
    let mut set = |on: bool, f: u8| {
        if on {
            flags |= f;
        }
    };
    set(o.update.resampled, StepOutput::FLAG_RESAMPLED);
    set(o.update.reinitialised, StepOutput::FLAG_REINITIALISED);
    set(o.steered_on_estimate, StepOutput::FLAG_STEERED_ON_ESTIMATE);
    set(o.progress == Progress::Done, StepOutput::FLAG_PLAN_DONE);
    set(o.sensor_error.is_some(), StepOutput::FLAG_SENSOR_ERROR);
    set(o.localised, StepOutput::FLAG_LOCALISED);
    StepOutput {
        seq,
        estimate: [e.pose.x, e.pose.y, e.pose.theta],
        cov: e.cov,
        n_eff: o.update.n_eff,
        odometry: [o.odometry.x, o.odometry.y, o.odometry.theta],
        wheels: [o.wheels.left_mps, o.wheels.right_mps],
        command: [o.command.speed_mps, o.command.turn_rate_rps],
        used: o.update.used,
        rejected: o.update.rejected,
        stages: o.update.stages,
        flags,
        plan_index: plan_index(o.progress),
        dropped_frames,
        drive_mode: o.drive_mode.code(),
        step_cycles: 0,
    }
}
