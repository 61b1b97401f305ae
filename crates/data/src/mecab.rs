//! Reads MeCab *binary* dictionaries back into their source (text) form.
//!
//! Only the standard library is used. The formats, as written by `mecab-dict-index`
//! (all integers little-endian):
//!
//! * `sys.dic` / `unk.dic`: a 72-byte header (ten `u32`: magic, version, type, number of
//!   tokens, left and right context sizes, byte sizes of the double array, of the token
//!   table and of the feature area, a padding word; then a 32-byte NUL-padded charset
//!   name), followed by the double array (8-byte units: `i32` base, `u32` check), the
//!   token table (16-byte tokens: `u16` left id, `u16` right id, `u16` POS id, `i16` cost,
//!   `u32` feature offset, `u32` compound) and the NUL-terminated feature strings.
//!   The double array maps each surface to a value `(first token << 8) | token count`.
//! * `matrix.bin`: `u16` left size, `u16` right size, then `i16` costs, the cost of
//!   (left, right) at index `left + left_size * right`.
//! * `char.bin`: `u32` number of categories, their 32-byte NUL-padded names, then one
//!   `u32` per UCS-2 code point 0..0xFFFF (bits 0-17: category set, 18-25: default
//!   category, 26-29: length, 30: group, 31: invoke).

use std::fmt::Write as _;
use std::io::{self, Write};

/// A malformed or unsupported MeCab binary file.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub(crate) struct FormatError(pub(crate) String);

fn bad(msg: impl Into<String>) -> FormatError {
    FormatError(msg.into())
}

const MAGIC_XOR: u32 = 0xef71_8f77;
const HEADER_LEN: usize = 72;
const TOKEN_LEN: usize = 16;
/// Longest surface accepted while walking the trie (guards against malformed input).
const MAX_KEY_LEN: usize = 4096;

fn u16_at(data: &[u8], off: usize) -> u16 {
    u16::from_le_bytes([data[off], data[off + 1]])
}

fn u32_at(data: &[u8], off: usize) -> u32 {
    u32::from_le_bytes([data[off], data[off + 1], data[off + 2], data[off + 3]])
}

/// One token (dictionary entry) of a binary dictionary.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Token {
    pub(crate) left_id: u16,
    pub(crate) right_id: u16,
    pub(crate) cost: i16,
    feature: u32,
}

/// A parsed `sys.dic` or `unk.dic`, borrowing the file's bytes.
pub(crate) struct BinaryDictionary<'a> {
    /// Number of tokens stated in the header.
    pub(crate) token_count: usize,
    da: &'a [u8],
    tokens: &'a [u8],
    features: &'a [u8],
}

impl<'a> BinaryDictionary<'a> {
    /// Checks the header and splits the file into its parts.
    pub(crate) fn parse(data: &'a [u8]) -> Result<Self, FormatError> {
        if data.len() < HEADER_LEN {
            return Err(bad("file too short for a MeCab dictionary header"));
        }
        let magic = u32_at(data, 0);
        if (magic ^ MAGIC_XOR) as usize != data.len() {
            return Err(bad(
                "not a MeCab binary dictionary (bad magic or truncated file)",
            ));
        }
        let version = u32_at(data, 4);
        if version != 102 {
            return Err(bad(format!(
                "unsupported MeCab dictionary version {version}"
            )));
        }
        let token_count = u32_at(data, 12) as usize;
        let dsize = u32_at(data, 24) as usize;
        let tsize = u32_at(data, 28) as usize;
        let fsize = u32_at(data, 32) as usize;
        let charset: String = data[40..72]
            .iter()
            .take_while(|&&b| b != 0)
            .map(|&b| b as char)
            .collect();
        if !charset.eq_ignore_ascii_case("utf-8") && !charset.eq_ignore_ascii_case("utf8") {
            return Err(bad(format!("unsupported dictionary charset {charset:?}")));
        }
        let total = HEADER_LEN
            .checked_add(dsize)
            .and_then(|n| n.checked_add(tsize))
            .and_then(|n| n.checked_add(fsize));
        if total != Some(data.len()) || !dsize.is_multiple_of(8) || tsize != token_count * TOKEN_LEN
        {
            return Err(bad("inconsistent section sizes in the dictionary header"));
        }
        let da = &data[HEADER_LEN..HEADER_LEN + dsize];
        let tokens = &data[HEADER_LEN + dsize..HEADER_LEN + dsize + tsize];
        let features = &data[HEADER_LEN + dsize + tsize..];
        Ok(Self {
            token_count,
            da,
            tokens,
            features,
        })
    }

    fn units(&self) -> usize {
        self.da.len() / 8
    }

    fn base(&self, p: usize) -> i32 {
        u32_at(self.da, p * 8) as i32
    }

    fn check(&self, p: usize) -> u32 {
        u32_at(self.da, p * 8 + 4)
    }

    /// The value stored for the key ending at the node whose base is `b`, if any.
    fn terminal(&self, b: i64) -> Option<u32> {
        let p = usize::try_from(b).ok()?;
        if p < self.units() && i64::from(self.check(p)) == b {
            let v = self.base(p);
            if v < 0 {
                return Some((-(i64::from(v)) - 1) as u32);
            }
        }
        None
    }

    /// Walks the double-array trie and calls `f(surface, value)` for every key, in byte order.
    pub(crate) fn for_each_key(
        &self,
        mut f: impl FnMut(&[u8], u32) -> Result<(), FormatError>,
    ) -> Result<(), FormatError> {
        if self.units() == 0 {
            return Ok(());
        }
        let mut key: Vec<u8> = Vec::new();
        // (base of the node, next child byte to try)
        let mut stack: Vec<(i64, u16)> = vec![(i64::from(self.base(0)), 0)];
        if let Some(v) = self.terminal(stack[0].0) {
            f(&key, v)?;
        }
        while let Some(top) = stack.last_mut() {
            let b = top.0;
            let mut found = None;
            while top.1 < 256 {
                let c = top.1;
                top.1 += 1;
                let p = b + i64::from(c) + 1;
                if p < 0 || p as usize >= self.units() {
                    if p >= 0 {
                        top.1 = 256; // past the end of the array: no further children
                    }
                    continue;
                }
                if i64::from(self.check(p as usize)) == b {
                    found = Some((c as u8, i64::from(self.base(p as usize))));
                    break;
                }
            }
            match found {
                Some((c, child)) => {
                    if child < 0 {
                        return Err(bad("malformed double array (negative inner base)"));
                    }
                    key.push(c);
                    if key.len() > MAX_KEY_LEN {
                        return Err(bad("malformed double array (key too long)"));
                    }
                    stack.push((child, 0));
                    if let Some(v) = self.terminal(child) {
                        f(&key, v)?;
                    }
                }
                None => {
                    stack.pop();
                    key.pop();
                }
            }
        }
        Ok(())
    }

    /// The tokens of a trie value (a contiguous run in the token table).
    pub(crate) fn tokens_of(&self, value: u32) -> Result<Vec<Token>, FormatError> {
        let first = (value >> 8) as usize;
        let count = (value & 0xff) as usize;
        if first + count > self.token_count {
            return Err(bad("trie value points outside the token table"));
        }
        Ok((first..first + count).map(|i| self.token(i)).collect())
    }

    fn token(&self, i: usize) -> Token {
        let t = &self.tokens[i * TOKEN_LEN..(i + 1) * TOKEN_LEN];
        Token {
            left_id: u16_at(t, 0),
            right_id: u16_at(t, 2),
            cost: u16_at(t, 6) as i16,
            feature: u32_at(t, 8),
        }
    }

    /// The feature string (comma-separated fields after the cost) of a token.
    pub(crate) fn feature(&self, token: &Token) -> Result<&'a str, FormatError> {
        let start = token.feature as usize;
        let rest = self
            .features
            .get(start..)
            .ok_or_else(|| bad("feature offset outside the feature area"))?;
        let len = rest
            .iter()
            .position(|&b| b == 0)
            .ok_or_else(|| bad("unterminated feature string"))?;
        std::str::from_utf8(&rest[..len]).map_err(|_| bad("feature string is not UTF-8"))
    }
}

/// Splits one CSV line into fields (double quotes protect commas; `""` is a quote).
pub(crate) fn split_csv(line: &str) -> Vec<String> {
    let mut fields = Vec::new();
    let mut cur = String::new();
    let mut chars = line.chars().peekable();
    let mut quoted = false;
    while let Some(c) = chars.next() {
        match c {
            '"' if quoted && chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            '"' if quoted => quoted = false,
            '"' if cur.is_empty() => quoted = true,
            ',' if !quoted => fields.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    fields.push(cur);
    fields
}

/// Appends `field` to `out` as a CSV field, quoting it when needed.
pub(crate) fn push_csv_field(out: &mut String, field: &str) {
    if field.contains([',', '"', '\n', '\r']) {
        out.push('"');
        out.push_str(&field.replace('"', "\"\""));
        out.push('"');
    } else {
        out.push_str(field);
    }
}

/// Converts `matrix.bin` to the text of `matrix.def`.
pub(crate) fn write_matrix_def(data: &[u8], out: &mut impl Write) -> Result<(), MatrixError> {
    if data.len() < 4 {
        return Err(MatrixError::Format(bad("matrix.bin too short")));
    }
    let lsize = usize::from(u16_at(data, 0));
    let rsize = usize::from(u16_at(data, 2));
    if data.len() != 4 + 2 * lsize * rsize {
        return Err(MatrixError::Format(bad(
            "matrix.bin size does not match its dimensions",
        )));
    }
    writeln!(out, "{lsize} {rsize}")?;
    let mut line = String::with_capacity(32);
    for l in 0..lsize {
        for r in 0..rsize {
            let cost = u16_at(data, 4 + 2 * (l + lsize * r)) as i16;
            line.clear();
            let _ = writeln!(line, "{l} {r} {cost}");
            out.write_all(line.as_bytes())?;
        }
    }
    Ok(())
}

/// Failure while converting `matrix.bin`.
#[derive(Debug, thiserror::Error)]
pub(crate) enum MatrixError {
    #[error(transparent)]
    Format(#[from] FormatError),
    #[error(transparent)]
    Io(#[from] io::Error),
}

/// Per-category settings of `char.def`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct CategoryDef {
    invoke: u32,
    group: u32,
    length: u32,
}

/// Converts `char.bin` to the text of `char.def`.
///
/// Each code point gets exactly the category list MeCab assigned it (the default category
/// first), written as non-overlapping ranges; code points left at `DEFAULT` are omitted.
pub(crate) fn char_def_from_bin(data: &[u8]) -> Result<String, FormatError> {
    if data.len() < 4 {
        return Err(bad("char.bin too short"));
    }
    let n = u32_at(data, 0) as usize;
    const CODES: usize = 0xffff;
    if n == 0 || n > 18 || data.len() != 4 + 32 * n + 4 * CODES {
        return Err(bad("char.bin size does not match its category count"));
    }
    let mut names = Vec::with_capacity(n);
    for i in 0..n {
        let raw = &data[4 + 32 * i..4 + 32 * (i + 1)];
        let end = raw.iter().position(|&b| b == 0).unwrap_or(raw.len());
        let name = std::str::from_utf8(&raw[..end])
            .map_err(|_| bad("category name is not UTF-8"))?
            .to_string();
        if name.is_empty() || name.contains(char::is_whitespace) {
            return Err(bad(format!("invalid category name {name:?}")));
        }
        names.push(name);
    }
    let default_id = names
        .iter()
        .position(|s| s == "DEFAULT")
        .ok_or_else(|| bad("char.bin has no DEFAULT category"))?;
    let info_base = 4 + 32 * n;
    let info = |cp: usize| u32_at(data, info_base + 4 * cp);

    let mut defs: Vec<Option<CategoryDef>> = vec![None; n];
    for cp in 0..CODES {
        let v = info(cp);
        let mask = v & 0x3ffff;
        let default = ((v >> 18) & 0xff) as usize;
        if default >= n || mask & (1 << default) == 0 || mask >> n != 0 {
            return Err(bad(format!("invalid character info at U+{cp:04X}")));
        }
        let def = CategoryDef {
            invoke: v >> 31,
            group: (v >> 30) & 1,
            length: (v >> 26) & 0xf,
        };
        match defs[default] {
            None => defs[default] = Some(def),
            Some(d) if d != def => {
                return Err(bad(format!(
                    "category {} has inconsistent settings",
                    names[default]
                )));
            }
            Some(_) => {}
        }
    }

    let mut out = String::new();
    for (name, def) in names.iter().zip(&defs) {
        // A category that is never the default one of any character has no recorded
        // settings; MeCab never reads them, so any value is faithful.
        let d = def.unwrap_or(CategoryDef {
            invoke: 0,
            group: 0,
            length: 0,
        });
        let _ = writeln!(out, "{name} {} {} {}", d.invoke, d.group, d.length);
    }
    out.push('\n');

    let key = |cp: usize| {
        let v = info(cp);
        (v & 0x3ffff, ((v >> 18) & 0xff) as usize)
    };
    let default_key = (1u32 << default_id, default_id);
    let is_surrogate = |cp: usize| (0xd800..=0xdfff).contains(&cp);
    let mut cp = 0;
    while cp < CODES {
        let k = key(cp);
        if k == default_key || is_surrogate(cp) {
            cp += 1;
            continue;
        }
        let start = cp;
        while cp + 1 < CODES && !is_surrogate(cp + 1) && key(cp + 1) == k {
            cp += 1;
        }
        let (mask, default) = k;
        if start == cp {
            let _ = write!(out, "0x{start:04X} {}", names[default]);
        } else {
            let _ = write!(out, "0x{start:04X}..0x{cp:04X} {}", names[default]);
        }
        for (i, name) in names.iter().enumerate() {
            if i != default && mask & (1 << i) != 0 {
                let _ = write!(out, " {name}");
            }
        }
        out.push('\n');
        cp += 1;
    }
    Ok(out)
}

/// Converts `unk.dic` to the text of `unk.def` (`CATEGORY,left,right,cost,features`).
pub(crate) fn unk_def_from_bin(data: &[u8]) -> Result<String, FormatError> {
    let dict = BinaryDictionary::parse(data)?;
    let mut rows: Vec<(u32, String)> = Vec::new();
    dict.for_each_key(|key, value| {
        let category =
            std::str::from_utf8(key).map_err(|_| bad("unknown-word category is not UTF-8"))?;
        for (i, t) in dict.tokens_of(value)?.iter().enumerate() {
            let feature = dict.feature(t)?;
            let line = format!(
                "{category},{},{},{},{feature}\n",
                t.left_id, t.right_id, t.cost
            );
            rows.push(((value >> 8) + i as u32, line));
        }
        Ok(())
    })?;
    // Keep the order of the token table (the order of the source file, grouped by category).
    rows.sort_by_key(|(i, _)| *i);
    Ok(rows.into_iter().map(|(_, l)| l).collect())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A test entry: surface and its tokens (left id, right id, cost, feature).
    pub(crate) type TestEntry<'a> = (&'a str, Vec<(u16, u16, i16, &'a str)>);

    /// Builds a tiny MeCab-format dictionary holding `entries` (surface, tokens).
    ///
    /// The double array is laid out by a naive first-fit allocator, which is enough to
    /// exercise the reader (real files come from MeCab's own Darts builder).
    pub(crate) fn make_dic(entries: &[TestEntry]) -> Vec<u8> {
        let mut sorted: Vec<&TestEntry> = entries.iter().collect();
        sorted.sort_by(|a, b| a.0.as_bytes().cmp(b.0.as_bytes()));

        // Tokens and features.
        let mut tokens = Vec::new();
        let mut features = Vec::new();
        let mut values = Vec::new();
        let mut ntok = 0u32;
        for (_, toks) in &sorted {
            values.push((ntok << 8) | toks.len() as u32);
            for (l, r, c, f) in toks {
                tokens.extend_from_slice(&l.to_le_bytes());
                tokens.extend_from_slice(&r.to_le_bytes());
                tokens.extend_from_slice(&0u16.to_le_bytes());
                tokens.extend_from_slice(&c.to_le_bytes());
                tokens.extend_from_slice(&(features.len() as u32).to_le_bytes());
                tokens.extend_from_slice(&0u32.to_le_bytes());
                features.extend_from_slice(f.as_bytes());
                features.push(0);
                ntok += 1;
            }
        }

        // Double array: units (base, check); unit 0 is the root.
        let mut base: Vec<i32> = vec![0; 1];
        let mut check: Vec<u32> = vec![0; 1];
        let mut used: Vec<bool> = vec![true; 1];
        let keys: Vec<(&[u8], u32)> = sorted
            .iter()
            .zip(&values)
            .map(|(e, v)| (e.0.as_bytes(), *v))
            .collect();
        fn grow(base: &mut Vec<i32>, check: &mut Vec<u32>, used: &mut Vec<bool>, n: usize) {
            if base.len() < n {
                base.resize(n, 0);
                check.resize(n, 0);
                used.resize(n, false);
            }
        }
        // Recursive insertion of the subtree of keys sharing `prefix_len` bytes, at unit `node`.
        fn build(
            node: usize,
            keys: &[(&[u8], u32)],
            depth: usize,
            base: &mut Vec<i32>,
            check: &mut Vec<u32>,
            used: &mut Vec<bool>,
        ) {
            // Children codes: 0 = end of key, c + 1 for byte c.
            let mut codes: Vec<usize> = Vec::new();
            for (k, _) in keys {
                let code = if k.len() == depth {
                    0
                } else {
                    k[depth] as usize + 1
                };
                if codes.last() != Some(&code) {
                    codes.push(code);
                }
            }
            let mut b = 1usize;
            loop {
                grow(base, check, used, b + 258);
                if !used[b] && codes.iter().all(|&c| !used[b + c]) {
                    break;
                }
                b += 1;
            }
            base[node] = b as i32;
            used[b] = true;
            for &c in &codes {
                used[b + c] = true;
                check[b + c] = b as u32;
            }
            for &c in &codes {
                let group: Vec<(&[u8], u32)> = keys
                    .iter()
                    .filter(|(k, _)| {
                        let code = if k.len() == depth {
                            0
                        } else {
                            k[depth] as usize + 1
                        };
                        code == c
                    })
                    .copied()
                    .collect();
                if c == 0 {
                    base[b] = -(group[0].1 as i32) - 1;
                } else {
                    build(b + c, &group, depth + 1, base, check, used);
                }
            }
        }
        build(0, &keys, 0, &mut base, &mut check, &mut used);
        let mut da = Vec::new();
        for (b, c) in base.iter().zip(&check) {
            da.extend_from_slice(&b.to_le_bytes());
            da.extend_from_slice(&c.to_le_bytes());
        }

        let total = HEADER_LEN + da.len() + tokens.len() + features.len();
        let mut out = Vec::new();
        for v in [
            total as u32 ^ MAGIC_XOR,
            102,
            0,
            ntok,
            10,
            10,
            da.len() as u32,
            tokens.len() as u32,
            features.len() as u32,
            0,
        ] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        let mut charset = [0u8; 32];
        charset[..5].copy_from_slice(b"utf-8");
        out.extend_from_slice(&charset);
        out.extend_from_slice(&da);
        out.extend_from_slice(&tokens);
        out.extend_from_slice(&features);
        out
    }

    fn sample() -> Vec<u8> {
        make_dic(&[
            ("あ", vec![(1, 2, 30, "感動詞,*,*,*,*,*,あ,ア,ア,1/1,*")]),
            (
                "あい",
                vec![
                    (3, 4, -5, "名詞,一般,*,*,*,*,愛,アイ,アイ,1/2,C1"),
                    (5, 6, 7, "名詞,固有名詞,*,*,*,*,藍,アイ,アイ,0/2,C1"),
                ],
            ),
            (
                "b",
                vec![(7, 8, 9, "記号,アルファベット,*,*,*,*,b,ビー,ビー,1/2,*")],
            ),
        ])
    }

    #[test]
    fn walks_all_keys_with_their_tokens() {
        let data = sample();
        let dict = BinaryDictionary::parse(&data).unwrap();
        assert_eq!(dict.token_count, 4);
        let mut got = Vec::new();
        dict.for_each_key(|k, v| {
            for t in dict.tokens_of(v)? {
                got.push((
                    String::from_utf8(k.to_vec()).unwrap(),
                    t.left_id,
                    t.right_id,
                    t.cost,
                    dict.feature(&t)?.to_string(),
                ));
            }
            Ok(())
        })
        .unwrap();
        assert_eq!(got.len(), 4);
        assert_eq!(got[0].0, "b");
        assert_eq!(got[1].0, "あ");
        assert_eq!(
            got[2],
            (
                "あい".to_string(),
                3,
                4,
                -5,
                "名詞,一般,*,*,*,*,愛,アイ,アイ,1/2,C1".to_string()
            )
        );
        assert_eq!(got[3].1, 5);
    }

    #[test]
    fn rejects_bad_headers() {
        let mut data = sample();
        assert!(BinaryDictionary::parse(&data[..50]).is_err());
        data[0] ^= 1;
        assert!(BinaryDictionary::parse(&data).is_err());
    }

    #[test]
    fn csv_round_trip() {
        assert_eq!(split_csv("a,b,,c"), vec!["a", "b", "", "c"]);
        assert_eq!(split_csv("\"a,b\",\"x\"\"y\",z"), vec!["a,b", "x\"y", "z"]);
        let mut s = String::new();
        push_csv_field(&mut s, "a,b");
        s.push(',');
        push_csv_field(&mut s, "q\"");
        s.push(',');
        push_csv_field(&mut s, "plain");
        assert_eq!(s, "\"a,b\",\"q\"\"\",plain");
        assert_eq!(split_csv(&s), vec!["a,b", "q\"", "plain"]);
    }

    #[test]
    fn matrix_to_text() {
        // 2 left x 3 right; cost(l, r) = 10 * l + r, stored at l + 2 * r.
        let mut data = vec![2, 0, 3, 0];
        let mut costs = [0i16; 6];
        for l in 0..2 {
            for r in 0..3 {
                costs[l + 2 * r] = (10 * l + r) as i16 - 1;
            }
        }
        for c in costs {
            data.extend_from_slice(&c.to_le_bytes());
        }
        let mut out = Vec::new();
        write_matrix_def(&data, &mut out).unwrap();
        assert_eq!(
            String::from_utf8(out).unwrap(),
            "2 3\n0 0 -1\n0 1 0\n0 2 1\n1 0 9\n1 1 10\n1 2 11\n"
        );
        assert!(write_matrix_def(&data[..7], &mut Vec::new()).is_err());
    }

    /// char.bin with DEFAULT(0 1 0), ALPHA(1 1 0), KANJI(0 0 2), NUM(1 1 0).
    pub(crate) fn make_char_bin() -> Vec<u8> {
        let names = ["DEFAULT", "ALPHA", "KANJI", "NUM"];
        let defs = [(0u32, 1u32, 0u32), (1, 1, 0), (0, 0, 2), (1, 1, 0)];
        let enc = |cats: &[usize]| {
            let d = cats[0];
            let mask: u32 = cats.iter().map(|&c| 1u32 << c).sum();
            let (inv, grp, len) = defs[d];
            mask | ((d as u32) << 18) | (len << 26) | (grp << 30) | (inv << 31)
        };
        let mut table = vec![enc(&[0]); 0xffff];
        table[0x41..=0x5a].fill(enc(&[1]));
        table[0x4e00..=0x9fa5].fill(enc(&[2]));
        table[0x4e00] = enc(&[3, 2]);
        let mut data = (names.len() as u32).to_le_bytes().to_vec();
        for n in names {
            let mut raw = [0u8; 32];
            raw[..n.len()].copy_from_slice(n.as_bytes());
            data.extend_from_slice(&raw);
        }
        for v in table {
            data.extend_from_slice(&v.to_le_bytes());
        }
        data
    }

    #[test]
    fn char_bin_to_text() {
        let text = char_def_from_bin(&make_char_bin()).unwrap();
        assert_eq!(
            text,
            "DEFAULT 0 1 0\nALPHA 1 1 0\nKANJI 0 0 2\nNUM 1 1 0\n\n\
             0x0041..0x005A ALPHA\n0x4E00 NUM KANJI\n0x4E01..0x9FA5 KANJI\n"
        );
        let mut broken = make_char_bin();
        broken.pop();
        assert!(char_def_from_bin(&broken).is_err());
    }

    #[test]
    fn unk_to_text() {
        let data = make_dic(&[
            ("DEFAULT", vec![(5, 5, 4190, "記号,一般,*,*,*,*,*")]),
            (
                "ALPHA",
                vec![
                    (1345, 1345, 11820, "名詞,一般,*,*,*,*,*"),
                    (3, 3, 14043, "感動詞,*,*,*,*,*,*"),
                ],
            ),
        ]);
        assert_eq!(
            unk_def_from_bin(&data).unwrap(),
            "ALPHA,1345,1345,11820,名詞,一般,*,*,*,*,*\nALPHA,3,3,14043,感動詞,*,*,*,*,*,*\n\
             DEFAULT,5,5,4190,記号,一般,*,*,*,*,*\n"
        );
    }
}
