use super::lanes::*;
use super::measurement::*;
use super::moments::*;
use super::resample::*;
use super::*;
use crate::map::Landmark;
use crate::map::{Class, Map};
use crate::math::{kernel, TAU};
use rand_core::SeedableRng;
use rand_xorshift::XorShiftRng;

fn rng(seed: u64) -> XorShiftRng {
    XorShiftRng::seed_from_u64(seed)
}

fn ring_map(n: u16, radius: f32) -> Map<64> {
    let mut map = Map::new(Bounds::square(radius + 5.0)).unwrap();
    for i in 0..n {
        let a = TAU * f32::from(i) / f32::from(n);
        let class = Class::ALL[usize::from(i) % Class::COUNT];
        map.push(Landmark::new(
            i,
            radius * libm::cosf(a),
            radius * libm::sinf(a),
            class,
        ))
        .unwrap();
    }
    map
}

/// Eight red landmarks 15 m all round the origin (ids 0–7, every 45°) on a
/// 40 m map: one colour, so only ids tell them apart; the refined track's
/// tests (`refine.rs`, `probe.rs`) see it from the origin.
pub(super) fn red_ring_of_eight() -> Map<8> {
    let mut map = Map::new(Bounds::square(40.0)).unwrap();
    for i in 0..8u16 {
        let a = f32::from(i) * 0.25 * crate::math::PI;
        let (s, c) = kernel::sin_cos(a);
        map.push(Landmark::new(i, 15.0 * c, 15.0 * s, Class::Red))
            .unwrap();
    }
    map
}

fn detections_from(map: &Map<64>, truth: Pose, with_id: bool) -> std::vec::Vec<Detection> {
    map.iter()
        .map(|l| {
            let b = truth.bearing_to(l.x, l.y);
            if with_id {
                Detection::with_id(b, l.class, l.id)
            } else {
                Detection::by_class(b, l.class)
            }
        })
        .collect()
}

#[test]
fn systematic_counts_match_a_hand_computed_case() {
    // Cumulative weights 0.1, 0.3, 0.6, 1.0.
    let w = [0.1f32, 0.2, 0.3, 0.4];
    let mut counts = [0u32; 4];
    let zeroed = |c: &mut [u32; 4]| {
        *c = [0; 4];
    };
    // Offset 0.5: pointers 0.125, 0.375, 0.625, 0.875.
    counts_from_pointers(&w, 1.0, 4, &mut counts, |k| (k as f32 + 0.5) / 4.0);
    assert_eq!(counts, [0, 1, 1, 2]);
    // Offset 0: pointers 0, 0.25, 0.5, 0.75.
    zeroed(&mut counts);
    counts_from_pointers(&w, 1.0, 4, &mut counts, |k| k as f32 / 4.0);
    assert_eq!(counts, [1, 1, 1, 1]);
    // Unnormalised weights give the same answer.
    let w10 = [1.0f32, 2.0, 3.0, 4.0];
    zeroed(&mut counts);
    counts_from_pointers(&w10, 10.0, 4, &mut counts, |k| (k as f32 + 0.5) / 4.0);
    assert_eq!(counts, [0, 1, 1, 2]);
}

#[test]
fn every_scheme_keeps_n_and_is_unbiased() {
    let base = [0.05f32, 0.4, 0.0, 0.15, 0.3, 0.1];
    let n = base.len();
    for scheme in [
        Resampler::Systematic,
        Resampler::Stratified,
        Resampler::Multinomial,
        Resampler::Residual,
    ] {
        let mut r = rng(3);
        let mut mean = [0.0f64; 6];
        let trials = 20_000;
        for _ in 0..trials {
            let mut w = base;
            let mut counts = [0u32; 6];
            replication_counts(scheme, &mut w, &mut r, &mut counts, n);
            assert_eq!(counts.iter().sum::<u32>() as usize, n, "{scheme:?}");
            assert_eq!(counts[2], 0, "{scheme:?} copied a zero-weight particle");
            for (m, c) in mean.iter_mut().zip(counts) {
                *m += f64::from(c) / trials as f64;
            }
        }
        for (i, m) in mean.iter().enumerate() {
            let expect = f64::from(base[i]) * n as f64;
            assert!(
                (m - expect).abs() < 0.03,
                "{scheme:?} particle {i}: {m} vs {expect}"
            );
        }
    }
}

#[test]
fn copy_by_counts_replicates_in_place() {
    let mut x = [0.0f32, 1.0, 2.0, 3.0, 4.0];
    let mut y = x;
    let mut th = x;
    let mut counts = [0u32, 3, 0, 0, 2];
    assert_eq!(copy_by_counts(&mut x, &mut y, &mut th, &mut counts), (5, 2));
    let mut got = x.to_vec();
    got.sort_by(f32::total_cmp);
    assert_eq!(got, [1.0, 1.0, 1.0, 4.0, 4.0]);
    assert_eq!(x, y);
    assert_eq!(x, th);
}

#[test]
fn counts_and_copies_change_the_particle_count() {
    let base = [0.1f32, 0.2, 0.3, 0.4];
    for scheme in [
        Resampler::Systematic,
        Resampler::Stratified,
        Resampler::Multinomial,
        Resampler::Residual,
    ] {
        for n_out in [1usize, 3, 4, 7, 10] {
            let mut w = base;
            let mut counts = [0u32; 4];
            replication_counts(scheme, &mut w, &mut rng(5), &mut counts, n_out);
            assert_eq!(
                counts.iter().sum::<u32>() as usize,
                n_out,
                "{scheme:?} {n_out}"
            );
        }
    }
    // Grow 3 particles to 6 inside a capacity of 8, and shrink back to 2.
    let mut x = [1.0f32, 2.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let (mut y, mut th) = (x, x);
    let mut counts = [1u32, 0, 5];
    assert_eq!(copy_by_counts(&mut x, &mut y, &mut th, &mut counts), (6, 2));
    assert_eq!(&x[..6], &[1.0, 3.0, 3.0, 3.0, 3.0, 3.0]);
    let mut counts = [0u32, 1, 0, 0, 1, 0];
    assert_eq!(copy_by_counts(&mut x, &mut y, &mut th, &mut counts), (2, 2));
    assert_eq!(&x[..2], &[3.0, 3.0]);
    // Never past the capacity.
    let mut small = [1.0f32, 2.0];
    let (mut sy, mut st) = (small, small);
    assert_eq!(
        copy_by_counts(&mut small, &mut sy, &mut st, &mut [0, 9]),
        (2, 1)
    );
}

#[test]
fn kld_bound_grows_with_bins_and_shrinks_with_epsilon() {
    let k = Kld::default();
    assert_eq!(k.bound(1), 0.0);
    assert!(k.bound(10) < k.bound(100));
    // Fox (2003): about 1.5k/ε... for large k the bound is ~ (k-1)/(2ε).
    let b = k.bound(1001);
    assert!(b > 1000.0 / 0.1 && b < 1.5 * 1000.0 / 0.1, "{b}");
    let loose = Kld { epsilon: 0.5, ..k };
    assert!(loose.bound(100) < k.bound(100));
}

#[test]
fn kld_shrinks_a_converged_cloud_within_its_limits() {
    let map = ring_map(12, 20.0);
    let truth = Pose::new(0.5, 0.5, 0.2);
    let dets = detections_from(&map, truth, true);
    let cfg = FilterConfig {
        kld: Kld {
            enabled: true,
            min_particles: 50,
            max_particles: 900,
            ..Kld::default()
        },
        ..FilterConfig::default()
    };
    let mut pf: ParticleFilter<1000> = ParticleFilter::new(cfg);
    let mut r = rng(12);
    pf.init_global(map.bounds(), 1000, &mut r).unwrap();
    pf.resample(&mut r);
    assert_eq!(pf.len(), 900, "a spread cloud takes the maximum");
    for _ in 0..10 {
        pf.predict(Motion::ZERO, &mut r).unwrap();
        pf.update(&dets, &map, &mut r).unwrap();
        pf.resample(&mut r);
    }
    assert!(pf.len() >= 50 && pf.len() < 900, "{}", pf.len());
    assert!(pf.estimate().pose.distance_to(&truth) < 0.1);
}

#[test]
fn augmented_mcl_recovers_from_a_kidnapping() {
    let map = ring_map(24, 20.0);
    let here = Pose::new(-8.0, 6.0, 0.5);
    let there = Pose::new(9.0, -7.0, -2.0);
    let mut pf: ParticleFilter<1000> = ParticleFilter::new(FilterConfig::default());
    let mut r = rng(13);
    pf.init_around(here, [0.2, 0.2, 0.05], 1000, &mut r)
        .unwrap();
    let dets = detections_from(&map, here, true);
    for _ in 0..30 {
        pf.predict(Motion::ZERO, &mut r).unwrap();
        let rep = pf.update(&dets, &map, &mut r).unwrap();
        assert_eq!(rep.injected, 0, "injected while tracking well");
    }
    assert!(pf.estimate().pose.distance_to(&here) < 0.1);
    // Kidnapped: the detections now come from elsewhere.
    let dets = detections_from(&map, there, true);
    let mut injected = 0;
    let mut back = None;
    for k in 0..100 {
        pf.predict(Motion::ZERO, &mut r).unwrap();
        injected += pf.update(&dets, &map, &mut r).unwrap().injected;
        if back.is_none() && pf.estimate().pose.distance_to(&there) < 0.2 {
            back = Some(k);
        }
    }
    assert!(injected > 0);
    let k = back.expect("never recovered");
    assert!(k < 50, "recovered only after {k} steps");
    assert!(pf.estimate().pose.distance_to(&there) < 0.1);
}

#[test]
fn class_confusion_lets_a_miscoloured_detection_match() {
    let map = ring_map(12, 20.0);
    let truth = Pose::new(1.0, -1.0, 0.3);
    let mut dets = detections_from(&map, truth, false);
    // Three detections reported in the wrong colour.
    for d in dets.iter_mut().take(3) {
        d.class = Class::ALL[(d.class.code() as usize + 1) % Class::COUNT];
    }
    let cfg = FilterConfig {
        class_confusion: 0.25,
        ..FilterConfig::default()
    };
    let mut pf: ParticleFilter<1000> = ParticleFilter::new(cfg);
    let mut r = rng(14);
    pf.init_around(truth, [1.0, 1.0, 0.2], 1000, &mut r)
        .unwrap();
    for _ in 0..8 {
        pf.predict(Motion::ZERO, &mut r).unwrap();
        pf.update(&dets, &map, &mut r).unwrap();
    }
    assert!(
        pf.estimate().pose.distance_to(&truth) < 0.1,
        "{:?}",
        pf.estimate().pose
    );
}

#[test]
fn circular_mean_heading_across_pi() {
    let mut pf: ParticleFilter<4> = ParticleFilter::new(FilterConfig::default());
    pf.init_around(Pose::ORIGIN, [0.0; 3], 4, &mut rng(1))
        .unwrap();
    let hs = [PI - 0.1, -PI + 0.1, PI - 0.05, -PI + 0.05];
    pf.th[..4].copy_from_slice(&hs);
    let est = pf.estimate();
    assert!(
        (est.pose.theta.abs() - PI).abs() < 1e-4,
        "mean heading {} should be ±π",
        est.pose.theta
    );
    // Residuals are wrapped about the mean: spread is small, not ~π².
    let expect = (0.1f32 * 0.1 * 2.0 + 0.05 * 0.05 * 2.0) / 4.0;
    assert!((est.cov[5] - expect).abs() < 1e-4, "{}", est.cov[5]);
}

#[test]
fn estimate_is_the_weighted_mean() {
    let mut pf: ParticleFilter<2> = ParticleFilter::new(FilterConfig::default());
    pf.init_around(Pose::ORIGIN, [0.0; 3], 2, &mut rng(1))
        .unwrap();
    pf.x[..2].copy_from_slice(&[0.0, 4.0]);
    pf.logw[..2].copy_from_slice(&[0.0, libm::logf(3.0)]);
    let est = pf.estimate();
    assert!((est.pose.x - 3.0).abs() < 1e-5);
    assert!((est.cov[0] - 3.0).abs() < 1e-4); // 0.25·9 + 0.75·1
    assert!((est.n_eff - 1.6).abs() < 1e-4); // 16 / 10
}

#[test]
fn capacity_and_inputs_are_checked() {
    let mut pf: ParticleFilter<8> = ParticleFilter::new(FilterConfig::default());
    let b = Bounds::square(1.0);
    assert_eq!(
        pf.init_global(&b, 9, &mut rng(1)),
        Err(FilterError::Capacity {
            requested: 9,
            capacity: 8
        })
    );
    assert_eq!(
        pf.init_global(&b, 0, &mut rng(1)),
        Err(FilterError::NoParticles)
    );
    assert_eq!(
        pf.predict(Motion::ZERO, &mut rng(1)),
        Err(FilterError::Uninitialised)
    );
    pf.init_global(&b, 8, &mut rng(1)).unwrap();
    let before = pf.xs().to_vec();
    let bad = Motion {
        distance_m: f32::NAN,
        heading_change_rad: 0.0,
    };
    assert_eq!(pf.predict(bad, &mut rng(1)), Err(FilterError::NonFinite));
    assert_eq!(pf.xs(), &before[..], "a refused predict moved particles");
    let cfg = FilterConfig {
        bearing_sigma_rad: -1.0,
        ..FilterConfig::default()
    };
    assert_eq!(
        pf.set_config(cfg),
        Err(FilterError::InvalidConfig("bearing_sigma_rad"))
    );
}

#[test]
fn unusable_detections_are_rejected_not_fatal() {
    let map = ring_map(6, 10.0);
    let mut pf: ParticleFilter<64> = ParticleFilter::new(FilterConfig::default());
    let mut r = rng(2);
    pf.init_global(map.bounds(), 64, &mut r).unwrap();
    let before = pf.log_weights().to_vec();
    let dets = [
        Detection::with_id(f32::NAN, Class::Red, 0),
        Detection::with_id(0.3, Class::Red, 999),
        Detection::by_class(f32::INFINITY, Class::Blue),
    ];
    let rep = pf.update(&dets, &map, &mut r).unwrap();
    assert_eq!((rep.used, rep.rejected), (0, 3));
    assert_eq!(pf.log_weights(), &before[..]);
}

#[test]
fn collapsed_weights_reinitialise_instead_of_nan() {
    let map = ring_map(6, 10.0);
    let mut pf: ParticleFilter<64> = ParticleFilter::new(FilterConfig::default());
    let mut r = rng(4);
    pf.init_global(map.bounds(), 64, &mut r).unwrap();
    // Every particle thrown out of the plane (as a corrupted state or an
    // absurd motion would): no weight survives.
    pf.x[..64].fill(f32::INFINITY);
    pf.y[..32].fill(f32::NAN);
    let dets = detections_from(&map, Pose::ORIGIN, true);
    let rep = pf.update(&dets, &map, &mut r).unwrap();
    assert!(rep.reinitialised, "{rep:?}");
    let est = pf.estimate();
    assert!(est.pose.is_finite() && est.n_eff.is_finite());
    assert!(pf.xs().iter().all(|x| map.bounds().contains(*x, 0.0)));
}

#[test]
fn global_start_converges_with_known_ids() {
    let map = ring_map(12, 20.0);
    let truth = Pose::new(3.0, -4.0, 1.0);
    let dets = detections_from(&map, truth, true);
    let mut pf: ParticleFilter<1000> = ParticleFilter::new(FilterConfig::default());
    let mut r = rng(7);
    pf.init_global(map.bounds(), 1000, &mut r).unwrap();
    let mut staged = false;
    for _ in 0..10 {
        pf.predict(Motion::ZERO, &mut r).unwrap();
        let rep = pf.update(&dets, &map, &mut r).unwrap();
        staged |= rep.stages > 0;
    }
    assert!(staged, "a global start should need progressive correction");
    let est = pf.estimate();
    assert!(est.pose.distance_to(&truth) < 0.1, "{:?}", est.pose);
    assert!(wrap(est.pose.theta - truth.theta).abs() < 0.01);
}

#[test]
fn class_association_converges_near_the_truth() {
    let map = ring_map(12, 20.0);
    let truth = Pose::new(-2.0, 1.0, -0.5);
    let dets = detections_from(&map, truth, false);
    let mut pf: ParticleFilter<1000> = ParticleFilter::new(FilterConfig::default());
    let mut r = rng(8);
    pf.init_around(truth, [2.0, 2.0, 0.3], 1000, &mut r)
        .unwrap();
    for _ in 0..10 {
        pf.predict(Motion::ZERO, &mut r).unwrap();
        pf.update(&dets, &map, &mut r).unwrap();
    }
    let est = pf.estimate();
    assert!(est.pose.distance_to(&truth) < 0.1, "{:?}", est.pose);
}

#[test]
fn one_outlier_does_not_kill_the_right_particles() {
    let map = ring_map(12, 20.0);
    let truth = Pose::new(1.0, 1.0, 0.0);
    let mut dets = detections_from(&map, truth, true);
    dets[0].bearing_rad = wrap(dets[0].bearing_rad + 1.0);
    let mut pf: ParticleFilter<1000> = ParticleFilter::new(FilterConfig::default());
    let mut r = rng(9);
    pf.init_around(truth, [0.3, 0.3, 0.05], 1000, &mut r)
        .unwrap();
    for _ in 0..5 {
        pf.predict(Motion::ZERO, &mut r).unwrap();
        pf.update(&dets, &map, &mut r).unwrap();
    }
    let est = pf.estimate();
    assert!(est.pose.distance_to(&truth) < 0.05, "{:?}", est.pose);
}

#[test]
fn a_seed_fixes_the_run() {
    let map = ring_map(12, 20.0);
    let dets = detections_from(&map, Pose::new(1.0, 2.0, 0.3), true);
    let run = || {
        let mut pf: ParticleFilter<256> = ParticleFilter::new(FilterConfig::default());
        let mut r = rng(10);
        pf.init_global(map.bounds(), 256, &mut r).unwrap();
        for _ in 0..5 {
            let m = Motion {
                distance_m: 0.1,
                heading_change_rad: 0.05,
            };
            pf.predict(m, &mut r).unwrap();
            pf.update(&dets, &map, &mut r).unwrap();
        }
        pf.estimate()
    };
    let (a, b) = (run(), run());
    assert_eq!(a.pose.x.to_bits(), b.pose.x.to_bits());
    assert_eq!(a.cov.map(f32::to_bits), b.cov.map(f32::to_bits));
}

/// The weighted sums of `exp(v)` about particle 0 in f64, for checking the
/// block-wise pass.
fn reference_estimate(pf: &ParticleFilter<256>, v: &[f32]) -> (f64, [f64; 3], f64) {
    let m = v.iter().copied().fold(f32::NEG_INFINITY, f32::max) as f64;
    let (x0, y0) = (f64::from(pf.x[0]), f64::from(pf.y[0]));
    let (mut sw, mut sw2, mut sx, mut sy, mut sc, mut ss) = (0.0f64, 0.0, 0.0, 0.0, 0.0, 0.0);
    for (i, v) in v.iter().enumerate() {
        let w = (f64::from(*v) - m).exp();
        sw += w;
        sw2 += w * w;
        sx += w * (f64::from(pf.x[i]) - x0);
        sy += w * (f64::from(pf.y[i]) - y0);
        sc += w * f64::from(pf.th[i]).cos();
        ss += w * f64::from(pf.th[i]).sin();
    }
    let theta = ss.atan2(sc);
    (sw * sw / sw2, [x0 + sx / sw, y0 + sy / sw, theta], m)
}

#[test]
fn the_weighing_pass_matches_a_two_pass_f64_reference() {
    // 200 particles: three full blocks and a tail of 8, log-weights spread
    // so that the blocks' maxima differ by tens of nepers (the rescaling
    // between blocks must carry the sums across).
    let map = ring_map(12, 10.0);
    let mut pf: ParticleFilter<256> = ParticleFilter::new(FilterConfig::default());
    let truth = Pose::new(1.0, -2.0, 0.4);
    pf.init_around(truth, [0.05, 0.05, 0.01], 200, &mut rng(4))
        .unwrap();
    // Block b's largest prior log-weight is -8·(3 − b): each later block
    // raises the running maximum.
    for i in 0..200 {
        pf.logw[i] = -((3 - i / 64) as f32) * 8.0 - ((i * 37) % 64) as f32 * 0.1;
    }
    pf.mass = pf.linear_mass();
    let dets = detections_from(&map, truth, true);
    let mut report = UpdateReport::default();
    let assoc = associate(&dets, &map, &mut report);
    let pass = Pass::new(
        &pf.config,
        &assoc,
        Lik::Robust(pf.config.outlier_floor()),
        map.bounds(),
    );
    let prior = pf.logw;
    let moments = pf.weigh(&pass, &map);
    let v: std::vec::Vec<f32> = (0..200)
        .map(|i| prior[i] + f32::from_bits(pf.scratch[i]))
        .collect();
    let (ess, pose, m) = reference_estimate(&pf, &v);
    assert_eq!(
        f64::from(moments.m),
        m,
        "the running maximum is the maximum"
    );
    let est = pf.estimate();
    assert!(
        (f64::from(est.n_eff) - ess).abs() < 1e-4 * ess,
        "{} vs {ess}",
        est.n_eff
    );
    assert!((f64::from(est.pose.x) - pose[0]).abs() < 1e-5);
    assert!((f64::from(est.pose.y) - pose[1]).abs() < 1e-5);
    assert!((f64::from(est.pose.theta) - pose[2]).abs() < 1e-5);
    // The pass only measured: the log-weights are untouched until applied.
    assert_eq!(&pf.logw[..200], &prior[..200]);
    pf.apply_full(&moments);
    assert_eq!(max_of(pf.log_weights()), 0.0);
    let mass = pf.linear_mass();
    assert!(
        (pf.mass - mass).abs() < 1e-5 * mass,
        "{} vs {mass}",
        pf.mass
    );
    // Applied, the fresh estimate of the set agrees with the pass's.
    let fresh = pf.fresh_estimate();
    assert!((fresh.pose.x - est.pose.x).abs() < 1e-5);
    assert!((fresh.n_eff - est.n_eff).abs() < 1e-3 * est.n_eff);
    for (a, b) in fresh.cov.iter().zip(&est.cov) {
        assert!((a - b).abs() < 1e-5, "{:?} vs {:?}", fresh.cov, est.cov);
    }
}

#[test]
fn the_estimate_is_cached_by_an_update_and_dropped_by_motion() {
    let map = ring_map(8, 10.0);
    let mut pf: ParticleFilter<256> = ParticleFilter::new(FilterConfig::default());
    let truth = Pose::new(0.0, 0.0, 0.0);
    let mut r = rng(8);
    pf.init_around(truth, [0.2, 0.2, 0.03], 256, &mut r)
        .unwrap();
    assert!(pf.cached.is_none());
    let rep = pf
        .update(&detections_from(&map, truth, true), &map, &mut r)
        .unwrap();
    let cached = pf.cached.expect("an update leaves its estimate");
    assert_eq!(pf.estimate(), cached);
    // Resampling keeps the belief's estimate; the set's own moments are
    // a noisy draw of it.
    if !rep.resampled {
        pf.resample(&mut r);
    }
    assert_eq!(pf.estimate(), cached);
    assert_eq!(pf.mass, pf.len() as f32);
    let fresh = pf.fresh_estimate();
    assert!((fresh.pose.x - cached.pose.x).abs() < 0.05);
    pf.predict(
        Motion {
            distance_m: 0.1,
            heading_change_rad: 0.0,
        },
        &mut r,
    )
    .unwrap();
    assert!(pf.cached.is_none());
    assert_eq!(pf.cloud_estimate(), pf.fresh_estimate());
    // The refined estimate moved with the odometry instead.
    assert!(pf.is_refined());
    assert!((pf.estimate().pose.x - cached.pose.x - 0.1).abs() < 1e-5);
}

#[test]
fn the_refined_estimate_beats_the_cloud_and_gives_way_when_they_disagree() {
    // A ring of landmarks, the robot standing still: after many updates the
    // refined estimate is nearer the truth than the cloud's mean, and claims
    // a covariance its error is inside.
    let map = ring_map(8, 10.0);
    let mut pf: ParticleFilter<256> = ParticleFilter::new(FilterConfig::default());
    let truth = Pose::new(0.0, 0.0, 0.0);
    let mut r = rng(5);
    pf.init_around(truth, [0.3, 0.3, 0.05], 256, &mut r)
        .unwrap();
    let still = Motion {
        distance_m: 0.0,
        heading_change_rad: 0.0,
    };
    let (mut refined, mut cloud) = (0.0f32, 0.0f32);
    for k in 0..60 {
        pf.predict(still, &mut r).unwrap();
        pf.update(&detections_from(&map, truth, true), &map, &mut r)
            .unwrap();
        if k >= 20 {
            let (e, c) = (pf.estimate(), pf.cloud_estimate());
            refined += e.pose.x * e.pose.x + e.pose.y * e.pose.y;
            cloud += c.pose.x * c.pose.x + c.pose.y * c.pose.y;
        }
    }
    assert!(pf.is_refined());
    assert!(refined < cloud, "refined {refined} vs cloud {cloud}");
    let e = pf.estimate();
    assert!(e.pose.x * e.pose.x / e.cov[0] < 9.0 && e.pose.y * e.pose.y / e.cov[3] < 9.0);
    // A track that disagrees with the cloud (1 m off, claiming 1 cm) gives
    // way to it at the next update: the cloud's mean, with a covariance that
    // holds the track's mean too (either may have been the right one).
    let mut wrong = e;
    wrong.pose.x += 1.0;
    wrong.cov = [1e-4, 0.0, 0.0, 1e-4, 0.0, 1e-6];
    pf.track = Some(wrong);
    pf.update(&detections_from(&map, truth, true), &map, &mut r)
        .unwrap();
    let (e, c) = (pf.estimate(), pf.cloud_estimate());
    assert_eq!(e.pose, c.pose);
    assert!(e.pose.x.abs() < 0.2, "{e:?}");
    let dx = wrong.pose.x - e.pose.x;
    assert!(e.cov[0] > c.cov[0] && dx * dx / e.cov[0] < 9.0, "{e:?}");
}

#[test]
fn the_prior_mass_follows_every_change_of_the_weights() {
    // Kidnap-like: a converged cloud far from where the detections say, so
    // augmented MCL injects and progressive correction runs.
    let map = ring_map(16, 10.0);
    let mut pf: ParticleFilter<512> = ParticleFilter::new(FilterConfig::default());
    let mut r = rng(21);
    let truth = Pose::new(2.0, 1.0, 0.3);
    pf.init_around(truth, [0.1, 0.1, 0.02], 500, &mut r)
        .unwrap();
    let check = |pf: &ParticleFilter<512>, what: &str| {
        let mass = pf.linear_mass();
        assert!(
            (pf.mass - mass).abs() <= 1e-4 * mass,
            "{what}: kept {} vs {mass}",
            pf.mass
        );
    };
    let mut injected = 0;
    let mut staged = 0;
    for step in 0..60 {
        let pose = if step < 30 {
            truth
        } else {
            Pose::new(-4.0, 3.0, 2.0)
        };
        pf.predict(Motion::ZERO, &mut r).unwrap();
        // Colours only after the kidnapping: with ids the refinement's
        // local search would move the cloud at once, leaving no injection
        // or progressive correction to check.
        let dets = detections_from(&map, pose, step < 30 && step % 2 == 0);
        let rep = pf.update(&dets, &map, &mut r).unwrap();
        injected += rep.injected;
        staged += u32::from(rep.stages > 0);
        check(&pf, "after an update");
    }
    assert!(
        injected > 0 && staged > 0,
        "injected {injected}, staged {staged}"
    );
}

/// The effective sample size as it was computed before its passes went
/// lane by lane: a running maximum and the weights summed into lane
/// `i mod LANES` in one loop. The lane form must give its bits.
fn ess_running(logw: &[f32], ll: &[u32], beta: f32) -> f32 {
    let v = |(w, l): (&f32, &u32)| *w + beta * f32::from_bits(*l);
    let m = logw
        .iter()
        .zip(ll)
        .map(v)
        .fold(f32::NEG_INFINITY, |m, x| kernel::max(x, m));
    if !m.is_finite() {
        return 0.0;
    }
    let (mut a, mut b) = ([0.0f32; LANES], [0.0f32; LANES]);
    for (i, p) in logw.iter().zip(ll).enumerate() {
        let w = kernel::exp_neg(v(p) - m);
        a[i % LANES] += w;
        b[i % LANES] += w * w;
    }
    let (s1, s2): (f32, f32) = (a.iter().sum(), b.iter().sum());
    let e = s1 * s1 / s2;
    if e.is_finite() {
        e
    } else {
        0.0
    }
}

#[test]
fn the_lane_ess_gives_the_running_forms_bits() {
    // Clouds of every shape the stages see (equal and unequal prior
    // weights, one dominant particle, floors far below, signed zeros at
    // the top), lengths around the lanes and the blocks, β over the
    // bisection's range: the lane passes (both forms) give the bits of
    // the running ones.
    let mut r = rng(41);
    let n = 3 * BLOCK + 7;
    let mut logw = [0.0f32; 3 * BLOCK + 7];
    let mut ll = [0u32; 3 * BLOCK + 7];
    for shape in 0..6 {
        for i in 0..n {
            logw[i] = match shape {
                0 | 1 => 0.0,
                2 => sampling::uniform_in(&mut r, -90.0, 0.0),
                _ => sampling::uniform_in(&mut r, -5.0, 0.0),
            };
            let l = match shape {
                1 => -3.0,
                3 => {
                    if i % 17 == 0 {
                        -1e30
                    } else {
                        sampling::uniform_in(&mut r, -4000.0, -3000.0)
                    }
                }
                4 => -0.0,
                _ => sampling::uniform_in(&mut r, -200.0, 0.0),
            };
            ll[i] = f32::to_bits(l);
        }
        if shape == 5 {
            ll[n / 2] = 0.0f32.to_bits();
            ll[n / 3] = (-0.0f32).to_bits();
        }
        for len in [0, 1, 3, 4, 5, BLOCK - 1, BLOCK, BLOCK + 3, n] {
            for beta in [0.0, 1e-9, 3e-4, 0.01, 0.2, 1.0, 7.0] {
                let (w, l) = (&logw[..len], &ll[..len]);
                let want = ess_running(w, l, beta);
                let got = ess(w, Some(l), beta);
                assert_eq!(got.to_bits(), want.to_bits(), "{shape} {len} {beta}");
                let m = max_of_zip_for_test(w, l, beta);
                let weight = |w: f32, l: u32| kernel::exp_neg((w + beta * f32::from_bits(l)) - m);
                let (a, b) = (
                    form::lane_sums2_zip(w, l, weight),
                    arm_form::lane_sums2_zip(w, l, weight),
                );
                assert_eq!(
                    (a.0.to_bits(), a.1.to_bits()),
                    (b.0.to_bits(), b.1.to_bits()),
                    "{shape} {len} {beta}"
                );
            }
            let (w, zeros) = (&logw[..len], &[0u32; 3 * BLOCK + 7][..len]);
            assert_eq!(
                ess(w, None, 0.0).to_bits(),
                ess_running(w, zeros, 0.0).to_bits(),
                "{shape} {len}"
            );
        }
    }
    // `exp_neg` of both zeros is the same: where the lanes' maximum is a
    // zero of the other sign, `v − m` differs only for `v = ±0`.
    assert_eq!(
        kernel::exp_neg(0.0).to_bits(),
        kernel::exp_neg(-0.0).to_bits()
    );
}

/// The largest tempered log-weight, as the running form takes it.
fn max_of_zip_for_test(logw: &[f32], ll: &[u32], beta: f32) -> f32 {
    logw.iter()
        .zip(ll)
        .map(|(w, l)| *w + beta * f32::from_bits(*l))
        .fold(f32::NEG_INFINITY, |m, x| kernel::max(x, m))
}

#[test]
fn both_weighing_loops_give_the_same_bits() {
    // The board takes the block's largest updated log-weight in the loop
    // that computes them, the host in a pass of its own: the same `v`, the
    // same `ll` bits and the same maximum, particles out of the plane,
    // NaNs, infinities and signed zeros included.
    let mut r = rng(37);
    let mut arrays = [[0.0f32; BLOCK]; 4];
    for a in arrays.iter_mut() {
        for v in a.iter_mut() {
            *v = sampling::uniform_in(&mut r, -30.0, 0.0);
        }
    }
    arrays[0][3] = f32::INFINITY; // out of the plane: `-inf`
    arrays[1][9] = f32::NAN;
    arrays[2][4] = f32::NAN; // a NaN likelihood is skipped by the maximum
    arrays[2][8] = f32::NEG_INFINITY;
    // The largest, `−0` then `+0` in one lane (`−0 + −0`, `+0 + +0`): the
    // maximum keeps whichever its order of comparisons says.
    (arrays[2][6], arrays[3][6]) = (-0.0, -0.0);
    (arrays[2][10], arrays[3][10]) = (0.0, 0.0);
    let [xs, ys, lls, ws] = &arrays;
    for len in [1, 2, 5, 7, 30, 41, BLOCK] {
        let (mut out_a, mut out_b) = ([0u32; BLOCK], [0u32; BLOCK]);
        let (mut v_a, mut v_b) = ([0.0f32; BLOCK], [0.0f32; BLOCK]);
        let lanes = (&xs[..len], &ys[..len]);
        let ll = &lls[..len];
        let a =
            form::updated_log_weights(lanes, ll, &ws[..len], &mut out_a[..len], &mut v_a[..len]);
        let b = arm_form::updated_log_weights(
            lanes,
            ll,
            &ws[..len],
            &mut out_b[..len],
            &mut v_b[..len],
        );
        assert_eq!(a.to_bits(), b.to_bits(), "{len}: {a} vs {b}");
        assert_eq!(a.to_bits(), max_of(&v_a[..len]).to_bits(), "{len}");
        assert!(a.is_finite(), "{len}: {a}");
        assert_eq!(out_a, out_b, "{len}");
        if len > 3 {
            assert_eq!(out_a[3], f32::NEG_INFINITY.to_bits(), "{len}");
        }
        for k in 0..len {
            assert_eq!(v_a[k].to_bits(), v_b[k].to_bits(), "{len}: v[{k}]");
        }
    }
}

#[test]
fn both_moment_loop_orders_give_the_same_bits() {
    // The board sums lane by lane, the host moment by moment: the trace of
    // a run must not depend on which.
    let mut r = rng(31);
    let mut arrays = [[0.0f32; BLOCK]; 6];
    for a in arrays.iter_mut() {
        for v in a.iter_mut() {
            *v = sampling::uniform_in(&mut r, -3.0, 3.0);
        }
    }
    // Some particles weightless, one out of the plane.
    arrays[0][5] = f32::NEG_INFINITY;
    arrays[1][5] = f32::INFINITY;
    let [v, xs, ys, ts, c, s] = &arrays;
    let origin = Pose::new(0.5, -0.25, 1.0);
    for len in [1, 7, 30, BLOCK] {
        let p = BlockParticles {
            v: &v[..len],
            xs: &xs[..len],
            ys: &ys[..len],
            ts: &ts[..len],
            c,
            s,
        };
        let a = form::moment_lanes(&p, 3.0, origin);
        let b = arm_form::moment_lanes(&p, 3.0, origin);
        for (ra, rb) in a.iter().zip(&b) {
            for (x, y) in ra.iter().zip(rb) {
                assert!(x.is_finite(), "{len}: {a:?}");
                assert_eq!(x.to_bits(), y.to_bits(), "{len} particles");
            }
        }
    }
}

#[test]
fn the_scaled_known_penalty_matches_the_plain_one() {
    // The fast form (unit vector scaled by √inv2var, "behind" as +2·inv2var)
    // must score like the plain floored likelihood to within rounding.
    let config = FilterConfig::default();
    let inv2var = 0.5 / (config.bearing_sigma_rad * config.bearing_sigma_rad);
    let floor = config.outlier_floor();
    assert!(inv2var >= -floor);
    let kc = KnownConsts {
        inv2var,
        neg_floor: -floor,
    };
    let k = math::sqrt(inv2var);
    let mut r = rng(77);
    let mut worst = 0.0f32;
    for _ in 0..20_000 {
        let th = sampling::uniform_in(&mut r, -PI, PI);
        let (s, c) = kernel::sin_cos(th);
        let (x, y) = (
            sampling::uniform_in(&mut r, -50.0, 50.0),
            sampling::uniform_in(&mut r, -50.0, 50.0),
        );
        let (lx, ly) = (
            sampling::uniform_in(&mut r, -50.0, 50.0),
            sampling::uniform_in(&mut r, -50.0, 50.0),
        );
        // Bearings near the truth (inliers) and anywhere (outliers).
        let truth = libm::atan2f(ly - y, lx - x) - th;
        let z = if sampling::uniform(&mut r) < 0.5 {
            truth + sampling::gaussian(&mut r, 0.05)
        } else {
            sampling::uniform_in(&mut r, -PI, PI)
        };
        let (sz, cz) = kernel::sin_cos(wrap(z));
        let plain = KnownDet { cz, sz, lx, ly };
        let scaled = KnownDet {
            cz: cz * k,
            sz: sz * k,
            lx,
            ly,
        };
        let a = known_penalty::<false>(c, s, x, y, plain, &kc);
        let b = known_penalty::<true>(c, s, x, y, scaled, &kc);
        // Relative to the penalty, or to one nat for tiny ones.
        worst = worst.max((a - b).abs() / a.abs().max(1.0));
    }
    assert!(worst < 1e-5, "worst difference {worst}");
}

#[test]
fn grouped_sweeps_score_like_one_detection_at_a_time() {
    // Seven known detections (a sweep of four, one of two, one single) and
    // a class one in between, against the plain one-at-a-time form.
    let map = ring_map(12, 10.0);
    let truth = Pose::new(1.0, 0.5, 0.3);
    let mut dets = detections_from(&map, truth, true);
    dets.truncate(7);
    dets.insert(5, detections_from(&map, truth, false)[8]);
    let mut report = UpdateReport::default();
    let config = FilterConfig::default();
    let assoc = associate(&dets, &map, &mut report);
    let fast = Pass::new(
        &config,
        &assoc,
        Lik::Robust(config.outlier_floor()),
        map.bounds(),
    );
    assert!(fast.behind_floors.is_some());
    let mut plain = Pass::new(
        &config,
        &assoc,
        Lik::Robust(config.outlier_floor()),
        map.bounds(),
    );
    plain.behind_floors = None;
    let mut r = rng(5);
    let n = 50;
    let xs: std::vec::Vec<f32> = (0..n)
        .map(|_| truth.x + sampling::gaussian(&mut r, 2.0))
        .collect();
    let ys: std::vec::Vec<f32> = (0..n)
        .map(|_| truth.y + sampling::gaussian(&mut r, 2.0))
        .collect();
    let ts: std::vec::Vec<f32> = (0..n)
        .map(|_| wrap(truth.theta + sampling::gaussian(&mut r, 0.5)))
        .collect();
    let (mut a, mut b) = (BlockBuf::new(), BlockBuf::new());
    block_log_likelihoods(&xs, &ys, &ts, &fast, &map, &mut a);
    block_log_likelihoods(&xs, &ys, &ts, &plain, &map, &mut b);
    let floor = config.outlier_floor();
    let mut floored = 0;
    for k in 0..n {
        assert!(a.ll[k].is_finite() && a.ll[k] <= 0.0);
        assert!(
            (a.ll[k] - b.ll[k]).abs() <= 1e-4 * b.ll[k].abs().max(1.0),
            "{k}: {} vs {}",
            a.ll[k],
            b.ll[k]
        );
        floored += usize::from(a.ll[k] <= 8.0 * floor + 1e-3);
    }
    // The spread cloud has both well-matching and floored particles.
    assert!(floored < n, "all floored");
}

#[test]
fn the_masked_and_branching_penalties_give_the_same_bits() {
    // x86 masks, the Cortex-M branches: the traces must not differ.
    let k = KnownConsts {
        inv2var: 410.0,
        neg_floor: 8.2,
    };
    let mut r = rng(12);
    // r² is a sum of squares: never negative, never −0.
    let cross_special = [0.0f32, -0.0, 1e-30, f32::INFINITY, f32::NAN, -1e30];
    let r2_special = [0.0f32, 1e-38, 1e-30, f32::INFINITY, f32::NAN, 1e30];
    for i in 0..20_000 {
        let (cross, r2) = if i < 36 {
            (cross_special[i % 6], r2_special[i / 6])
        } else {
            (
                sampling::uniform_in(&mut r, -3.0, 3.0),
                sampling::uniform_in(&mut r, 0.0, 9.0),
            )
        };
        for ahead in [false, true] {
            let a = form::scaled_penalty(ahead, cross, r2, k.neg_floor);
            let b = arm_form::scaled_penalty(ahead, cross, r2, k.neg_floor);
            assert_eq!(a.to_bits(), b.to_bits(), "{ahead} {cross} {r2}");
        }
    }
}

#[test]
fn both_sweep_lengths_agree() {
    for n in 0..=2 * BLOCK {
        assert_eq!(form::sweep_len(n), arm_form::sweep_len(n), "{n}");
    }
}

/// The camera map of the tests below: a blue landmark either side of the
/// origin on the x axis and a red one just off the positive side.
fn camera_map() -> Map<64> {
    let mut map = Map::new(Bounds::square(10.0)).unwrap();
    map.push(Landmark::new(0, 5.0, 0.0, Class::Blue)).unwrap();
    map.push(Landmark::new(1, -5.0, 0.0, Class::Blue)).unwrap();
    map.push(Landmark::new(2, 5.0, 1.0, Class::Red)).unwrap();
    map
}

/// A filter whose particles are exactly `poses`, equally weighted, with a
/// 90° view.
fn at_poses(camera: Camera, poses: &[Pose]) -> ParticleFilter<8> {
    let config = FilterConfig {
        fov_half_rad: PI / 4.0,
        camera,
        recovery: Recovery {
            ratio: 0.0,
            ..Recovery::default()
        },
        ..FilterConfig::default()
    };
    let mut pf = ParticleFilter::<8>::new(config);
    pf.init_around(Pose::ORIGIN, [0.0; 3], poses.len(), &mut rng(1))
        .unwrap();
    for (i, p) in poses.iter().enumerate() {
        (pf.x[i], pf.y[i], pf.th[i]) = (p.x, p.y, p.theta);
    }
    pf.cached = None;
    pf
}

#[test]
fn a_landmark_in_view_not_seen_lowers_the_weight() {
    // One blue detection straight ahead. Facing +x the particle explains
    // it with the blue at (5, 0) but should also see the red at (5, 1);
    // facing −x it explains it with the other blue and nothing else is in
    // view. Only the camera's negative information tells them apart.
    let poses = [Pose::new(0.0, 0.0, 0.0), Pose::new(0.0, 0.0, PI)];
    let dets = [Detection::by_class(0.0, Class::Blue)];
    let gap = |camera: Camera| {
        let mut pf = at_poses(camera, &poses);
        pf.update(&dets, &camera_map(), &mut rng(2)).unwrap();
        pf.log_weights()[0] - pf.log_weights()[1]
    };
    let off = gap(Camera {
        enabled: false,
        ..Camera::default()
    });
    assert!(off.abs() < 1e-3, "without the camera terms: {off}");
    let on = gap(Camera::default());
    let p_miss = 1.0 - (1.0 - Camera::default().miss_prob);
    assert!((on - libm::logf(p_miss)).abs() < 1e-3, "with them: {on}");
}

#[test]
fn a_particle_outside_the_map_loses() {
    // Both face −x along the axis and see the blue at (−5, 0) dead ahead;
    // the second stands outside the map's bounds.
    let poses = [Pose::new(0.0, 0.0, PI), Pose::new(11.0, 0.3, PI)];
    let dets = [Detection::by_class(0.0, Class::Blue)];
    let gap = |outside_ll: f32| {
        let camera = Camera {
            outside_ll,
            ..Camera::default()
        };
        let mut pf = at_poses(camera, &poses);
        pf.update(&dets, &camera_map(), &mut rng(2)).unwrap();
        pf.log_weights()[1] - pf.log_weights()[0]
    };
    let free = gap(0.0);
    let fenced = gap(-20.0);
    assert!((fenced - (free - 20.0)).abs() < 1e-2, "{free} → {fenced}");
}

#[test]
fn the_lost_test_fires_on_a_wrong_converged_cloud() {
    let map = ring_map(12, 8.0);
    let truth = Pose::new(1.0, -2.0, 0.3);
    let fov = PI / 3.0;
    let dets: std::vec::Vec<Detection> = detections_from(&map, truth, false)
        .into_iter()
        .filter(|d| crate::geometry::in_view(d.bearing_rad, fov))
        .collect();
    assert!(dets.len() >= 2);
    let run = |start: Pose| {
        let config = FilterConfig {
            fov_half_rad: fov,
            ..FilterConfig::default()
        };
        let mut pf = ParticleFilter::<256>::new(config);
        let mut r = rng(3);
        pf.init_around(start, [0.05, 0.05, 0.02], 256, &mut r)
            .unwrap();
        let mut injected = 0;
        let mut lost_at = None;
        for k in 0..150 {
            let rep = pf.update(&dets, &map, &mut r).unwrap();
            injected += rep.injected;
            if lost_at.is_none() && !pf.is_localised() {
                lost_at = Some(k);
            }
        }
        (injected, lost_at)
    };
    // Converged on the truth: never injects, always localised.
    assert_eq!(run(truth), (0, None));
    // Converged (tight, 5 cm) on a pose 4 m away, turned: found out.
    let (injected, lost_at) = run(Pose::new(-3.0, 1.0, 2.0));
    assert!(injected > 0 && lost_at.is_some(), "{injected} {lost_at:?}");
}

#[test]
fn the_cached_outlier_floor_follows_the_configuration() {
    // The cache is the same bits as computing it, from the first update
    // on, and a new configuration replaces it (a stale floor would weigh
    // by the old outlier rate).
    let map = ring_map(12, 20.0);
    let dets = detections_from(&map, Pose::new(0.5, 0.5, 0.2), true);
    let mut pf: ParticleFilter<100> = ParticleFilter::new(FilterConfig::default());
    let mut r = rng(3);
    pf.init_global(map.bounds(), 100, &mut r).unwrap();
    pf.update(&dets, &map, &mut r).unwrap();
    let of = |c: &FilterConfig| Outliers::of(c);
    assert_eq!(pf.outliers, Some(of(pf.config())));
    for outlier_prob in [0.2, 0.0] {
        let cfg = FilterConfig {
            outlier_prob,
            ..FilterConfig::default()
        };
        pf.set_config(cfg).unwrap();
        let o = pf.outliers();
        assert_eq!(o.floor.to_bits(), cfg.outlier_floor().to_bits());
        assert_eq!(o, of(&cfg));
        assert_ne!(o, of(&FilterConfig::default()));
    }
    assert_eq!(pf.outliers().rho, 0.0, "no outliers, no density");
}

#[test]
fn a_resampling_says_how_many_distinct_particles_survived() {
    let mut pf: ParticleFilter<64> = ParticleFilter::new(FilterConfig::default());
    pf.init_global(&Bounds::square(10.0), 64, &mut rng(3))
        .unwrap();
    // Three particles hold all the weight.
    for (i, w) in pf.logw.iter_mut().enumerate() {
        *w = if i % 20 == 0 { 0.0 } else { f32::NEG_INFINITY };
    }
    let distinct = pf.resample_to(64, &mut rng(4));
    assert_eq!(pf.len(), 64);
    let mut xs: std::vec::Vec<f32> = pf.xs().to_vec();
    xs.sort_by(f32::total_cmp);
    xs.dedup();
    assert_eq!(distinct, xs.len());
    assert!(distinct <= 4, "{distinct}");
    // They lead the set.
    let mut lead: std::vec::Vec<f32> = pf.xs()[..distinct].to_vec();
    lead.sort_by(f32::total_cmp);
    assert_eq!(lead, xs);
}

#[test]
fn the_kernel_follows_the_modes_width_not_their_distance() {
    let bounds = Bounds::square(50.0);
    let mut pf: ParticleFilter<1000> = ParticleFilter::new(FilterConfig::default());
    // One Gaussian mode 3 m wide: the overall spread is its width.
    pf.init_around(Pose::ORIGIN, [3.0, 1.0, 0.1], 1000, &mut rng(5))
        .unwrap();
    let e = pf.cloud_estimate();
    // About 1 in the large-sample limit; 32 nearest neighbours read it
    // lower (0.77 here: the tails, where the distances are longest, are
    // under-sampled), and the limit is what the eval measured with.
    let one = pf.mode_width(1000, e.cov[0], e.cov[3]);
    assert!((0.6..=1.0).contains(&one), "{one}");
    // Two modes 10 cm wide, 40 m apart in x and in y: the overall spread
    // is 20 m on either axis.
    let mut g = rng(6);
    for i in 0..1000 {
        let c = if i % 2 == 0 { -20.0 } else { 20.0 };
        pf.x[i] = c + sampling::gaussian(&mut g, 0.1);
        pf.y[i] = c + sampling::gaussian(&mut g, 0.1);
    }
    pf.cached = None;
    let e = pf.cloud_estimate();
    let two = pf.mode_width(1000, e.cov[0], e.cov[3]);
    assert!(two < 0.05, "{two}");
    // So the jitter keeps each particle on its mode (at the overall
    // spread's Silverman width it would move them by metres).
    pf.roughen(&bounds, 1, Some(1000), &mut g);
    for i in 0..1000 {
        let c = if i % 2 == 0 { -20.0 } else { 20.0 };
        assert!((pf.x[i] - c).abs() < 1.0, "{i}: {}", pf.x[i]);
        assert!((pf.y[i] - c).abs() < 1.0, "{i}: {}", pf.y[i]);
    }
    // A converged cloud (under `robust_stages_below_m`) keeps the plain
    // kernel: its resampled copies are clumped, not modes.
    pf.init_around(Pose::ORIGIN, [0.3, 0.3, 0.01], 1000, &mut rng(7))
        .unwrap();
    let e = pf.cloud_estimate();
    assert_eq!(pf.mode_width(10, e.cov[0], e.cov[3]), 1.0);
}
