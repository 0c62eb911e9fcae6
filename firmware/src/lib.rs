//! # firmware: a `no_std` bearing-only localization core
//!
//! This crate is everything a differential-drive robot needs to know where it
//! is on a map of coloured landmarks, given its wheel encoders and a
//! bearing-only sensor: a particle filter and the control loop around it.
//!
//! It promises three things:
//!
//! - **No std, no heap.** Every buffer has its capacity in its type
//!   ([`filter::ParticleFilter<N>`], [`map::Map<L>`], [`driver::Driver<W>`]);
//!   running out of room is an error value, never a panic or a partial change.
//! - **Nothing global.** Time (`dt`), randomness (any [`rand_core::Rng`]) and
//!   measurements are passed in, so a seed fixes a run.
//! - **Same bits everywhere.** All math goes through [`math`] (`libm`, or
//!   `micromath` behind a feature), never through `std`'s float methods, so the
//!   host build and the Cortex-M build of the same inputs compute identical
//!   results.
//!
//! ```
//! use firmware::filter::{FilterConfig, ParticleFilter};
//! use firmware::hal::Detection;
//! use firmware::map::{Bounds, Class, Landmark, Map};
//! use firmware::model::{Motion, Pose};
//! use rand_core::SeedableRng;
//!
//! let mut map: Map<8> = Map::new(Bounds::square(10.0)).unwrap();
//! map.push(Landmark::new(0, 5.0, 0.0, Class::Red)).unwrap();
//! map.push(Landmark::new(1, 0.0, 5.0, Class::Blue)).unwrap();
//! map.push(Landmark::new(2, -5.0, -5.0, Class::Cyan)).unwrap();
//!
//! let mut rng = rand_xorshift::XorShiftRng::seed_from_u64(1);
//! let mut pf: ParticleFilter<512> = ParticleFilter::new(FilterConfig::default());
//! pf.init_around(Pose::new(0.5, 0.0, 0.1), [1.0, 1.0, 0.3], 512, &mut rng).unwrap();
//!
//! // The robot sits at the origin facing +x: the landmarks are at these bearings.
//! let truth = Pose::new(0.0, 0.0, 0.0);
//! let detections: heapless::Vec<Detection, 8> = map
//!     .iter()
//!     .map(|l| Detection::with_id(truth.bearing_to(l.x, l.y), l.class, l.id))
//!     .collect();
//! for _ in 0..10 {
//!     pf.predict(Motion::ZERO, &mut rng);
//!     pf.update(&detections, &map, &mut rng).unwrap();
//! }
//! let est = pf.estimate();
//! assert!(est.pose.x.abs() < 0.2 && est.pose.y.abs() < 0.2);
//! ```
//!
//! # The detection capacity
//!
//! The particle, landmark and plan capacities are const generics; the most
//! detections one step takes, [`hal::MAX_DETECTIONS`], is chosen at build
//! time, because it sizes buffers deep inside the update (the association
//! list, the weighing pass, the refinement's targets: kilobytes of stack
//! at the default 64). A board with little RAM enables one of the features
//! `max-detections-16` or `max-detections-32` (at most one: two are a
//! compile error), as smoltcp's `iface-max-addr-count-*` features size its
//! interface. A step within the capacity computes the same bits at every
//! capacity; a sensor reading holds no more ([`hal::Detections`]), and a
//! HIL node advertises its capacity in its `Hello` and answers a step with
//! more with a `Capacity` error.
#![cfg_attr(not(test), no_std)]
#![deny(missing_docs)]
#![deny(unsafe_code)]

mod macros;

pub mod app;
#[cfg(feature = "bench-scenario")]
pub mod bench_scenario;
pub mod driver;
pub mod filter;
pub mod geometry;
pub mod hal;
#[cfg(feature = "hil")]
pub mod hil;
pub mod map;
pub mod math;
pub mod model;
pub mod sampling;
