//! Turns the MeCab binary naist-jdic of Open JTalk into a jpreprocess dictionary folder.

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::Path;

use jpreprocess_core::word_entry::WordEntry;
use jpreprocess_core::word_line::WordDetailsLine;
use jpreprocess_dictionary::dictionary::to_dict::JPreprocessDictionaryBuilder;

use crate::mecab::{self, BinaryDictionary};
use crate::{DataError, Progress, io_err};

/// The `metadata` object of `build.json` in the `jpreprocess-naist-jdic` 0.15.0 crate: the
/// layout of the CSV columns and the defaults jpreprocess expects of a naist-jdic.
pub(crate) const METADATA_JSON: &str = r#"{
  "name": "jpreprocess naist-jdic",
  "encoding": "UTF-8",
  "compress_algorithm": "deflate",
  "default_word_cost": -10000,
  "default_left_context_id": 1288,
  "default_right_context_id": 1288,
  "default_field_value": "*",
  "flexible_csv": false,
  "skip_invalid_cost_or_id": false,
  "normalize_details": false,
  "dictionary_schema": {
    "fields": [
      "surface", "left_context_id", "right_context_id", "cost",
      "major_pos", "middle_pos", "small_pos", "fine_pos",
      "conjugation_type", "conjugation_form", "base_form",
      "reading", "pronunciation", "accent_morasize", "chain_rule", "chain_flag"
    ]
  },
  "user_dictionary_schema": {
    "fields": ["surface", "reading", "pronunciation"]
  }
}"#;

/// The MeCab binary files a dictionary is converted from.
pub(crate) const BINARY_FILES: [&str; 4] = ["sys.dic", "matrix.bin", "char.bin", "unk.dic"];

/// Number of feature fields after the cost (POS x4, ctype, cform, base form, reading,
/// pronunciation, accent/mora count, chain rule, chain flag).
const FEATURE_FIELDS: usize = 12;

/// What the conversion did.
#[derive(Debug, Default)]
pub(crate) struct ConvertReport {
    /// Entries in sys.dic.
    pub(crate) entries: usize,
    /// Entries written to the CSV.
    pub(crate) written: usize,
    /// Entries left out, with the reason (jpreprocess cannot read them).
    pub(crate) skipped: Vec<String>,
    /// Entries whose accent chain rule lacked a '/' and was repaired.
    pub(crate) fixed_rules: usize,
    /// Chain rule parts dropped because jpreprocess cannot read them (it would skip them).
    pub(crate) dropped_rule_parts: usize,
    /// Conjugation types with the typo `カ往促音便` written as `カ行促音便` (what
    /// jpreprocess reads them as anyway, with a warning).
    pub(crate) fixed_ctypes: usize,
}

/// Inserts the '/' missing between two accent chain rules, as in
/// `形容詞%F2@-1動詞%F2@0` (-> `形容詞%F2@-1/動詞%F2@0`). Returns `None` if nothing changed.
///
/// A rule ends in a digit (`F2`, `P14`, `@-1`); a digit directly followed by anything
/// other than a digit, `@` or `/` is the place where a separator was lost.
pub(crate) fn fix_chain_rule(rule: &str) -> Option<String> {
    let mut out = String::with_capacity(rule.len() + 2);
    let mut changed = false;
    let mut prev_digit = false;
    for c in rule.chars() {
        if prev_digit && !c.is_ascii_digit() && c != '@' && c != '/' {
            out.push('/');
            changed = true;
        }
        out.push(c);
        prev_digit = c.is_ascii_digit();
    }
    changed.then_some(out)
}

/// Whether one '/'-separated part of a chain rule is one jpreprocess 0.15 reads:
/// `((名詞|形容詞|助詞|動詞)%)?([FC][1-5]|P1|P2|P6|P14)?(@[-0-9]+)?` (its pattern also
/// admits `特殊助動詞%`, but it then rejects that part of speech).
fn rule_part_is_readable(part: &str) -> bool {
    let mut s = part;
    if let Some((pos, rest)) = s.split_once('%') {
        if !["名詞", "形容詞", "助詞", "動詞"].contains(&pos) {
            return false;
        }
        s = rest;
    }
    let (accent, add) = match s.split_once('@') {
        Some((a, n)) => (a, Some(n)),
        None => (s, None),
    };
    let accent_ok = accent.is_empty()
        || ["P1", "P2", "P6", "P14"].contains(&accent)
        || (accent.len() == 2
            && accent.starts_with(['F', 'C'])
            && accent[1..].chars().all(|c| ('1'..='5').contains(&c)));
    let add_ok =
        add.is_none_or(|n| !n.is_empty() && n.chars().all(|c| c.is_ascii_digit() || c == '-'));
    accent_ok && add_ok
}

/// Drops the parts of a chain rule that jpreprocess cannot read (it would skip them too,
/// with a warning on stderr for every entry): rules for parts of speech it does not
/// distinguish (`助動詞%`, `特殊助動詞%`, `連体詞%`, `副詞%`) and stray values such as `-1`.
/// Returns the rule to write and how many parts were dropped.
pub(crate) fn readable_chain_rule(rule: &str) -> (String, usize) {
    if rule == "*" || rule.is_empty() {
        return (rule.to_string(), 0);
    }
    let parts: Vec<&str> = rule.split('/').collect();
    let kept: Vec<&str> = parts
        .iter()
        .copied()
        .filter(|p| rule_part_is_readable(p))
        .collect();
    let dropped = parts.len() - kept.len();
    if kept.is_empty() {
        ("*".to_string(), dropped)
    } else {
        (kept.join("/"), dropped)
    }
}

/// The details line exactly as jpreprocess-dictionary's CSV parser makes it from `fields`
/// (trimmed; empty or missing fields take the defaults).
fn details_line(fields: &[String]) -> WordDetailsLine {
    let d = WordDetailsLine::default();
    let get = |i: usize, default: &str| {
        fields
            .get(i)
            .map(|s| s.trim())
            .filter(|s| !s.is_empty())
            .unwrap_or(default)
            .to_string()
    };
    WordDetailsLine {
        pos: get(0, &d.pos),
        pos_group1: get(1, &d.pos_group1),
        pos_group2: get(2, &d.pos_group2),
        pos_group3: get(3, &d.pos_group3),
        ctype: get(4, &d.ctype),
        cform: get(5, &d.cform),
        orig: get(6, &d.orig),
        read: get(7, &d.read),
        pron: get(8, &d.pron),
        acc_morasize: get(9, &d.acc_morasize),
        chain_rule: get(10, &d.chain_rule),
        chain_flag: get(11, &d.chain_flag),
    }
}

/// Checks one entry the way the builder will encode it; `Err` gives the reason it cannot.
pub(crate) fn check_entry(fields: &[String]) -> Result<(), String> {
    if fields.len() > FEATURE_FIELDS {
        return Err(format!("{} feature fields", fields.len()));
    }
    WordEntry::try_from(details_line(fields))
        .map(|_| ())
        .map_err(|e| e.to_string())
}

fn read(dir: &Path, name: &str) -> Result<Vec<u8>, DataError> {
    let path = dir.join(name);
    fs::read(&path).map_err(|e| io_err(format!("reading {}", path.display()), e))
}

fn format_err(file: &str, e: impl std::fmt::Display) -> DataError {
    DataError::Format {
        file: file.to_string(),
        message: e.to_string(),
    }
}

/// Writes `naist-jdic.csv`, `matrix.def`, `char.def` and `unk.def` into `src_dir` from the
/// MeCab binary files in `bin_dir`.
pub(crate) fn convert(
    bin_dir: &Path,
    src_dir: &Path,
    progress: &dyn Progress,
) -> Result<ConvertReport, DataError> {
    fs::create_dir_all(src_dir)
        .map_err(|e| io_err(format!("creating {}", src_dir.display()), e))?;
    let mut report = ConvertReport::default();

    {
        let data = read(bin_dir, "sys.dic")?;
        let dict = BinaryDictionary::parse(&data).map_err(|e| format_err("sys.dic", e))?;
        report.entries = dict.token_count;
        let csv_path = src_dir.join("naist-jdic.csv");
        let file = File::create(&csv_path)
            .map_err(|e| io_err(format!("creating {}", csv_path.display()), e))?;
        let mut out = BufWriter::with_capacity(1 << 20, file);
        let mut line = String::new();
        let mut seen = 0usize;
        let mut io_error = None;
        progress.begin("Converting sys.dic to CSV", Some(dict.token_count as u64));
        let walked = dict.for_each_key(|key, value| {
            let surface = std::str::from_utf8(key)
                .map_err(|_| mecab::FormatError("surface is not UTF-8".into()))?;
            for token in dict.tokens_of(value)? {
                seen += 1;
                if seen.is_multiple_of(8192) {
                    progress.set_position(seen as u64);
                }
                let feature = dict.feature(&token)?;
                let mut fields = mecab::split_csv(feature);
                if let Some(ctype) = fields.get_mut(4)
                    && ctype.contains("カ往促音便")
                {
                    *ctype = ctype.replace("カ往促音便", "カ行促音便");
                    report.fixed_ctypes += 1;
                }
                if let Some(rule) = fields.get_mut(10) {
                    if let Some(fixed) = fix_chain_rule(rule) {
                        *rule = fixed;
                        report.fixed_rules += 1;
                    }
                    let (readable, dropped) = readable_chain_rule(rule);
                    *rule = readable;
                    report.dropped_rule_parts += dropped;
                }
                if let Err(reason) = check_entry(&fields) {
                    report
                        .skipped
                        .push(format!("{surface},{feature}\t{reason}"));
                    continue;
                }
                fields.resize(FEATURE_FIELDS, "*".to_string());
                line.clear();
                mecab::push_csv_field(&mut line, surface);
                line.push_str(&format!(
                    ",{},{},{}",
                    token.left_id, token.right_id, token.cost
                ));
                for f in &fields {
                    line.push(',');
                    mecab::push_csv_field(&mut line, f);
                }
                line.push('\n');
                if let Err(e) = out.write_all(line.as_bytes()) {
                    io_error.get_or_insert(e);
                }
                report.written += 1;
            }
            Ok(())
        });
        progress.end();
        walked.map_err(|e| format_err("sys.dic", e))?;
        if let Some(e) = io_error {
            return Err(io_err(format!("writing {}", csv_path.display()), e));
        }
        out.flush()
            .map_err(|e| io_err(format!("writing {}", csv_path.display()), e))?;
        if seen != dict.token_count {
            return Err(format_err(
                "sys.dic",
                format!(
                    "the trie reaches {seen} of the {} entries",
                    dict.token_count
                ),
            ));
        }
    }

    let matrix = read(bin_dir, "matrix.bin")?;
    let matrix_path = src_dir.join("matrix.def");
    let file = File::create(&matrix_path)
        .map_err(|e| io_err(format!("creating {}", matrix_path.display()), e))?;
    let mut out = BufWriter::with_capacity(1 << 20, file);
    mecab::write_matrix_def(&matrix, &mut out)
        .map_err(|e| match e {
            mecab::MatrixError::Format(f) => format_err("matrix.bin", f),
            mecab::MatrixError::Io(e) => io_err(format!("writing {}", matrix_path.display()), e),
        })
        .and_then(|()| {
            out.flush()
                .map_err(|e| io_err(format!("writing {}", matrix_path.display()), e))
        })?;

    let char_def = mecab::char_def_from_bin(&read(bin_dir, "char.bin")?)
        .map_err(|e| format_err("char.bin", e))?;
    write_text(&src_dir.join("char.def"), &char_def)?;
    let unk_def = mecab::unk_def_from_bin(&read(bin_dir, "unk.dic")?)
        .map_err(|e| format_err("unk.dic", e))?;
    write_text(&src_dir.join("unk.def"), &unk_def)?;
    Ok(report)
}

pub(crate) fn write_text(path: &Path, text: &str) -> Result<(), DataError> {
    fs::write(path, text).map_err(|e| io_err(format!("writing {}", path.display()), e))
}

/// Builds the jpreprocess dictionary folder `out_dir` from the source files in `src_dir`.
pub(crate) fn build(src_dir: &Path, out_dir: &Path) -> Result<(), DataError> {
    let metadata = serde_json::from_str(METADATA_JSON)
        .map_err(|e| DataError::Build(format!("dictionary metadata: {e}")))?;
    JPreprocessDictionaryBuilder::new(metadata)
        .build_dictionary(src_dir, out_dir)
        .map_err(|e| DataError::Build(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Quiet;
    use crate::mecab::tests::{make_char_bin, make_dic};

    fn strings(s: &str) -> Vec<String> {
        mecab::split_csv(s)
    }

    #[test]
    fn chain_rule_fix() {
        assert_eq!(
            fix_chain_rule("名詞%F2@1/形容詞%F2@-1動詞%F2@0").as_deref(),
            Some("名詞%F2@1/形容詞%F2@-1/動詞%F2@0")
        );
        assert_eq!(fix_chain_rule("動詞%F1/特殊助動詞%F2@0"), None);
        assert_eq!(fix_chain_rule("C1"), None);
        assert_eq!(fix_chain_rule("*"), None);
        assert_eq!(fix_chain_rule("名詞%F1/形容詞%P14"), None);
        assert_eq!(
            fix_chain_rule("動詞%F5名詞%F1").as_deref(),
            Some("動詞%F5/名詞%F1")
        );
    }

    #[test]
    fn unreadable_rule_parts_are_dropped() {
        assert_eq!(readable_chain_rule("*"), ("*".into(), 0));
        assert_eq!(readable_chain_rule("C3"), ("C3".into(), 0));
        assert_eq!(readable_chain_rule("-1"), ("*".into(), 1));
        assert_eq!(
            readable_chain_rule("名詞%F2@1/助動詞%F2@1/形容詞%F2@-1/動詞%P14"),
            ("名詞%F2@1/形容詞%F2@-1/動詞%P14".into(), 1)
        );
        assert_eq!(readable_chain_rule("動詞F4@0"), ("*".into(), 1));
        assert_eq!(
            readable_chain_rule("F0/C6/P3/助詞%F5"),
            ("助詞%F5".into(), 3)
        );
        // Exactly what jpreprocess keeps: compare with its own parser on a mixed rule.
        let rule = "名詞%F2@1/助動詞%F2@1/連体詞%F1/形容詞%F2@-1/-1/C1/P6@2/特殊助動詞%F2@0";
        let (kept, _) = readable_chain_rule(rule);
        let ours = jpreprocess_core::accent_rule::ChainRules::new(&kept);
        let theirs = jpreprocess_core::accent_rule::ChainRules::new(rule);
        assert_eq!(ours, theirs);
    }

    #[test]
    fn metadata_parses() {
        let m: lindera_dictionary::dictionary::metadata::Metadata =
            serde_json::from_str(METADATA_JSON).unwrap();
        assert_eq!(m.dictionary_schema.field_count(), 16);
        assert_eq!(m.default_left_context_id, 1288);
    }

    #[test]
    fn entry_check_matches_jpreprocess() {
        assert!(check_entry(&strings("名詞,一般,*,*,*,*,愛,アイ,アイ,1/2,C1")).is_ok());
        assert!(
            check_entry(&strings(
                "助動詞,*,*,*,文語・ナリ,未然形,なり,ナラ,ナラ,1/2,名詞%F2@1/形容詞%F2@-1/動詞%F2@0"
            ))
            .is_ok()
        );
        // Unknown part of speech, unreadable pronunciation, too many fields.
        assert!(check_entry(&strings("品詞,一般,*,*,*,*,x,エ,エ,1/1,*")).is_err());
        assert!(check_entry(&strings("名詞,一般,*,*,*,*,x,ア,&&,1/1,*")).is_err());
        assert!(check_entry(&strings("名詞,一般,*,*,*,*,x,ア,ア,1/1,*,*,*")).is_err());
    }

    /// Converts and builds a tiny hand-made dictionary, and tokenizes with it.
    #[test]
    fn converts_and_builds_a_small_dictionary() {
        let dir = tempfile::tempdir().unwrap();
        let bin = dir.path().join("bin");
        fs::create_dir_all(&bin).unwrap();
        let sys = make_dic(&[
            (
                "あい",
                vec![(1, 1, 100, "名詞,一般,*,*,*,*,愛,アイ,アイ,1/2,C1")],
            ),
            (
                "なら",
                vec![(
                    2,
                    2,
                    100,
                    "助動詞,*,*,*,文語・ナリ,未然形,なり,ナラ,ナラ,1/2,名詞%F2@1/形容詞%F2@-1動詞%F2@0",
                )],
            ),
            (
                "だめ",
                vec![(1, 1, 100, "名詞,一般,*,*,*,*,x,ダメ,&&,1/2,*")],
            ),
        ]);
        fs::write(bin.join("sys.dic"), sys).unwrap();
        // 3 x 3 matrix of zeros.
        let mut matrix = vec![3, 0, 3, 0];
        matrix.extend_from_slice(&[0u8; 18]);
        fs::write(bin.join("matrix.bin"), matrix).unwrap();
        fs::write(bin.join("char.bin"), make_char_bin()).unwrap();
        let unk = make_dic(&[
            ("DEFAULT", vec![(0, 0, 1000, "記号,一般,*,*,*,*,*")]),
            ("ALPHA", vec![(0, 0, 1000, "名詞,一般,*,*,*,*,*")]),
            ("KANJI", vec![(0, 0, 1000, "名詞,一般,*,*,*,*,*")]),
            ("NUM", vec![(0, 0, 1000, "名詞,数,*,*,*,*,*")]),
        ]);
        fs::write(bin.join("unk.dic"), unk).unwrap();

        let src = dir.path().join("src");
        let report = convert(&bin, &src, &Quiet).unwrap();
        assert_eq!(report.entries, 3);
        assert_eq!(report.written, 2);
        assert_eq!(report.fixed_rules, 1);
        assert_eq!(report.skipped.len(), 1);
        let csv = fs::read_to_string(src.join("naist-jdic.csv")).unwrap();
        assert_eq!(
            csv,
            "あい,1,1,100,名詞,一般,*,*,*,*,愛,アイ,アイ,1/2,C1,*\n\
             なら,2,2,100,助動詞,*,*,*,文語・ナリ,未然形,なり,ナラ,ナラ,1/2,名詞%F2@1/形容詞%F2@-1/動詞%F2@0,*\n"
        );

        let out = dir.path().join("out");
        build(&src, &out).unwrap();
        for f in [
            "metadata.json",
            "dict.da",
            "dict.words",
            "matrix.mtx",
            "char_def.bin",
            "unk.bin",
        ] {
            assert!(out.join(f).exists(), "{f} missing");
        }
    }
}
