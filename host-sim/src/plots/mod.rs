//! # Figures: the seed's plots of a run, as PNG
//!
//! [`render_all`] draws every figure of a [`RunRecord`] into a directory,
//! 1000 × 800 px on white, with the DejaVu Sans font bundled in the crate
//! (no system fonts needed). Landmarks keep their class colour (red, blue,
//! cyan) in every figure.
//!
//! | file | what it shows | seed |
//! |------|---------------|------|
//! | `fig01_map.png` | bounds and landmarks, counts per class | Fig. 1 |
//! | `fig02_bearing_histogram.png` | measured bearings, stacked by class | Fig. 2 |
//! | `fig04_particle_init.png` | particles after initialisation, true start | Fig. 4 |
//! | `fig05_states.png` | x, y, heading over time: true, estimate ±2σ, odometry | Fig. 5 |
//! | `fig06_paths.png` | true and estimated paths, particle clouds, waypoints | Figs. 6, 8, 9, 13 |
//! | `fig07_particle_density.png` | weighted density of the last snapshot, zoomed | Fig. 7 |
//! | `fig07b_particle_density_init.png` | density of the first snapshot, whole map | Fig. 7 |
//! | `fig10_odometry_path.png` | true path vs dead-reckoned odometry | Figs. 10, 14 |
//! | `fig11_bearings.png` | measured bearings over time by class | Fig. 11 |
//! | `fig12_error.png` | position and heading error, N_eff | — |
//!
//! The figures never panic on odd data: non-finite values are skipped, an
//! empty record draws empty axes with a note, and a scatter of more than
//! 20 000 points is thinned by a fixed stride, so a run always gives the
//! same picture.
//!
//! Each figure is a function generic over the plotters backend; the files
//! go through [`BitMapBackend`], and the tests draw the same functions into
//! a pixel buffer to check that something was drawn.
//!
//! # Examples
//!
//! ```no_run
//! # fn demo(rec: &host_sim::record::RunRecord) -> Result<(), host_sim::plots::PlotError> {
//! let written = host_sim::plots::render_all(rec, std::path::Path::new("out/figures"))?;
//! for path in &written {
//!     println!("wrote {}", path.display());
//! }
//! # Ok(())
//! # }
//! ```

use std::fmt;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

use crate::record::RunRecord;

mod chart;
mod data;
mod figures;
mod stroke;
mod style;
mod wheel_step;

pub use wheel_step::write_step_figure;

/// Width and height of every figure, pixels.
pub const FIGURE_SIZE_PX: (u32, u32) = (1000, 800);

/// The family name the bundled font is registered under (plotters' default
/// for axis labels and legends).
pub(crate) const FONT_FAMILY: &str = "sans-serif";

/// DejaVu Sans (see `assets/DejaVuSans.LICENSE`).
static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// The drawing error of the PNG backend.
pub type DrawError = DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>;

/// Why the figures could not be written.
#[derive(Debug)]
#[non_exhaustive]
pub enum PlotError {
    /// The output directory could not be created.
    CreateDir {
        /// The directory.
        path: PathBuf,
        /// What the file system said.
        source: io::Error,
    },
    /// The bundled font was rejected by the font loader.
    InvalidFont,
    /// Drawing or saving one figure failed (the backend's error, which
    /// wraps any I/O or PNG-encoding error).
    Draw {
        /// The figure's file.
        path: PathBuf,
        /// What plotters said.
        source: DrawError,
    },
}

impl fmt::Display for PlotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlotError::CreateDir { path, .. } => {
                write!(f, "cannot create figure directory {}", path.display())
            }
            PlotError::InvalidFont => f.write_str("the bundled font could not be loaded"),
            PlotError::Draw { path, .. } => write!(f, "cannot draw figure {}", path.display()),
        }
    }
}

impl std::error::Error for PlotError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            PlotError::CreateDir { source, .. } => Some(source),
            PlotError::InvalidFont => None,
            PlotError::Draw { source, .. } => Some(source),
        }
    }
}

/// Registers the bundled font with plotters, once per process.
pub(crate) fn ensure_font() -> Result<(), PlotError> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok =
        *REGISTERED.get_or_init(|| register_font(FONT_FAMILY, FontStyle::Normal, FONT).is_ok());
    if ok {
        Ok(())
    } else {
        Err(PlotError::InvalidFont)
    }
}

/// Renders every figure for a run into `dir` (created if missing); returns the paths written.
///
/// Stops at the first figure that fails; the figures before it stay on
/// disk.
pub fn render_all(rec: &RunRecord, dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    ensure_font()?;
    std::fs::create_dir_all(dir).map_err(|source| PlotError::CreateDir {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut written = Vec::new();
    for (k, name) in figures::NAMES.iter().enumerate() {
        let path = dir.join(name);
        draw_png(&path, k, rec).map_err(|source| PlotError::Draw {
            path: path.clone(),
            source,
        })?;
        written.push(path);
    }
    Ok(written)
}

/// Draws figure `k` of [`figures::all`] into the PNG file `path`.
fn draw_png(path: &Path, k: usize, rec: &RunRecord) -> Result<(), DrawError> {
    let root = BitMapBackend::new(path, FIGURE_SIZE_PX).into_drawing_area();
    root.fill(&WHITE)?;
    (figures::all()[k])(&root, rec)?;
    root.present()
}

#[cfg(test)]
mod tests {
    use std::f32::consts::PI;

    use firmware::map::{Bounds, Class, Landmark};
    use firmware::model::Pose;

    use super::*;
    use crate::record::{DetectionRecord, ParticleSnapshot, StepRecord};

    /// A small deterministic generator for test noise.
    struct Lcg(u64);

    impl Lcg {
        /// Uniform in `[-1, 1)`.
        fn next(&mut self) -> f32 {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            ((self.0 >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
        }
    }

    fn wrap(a: f32) -> f32 {
        (a + PI).rem_euclid(2.0 * PI) - PI
    }

    /// A cloud of `n` particles around `(cx, cy)` with spread `s` (or
    /// uniform over the map if `s` is `None`).
    fn cloud(
        step: u32,
        n: usize,
        c: (f32, f32),
        s: Option<f32>,
        rng: &mut Lcg,
    ) -> ParticleSnapshot {
        let (mut x, mut y, mut theta, mut log_w) = (vec![], vec![], vec![], vec![]);
        for _ in 0..n {
            let (px, py) = match s {
                Some(s) => (c.0 + s * rng.next(), c.1 + s * rng.next()),
                None => (50.0 * rng.next(), 50.0 * rng.next()),
            };
            x.push(px);
            y.push(py);
            theta.push(PI * rng.next());
            let d2 = (px - c.0).powi(2) + (py - c.1).powi(2);
            log_w.push(match s {
                Some(s) => -0.5 * d2 / (0.5 * s).powi(2),
                None => 0.0,
            });
        }
        let max = log_w.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        log_w.iter_mut().for_each(|v| *v -= max);
        ParticleSnapshot {
            step,
            x,
            y,
            theta,
            log_w,
        }
    }

    /// A run of `steps` steps round a circle of radius 20 m, 12 landmarks,
    /// `n` particles per snapshot every 50 steps.
    fn circle_run(steps: u32, n: usize) -> RunRecord {
        let mut rng = Lcg(7);
        let landmarks: Vec<Landmark> = (0..12u16)
            .map(|i| {
                let a = f32::from(i) * 0.52 + 0.3;
                let r = 30.0 + 12.0 * rng.next();
                Landmark::new(i, r * a.cos(), r * a.sin(), Class::ALL[usize::from(i) % 3])
            })
            .collect();
        let dt = 0.1f32;
        let fov = 60f32.to_radians();
        let mut odo = Pose {
            x: 20.0,
            y: 0.0,
            theta: PI / 2.0,
        };
        let mut snapshots = vec![cloud(0, n, (0.0, 0.0), None, &mut rng)];
        let mut recs = Vec::new();
        for k in 1..=steps {
            let a = k as f32 * 0.03;
            let truth = Pose {
                x: 20.0 * a.cos(),
                y: 20.0 * a.sin(),
                theta: wrap(a + PI / 2.0),
            };
            odo.x += 0.6 * (odo.theta).cos() * 1.004;
            odo.y += 0.6 * (odo.theta).sin() * 1.004;
            odo.theta = wrap(odo.theta + 0.0302);
            let spread = 8.0 / (1.0 + k as f32 * 0.1);
            let estimate = Pose {
                x: truth.x + spread * rng.next(),
                y: truth.y + spread * rng.next(),
                theta: wrap(truth.theta + 0.1 * spread * rng.next()),
            };
            let detections = landmarks
                .iter()
                .filter_map(|l| {
                    let b = wrap((l.y - truth.y).atan2(l.x - truth.x) - truth.theta);
                    (b.abs() < fov).then(|| DetectionRecord {
                        bearing_rad: b + 0.03 * rng.next(),
                        class: l.class,
                        landmark_id: Some(l.id),
                        true_bearing_rad: b,
                    })
                })
                .collect();
            let ex = estimate.x - truth.x;
            let ey = estimate.y - truth.y;
            recs.push(StepRecord {
                step: k,
                t_s: f64::from(k) * f64::from(dt),
                truth,
                odometry: odo,
                estimate,
                cov: [
                    spread * spread,
                    0.0,
                    0.0,
                    spread * spread,
                    0.0,
                    0.01 * spread,
                ],
                n_eff: n as f32 * (0.3 + 0.3 * (k as f32 * 0.2).sin().abs()),
                detections,
                position_error_m: ex.hypot(ey),
                heading_error_rad: wrap(estimate.theta - truth.theta),
                stages: 1,
                resampled: k % 7 == 0,
                answered: true,
                localised: true,
                drive_mode: Some(firmware::app::DriveMode::Tracking),
                goal: None,
                step_us: 50.0,
                step_cycles: 0,
            });
            if k % 50 == 0 || k == steps {
                snapshots.push(cloud(
                    k,
                    n,
                    (estimate.x, estimate.y),
                    Some(spread * 2.0),
                    &mut rng,
                ));
            }
        }
        RunRecord {
            mode: "chosen".to_string(),
            seed: 42,
            dt_s: dt,
            fov_half_rad: fov,
            bounds: Bounds::square(50.0),
            landmarks,
            waypoints: vec![(20.0, 0.0), (0.0, 20.0), (-20.0, 0.0), (0.0, -20.0)],
            steps: recs,
            snapshots,
        }
    }

    fn empty_run() -> RunRecord {
        RunRecord {
            mode: String::new(),
            seed: 0,
            dt_s: 0.1,
            fov_half_rad: PI,
            bounds: Bounds::square(50.0),
            landmarks: Vec::new(),
            waypoints: Vec::new(),
            steps: Vec::new(),
            snapshots: Vec::new(),
        }
    }

    fn temp_dir(tag: &str) -> PathBuf {
        static COUNTER: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let k = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        std::env::temp_dir().join(format!("host-sim-plots-{}-{tag}-{k}", std::process::id()))
    }

    fn crc32(bytes: &[u8]) -> u32 {
        let mut c = 0xffff_ffffu32;
        for &b in bytes {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xedb8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    }

    /// Checks the PNG structure (signature, IHDR size, every chunk's CRC,
    /// IDAT present, IEND last); returns the IDAT byte count.
    fn check_png(path: &Path) -> usize {
        let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
        let be =
            |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
        assert_eq!(&bytes[12..16], b"IHDR");
        assert_eq!((be(16), be(20)), FIGURE_SIZE_PX, "{}", path.display());
        let (mut i, mut idat, mut last) = (8, 0, [0u8; 4]);
        while i + 12 <= bytes.len() {
            let len = be(i) as usize;
            let kind = &bytes[i + 4..i + 8];
            let body = &bytes[i + 4..i + 8 + len];
            assert_eq!(
                crc32(body),
                be(i + 8 + len),
                "bad CRC in {}",
                path.display()
            );
            if kind == b"IDAT" {
                idat += len;
            }
            last.copy_from_slice(kind);
            i += 12 + len;
        }
        assert_eq!(i, bytes.len(), "trailing bytes in {}", path.display());
        assert_eq!(&last, b"IEND");
        assert!(idat > 0);
        idat
    }

    /// Draws figure `k` into a pixel buffer; returns (non-white pixels,
    /// distinct colours).
    fn ink(k: usize, rec: &RunRecord) -> (usize, usize) {
        ensure_font().unwrap();
        let (w, h) = FIGURE_SIZE_PX;
        let mut buf = vec![0u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            root.fill(&WHITE).unwrap();
            let (name, draw) = (figures::NAMES[k], figures::all()[k]);
            draw(&root, rec).unwrap_or_else(|e| panic!("{name}: {e}"));
            root.present().unwrap();
        }
        let px: Vec<[u8; 3]> = buf.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        let non_white = px.iter().filter(|p| **p != [255, 255, 255]).count();
        let mut colours = px;
        colours.sort_unstable();
        colours.dedup();
        (non_white, colours.len())
    }

    /// Renders a record, checks every file, and checks every figure drew
    /// at least `min_ink` of its pixels.
    fn render_and_check(rec: &RunRecord, tag: &str, min_ink: f64) -> Vec<PathBuf> {
        let dir = temp_dir(tag);
        let written = render_all(rec, &dir).unwrap_or_else(|e| panic!("{tag}: {e}"));
        let names = figures::NAMES;
        assert_eq!(written.len(), names.len());
        for (path, name) in written.iter().zip(&names) {
            assert_eq!(path, &dir.join(name));
            check_png(path);
        }
        let total = (FIGURE_SIZE_PX.0 * FIGURE_SIZE_PX.1) as f64;
        for (k, name) in names.iter().enumerate() {
            let (non_white, colours) = ink(k, rec);
            assert!(
                non_white as f64 > min_ink * total,
                "{tag}/{name}: only {non_white} pixels drawn"
            );
            assert!(colours > 8, "{tag}/{name}: only {colours} colours");
        }
        std::fs::remove_dir_all(&dir).ok();
        written
    }

    #[test]
    fn plots_render_all_circle_run() {
        let rec = circle_run(200, 500);
        render_and_check(&rec, "circle", 0.03);
    }

    #[test]
    fn plots_landmarks_in_class_colours() {
        let rec = circle_run(20, 50);
        ensure_font().unwrap();
        let (w, h) = FIGURE_SIZE_PX;
        let mut buf = vec![0u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            root.fill(&WHITE).unwrap();
            (figures::all()[0])(&root, &rec).unwrap();
            root.present().unwrap();
        }
        for c in Class::ALL {
            let RGBColor(r, g, b) = style::class_color(c);
            let n = buf.chunks_exact(3).filter(|p| p == &[r, g, b]).count();
            assert!(n > 100, "{c:?}: {n} pixels");
        }
    }

    #[test]
    fn plots_zero_steps_render() {
        render_and_check(&empty_run(), "empty", 0.005);
    }

    #[test]
    fn plots_no_detections_no_snapshots() {
        let mut rec = circle_run(60, 100);
        rec.steps.iter_mut().for_each(|s| s.detections.clear());
        rec.snapshots.clear();
        rec.waypoints.clear();
        render_and_check(&rec, "nodet", 0.005);
    }

    #[test]
    fn plots_single_particle_and_single_step() {
        let mut rec = circle_run(1, 1);
        rec.snapshots.truncate(1);
        render_and_check(&rec, "single", 0.005);
        let mut rec = circle_run(30, 1);
        rec.snapshots.retain(|s| s.step > 0);
        render_and_check(&rec, "single-late", 0.005);
    }

    #[test]
    fn plots_non_finite_values_are_skipped() {
        let mut rec = circle_run(120, 200);
        for (k, s) in rec.steps.iter_mut().enumerate() {
            if k % 9 == 0 {
                s.truth.x = f32::NAN;
                s.estimate.theta = f32::INFINITY;
                s.odometry.y = f32::NAN;
                s.cov = [f32::NAN; 6];
                s.n_eff = f32::NAN;
                s.position_error_m = f32::NAN;
                s.heading_error_rad = f32::NEG_INFINITY;
                s.t_s = if k == 18 { f64::NAN } else { s.t_s };
            }
            if let Some(d) = s.detections.first_mut() {
                d.bearing_rad = f32::NAN;
                d.true_bearing_rad = f32::NAN;
            }
        }
        for s in &mut rec.snapshots {
            s.x[0] = f32::NAN;
            s.y[1] = f32::INFINITY;
            s.log_w[2] = f32::NAN;
            s.log_w.truncate(s.log_w.len() / 2);
        }
        rec.landmarks
            .push(Landmark::new(99, f32::NAN, 0.0, Class::Red));
        rec.waypoints.push((f32::NAN, 1.0));
        render_and_check(&rec, "nan", 0.02);
        rec.bounds = Bounds {
            min_x: f32::NAN,
            max_x: 1.0,
            min_y: 0.0,
            max_y: 0.0,
        };
        rec.fov_half_rad = f32::NAN;
        rec.dt_s = f32::NAN;
        render_and_check(&rec, "nan-bounds", 0.02);
    }

    #[test]
    fn plots_all_weights_zero_or_degenerate() {
        let mut rec = circle_run(10, 20);
        for s in &mut rec.snapshots {
            s.log_w.iter_mut().for_each(|v| *v = f32::NEG_INFINITY);
            s.x.iter_mut().for_each(|v| *v = 3.0);
            s.y.iter_mut().for_each(|v| *v = 3.0);
        }
        render_and_check(&rec, "degenerate", 0.005);
    }

    #[test]
    fn plots_huge_particle_count() {
        let mut rec = circle_run(100, 10);
        let mut rng = Lcg(3);
        let last = rec.snapshots.len() - 1;
        rec.snapshots[last] = cloud(100, 1_000_000, (1.0, 2.0), Some(3.0), &mut rng);
        rec.snapshots[0] = cloud(0, 1_000_000, (0.0, 0.0), None, &mut rng);
        let started = std::time::Instant::now();
        let dir = temp_dir("huge");
        let written = render_all(&rec, &dir).unwrap();
        written.iter().for_each(|p| {
            check_png(p);
        });
        std::fs::remove_dir_all(&dir).ok();
        assert!(started.elapsed().as_secs() < 60, "{:?}", started.elapsed());
    }

    #[test]
    fn plots_error_is_reported_not_panicked() {
        // A directory path that is a file cannot be created.
        let file = temp_dir("file");
        std::fs::write(&file, b"x").unwrap();
        let err = render_all(&empty_run(), &file).unwrap_err();
        assert!(matches!(err, PlotError::CreateDir { .. }), "{err}");
        assert!(std::error::Error::source(&err).is_some());
        std::fs::remove_file(&file).ok();
        fn send_sync<T: Send + Sync + 'static>() {}
        send_sync::<PlotError>();
    }

    /// Leaves the figures of a synthetic run in `/tmp/plots-preview/` (or
    /// `$PLOTS_PREVIEW_DIR`) for a look:
    /// `cargo test -p host-sim plots_preview -- --ignored`.
    #[test]
    #[ignore]
    fn plots_preview() {
        let dir = std::env::var_os("PLOTS_PREVIEW_DIR")
            .map_or_else(|| PathBuf::from("/tmp/plots-preview"), PathBuf::from);
        let rec = circle_run(200, 2000);
        for p in render_all(&rec, &dir).unwrap() {
            println!("{}", p.display());
        }
        let mut single = circle_run(40, 1);
        single.snapshots.retain(|s| s.step > 0);
        for (sub, rec) in [("empty", empty_run()), ("single", single)] {
            for p in render_all(&rec, &dir.join(sub)).unwrap() {
                println!("{}", p.display());
            }
        }
    }
}
