//! The expressions of an equation plant: a small parser into a tree, parsed once when the
//! topology is read (and again, from the same text, by an agent that receives the plant),
//! then evaluated at every stage with no allocation.
//!
//! Grammar, loosest binding first: `+ -` (left to right), `* /` (left to right), unary `-`
//! and `+`, `^` (right to left, binding tighter than unary minus: `-x^2 = -(x^2)`), then
//! numbers, names, `name(expr)` calls and parentheses. Each operation is the one f64
//! operation it names, applied in the order written, so `x2 - x2*x2*x2/3` computes exactly
//! what the Rust expression `x2 - x2 * x2 * x2 / 3.0` does; `^` is [`f64::powf`].

use std::fmt;

/// What a name in an expression stands for, resolved while parsing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Var {
    /// A state component, by index.
    State(usize),
    /// An input channel `u` (q = 1) or `u<k>`, 0-based.
    Input(usize),
    /// A disturbance channel `d` or `d<k>`, 0-based.
    Disturbance(usize),
    /// The time `t`.
    Time,
}

/// A function of one argument.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Func {
    Sin,
    Cos,
    Tan,
    Exp,
    Log,
    Sqrt,
    Abs,
    Tanh,
}

/// The function names, in the order messages list them.
pub const FUNCTIONS: &[&str] = &["sin", "cos", "tan", "exp", "log", "sqrt", "abs", "tanh"];

/// Why `name` cannot name a value of an equation plant or edge in general: it is not an
/// identifier, or it is a function's name (each adds its own reserved names).
pub fn identifier_problem(name: &str) -> Option<String> {
    let mut chars = name.chars();
    let ident = chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_');
    if !ident {
        return Some(format!(
            "expected a name of letters, digits and `_` starting with a letter, found `{name}`"
        ));
    }
    if FUNCTIONS.contains(&name) {
        return Some(format!("`{name}` is a function, so it cannot name a value"));
    }
    None
}

impl Func {
    fn named(name: &str) -> Option<Self> {
        Some(match name {
            "sin" => Self::Sin,
            "cos" => Self::Cos,
            "tan" => Self::Tan,
            "exp" => Self::Exp,
            "log" => Self::Log,
            "sqrt" => Self::Sqrt,
            "abs" => Self::Abs,
            "tanh" => Self::Tanh,
            _ => return None,
        })
    }

    #[inline]
    fn apply(self, v: f64) -> f64 {
        match self {
            Self::Sin => v.sin(),
            Self::Cos => v.cos(),
            Self::Tan => v.tan(),
            Self::Exp => v.exp(),
            Self::Log => v.ln(),
            Self::Sqrt => v.sqrt(),
            Self::Abs => v.abs(),
            Self::Tanh => v.tanh(),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
}

/// A parsed expression. Parameters are already their numbers.
#[derive(Clone, Debug, PartialEq)]
pub enum Expr {
    Num(f64),
    Var(Var),
    Neg(Box<Expr>),
    Bin(BinOp, Box<Expr>, Box<Expr>),
    Call(Func, Box<Expr>),
}

/// The values a stage evaluation reads.
pub struct Env<'a> {
    pub x: &'a [f64],
    pub u: &'a [f64],
    pub d: &'a [f64],
    pub t: f64,
}

impl Expr {
    #[inline]
    pub fn eval(&self, env: &Env<'_>) -> f64 {
        match self {
            Self::Num(v) => *v,
            Self::Var(Var::State(k)) => env.x[*k],
            Self::Var(Var::Input(k)) => env.u[*k],
            Self::Var(Var::Disturbance(k)) => env.d[*k],
            Self::Var(Var::Time) => env.t,
            Self::Neg(e) => -e.eval(env),
            Self::Bin(op, a, b) => {
                let (a, b) = (a.eval(env), b.eval(env));
                match op {
                    BinOp::Add => a + b,
                    BinOp::Sub => a - b,
                    BinOp::Mul => a * b,
                    BinOp::Div => a / b,
                    BinOp::Pow => a.powf(b),
                }
            }
            Self::Call(f, e) => f.apply(e.eval(env)),
        }
    }

    /// Whether any name of the expression is one `pred` accepts.
    pub fn uses(&self, pred: &impl Fn(Var) -> bool) -> bool {
        match self {
            Self::Num(_) => false,
            Self::Var(v) => pred(*v),
            Self::Neg(e) | Self::Call(_, e) => e.uses(pred),
            Self::Bin(_, a, b) => a.uses(pred) || b.uses(pred),
        }
    }
}

/// What a name means to the caller: a variable, a number (a parameter), or why not.
pub enum Meaning {
    Var(Var),
    Value(f64),
    /// Not known: the message (what was expected, a suggestion).
    Unknown(String),
}

/// Why an expression was refused: the byte offset inside the expression text and the reason.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{message} (at character {} of the expression)", .column)]
pub struct ExprError {
    /// Byte offset of the problem inside the expression.
    pub offset: usize,
    /// 1-based character position of the problem inside the expression.
    pub column: usize,
    pub message: String,
}

/// Parses `text`, resolving every name through `resolve`.
pub fn parse(text: &str, resolve: &dyn Fn(&str) -> Meaning) -> Result<Expr, ExprError> {
    let tokens = lex(text)?;
    let mut p = Parser {
        text,
        tokens,
        at: 0,
        resolve,
    };
    if p.tokens.is_empty() {
        return Err(p.error(0, "expected an expression, found an empty string".into()));
    }
    let e = p.sum()?;
    if let Some(t) = p.peek() {
        let (offset, what) = (t.offset, t.kind.to_string());
        let message = if t.kind == Tok::Close {
            "unmatched `)`".to_string()
        } else {
            format!("expected an operator (`+`, `-`, `*`, `/`, `^`) or the end, found {what}")
        };
        return Err(p.error(offset, message));
    }
    Ok(e)
}

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Num(f64),
    Name(String),
    Op(char),
    Open,
    Close,
}

impl fmt::Display for Tok {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Tok::Num(v) => write!(f, "the number `{v}`"),
            Tok::Name(n) => write!(f, "`{n}`"),
            Tok::Op(c) => write!(f, "`{c}`"),
            Tok::Open => f.write_str("`(`"),
            Tok::Close => f.write_str("`)`"),
        }
    }
}

struct Token {
    kind: Tok,
    offset: usize,
}

fn column(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].chars().count() + 1
}

fn lex(text: &str) -> Result<Vec<Token>, ExprError> {
    let bytes = text.as_bytes();
    let mut out = Vec::new();
    let mut k = 0;
    while k < bytes.len() {
        let c = bytes[k];
        let start = k;
        if c.is_ascii_whitespace() {
            k += 1;
            continue;
        }
        let kind = if c.is_ascii_digit() || c == b'.' {
            while k < bytes.len() && (bytes[k].is_ascii_digit() || bytes[k] == b'.') {
                k += 1;
            }
            if k < bytes.len() && (bytes[k] == b'e' || bytes[k] == b'E') {
                let mut j = k + 1;
                if j < bytes.len() && (bytes[j] == b'+' || bytes[j] == b'-') {
                    j += 1;
                }
                if j < bytes.len() && bytes[j].is_ascii_digit() {
                    k = j;
                    while k < bytes.len() && bytes[k].is_ascii_digit() {
                        k += 1;
                    }
                }
            }
            let s = &text[start..k];
            match s.parse::<f64>() {
                Ok(v) => Tok::Num(v),
                Err(_) => {
                    return Err(ExprError {
                        offset: start,
                        column: column(text, start),
                        message: format!("`{s}` is not a number"),
                    });
                }
            }
        } else if c.is_ascii_alphabetic() || c == b'_' {
            while k < bytes.len() && (bytes[k].is_ascii_alphanumeric() || bytes[k] == b'_') {
                k += 1;
            }
            Tok::Name(text[start..k].to_string())
        } else {
            k += 1;
            match c {
                b'+' | b'-' | b'*' | b'/' | b'^' => Tok::Op(c as char),
                b'(' => Tok::Open,
                b')' => Tok::Close,
                _ => {
                    let ch = text[start..].chars().next().unwrap_or('?');
                    return Err(ExprError {
                        offset: start,
                        column: column(text, start),
                        message: format!(
                            "unexpected character `{ch}` (expected numbers, names, `+ - * / ^`, parentheses)"
                        ),
                    });
                }
            }
        };
        out.push(Token {
            kind,
            offset: start,
        });
    }
    Ok(out)
}

struct Parser<'a> {
    text: &'a str,
    tokens: Vec<Token>,
    at: usize,
    resolve: &'a dyn Fn(&str) -> Meaning,
}

impl Parser<'_> {
    fn error(&self, offset: usize, message: String) -> ExprError {
        ExprError {
            offset,
            column: column(self.text, offset),
            message,
        }
    }

    fn peek(&self) -> Option<&Token> {
        self.tokens.get(self.at)
    }

    fn op(&self) -> Option<char> {
        match self.peek() {
            Some(Token {
                kind: Tok::Op(c), ..
            }) => Some(*c),
            _ => None,
        }
    }

    fn sum(&mut self) -> Result<Expr, ExprError> {
        let mut e = self.product()?;
        while let Some(c @ ('+' | '-')) = self.op() {
            self.at += 1;
            let rhs = self.product()?;
            let op = if c == '+' { BinOp::Add } else { BinOp::Sub };
            e = Expr::Bin(op, Box::new(e), Box::new(rhs));
        }
        Ok(e)
    }

    fn product(&mut self) -> Result<Expr, ExprError> {
        let mut e = self.unary()?;
        while let Some(c @ ('*' | '/')) = self.op() {
            self.at += 1;
            let rhs = self.unary()?;
            let op = if c == '*' { BinOp::Mul } else { BinOp::Div };
            e = Expr::Bin(op, Box::new(e), Box::new(rhs));
        }
        Ok(e)
    }

    fn unary(&mut self) -> Result<Expr, ExprError> {
        match self.op() {
            Some('-') => {
                self.at += 1;
                Ok(Expr::Neg(Box::new(self.unary()?)))
            }
            Some('+') => {
                self.at += 1;
                self.unary()
            }
            _ => self.power(),
        }
    }

    fn power(&mut self) -> Result<Expr, ExprError> {
        let base = self.atom()?;
        if self.op() == Some('^') {
            self.at += 1;
            let exponent = self.unary()?;
            return Ok(Expr::Bin(BinOp::Pow, Box::new(base), Box::new(exponent)));
        }
        Ok(base)
    }

    fn atom(&mut self) -> Result<Expr, ExprError> {
        let Some(tok) = self.tokens.get(self.at) else {
            let end = self.text.trim_end().len();
            return Err(self.error(
                end,
                "expected a number, a name or `(`, found the end of the expression".into(),
            ));
        };
        let offset = tok.offset;
        match tok.kind.clone() {
            Tok::Num(v) => {
                self.at += 1;
                Ok(Expr::Num(v))
            }
            Tok::Open => {
                self.at += 1;
                let e = self.sum()?;
                self.close(offset)?;
                Ok(e)
            }
            Tok::Name(name) => {
                self.at += 1;
                let call = matches!(
                    self.peek(),
                    Some(Token {
                        kind: Tok::Open,
                        ..
                    })
                );
                if call {
                    let Some(f) = Func::named(&name) else {
                        return Err(self.error(
                            offset,
                            format!(
                                "unknown function `{name}`: expected one of {}{}",
                                FUNCTIONS.join(", "),
                                suggestion(&name, FUNCTIONS.iter().copied())
                            ),
                        ));
                    };
                    let open = self.tokens[self.at].offset;
                    self.at += 1;
                    let arg = self.sum()?;
                    self.close(open)?;
                    return Ok(Expr::Call(f, Box::new(arg)));
                }
                if Func::named(&name).is_some() {
                    return Err(self.error(
                        offset,
                        format!("`{name}` is a function: expected `{name}(…)`"),
                    ));
                }
                match (self.resolve)(&name) {
                    Meaning::Var(v) => Ok(Expr::Var(v)),
                    Meaning::Value(v) => Ok(Expr::Num(v)),
                    Meaning::Unknown(message) => Err(self.error(offset, message)),
                }
            }
            other => Err(self.error(
                offset,
                format!("expected a number, a name or `(`, found {other}"),
            )),
        }
    }

    /// The `)` closing the `(` at `open`.
    fn close(&mut self, open: usize) -> Result<(), ExprError> {
        match self.peek() {
            Some(Token {
                kind: Tok::Close, ..
            }) => {
                self.at += 1;
                Ok(())
            }
            Some(t) => {
                let (offset, what) = (t.offset, t.kind.to_string());
                Err(self.error(
                    offset,
                    format!(
                        "expected `)` closing the `(` at character {}, found {what}",
                        column(self.text, open)
                    ),
                ))
            }
            None => Err(self.error(
                open,
                "this `(` is never closed: expected `)` before the end".into(),
            )),
        }
    }
}

/// `; did you mean `x`?` for the closest of `names` (edit distance at most 2), or nothing.
pub fn suggestion<'a>(name: &str, names: impl Iterator<Item = &'a str>) -> String {
    let best = names
        .map(|n| (distance(name, n), n))
        .filter(|(d, _)| *d <= 2)
        .min_by_key(|(d, _)| *d);
    match best {
        Some((_, n)) => format!("; did you mean `{n}`?"),
        None => String::new(),
    }
}

/// Levenshtein distance over characters.
fn distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = if ca == *cb {
                prev
            } else {
                1 + prev.min(row[j]).min(cur)
            };
            prev = cur;
        }
    }
    row[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(name: &str) -> Meaning {
        match name {
            "x1" => Meaning::Var(Var::State(0)),
            "x2" => Meaning::Var(Var::State(1)),
            "u" => Meaning::Var(Var::Input(0)),
            "d" => Meaning::Var(Var::Disturbance(0)),
            "t" => Meaning::Var(Var::Time),
            "mu" => Meaning::Value(1.5),
            other => Meaning::Unknown(format!(
                "unknown name `{other}`{}",
                suggestion(other, ["x1", "x2", "mu"].into_iter())
            )),
        }
    }

    fn eval(text: &str, x: &[f64]) -> f64 {
        let e = parse(text, &names).unwrap();
        e.eval(&Env {
            x,
            u: &[0.25],
            d: &[-0.5],
            t: 2.0,
        })
    }

    #[test]
    fn evaluates_in_the_order_written_as_rust_does() {
        let (x1, x2, mu, u, d) = (0.3_f64, -1.7_f64, 1.5_f64, 0.25_f64, -0.5_f64);
        let rust = -x1 + mu * (x2 - x2 * x2 * x2 / 3.0) + u + d;
        let ours = eval("-x1 + mu*(x2 - x2*x2*x2/3) + u + d", &[x1, x2]);
        assert_eq!(ours.to_bits(), rust.to_bits());
        assert_eq!(eval("2^3^2", &[0.0, 0.0]), 512.0);
        assert_eq!(eval("-x1^2", &[3.0, 0.0]), -9.0);
        assert_eq!(eval("2*-x1", &[3.0, 0.0]), -6.0);
        assert_eq!(eval("1e-3 * 2.5E2 + t", &[0.0, 0.0]), 0.25 + 2.0);
        assert_eq!(
            eval(
                "sqrt(abs(-16)) + sin(0) + tanh(0) + log(exp(1))",
                &[0.0, 0.0]
            ),
            5.0
        );
        assert_eq!(eval("(x1 - x2) / 2", &[3.0, 1.0]), 1.0);
    }

    #[test]
    fn errors_say_where_inside_the_expression() {
        let e = |text: &str| parse(text, &names).unwrap_err();
        let err = e("x1 + * x2");
        assert_eq!((err.offset, err.column), (5, 6));
        assert!(err.message.contains("found `*`"), "{err}");
        let err = e("(x1 + x2");
        assert_eq!(err.offset, 0);
        assert!(err.message.contains("never closed"), "{err}");
        let err = e("x1 + x2)");
        assert_eq!((err.offset, err.message.as_str()), (7, "unmatched `)`"));
        let err = e("x1 + mv");
        assert_eq!(err.offset, 5);
        assert!(err.message.contains("did you mean `mu`?"), "{err}");
        let err = e("sinh(x1)");
        assert!(err.message.contains("unknown function `sinh`"), "{err}");
        assert!(err.message.contains("did you mean `sin`?"), "{err}");
        let err = e("x1 + sin");
        assert!(err.message.contains("`sin` is a function"), "{err}");
        let err = e("x1 # 2");
        assert_eq!(err.offset, 3);
        let err = e("   ");
        assert!(err.message.contains("empty"), "{err}");
        let err = e("x1 x2");
        assert!(err.message.contains("expected an operator"), "{err}");
        let err = e("1.2.3");
        assert!(err.message.contains("not a number"), "{err}");
        assert_eq!(
            err.to_string(),
            "`1.2.3` is not a number (at character 1 of the expression)"
        );
    }
}
