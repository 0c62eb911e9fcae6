//! The firmware as the run loop sees it, on each target: the core called
//! directly ([`Direct`], through the same wire-to-app adapter the HIL node
//! uses) or a node over a link ([`Linked`], `sil` and `qemu`).

use super::{SimError, LANDMARK_CAPACITY};
use crate::config::MAX_PLAN;
use crate::link::{Client, FirmwareLinkStats, LinkFaults, LinkReport, StepResult};
use crate::record::ParticleSnapshot;
use firmware::app::{App, AppConfig};
use firmware::driver::Plan;
use firmware::filter::{Arith, Float};
use firmware::hil::step_app;
use firmware::map::{Bounds, Landmark};
use hil_protocol::{Arithmetic, StepInput};

/// The firmware as the run loop sees it, whatever the target.
pub(super) trait Firmware {
    /// Sets the firmware up for a run whose sensor reports at most
    /// `max_detections` a step (`--max-detections`).
    fn start(
        &mut self,
        cfg: &AppConfig,
        max_detections: u32,
        bounds: &Bounds,
        landmarks: &[Landmark],
        plan: &Plan<MAX_PLAN>,
    ) -> Result<(), SimError>;
    fn step(&mut self, input: StepInput) -> Result<StepResult, SimError>;
    fn particles(&mut self, seq: u32) -> Result<Option<ParticleSnapshot>, SimError>;
    fn report(&mut self) -> Option<LinkReport>;
    /// Nanoseconds spent in the filter alone, where this process can
    /// time it (the core in-process: `direct` and `sil`).
    fn filter_ns(&self) -> Option<u64> {
        None
    }
}

use crate::link::transport::host_clock_ns;

/// The core called directly, its filter in the arithmetic `A`.
pub(super) struct Direct<const N: usize, A: Arith = Float> {
    pub(super) app: Option<Box<App<N, LANDMARK_CAPACITY, MAX_PLAN, A>>>,
}

impl<const N: usize, A: Arith> Firmware for Direct<N, A> {
    fn start(
        &mut self,
        cfg: &AppConfig,
        max_detections: u32,
        bounds: &Bounds,
        landmarks: &[Landmark],
        plan: &Plan<MAX_PLAN>,
    ) -> Result<(), SimError> {
        // The core here is the host's build: it takes every detection the
        // configuration's validation lets through.
        let _ = max_detections;
        let mut app = Box::new(App::unconfigured(*bounds));
        app.set_up(*cfg, *bounds, landmarks, plan.clone())
            .map_err(SimError::App)?;
        app.set_filter_clock(Some(host_clock_ns));
        self.app = Some(app);
        Ok(())
    }

    fn step(&mut self, input: StepInput) -> Result<StepResult, SimError> {
        let app = self.app.as_mut().ok_or(SimError::NotStarted)?;
        let output = step_app(app, &input, input.dt_s, 0).map_err(|error| SimError::Step {
            seq: input.seq,
            error,
        })?;
        Ok(StepResult {
            output: Some(output),
            delivered: true,
            not_ready: false,
            tries: 1,
        })
    }

    fn particles(&mut self, seq: u32) -> Result<Option<ParticleSnapshot>, SimError> {
        Ok(self.app.as_ref().map(|app| {
            let f = app.filter();
            ParticleSnapshot {
                step: seq,
                x: f.xs().iter().map(|v| A::pos_f32(*v)).collect(),
                y: f.ys().iter().map(|v| A::pos_f32(*v)).collect(),
                theta: f.thetas().iter().map(|v| A::angle_f32(*v)).collect(),
                log_w: f.log_weights().iter().map(|w| A::logw_f32(*w)).collect(),
            }
        }))
    }

    fn report(&mut self) -> Option<LinkReport> {
        None
    }

    fn filter_ns(&self) -> Option<u64> {
        self.app.as_ref().map(|app| app.filter_time())
    }
}

/// A firmware node over a link (`sil` or `qemu`).
pub(super) struct Linked {
    client: Client,
    /// The arithmetic the run asked for: the firmware must compute in it.
    arith: Arithmetic,
    faults: LinkFaults,
    particle_capacity: u32,
    /// What `start` sent, to send again after the firmware reset.
    setup: Option<Setup>,
    /// Host step minus firmware `seq` (the firmware counts from its last
    /// reset).
    offset: u32,
    /// The firmware's boot number at the last hello.
    boot: u32,
}

struct Setup {
    cfg: AppConfig,
    bounds: Bounds,
    landmarks: Vec<Landmark>,
    plan: Plan<MAX_PLAN>,
}

impl Linked {
    pub(super) fn new(client: Client, faults: LinkFaults, arith: Arithmetic) -> Self {
        Linked {
            client,
            arith,
            faults,
            particle_capacity: 0,
            setup: None,
            offset: 0,
            boot: 0,
        }
    }

    /// The firmware lost its set-up at host step `k`: hello (a new boot
    /// number confirms a reset), set it up again, and count the firmware's
    /// steps from the next one.
    fn recover(&mut self, k: u32) -> Result<(), SimError> {
        let hello = self.client.hello()?;
        self.boot = hello.boot;
        if let Some(s) = &self.setup {
            self.client
                .start(&s.cfg, &s.bounds, &s.landmarks, &s.plan)?;
        }
        self.client.note_reboot();
        self.offset = k;
        Ok(())
    }
}

impl Firmware for Linked {
    fn start(
        &mut self,
        cfg: &AppConfig,
        max_detections: u32,
        bounds: &Bounds,
        landmarks: &[Landmark],
        plan: &Plan<MAX_PLAN>,
    ) -> Result<(), SimError> {
        let hello = self.client.hello()?;
        if hello.arith != self.arith {
            return Err(SimError::ArithMismatch {
                asked: self.arith.name(),
                firmware: hello.arith.name(),
            });
        }
        self.particle_capacity = hello.particle_capacity;
        if cfg.particles > hello.particle_capacity {
            return Err(SimError::TooManyParticles {
                asked: cfg.particles,
                capacity: hello.particle_capacity,
            });
        }
        if max_detections > u32::from(hello.max_detections) {
            return Err(SimError::TooManyDetections {
                asked: max_detections,
                capacity: hello.max_detections,
            });
        }
        if landmarks.len() > usize::from(hello.landmark_capacity) {
            return Err(SimError::TooManyLandmarks {
                asked: landmarks.len(),
                capacity: hello.landmark_capacity,
            });
        }
        self.client.start(cfg, bounds, landmarks, plan)?;
        self.boot = hello.boot;
        self.setup = Some(Setup {
            cfg: *cfg,
            bounds: *bounds,
            landmarks: landmarks.to_vec(),
            plan: plan.clone(),
        });
        Ok(())
    }

    fn step(&mut self, mut input: StepInput) -> Result<StepResult, SimError> {
        let k = input.seq;
        input.seq = k.wrapping_sub(self.offset);
        let res = self.client.step(input)?;
        if res.not_ready {
            self.recover(k)?;
        }
        Ok(res)
    }

    fn particles(&mut self, seq: u32) -> Result<Option<ParticleSnapshot>, SimError> {
        let snap = self.client.particles(seq.wrapping_sub(self.offset))?;
        Ok(snap.map(|mut s| {
            s.step = seq;
            s
        }))
    }

    fn filter_ns(&self) -> Option<u64> {
        self.client.filter_ns()
    }

    fn report(&mut self) -> Option<LinkReport> {
        let firmware = self
            .client
            .firmware_stats()
            .ok()
            .flatten()
            .map(FirmwareLinkStats::from);
        Some(LinkReport {
            faults: self.faults,
            host: self.client.stats(),
            firmware,
        })
    }
}
