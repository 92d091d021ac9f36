//! Phase 1: text to AST.
//!
//! [`parse`] runs a lexical scan ([`tokens`]), the pest grammar (`hyd.pest`)
//! and the AST builder ([`build`]). A syntax error does not stop the phase at
//! once: the parser recovers by patching the statement at fault (inserting a
//! missing `;` or blanking the statement, positions unchanged) and parses
//! again, so that several errors of one file are reported together.

mod build;
mod tokens;
mod tree;

use pest::Parser;

use crate::ast::{Expr, StoredDefinition};
use crate::diagnostic::Diagnostic;
use crate::source::{FileId, SourceMap, Span};
use tokens::{LexProblem, TokKind, Token};

pub use tokens::{is_keyword, MAX_NESTING};

#[derive(pest_derive::Parser)]
#[grammar = "syntax/hyd.pest"]
struct HydParser;

/// At most this many syntax errors are reported for one file.
pub const MAX_ERRORS: usize = 20;

/// Stack for the parser thread: the grammar is recursive, and the nesting
/// limits of the lexer keep the recursion well inside this.
const PARSE_STACK: usize = 64 * 1024 * 1024;

/// Parse one file of `sources` into its AST, or report every error found.
pub fn parse(sources: &SourceMap, file: FileId) -> Result<StoredDefinition, Vec<Diagnostic>> {
    let text = match sources.get(file) {
        Some(f) => f.text.as_str(),
        None => {
            return Err(vec![Diagnostic::error(
                "internal error: unknown source file",
                Span::default(),
                "",
            )])
        }
    };
    on_big_stack(file, || {
        parse_text(file, text, Rule::stored_definition, |b, p| {
            b.stored_definition(p)
        })
    })
}

/// Parse a lone expression (as used by command-line metrics).
pub fn parse_expression(sources: &SourceMap, file: FileId) -> Result<Expr, Vec<Diagnostic>> {
    let text = match sources.get(file) {
        Some(f) => f.text.as_str(),
        None => {
            return Err(vec![Diagnostic::error(
                "internal error: unknown source file",
                Span::default(),
                "",
            )])
        }
    };
    on_big_stack(file, || {
        parse_text(file, text, Rule::expression_only, |b, p| {
            match p.into_inner().find(|q| q.as_rule() == Rule::expression) {
                Some(e) => b.expression(e),
                None => Err(Diagnostic::error(
                    "expected an expression",
                    Span::new(file, 0, 0),
                    "here",
                )),
            }
        })
    })
}

/// Convenience: a new source map holding `text` under `name`, and its parse.
pub fn parse_str(name: &str, text: &str) -> (SourceMap, Result<StoredDefinition, Vec<Diagnostic>>) {
    let mut sources = SourceMap::new();
    let id = sources.add(name, text);
    let result = parse(&sources, id);
    (sources, result)
}

fn on_big_stack<T: Send>(
    file: FileId,
    f: impl FnOnce() -> Result<T, Vec<Diagnostic>> + Send,
) -> Result<T, Vec<Diagnostic>> {
    let panicked = || {
        vec![Diagnostic::error(
            "internal error: the parser failed on this file",
            Span::new(file, 0, 0),
            "while parsing this file",
        )
        .with_help("this is a bug in hydro; please report it with this file")]
    };
    std::thread::scope(|s| {
        match std::thread::Builder::new()
            .name("hydro-parse".into())
            .stack_size(PARSE_STACK)
            .spawn_scoped(s, f)
        {
            Ok(h) => h.join().unwrap_or_else(|_| Err(panicked())),
            Err(_) => Err(panicked()),
        }
    })
}

fn parse_text<T>(
    file: FileId,
    text: &str,
    rule: Rule,
    build: impl Fn(&mut build::Builder, tree::Pair<'_>) -> Result<T, Diagnostic>,
) -> Result<T, Vec<Diagnostic>> {
    let problems = tokens::problems(text);
    // The tokens of the original text, for the messages: only on an error.
    let mut tokens: Option<Vec<Token>> = None;
    let mut diags: Vec<Diagnostic> = Vec::new();
    let mut work = text.as_bytes().to_vec();
    if text.starts_with('\u{FEFF}') {
        // A byte-order mark is not part of the text: blank it (3 bytes).
        work[..3].fill(b' ');
    }
    // Errors at or after this offset are consequences of a lexical problem.
    let mut cutoff = usize::MAX;
    let mut stray_lines: Vec<usize> = Vec::new();
    for p in &problems {
        diags.push(lex_diagnostic(file, text, p));
        match *p {
            LexProblem::StrayChar(at, ch) => {
                for b in work.iter_mut().skip(at).take(ch.len_utf8()) {
                    *b = b' ';
                }
                stray_lines.push(line_of(text, at));
            }
            LexProblem::UnterminatedQIdent(at) => stray_lines.push(line_of(text, at)),
            LexProblem::UnterminatedString(at)
            | LexProblem::UnterminatedComment(at)
            | LexProblem::TooDeep(at)
            | LexProblem::TooManySigns(at) => cutoff = cutoff.min(at),
        }
    }
    if cutoff != usize::MAX {
        // The rest of the file cannot be tokenised reliably: stop here.
        return Err(diags);
    }

    let mut last_pos: Option<usize> = None;
    let mut blanked_at: Option<usize> = None;
    let mut suppress_until: Option<usize> = None;
    while let Ok(current) = std::str::from_utf8(&work) {
        match HydParser::parse(rule, current) {
            Ok(pairs) => {
                let tree = tree::Tree::new(current, pairs);
                let Some(top) = tree.top() else { break };
                let mut b = build::Builder::new(file);
                let result = build(&mut b, top);
                diags.append(&mut b.diagnostics);
                match result {
                    Ok(t) if diags.iter().all(|d| !d.is_error()) => return Ok(t),
                    Ok(_) => {}
                    Err(d) => diags.push(d),
                }
                break;
            }
            Err(e) => {
                let pos = match e.location {
                    pest::error::InputLocation::Pos(p) => p,
                    pest::error::InputLocation::Span((s, _)) => s,
                };
                let positives = match &e.variant {
                    pest::error::ErrorVariant::ParsingError { positives, .. } => positives.clone(),
                    pest::error::ErrorVariant::CustomError { .. } => Vec::new(),
                };
                let fresh = last_pos.is_none_or(|l| pos > l);
                // Right after a blanked statement, or at the end of the file
                // after an earlier error, an error is most likely a consequence.
                let cascade = suppress_until.is_some_and(|u| pos <= u)
                    || (pos >= text.len() && !diags.is_empty());
                if fresh && !cascade && !stray_lines.contains(&line_of(text, pos)) {
                    let tokens = tokens.get_or_insert_with(|| tokens::lex(text).0);
                    diags.push(syntax_error(file, text, tokens, pos, &positives));
                }
                if diags.len() >= MAX_ERRORS {
                    break;
                }
                // Recover: first try a missing `;`, then blank the statement.
                let wants_semi = positives.contains(&Rule::SEMI);
                let progressed = last_pos.is_none_or(|l| pos > l);
                last_pos = Some(last_pos.map_or(pos, |l| l.max(pos)));
                // The working text changes as it is patched: look at its tokens.
                let (wtokens, _) = tokens::lex(current);
                if wants_semi && progressed && insert_semicolon(&mut work, &wtokens, pos) {
                    continue;
                }
                if blanked_at == Some(pos) {
                    break;
                }
                blanked_at = Some(pos);
                let Ok(current) = std::str::from_utf8(&work) else {
                    break;
                };
                let current = current.to_string();
                match blank_statement(&mut work, &wtokens, &current, pos) {
                    Some(end) => {
                        // The second token after the blanked text.
                        let k = wtokens.partition_point(|t| t.start < end);
                        suppress_until = wtokens.get(k + 1).map(|t| t.start).or(Some(usize::MAX));
                    }
                    None => break,
                }
            }
        }
    }
    if diags.is_empty() {
        diags.push(Diagnostic::error(
            "internal error: the parser stopped without a result",
            Span::new(file, 0, 0),
            "",
        ));
    }
    diags.sort_by_key(|d| d.primary.span.start);
    Err(diags)
}

fn line_of(text: &str, pos: usize) -> usize {
    text.as_bytes()
        .iter()
        .take(pos)
        .filter(|&&b| b == b'\n')
        .count()
}

fn lex_diagnostic(file: FileId, text: &str, p: &LexProblem) -> Diagnostic {
    match *p {
        LexProblem::UnterminatedString(at) => Diagnostic::error(
            "this string is never closed",
            Span::new(file, at, at + 1),
            "the string starts here",
        )
        .with_help("close the string with `\"`; a `\"` inside a string is written `\\\"`"),
        LexProblem::UnterminatedComment(at) => Diagnostic::error(
            "this comment is never closed",
            Span::new(file, at, at + 2),
            "the comment starts here",
        )
        .with_help("a `/*` comment ends with `*/`"),
        LexProblem::UnterminatedQIdent(at) => Diagnostic::error(
            "this quoted name is never closed",
            Span::new(file, at, at + 1),
            "the quoted name starts here",
        )
        .with_help("a quoted name such as `'my name'` ends with `'` on the same line"),
        LexProblem::StrayChar(at, ch) => Diagnostic::error(
            format!("the character `{ch}` is not part of the language"),
            Span::new(file, at, at + ch.len_utf8()),
            "unexpected character",
        )
        .with_help(
            "names use letters, digits and `_`; text belongs in a string \"…\"; \
             comments start with `//`",
        ),
        LexProblem::TooDeep(at) => Diagnostic::error(
            format!("brackets are nested more than {} deep", tokens::MAX_NESTING),
            Span::new(file, at, at + 1),
            "too deep",
        )
        .with_help("split the expression into several equations"),
        LexProblem::TooManySigns(at) => Diagnostic::error(
            format!("more than {} signs in a row", tokens::MAX_SIGNS),
            Span::new(file, at, at + 1),
            "too many signs",
        )
        .with_help("write the sign once"),
    }
    .clamped(text.len())
}

/// What a grammar rule means, in words, with a rank (lower is shown first).
fn expected_word(rule: Rule) -> Option<(u8, &'static str)> {
    use Rule::*;
    Some(match rule {
        SEMI => (0, "`;`"),
        EQ => (1, "`=`"),
        RPAREN => (1, "`)`"),
        RBRACKET => (1, "`]`"),
        RBRACE => (1, "`}`"),
        COMMA => (2, "`,`"),
        ASSIGN => (1, "`:=`"),
        COLON => (6, "`:`"),
        LPAREN => (4, "`(`"),
        LBRACKET => (7, "`[`"),
        LBRACE => (4, "`{`"),
        DOT => (6, "`.`"),
        STAR => (6, "`*`"),
        PLUS => (8, "`+`"),
        IDENT | name | type_name | component_reference | argument => (1, "a name"),
        NUMBER => (3, "a number"),
        STRING | description => (5, "a description string"),
        expression | simple_expression | op_expression | initial_call | pure_call | output_list
        | output_item | array_constructor | matrix_constructor | matrix_row | end_subscript
        | if_expression | true_kw | false_kw | prefix_op => (1, "an expression"),
        partial_application => (4, "`function`"),
        infix_op => (6, "an operator"),
        element | declaration | component_clause | import_clause | extends_clause => {
            (2, "a declaration")
        }
        equation | simple_equation | call_equation | connect_clause | if_equation
        | for_equation | when_equation => (2, "an equation"),
        statement | assign_statement | call_statement | tuple_statement | if_statement
        | for_statement | while_statement | when_statement => (2, "a statement"),
        stored_definition | class_definition | top_class | class_kind | model_kw | block_kw
        | connector_kw | function_kw | type_kw | package_kw | record_kw | class_kw => {
            (2, "a class (`model`, `connector`, `function`, …)")
        }
        modification | class_modification => (4, "a modification `(…)`"),
        annotation_clause | annotation_kw => (7, "`annotation`"),
        within_clause | within_kw => (8, "`within`"),
        EOI => (3, "the end of the file"),
        end_kw => (2, "`end`"),
        then_kw => (1, "`then`"),
        else_kw => (2, "`else`"),
        elseif_kw => (3, "`elseif`"),
        loop_kw => (1, "`loop`"),
        in_kw => (2, "`in`"),
        if_kw => (2, "`if`"),
        for_kw => (2, "`for`"),
        while_kw => (2, "`while`"),
        equation_kw => (3, "`equation`"),
        algorithm_kw => (3, "`algorithm`"),
        public_kw | protected_kw => (8, "`public` or `protected`"),
        initial_kw => (8, "`initial`"),
        when_kw => (2, "`when`"),
        elsewhen_kw => (3, "`elsewhen`"),
        constraining_clause | constrainedby_kw => (8, "`constrainedby`"),
        external_clause | external_kw => (8, "`external`"),
        enumeration_spec | enumeration_kw => (4, "`enumeration`"),
        final_kw | partial_kw | encapsulated_kw | each_kw | redeclare_kw | replaceable_kw
        | inner_kw | outer_kw | expandable_kw | operator_kw | pure_kw | impure_kw => {
            (8, "a prefix")
        }
        _ => return None,
    })
}

fn describe_token(text: &str, tok: Option<&Token>) -> String {
    let Some(t) = tok else {
        return "the end of the file".to_string();
    };
    let s = t.text(text);
    match t.kind {
        TokKind::Word if is_keyword(s) => format!("the keyword `{s}`"),
        TokKind::Word | TokKind::QIdent => format!("`{s}`"),
        TokKind::Number => format!("the number `{s}`"),
        TokKind::Str => "a string".to_string(),
        TokKind::Punct => format!("`{s}`"),
    }
}

/// The token that starts at or covers `pos`.
fn token_at(tokens: &[Token], pos: usize) -> Option<usize> {
    let i = tokens.partition_point(|t| t.end <= pos);
    (i < tokens.len() && tokens[i].start <= pos.max(tokens[i].start)).then_some(i)
}

fn syntax_error(
    file: FileId,
    text: &str,
    tokens: &[Token],
    pos: usize,
    positives: &[Rule],
) -> Diagnostic {
    let mut words: Vec<(u8, &str)> = positives.iter().filter_map(|r| expected_word(*r)).collect();
    words.sort();
    words.dedup_by(|a, b| a.1 == b.1);
    let mut seen = Vec::new();
    words.retain(|w| {
        let fresh = !seen.contains(&w.1);
        seen.push(w.1);
        fresh
    });
    // Continuations of what was already read (`.`, `[`, an operator) only
    // distract when something more likely was expected.
    if let Some(best) = words.first().map(|w| w.0) {
        words.retain(|w| w.0 <= best + 3);
    }
    // Names, numbers and brackets are all ways to start an expression.
    if words.iter().any(|w| w.1 == "an expression") {
        words.retain(|w| !matches!(w.1, "a name" | "a number" | "`(`" | "`{`" | "`[`"));
    }
    words.truncate(4);
    let list = match words.as_slice() {
        [] => "something else".to_string(),
        [a] => a.1.to_string(),
        [init @ .., last] => format!(
            "{} or {}",
            init.iter().map(|w| w.1).collect::<Vec<_>>().join(", "),
            last.1
        ),
    };
    let ti = token_at(tokens, pos);
    let tok = ti.map(|i| &tokens[i]);
    let found = describe_token(text, tok);
    let found_text = tok.map(|t| t.text(text)).unwrap_or("");
    let here = match tok {
        Some(t) => Span::new(file, t.start, t.end),
        None => Span::new(file, text.len(), text.len()),
    };
    let first = words.first().map(|w| w.1).unwrap_or("");
    if words.is_empty() {
        let what = tok.map(|t| t.text(text)).unwrap_or("");
        return Diagnostic::error(format!("unexpected {found}"), here, "not expected here")
            .with_help(if what == ")" || what == "]" || what == "}" {
                "is there a `,` too many, or a bracket too many?"
            } else {
                "remove it, or check the line before"
            });
    }
    let message = format!("expected {list}, found {found}");

    // A missing `;` at the end of a line is best shown where it is missing.
    let prev = match ti {
        Some(i) if i > 0 => Some(&tokens[i - 1]),
        None => tokens.last(),
        _ => None,
    };
    if first == "`;`" {
        if let Some(p) = prev {
            if line_of(text, p.end) < line_of(text, here.start as usize) || tok.is_none() {
                return Diagnostic::error(
                    format!("missing `;` after `{}`", p.text(text)),
                    Span::new(file, p.start, p.end),
                    "expected `;` after this",
                )
                .with_help(
                    "every declaration, equation and statement ends with `;`, \
                     and so does `end Name;`",
                );
            }
        }
    }

    // `1.5e` or `2x`: a number glued to letters.
    if let Some(t) = tok.filter(|t| t.kind == TokKind::Number) {
        let glued = text[t.end..]
            .chars()
            .next()
            .is_some_and(|c| c.is_ascii_alphanumeric() || c == '_');
        if glued {
            let end = text[t.end..]
                .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                .map_or(text.len(), |k| t.end + k);
            let word = &text[t.start..end];
            return Diagnostic::error(
                format!("`{word}` is neither a number nor a name"),
                Span::new(file, t.start, end),
                "malformed number or name",
            )
            .with_help(
                "numbers are written `2`, `1.5`, `2e-3` or `1.5E+6`; \
                 a name starts with a letter or `_`",
            );
        }
    }
    // `end` read where a block needed closing: `end M;` inside an if-equation.
    if let Some(p) = prev.filter(|p| p.text(text) == "end") {
        if let Some(kw) = ["if", "for", "while"]
            .into_iter()
            .find(|k| words.iter().any(|w| w.1.trim_matches('`') == *k))
        {
            return Diagnostic::error(
                format!("expected `end {kw};`, found `end {found_text}`"),
                Span::new(file, p.start, here.end as usize),
                format!("this `{kw}` block is still open"),
            )
            .with_help(format!(
                "close the `{kw}` with `end {kw};` before the class ends"
            ));
        }
    }

    let mut d = Diagnostic::error(message, here, format!("expected {first} here"));
    let is_kw = tok.is_some_and(|t| t.kind == TokKind::Word && is_keyword(found_text));
    if is_kw && words.iter().any(|w| w.1 == "a name") {
        d = d.with_help(format!(
            "`{found_text}` is a reserved word of the language and cannot be used as a name"
        ));
    } else if found_text == ":=" {
        d = d.with_help("`:=` assigns in an algorithm section; an equation is written `a = b;`");
    } else if found_text == "==" && first == "`=`" {
        d = d.with_help("an equation is written with a single `=`: `a = b;`");
    } else if found_text == "=" && words.iter().any(|w| w.1 == "`:=`") {
        d = d.with_help("in an algorithm section an assignment is written `x := expr;`");
    } else if tok.is_none() {
        d = d.with_help("the file ends too early: is a closing `end Name;`, `)` or `;` missing?");
    } else if first == "`=`" {
        // `x == 1;` in an equation section.
        let stmt_start = ti
            .map(|i| {
                tokens[..i]
                    .iter()
                    .rposition(|t| t.text(text) == ";")
                    .map_or(0, |k| k + 1)
            })
            .unwrap_or(0);
        let upto = ti.unwrap_or(tokens.len());
        let has_eqeq = tokens[stmt_start..upto]
            .iter()
            .any(|t| t.text(text) == "==");
        d = d.with_help(if has_eqeq {
            "`==` compares two values; an equation is written with one `=`: `x = 1;`"
        } else {
            "an equation is written `lhs = rhs;`"
        });
    } else if first == "`;`" && matches!(found_text, ")" | "]" | "}") {
        d = d.with_help(format!(
            "this `{found_text}` has no matching opening bracket"
        ));
    } else if first == "`)`" || first == "`]`" || first == "`}`" {
        d = d.with_help(format!("is a {first} missing?"));
    }
    d
}

/// Replace a space or tab just before the token at `pos` with `;`.
fn insert_semicolon(work: &mut [u8], tokens: &[Token], pos: usize) -> bool {
    let lo = match token_at(tokens, pos) {
        Some(0) | None => 0,
        Some(i) => tokens[i - 1].end,
    };
    let lo = lo.min(pos);
    for k in (lo..pos.min(work.len())).rev() {
        if work[k] == b' ' || work[k] == b'\t' {
            work[k] = b';';
            return true;
        }
    }
    false
}

/// Words that open or close a part of a class: blanking never crosses them.
fn is_section_word(w: &str) -> bool {
    matches!(
        w,
        "equation"
            | "algorithm"
            | "public"
            | "protected"
            | "initial"
            | "end"
            | "then"
            | "else"
            | "elseif"
            | "elsewhen"
            | "loop"
            | "external"
    )
}

/// Blank (with spaces, newlines kept) the statement around `pos`. Returns
/// the end of the blanked text, or `None` when there is nothing to blank.
fn blank_statement(work: &mut [u8], tokens: &[Token], text: &str, pos: usize) -> Option<usize> {
    let at = token_at(tokens, pos)?;
    // Start: after the previous `;`, section word or class header.
    let mut start = 0;
    let mut i = at;
    while i > 0 {
        let t = &tokens[i - 1];
        let s = t.text(text);
        if s == ";"
            || (t.kind == TokKind::Word && is_section_word(s) && ends_block_line(text, t, s))
        {
            start = t.end;
            break;
        }
        if t.kind == TokKind::Word
            && matches!(
                s,
                "model"
                    | "block"
                    | "connector"
                    | "function"
                    | "type"
                    | "package"
                    | "record"
                    | "class"
            )
        {
            // Skip the class name and its description strings.
            let mut j = i;
            if j < tokens.len() && tokens[j].kind == TokKind::Word {
                j += 1;
            }
            while j < tokens.len() && j <= at && tokens[j].kind == TokKind::Str {
                j += 1;
            }
            start = tokens[j.min(tokens.len()) - 1].end.min(tokens[at].start);
            break;
        }
        i -= 1;
    }
    // End: through the next `;`, or up to a section word.
    let mut end = tokens[at].end;
    let mut j = at;
    while j < tokens.len() {
        let t = &tokens[j];
        let s = t.text(text);
        if s == ";" {
            end = t.end;
            break;
        }
        if t.kind == TokKind::Word && is_section_word(s) {
            // Never blank the section word itself: the statement before it
            // is the broken one.
            end = t.start;
            break;
        }
        end = t.end;
        j += 1;
    }
    let start = start.min(tokens[at].start);
    if end <= start {
        return None;
    }
    let mut changed = false;
    for b in work.iter_mut().take(end).skip(start) {
        if *b != b'\n' && *b != b'\r' && *b != b' ' {
            *b = b' ';
            changed = true;
        }
    }
    changed.then_some(end)
}

/// `then`, `else` and `loop` close a block header only at the end of a line;
/// inside a line they belong to an if-expression.
fn ends_block_line(text: &str, t: &Token, word: &str) -> bool {
    if !matches!(word, "then" | "else" | "loop") {
        return true;
    }
    let rest = text.get(t.end..).unwrap_or("");
    let line = rest.split('\n').next().unwrap_or("");
    let line = line.split("//").next().unwrap_or("");
    line.trim().is_empty()
}

/// For the benchmark: run only the pest grammar over `text` (no lexical scan,
/// no AST). Returns whether it parsed.
#[doc(hidden)]
pub fn grammar_only(text: &str) -> bool {
    HydParser::parse(Rule::stored_definition, text).is_ok()
}

/// For the benchmark: run only the lexical scan.
#[doc(hidden)]
pub fn lex_only(text: &str) -> usize {
    tokens::lex(text).0.len()
}
