//! The parser as data: every file under `data/constructs` parses to the AST in
//! its snapshot, every file under `data/errors` gives the diagnostics in its
//! snapshot, and the precedence of operators is checked against Modelica's table.

use hydro_dsl::ast::*;
use hydro_dsl::diagnostic::render_all;
use hydro_dsl::{check, printer, syntax, SourceMap};

fn read(path: &std::path::Path) -> (String, String) {
    let text = std::fs::read_to_string(path).expect("test data is readable");
    let name = format!(
        "{}/{}",
        path.parent()
            .and_then(|p| p.file_name())
            .and_then(|n| n.to_str())
            .unwrap_or(""),
        path.file_name().and_then(|n| n.to_str()).unwrap_or("")
    );
    (name, text)
}

#[test]
fn constructs_parse_to_their_ast() {
    insta::glob!("data/constructs/*.hyd", |path| {
        let (name, text) = read(path);
        let (sources, result) = syntax::parse_str(&name, &text);
        let ast = match result {
            Ok(ast) => ast,
            Err(d) => panic!("{}", render_all(&d, &sources, false)),
        };
        insta::assert_debug_snapshot!(ast);
    });
}

#[test]
fn syntax_errors_are_reported_in_words() {
    insta::glob!("data/errors/*.hyd", |path| {
        let (name, text) = read(path);
        let (sources, result) = syntax::parse_str(&name, &text);
        let diags = match result {
            Ok(ast) => check::check_file(&ast),
            Err(d) => d,
        };
        assert!(!diags.is_empty(), "{name} should not be clean");
        for d in &diags {
            // Every message names file:line:column and avoids grammar jargon.
            let loc = sources.location(d.primary.span);
            assert!(loc.starts_with(&name), "{loc}");
            for jargon in ["_kw", "IDENT", "SEMI", "op_expression", "Rule::"] {
                assert!(!d.message.contains(jargon), "jargon in: {}", d.message);
            }
        }
        let shorts: Vec<String> = diags.iter().map(|d| d.short(&sources)).collect();
        let rendered = format!(
            "{}\n\n{}",
            shorts.join("\n"),
            render_all(&diags, &sources, false)
        );
        insta::assert_snapshot!(rendered);
    });
}

/// A fully parenthesised rendering, independent of the printer.
fn sexpr(e: &Expr) -> String {
    match &e.kind {
        ExprKind::Integer(i) => i.to_string(),
        ExprKind::Real { value, .. } => format!("{value:?}"),
        ExprKind::Bool(b) => b.to_string(),
        ExprKind::String(s) => format!("{:?}", s.value),
        ExprKind::Ref(r) => r.dotted(),
        ExprKind::Call { func, args } => {
            let a: Vec<String> = args
                .iter()
                .map(|a| match a {
                    Arg::Positional(e) => sexpr(e),
                    Arg::Named(n, e) => format!("{}={}", n.name, sexpr(e)),
                })
                .collect();
            format!("{}({})", func.dotted(), a.join(","))
        }
        ExprKind::Unary { op, operand } => format!("({op:?} {})", sexpr(operand)),
        ExprKind::Binary { op, lhs, rhs } => {
            format!("({} {} {})", op.symbol(), sexpr(lhs), sexpr(rhs))
        }
        ExprKind::If { branches, else_ } => {
            let b: Vec<String> = branches
                .iter()
                .map(|(c, v)| format!("{} {}", sexpr(c), sexpr(v)))
                .collect();
            format!("(if {} else {})", b.join(" "), sexpr(else_))
        }
        ExprKind::Array(xs) => {
            format!("{{{}}}", xs.iter().map(sexpr).collect::<Vec<_>>().join(","))
        }
        ExprKind::Range { start, step, stop } => match step {
            Some(s) => format!("(: {} {} {})", sexpr(start), sexpr(s), sexpr(stop)),
            None => format!("(: {} {})", sexpr(start), sexpr(stop)),
        },
        ExprKind::Matrix(rows) => {
            let rows: Vec<String> = rows
                .iter()
                .map(|r| r.iter().map(sexpr).collect::<Vec<_>>().join(","))
                .collect();
            format!("[{}]", rows.join(";"))
        }
        ExprKind::End => "end".to_string(),
        ExprKind::Tuple(xs) => {
            let xs: Vec<String> = xs
                .iter()
                .map(|x| x.as_ref().map(sexpr).unwrap_or_default())
                .collect();
            format!("(tuple {})", xs.join(","))
        }
        ExprKind::Reduce {
            func,
            body,
            indices,
        } => format!("({} {} for {})", func.dotted(), sexpr(body), indices.len()),
        ExprKind::Comprehension { body, indices } => {
            format!("({{}} {} for {})", sexpr(body), indices.len())
        }
        ExprKind::PartialApplication { func, args } => {
            format!("(function {} {})", func.dotted(), args.len())
        }
    }
}

fn parse_expr(text: &str) -> Expr {
    let mut sources = SourceMap::new();
    let id = sources.add("expr", text);
    match syntax::parse_expression(&sources, id) {
        Ok(e) => e,
        Err(d) => panic!("{}", render_all(&d, &sources, false)),
    }
}

#[test]
fn operator_precedence_follows_modelica() {
    let cases = [
        ("-a*b + c", "(+ (Neg (* a b)) c)"),
        ("-a^2", "(Neg (^ a 2))"),
        ("a - b - c", "(- (- a b) c)"),
        ("a / b * c", "(* (/ a b) c)"),
        ("a + b * c ^ d", "(+ a (* b (^ c d)))"),
        ("2^-1", "(^ 2 (Neg 1))"),
        // A sign after a tighter operator takes only its operand.
        ("x / -y * z", "(* (/ x (Neg y)) z)"),
        ("2 ^ -1 * 3", "(* (^ 2 (Neg 1)) 3)"),
        ("a * -b + c", "(+ (* a (Neg b)) c)"),
        ("a * (b + c)", "(* a (+ b c))"),
        ("not a < b and c or d", "(or (and (Not (< a b)) c) d)"),
        ("a <= b + 1", "(<= a (+ b 1))"),
        ("-a < b", "(< (Neg a) b)"),
        (
            "if a > b then 1 elseif c then 2 else x + 1",
            "(if (> a b) 1 c 2 else (+ x 1))",
        ),
        ("1:2:10", "(: 1 2 10)"),
        ("1e-3 + .5 + 2.", "(+ (+ 0.001 0.5) 2.0)"),
        ("f(a, delta = 2)", "f(a,delta=2)"),
        ("der(x) + noEvent(abs(x))", "(+ der(x) noEvent(abs(x)))"),
        ("a.b.c + .top.x", "(+ a.b.c .top.x)"),
    ];
    for (text, want) in cases {
        assert_eq!(sexpr(&parse_expr(text)), want, "parsing `{text}`");
    }
}

#[test]
fn printer_parenthesises_where_needed() {
    // Print then parse again: the structure must survive.
    for text in [
        "(-a) * b",
        "a + (-b)",
        "(a ^ b) ^ c",
        "a ^ (b ^ c)",
        "(a + b) * (c - d)",
        "a - (b - c)",
        "(not a) < b",
        "(if a then b else c) + 1",
        "-(a + b)",
        "a / (b * c)",
        "2 ^ (-1)",
    ] {
        let e = parse_expr(text);
        let printed = printer::print_expr(&e);
        let again = parse_expr(&printed);
        assert_eq!(sexpr(&e), sexpr(&again), "`{text}` printed as `{printed}`");
    }
}

#[test]
fn integers_and_reals_are_told_apart() {
    assert!(matches!(parse_expr("42").kind, ExprKind::Integer(42)));
    assert!(matches!(parse_expr("42.").kind, ExprKind::Real { value, .. } if value == 42.0));
    assert!(matches!(parse_expr("4e2").kind, ExprKind::Real { value, .. } if value == 400.0));
    // Too large for i64: a Real, as Modelica tools do.
    assert!(matches!(
        parse_expr("99999999999999999999").kind,
        ExprKind::Real { value, .. } if value == 1e20
    ));
}

#[test]
fn spans_cover_the_source_text() {
    let text = "model M\n  Real x = 1 + 2;\nend M;\n";
    let (sources, result) = syntax::parse_str("m.hyd", text);
    let ast = result.expect("parses");
    let c = &ast.classes[0];
    assert_eq!(sources.snippet(c.name.span), "M");
    assert_eq!(sources.location(c.name.span), "m.hyd:1:7");
    let ClassBody::Long { sections, .. } = &c.body else {
        panic!("long class")
    };
    let Section::Elements { elements, .. } = &sections[0] else {
        panic!("elements")
    };
    let Element::Component(cc) = &elements[0] else {
        panic!("component")
    };
    assert_eq!(sources.snippet(cc.span), "Real x = 1 + 2");
    let binding = cc.components[0]
        .modification
        .as_ref()
        .and_then(|m| m.binding.as_ref())
        .expect("binding");
    assert_eq!(sources.snippet(binding.span), "1 + 2");
    assert_eq!(sources.location(binding.span), "m.hyd:2:12");
}

#[test]
fn several_errors_in_one_file_are_reported_together() {
    let text = "model M\n  Real x\n  Real y\nequation\n  x = ;\n  y = 2 * (3;\nend N;\n";
    let (sources, result) = syntax::parse_str("m.hyd", text);
    let diags = result.expect_err("has errors");
    let locs: Vec<String> = diags
        .iter()
        .map(|d| sources.location(d.primary.span))
        .collect();
    assert_eq!(
        locs,
        [
            "m.hyd:2:8",
            "m.hyd:3:8",
            "m.hyd:5:7",
            "m.hyd:6:13",
            "m.hyd:7:5"
        ],
        "{}",
        render_all(&diags, &sources, false)
    );
}
