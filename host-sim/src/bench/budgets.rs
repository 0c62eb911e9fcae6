//! `budgets.toml`: the deterministic numbers CI holds (instruction counts,
//! code and RAM sizes), each with [`BUDGET_TOLERANCE`] of slack.

use super::qemu::QemuReport;
use std::collections::BTreeMap;
use std::fmt::{self, Write as _};
use std::io;
use std::path::{Path, PathBuf};

/// A budgets file that could not be read.
#[derive(Debug)]
#[non_exhaustive]
pub enum BudgetError {
    /// The file could not be read.
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: io::Error,
    },
    /// The file is not TOML.
    Parse {
        /// The file.
        path: PathBuf,
        /// Why.
        source: toml::de::Error,
    },
    /// A top-level key is not a section.
    NotATable {
        /// The file.
        path: PathBuf,
        /// The key.
        section: String,
    },
    /// An entry is not a number.
    NotANumber {
        /// The file.
        path: PathBuf,
        /// `section.name`.
        key: String,
    },
}

impl fmt::Display for BudgetError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BudgetError::Read { path, source } => write!(f, "reading {}: {source}", path.display()),
            BudgetError::Parse { path, source } => {
                write!(f, "parsing {}: {source}", path.display())
            }
            BudgetError::NotATable { path, section } => {
                write!(f, "{}: `{section}` is not a table", path.display())
            }
            BudgetError::NotANumber { path, key } => {
                write!(f, "{}: {key} is not a number", path.display())
            }
        }
    }
}

impl std::error::Error for BudgetError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            BudgetError::Read { source, .. } => Some(source),
            BudgetError::Parse { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// Numbers by section and name, as in `budgets.toml` (every one
/// "lower is better").
pub type Metrics = BTreeMap<String, BTreeMap<String, f64>>;

/// How much worse than its budget a number may be: 10%.
pub const BUDGET_TOLERANCE: f64 = 0.10;

/// Reads a budgets file (sections of `name = number`).
pub fn read_budgets(path: &Path) -> Result<Metrics, BudgetError> {
    let text = std::fs::read_to_string(path).map_err(|source| BudgetError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let table: toml::Table = text.parse().map_err(|source| BudgetError::Parse {
        path: path.to_path_buf(),
        source,
    })?;
    let mut out = Metrics::new();
    for (section, v) in table {
        let toml::Value::Table(t) = v else {
            return Err(BudgetError::NotATable {
                path: path.to_path_buf(),
                section,
            });
        };
        let entries = out.entry(section.clone()).or_default();
        for (name, v) in t {
            let n = match v {
                toml::Value::Integer(i) => i as f64,
                toml::Value::Float(f) => f,
                _ => {
                    return Err(BudgetError::NotANumber {
                        path: path.to_path_buf(),
                        key: format!("{section}.{name}"),
                    })
                }
            };
            entries.insert(name, n);
        }
    }
    Ok(out)
}

/// The text of a budgets file holding `metrics`, under `header` (comment
/// lines without the `# `).
pub fn format_budgets(header: &[&str], metrics: &Metrics) -> String {
    let mut s = String::new();
    for line in header {
        let _ = writeln!(s, "{}", format!("# {line}").trim_end());
    }
    for (section, entries) in metrics {
        let _ = writeln!(s, "\n[{section}]");
        for (name, v) in entries {
            if v.fract() == 0.0 && v.abs() < 1e15 {
                let _ = writeln!(s, "{name} = {v:.0}");
            } else {
                let _ = writeln!(s, "{name} = {v:.1}");
            }
        }
    }
    s
}

/// One number against its budget.
#[derive(Clone, Debug, PartialEq)]
pub struct BudgetRow {
    /// `section.name`.
    pub name: String,
    /// What was measured (`None`: not measured this time).
    pub measured: Option<f64>,
    /// The budget (`None`: none recorded).
    pub budget: Option<f64>,
}

impl BudgetRow {
    /// Whether this row fails the check: measured more than
    /// [`BUDGET_TOLERANCE`] over its budget, or measured with no budget.
    pub fn fails(&self) -> bool {
        match (self.measured, self.budget) {
            (Some(m), Some(b)) => m > b * (1.0 + BUDGET_TOLERANCE),
            (Some(_), None) => true,
            _ => false,
        }
    }

    /// A word for the row: `ok`, `OVER`, `better` (more than the tolerance
    /// under: worth re-recording), `no budget`, `not measured`.
    pub fn verdict(&self) -> &'static str {
        match (self.measured, self.budget) {
            (Some(m), Some(b)) if m > b * (1.0 + BUDGET_TOLERANCE) => "OVER",
            (Some(m), Some(b)) if m < b * (1.0 - BUDGET_TOLERANCE) => "better (re-record)",
            (Some(_), Some(_)) => "ok",
            (Some(_), None) => "NO BUDGET",
            (None, _) => "not measured",
        }
    }
}

/// Every measured and every budgeted number, side by side.
pub fn compare_budgets(measured: &Metrics, budgets: &Metrics) -> Vec<BudgetRow> {
    let mut names: BTreeMap<String, (Option<f64>, Option<f64>)> = BTreeMap::new();
    for (section, entries) in measured {
        for (name, v) in entries {
            names.entry(format!("{section}.{name}")).or_default().0 = Some(*v);
        }
    }
    for (section, entries) in budgets {
        for (name, v) in entries {
            names.entry(format!("{section}.{name}")).or_default().1 = Some(*v);
        }
    }
    names
        .into_iter()
        .map(|(name, (measured, budget))| BudgetRow {
            name,
            measured,
            budget,
        })
        .collect()
}

/// A table of the rows, for the test's output.
pub fn budget_table(rows: &[BudgetRow]) -> String {
    let width = rows.iter().map(|r| r.name.len()).max().unwrap_or(4).max(6);
    let mut s = format!(
        "{:<width$} {:>14} {:>14} {:>8}  verdict\n",
        "metric", "measured", "budget", "change"
    );
    let num = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |v| format!("{v:.1}"));
    for r in rows {
        let change = match (r.measured, r.budget) {
            (Some(m), Some(b)) if b != 0.0 => format!("{:+.1}%", (m / b - 1.0) * 100.0),
            _ => "-".into(),
        };
        let _ = writeln!(
            s,
            "{:<width$} {:>14} {:>14} {:>8}  {}",
            r.name,
            num(r.measured),
            num(r.budget),
            change,
            r.verdict()
        );
    }
    s
}

/// The deterministic numbers of one QEMU bench run, as budget metrics:
/// section `qemu_<math>`, one `instructions_per_particle_step_p<N>_d<D>`
/// a case (`…_class`, `…_class_c10` for colours only, with 10 % confusion), plus the M4F's `size_of` of the 1000-particle node.
pub fn qemu_metrics(report: &QemuReport, metrics: &mut Metrics) {
    qemu_metrics_in(report, &format!("qemu_{}", report.math.name()), metrics);
}

/// [`qemu_metrics`] into the named section (`qemu_m0_float` for the
/// Cortex-M0 board's soft-float build).
pub fn qemu_metrics_in(report: &QemuReport, section: &str, metrics: &mut Metrics) {
    let section = metrics.entry(section.to_string()).or_default();
    for c in &report.cases {
        let v = report.step_instructions_per_particle_step(c);
        section.insert(
            format!(
                "instructions_per_particle_step_p{}_d{}{}",
                c.particles,
                c.detections,
                c.metric_suffix()
            ),
            (v * 10.0).round() / 10.0,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn budgets_round_trip_and_compare() {
        let mut m = Metrics::new();
        m.entry("memory".into())
            .or_default()
            .insert("ram_bytes_per_particle".into(), 20.0);
        m.entry("qemu_libm".into())
            .or_default()
            .insert("instructions_per_particle_step_p1000_d40".into(), 10276.4);
        let text = format_budgets(&["header"], &m);
        let dir = std::env::temp_dir().join(format!("budgets-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("budgets.toml");
        std::fs::write(&path, &text).unwrap();
        let back = read_budgets(&path).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        assert_eq!(back, m);
        let mut worse = m.clone();
        worse
            .get_mut("memory")
            .unwrap()
            .insert("ram_bytes_per_particle".into(), 22.5);
        let rows = compare_budgets(&worse, &m);
        assert!(rows.iter().any(BudgetRow::fails));
        let mut ok = m.clone();
        ok.get_mut("memory")
            .unwrap()
            .insert("ram_bytes_per_particle".into(), 21.9);
        assert!(!compare_budgets(&ok, &m).iter().any(BudgetRow::fails));
        assert!(budget_table(&rows).contains("OVER"));
    }
}
