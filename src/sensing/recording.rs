//! Calibration recordings: CSV with a header row
//! `pad,weight_kg,hole_x_m,hole_y_m,count_0,count_1,count_2` (columns in any
//! order), one row per sample; `weight_kg` 0 marks unloaded rows (their
//! hole columns are ignored). Counts may be integers (raw HX711 codes) or
//! decimals (pre-averaged). See docs/calibration.md.

use std::fmt::Write as _;

use super::Side;

/// Column names in their canonical order.
pub const COLUMNS: [&str; 7] = [
    "pad",
    "weight_kg",
    "hole_x_m",
    "hole_y_m",
    "count_0",
    "count_1",
    "count_2",
];

/// One sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// 1-based line number in the file (header is line 1).
    pub line: usize,
    pub pad: Side,
    pub weight_kg: f64,
    /// Hole position, m, pad frame (meaningless when `weight_kg` is 0).
    pub hole: [f64; 2],
    pub counts: [f64; 3],
}

/// Why a recording is unusable. Every variant names the line or column.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RecordingError {
    #[error("recording is empty (no header line)")]
    Empty,
    #[error("recording header: missing column {0:?}")]
    MissingColumn(&'static str),
    #[error("recording header: unknown column {0:?}")]
    UnknownColumn(String),
    #[error("recording header: column {0:?} appears twice")]
    DuplicateColumn(String),
    #[error("recording line {line}: expected {expected} fields, found {found}")]
    FieldCount {
        line: usize,
        expected: usize,
        found: usize,
    },
    #[error("recording line {line}, column {column}: {reason}")]
    Value {
        line: usize,
        column: &'static str,
        reason: String,
    },
    #[error("recording has no data rows")]
    NoRows,
}

/// Parse a recording.
pub fn parse(text: &str) -> Result<Vec<Sample>, RecordingError> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines.next().ok_or(RecordingError::Empty)?;
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let mut index = [usize::MAX; 7];
    for (k, n) in names.iter().enumerate() {
        let c = COLUMNS
            .iter()
            .position(|c| c == n)
            .ok_or_else(|| RecordingError::UnknownColumn(n.to_string()))?;
        if index[c] != usize::MAX {
            return Err(RecordingError::DuplicateColumn(n.to_string()));
        }
        index[c] = k;
    }
    for (c, &i) in index.iter().enumerate() {
        if i == usize::MAX {
            return Err(RecordingError::MissingColumn(COLUMNS[c]));
        }
    }
    let mut out = Vec::new();
    for (k, l) in lines {
        let line = k + 1;
        let f: Vec<&str> = l.split(',').map(str::trim).collect();
        if f.len() != names.len() {
            return Err(RecordingError::FieldCount {
                line,
                expected: names.len(),
                found: f.len(),
            });
        }
        let num = |c: usize| -> Result<f64, RecordingError> {
            let s = f[index[c]];
            let v: f64 = s.parse().map_err(|_| RecordingError::Value {
                line,
                column: COLUMNS[c],
                reason: format!("not a number: {s:?}"),
            })?;
            if !v.is_finite() {
                return Err(RecordingError::Value {
                    line,
                    column: COLUMNS[c],
                    reason: format!("not finite: {s:?}"),
                });
            }
            Ok(v)
        };
        let pad_s = f[index[0]];
        let pad = Side::from_name(pad_s).ok_or_else(|| RecordingError::Value {
            line,
            column: "pad",
            reason: format!("unknown pad {pad_s:?} (expected \"left\" or \"right\")"),
        })?;
        let weight_kg = num(1)?;
        if weight_kg < 0.0 {
            return Err(RecordingError::Value {
                line,
                column: "weight_kg",
                reason: format!("negative weight {weight_kg}"),
            });
        }
        out.push(Sample {
            line,
            pad,
            weight_kg,
            hole: [num(2)?, num(3)?],
            counts: [num(4)?, num(5)?, num(6)?],
        });
    }
    if out.is_empty() {
        return Err(RecordingError::NoRows);
    }
    Ok(out)
}

/// Write samples as CSV (canonical column order). Counts that are whole
/// numbers are written without a decimal point.
pub fn to_csv(samples: &[Sample]) -> String {
    let mut s = COLUMNS.join(",");
    s.push('\n');
    for x in samples {
        let _ = write!(
            s,
            "{},{},{},{}",
            x.pad.name(),
            x.weight_kg,
            x.hole[0],
            x.hole[1]
        );
        for c in x.counts {
            let _ = write!(s, ",{c}");
        }
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_any_column_order() {
        let text = "count_2,pad,weight_kg,hole_x_m,hole_y_m,count_0,count_1\n\
                    3,left,0.5,0.008,0,1,2.5\n";
        let s = parse(text).unwrap();
        assert_eq!(s[0].counts, [1.0, 2.5, 3.0]);
        assert_eq!(s[0].line, 2);
        let again = parse(&to_csv(&s)).unwrap();
        assert_eq!(again[0].counts, s[0].counts);
        assert_eq!(again[0].hole, s[0].hole);
    }
}
