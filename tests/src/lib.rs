//! Helpers shared by the workspace integration tests in `tests/tests/`.

use host_sim::config::SimConfig;
use host_sim::output::Summary;
use host_sim::record::RunRecord;

/// Runs a configuration in-process and summarises it.
pub fn run_sil(cfg: &SimConfig) -> (RunRecord, Summary) {
    let rec = host_sim::sim::run(cfg, &mut |_, _| {}).expect("simulation runs");
    let summary = Summary::of(&rec, cfg, true);
    (rec, summary)
}
