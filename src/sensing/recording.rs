//! Calibration recordings: CSV with a header row
//! `pad,weight_kg,hole_x_m,hole_y_m,count_0,count_1,count_2` (columns in any
//! order), one row per sample; `weight_kg` 0 marks unloaded rows (their
//! hole columns are ignored). An optional `t_s` column gives each row's
//! time (s, any origin), which lets the fit follow drifting offsets. Counts
//! may be integers (raw HX711 codes) or decimals (pre-averaged). Lines
//! starting with `#` are comments; before the header row, comments of the
//! form `# pad.load_cells.circle_radius: 0.02` state the pad geometry the
//! recording was made with. See docs/calibration.md.

use std::fmt::Write as _;

use super::Side;
use crate::pad::PadGeometry;

/// Column names in their canonical order (all required by `calibrate`).
pub const COLUMNS: [&str; 7] = [
    "pad",
    "weight_kg",
    "hole_x_m",
    "hole_y_m",
    "count_0",
    "count_1",
    "count_2",
];

/// The optional time column.
pub const TIME_COLUMN: &str = "t_s";

/// Largest |count| accepted: the HX711's signed 24-bit range is
/// [−8 388 608, 8 388 607].
pub const COUNT_MIN: f64 = -8_388_608.0;
pub const COUNT_MAX: f64 = 8_388_607.0;
/// Largest calibration weight accepted, kg.
pub const MAX_WEIGHT_KG: f64 = 100.0;
/// Largest |hole coordinate| accepted, m.
pub const MAX_HOLE_M: f64 = 1.0;
/// Largest |t_s| accepted, s (about 30 years).
pub const MAX_TIME_S: f64 = 1e9;
/// Most data rows a recording may have.
pub const MAX_ROWS: usize = 5_000_000;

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
    /// Time of the sample, s (`t_s` column), if the recording has one.
    pub t_s: Option<f64>,
}

/// Pad geometry stated in a recording's header comments (each `None` when
/// not stated).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HeaderGeometry {
    /// `pad.radius`, m.
    pub radius: Option<f64>,
    /// `pad.load_cells.circle_radius`, m.
    pub circle_radius: Option<f64>,
    /// `pad.load_cells.first_angle_deg`, degrees.
    pub first_angle_deg: Option<f64>,
}

/// Header keys understood in `# key: value` comments.
pub const HEADER_KEYS: [&str; 3] = [
    "pad.radius",
    "pad.load_cells.circle_radius",
    "pad.load_cells.first_angle_deg",
];

impl HeaderGeometry {
    /// Whether anything is stated.
    pub fn is_empty(&self) -> bool {
        self.radius.is_none() && self.circle_radius.is_none() && self.first_angle_deg.is_none()
    }

    /// The stated values as (key, value) pairs, in [`HEADER_KEYS`] order.
    pub fn entries(&self) -> Vec<(&'static str, f64)> {
        [self.radius, self.circle_radius, self.first_angle_deg]
            .into_iter()
            .zip(HEADER_KEYS)
            .filter_map(|(v, k)| v.map(|v| (k, v)))
            .collect()
    }

    /// Everything a geometry says about the cells and the face.
    pub fn of(g: &PadGeometry) -> Self {
        Self {
            radius: Some(g.radius),
            circle_radius: Some(g.load_cells.circle_radius),
            first_angle_deg: Some(g.load_cells.first_angle_deg),
        }
    }
}

/// A parsed recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    pub samples: Vec<Sample>,
    /// Geometry stated in the header comments.
    pub header: HeaderGeometry,
    /// Whether the recording has a `t_s` column.
    pub has_time: bool,
    /// Whether it has the weight and hole columns (always, unless parsed
    /// with [`parse_counts`]).
    pub has_truth: bool,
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
    #[error("recording line {line}: {reason}")]
    Header { line: usize, reason: String },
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
    #[error("recording has more than {MAX_ROWS} data rows")]
    TooManyRows,
}

/// Parse a calibration recording (all of [`COLUMNS`] required).
pub fn parse(text: &str) -> Result<Vec<Sample>, RecordingError> {
    Ok(parse_recording(text)?.samples)
}

/// Parse a calibration recording with its header geometry and time column.
pub fn parse_recording(text: &str) -> Result<Recording, RecordingError> {
    parse_inner(text, true)
}

/// Parse a recording that may lack the weight and hole columns (as for
/// `calibrate apply`: then every row counts as loaded, weight and hole 0).
pub fn parse_counts(text: &str) -> Result<Recording, RecordingError> {
    parse_inner(text, false)
}

fn header_comment(
    line: usize,
    body: &str,
    header: &mut HeaderGeometry,
) -> Result<(), RecordingError> {
    let Some((k, v)) = body.split_once(':') else {
        return Ok(()); // a plain comment
    };
    let k = k.trim();
    let slot = match k {
        "pad.radius" => &mut header.radius,
        "pad.load_cells.circle_radius" => &mut header.circle_radius,
        "pad.load_cells.first_angle_deg" => &mut header.first_angle_deg,
        _ if k.starts_with("pad.") => {
            return Err(RecordingError::Header {
                line,
                reason: format!(
                    "unknown geometry key {k:?} (known: {})",
                    HEADER_KEYS.join(", ")
                ),
            });
        }
        _ => return Ok(()),
    };
    let v = v.trim();
    let x: f64 = v.parse().map_err(|_| RecordingError::Header {
        line,
        reason: format!("{k}: not a number: {v:?}"),
    })?;
    let ok = match k {
        "pad.load_cells.first_angle_deg" => x.is_finite() && x.abs() <= 360.0,
        _ => x.is_finite() && x > 0.0 && x <= 1.0,
    };
    if !ok {
        let range = if k.ends_with("_deg") {
            "[-360, 360] degrees"
        } else {
            "(0, 1] m"
        };
        return Err(RecordingError::Header {
            line,
            reason: format!("{k}: {v} is outside {range}"),
        });
    }
    if slot.is_some() {
        return Err(RecordingError::Header {
            line,
            reason: format!("{k} stated twice"),
        });
    }
    *slot = Some(x);
    Ok(())
}

fn parse_inner(text: &str, require_truth: bool) -> Result<Recording, RecordingError> {
    let mut header = HeaderGeometry::default();
    let mut lines = text.lines().enumerate();
    let names = header_row(&mut lines, &mut header)?;
    let cols = Columns::of(&names, require_truth)?;
    let mut out = Vec::new();
    for (k, l) in lines {
        let line = k + 1;
        let t = l.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        if out.len() >= MAX_ROWS {
            return Err(RecordingError::TooManyRows);
        }
        out.push(cols.sample(line, l, names.len())?);
    }
    if out.is_empty() {
        return Err(RecordingError::NoRows);
    }
    Ok(Recording {
        samples: out,
        header,
        has_time: cols.has_time,
        has_truth: cols.has_truth,
    })
}

/// Read up to the header row (blank lines skipped, `# key: value`
/// comments into `header`); its column names.
fn header_row<'a>(
    lines: &mut impl Iterator<Item = (usize, &'a str)>,
    header: &mut HeaderGeometry,
) -> Result<Vec<&'a str>, RecordingError> {
    loop {
        let (k, l) = lines.next().ok_or(RecordingError::Empty)?;
        let t = l.trim();
        if t.is_empty() {
            continue;
        }
        if let Some(body) = t.strip_prefix('#') {
            header_comment(k + 1, body, header)?;
            continue;
        }
        return Ok(t.split(',').map(str::trim).collect());
    }
}

/// Where each column is in a row.
struct Columns {
    /// index[0..7] = COLUMNS, index[7] = t_s (`usize::MAX`: absent).
    index: [usize; 8],
    has_truth: bool,
    has_time: bool,
}

impl Columns {
    /// The header row's columns: each known, none twice, all required
    /// ones present (the weight and hole columns all or none unless
    /// `require_truth`).
    fn of(names: &[&str], require_truth: bool) -> Result<Self, RecordingError> {
        let mut index = [usize::MAX; 8];
        for (k, n) in names.iter().enumerate() {
            let c = if *n == TIME_COLUMN {
                7
            } else {
                COLUMNS
                    .iter()
                    .position(|c| c == n)
                    .ok_or_else(|| RecordingError::UnknownColumn(n.to_string()))?
            };
            if index[c] != usize::MAX {
                return Err(RecordingError::DuplicateColumn(n.to_string()));
            }
            index[c] = k;
        }
        let has_truth = (1..4).all(|c| index[c] != usize::MAX);
        for (c, &i) in index[..7].iter().enumerate() {
            let optional = !require_truth && (1..4).contains(&c);
            if i == usize::MAX && !optional {
                return Err(RecordingError::MissingColumn(COLUMNS[c]));
            }
        }
        if !require_truth && !has_truth && (1..4).any(|c| index[c] != usize::MAX) {
            let c = (1..4).find(|&c| index[c] == usize::MAX).unwrap_or(1);
            return Err(RecordingError::MissingColumn(COLUMNS[c]));
        }
        Ok(Self {
            index,
            has_truth,
            has_time: index[7] != usize::MAX,
        })
    }

    /// One data row (`line` its 1-based number, `fields` the header's
    /// column count).
    fn sample(&self, line: usize, l: &str, fields: usize) -> Result<Sample, RecordingError> {
        let f: Vec<&str> = l.split(',').map(str::trim).collect();
        if f.len() != fields {
            return Err(RecordingError::FieldCount {
                line,
                expected: fields,
                found: f.len(),
            });
        }
        let row = Row {
            line,
            fields: f,
            index: &self.index,
        };
        let pad_s = row.text(0);
        let pad = Side::from_name(pad_s).ok_or_else(|| RecordingError::Value {
            line,
            column: "pad",
            reason: format!("unknown pad {pad_s:?} (expected \"left\" or \"right\")"),
        })?;
        let (weight_kg, hole) = if self.has_truth {
            row.truth()?
        } else {
            (0.0, [0.0, 0.0])
        };
        let cr = "the HX711 range [-8388608, 8388607] counts";
        let counts = [
            row.num(4, COUNT_MIN, COUNT_MAX, cr)?,
            row.num(5, COUNT_MIN, COUNT_MAX, cr)?,
            row.num(6, COUNT_MIN, COUNT_MAX, cr)?,
        ];
        let t_s = if self.has_time {
            Some(row.num(
                7,
                -MAX_TIME_S,
                MAX_TIME_S,
                "the allowed range [-1e9, 1e9] s",
            )?)
        } else {
            None
        };
        Ok(Sample {
            line,
            pad,
            weight_kg,
            hole,
            counts,
            t_s,
        })
    }
}

/// One data row's fields.
struct Row<'a> {
    line: usize,
    fields: Vec<&'a str>,
    index: &'a [usize; 8],
}

impl Row<'_> {
    /// Column `c`'s text (`c` as in [`Columns::index`]).
    fn text(&self, c: usize) -> &str {
        self.fields[self.index[c]]
    }

    /// Column `c` as a finite number in `[lo, hi]` (`what` names the range).
    fn num(&self, c: usize, lo: f64, hi: f64, what: &str) -> Result<f64, RecordingError> {
        let line = self.line;
        let column = if c == 7 { TIME_COLUMN } else { COLUMNS[c] };
        let s = self.text(c);
        let v: f64 = s.parse().map_err(|_| RecordingError::Value {
            line,
            column,
            reason: format!("not a number: {s:?}"),
        })?;
        if !v.is_finite() {
            return Err(RecordingError::Value {
                line,
                column,
                reason: format!("not finite: {s:?}"),
            });
        }
        if !(lo..=hi).contains(&v) {
            return Err(RecordingError::Value {
                line,
                column,
                reason: format!("{s} is outside {what}"),
            });
        }
        Ok(v)
    }

    /// The weight and hole columns.
    fn truth(&self) -> Result<(f64, [f64; 2]), RecordingError> {
        let s = self.text(1);
        if s.parse::<f64>().is_ok_and(|w| w < 0.0) {
            return Err(RecordingError::Value {
                line: self.line,
                column: "weight_kg",
                reason: format!("negative weight {s}"),
            });
        }
        let w = self.num(1, 0.0, MAX_WEIGHT_KG, "the allowed range [0, 100] kg")?;
        let hr = "the allowed range [-1, 1] m";
        Ok((
            w,
            [
                self.num(2, -MAX_HOLE_M, MAX_HOLE_M, hr)?,
                self.num(3, -MAX_HOLE_M, MAX_HOLE_M, hr)?,
            ],
        ))
    }
}

/// Write samples as CSV (canonical column order). Counts that are whole
/// numbers are written without a decimal point.
pub fn to_csv(samples: &[Sample]) -> String {
    to_csv_with(samples, &HeaderGeometry::default())
}

/// Same with header geometry comments; a `t_s` column (first) is written
/// when any sample has a time.
pub fn to_csv_with(samples: &[Sample], header: &HeaderGeometry) -> String {
    let mut s = String::new();
    for (k, v) in header.entries() {
        let _ = writeln!(s, "# {k}: {v}");
    }
    let timed = samples.iter().any(|x| x.t_s.is_some());
    if timed {
        s.push_str(TIME_COLUMN);
        s.push(',');
    }
    s.push_str(&COLUMNS.join(","));
    s.push('\n');
    for x in samples {
        if timed {
            let _ = write!(s, "{},", x.t_s.unwrap_or(0.0));
        }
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
        assert_eq!(s[0].t_s, None);
        let again = parse(&to_csv(&s)).unwrap();
        assert_eq!(again[0].counts, s[0].counts);
        assert_eq!(again[0].hole, s[0].hole);
    }

    #[test]
    fn time_column_and_header_geometry_round_trip() {
        let text = "# a comment\n# pad.load_cells.circle_radius: 0.02\n\
                    pad,weight_kg,hole_x_m,hole_y_m,count_0,count_1,count_2,t_s\n\
                    left,0,0,0,1,2,3,0.5\n# between rows\nleft,0.2,0,0,4,5,6,1.25\n";
        let r = parse_recording(text).unwrap();
        assert!(r.has_time);
        assert_eq!(r.header.circle_radius, Some(0.02));
        assert_eq!(r.header.radius, None);
        assert_eq!(r.samples[1].t_s, Some(1.25));
        assert_eq!(r.samples[1].line, 6);
        let again = parse_recording(&to_csv_with(&r.samples, &r.header)).unwrap();
        assert_eq!(again.samples[1].t_s, Some(1.25));
        assert_eq!(again.header, r.header);
    }

    #[test]
    fn out_of_range_values_name_line_and_column() {
        let h = "pad,weight_kg,hole_x_m,hole_y_m,count_0,count_1,count_2\n";
        let e = parse(&format!("{h}left,0.2,0,0,1,1e308,3\n")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "recording line 2, column count_1: 1e308 is outside the HX711 range \
             [-8388608, 8388607] counts"
        );
        let e = parse(&format!("{h}left,1e9,0,0,1,1,3\n")).unwrap_err();
        assert!(e.to_string().contains("column weight_kg"), "{e}");
        let e = parse(&format!("# pad.load_cells.circle_radius: 1e308\n{h}")).unwrap_err();
        assert!(e.to_string().contains("line 1") && e.to_string().contains("(0, 1] m"));
    }
}
