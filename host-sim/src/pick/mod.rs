//! `host-sim pick`: the seed's graphical chosen mode. Click the waypoints
//! on the map in a browser, press Run, watch the run.
//!
//! The seed picked its waypoints with MATLAB's `ginput` on the map (its
//! Fig. 12) and then drove the robot through them until it stopped on the
//! last one. Here a small HTTP server on loopback serves a page with the
//! map that the same `--seed`, `--landmarks` and `--map-half` produce; the
//! page posts the clicked waypoints, the server runs chosen mode with
//! exactly those, writes the usual outputs into `--out` plus
//! `waypoints.txt` (readable by `run chosen --waypoints FILE`), and the
//! page then plays the run's `view.html`.
//!
//! The server binds `127.0.0.1` only, runs one simulation at a time
//! (a second Run while one is going gets HTTP 409 and a message), refuses
//! requests whose `Host` or `Origin` is not its own loopback address, and
//! stops on Ctrl-C after letting a running simulation finish writing.
//!
//! # Examples
//!
//! ```
//! use host_sim::pick::{waypoints_txt, RunRequest};
//! let req: RunRequest = serde_json::from_str(r#"{"waypoints":[[1.5,2],[-3,4.25]]}"#).unwrap();
//! assert_eq!(req.waypoints.len(), 2);
//! let text = waypoints_txt(&[[1.5, 2.0], [-3.0, 4.25]]);
//! let back = host_sim::config::parse_waypoints(&text).unwrap();
//! assert_eq!(back, vec![[1.5, 2.0], [-3.0, 4.25]]);
//! ```

mod job;
mod server;

pub use job::{JobState, RunRequest};

use crate::config::{ConfigError, Mode, SimConfig};
use std::fmt;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::PathBuf;

/// `host-sim pick` flags.
#[derive(clap::Args, Debug, Clone)]
pub struct PickArgs {
    /// TOML file with any run settings (as `run --config`); the flags
    /// below override it.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Output directory of the run.
    #[arg(long, value_name = "DIR", default_value = "out")]
    pub out: PathBuf,
    /// Seed of the map and of every random stream of the run [default: 1].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Landmarks on the generated map [default: 40].
    #[arg(long)]
    pub landmarks: Option<u32>,
    /// Half the side of the square map, metres [default: 50].
    #[arg(long, value_name = "M")]
    pub map_half: Option<f32>,
    /// The most steps of the run (the page can change it) [default: 600].
    #[arg(long)]
    pub steps: Option<u32>,
    /// Particles (the page can change it) [default: 1000].
    #[arg(long)]
    pub particles: Option<u32>,
    /// Port on 127.0.0.1 (0: an ephemeral port).
    #[arg(long, default_value_t = 0)]
    pub port: u16,
    /// Open the page in the default browser (`$BROWSER`, else `xdg-open`).
    #[arg(long)]
    pub open: bool,
}

/// Why `host-sim pick` could not serve.
#[derive(Debug)]
#[non_exhaustive]
pub enum PickError {
    /// The settings were refused.
    Config(ConfigError),
    /// The server could not listen on the port.
    Bind {
        /// The port asked for.
        port: u16,
        /// What the system said.
        source: std::io::Error,
    },
    /// Ctrl-C could not be hooked.
    Signal(ctrlc::Error),
}

impl fmt::Display for PickError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PickError::Config(e) => write!(f, "{e}"),
            PickError::Bind { port, source } => {
                write!(f, "cannot listen on 127.0.0.1:{port}: {source}")
            }
            PickError::Signal(e) => write!(f, "cannot handle Ctrl-C: {e}"),
        }
    }
}

impl std::error::Error for PickError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            PickError::Config(e) => Some(e),
            PickError::Bind { source, .. } => Some(source),
            PickError::Signal(e) => Some(e),
        }
    }
}

impl From<ConfigError> for PickError {
    fn from(e: ConfigError) -> Self {
        PickError::Config(e)
    }
}

impl PickArgs {
    /// The run's configuration before the page adds its waypoints (and,
    /// if it sets them, the steps and particles).
    pub fn base_config(&self) -> Result<SimConfig, ConfigError> {
        let mut cfg = match &self.config {
            Some(p) => SimConfig::from_file(p)?,
            None => SimConfig::default(),
        };
        cfg.mode = Mode::Chosen;
        macro_rules! set {
            ($($f:ident),*) => { $( if let Some(v) = self.$f { cfg.$f = v; } )* };
        }
        set!(seed, landmarks, map_half, steps, particles);
        // Valid but for the waypoints the page will bring.
        let mut probe = cfg.clone();
        probe.waypoints = vec![[0.0, 0.0]];
        probe.validate()?;
        Ok(cfg)
    }
}

/// `waypoints.txt`: one `x,y` per line in metres, readable by
/// `run chosen --waypoints FILE`.
pub fn waypoints_txt(waypoints: &[[f32; 2]]) -> String {
    let mut s = String::from(
        "# waypoints picked on the map (x,y in metres, in order);\n\
         # host-sim run chosen --waypoints waypoints.txt drives through them again\n",
    );
    for [x, y] in waypoints {
        let _ = writeln!(s, "{x},{y}");
    }
    s
}

/// Serves the pick page until Ctrl-C; returns the line to print at the end.
pub fn pick_main(args: &PickArgs) -> Result<String, PickError> {
    let base = args.base_config()?;
    let srv = server::PickServer::bind(args.port, base, args.out.clone())?;
    let url = srv.url();
    let stop = srv.stopper();
    ctrlc::set_handler(stop).map_err(PickError::Signal)?;
    {
        let mut out = std::io::stdout().lock();
        let _ = writeln!(
            out,
            "host-sim pick: serving {url} (map seed {}, {} landmarks, ±{} m; outputs into {}); Ctrl-C stops",
            srv.config().seed,
            srv.config().landmarks,
            srv.config().map_half,
            args.out.display()
        );
        let _ = out.flush();
    }
    if args.open {
        open_browser(&url);
    }
    let runs = srv.serve();
    Ok(format!("host-sim pick: stopped after {runs} run(s)"))
}

/// Opens `url` in `$BROWSER` or with `xdg-open`; says so when it cannot.
fn open_browser(url: &str) {
    let browser = std::env::var("BROWSER").unwrap_or_else(|_| "xdg-open".into());
    if let Err(e) = std::process::Command::new(&browser)
        .arg(url)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
    {
        eprintln!("host-sim pick: cannot open a browser with {browser} ({e}); open {url} yourself");
    }
}
