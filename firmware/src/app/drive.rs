//! What the driving part of a step does: follow the plan, scan in place
//! while a robot with a narrow view (a camera: colours or ids, less than
//! all round) is lost or its cloud has spread (it looks around
//! for landmarks before it drives on dead reckoning), or turn back when the
//! next step would take the estimate's cloud off the map (the motion guard).

use super::App;
use crate::driver::{Plan, Progress};
use crate::filter::Estimate;
use crate::map::Bounds;
use crate::math;
use crate::model::{BodyCommand, Pose};

/// Turn rate of the scan a lost camera robot makes, and of the motion
/// guard's turn back toward the map, rad/s (before the robot's limits).
pub const SCAN_TURN_RATE_RPS: f32 = 1.5;

/// A camera robot whose estimate's position spread (`√(σx² + σy²)`)
/// reaches this, metres, stops and scans until it is below
/// [`LOOK_DONE_SPREAD_M`]: with a narrow view the robot can drive for many
/// steps with no landmark in view, and dead reckoning alone soon drifts
/// past a metre; turning finds landmarks in a few steps.
pub const LOOK_SPREAD_M: f32 = 0.35;

/// The spread under which a look-around ends, metres.
pub const LOOK_DONE_SPREAD_M: f32 = 0.2;

/// What the driving part of a step did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum DriveMode {
    /// Following the plan (code 0).
    #[default]
    Tracking,
    /// Turning in place to localise: a camera (a view narrower than all
    /// round, colours or ids) whose filter is not localised, or whose
    /// cloud has spread to [`LOOK_SPREAD_M`] (until it is back under
    /// [`LOOK_DONE_SPREAD_M`]) (code 1).
    Scanning,
    /// The motion guard turned the robot back toward the map's centre:
    /// the commanded motion would have taken the estimate, grown by the
    /// cloud's spread and [`AppConfig::guard_margin_m`](super::AppConfig::guard_margin_m), out of the map
    /// (code 2).
    Guarding,
    /// The plan is finished or idle: standing still (code 3).
    Holding,
}

impl DriveMode {
    /// Every mode, in code order.
    pub const ALL: [DriveMode; 4] = [
        DriveMode::Tracking,
        DriveMode::Scanning,
        DriveMode::Guarding,
        DriveMode::Holding,
    ];

    /// The one-byte wire code.
    pub const fn code(self) -> u8 {
        self as u8
    }

    /// The mode of a wire code, `None` for an unknown one.
    pub fn from_u8(code: u8) -> Option<Self> {
        Self::ALL.get(usize::from(code)).copied()
    }

    /// The lower-case name (as in the host's trace).
    pub const fn name(self) -> &'static str {
        match self {
            DriveMode::Tracking => "tracking",
            DriveMode::Scanning => "scanning",
            DriveMode::Guarding => "guarding",
            DriveMode::Holding => "holding",
        }
    }
}

impl<const N: usize, const L: usize, const W: usize, A: crate::filter::Arith> App<N, L, W, A> {
    /// The step's body command (after limits) and what decided it: the
    /// plan, a scan, the motion guard (see [`DriveMode`]). Scans and the
    /// guard apply to waypoint plans only; command segments run open loop.
    pub(super) fn drive(
        &mut self,
        estimate: &Estimate,
        pose: &Pose,
        localised: bool,
        dt_s: f32,
    ) -> (BodyCommand, DriveMode) {
        let closed_loop = matches!(self.driver.plan(), Plan::Random { .. } | Plan::Waypoints(_));
        // A camera (a view narrower than all round, colours or ids) that is
        // not localised turns in place to scan rather than chase waypoints
        // from a pose it does not know (a view all round gains nothing by
        // turning). With ids too: a narrow view drives for a hundred steps
        // with no landmark in view, and the cloud spreads past a metre.
        let f = &self.config.filter;
        if f.camera.enabled && f.fov_half_rad < math::PI && !self.detections.is_empty() {
            self.camera_view = true;
            self.scanning = !localised;
        }
        // A localised camera robot whose cloud spread (no landmark in view
        // for a while) looks around before it drives on. The cloud's own
        // spread counts, not only the reported (refined) estimate's: the
        // refinement's covariance can stay tight on a colour-only track
        // the particles no longer support.
        let spread = estimate
            .position_sigma()
            .max(self.filter.cloud_estimate().position_sigma());
        if self.camera_view && localised {
            if spread >= LOOK_SPREAD_M {
                self.looking = true;
            } else if spread < LOOK_DONE_SPREAD_M {
                self.looking = false;
            }
        } else {
            self.looking = false;
        }
        let planned = self.driver.command(pose, dt_s);
        if self.driver.progress() == Progress::Done {
            return (self.config.robot.limit(planned), DriveMode::Holding);
        }
        if closed_loop && (self.scanning || self.looking) {
            let scan = BodyCommand {
                speed_mps: 0.0,
                turn_rate_rps: SCAN_TURN_RATE_RPS,
            };
            return (self.config.robot.limit(scan), DriveMode::Scanning);
        }
        let command = self.config.robot.limit(planned);
        if closed_loop {
            if let Some(back) = guard(
                self.map.bounds(),
                estimate,
                self.config.guard_margin_m,
                self.config.filter.camera.lost_spread_m,
                command,
                dt_s,
            ) {
                return (self.config.robot.limit(back), DriveMode::Guarding);
            }
        }
        (command, DriveMode::Tracking)
    }
}

/// The motion guard: `Some(turn toward the map's centre)` when `command`
/// over `dt_s` would take the estimate, grown by its position spread and
/// `margin_m`, out of `bounds` (moving outward), else `None`. A cloud
/// spread wider than `max_spread_m` is not a position to guard (it is
/// still searching; the scan or the plan decides).
pub fn guard(
    bounds: &Bounds,
    estimate: &Estimate,
    margin_m: f32,
    max_spread_m: f32,
    command: BodyCommand,
    dt_s: f32,
) -> Option<BodyCommand> {
    let spread = estimate.position_sigma();
    // A NaN spread is no position to guard either.
    let searching = spread.is_nan() || spread >= max_spread_m;
    if searching || command.speed_mps <= 0.0 {
        return None;
    }
    let p = estimate.pose;
    let (s, c) = (math::sin(p.theta), math::cos(p.theta));
    let step = command.speed_mps * dt_s;
    let (vx, vy) = (step * c, step * s);
    let (nx, ny) = (p.x + vx, p.y + vy);
    let m = margin_m + spread;
    let out = (nx > bounds.max_x - m && vx > 0.0)
        || (nx < bounds.min_x + m && vx < 0.0)
        || (ny > bounds.max_y - m && vy > 0.0)
        || (ny < bounds.min_y + m && vy < 0.0);
    if !out {
        return None;
    }
    let centre = [
        0.5 * (bounds.min_x + bounds.max_x),
        0.5 * (bounds.min_y + bounds.max_y),
    ];
    let to_centre = crate::geometry::bearing([p.x, p.y, p.theta], centre);
    Some(BodyCommand {
        speed_mps: 0.0,
        turn_rate_rps: if to_centre >= 0.0 {
            SCAN_TURN_RATE_RPS
        } else {
            -SCAN_TURN_RATE_RPS
        },
    })
}
