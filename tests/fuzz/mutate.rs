//! Mutations of `.lie` texts: byte flips, token deletion, duplication and replacement,
//! lines spliced in from other models, and inserted operators, brackets, numbers
//! (huge, tiny, zero, `0/0`, `1e400`, `1e-320`), function names, keywords and whole
//! items. Several are stacked on one input, either any of them ([`Style::Havoc`]: the
//! lexer and parser's inputs) or only those that keep a model parsing
//! ([`Style::Syntax`]: a mutant that parses reaches the checks, the analysis and the
//! synthesis).
//!
//! **Invariant:** everything here is a function of the [`Rng`]'s state and its
//! arguments, so an input is reproduced from the seed and its index alone.

/// SplitMix64: small, fast and the same on every platform.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed)
    }

    /// The generator of input `index` of the run seeded with `seed`.
    pub fn for_input(seed: u64, index: u64) -> Rng {
        let mut mix = Rng(seed ^ index.wrapping_mul(0x9e37_79b9_7f4a_7c15));
        Rng(mix.next_u64() ^ index)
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

    /// True with probability `1 / n`.
    pub fn one_in(&mut self, n: usize) -> bool {
        self.below(n) == 0
    }

    pub fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

/// What a token is, as far as the mutations care.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TokenKind {
    Word,
    Number,
    Space,
    Newline,
    Comment,
    Str,
    Punct,
}

/// A token of a text: its kind and byte range. Tokens cover the text exactly.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Token {
    pub kind: TokenKind,
    pub start: usize,
    pub end: usize,
}

/// Splits `bytes` into tokens, roughly as the `.lie` lexer does (names with their
/// primes, numbers with exponents and `i`, strings, comments), and every other byte one
/// token of its own. Never fails; the tokens' ranges cover `bytes` in order.
pub fn tokens(bytes: &[u8]) -> Vec<Token> {
    let mut out = Vec::new();
    let mut i = 0;
    let n = bytes.len();
    while i < n {
        let start = i;
        let c = bytes[i];
        let kind = if c == b'\n' {
            i += 1;
            TokenKind::Newline
        } else if c == b' ' || c == b'\t' || c == b'\r' {
            while i < n && matches!(bytes[i], b' ' | b'\t' | b'\r') {
                i += 1;
            }
            TokenKind::Space
        } else if c == b'/' && bytes.get(i + 1) == Some(&b'/') {
            while i < n && bytes[i] != b'\n' {
                i += 1;
            }
            TokenKind::Comment
        } else if c == b'/' && bytes.get(i + 1) == Some(&b'*') {
            i += 2;
            while i < n && !(bytes[i] == b'*' && bytes.get(i + 1) == Some(&b'/')) {
                i += 1;
            }
            i = (i + 2).min(n);
            TokenKind::Comment
        } else if c == b'"' {
            i += 1;
            while i < n && bytes[i] != b'"' && bytes[i] != b'\n' {
                i += 1;
            }
            if i < n && bytes[i] == b'"' {
                i += 1;
            }
            TokenKind::Str
        } else if c.is_ascii_alphabetic() || c == b'_' {
            while i < n && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_') {
                i += 1;
            }
            while i < n && bytes[i] == b'\'' {
                i += 1;
            }
            TokenKind::Word
        } else if c.is_ascii_digit() || (c == b'.' && bytes.get(i + 1).is_some_and(u8::is_ascii_digit)) {
            while i < n && (bytes[i].is_ascii_digit() || bytes[i] == b'.') {
                i += 1;
            }
            if i < n && (bytes[i] == b'e' || bytes[i] == b'E') {
                let mut j = i + 1;
                if j < n && (bytes[j] == b'+' || bytes[j] == b'-') {
                    j += 1;
                }
                if j < n && bytes[j].is_ascii_digit() {
                    i = j;
                    while i < n && bytes[i].is_ascii_digit() {
                        i += 1;
                    }
                }
            }
            if i < n && bytes[i] == b'i' {
                i += 1;
            }
            TokenKind::Number
        } else {
            // One character (all of a UTF-8 sequence).
            i += 1;
            while i < n && (bytes[i] & 0xc0) == 0x80 {
                i += 1;
            }
            TokenKind::Punct
        };
        out.push(Token { kind, start, end: i });
    }
    out
}

/// Tokens that carry meaning (not spaces or comments).
fn solid(tokens: &[Token]) -> Vec<Token> {
    tokens.iter().copied().filter(|t| !matches!(t.kind, TokenKind::Space | TokenKind::Comment)).collect()
}

/// Numbers that break things: huge, tiny, zero, not a number, past i128 and f64.
pub const NUMBERS: &[&str] = &[
    "0",
    "1",
    "-1",
    "2",
    "0.5",
    "-0",
    "0.0",
    "1e400",
    "-1e400",
    "1e-320",
    "4.9e-324",
    "1e308",
    "1.8e308",
    "1e-308",
    "1e30",
    "1e-30",
    "1e200",
    "0/0",
    "1/0",
    "-1/0",
    "0^0",
    "0^(-1)",
    "(0/0)",
    "2^2^2^2^2",
    "10^10^10",
    "exp(1000)",
    "exp(-1000)",
    "ln(0)",
    "sqrt(-1)",
    "170141183460469231731687303715884105727",
    "170141183460469231731687303715884105728",
    "340282366920938463463374607431768211457",
    "99999999999999999999999999999999999999999999",
    "0.000000000000000000000000000000000000001",
    "123456789.123456789e-5",
    "1e99999999999",
    "1e-99999999999",
    "3i",
    "1e400i",
    "0i",
    "1.",
    ".5",
    "1e",
    "1e+",
    "00",
    "007",
    "1.2.3",
    "0x10",
    "1_000",
    "pi",
    "2*pi",
    "1/3",
    "s",
    "(s + 1)^7",
    "(s + 1e200)^2",
];

/// Expressions whose cost grows fast with their size (an expansion to degree 40): each
/// finds a hang today, which costs the whole time budget each time it is found again. So
/// they are used only while [`Settings::bombs`] (the fuzzer clears it while a kept hang
/// still hangs), one time in sixteen that a number or an item is.
pub const BOMBS: &[&str] = &[
    "(s + 1)^30",
    "(s + 1)^40",
    "(s + 1)^1000",
    "(x + 1)^40",
    "controller c : fl { poly = (s + 1)^40 }",
    "controller c : sta { surface = (s + 2)^30; delta = 1 }",
];

/// Binary and unary operators, and the other punctuation.
pub const OPERATORS: &[&str] =
    &["+", "-", "*", "/", "^", "=", ",", ";", ":", ".", "'", "-", "^-", "**", "//", "/*", "*/"];

pub const BRACKETS: &[&str] = &["(", ")", "[", "]", "{", "}", "()", "[]", "{}", "((", "))"];

pub const FUNCTIONS: &[&str] = &[
    "sin", "cos", "tan", "exp", "ln", "sqrt", "sinh", "cosh", "tanh", "atan", "abs", "log", "pow", "sign", "asin",
    "der",
];

/// The language's keywords, controller kinds and keys, and names the grammar treats
/// specially.
pub const KEYWORDS: &[&str] = &[
    "model",
    "param",
    "const",
    "state",
    "input",
    "disturbance",
    "let",
    "der",
    "output",
    "controller",
    "coords",
    "lagrangian",
    "force",
    "operating",
    "in",
    "f",
    "g",
    "g1",
    "g2",
    "g3",
    "L",
    "s",
    "pi",
    "true",
    "false",
    "fl",
    "sta",
    "pid",
    "poly",
    "poles",
    "surface",
    "integral",
    "W",
    "a",
    "equivalent",
    "delta",
    "kappa1",
    "kappa2",
    "min_rcond",
    "on",
    "kp",
    "ki",
    "kd",
    "poly.y1",
    "poly.y2",
    "W.y2",
    "surface.y1",
    "poles.y2",
    "y",
    "y1",
    "y2",
    "x",
    "u",
    "\"title\"",
];

/// Whole items, spliced in as lines.
pub const ITEMS: &[&str] = &[
    "input u",
    "input u2 in [-1, 1]",
    "state x",
    "state x, x",
    "state z in [1e400, -1e400]",
    "g = [0, 1]",
    "g = [1]",
    "g1 = [0, 1]",
    "g2 = [1, 0]",
    "f = [x, 0]",
    "disturbance d",
    "operating x = 0",
    "operating x = 0/0",
    "param p = 1e400",
    "param p = 0/0",
    "const c = 1/0",
    "const c = 0",
    "let a = 1/0",
    "let a = a",
    "output y = x",
    "output y2 = 1/x",
    "der(x) = u/0",
    "der(x) = exp(1000)*u",
    "der(x) = u",
    "coords q",
    "coords q in [-1, 1]",
    "lagrangian { L = q'^2/2 - q^2/2; force q = u }",
    "lagrangian { L = q'^4 }",
    "lagrangian {",
    "}",
    "controller c : fl { poly = s + 1 }",
    "controller c : fl { poles = [-1, -2+1i, -2-1i] }",
    "controller c : fl { integral = true; poly = (s + 1)^3 }",
    "controller c : sta { surface = s + 1; W = 2; a = 1 }",
    "controller c : sta { surface = 1; delta = 1; kappa1 = 0; kappa2 = 0 }",
    "controller c : sta { surface = s + 1; delta = 1e400; equivalent = true }",
    "controller c : pid { on = x; kp = 1; ki = 0/0; kd = 1e400 }",
    "controller c : fl { poly.y1 = s + 1; poly.y2 = s + 2; min_rcond = 0 }",
    "controller c : fl { poly = (s + 1e200)^2 }",
    "model m",
    "model m \"t\"",
];

/// Values that are expressions wherever a number is: what a model that parses may hold.
pub const EXPRESSION_VALUES: &[&str] = &[
    "0",
    "1",
    "-1",
    "0.5",
    "1e400",
    "-1e400",
    "1e-320",
    "4.9e-324",
    "1e308",
    "1e-308",
    "1e200",
    "1e-200",
    "1e30",
    "0/0",
    "(0/0)",
    "1/0",
    "(-1/0)",
    "0^0",
    "0^(-1)",
    "2^2^2^2^2",
    "10^10^10",
    "2^1000",
    "2^(-1000)",
    "exp(1000)",
    "exp(-1000)",
    "ln(0)",
    "sqrt(-1)",
    "sqrt(0)",
    "tan(pi/2)",
    "atan(1e400)",
    "170141183460469231731687303715884105727",
    "99999999999999999999999999999999999999999999",
    "0.000000000000000000000000000000000000001",
    "1/3",
    "pi",
    "(1 - 1)",
    "(pi - pi)",
];

/// How a text is changed: `Havoc` anything (bytes, tokens, brackets), `Syntax` only in
/// ways that keep a model that parses parsing (most of the time), to reach the checks,
/// the analysis and the synthesis.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    Havoc,
    Syntax,
}

/// What mutations draw from, and what bounds them.
#[derive(Clone, Copy, Debug)]
pub struct Settings<'a> {
    /// Other models, to splice lines from.
    pub donors: &'a [&'a [u8]],
    /// No mutation grows a text past this many bytes.
    pub max_len: usize,
    /// Whether [`BOMBS`] are among the numbers and items inserted.
    pub bombs: bool,
}

/// One mutation of `bytes`, of `style`.
pub fn mutate_once(rng: &mut Rng, bytes: &mut Vec<u8>, settings: &Settings<'_>, style: Style) {
    let (donors, max_len, bombs) = (settings.donors, settings.max_len, settings.bombs);
    let toks = tokens(bytes);
    let grow = bytes.len() < max_len;
    if style == Style::Syntax {
        match rng.below(if grow { 12 } else { 4 }) {
            0 | 1 => replace_token_kind(rng, bytes, &toks, TokenKind::Number, EXPRESSION_VALUES),
            2 => replace_word_in_expression(rng, bytes, &toks),
            3 => delete_line(rng, bytes),
            4 | 5 => extend_operand(rng, bytes, &toks),
            6 => wrap_operand(rng, bytes, &toks),
            7 | 8 => splice_line(rng, bytes, donors),
            9 => {
                let item = pick_or_bomb(rng, ITEMS, bombs);
                insert_line(rng, bytes, item)
            }
            10 => duplicate_line(rng, bytes),
            _ => swap_lines(rng, bytes),
        }
        bytes.truncate(max_len.max(1));
        return;
    }
    let choice = rng.below(if grow { 20 } else { 6 });
    let inserted = match choice {
        10 => rng.pick(OPERATORS).to_string(),
        11 => rng.pick(BRACKETS).to_string(),
        12 => pick_or_bomb(rng, NUMBERS, bombs),
        13 => {
            let f = rng.pick(FUNCTIONS);
            if rng.one_in(2) { format!("{f}(") } else { f.to_string() }
        }
        14 => format!(" {} ", rng.pick(KEYWORDS)),
        15 => pick_or_bomb(rng, ITEMS, bombs),
        19 => random_number(rng),
        _ => String::new(),
    };
    match choice {
        0 => flip_byte(rng, bytes),
        1 | 2 => delete_tokens(rng, bytes, &toks),
        3 => delete_line(rng, bytes),
        4 => replace_token_kind(rng, bytes, &toks, TokenKind::Number, NUMBERS),
        5 => replace_word(rng, bytes, &toks),
        6 | 7 => duplicate_tokens(rng, bytes, &toks),
        8 | 9 => splice_line(rng, bytes, donors),
        15 => insert_line(rng, bytes, inserted),
        16 => wrap_token(rng, bytes, &toks),
        17 => repeat_token(rng, bytes, &toks),
        18 => duplicate_line(rng, bytes),
        _ => insert_at_token(rng, bytes, &toks, inserted),
    }
    bytes.truncate(max_len.max(1));
}

/// Stacked mutations: two times in five havoc, 1 to 8 of them, fewer more often; else
/// 1 to 4 that keep the syntax.
pub fn mutate(rng: &mut Rng, bytes: &mut Vec<u8>, settings: &Settings<'_>) {
    let (style, most) = if rng.below(5) < 2 { (Style::Havoc, 8) } else { (Style::Syntax, 4) };
    let mut count = 1;
    while count < most && rng.one_in(2) {
        count += 1;
    }
    for _ in 0..count {
        mutate_once(rng, bytes, settings, style);
    }
}

/// An entry of `items`, or (with `bombs`) one time in sixteen of [`BOMBS`].
fn pick_or_bomb(rng: &mut Rng, items: &[&str], bombs: bool) -> String {
    let from = if bombs && rng.one_in(16) { BOMBS } else { items };
    rng.pick(from).to_string()
}

/// Tokens an expression may continue after: names and numbers outside comments.
fn operands(toks: &[Token]) -> Vec<Token> {
    toks.iter().copied().filter(|t| matches!(t.kind, TokenKind::Word | TokenKind::Number)).collect()
}

/// An operand of the text, or a value: what an expression may be extended with.
fn some_operand(rng: &mut Rng, bytes: &[u8], toks: &[Token]) -> String {
    let ops = operands(toks);
    if ops.is_empty() || rng.one_in(2) {
        return rng.pick(EXPRESSION_VALUES).to_string();
    }
    let t = *rng.pick(&ops);
    String::from_utf8_lossy(&bytes[t.start..t.end]).into_owned()
}

/// `x` becomes `x + y`, `x/0`, `x^1e400`, `x*sin(y)`: a binary operation after a name or
/// number.
fn extend_operand(rng: &mut Rng, bytes: &mut Vec<u8>, toks: &[Token]) {
    let ops = operands(toks);
    if ops.is_empty() {
        return;
    }
    let at = rng.pick(&ops).end;
    let op = *rng.pick(&["+", "-", "*", "/", "^", "*", "/"]);
    let mut operand = some_operand(rng, bytes, toks);
    if rng.one_in(4) {
        operand = format!("{}({operand})", rng.pick(&FUNCTIONS[..10]));
    }
    let text = format!(" {op} {operand}");
    bytes.splice(at..at, text.into_bytes());
}

/// A name or number wrapped: `(x)`, `exp(x)`, `x^2`, `1/(x)`, `(x - x)`.
fn wrap_operand(rng: &mut Rng, bytes: &mut Vec<u8>, toks: &[Token]) {
    let ops = operands(toks);
    if ops.is_empty() {
        return;
    }
    let t = *rng.pick(&ops);
    let inner = String::from_utf8_lossy(&bytes[t.start..t.end]).into_owned();
    let wrapped = match rng.below(6) {
        0 => format!("({inner})"),
        1 => format!("{}({inner})", rng.pick(&FUNCTIONS[..10])),
        2 => format!("{inner}^{}", rng.pick(&["2", "3", "0", "-1", "0.5", "100", "1e400"])),
        3 => format!("1/({inner})"),
        4 => format!("({inner} - {inner})"),
        _ => format!("{inner}*{inner}"),
    };
    bytes.splice(t.start..t.end, wrapped.into_bytes());
}

/// A name replaced by another name of the same text (`x1` by `x2`, `u` by `x`).
fn replace_word_in_expression(rng: &mut Rng, bytes: &mut Vec<u8>, toks: &[Token]) {
    let words: Vec<&Token> = toks.iter().filter(|t| t.kind == TokenKind::Word).collect();
    if words.len() < 2 {
        return;
    }
    let target = *rng.pick(&words);
    let other = *rng.pick(&words);
    let new = bytes[other.start..other.end].to_vec();
    bytes.splice(target.start..target.end, new);
}

fn swap_lines(rng: &mut Rng, bytes: &mut Vec<u8>) {
    let ls = lines(bytes);
    if ls.len() < 2 {
        return;
    }
    let (i, j) = (rng.below(ls.len()), rng.below(ls.len()));
    let (i, j) = (i.min(j), i.max(j));
    if i == j {
        return;
    }
    let line = |k: usize| {
        let mut l = bytes[ls[k].0..ls[k].1].to_vec();
        if l.last() != Some(&b'\n') {
            l.push(b'\n');
        }
        l
    };
    let (a, b) = (line(i), line(j));
    let mut out = bytes[..ls[i].0].to_vec();
    out.extend_from_slice(&b);
    out.extend_from_slice(&bytes[ls[i].1..ls[j].0]);
    out.extend_from_slice(&a);
    out.extend_from_slice(&bytes[ls[j].1.min(bytes.len())..]);
    *bytes = out;
}

fn random_number(rng: &mut Rng) -> String {
    let most = if rng.one_in(4) { 60 } else { 6 };
    let digits = 1 + rng.below(most);
    let mut s: String = (0..digits).map(|_| char::from(b'0' + rng.below(10) as u8)).collect();
    if rng.one_in(2) {
        let at = rng.below(s.len() + 1);
        s.insert(at, '.');
    }
    if rng.one_in(3) {
        let sign = if rng.one_in(2) { "-" } else { "" };
        let most = if rng.one_in(3) { 1000 } else { 40 };
        s += &format!("e{sign}{}", rng.below(most));
    }
    s
}

fn flip_byte(rng: &mut Rng, bytes: &mut Vec<u8>) {
    if bytes.is_empty() {
        bytes.push(rng.below(256) as u8);
        return;
    }
    let at = rng.below(bytes.len());
    bytes[at] = match rng.below(4) {
        0 => bytes[at] ^ (1 << rng.below(8)),
        1 => rng.below(256) as u8,
        2 => *rng.pick(b"()[]{}=+-*/^,;:.'\"\n 0123456789exgu"),
        _ => b' ' + rng.below(95) as u8,
    };
}

/// A run of 1 to 3 solid tokens (or, one time in four, of any tokens), as a byte range.
fn token_run(rng: &mut Rng, toks: &[Token]) -> Option<(usize, usize)> {
    let pool = if rng.one_in(4) { toks.to_vec() } else { solid(toks) };
    if pool.is_empty() {
        return None;
    }
    let first = rng.below(pool.len());
    let last = (first + rng.below(3)).min(pool.len() - 1);
    Some((pool[first].start, pool[last].end))
}

fn delete_tokens(rng: &mut Rng, bytes: &mut Vec<u8>, toks: &[Token]) {
    if let Some((a, b)) = token_run(rng, toks) {
        bytes.drain(a..b);
    }
}

fn duplicate_tokens(rng: &mut Rng, bytes: &mut Vec<u8>, toks: &[Token]) {
    let Some((a, b)) = token_run(rng, toks) else { return };
    let copy = bytes[a..b].to_vec();
    // In place (`x x`) or somewhere else in the text.
    let at = if rng.one_in(2) { b } else { toks[rng.below(toks.len())].start };
    let times = if rng.one_in(8) { 2 + rng.below(30) } else { 1 };
    for _ in 0..times {
        bytes.splice(at..at, copy.iter().copied());
    }
}

fn replace_token_kind(rng: &mut Rng, bytes: &mut Vec<u8>, toks: &[Token], kind: TokenKind, with: &[&str]) {
    let of_kind: Vec<&Token> = toks.iter().filter(|t| t.kind == kind).collect();
    if of_kind.is_empty() {
        let text = rng.pick(with).to_string();
        return insert_at_token(rng, bytes, toks, text);
    }
    let t = *rng.pick(&of_kind);
    let new = rng.pick(with).as_bytes();
    bytes.splice(t.start..t.end, new.iter().copied());
}

/// A name replaced by another name of the same text, or by a keyword or function.
fn replace_word(rng: &mut Rng, bytes: &mut Vec<u8>, toks: &[Token]) {
    let words: Vec<&Token> = toks.iter().filter(|t| t.kind == TokenKind::Word).collect();
    if words.is_empty() {
        return;
    }
    let target = *rng.pick(&words);
    let new: Vec<u8> = match rng.below(3) {
        0 => {
            let other = *rng.pick(&words);
            bytes[other.start..other.end].to_vec()
        }
        1 => rng.pick(KEYWORDS).as_bytes().to_vec(),
        _ => rng.pick(FUNCTIONS).as_bytes().to_vec(),
    };
    bytes.splice(target.start..target.end, new);
}

fn insert_at_token(rng: &mut Rng, bytes: &mut Vec<u8>, toks: &[Token], text: String) {
    let at = if toks.is_empty() {
        0
    } else {
        let t = toks[rng.below(toks.len())];
        if rng.one_in(2) { t.start } else { t.end }
    };
    bytes.splice(at..at, text.into_bytes());
}

/// Byte ranges of the lines, each with its newline.
fn lines(bytes: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = 0;
    for (i, &b) in bytes.iter().enumerate() {
        if b == b'\n' {
            out.push((start, i + 1));
            start = i + 1;
        }
    }
    if start < bytes.len() {
        out.push((start, bytes.len()));
    }
    out
}

fn line_start(rng: &mut Rng, bytes: &[u8]) -> usize {
    let ls = lines(bytes);
    if ls.is_empty() { 0 } else { ls[rng.below(ls.len() + 1).min(ls.len() - 1)].0 }
}

fn delete_line(rng: &mut Rng, bytes: &mut Vec<u8>) {
    let ls = lines(bytes);
    if !ls.is_empty() {
        let (a, b) = ls[rng.below(ls.len())];
        bytes.drain(a..b);
    }
}

fn duplicate_line(rng: &mut Rng, bytes: &mut Vec<u8>) {
    let ls = lines(bytes);
    if ls.is_empty() {
        return;
    }
    let (a, b) = ls[rng.below(ls.len())];
    let mut copy = bytes[a..b].to_vec();
    if copy.last() != Some(&b'\n') {
        copy.push(b'\n');
    }
    let at = line_start(rng, bytes);
    bytes.splice(at..at, copy);
}

fn insert_line(rng: &mut Rng, bytes: &mut Vec<u8>, line: String) {
    let at = line_start(rng, bytes);
    let mut text = line.into_bytes();
    text.push(b'\n');
    if at > 0 && bytes[at - 1] != b'\n' {
        text.insert(0, b'\n');
    }
    bytes.splice(at..at, text);
}

/// One to three lines of another model, inserted or in place of one of this one's.
fn splice_line(rng: &mut Rng, bytes: &mut Vec<u8>, donors: &[&[u8]]) {
    if donors.is_empty() {
        return;
    }
    let donor = *rng.pick(donors);
    let theirs = lines(donor);
    if theirs.is_empty() {
        return;
    }
    let first = rng.below(theirs.len());
    let last = (first + rng.below(3)).min(theirs.len() - 1);
    let mut piece = donor[theirs[first].0..theirs[last].1].to_vec();
    if piece.last() != Some(&b'\n') {
        piece.push(b'\n');
    }
    let ours = lines(bytes);
    if !ours.is_empty() && rng.one_in(2) {
        let (a, b) = ours[rng.below(ours.len())];
        bytes.splice(a..b, piece);
    } else {
        let at = line_start(rng, bytes);
        bytes.splice(at..at, piece);
    }
}

/// A solid token wrapped in brackets or a call: `(x)`, `sin(x)`, `[x]`, `x^x`.
fn wrap_token(rng: &mut Rng, bytes: &mut Vec<u8>, toks: &[Token]) {
    let Some((a, b)) = token_run(rng, toks) else { return };
    let inner = String::from_utf8_lossy(&bytes[a..b]).into_owned();
    let wrapped = match rng.below(5) {
        0 => format!("({inner})"),
        1 => format!("{}({inner})", rng.pick(FUNCTIONS)),
        2 => format!("[{inner}]"),
        3 => format!("{inner}^{inner}"),
        _ => format!("1/({inner})"),
    };
    bytes.splice(a..b, wrapped.into_bytes());
}

/// Deep nesting and long chains: `((((x))))`, `x^x^x^x`, `x*x*x*x`.
fn repeat_token(rng: &mut Rng, bytes: &mut Vec<u8>, toks: &[Token]) {
    let Some((a, b)) = token_run(rng, toks) else { return };
    let inner = String::from_utf8_lossy(&bytes[a..b]).into_owned();
    let most = if rng.one_in(4) { 400 } else { 20 };
    let n = 2 + rng.below(most);
    let text = match rng.below(4) {
        0 => format!("{}{inner}{}", "(".repeat(n), ")".repeat(n)),
        1 => vec![inner.as_str(); n].join("^"),
        2 => vec![inner.as_str(); n].join(if rng.one_in(2) { "*" } else { "+" }),
        _ => format!("{}{inner}", "-".repeat(n)),
    };
    bytes.splice(a..b, text.into_bytes());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokens_cover_the_text() {
        let text = b"der(theta1') = 2.5e-3*x /* c */ + \"t\" // c\n\xce\xb1 1e400i";
        let toks = tokens(text);
        let mut at = 0;
        for t in &toks {
            assert_eq!(t.start, at);
            at = t.end;
        }
        assert_eq!(at, text.len());
        let words: Vec<&[u8]> =
            toks.iter().filter(|t| t.kind == TokenKind::Word).map(|t| &text[t.start..t.end]).collect();
        assert_eq!(words, [&b"der"[..], b"theta1'", b"x"]);
        let numbers: Vec<&[u8]> =
            toks.iter().filter(|t| t.kind == TokenKind::Number).map(|t| &text[t.start..t.end]).collect();
        assert_eq!(numbers, [&b"2.5e-3"[..], b"1e400i"]);
    }

    #[test]
    fn mutations_are_deterministic() {
        let base = b"model m\nstate x\ninput u\nder(x) = u\noutput y = x\n".to_vec();
        let run = |seed| {
            let mut rng = Rng::for_input(seed, 7);
            let mut bytes = base.clone();
            let settings = Settings { donors: &[b"param k = 2\n"], max_len: 4096, bombs: true };
            mutate(&mut rng, &mut bytes, &settings);
            bytes
        };
        assert_eq!(run(1), run(1));
        assert!((0..20).any(|s| run(s) != base));
    }
}
