//! A small lexer beside the pest grammar.
//!
//! pest does the parsing; this scan finds what a grammar reports badly
//! (unterminated strings and comments, stray characters, absurd nesting) and
//! gives the error recovery and the messages a token view of the text.

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TokKind {
    Word,
    Number,
    Str,
    QIdent,
    Punct,
}

#[derive(Debug, Clone, Copy)]
pub struct Token {
    pub kind: TokKind,
    pub start: usize,
    pub end: usize,
}

impl Token {
    pub fn text<'a>(&self, src: &'a str) -> &'a str {
        src.get(self.start..self.end).unwrap_or("")
    }
}

#[derive(Debug, Clone)]
pub enum LexProblem {
    UnterminatedString(usize),
    UnterminatedComment(usize),
    UnterminatedQIdent(usize),
    StrayChar(usize, char),
    TooDeep(usize),
    TooManySigns(usize),
}

/// Deepest bracket nesting accepted; deeper input is rejected with a clear
/// message instead of exhausting the parser's stack.
pub const MAX_NESTING: usize = 200;
/// Longest run of prefix signs (`- - - x`) accepted, for the same reason.
pub const MAX_SIGNS: usize = 64;

pub fn is_keyword(w: &str) -> bool {
    matches!(
        w,
        "algorithm"
            | "and"
            | "annotation"
            | "block"
            | "break"
            | "class"
            | "connect"
            | "connector"
            | "constant"
            | "constrainedby"
            | "discrete"
            | "each"
            | "else"
            | "elseif"
            | "elsewhen"
            | "encapsulated"
            | "end"
            | "enumeration"
            | "equation"
            | "expandable"
            | "extends"
            | "external"
            | "false"
            | "final"
            | "flow"
            | "for"
            | "function"
            | "if"
            | "import"
            | "impure"
            | "in"
            | "initial"
            | "inner"
            | "input"
            | "loop"
            | "model"
            | "not"
            | "operator"
            | "or"
            | "outer"
            | "output"
            | "package"
            | "parameter"
            | "partial"
            | "protected"
            | "public"
            | "pure"
            | "record"
            | "redeclare"
            | "replaceable"
            | "return"
            | "stream"
            | "then"
            | "true"
            | "type"
            | "when"
            | "while"
            | "within"
    )
}

/// Tokenise `src`. Lexing stops at an unterminated string or comment (the rest
/// of the file is then not tokens). Stray characters are reported and skipped.
pub fn lex(src: &str) -> (Vec<Token>, Vec<LexProblem>) {
    scan(src, true)
}

/// The problems [`lex`] finds, without collecting the tokens: a file that
/// parses never needs them, so the parser scans for tokens only on an error.
pub fn problems(src: &str) -> Vec<LexProblem> {
    scan(src, false).1
}

fn scan(src: &str, keep_tokens: bool) -> (Vec<Token>, Vec<LexProblem>) {
    let b = src.as_bytes();
    let mut toks = Vec::new();
    let mut problems = Vec::new();
    let mut depth = 0usize;
    let mut signs = 0usize;
    let mut i = if src.starts_with('\u{FEFF}') { 3 } else { 0 };
    while i < b.len() {
        let c = b[i];
        match c {
            b' ' | b'\t' | b'\r' | b'\n' | 0x0c => {
                i += 1;
                continue;
            }
            b'/' if b.get(i + 1) == Some(&b'/') => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
                continue;
            }
            b'/' if b.get(i + 1) == Some(&b'*') => match src[i + 2..].find("*/") {
                Some(k) => {
                    i += 2 + k + 2;
                    continue;
                }
                None => {
                    problems.push(LexProblem::UnterminatedComment(i));
                    break;
                }
            },
            _ => {}
        }
        let start = i;
        let kind = match c {
            b'"' => {
                i += 1;
                let mut closed = false;
                while i < b.len() {
                    match b[i] {
                        b'\\' => i += 2,
                        b'"' => {
                            i += 1;
                            closed = true;
                            break;
                        }
                        _ => i += 1,
                    }
                }
                if !closed {
                    problems.push(LexProblem::UnterminatedString(start));
                    break;
                }
                i = i.min(b.len());
                TokKind::Str
            }
            b'\'' => {
                i += 1;
                let mut closed = false;
                while i < b.len() && b[i] != b'\n' {
                    match b[i] {
                        b'\\' => i += 2,
                        b'\'' => {
                            i += 1;
                            closed = true;
                            break;
                        }
                        _ => i += 1,
                    }
                }
                if !closed {
                    problems.push(LexProblem::UnterminatedQIdent(start));
                    i = i.min(b.len());
                    continue;
                }
                i = i.min(b.len());
                TokKind::QIdent
            }
            c if c.is_ascii_alphabetic() || c == b'_' => {
                while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
                    i += 1;
                }
                TokKind::Word
            }
            c if c.is_ascii_digit()
                || (c == b'.' && b.get(i + 1).is_some_and(|d| d.is_ascii_digit())) =>
            {
                while i < b.len() && (b[i].is_ascii_digit() || b[i] == b'.') {
                    i += 1;
                }
                if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
                    let mut j = i + 1;
                    if j < b.len() && (b[j] == b'+' || b[j] == b'-') {
                        j += 1;
                    }
                    if j < b.len() && b[j].is_ascii_digit() {
                        i = j;
                        while i < b.len() && b[i].is_ascii_digit() {
                            i += 1;
                        }
                    }
                }
                TokKind::Number
            }
            b'(' | b'[' | b'{' | b')' | b']' | b'}' | b';' | b',' | b'.' | b'+' | b'-' | b'*'
            | b'/' | b'^' | b'=' | b':' | b'<' | b'>' => {
                let two = src.get(i..i + 2).unwrap_or("");
                i += if matches!(two, ":=" | "==" | "<=" | ">=" | "<>") {
                    2
                } else {
                    1
                };
                match c {
                    b'(' | b'[' | b'{' => {
                        depth += 1;
                        if depth > MAX_NESTING {
                            problems.push(LexProblem::TooDeep(start));
                            break;
                        }
                    }
                    b')' | b']' | b'}' => depth = depth.saturating_sub(1),
                    _ => {}
                }
                TokKind::Punct
            }
            _ => {
                let ch = src[i..].chars().next().unwrap_or('?');
                problems.push(LexProblem::StrayChar(i, ch));
                i += ch.len_utf8().max(1);
                continue;
            }
        };
        let tok = Token {
            kind,
            start,
            end: i,
        };
        let text = tok.text(src);
        if kind == TokKind::Punct && (text == "-" || text == "+") {
            signs += 1;
            if signs > MAX_SIGNS {
                problems.push(LexProblem::TooManySigns(start));
                break;
            }
        } else if !(kind == TokKind::Word && text == "not") {
            signs = 0;
        }
        if keep_tokens {
            toks.push(tok);
        }
    }
    (toks, problems)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn texts(src: &str) -> Vec<&str> {
        lex(src).0.iter().map(|t| t.text(src)).collect()
    }

    #[test]
    fn splits_tokens_and_skips_comments() {
        assert_eq!(
            texts("a.b := 1.5e-3 /* c */ <= \"s;\" // x\n;"),
            vec!["a", ".", "b", ":=", "1.5e-3", "<=", "\"s;\"", ";"]
        );
    }

    #[test]
    fn reports_unterminated_things() {
        assert!(matches!(
            lex("x = \"abc").1.as_slice(),
            [LexProblem::UnterminatedString(4)]
        ));
        assert!(matches!(
            lex("x /* abc").1.as_slice(),
            [LexProblem::UnterminatedComment(2)]
        ));
        assert!(matches!(
            lex("x = 1 $ 2").1.as_slice(),
            [LexProblem::StrayChar(6, '$')]
        ));
        let deep = "(".repeat(MAX_NESTING + 1);
        assert!(matches!(lex(&deep).1.as_slice(), [LexProblem::TooDeep(_)]));
    }
}
