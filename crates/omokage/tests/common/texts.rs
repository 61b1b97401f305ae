//! A seeded generator of hostile texts: what people paste into a speech synthesizer (chat
//! messages with kaomoji and emoji, terminal output with escape sequences, mixed scripts,
//! long numbers, runs without punctuation, very long sentences, nothing at all).

/// A small deterministic random source (SplitMix64): the same seed gives the same texts on
/// every machine.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (`n > 0`).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }

    pub fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }

    pub fn chance(&mut self, percent: usize) -> bool {
        self.below(100) < percent
    }
}

/// Ordinary Japanese: words and short clauses.
pub const JAPANESE: &[&str] = &[
    "今日はいい天気ですね",
    "また明日",
    "ありがとうございます",
    "駅前の新しいパン屋",
    "朝七時から開いています",
    "私の弟は",
    "大阪の大学に通っています",
    "雨が降りそうなので",
    "傘を持って行きましょう",
    "本当にそれでいいんですか",
    "東京都渋谷区",
    "コンピューター",
    "ラーメン",
    "すごーい",
    "えーと",
    "かわいい",
    "ｶﾀｶﾅ",
    "ひらがなだけのぶん",
    "カタカナダケノブン",
    "漢字",
    "東京特許許可局",
    "生麦生米生卵",
    "ちょっと待って",
    "ヴァイオリン",
    "ッ",
    "ん",
    "っ",
    "ゃゅょ",
];

/// Kaomoji: long-vowel marks, brackets and symbols without readings.
pub const KAOMOJI: &[&str] = &[
    "(^ー^)",
    "(ーー;)",
    "(´・ω・`)",
    "＼(^o^)／",
    "(╯°□°）╯︵ ┻━┻",
    "ヽ(ー_ー )ノ",
    "(*´▽`*)",
    "orz",
    "m(_ _)m",
    "(・∀・)",
    "(≧▽≦)",
    "ｷﾀ━━━(ﾟ∀ﾟ)━━━!!",
    "(｀・ω・´)ゞ",
    "ーー",
    "ー",
    "〜〜",
    "www",
    "ｗｗｗ",
    "(笑)",
    "^^;",
    "（＾ω＾）",
    "ヾ(＠⌒ー⌒＠)ノ",
];

/// Emoji, including sequences with joiners, skin tones, flags and variation selectors.
pub const EMOJI: &[&str] = &[
    "😀",
    "🙂",
    "👍🏽",
    "👨\u{200d}👩\u{200d}👧",
    "🇯🇵",
    "❤\u{fe0f}",
    "🍣🍺",
    "🎉",
    "☺",
    "✨",
    "🤔",
    "💯",
    "🫠",
    "🏳\u{fe0f}\u{200d}🌈",
];

/// Control characters, terminal escape sequences and invisible format characters.
pub const CONTROLS: &[&str] = &[
    "\u{1b}[31m",
    "\u{1b}[0m",
    "\u{1b}[2J\u{1b}[H",
    "\u{1b}]0;title\u{7}",
    "\u{1b}[?1049h",
    "\u{0}",
    "\u{7}",
    "\u{8}",
    "\u{7f}",
    "\u{9b}2J",
    "\u{85}",
    "\r",
    "\r\n",
    "\t",
    "\u{b}",
    "\u{c}",
    "\u{202e}",
    "\u{200b}",
    "\u{200d}",
    "\u{feff}",
    "\u{2028}",
    "\u{ad}",
    "\u{e0041}",
];

/// Other scripts and forms.
pub const SCRIPTS: &[&str] = &[
    "Hello world",
    "The quick brown fox",
    "ＡＢＣ",
    "ｆｕｌｌ　ｗｉｄｔｈ",
    "Привет мир",
    "안녕하세요",
    "αβγ δ",
    "مرحبا",
    "שלום",
    "สวัสดี",
    "नमस्ते",
    "这是中文",
    "Ünïcödé façade",
    "ß",
    "Ⅻ",
    "①②③",
    "㍻",
    "℃",
    "%",
    "$100",
    "¥500",
    "e-mail: test@example.com",
    "https://example.com/a?b=c",
    "C++",
    "#hashtag",
    "@user",
    "A",
    "ＯＫ",
];

/// Symbols and punctuation alone.
pub const SYMBOLS: &[&str] = &[
    "!!!",
    "？？？",
    "。。。",
    "、、、",
    "…",
    "・・・",
    "「」",
    "『』",
    "【】",
    "※",
    "★☆",
    "→",
    "〒",
    "♪",
    "〜",
    "～",
    "―",
    "－",
    "=",
    "+",
    "*",
    "&",
    "<>",
    "{}",
    "|",
    "\\",
    "/",
    "'",
    "\"",
    "`",
    "^",
    "_",
    ".",
    ",",
    ";",
    ":",
    "-",
    "ーあ",
    "。ー",
];

const SEPARATORS: &[&str] = &[
    "", "", "", "。", "、", " ", "　", "\n", "！", "？", "?", "!", "…", ".", ",",
];

/// A random string of decimal digits, `len` long (the first digit may be 0).
fn digits(rng: &mut Rng, len: usize) -> String {
    (0..len)
        .map(|_| char::from(b'0' + rng.below(10) as u8))
        .collect()
}

/// A long or odd number: a digit string, grouped, decimal, negative, full width, a phone
/// number or a date.
pub fn number(rng: &mut Rng) -> String {
    match rng.below(8) {
        0 => {
            let len = 1 + rng.below(80);
            digits(rng, len)
        }
        1 => {
            let groups = 1 + rng.below(8);
            let mut s = (1 + rng.below(999)).to_string();
            for _ in 0..groups {
                s.push(',');
                s.push_str(&digits(rng, 3));
            }
            s
        }
        2 => {
            let (a, b) = (1 + rng.below(20), 1 + rng.below(30));
            format!("{}.{}", digits(rng, a), digits(rng, b))
        }
        3 => {
            let len = 1 + rng.below(20);
            format!("-{}", digits(rng, len))
        }
        4 => {
            let len = 1 + rng.below(30);
            digits(rng, len)
                .chars()
                .map(|c| char::from_u32(c as u32 + 0xfee0).unwrap_or(c))
                .collect()
        }
        5 => format!("090-{}-{}", digits(rng, 4), digits(rng, 4)),
        6 => format!(
            "{}年{}月{}日",
            1900 + rng.below(200),
            1 + rng.below(12),
            1 + rng.below(31)
        ),
        _ => {
            let len = 1 + rng.below(6);
            format!("{}%", digits(rng, len))
        }
    }
}

/// Japanese words run together without punctuation, `words` of them.
pub fn unpunctuated(rng: &mut Rng, words: usize) -> String {
    (0..words).map(|_| *rng.pick(JAPANESE)).collect()
}

/// One piece of hostile text of a random kind.
fn piece(rng: &mut Rng) -> String {
    match rng.below(9) {
        0 | 1 => rng.pick(JAPANESE).to_string(),
        2 => rng.pick(KAOMOJI).to_string(),
        3 => rng.pick(EMOJI).to_string(),
        4 => rng.pick(CONTROLS).to_string(),
        5 => rng.pick(SCRIPTS).to_string(),
        6 => rng.pick(SYMBOLS).to_string(),
        7 => number(rng),
        _ => {
            // A random character from a few interesting ranges.
            let ranges: &[(u32, u32)] = &[
                (0x20, 0x7e),
                (0x80, 0x2ff),
                (0x3000, 0x30ff),
                (0x4e00, 0x9fff),
                (0xff00, 0xffef),
                (0x1f300, 0x1faff),
                (0xe000, 0xf8ff),
                (0x2000, 0x2bff),
            ];
            let &(lo, hi) = rng.pick(ranges);
            let count = 1 + rng.below(5);
            (0..count)
                .filter_map(|_| char::from_u32(lo + rng.below((hi - lo + 1) as usize) as u32))
                .collect()
        }
    }
}

/// One hostile text drawn from `rng`.
pub fn hostile_text(rng: &mut Rng) -> String {
    match rng.below(20) {
        // Nothing to say.
        0 => rng
            .pick(&["", " ", "\n\n", "　", "\t", " \r\n ", "\u{3000}\u{3000}"])
            .to_string(),
        // A long run without punctuation (up to about 400 characters).
        1 | 2 => {
            let words = 10 + rng.below(40);
            unpunctuated(rng, words)
        }
        // A very long sentence with commas (up to about 1,500 characters).
        3 => {
            let clauses = 20 + rng.below(80);
            (0..clauses)
                .map(|_| format!("{}、", rng.pick(JAPANESE)))
                .collect::<String>()
                + "。"
        }
        // Long numbers in a sentence.
        4 => format!("合計は{}円です。", number(rng)),
        // A mix of everything.
        _ => {
            let pieces = 1 + rng.below(8);
            let mut s = String::new();
            for _ in 0..pieces {
                s.push_str(&piece(rng));
                s.push_str(rng.pick::<&str>(SEPARATORS));
            }
            s
        }
    }
}

/// The hostile text set: `count` texts from `seed`.
pub fn hostile_texts(seed: u64, count: usize) -> Vec<String> {
    let mut rng = Rng::new(seed);
    (0..count).map(|_| hostile_text(&mut rng)).collect()
}

/// The seed of the hostile text set used by the tests and the full comparison.
pub const SEED: u64 = 0x6f6d_6f6b_6167_6509;

/// Size of the hostile text set.
pub const COUNT: usize = 2000;
