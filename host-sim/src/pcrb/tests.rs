use super::*;
use crate::world::{generate_map, World};
use firmware::hal::WheelSpeeds;
use firmware::map::Class;
use firmware::model::{DiffDrive, MotionNoise};

const SIGMA: f64 = 2.0 * PI / 180.0;

fn model() -> PcrbModel {
    PcrbModel::of(&SimConfig::default())
}

fn ring(n: u16, r: f32) -> Vec<Landmark> {
    (0..n)
        .map(|i| {
            let a = f32::from(i) * core::f32::consts::TAU / f32::from(n);
            Landmark::new(i, r * a.cos(), r * a.sin(), Class::Blue)
        })
        .collect()
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs()
}

#[test]
fn inverse_inverts() {
    let m = [[4.0, 1.0, 0.5], [1.0, 3.0, -0.2], [0.5, -0.2, 2.0]];
    let p = mul(&m, &inverse(&m));
    for (i, row) in p.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            let want = if i == j { 1.0 } else { 0.0 };
            assert!((v - want).abs() < 1e-12, "{p:?}");
        }
    }
}

#[test]
fn static_ring_matches_the_hand_derivation() {
    // Ring of n at radius r around the origin: h = [sin φ/r, −cos φ/r, −1],
    // so Σ hhᵀ/σ² = diag(n/(2σ²r²), n/(2σ²r²), n/σ²) for n ≥ 3: the
    // unknown heading costs the position nothing on a symmetric ring.
    let m = model();
    let (n, r, k) = (12u16, 15.0f64, 50usize);
    let lms = ring(n, r as f32);
    let info = m.bearing_information([0.0; 3], &lms);
    let per_axis = f64::from(n) / (2.0 * SIGMA * SIGMA * r * r);
    assert!(close(info[0][0], per_axis, 1e-6) && close(info[1][1], per_axis, 1e-6));
    assert!(close(info[2][2], f64::from(n) / (SIGMA * SIGMA), 1e-6));
    assert!(info[0][1].abs() < 1e-6 * per_axis && info[0][2].abs() < 1e-6 * per_axis);
    // k steps standing still (no motion, no process noise): information
    // adds up, J = J₀ + k·I.
    let b = m.bound(&lms, &vec![Pose::ORIGIN; k], &[]);
    let pxx = 1.0 / (1.0 / m.prior_var[0] + k as f64 * per_axis);
    let ptt = 1.0 / (1.0 / m.prior_var[2] + k as f64 * f64::from(n) / (SIGMA * SIGMA));
    assert!(close(b[k - 1].position_m(), (2.0 * pxx).sqrt(), 1e-6));
    assert!(close(b[k - 1].heading_rad(), ptt.sqrt(), 1e-6));
    // The σ·r/√n scale: 2σr/√(nk) for the two axes together.
    let scale = 2.0 * SIGMA * r / (f64::from(n) * k as f64).sqrt();
    assert!(close(b[k - 1].position_m(), scale, 1e-3));
}

#[test]
fn unknown_heading_costs_position_on_an_asymmetric_layout() {
    // Three landmarks at r on +x, +y, −x. Per σ²:
    //   I = [[1/r², 0, −1/r], [0, 2/r², 0], [−1/r, 0, 3]],
    // so J⁻¹ = σ²·(xx 3r²/2, yy r²/2, θθ 1/2): the heading raises the
    // x variance from σ²r² (θ known) by half.
    let r = 8.0f64;
    let lms = vec![
        Landmark::new(0, r as f32, 0.0, Class::Red),
        Landmark::new(1, 0.0, r as f32, Class::Red),
        Landmark::new(2, -r as f32, 0.0, Class::Red),
    ];
    let info = model().bearing_information([0.0; 3], &lms);
    let s2 = SIGMA * SIGMA;
    assert!(close(info[0][0], 1.0 / (r * r * s2), 1e-6));
    assert!(close(info[0][2], -1.0 / (r * s2), 1e-6));
    let p = inverse(&info);
    assert!(close(p[0][0], 1.5 * r * r * s2, 1e-6));
    assert!(close(p[1][1], 0.5 * r * r * s2, 1e-6));
    assert!(close(p[2][2], 0.5 * s2, 1e-6));
    // θ known: the x–x entry alone.
    assert!(close(1.0 / info[0][0], r * r * s2, 1e-6));
}

#[test]
fn obs_one_is_the_mean_and_the_field_of_view_counts() {
    let lms = ring(8, 10.0);
    let all = model().bearing_information([0.0; 3], &lms);
    let one = PcrbModel {
        obs: Obs::One,
        ..model()
    }
    .bearing_information([0.0; 3], &lms);
    for i in 0..3 {
        for j in 0..3 {
            assert!((one[i][j] - all[i][j] / 8.0).abs() <= 1e-9 * all[2][2]);
        }
    }
    // ±30° facing +x sees only the landmark at φ = 0.
    let narrow = PcrbModel {
        fov_half_rad: 30f64.to_radians(),
        ..model()
    };
    let seen = narrow.bearing_information([0.0; 3], &lms);
    assert!(close(seen[2][2], 1.0 / (SIGMA * SIGMA), 1e-9));
    // Facing −x it is the one at φ = π.
    let back = narrow.bearing_information([0.0, 0.0, PI], &lms);
    assert!(close(back[2][2], 1.0 / (SIGMA * SIGMA), 1e-9));
    // Obs one with nothing in view: no information.
    let none = PcrbModel {
        obs: Obs::One,
        fov_half_rad: 1e-3,
        ..model()
    }
    .bearing_information([0.0, 0.0, 0.3], &lms);
    assert!(none.iter().flatten().all(|v| *v == 0.0));
}

fn straight(n: usize) -> Vec<Pose> {
    (0..n)
        .map(|k| Pose::new(-20.0 + 0.1 * k as f32, 5.0, 0.0))
        .collect()
}

#[test]
fn more_landmarks_and_less_noise_give_a_lower_bound() {
    let map = generate_map(7, 40, 50.0);
    let path = straight(200);
    let last = |m: &PcrbModel, lms: &[Landmark]| *m.bound(lms, &path, &[]).last().unwrap();
    let mut prev = f64::INFINITY;
    for n in [3, 5, 10, 20, 40] {
        let b = last(&model(), &map[..n]);
        assert!(b.position_m() < prev, "{n}: {} !< {prev}", b.position_m());
        prev = b.position_m();
    }
    let mut prev = 0.0;
    for deg in [0.5f64, 1.0, 2.0, 4.0, 8.0] {
        let m = PcrbModel {
            bearing_sigma_rad: deg.to_radians(),
            ..model()
        };
        let b = last(&m, &map);
        assert!(b.position_m() > prev && b.heading_rad() > 0.0, "{deg}°");
        prev = b.position_m();
    }
}

#[test]
fn straight_motion_jacobians_by_hand() {
    let m = model();
    let d = 0.1;
    let (f, q) = m.motion([0.0, 2.0, 0.0], [d, 2.0, 0.0]);
    assert_eq!(f, [[1.0, 0.0, -0.0], [0.0, 1.0, d], [0.0, 0.0, 1.0]]);
    // Both wheels travel d: σᵢ² = (d σ_slip)² + (m σ_tick)².
    let wheel = (d * m.slip_sigma).powi(2) + (m.metres_per_tick * m.tick_sigma).powi(2);
    let b = m.wheel_base_m;
    assert!(close(q[0][0], wheel / 2.0, 1e-9));
    assert!(close(q[2][2], 2.0 * wheel / (b * b), 1e-9));
    // The heading error swings the end point sideways by d/2 (the chord
    // runs along the mid-step heading).
    assert!(close(q[1][2], 0.5 * d * q[2][2], 1e-9));
    assert!(close(q[1][1], 0.25 * d * d * q[2][2], 1e-9));
    assert!(q[0][1].abs() < 1e-15 && q[0][2].abs() < 1e-15);
    // Backwards is the same noise; standing still is none.
    let (_, back) = m.motion([0.0, 2.0, 0.0], [-d, 2.0, 0.0]);
    assert!(close(back[0][0], q[0][0], 1e-9) && close(back[2][2], q[2][2], 1e-9));
    let (f0, q0) = m.motion([1.0, 2.0, 0.5], [1.0, 2.0, 0.5]);
    assert_eq!(q0, [[0.0; 3]; 3]);
    assert_eq!(f0[0][2], 0.0);
}

#[test]
fn process_noise_matches_the_world_monte_carlo() {
    // Drive the world's own noise model along an arc, and compare the
    // scatter of (true increment − increment from the encoder counts),
    // in the frame of the start pose, with Q.
    let cfg = SimConfig::default();
    let m = PcrbModel::of(&cfg);
    let robot = cfg.robot;
    let mut world = World::new(&cfg);
    let start = Pose::new(0.0, 0.0, 0.0);
    let wheels = WheelSpeeds {
        left_mps: 0.8,
        right_mps: 1.1,
    };
    let n = 40_000;
    let mut sum = [[0.0f64; 3]; 3];
    let mut q_mean = [[0.0f64; 3]; 3];
    for _ in 0..n {
        world.teleport(start);
        let c0 = world.encoder_counts();
        world.apply(wheels, 0.1);
        let c1 = world.encoder_counts();
        let t = world.truth();
        let to = [f64::from(t.x), f64::from(t.y), f64::from(t.theta)];
        let (_, q) = m.motion([0.0; 3], to);
        q_mean = add(&q_mean, &q);
        let mot = robot.ticks_to_motion(c1.left - c0.left, c1.right - c0.right);
        let (dd, dth) = (f64::from(mot.distance_m), f64::from(mot.heading_change_rad));
        let (s, _) = chord_factor(dth);
        let odo = [dd * s * (0.5 * dth).cos(), dd * s * (0.5 * dth).sin(), dth];
        let e = [to[0] - odo[0], to[1] - odo[1], wrap(to[2] - odo[2])];
        for i in 0..3 {
            for j in 0..3 {
                sum[i][j] += e[i] * e[j];
            }
        }
    }
    for i in 0..3 {
        let emp = sum[i][i] / f64::from(n);
        let want = q_mean[i][i] / f64::from(n);
        assert!(
            close(emp, want, 0.05),
            "Q[{i}][{i}]: empirical {emp:e}, model {want:e}"
        );
    }
    let corr = |a: &Mat3, i: usize, j: usize| a[i][j] / (a[i][i] * a[j][j]).sqrt();
    let (ce, cm) = (corr(&sum, 1, 2), corr(&q_mean, 1, 2));
    assert!((ce - cm).abs() < 0.03, "y–θ correlation {ce} vs {cm}");
}

/// What an EKF did on a run, per step: position and heading error, and
/// the position and heading parts of its own covariance.
struct EkfTrace {
    position_err: Vec<f64>,
    heading_err: Vec<f64>,
    position_sd: Vec<f64>,
    heading_sd: Vec<f64>,
}

/// An extended Kalman filter with the true noise on a simulated run's own
/// odometry and bearings (known ids). It starts where the bound does
/// after the first step: at a draw from N(truth, P₁), P₁ the bound's
/// first covariance (so it is not handed the truth).
fn ekf(rec: &RunRecord, m: &PcrbModel, p1: &Mat3, seed: u64) -> EkfTrace {
    use rand_core::SeedableRng;
    let mut rng = rand_xorshift::XorShiftRng::seed_from_u64(seed);
    let sigma2 = m.bearing_sigma_rad * m.bearing_sigma_rad;
    // Cholesky factor of P₁.
    let mut l = [[0.0f64; 3]; 3];
    for i in 0..3 {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
            l[i][j] = if i == j {
                (p1[i][i] - s).sqrt()
            } else {
                (p1[i][j] - s) / l[j][j]
            };
        }
    }
    let z: Vec<f64> = (0..3)
        .map(|_| f64::from(firmware::sampling::normal(&mut rng)))
        .collect();
    let t0 = rec.steps[0].truth;
    let mut x = [f64::from(t0.x), f64::from(t0.y), f64::from(t0.theta)];
    for (i, xi) in x.iter_mut().enumerate() {
        *xi += (0..3).map(|j| l[i][j] * z[j]).sum::<f64>();
    }
    let mut p = *p1;
    let mut out = EkfTrace {
        position_err: Vec::new(),
        heading_err: Vec::new(),
        position_sd: Vec::new(),
        heading_sd: Vec::new(),
    };
    for (k, s) in rec.steps.iter().enumerate() {
        if k > 0 {
            // The measured motion, recovered from the firmware's
            // midpoint-integrated odometry.
            let (a, b) = (rec.steps[k - 1].odometry, s.odometry);
            let (dx, dy) = (f64::from(b.x - a.x), f64::from(b.y - a.y));
            let dth = wrap(f64::from(b.theta) - f64::from(a.theta));
            let mid = f64::from(a.theta) + 0.5 * dth;
            let d = dx.hypot(dy).copysign(dx * mid.cos() + dy * mid.sin());
            let (sf, _) = chord_factor(dth);
            let alpha = x[2] + 0.5 * dth;
            let next = [
                x[0] + d * sf * alpha.cos(),
                x[1] + d * sf * alpha.sin(),
                wrap(x[2] + dth),
            ];
            let (f, q) = m.motion(x, next);
            p = add(&mul(&mul(&f, &p), &transpose(&f)), &q);
            x = next;
            // Scalar updates, one bearing at a time (the start already
            // holds the first step's bearings).
            for det in &s.detections {
                let l = &rec.landmarks[usize::from(det.landmark_id.unwrap())];
                let (lx, ly) = (f64::from(l.x), f64::from(l.y));
                let (dx, dy) = (lx - x[0], ly - x[1]);
                let r2 = dx * dx + dy * dy;
                let h = [dy / r2, -dx / r2, -1.0];
                let e = wrap(f64::from(det.bearing_rad) - bearing(x, [lx, ly]));
                let ph: Vec<f64> = (0..3)
                    .map(|i| (0..3).map(|j| p[i][j] * h[j]).sum())
                    .collect();
                let sv = (0..3).map(|i| h[i] * ph[i]).sum::<f64>() + sigma2;
                for i in 0..3 {
                    x[i] += ph[i] / sv * e;
                    for j in 0..3 {
                        p[i][j] -= ph[i] * ph[j] / sv;
                    }
                }
                x[2] = wrap(x[2]);
            }
        }
        let t = s.truth;
        out.position_err
            .push((x[0] - f64::from(t.x)).hypot(x[1] - f64::from(t.y)));
        out.heading_err.push(wrap(x[2] - f64::from(t.theta)));
        out.position_sd.push((p[0][0] + p[1][1]).sqrt());
        out.heading_sd.push(p[2][2].sqrt());
    }
    out
}

#[test]
fn an_ekf_with_the_true_noise_sits_at_the_bound() {
    // An EKF with the world's own noise, on the simulation's own encoder
    // counts and bearings, is an estimator the bound must not beat; with
    // forty 2° bearings a step the problem is nearly linear, so the EKF
    // should sit at the bound. Its own covariance follows the same
    // recursion linearised at its estimate instead of the truth, so it
    // must match the bound closely; its errors must match in size.
    let rms = |v: &mut dyn Iterator<Item = f64>| {
        let (n, s) = v.fold((0usize, 0.0), |(n, s), x| (n + 1, s + x * x));
        (s / n as f64).sqrt()
    };
    let (mut pe, mut pb, mut he, mut hb) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for seed in 1..=20 {
        let cfg = SimConfig {
            seed,
            steps: 1000,
            particles: 200,
            ..SimConfig::default()
        };
        let rec = crate::sim::run(&cfg, &mut |_, _| {}).unwrap();
        let bound = of_run(&rec, &cfg);
        let t = ekf(&rec, &PcrbModel::of(&cfg), &bound[0].cov, seed);
        for (k, b) in bound.iter().enumerate().skip(50) {
            assert!(close(t.position_sd[k], b.position_m(), 0.15), "{seed}/{k}");
            assert!(close(t.heading_sd[k], b.heading_rad(), 0.15), "{seed}/{k}");
            pe.push(t.position_err[k]);
            pb.push(b.position_m());
            he.push(t.heading_err[k]);
            hb.push(b.heading_rad());
        }
    }
    // The heading error decorrelates within a few steps: many samples, a
    // tight check (0.99 here). The position error wanders with a time
    // constant of a couple of hundred steps: about a hundred independent
    // samples, a looser one (0.92 here; 1.00 and 0.995 over 100 seeds of
    // 1500 steps).
    let heading = rms(&mut he.iter().copied()) / rms(&mut hb.iter().copied());
    let position = rms(&mut pe.iter().copied()) / rms(&mut pb.iter().copied());
    assert!(
        (0.95..1.05).contains(&heading),
        "EKF heading RMSE / PCRB = {heading}"
    );
    assert!(
        (0.8..1.2).contains(&position),
        "EKF position RMSE / PCRB = {position}"
    );
}

#[test]
fn motion_grows_the_bound_without_landmarks_and_a_kidnap_resets_it() {
    // Landmarks only ahead, a narrow field of view, driving away: the
    // bound can only grow once nothing is in view.
    let m = PcrbModel {
        fov_half_rad: 20f64.to_radians(),
        ..model()
    };
    let lms = vec![
        Landmark::new(0, 0.0, 5.0, Class::Red),
        Landmark::new(1, 0.0, 7.0, Class::Cyan),
        Landmark::new(2, -1.0, 6.0, Class::Blue),
    ];
    let path: Vec<Pose> = (0..300)
        .map(|k| {
            let th = if k < 100 {
                core::f32::consts::FRAC_PI_2
            } else {
                0.0
            };
            Pose::new(0.1 * (k.max(100) - 100) as f32, 0.0, th)
        })
        .collect();
    let b = m.bound(&lms, &path, &[]);
    assert!(b[99].position_m() < 0.5, "{:?}", b[99]);
    for w in b[101..].windows(2) {
        assert!(w[1].position_m() >= w[0].position_m());
    }
    // A kidnap at 150 restarts from the prior there.
    let k = m.bound(&lms, &path, &[150]);
    assert_eq!(k[..150], b[..150]);
    let fresh = m.bound(&lms, &path[150..151], &[]);
    assert_eq!(k[150], fresh[0]);
    assert!(k[150].position_m() > 10.0);
}

#[test]
fn the_filters_default_motion_noise_is_at_least_the_worlds() {
    // MotionNoise::default is the encoder and slip model of the default
    // world, rounded up (see its docs): never narrower, and its per-metre
    // and per-radian terms within 1 % of it (the refined estimate predicts
    // with them, so wider costs accuracy).
    let cfg = SimConfig::default();
    let model =
        MotionNoise::from_encoder_model(&cfg.robot, cfg.world.tick_sigma, cfg.world.slip_sigma);
    let d = MotionNoise::default();
    let pairs = [
        (d.d_per_m, model.d_per_m),
        (d.d_per_rad, model.d_per_rad),
        (d.rad_per_rad, model.rad_per_rad),
        (d.rad_per_m, model.rad_per_m),
        (d.floor_m, model.floor_m),
        (d.floor_rad, model.floor_rad),
    ];
    assert!(pairs.iter().all(|(a, b)| a >= b), "{d:?} vs {model:?}");
    assert!(
        pairs[..4].iter().all(|(a, b)| *a <= 1.01 * b),
        "{d:?} vs {model:?}"
    );
    assert_eq!(cfg.robot, DiffDrive::default());
    // The model's numbers are those docs/ACCURACY.md quotes.
    assert!((model.d_per_m - 0.0141).abs() < 1e-4 && (model.rad_per_m - 0.0943).abs() < 1e-4);
    // And the model matches the world: a straight 1 m step's distance σ.
    let m = PcrbModel::of(&cfg);
    let (_, q) = m.motion([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]);
    let sd = f64::from(
        model
            .sigmas(firmware::model::Motion {
                distance_m: 1.0,
                heading_change_rad: 0.0,
            })
            .0,
    );
    assert!(
        q[0][0].sqrt() <= sd && sd < 1.05 * q[0][0].sqrt(),
        "{} vs {sd}",
        q[0][0].sqrt()
    );
}

#[test]
fn the_measured_draws_bound_is_the_all_round_one_when_every_landmark_is_drawn() {
    // Every landmark "drawn" every step: the measured bound is `obs all`'s.
    let lms = ring(12, 15.0);
    let path = vec![Pose::ORIGIN; 20];
    let all: Vec<Vec<u16>> = vec![(0..12).collect(); 20];
    let a = model().bound_measured(&lms, &path, &[], &all);
    let b = model().bound(&lms, &path, &[]);
    for (a, b) in a.iter().zip(&b) {
        assert!(close(a.position_m(), b.position_m(), 1e-9));
        assert!(close(a.heading_rad(), b.heading_rad(), 1e-9));
    }
    // One landmark a step, a near one among far ones: standing still (no
    // process noise) the information adds up, so once each landmark was
    // drawn once the two bounds agree; before the near one is drawn, the
    // bound given the draws is the higher (the mean spreads the near one's
    // information over every step).
    let mut lms = ring(10, 30.0);
    lms.push(Landmark::new(10, 1.0, 0.0, Class::Red));
    let one = PcrbModel {
        obs: Obs::One,
        ..model()
    };
    let path = vec![Pose::ORIGIN; 11];
    let draws: Vec<Vec<u16>> = (0..11u16).map(|k| vec![k]).collect();
    let given = one.bound_measured(&lms, &path, &[], &draws);
    let mean = one.bound(&lms, &path, &[]);
    assert!(close(given[10].position_m(), mean[10].position_m(), 1e-9));
    assert!(given[9].position_m() > 1.1 * mean[9].position_m());
}
