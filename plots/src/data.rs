//! The CSV files of a run as named columns, and the `--t-range A:B` restriction of their rows.

use std::path::Path;

use anyhow::{Context, anyhow};

/// A CSV file as named columns.
pub struct Table {
    pub header: Vec<String>,
    pub columns: Vec<Vec<f64>>,
}

impl Table {
    pub fn read(path: &Path) -> anyhow::Result<Self> {
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(true)
            .from_path(path)
            .with_context(|| format!("reading {}", path.display()))?;
        let header: Vec<String> = reader
            .headers()
            .with_context(|| format!("reading {}", path.display()))?
            .iter()
            .map(str::to_string)
            .collect();
        let mut columns = vec![Vec::new(); header.len()];
        for (r, record) in reader.records().enumerate() {
            let record = record.with_context(|| format!("{}: row {}", path.display(), r + 2))?;
            for (c, field) in record.iter().enumerate() {
                let v: f64 = field.trim().parse().map_err(|e| {
                    anyhow!(
                        "{}:{}: column {}: {field:?} is not a number: {e}",
                        path.display(),
                        r + 2,
                        header.get(c).map_or("?", String::as_str)
                    )
                })?;
                columns[c].push(v);
            }
        }
        Ok(Self { header, columns })
    }

    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.header
            .iter()
            .position(|h| h == name)
            .map(|c| self.columns[c].as_slice())
    }

    pub fn t(&self) -> anyhow::Result<&[f64]> {
        self.column("t").ok_or_else(|| anyhow!("no `t` column"))
    }

    /// The rows with `t` in `range` (inclusive).
    pub fn restrict(&mut self, range: TRange) {
        let Some(tc) = self.header.iter().position(|h| h == "t") else {
            return;
        };
        let keep: Vec<bool> = self.columns[tc]
            .iter()
            .map(|&t| range.contains(t))
            .collect();
        for col in &mut self.columns {
            let mut k = keep.iter();
            col.retain(|_| *k.next().unwrap_or(&false));
        }
    }
}

/// `--t-range A:B`: either end may be left open (`A:`, `:B`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TRange {
    pub lo: Option<f64>,
    pub hi: Option<f64>,
}

impl TRange {
    pub fn contains(self, t: f64) -> bool {
        self.lo.is_none_or(|lo| t >= lo) && self.hi.is_none_or(|hi| t <= hi)
    }
}

/// Why a `--t-range` text is not a range; `text` is the whole option value.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TRangeError {
    #[error("expected A:B (seconds; either end may be empty, as in 10: or :20), got {text:?}")]
    NoColon { text: String },
    #[error("{which} end {end:?} of {text:?} is not a finite number of seconds")]
    NotSeconds {
        which: &'static str,
        end: String,
        text: String,
    },
    #[error("{text:?}: the start must be before the end")]
    Backwards { text: String },
}

impl std::str::FromStr for TRange {
    type Err = TRangeError;

    fn from_str(s: &str) -> Result<Self, TRangeError> {
        let Some((a, b)) = s.split_once(':') else {
            return Err(TRangeError::NoColon {
                text: s.to_string(),
            });
        };
        let end = |x: &str, which: &'static str| -> Result<Option<f64>, TRangeError> {
            let x = x.trim();
            if x.is_empty() {
                return Ok(None);
            }
            match x.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(Some(v)),
                _ => Err(TRangeError::NotSeconds {
                    which,
                    end: x.to_string(),
                    text: s.to_string(),
                }),
            }
        };
        let (lo, hi) = (end(a, "the start")?, end(b, "the end")?);
        if let (Some(lo), Some(hi)) = (lo, hi)
            && lo >= hi
        {
            return Err(TRangeError::Backwards {
                text: s.to_string(),
            });
        }
        Ok(Self { lo, hi })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn t_ranges_parse_with_open_ends_and_refuse_nonsense() {
        let r: TRange = "10:20.5".parse().unwrap();
        assert_eq!((r.lo, r.hi), (Some(10.0), Some(20.5)));
        assert!(r.contains(10.0) && r.contains(20.5) && !r.contains(20.6) && !r.contains(9.9));
        let open: TRange = ":3".parse().unwrap();
        assert_eq!((open.lo, open.hi), (None, Some(3.0)));
        let open: TRange = "3:".parse().unwrap();
        assert!(open.contains(1e9) && !open.contains(2.0));
        for bad in ["5", "2:1", "1:1", "a:2", "1:inf", "nan:"] {
            assert!(bad.parse::<TRange>().is_err(), "{bad} accepted");
        }
        let e = "2:1".parse::<TRange>().unwrap_err().to_string();
        assert!(e.contains("before the end"), "{e}");
    }

    #[test]
    fn restrict_keeps_the_rows_in_range_in_every_column() {
        let mut t = Table {
            header: vec!["t".into(), "a".into()],
            columns: vec![vec![0.0, 1.0, 2.0, 3.0], vec![10.0, 11.0, 12.0, 13.0]],
        };
        t.restrict("1:2".parse().unwrap());
        assert_eq!(t.columns, vec![vec![1.0, 2.0], vec![11.0, 12.0]]);
    }
}
