//! Sweep metrics: `max|min|final|mean|rms(expr)` of an expression of the
//! variables over a whole trajectory.

use crate::dsl::ast::{Arg, BinOp, Expr, ExprKind, UnOp};
use crate::dsl::{syntax, SourceMap};

/// How a metric reduces the per-instant values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Reduce {
    Max,
    Min,
    Final,
    Mean,
    Rms,
}

/// An expression over one output row.
#[derive(Clone, Debug)]
enum E {
    Const(f64),
    Time,
    Col(usize),
    Neg(Box<E>),
    Bin(BinOp, Box<E>, Box<E>),
    F1(fn(f64) -> f64, Box<E>),
    F2(fn(f64, f64) -> f64, Box<E>, Box<E>),
    If(Vec<(E, E)>, Box<E>),
}

/// A parsed metric, its variables resolved to columns.
#[derive(Clone, Debug)]
pub struct Metric {
    pub text: String,
    reduce: Reduce,
    expr: E,
}

/// Parse `text` (`max(abs(cylA.x - cylB.x))`) against the output `names`.
pub fn parse(text: &str, names: &[String]) -> Result<Metric, String> {
    let bad = |m: String| format!("`--metric {text}`: {m}");
    let usage =
        "expected max(…), min(…), final(…), mean(…) or rms(…) of an expression of the variables";
    // `final` is a keyword of the language: split off the reduction by hand
    // and parse only the inner expression.
    let t = text.trim();
    let (head, rest) = t.split_once('(').ok_or_else(|| bad(usage.into()))?;
    let inner_text = rest.strip_suffix(')').ok_or_else(|| bad(usage.into()))?;
    let reduce = match head.trim() {
        "max" => Reduce::Max,
        "min" => Reduce::Min,
        "final" => Reduce::Final,
        "mean" => Reduce::Mean,
        "rms" => Reduce::Rms,
        _ => return Err(bad(usage.into())),
    };
    let mut sources = SourceMap::new();
    let id = sources.add("metric", inner_text.to_string());
    let inner = syntax::parse_expression(&sources, id).map_err(|d| {
        bad(d
            .first()
            .map(|d| d.message.clone())
            .unwrap_or_else(|| "not an expression".into()))
    })?;
    let inner = &inner;
    let expr = lower(inner, names).map_err(bad)?;
    Ok(Metric {
        text: text.to_string(),
        reduce,
        expr,
    })
}

/// The flat name a reference stands for: `v[3].p`, `A[1,2]` (subscripts
/// are Integer literals).
fn flat_name(r: &crate::dsl::ast::ComponentRef) -> Result<String, String> {
    let mut parts = Vec::with_capacity(r.parts.len());
    for p in &r.parts {
        let mut s = p.name.name.clone();
        if !p.subscripts.is_empty() {
            let mut idx = Vec::with_capacity(p.subscripts.len());
            for sub in &p.subscripts {
                match sub {
                    crate::dsl::ast::Subscript::Expr(Expr {
                        kind: ExprKind::Integer(i),
                        ..
                    }) => idx.push(i.to_string()),
                    _ => {
                        return Err(format!(
                        "`{}`: the subscripts of a variable in a metric must be Integer literals",
                        r.dotted()
                    ))
                    }
                }
            }
            s.push_str(&format!("[{}]", idx.join(",")));
        }
        parts.push(s);
    }
    Ok(parts.join("."))
}

fn lower(e: &Expr, names: &[String]) -> Result<E, String> {
    Ok(match &e.kind {
        ExprKind::Integer(i) => E::Const(*i as f64),
        ExprKind::Real { value, .. } => E::Const(*value),
        ExprKind::Bool(b) => E::Const(if *b { 1.0 } else { 0.0 }),
        ExprKind::Ref(r) => {
            let name = flat_name(r)?;
            if name == "time" {
                E::Time
            } else {
                match names.iter().position(|n| *n == name) {
                    Some(i) => E::Col(i),
                    None => {
                        let mut near: Vec<(usize, &String)> = names
                            .iter()
                            .map(|n| (crate::dsl::library::edit_distance(n, &name), n))
                            .filter(|(d, _)| *d <= 3)
                            .collect();
                        near.sort();
                        let hint = match near.first() {
                            Some((_, n)) => format!("; did you mean `{n}`?"),
                            None => String::new(),
                        };
                        return Err(format!("the model has no variable `{name}`{hint}"));
                    }
                }
            }
        }
        ExprKind::Unary { op, operand } => {
            let a = lower(operand, names)?;
            match op {
                UnOp::Neg => E::Neg(Box::new(a)),
                UnOp::Plus => a,
                UnOp::Not => E::Bin(BinOp::Eq, Box::new(a), Box::new(E::Const(0.0))),
            }
        }
        ExprKind::Binary { op, lhs, rhs } => E::Bin(
            op.scalar(),
            Box::new(lower(lhs, names)?),
            Box::new(lower(rhs, names)?),
        ),
        ExprKind::If { branches, else_ } => {
            let mut bs = Vec::new();
            for (c, v) in branches {
                bs.push((lower(c, names)?, lower(v, names)?));
            }
            E::If(bs, Box::new(lower(else_, names)?))
        }
        ExprKind::Call { func, args } => {
            let name = func.dotted();
            let mut xs = Vec::new();
            for a in args {
                match a {
                    Arg::Positional(x) => xs.push(lower(x, names)?),
                    Arg::Named(..) => {
                        return Err(format!("`{name}`: named arguments are not supported"))
                    }
                }
            }
            let f1: Option<fn(f64) -> f64> = match name.as_str() {
                "abs" => Some(f64::abs),
                "sqrt" => Some(f64::sqrt),
                "exp" => Some(f64::exp),
                "log" => Some(f64::ln),
                "log10" => Some(f64::log10),
                "sin" => Some(f64::sin),
                "cos" => Some(f64::cos),
                "tan" => Some(f64::tan),
                "sign" => Some(|x: f64| {
                    if x > 0.0 {
                        1.0
                    } else if x < 0.0 {
                        -1.0
                    } else {
                        0.0
                    }
                }),
                "noEvent" => Some(|x| x),
                _ => None,
            };
            let f2: Option<fn(f64, f64) -> f64> = match name.as_str() {
                "max" => Some(f64::max),
                "min" => Some(f64::min),
                "atan2" => Some(f64::atan2),
                _ => None,
            };
            match (f1, f2, xs.len()) {
                (Some(f), _, 1) => E::F1(f, Box::new(xs.remove(0))),
                (_, Some(f), 2) => {
                    let b = xs.remove(1);
                    E::F2(f, Box::new(xs.remove(0)), Box::new(b))
                }
                (Some(_), _, n) | (_, Some(_), n) => {
                    return Err(format!("`{name}` does not take {n} arguments"))
                }
                _ => {
                    return Err(format!(
                        "unknown function `{name}` (abs, sqrt, exp, log, log10, sin, cos, tan, sign, min, max, atan2)"
                    ))
                }
            }
        }
        _ => return Err("only numeric expressions are supported".into()),
    })
}

fn eval(e: &E, t: f64, row: &[f64]) -> f64 {
    let b = |x: bool| if x { 1.0 } else { 0.0 };
    match e {
        E::Const(c) => *c,
        E::Time => t,
        E::Col(i) => row.get(*i).copied().unwrap_or(f64::NAN),
        E::Neg(a) => -eval(a, t, row),
        E::Bin(op, l, r) => {
            let (x, y) = (eval(l, t, row), eval(r, t, row));
            match op.scalar() {
                BinOp::Add => x + y,
                BinOp::Sub => x - y,
                BinOp::Mul => x * y,
                BinOp::Div => x / y,
                BinOp::Pow => x.powf(y),
                BinOp::Lt => b(x < y),
                BinOp::Le => b(x <= y),
                BinOp::Gt => b(x > y),
                BinOp::Ge => b(x >= y),
                BinOp::Eq => b(x == y),
                BinOp::Ne => b(x != y),
                BinOp::And => b(x != 0.0 && y != 0.0),
                BinOp::Or => b(x != 0.0 || y != 0.0),
                // (`scalar()` left no element-wise operator)
                _ => f64::NAN,
            }
        }
        E::F1(f, a) => f(eval(a, t, row)),
        E::F2(f, a, c) => f(eval(a, t, row), eval(c, t, row)),
        E::If(bs, els) => {
            for (c, v) in bs {
                if eval(c, t, row) != 0.0 {
                    return eval(v, t, row);
                }
            }
            eval(els, t, row)
        }
    }
}

impl Metric {
    /// The metric over a trajectory (NaN when it has no rows).
    pub fn value(&self, traj: &crate::Trajectory) -> f64 {
        let n = traj.len();
        if n == 0 {
            return f64::NAN;
        }
        let vals = (0..n).map(|k| eval(&self.expr, traj.t[k], traj.row(k)));
        match self.reduce {
            Reduce::Max => vals.fold(f64::NEG_INFINITY, f64::max),
            Reduce::Min => vals.fold(f64::INFINITY, f64::min),
            Reduce::Final => eval(&self.expr, traj.t[n - 1], traj.row(n - 1)),
            Reduce::Mean => vals.sum::<f64>() / n as f64,
            Reduce::Rms => (vals.map(|v| v * v).sum::<f64>() / n as f64).sqrt(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn traj() -> crate::Trajectory {
        crate::Trajectory {
            names: vec!["a.x".into(), "b.x".into()],
            t: vec![0.0, 1.0, 2.0],
            values: vec![1.0, 0.0, 3.0, 1.0, -2.0, 2.0],
            ..Default::default()
        }
    }

    #[test]
    fn reductions_of_expressions() {
        let names = traj().names;
        let v = |s: &str| parse(s, &names).unwrap().value(&traj());
        assert_eq!(v("max(abs(a.x - b.x))"), 4.0);
        assert_eq!(v("min(a.x)"), -2.0);
        assert_eq!(v("final(a.x + 2 * b.x)"), 2.0);
        assert_eq!(v("mean(a.x)"), 2.0 / 3.0);
        assert_eq!(v("rms(b.x)"), (5.0f64 / 3.0).sqrt());
        assert_eq!(v("max(if time > 0.5 then b.x else 10)"), 10.0);
        assert_eq!(v("max(max(a.x, b.x) ^ 2)"), 9.0);
    }

    #[test]
    fn errors_name_the_problem() {
        let names = traj().names;
        let e = |s: &str| parse(s, &names).unwrap_err();
        assert!(e("max(a.y)").contains("did you mean `a.x`"));
        assert!(e("peak(a.x)").contains("expected max"));
        assert!(e("max(a.x +)").contains("--metric max(a.x +)"));
        assert!(e("max(foo(a.x))").contains("unknown function `foo`"));
        assert!(e("max(abs(a.x, b.x))").contains("does not take 2 arguments"));
    }
}
