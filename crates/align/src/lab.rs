//! HTK label files (`.lab`): `start end symbol` per line, times in 100 ns units.

use std::path::{Path, PathBuf};

use crate::AlignError;

/// HTK time units per second (one unit is 100 ns).
pub const HTK_UNITS_PER_S: f64 = 1e7;

/// One label: a phoneme (or any symbol) and its time span.
#[derive(Debug, Clone, PartialEq)]
pub struct LabEntry {
    /// Start, seconds from the start of the audio.
    pub start_s: f64,
    /// End, seconds.
    pub end_s: f64,
    /// The symbol (`sil`, `a`, `k`, ... or a full-context label); no white space.
    pub symbol: String,
}

/// Reads an HTK label file: one `start end symbol` line per label, `start` and `end`
/// integers in 100 ns units (`0 3150000 sil` is 0 to 0.315 s). Blank lines are skipped;
/// columns after the third (HTK scores) are ignored.
///
/// # Errors
/// [`AlignError::NotFound`], [`AlignError::Io`]; [`AlignError::NoTimes`] for the 1-column
/// form (symbols only); [`AlignError::BadLine`] (1-based line number) for a line that is
/// neither; [`AlignError::NonMonotonic`] when a label ends before it starts or starts before
/// the previous one ends; [`AlignError::EmptyLab`] when there are no labels.
pub fn read_lab(path: impl AsRef<Path>) -> Result<Vec<LabEntry>, AlignError> {
    let path = path.as_ref();
    if !path.exists() && std::fs::symlink_metadata(path).is_err() {
        return Err(AlignError::NotFound {
            path: path.to_path_buf(),
        });
    }
    // regular files only, at most 16 MiB (a label file of hours of speech is a few MB)
    let text = omokage_files::input::read(path, omokage_files::Limit::SETTINGS)?;
    let text = String::from_utf8_lossy(&text);
    parse(&text, path)
}

/// Parses the text of an HTK label file (see [`read_lab`]); errors name an empty path.
pub fn parse_lab(text: &str) -> Result<Vec<LabEntry>, AlignError> {
    parse(text, Path::new(""))
}

fn parse(text: &str, path: &Path) -> Result<Vec<LabEntry>, AlignError> {
    let owned = || PathBuf::from(path);
    let mut out: Vec<LabEntry> = Vec::new();
    let mut symbols_only = 0usize;
    for (n, line) in text.lines().enumerate() {
        let line_no = n + 1;
        let fields: Vec<&str> = line.split_whitespace().collect();
        match fields.len() {
            0 => continue,
            1 => {
                symbols_only += 1;
                continue;
            }
            2 => {
                return Err(AlignError::BadLine {
                    path: owned(),
                    line: line_no,
                    reason: format!("expected `start end symbol`, found {line:?}"),
                });
            }
            _ => {}
        }
        let time = |s: &str, what: &str| -> Result<i64, AlignError> {
            s.parse::<i64>().map_err(|_| AlignError::BadLine {
                path: owned(),
                line: line_no,
                reason: format!("{what} time {s:?} is not an integer (100 ns units)"),
            })
        };
        let start = time(fields[0], "start")?;
        let end = time(fields[1], "end")?;
        if start < 0 {
            return Err(AlignError::BadLine {
                path: owned(),
                line: line_no,
                reason: format!("negative start time {start}"),
            });
        }
        if end < start {
            return Err(AlignError::NonMonotonic {
                path: owned(),
                line: line_no,
                reason: format!("ends ({end}) before it starts ({start})"),
            });
        }
        let start_s = start as f64 / HTK_UNITS_PER_S;
        let end_s = end as f64 / HTK_UNITS_PER_S;
        if let Some(prev) = out.last()
            && start_s < prev.end_s
        {
            return Err(AlignError::NonMonotonic {
                path: owned(),
                line: line_no,
                reason: format!(
                    "starts ({start}) before the previous label ends ({})",
                    (prev.end_s * HTK_UNITS_PER_S).round() as i64
                ),
            });
        }
        out.push(LabEntry {
            start_s,
            end_s,
            symbol: fields[2].to_string(),
        });
    }
    if out.is_empty() {
        return Err(if symbols_only > 0 {
            AlignError::NoTimes { path: owned() }
        } else {
            AlignError::EmptyLab { path: owned() }
        });
    }
    if symbols_only > 0 {
        // Some lines have times and some do not: point at the first one without.
        let line = text
            .lines()
            .position(|l| l.split_whitespace().count() == 1)
            .map_or(0, |p| p + 1);
        return Err(AlignError::BadLine {
            path: owned(),
            line,
            reason: "a symbol without times among timed labels".into(),
        });
    }
    Ok(out)
}

/// Formats labels as HTK label text (times rounded to 100 ns units).
///
/// # Errors
/// [`AlignError::BadLabel`] for a negative or non-finite time, an end before its start, a
/// start before the previous end, or an empty symbol or one containing white space.
pub fn format_lab(entries: &[LabEntry]) -> Result<String, AlignError> {
    let mut out = String::new();
    let mut prev_end = 0i64;
    for (index, e) in entries.iter().enumerate() {
        let bad = |reason: String| AlignError::BadLabel { index, reason };
        if !(e.start_s.is_finite() && e.end_s.is_finite()) || e.start_s < 0.0 {
            return Err(bad(format!(
                "times must be finite and non-negative ({} to {} s)",
                e.start_s, e.end_s
            )));
        }
        if e.symbol.is_empty() || e.symbol.chars().any(char::is_whitespace) {
            return Err(bad(format!(
                "symbol {:?} is empty or contains white space",
                e.symbol
            )));
        }
        let start = (e.start_s * HTK_UNITS_PER_S).round() as i64;
        let end = (e.end_s * HTK_UNITS_PER_S).round() as i64;
        if end < start {
            return Err(bad(format!(
                "ends ({} s) before it starts ({} s)",
                e.end_s, e.start_s
            )));
        }
        if index > 0 && start < prev_end {
            return Err(bad(format!(
                "starts ({} s) before the previous label ends",
                e.start_s
            )));
        }
        prev_end = end;
        out.push_str(&format!("{start} {end} {}\n", e.symbol));
    }
    Ok(out)
}

/// Writes labels as an HTK label file (see [`format_lab`]) through
/// [`omokage_files::write_bytes`]: an exclusive temporary in the same folder renamed into
/// place (a device or FIFO target is written through, never replaced).
///
/// # Errors
/// As [`format_lab`], and [`AlignError::File`] naming the path.
pub fn write_lab(path: impl AsRef<Path>, entries: &[LabEntry]) -> Result<(), AlignError> {
    let path = path.as_ref();
    let text = format_lab(entries)?;
    omokage_files::write_bytes(path, text.as_bytes())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_through_a_file() {
        let dir = std::env::temp_dir().join(format!("omokage-align-lab-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.lab");
        let entries = vec![
            LabEntry {
                start_s: 0.0,
                end_s: 0.315,
                symbol: "sil".into(),
            },
            LabEntry {
                start_s: 0.315,
                end_s: 0.4,
                symbol: "k".into(),
            },
            LabEntry {
                start_s: 0.4,
                end_s: 0.5125,
                symbol: "a".into(),
            },
        ];
        write_lab(&path, &entries).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(
            text,
            "0 3150000 sil\n3150000 4000000 k\n4000000 5125000 a\n"
        );
        let back = read_lab(&path).unwrap();
        assert_eq!(back.len(), 3);
        for (a, b) in back.iter().zip(&entries) {
            assert_eq!(a.symbol, b.symbol);
            assert!((a.start_s - b.start_s).abs() < 1e-9 && (a.end_s - b.end_s).abs() < 1e-9);
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn missing_file_is_not_found() {
        let err = read_lab("/nonexistent/omokage/x.lab").unwrap_err();
        assert!(matches!(err, AlignError::NotFound { .. }), "{err}");
        assert!(err.to_string().contains("no such file"));
    }

    #[test]
    fn symbols_only_has_no_times() {
        let err = parse_lab("sil\na\nsil\n").unwrap_err();
        assert!(matches!(err, AlignError::NoTimes { .. }), "{err}");
        assert!(err.to_string().contains("no times"));
    }

    #[test]
    fn bad_lines_are_numbered() {
        let err = parse_lab("0 100 sil\n100 x a\n").unwrap_err();
        assert!(matches!(err, AlignError::BadLine { line: 2, .. }), "{err}");
        let err = parse_lab("0 100 sil\n\n100 200\n").unwrap_err();
        assert!(matches!(err, AlignError::BadLine { line: 3, .. }), "{err}");
        let err = parse_lab("0 100 sil\na\n").unwrap_err();
        assert!(matches!(err, AlignError::BadLine { line: 2, .. }), "{err}");
        assert!(matches!(
            parse_lab("\n\n").unwrap_err(),
            AlignError::EmptyLab { .. }
        ));
    }

    #[test]
    fn non_monotonic_times_are_rejected() {
        let err = parse_lab("0 100 sil\n200 150 a\n").unwrap_err();
        assert!(
            matches!(err, AlignError::NonMonotonic { line: 2, .. }),
            "{err}"
        );
        let err = parse_lab("0 100 sil\n50 150 a\n").unwrap_err();
        assert!(
            matches!(err, AlignError::NonMonotonic { line: 2, .. }),
            "{err}"
        );
        // Gaps are allowed; extra columns (scores) are ignored.
        let ok = parse_lab("0 100 sil -12.5\n200 300 a\n").unwrap();
        assert_eq!(ok[1].start_s, 200.0 / HTK_UNITS_PER_S);
    }

    #[test]
    fn writing_rejects_bad_labels() {
        let e = |s: f64, t: f64, sym: &str| LabEntry {
            start_s: s,
            end_s: t,
            symbol: sym.into(),
        };
        assert!(format_lab(&[e(0.2, 0.1, "a")]).is_err());
        assert!(format_lab(&[e(0.0, f64::NAN, "a")]).is_err());
        assert!(format_lab(&[e(0.0, 0.1, "a b")]).is_err());
        assert!(format_lab(&[e(0.0, 0.2, "a"), e(0.1, 0.3, "b")]).is_err());
    }
}
