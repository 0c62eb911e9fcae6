//! List arguments: `--waypoints` and `--commands` as `"a,b;a,b"`, or a
//! file with one item a line and `#` comments.

use super::{ConfigError, ListError, ListKind};
use std::path::Path;

/// Parses `"x,y;x,y;..."` (or the same with one pair per line) into
/// waypoints.
pub fn parse_waypoints(text: &str) -> Result<Vec<[f32; 2]>, ListError> {
    parse_tuples::<2>(text, ListKind::Waypoints)
}

/// Parses `"v,w,t;..."` (or one triple per line) into command segments.
pub fn parse_commands(text: &str) -> Result<Vec<[f32; 3]>, ListError> {
    parse_tuples::<3>(text, ListKind::Commands)
}

/// Reads a list argument: if it names an existing file, its contents (one
/// tuple per line, `#` comments allowed), else the text itself. Text with
/// no comma cannot be a list (every tuple has one), so it is taken for a
/// file: a mistyped or missing file is named as such, not parsed as a
/// malformed waypoint.
pub fn list_argument(arg: &str) -> Result<String, ConfigError> {
    let p = Path::new(arg);
    if p.is_file() || !(arg.contains(',') || arg.trim().is_empty()) {
        std::fs::read_to_string(p).map_err(|source| ConfigError::ReadList {
            path: p.to_path_buf(),
            source,
        })
    } else {
        Ok(arg.to_string())
    }
}

fn parse_tuples<const K: usize>(text: &str, kind: ListKind) -> Result<Vec<[f32; K]>, ListError> {
    let mut out = Vec::new();
    let items = text
        .lines()
        .map(|l| l.split('#').next().unwrap_or(""))
        .flat_map(|l| l.split(';'))
        .map(str::trim)
        .filter(|s| !s.is_empty());
    for (i, item) in items.enumerate() {
        let fields: Vec<&str> = item.split(',').map(str::trim).collect();
        let index = i + 1;
        if fields.len() != K {
            return Err(ListError::Shape {
                kind,
                index,
                item: item.to_string(),
            });
        }
        let mut v = [0.0f32; K];
        for (slot, f) in v.iter_mut().zip(&fields) {
            *slot = f.parse::<f32>().map_err(|_| ListError::NotANumber {
                kind,
                index,
                item: item.to_string(),
                field: f.to_string(),
            })?;
            if !slot.is_finite() {
                return Err(ListError::NotFinite {
                    kind,
                    index,
                    item: item.to_string(),
                    field: f.to_string(),
                });
            }
        }
        out.push(v);
    }
    if out.is_empty() {
        return Err(ListError::Empty(kind));
    }
    Ok(out)
}
