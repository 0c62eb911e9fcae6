//! Set-up over a lossy link (issue 18): every set-up either completes with
//! the same configuration, map and plan as over a clean link, or fails
//! with a message that names the link; never with a refusal of the map and
//! never on a half-configured firmware.
//!
//! Swept over seeds 1–20 × `drop` ∈ {0.05, 0.1, 0.2, 0.3} (with
//! `dup=0.05`) on `sil`, a few of them on QEMU, and as a proptest over
//! arbitrary loss and duplication patterns of the set-up exchange. Each
//! set-up is then checked over a clean link to the same firmware: its
//! initial particles and a few steps' outputs (which depend on all three)
//! must be those of a clean set-up; on `sil` the node's configuration, map
//! and plan are compared too.

use firmware::app::AppConfig;
use firmware::driver::Plan;
use firmware::map::{Bounds, Landmark};
use hil_protocol::{StepInput, StepOutput, WireDetection};
use host_sim::config::{Mode, SimConfig, MAX_PLAN};
use host_sim::link::{Client, InProcess, LinkError, LinkFaults, QemuTransport, Sent, Transport};
use host_sim::qemu::{self, QemuBoard, QemuOptions};
use host_sim::sim;
use host_sim::world::World;
use proptest::prelude::*;
use std::cell::RefCell;
use std::io;
use std::rc::Rc;

/// Particles of the runs: few, the set-up is what is tested.
const PARTICLES: usize = 64;
/// Steps taken over the clean link after the set-up.
const STEPS: u32 = 4;
/// The swept drop rates.
const DROPS: [f64; 4] = [0.05, 0.1, 0.2, 0.3];
/// The swept seeds.
const SEEDS: std::ops::RangeInclusive<u64> = 1..=20;

/// A transport shared by a faulty set-up client and the clean client that
/// checks what the set-up left behind.
struct Shared<T>(Rc<RefCell<T>>);

impl<T> Clone for Shared<T> {
    fn clone(&self) -> Self {
        Shared(Rc::clone(&self.0))
    }
}

impl<T: Transport> Transport for Shared<T> {
    fn send(&mut self, bytes: &[u8]) -> io::Result<Sent> {
        self.0.borrow_mut().send(bytes)
    }

    fn recv_frame(&mut self) -> io::Result<Vec<u8>> {
        self.0.borrow_mut().recv_frame()
    }
}

/// What a set-up puts on the firmware.
struct Setup {
    config: AppConfig,
    bounds: Bounds,
    landmarks: Vec<Landmark>,
    plan: Plan<MAX_PLAN>,
}

/// The set-up of a seed: its map of 40 landmarks (two batches) and, in
/// turn, a random plan, 40 waypoints or 40 segments (two batches each).
fn setup_for(seed: u64) -> Setup {
    let mode = match seed % 3 {
        0 => Mode::Random,
        1 => Mode::Chosen,
        _ => Mode::Specific,
    };
    let cfg = SimConfig {
        seed,
        mode,
        particles: PARTICLES as u32,
        waypoints: (0..40)
            .map(|i| {
                let a = i as f32 * 0.7;
                [20.0 * a.cos(), 20.0 * a.sin()]
            })
            .collect(),
        commands: (0..40)
            .map(|i| [0.5, 0.1 * (i % 5) as f32 - 0.2, 0.5])
            .collect(),
        ..SimConfig::default()
    };
    let world = World::new(&cfg);
    Setup {
        config: sim::app_config(&cfg),
        bounds: world.bounds(),
        landmarks: world.landmarks().to_vec(),
        plan: sim::plan(&cfg).expect("a valid plan"),
    }
}

/// Step `seq`'s input: steady wheel ticks and the first three landmarks
/// seen at fixed bearings.
fn input(seq: u32, landmarks: &[Landmark]) -> StepInput {
    let mut step = StepInput {
        seq,
        dt_s: 0.1,
        left_ticks: 40 * seq as i32,
        right_ticks: 38 * seq as i32,
        sensor_error: None,
        detections: Default::default(),
    };
    for (i, l) in landmarks.iter().take(3).enumerate() {
        let _ = step.detections.push(WireDetection {
            bearing_rad: 0.5 * i as f32 - 0.4,
            class: l.class.code(),
            landmark_id: Some(l.id),
        });
    }
    step
}

/// What a set-up left on the firmware, as seen over a clean link: the
/// initial particles and a few steps' outputs (but for the count of the
/// frames the firmware dropped).
fn fingerprint<T: Transport + 'static>(link: Shared<T>, setup: &Setup) -> Vec<String> {
    let mut c = Client::over(Box::new(link));
    let mut out = vec![format!("{:?}", c.particles(0).expect("particles"))];
    for seq in 1..=STEPS {
        let r = c.step(input(seq, &setup.landmarks)).expect("step");
        // What the link did to the set-up is no part of the state, nor is
        // the target's own clock (`step_cycles`: QEMU counts, sil does not).
        let output = r.output.map(|o| StepOutput {
            dropped_frames: 0,
            step_cycles: 0,
            ..o
        });
        out.push(format!("{output:?}"));
    }
    out
}

/// The node's configuration, map and plan (on `sil`).
fn node_state(link: &Shared<InProcess<PARTICLES>>) -> String {
    let t = link.0.borrow();
    let app = t.node().app();
    format!(
        "{:?}\n{:?}\n{:?}",
        app.config(),
        app.map(),
        app.driver().plan()
    )
}

/// How one set-up ended.
#[derive(Debug, PartialEq)]
enum Outcome {
    /// It completed, and the firmware is as a clean set-up leaves it.
    Same,
    /// It completed but the firmware differs from a clean set-up (a bug).
    Differs,
    /// It failed with a message that names the link.
    FailedLink(String),
    /// It failed some other way (a bug: e.g. a refused landmark batch).
    Other(String),
}

/// Sets up over `transport` with `faults` seeded by `seed` (none: a
/// clean link) and says how the set-up ended, with what the firmware then
/// shows and (on `sil`) its state.
fn set_up<T: Transport + 'static>(
    transport: T,
    setup: &Setup,
    faults: Option<(LinkFaults, u64)>,
    state: impl Fn(&Shared<T>) -> String,
) -> Result<(Vec<String>, String), Outcome> {
    let link = Shared(Rc::new(RefCell::new(transport)));
    set_up_with(
        link,
        setup,
        |link| Client::new(Box::new(link), faults),
        state,
    )
}

fn set_up_with<T: Transport + 'static>(
    link: Shared<T>,
    setup: &Setup,
    client: impl FnOnce(Shared<T>) -> Client,
    state: impl Fn(&Shared<T>) -> String,
) -> Result<(Vec<String>, String), Outcome> {
    let mut c = client(link.clone());
    let done = c
        .hello()
        .and_then(|_| c.start(&setup.config, &setup.bounds, &setup.landmarks, &setup.plan));
    drop(c);
    match done {
        Ok(()) => {
            let s = state(&link);
            Ok((fingerprint(link, setup), s))
        }
        Err(e @ LinkError::NoAck { .. }) => Err(Outcome::FailedLink(e.to_string())),
        Err(e) => Err(Outcome::Other(e.to_string())),
    }
}

/// The outcome of a set-up against the clean one's results.
fn judge(got: Result<(Vec<String>, String), Outcome>, clean: &(Vec<String>, String)) -> Outcome {
    match got {
        Ok(r) if r == *clean => Outcome::Same,
        Ok(_) => Outcome::Differs,
        Err(o) => o,
    }
}

fn sil() -> InProcess<PARTICLES> {
    InProcess::new()
}

fn sil_clean(setup: &Setup) -> (Vec<String>, String) {
    set_up(sil(), setup, None, node_state).expect("a clean set-up completes")
}

fn faults(drop: f64) -> LinkFaults {
    LinkFaults {
        drop,
        flip: 0.0,
        dup: 0.05,
        ..LinkFaults::NONE
    }
}

/// A table of outcomes per drop rate: completed as clean, completed but
/// different (a silent bug), failed clearly (the link named), failed
/// otherwise (a refusal).
fn table(rows: &[(f64, Vec<Outcome>)]) -> String {
    let mut t =
        String::from("drop   completed  completed-wrong  failed-clearly  failed-otherwise\n");
    for (drop, outcomes) in rows {
        let n = |f: fn(&Outcome) -> bool| outcomes.iter().filter(|o| f(o)).count();
        t += &format!(
            "{drop:<6} {:<10} {:<16} {:<15} {}\n",
            n(|o| *o == Outcome::Same),
            n(|o| *o == Outcome::Differs),
            n(|o| matches!(o, Outcome::FailedLink(_))),
            n(|o| matches!(o, Outcome::Other(_))),
        );
    }
    t
}

#[test]
fn setup_over_a_lossy_link_completes_as_clean_or_names_the_link_sil() {
    let mut rows = Vec::new();
    let mut bad = Vec::new();
    for drop in DROPS {
        let mut outcomes = Vec::new();
        for seed in SEEDS {
            let setup = setup_for(seed);
            let clean = sil_clean(&setup);
            let o = judge(
                set_up(sil(), &setup, Some((faults(drop), seed)), node_state),
                &clean,
            );
            if matches!(o, Outcome::Differs | Outcome::Other(_)) {
                bad.push(format!("drop={drop} seed={seed}: {o:?}"));
            }
            outcomes.push(o);
        }
        rows.push((drop, outcomes));
    }
    let t = table(&rows);
    println!("set-up sweep on sil (dup=0.05, seeds 1-20):\n{t}");
    assert!(bad.is_empty(), "{t}{bad:#?}");
}

#[test]
fn setup_over_a_lossy_link_completes_as_clean_or_names_the_link_qemu() {
    let Some(dir) = tests::qemu_release_dir("lossy set-up") else {
        return;
    };
    let elf = dir.join(qemu::BOARD_BIN);
    for (seed, drop) in [(1, 0.1), (8, 0.1), (2, 0.3), (3, 0.3)] {
        let setup = setup_for(seed);
        let (clean, _) = sil_clean(&setup);
        let board = QemuBoard::launch(&elf, &QemuOptions::default()).expect("QEMU starts");
        let got = set_up(
            QemuTransport(board),
            &setup,
            Some((faults(drop), seed)),
            |_| String::new(),
        );
        let o = judge(
            got.map(|(f, _)| (f, String::new())),
            &(clean, String::new()),
        );
        assert_eq!(o, Outcome::Same, "qemu, drop={drop} seed={seed}");
    }
}

#[test]
fn a_set_up_that_cannot_get_through_names_the_link_not_the_map() {
    let setup = setup_for(1);
    let every_frame = LinkFaults {
        drop: 1.0,
        flip: 0.0,
        dup: 0.0,
        ..LinkFaults::NONE
    };
    let Err(Outcome::FailedLink(message)) =
        set_up(sil(), &setup, Some((every_frame, 1)), node_state)
    else {
        panic!("a link that damages every frame must fail the set-up");
    };
    assert_eq!(
        message,
        "no acknowledgement of the configuration after 2000 tries; the link damaged at least \
         50 % of the 4000 frames it carried"
    );
}

/// Loses and duplicates the frames of the set-up exchange by a pattern:
/// exchange `i` after the `Hello` takes `pattern[i]` (clean past its end):
/// bit 0 sends the host frame twice, bits 1 and 2 damage its first and
/// second copy, bits 3 and 4 the first and second answer. Damage is one
/// byte lost (never the delimiter).
struct Pattern<T> {
    inner: T,
    pattern: Vec<u8>,
    exchanges: usize,
    current: u8,
    answers: usize,
}

impl<T: Transport> Transport for Pattern<T> {
    fn send(&mut self, bytes: &[u8]) -> io::Result<Sent> {
        self.current = match self.exchanges.checked_sub(1) {
            Some(i) => self.pattern.get(i).copied().unwrap_or(0),
            None => 0, // the Hello
        };
        self.exchanges += 1;
        self.answers = 0;
        let copies = 1 + usize::from(self.current & 1);
        let mut wire = Vec::new();
        let mut intact = false;
        for k in 0..copies {
            let mut frame = bytes.to_vec();
            if self.current & (2 << k) != 0 {
                frame.remove(1);
            } else {
                intact = true;
            }
            wire.extend(frame);
        }
        let sent = self.inner.send(&wire)?;
        Ok(Sent {
            frames: copies as u32,
            intact,
            ..sent
        })
    }

    fn recv_frame(&mut self) -> io::Result<Vec<u8>> {
        let mut frame = self.inner.recv_frame()?;
        if self.answers < 2 && self.current & (8 << self.answers) != 0 {
            frame.remove(1);
        }
        self.answers += 1;
        Ok(frame)
    }
}

/// Runs of one pattern byte: bursts of loss as well as scattered loss.
fn patterns() -> impl Strategy<Value = Vec<u8>> {
    let run = prop_oneof![9 => 1usize..16, 1 => 60usize..80];
    prop::collection::vec((0u8..32, run), 0..24).prop_map(|runs| {
        runs.into_iter()
            .flat_map(|(p, n)| std::iter::repeat_n(p, n))
            .collect()
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn any_loss_and_duplication_of_the_set_up_completes_as_clean_or_names_the_link(
        seed in SEEDS,
        pattern in patterns(),
    ) {
        let setup = setup_for(seed);
        let clean = sil_clean(&setup);
        // The pattern wraps the set-up client's end only: the check after
        // it goes over a clean link.
        let link = Shared(Rc::new(RefCell::new(sil())));
        let lossy = |inner| {
            Client::over(Box::new(Pattern {
                inner,
                pattern,
                exchanges: 0,
                current: 0,
                answers: 0,
            }))
        };
        let got = set_up_with(link, &setup, lossy, node_state);
        let o = judge(got, &clean);
        prop_assert!(
            matches!(o, Outcome::Same | Outcome::FailedLink(_)),
            "{o:?}"
        );
    }
}
