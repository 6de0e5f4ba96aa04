//! The parser: tokens to a spanned [`ast::File`](super::ast::File).
//!
//! Parsing never fails. An item ends at the end of its line or at `;`; after an error the
//! parser reports it once, skips to the end of that line and goes on, so one run reports
//! the errors of every line. Inside `(...)` and `[...]`, and after a binary operator,
//! newlines are ignored, so long expressions may be broken over lines; a line that starts
//! with a binary operator continues the previous one.
//!
//! ```text
//! expr    = sum
//! sum     = product (("+" | "-") product)*
//! product = unary (("*" | "/") unary)*
//! unary   = ("-" | "+") unary | power
//! power   = postfix ("^" unary)?          // right-associative; -x^2 = -(x^2)
//! postfix = atom "'"?                     // a rate, q'
//! atom    = NUMBER | IMAGINARY | NAME | NAME "(" expr ("," expr)* ")" | "(" expr ")"
//! ```

use super::ast::*;
use super::lexer::{Token, TokenKind, lex};
use crate::diag::{Diagnostic, Diagnostics};
use crate::source::{SourceFile, Span};

/// Words that start items or have a fixed meaning; they cannot name a state, param, ...
pub const KEYWORDS: &[&str] = &[
    "model",
    "param",
    "const",
    "state",
    "input",
    "let",
    "der",
    "output",
    "controller",
    "in",
    "true",
    "false",
    // Reserved for the Lagrangian front end and exogenous signals.
    "coords",
    "lagrangian",
    "force",
    "disturbance",
    // The operating point of the zero-dynamics check.
    "operating",
];

/// How deeply parentheses and operators may nest before the parser gives up on an
/// expression; deeper input would only come from a generator gone wrong, and must not
/// overflow the stack.
const MAX_DEPTH: u32 = 200;

/// Parses a whole file. Problems are reported to `diags`; the tree holds what did parse.
pub fn parse(file: &SourceFile, diags: &mut Diagnostics) -> File {
    let tokens = lex(&file.text, diags);
    let mut parser = Parser { text: &file.text, tokens, pos: 0, nesting: 0, depth: 0, diags, item_failed: false };
    parser.file()
}

/// Parses one expression (the whole text); used to read expressions given on a command
/// line and to check that printed expressions read back.
pub fn parse_expr(text: &str, diags: &mut Diagnostics) -> Expr {
    let tokens = lex(text, diags);
    let mut parser = Parser { text, tokens, pos: 0, nesting: 1, depth: 0, diags, item_failed: false };
    let expr = parser.expr();
    if !parser.item_failed && parser.peek().kind != TokenKind::Eof {
        let token = parser.peek();
        parser
            .error(Diagnostic::error("unexpected input after the expression").at(token.span, "expected the end here"));
    }
    expr
}

struct Parser<'a> {
    text: &'a str,
    tokens: Vec<Token>,
    pos: usize,
    /// Depth of `(` and `[`: inside them newlines are not item ends.
    nesting: u32,
    /// Recursion depth of the expression parser.
    depth: u32,
    diags: &'a mut Diagnostics,
    /// The current item already reported an error: skip the rest of its line quietly.
    item_failed: bool,
}

type Parsed<T> = Result<T, ()>;

impl<'a> Parser<'a> {
    fn file(&mut self) -> File {
        let mut items = Vec::new();
        loop {
            self.skip_separators();
            if self.peek().kind == TokenKind::Eof {
                break;
            }
            self.item_failed = false;
            let start = self.peek().span;
            match self.item() {
                Ok(_) if self.item_failed => self.skip_line(),
                Ok(kind) => {
                    let span = start.to(self.previous_span());
                    if self.at_item_end() {
                        items.push(Item { kind, span });
                    } else {
                        let token = self.peek();
                        self.error(
                            Diagnostic::error(format!("expected end of line, found {}", self.describe(token)))
                                .at(token.span, "expected the item to end here")
                                .help("put each item on its own line, or separate items with `;`"),
                        );
                        self.skip_line();
                    }
                }
                Err(()) => self.skip_line(),
            }
        }
        File { items }
    }

    fn item(&mut self) -> Parsed<ItemKind> {
        let token = self.peek();
        if token.kind != TokenKind::Ident {
            return self.fail(
                Diagnostic::error(format!("expected an item, found {}", self.describe(token)))
                    .at(token.span, "an item starts with a keyword")
                    .help(ITEM_HELP),
            );
        }
        match self.slice(token.span) {
            "model" => {
                self.bump();
                let name = self.ident("the model's name")?;
                let title = if self.peek().kind == TokenKind::Str { Some(self.string()) } else { None };
                Ok(ItemKind::Model { name, title })
            }
            "param" => {
                self.bump();
                let (name, value) = self.definition("parameter")?;
                Ok(ItemKind::Param { name, value })
            }
            "const" => {
                self.bump();
                let (name, value) = self.definition("constant")?;
                Ok(ItemKind::Const { name, value })
            }
            "let" => {
                self.bump();
                let (name, value) = self.definition("name")?;
                Ok(ItemKind::Let { name, value })
            }
            "output" => {
                self.bump();
                let (name, value) = self.definition("output")?;
                Ok(ItemKind::Output { name, value })
            }
            "state" => {
                self.bump();
                Ok(ItemKind::State(self.declarations("state")?))
            }
            "input" => {
                self.bump();
                Ok(ItemKind::Input(self.declarations("input")?))
            }
            "disturbance" => {
                self.bump();
                Ok(ItemKind::Disturbance(self.declarations("disturbance")?))
            }
            "der" => {
                self.bump();
                self.expect(TokenKind::LParen, "`(` after `der`", "write `der(state) = ...`")?;
                self.nesting += 1;
                let state = self.ident("a state's name");
                self.nesting -= 1;
                let state = state?;
                self.expect(TokenKind::RParen, "`)`", "`der` takes one state: `der(state) = ...`")?;
                self.expect(TokenKind::Equals, "`=`", "write `der(state) = ...`")?;
                let value = self.expr();
                Ok(ItemKind::Der { state, value })
            }
            "controller" => self.controller(),
            "coords" => {
                self.bump();
                Ok(ItemKind::Coords(self.declarations("coordinate")?))
            }
            "lagrangian" => self.lagrangian(),
            "operating" => {
                self.bump();
                let values = self.state_values()?;
                let trim = self.peek_word("trim").then(|| self.bump_token().span);
                Ok(ItemKind::Operating { values, trim })
            }
            word if is_vector_name(word) && self.peek_at(1).kind == TokenKind::Equals => {
                let name = self.ident("a vector name")?;
                self.bump(); // `=`
                let elements = self.list("`[` to start the vector")?;
                Ok(ItemKind::Vector { name, elements })
            }
            word => {
                let mut d = Diagnostic::error(format!("expected an item, found `{word}`"))
                    .at(token.span, "not a keyword that starts an item")
                    .help(ITEM_HELP);
                if let Some(keyword) = crate::check::nearest(word, ITEM_KEYWORDS.iter().copied()) {
                    d = d.help(format!("did you mean `{keyword}`?"));
                } else if self.peek_at(1).kind == TokenKind::LParen {
                    d = d.help("a state's equation is written `der(state) = ...`");
                }
                self.fail(d)
            }
        }
    }

    /// `NAME = expr`
    fn definition(&mut self, what: &str) -> Parsed<(Ident, Expr)> {
        let name = self.ident(&format!("the {what}'s name"))?;
        self.expect(TokenKind::Equals, "`=`", &format!("a {what} is defined as `{} = ...`", name.name))?;
        Ok((name, self.expr()))
    }

    /// `NAME ("in" "[" expr "," expr "]")? ("," ...)*`
    fn declarations(&mut self, what: &str) -> Parsed<Vec<Decl>> {
        let mut decls = Vec::new();
        loop {
            let name = self.ident(&format!("a {what}'s name"))?;
            let range = if self.peek_word("in") {
                self.bump();
                let open = self.peek().span;
                let bounds = self.list("`[` to start the interval")?;
                match <[Expr; 2]>::try_from(bounds) {
                    Ok([lo, hi]) => Some((lo, hi)),
                    Err(bounds) => {
                        let span = bounds.iter().fold(open, |s, b| s.to(b.span));
                        return self.fail(
                            Diagnostic::error(format!("an interval has two bounds, found {}", bounds.len()))
                                .at(span, "expected `[lower, upper]`"),
                        );
                    }
                }
            } else {
                None
            };
            decls.push(Decl { name, range });
            if self.peek().kind != TokenKind::Comma {
                return Ok(decls);
            }
            self.bump();
        }
    }

    /// `NAME'? "=" expr ("," NAME'? "=" expr)*`, the values of an `operating` line.
    fn state_values(&mut self) -> Parsed<Vec<StateValue>> {
        let mut values = Vec::new();
        loop {
            let mut state = self.ident("a state's name")?;
            if self.peek().kind == TokenKind::Prime {
                let prime = self.bump_token();
                state = Ident { name: format!("{}'", state.name), span: state.span.to(prime.span) };
            }
            self.expect(
                TokenKind::Equals,
                "`=`",
                &format!("the operating point is written `operating {} = value, ...`", state.name),
            )?;
            let value = self.expr();
            if self.item_failed {
                return Err(());
            }
            values.push(StateValue { state, value });
            if self.peek().kind != TokenKind::Comma {
                return Ok(values);
            }
            self.bump();
        }
    }

    /// `controller NAME : KIND { key = value (; | newline) ... }`
    fn controller(&mut self) -> Parsed<ItemKind> {
        self.bump();
        let name = self.ident("the controller's name")?;
        self.expect(TokenKind::Colon, "`:`", "write `controller NAME : KIND { ... }`")?;
        let kind = self.ident("the controller's kind (`fl`, `sta` or `pid`)")?;
        self.expect(TokenKind::LBrace, "`{`", "the settings go in braces: `{ key = value }`")?;
        let entries = self.block_entries(name.span, "controller", "the setting", Parser::entry)?;
        Ok(ItemKind::Controller { name, kind, entries })
    }

    /// `lagrangian { L = expr (; | newline) force NAME = expr ... }`
    fn lagrangian(&mut self) -> Parsed<ItemKind> {
        let keyword = self.ident_token();
        self.expect(TokenKind::LBrace, "`{`", "write `lagrangian { L = ...; force q = ... }`")?;
        let entries = self.block_entries(keyword.span, "lagrangian", "the line", Parser::lagrangian_entry)?;
        Ok(ItemKind::Lagrangian { keyword, entries })
    }

    /// The entries of a `{ ... }` block after its `{`, through its `}`: one per line or
    /// `;`. An entry with an error is reported and skipped; the block goes on.
    fn block_entries<E>(
        &mut self,
        start: Span,
        block: &str,
        what: &str,
        entry: fn(&mut Self) -> Parsed<E>,
    ) -> Parsed<Vec<E>> {
        let mut entries = Vec::new();
        loop {
            self.skip_separators();
            match self.peek().kind {
                TokenKind::RBrace => {
                    self.bump();
                    return Ok(entries);
                }
                TokenKind::Eof => {
                    let span = self.peek().span;
                    return self.fail(
                        Diagnostic::error(format!("this {block} block is not closed"))
                            .at(span, "expected `}`")
                            .also(start, "the block starts here"),
                    );
                }
                // A line that starts an item: the block's `}` is missing before it.
                TokenKind::Ident if ITEM_KEYWORDS.contains(&self.slice(self.tokens[self.pos].span)) => {
                    let span = self.peek().span;
                    self.item_failed = false;
                    return self.fail(
                        Diagnostic::error(format!("this {block} block is not closed"))
                            .at(span, "expected `}` before this item")
                            .also(start, "the block starts here"),
                    );
                }
                _ => {}
            }
            let failed = self.item_failed;
            self.item_failed = false;
            match entry(self) {
                Ok(e) if self.at_entry_end() => entries.push(e),
                Ok(_) => {
                    let token = self.peek();
                    self.error(
                        Diagnostic::error(format!("expected the end of {what}, found {}", self.describe(token)))
                            .at(token.span, "expected `;`, a new line or `}`"),
                    );
                    self.skip_entry();
                }
                Err(()) => self.skip_entry(),
            }
            self.item_failed |= failed;
        }
    }

    fn lagrangian_entry(&mut self) -> Parsed<LagrangianEntry> {
        if self.peek_word("force") {
            self.bump();
            let coord = self.ident("a coordinate's name")?;
            self.expect(TokenKind::Equals, "`=`", &format!("a force is written `force {} = ...`", coord.name))?;
            return Ok(LagrangianEntry::Force { coord, value: self.expr() });
        }
        let token = self.peek();
        if token.kind == TokenKind::Ident && self.slice(token.span) == "L" {
            let name = self.ident_token();
            self.expect(TokenKind::Equals, "`=`", "the Lagrangian is written `L = ...`")?;
            return Ok(LagrangianEntry::Lagrangian { name, value: self.expr() });
        }
        self.fail(
            Diagnostic::error(format!("expected `L = ...` or `force ...`, found {}", self.describe(token)))
                .at(token.span, "not a line of a lagrangian block")
                .help("a lagrangian block holds `L = ...` (kinetic minus potential energy) and `force q = ...` per coordinate"),
        )
    }

    /// The current token, a name, taken as it is (keywords included).
    fn ident_token(&mut self) -> Ident {
        let token = self.bump_token();
        Ident { name: self.slice(token.span).to_string(), span: token.span }
    }

    fn entry(&mut self) -> Parsed<Entry> {
        let mut key = vec![self.ident("a setting's name")?];
        while self.peek().kind == TokenKind::Dot {
            self.bump();
            key.push(self.ident("a name after `.`")?);
        }
        self.expect(TokenKind::Equals, "`=`", "a setting is written `key = value`")?;
        let token = self.peek();
        let value = match (token.kind, self.slice(token.span)) {
            (TokenKind::Ident, word @ ("true" | "false")) => {
                self.bump();
                Value::Bool(word == "true", token.span)
            }
            (TokenKind::LBracket, _) => {
                let elements = self.list("`[`")?;
                Value::List(elements, token.span.to(self.previous_span()))
            }
            _ => Value::Expr(self.expr()),
        };
        Ok(Entry { key, value })
    }

    /// `"[" expr ("," expr)* "]"`
    fn list(&mut self, expected: &str) -> Parsed<Vec<Expr>> {
        self.expect(TokenKind::LBracket, expected, "a list is written `[a, b, ...]`")?;
        self.nesting += 1;
        let result = self.list_rest();
        self.nesting -= 1;
        result
    }

    fn list_rest(&mut self) -> Parsed<Vec<Expr>> {
        let mut elements = Vec::new();
        if self.peek().kind == TokenKind::RBracket {
            self.bump();
            return Ok(elements);
        }
        loop {
            elements.push(self.expr());
            if self.item_failed {
                return Err(());
            }
            let token = self.peek();
            match token.kind {
                TokenKind::Comma => self.bump(),
                TokenKind::RBracket => {
                    self.bump();
                    return Ok(elements);
                }
                _ => {
                    return self.fail(
                        Diagnostic::error(format!("expected `,` or `]`, found {}", self.describe(token)))
                            .at(token.span, "expected `,` or `]`"),
                    );
                }
            }
        }
    }

    // ---- expressions ----

    /// Parses an expression. On a syntax error it reports once, returns an `Error` node and
    /// marks the item as failed.
    fn expr(&mut self) -> Expr {
        let start = self.peek().span;
        match self.sum() {
            Ok(e) => e,
            Err(()) => Expr { kind: ExprKind::Error, span: start.to(self.previous_span()) },
        }
    }

    fn sum(&mut self) -> Parsed<Expr> {
        self.deeper(|p| {
            let first = p.product()?;
            let mut terms = Vec::new();
            while let Some(op) = p.continued_operator(&[TokenKind::Plus, TokenKind::Minus]) {
                terms.push((op == TokenKind::Minus, p.product()?));
            }
            Ok(chain(first, terms, ExprKind::Sum))
        })
    }

    fn product(&mut self) -> Parsed<Expr> {
        let first = self.unary()?;
        let mut factors = Vec::new();
        while let Some(op) = self.continued_operator(&[TokenKind::Star, TokenKind::Slash]) {
            let (star, next) = (self.tokens[self.pos - 1].span, self.peek().span);
            let adjacent = star.end == next.start && self.slice(star) == "*";
            if op == TokenKind::Star && self.peek().kind == TokenKind::Star && adjacent {
                return self.fail(
                    Diagnostic::error("`**` is not an operator here")
                        .at(Span::new(star.start as usize, next.end as usize), "not an operator")
                        .help("powers are written `x^2`"),
                );
            }
            factors.push((op == TokenKind::Slash, self.unary()?));
        }
        Ok(chain(first, factors, ExprKind::Product))
    }

    fn unary(&mut self) -> Parsed<Expr> {
        let token = self.peek();
        match token.kind {
            TokenKind::Minus | TokenKind::Plus => {
                self.bump();
                let operand = self.deeper(Parser::unary)?;
                let span = token.span.to(operand.span);
                if token.kind == TokenKind::Plus {
                    Ok(Expr { kind: operand.kind, span })
                } else {
                    Ok(Expr { kind: ExprKind::Neg(Box::new(operand)), span })
                }
            }
            _ => self.power(),
        }
    }

    fn power(&mut self) -> Parsed<Expr> {
        let base = self.postfix()?;
        if self.continued_operator(&[TokenKind::Caret]).is_some() {
            let exponent = self.deeper(Parser::unary)?;
            let span = base.span.to(exponent.span);
            return Ok(Expr { kind: ExprKind::Pow(Box::new(base), Box::new(exponent)), span });
        }
        Ok(base)
    }

    fn postfix(&mut self) -> Parsed<Expr> {
        let atom = self.atom()?;
        if self.peek().kind == TokenKind::Prime {
            let prime = self.bump_token();
            return match atom.kind {
                ExprKind::Name(name) => Ok(Expr { kind: ExprKind::Rate(name), span: atom.span.to(prime.span) }),
                _ => self.fail(
                    Diagnostic::error("only a name can have a rate mark")
                        .at(prime.span, "`'` marks the rate of a coordinate, as in `theta1'`"),
                ),
            };
        }
        Ok(atom)
    }

    fn atom(&mut self) -> Parsed<Expr> {
        let token = self.peek();
        let text = self.slice(token.span).to_string();
        match token.kind {
            TokenKind::Number => {
                self.bump();
                Ok(Expr { kind: ExprKind::Number(text), span: token.span })
            }
            TokenKind::Imaginary => {
                self.bump();
                let digits = text.trim_end_matches('i').to_string();
                Ok(Expr { kind: ExprKind::Imaginary(digits), span: token.span })
            }
            TokenKind::Ident if KEYWORDS.contains(&text.as_str()) => self.fail(
                Diagnostic::error(format!("expected an expression, found the keyword `{text}`"))
                    .at(token.span, "a keyword cannot be used as a value"),
            ),
            TokenKind::Ident => {
                self.bump();
                if self.peek().kind != TokenKind::LParen {
                    return Ok(Expr { kind: ExprKind::Name(text), span: token.span });
                }
                self.bump();
                self.nesting += 1;
                let args = self.arguments();
                self.nesting -= 1;
                let args = args?;
                let span = token.span.to(self.previous_span());
                Ok(Expr { kind: ExprKind::Call(Ident { name: text, span: token.span }, args), span })
            }
            TokenKind::LParen => {
                let open = token;
                self.bump();
                self.nesting += 1;
                let inner = self.sum();
                let close = inner.and_then(|inner| {
                    let token = self.peek();
                    if token.kind != TokenKind::RParen {
                        return self.fail(
                            Diagnostic::error(format!("expected `)`, found {}", self.describe(token)))
                                .at(token.span, "expected `)`")
                                .also(open.span, "to close this `(`"),
                        );
                    }
                    self.bump();
                    Ok(inner)
                });
                self.nesting -= 1;
                let inner = close?;
                Ok(Expr { kind: inner.kind, span: token.span.to(self.previous_span()) })
            }
            _ => {
                let mut d = Diagnostic::error(format!("expected an expression, found {}", self.describe(token)))
                    .at(token.span, "expected a number, a name, `(` or `-`");
                if token.kind == TokenKind::Star && self.pos > 0 && self.tokens[self.pos - 1].kind == TokenKind::Star {
                    d = d.help("powers are written `x^2`");
                }
                self.fail(d)
            }
        }
    }

    /// The arguments of a call, after its `(`, through the `)`.
    fn arguments(&mut self) -> Parsed<Vec<Expr>> {
        let mut args = Vec::new();
        if self.peek().kind == TokenKind::RParen {
            self.bump();
            return Ok(args);
        }
        loop {
            args.push(self.sum()?);
            let token = self.peek();
            match token.kind {
                TokenKind::Comma => self.bump(),
                TokenKind::RParen => {
                    self.bump();
                    return Ok(args);
                }
                _ => {
                    return self.fail(
                        Diagnostic::error(format!("expected `,` or `)`, found {}", self.describe(token)))
                            .at(token.span, "expected `,` or `)` in the argument list"),
                    );
                }
            }
        }
    }

    /// Runs `f` one level deeper, refusing input nested beyond [`MAX_DEPTH`].
    fn deeper<T>(&mut self, f: impl FnOnce(&mut Self) -> Parsed<T>) -> Parsed<T> {
        if self.depth >= MAX_DEPTH {
            let span = self.peek().span;
            return self.fail(
                Diagnostic::error("expression nested too deeply")
                    .at(span, format!("more than {MAX_DEPTH} levels of nesting"))
                    .help("name parts of it with `let`"),
            );
        }
        self.depth += 1;
        let result = f(self);
        self.depth -= 1;
        result
    }

    /// If the next token is one of `ops`, possibly at the start of the next line (a line
    /// that starts with an operator continues the expression), consumes it.
    fn continued_operator(&mut self, ops: &[TokenKind]) -> Option<TokenKind> {
        let mut i = self.pos;
        while self.tokens[i].kind == TokenKind::Newline {
            i += 1;
        }
        let kind = self.tokens[i].kind;
        if ops.contains(&kind) {
            self.pos = i + 1;
            // A trailing operator continues the expression on the next line, unless that
            // line starts an item (then the operator is missing its operand).
            let mut j = self.pos;
            while self.tokens[j].kind == TokenKind::Newline {
                j += 1;
            }
            let next = self.tokens[j];
            if !(next.kind == TokenKind::Ident && ITEM_KEYWORDS.contains(&self.slice(next.span))) {
                self.pos = j;
            }
            Some(kind)
        } else {
            None
        }
    }

    // ---- tokens ----

    /// The next token; inside brackets, and after an operator, newlines are skipped.
    fn peek(&mut self) -> Token {
        if self.nesting > 0 {
            while self.tokens[self.pos].kind == TokenKind::Newline {
                self.pos += 1;
            }
        }
        self.tokens[self.pos]
    }

    fn peek_at(&mut self, ahead: usize) -> Token {
        self.peek();
        self.tokens[(self.pos + ahead).min(self.tokens.len() - 1)]
    }

    fn peek_word(&mut self, word: &str) -> bool {
        let token = self.peek();
        token.kind == TokenKind::Ident && self.slice(token.span) == word
    }

    fn bump(&mut self) {
        self.bump_token();
    }

    fn bump_token(&mut self) -> Token {
        let token = self.peek();
        if token.kind != TokenKind::Eof {
            self.pos += 1;
        }
        token
    }

    fn previous_span(&self) -> Span {
        self.tokens[..self.pos].iter().rev().find(|t| t.kind != TokenKind::Newline).map(|t| t.span).unwrap_or_default()
    }

    fn slice(&self, span: Span) -> &'a str {
        &self.text[span.range()]
    }

    fn describe(&self, token: Token) -> String {
        match token.kind {
            TokenKind::Ident | TokenKind::Number | TokenKind::Imaginary => format!("`{}`", self.slice(token.span)),
            kind => kind.describe().to_string(),
        }
    }

    fn ident(&mut self, expected: &str) -> Parsed<Ident> {
        let token = self.peek();
        let name = self.slice(token.span).to_string();
        if token.kind != TokenKind::Ident {
            return self.fail(
                Diagnostic::error(format!("expected {expected}, found {}", self.describe(token)))
                    .at(token.span, format!("expected {expected}")),
            );
        }
        if KEYWORDS.contains(&name.as_str()) {
            return self.fail(
                Diagnostic::error(format!("expected {expected}, found the keyword `{name}`"))
                    .at(token.span, "a keyword cannot be used as a name")
                    .help(format!("choose another name, such as `{name}_`")),
            );
        }
        self.bump();
        Ok(Ident { name, span: token.span })
    }

    fn string(&mut self) -> String {
        let token = self.bump_token();
        let raw = self.slice(token.span);
        let inner = raw.strip_prefix('"').unwrap_or(raw);
        let inner = inner.strip_suffix('"').unwrap_or(inner);
        let mut out = String::new();
        let mut chars = inner.chars();
        while let Some(c) = chars.next() {
            if c == '\\' {
                match chars.next() {
                    Some('n') => out.push('\n'),
                    Some('t') => out.push('\t'),
                    Some(other) => out.push(other),
                    None => {}
                }
            } else {
                out.push(c);
            }
        }
        out
    }

    fn expect(&mut self, kind: TokenKind, expected: &str, help: &str) -> Parsed<()> {
        let token = self.peek();
        if token.kind == kind {
            self.bump();
            return Ok(());
        }
        self.fail(
            Diagnostic::error(format!("expected {expected}, found {}", self.describe(token)))
                .at(token.span, format!("expected {expected}"))
                .help(help),
        )
    }

    fn at_item_end(&mut self) -> bool {
        matches!(self.peek().kind, TokenKind::Newline | TokenKind::Semicolon | TokenKind::Eof)
    }

    fn at_entry_end(&mut self) -> bool {
        matches!(self.peek().kind, TokenKind::Newline | TokenKind::Semicolon | TokenKind::RBrace | TokenKind::Eof)
    }

    fn skip_separators(&mut self) {
        while matches!(self.tokens[self.pos].kind, TokenKind::Newline | TokenKind::Semicolon) {
            self.pos += 1;
        }
    }

    /// After an error: skip to the end of the line (and out of any open brackets).
    fn skip_line(&mut self) {
        self.nesting = 0;
        while !matches!(self.tokens[self.pos].kind, TokenKind::Newline | TokenKind::Semicolon | TokenKind::Eof) {
            self.pos += 1;
        }
    }

    /// After an error in a controller setting: skip to the next setting or the block's end.
    fn skip_entry(&mut self) {
        self.nesting = 0;
        while !matches!(
            self.tokens[self.pos].kind,
            TokenKind::Newline | TokenKind::Semicolon | TokenKind::RBrace | TokenKind::Eof
        ) {
            self.pos += 1;
        }
    }

    /// Reports an error for the current item (only the first one per item).
    fn error(&mut self, diagnostic: Diagnostic) {
        if !self.item_failed {
            self.diags.push(diagnostic);
        }
        self.item_failed = true;
    }

    fn fail<T>(&mut self, diagnostic: Diagnostic) -> Parsed<T> {
        self.error(diagnostic);
        Err(())
    }
}

const ITEM_KEYWORDS: &[&str] = &[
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
    "operating",
];

const ITEM_HELP: &str = "items are `model`, `param`, `const`, `state`, `input`, `disturbance`, `let`, `der(...) =`, `f = [...]`, `g = [...]`, `coords`, `lagrangian { ... }`, `output`, `operating` and `controller`";

/// `first` alone, or the flat chain of `first` and `rest` (a sum or a product).
fn chain(first: Expr, rest: Vec<(bool, Expr)>, kind: fn(Vec<(bool, Expr)>) -> ExprKind) -> Expr {
    if rest.is_empty() {
        return first;
    }
    let span = rest.iter().fold(first.span, |s, (_, e)| s.to(e.span));
    let mut items = Vec::with_capacity(rest.len() + 1);
    items.push((false, first));
    items.extend(rest);
    Expr { kind: kind(items), span }
}

/// `f`, `g`, or `g` followed by digits (the input vector fields `g1`, `g2`, ...).
fn is_vector_name(word: &str) -> bool {
    word == "f" || word.strip_prefix('g').is_some_and(|d| d.is_empty() || d.bytes().all(|b| b.is_ascii_digit()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check::parse_expression;
    use crate::sym::Exprs;

    /// `a` and `b` parse to the same canonical expression.
    #[track_caller]
    fn same(a: &str, b: &str) {
        let mut ex = Exprs::new();
        for name in ["x", "y", "z"] {
            ex.symbol(name);
        }
        let pa = parse_expression(&mut ex, a).unwrap();
        let pb = parse_expression(&mut ex, b).unwrap();
        assert_eq!(pa, pb, "`{a}` is `{}`, `{b}` is `{}`", ex.print(pa), ex.print(pb));
    }

    #[test]
    fn precedence_and_associativity() {
        same("-x^2", "-(x^2)");
        same("x^y^z", "x^(y^z)");
        same("2^-1", "0.5");
        same("x - y - z", "x - (y + z)");
        same("x/y/z", "x/(y*z)");
        same("x/y*z", "(x/y)*z");
        same("-x*y", "-(x*y)");
        same("x^-y", "1/x^y");
        same("--x", "x");
        same("+x", "x");
    }

    fn parse_file(text: &str) -> (File, Diagnostics) {
        let mut diags = Diagnostics::default();
        let file = parse(&SourceFile::new("t.lie", text), &mut diags);
        (file, diags)
    }

    #[test]
    fn long_expressions_continue_over_lines() {
        let (file, diags) = parse_file("der(x) = a +\n  b\n  - c\nlet k = (1 +\n 2)\nf = [1,\n 2]\n");
        assert!(diags.is_empty(), "{diags:?}");
        assert_eq!(file.items.len(), 3);
    }

    #[test]
    fn controller_blocks_keep_their_settings() {
        let text = "controller ism : sta { integral = true; surface = (s^2 + 2*1.5*20*s + 20^2)^2\n W = 2789600; a = 7000\n poles = [-20, -63+45.9i]; poly.y1 = s + 1 }";
        let (file, diags) = parse_file(text);
        assert!(diags.is_empty(), "{diags:?}");
        let ItemKind::Controller { name, kind, entries } = &file.items[0].kind else { panic!("{:?}", file.items) };
        assert_eq!((name.name.as_str(), kind.name.as_str()), ("ism", "sta"));
        let keys: Vec<String> = entries.iter().map(Entry::key_name).collect();
        assert_eq!(keys, ["integral", "surface", "W", "a", "poles", "poly.y1"]);
        assert!(matches!(entries[0].value, Value::Bool(true, _)));
        let Value::List(poles, _) = &entries[4].value else { panic!() };
        assert_eq!(poles.len(), 2);
        assert!(matches!(&poles[1].kind, ExprKind::Sum(t) if matches!(t[1].1.kind, ExprKind::Imaginary(_))));
    }

    #[test]
    fn lagrangian_blocks_keep_their_entries() {
        let text = "coords theta1, theta2 in [-1, 1]\nlagrangian {\n  L = J/2*theta1'^2 +\n    k*theta2'^2\n  force theta1 = V - b*theta1' // c\n  force theta2 = 0; }\nlagrangian { L = q'^2; force q = u }";
        let (file, diags) = parse_file(text);
        assert!(diags.is_empty(), "{diags:?}");
        let ItemKind::Coords(coords) = &file.items[0].kind else { panic!("{:?}", file.items) };
        assert_eq!(coords.len(), 2);
        assert!(coords[1].range.is_some());
        for (item, count) in file.items[1..].iter().zip([3, 2]) {
            let ItemKind::Lagrangian { entries, .. } = &item.kind else { panic!("{item:?}") };
            assert_eq!(entries.len(), count);
            assert!(matches!(entries[0], LagrangianEntry::Lagrangian { .. }));
            assert!(matches!(entries[1], LagrangianEntry::Force { .. }));
        }
    }

    #[test]
    fn operating_lines_name_states_and_rates() {
        let (file, diags) = parse_file("operating theta1 = pi/2, theta1' = -k*2, z = 0\n");
        assert!(diags.is_empty(), "{diags:?}");
        let ItemKind::Operating { values, trim: None } = &file.items[0].kind else { panic!("{:?}", file.items) };
        let names: Vec<&str> = values.iter().map(|v| v.state.name.as_str()).collect();
        assert_eq!(names, ["theta1", "theta1'", "z"]);
        assert_eq!(values[1].state.span, Span::new(25, 32));
        let (_, diags) = parse_file("operating\noperating x 1\nlet operating = 1\n");
        assert_eq!(diags.len(), 3, "{diags:?}");
        let (file, diags) = parse_file("operating h1 = 12.4, h2 = 12.7 trim\n");
        assert!(diags.is_empty(), "{diags:?}");
        assert!(matches!(&file.items[0].kind, ItemKind::Operating { values, trim: Some(_) } if values.len() == 2));
    }

    #[test]
    fn errors_are_reported_per_line_and_parsing_goes_on() {
        let (file, diags) = parse_file("param a = \nparam b = 2\nstate x y\ninput u in [1]\nlet c = 3\n");
        assert_eq!(diags.len(), 3, "{diags:?}");
        assert_eq!(file.items.len(), 2);
    }
}
