//! `sweep.csv`: one row per grid point, written as points complete and read back by
//! `--resume` (docs/sweep.md).

use super::{Grid, Row};
use anyhow::{bail, Context, Result};
use std::path::Path;

/// The CSV columns after the grid's keys.
pub const CSV_COLUMNS: [&str; 14] = [
    "method",
    "rmse",
    "relative_rmse",
    "psnr_db",
    "relative_rmse_clamped",
    "relative_rmse_4x4_clamped",
    "rays",
    "photons_examined",
    "photon_map_bytes_read",
    "fg_gathers",
    "time_s",
    "pareto",
    "label",
    "index",
];

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The header of `sweep.csv`'s columns.
pub(super) fn csv_header(grid: &Grid) -> Vec<String> {
    let mut head = vec!["index".to_string()];
    head.extend(grid.axes.iter().map(|a| a.key.clone()));
    head.extend(
        CSV_COLUMNS
            .iter()
            .filter(|c| **c != "index")
            .map(|c| c.to_string()),
    );
    head
}

/// One CSV line (with its newline).
pub(super) fn csv_line(fields: &[String]) -> String {
    let mut l = fields
        .iter()
        .map(|x| csv_field(x))
        .collect::<Vec<_>>()
        .join(",");
    l.push('\n');
    l
}

/// Split one CSV line written by [`csv_line`] into its fields.
fn csv_split(line: &str) -> Option<Vec<String>> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut chars = line.chars().peekable();
    let mut quoted = false;
    while let Some(c) = chars.next() {
        match (quoted, c) {
            (false, ',') => out.push(std::mem::take(&mut cur)),
            (false, '"') if cur.is_empty() => quoted = true,
            (true, '"') if chars.peek() == Some(&'"') => {
                chars.next();
                cur.push('"');
            }
            (true, '"') => quoted = false,
            (_, c) => cur.push(c),
        }
    }
    if quoted {
        return None;
    }
    out.push(cur);
    Some(out)
}

/// The fields of one row (pareto left empty while the sweep runs: it needs every row).
pub(super) fn row_fields(r: &Row, with_pareto: bool) -> Vec<String> {
    let mut f = vec![r.index.to_string()];
    f.extend(r.values.iter().cloned());
    f.extend([
        r.method.clone(),
        format!("{:.6e}", r.rmse),
        format!("{:.6e}", r.relative_rmse),
        format!("{:.4}", r.psnr_db),
        format!("{:.6e}", r.relative_rmse_clamped),
        format!("{:.6e}", r.relative_rmse_4x4_clamped),
        r.rays.to_string(),
        r.photons_examined.to_string(),
        r.photon_map_bytes_read.to_string(),
        r.fg_gathers.to_string(),
        format!("{:.4}", r.time_s),
        if with_pareto {
            r.pareto.to_string()
        } else {
            String::new()
        },
        r.label.clone(),
    ]);
    f
}

/// The rows of an interrupted sweep's `sweep.csv` for `--resume`: the header must be this
/// grid's, and each row's index and label a point of it.
pub fn read_rows(path: &Path, grid: &Grid) -> Result<Vec<Row>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    let head = csv_header(grid);
    let got = lines.next().and_then(csv_split).unwrap_or_default();
    if got != head {
        bail!(
            "{}: its columns are not this grid's ({}), so --resume cannot use its rows",
            path.display(),
            head.join(",")
        );
    }
    let points = grid.points();
    let nk = grid.axes.len();
    let mut rows = Vec::new();
    for (n, l) in lines.enumerate() {
        let at = n + 2;
        let bad = |what: &str| anyhow::anyhow!("{}:{at}: {what}", path.display());
        let f = csv_split(l).ok_or_else(|| bad("unterminated quote"))?;
        if f.len() != head.len() {
            bail!(bad(&format!(
                "{} fields, the header has {}",
                f.len(),
                head.len()
            )));
        }
        let num = |i: usize| -> Result<f64> {
            f[i].parse::<f64>()
                .map_err(|_| bad(&format!("column {} is not a number", head[i])))
        };
        let int = |i: usize| -> Result<u64> {
            f[i].parse::<u64>()
                .map_err(|_| bad(&format!("column {} is not an integer", head[i])))
        };
        let index = int(0)? as usize;
        let c = 1 + nk;
        let label = f[c + 12].clone();
        match points.get(index) {
            Some(p) if p.label() == label => {}
            _ => bail!(bad(&format!(
                "row {index} `{label}` is not a point of this grid"
            ))),
        }
        if rows.iter().any(|r: &Row| r.index == index) {
            bail!(bad(&format!("row {index} appears twice")));
        }
        rows.push(Row {
            index,
            label,
            method: f[c].clone(),
            values: f[1..c].to_vec(),
            rmse: num(c + 1)?,
            relative_rmse: num(c + 2)?,
            psnr_db: num(c + 3)?,
            relative_rmse_clamped: num(c + 4)?,
            relative_rmse_4x4_clamped: num(c + 5)?,
            rays: int(c + 6)?,
            photons_examined: int(c + 7)?,
            photon_map_bytes_read: int(c + 8)?,
            fg_gathers: int(c + 9)?,
            time_s: num(c + 10)?,
            pareto: false,
        });
    }
    Ok(rows)
}

/// `sweep.csv`: a header (`index`, the grid's keys, then [`CSV_COLUMNS`] but `index`) and one
/// row per point (docs/sweep.md).
pub fn csv(grid: &Grid, rows: &[Row]) -> String {
    let mut out = csv_line(&csv_header(grid));
    for r in rows {
        out.push_str(&csv_line(&row_fields(r, true)));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_quotes_fields_with_commas() {
        assert_eq!(csv_field("a,b"), "\"a,b\"");
        assert_eq!(csv_field("say \"x\""), "\"say \"\"x\"\"\"");
        assert_eq!(csv_field("plain"), "plain");
    }
}
