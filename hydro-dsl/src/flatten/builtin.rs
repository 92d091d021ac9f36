//! The built-in functions (Modelica §3.7, §10.3): the scalar functions,
//! applied element by element to arrays; `der` and the chain rule;
//! `String`; the array functions (`size`, `sum`, `fill`, `cat`, …); the
//! reductions and comprehensions with their iterators, and ranges.

use crate::ast::{self, BinOp, UnOp};
use crate::diagnostic::Diagnostic;
use crate::flat::{Builtin, Expr, Format, FormatKind, MessagePart};
use crate::source::Span;

use super::array;
use super::expr::{Ctx, Locals};
use super::value::{self as v, Ty, Value};
use super::Flattener;

impl<'a> Flattener<'a> {
    /// `pre(v)`, `edge(b)` (`b and not pre(b)`) and `change(v)`
    /// (`v <> pre(v)`), element-wise on arrays: `v` must be a variable.
    fn pre_call(
        &mut self,
        name: &str,
        args: &'a [ast::Arg],
        span: Span,
        ctx: &Ctx<'_>,
    ) -> Result<Value, Diagnostic> {
        let [ast::Arg::Positional(a)] = args else {
            return Err(Diagnostic::error(
                format!("`{name}` takes one argument, a variable"),
                span,
                "here",
            ));
        };
        // In an algorithm of a model, `pre(v)` is of the model's variable,
        // not of the value the algorithm has given it so far: its names
        // are read without the algorithm's variables (loop iterators stay).
        let val = match (ctx.locals, ctx.scope.node) {
            (Some(locals), Some(node)) => {
                let mut kept = Locals::default();
                for (n, v) in &locals.vars {
                    if self.child(node, n).is_none() {
                        kept.vars.push((n.clone(), v.clone()));
                    }
                }
                self.value(a, &ctx.with_locals(&kept))?
            }
            _ => self.value(a, ctx)?,
        };
        let vars = &self.vars;
        array::map(&val, &mut |x, ty| {
            let Expr::Var(var) = x else {
                return Err(format!("the argument of `{name}` must be a variable"));
            };
            if matches!(
                vars[var].variability,
                crate::flat::Variability::Parameter | crate::flat::Variability::Constant
            ) {
                return Err(format!(
                    "the argument of `{name}` must be a variable, `{}` is a parameter",
                    vars[var].name
                ));
            }
            let pre = Expr::Builtin(Builtin::Pre, vec![Expr::Var(var)]);
            Ok(match name {
                "pre" => (pre, ty),
                "edge" => {
                    if ty != Ty::Boolean {
                        return Err(format!(
                            "`edge` needs a Boolean, `{}` is {}",
                            vars[var].name,
                            ty.name()
                        ));
                    }
                    (v::and(Expr::Var(var), v::not(pre)), Ty::Boolean)
                }
                _ => (Expr::bin(BinOp::Ne, Expr::Var(var), pre), Ty::Boolean),
            })
        })
        .map_err(|m| Diagnostic::error(m, a.span, "here"))
    }

    pub(super) fn builtin_call(
        &mut self,
        name: &str,
        name_span: Span,
        args: &'a [ast::Arg],
        span: Span,
        ctx: &Ctx<'_>,
    ) -> Result<Value, Diagnostic> {
        match name {
            "der" => {
                let [ast::Arg::Positional(a)] = args else {
                    return Err(Diagnostic::error("`der` takes one argument", span, "here"));
                };
                let val = self.value(a, ctx)?;
                let mut chain = Vec::new();
                let r = array::map(&val, &mut |x, _| match x {
                    Expr::Var(var) => Ok((Expr::Der(var), Ty::Real)),
                    other => {
                        let d = self.time_derivative(&other)?;
                        d.visit(&mut |s| {
                            if let Expr::Der(v) = s {
                                chain.push((*v, span));
                            }
                        });
                        Ok((d, Ty::Real))
                    }
                })
                .map_err(|m| Diagnostic::error(m, a.span, "in this `der`"));
                self.chain_rule.extend(chain);
                return r;
            }
            "String" => return self.string_call(args, span, ctx),
            // `pure(f(x))` calls an impure function as if it were pure
            "pure" => {
                let [ast::Arg::Positional(a)] = args else {
                    return Err(Diagnostic::error("`pure` takes one argument", span, "here"));
                };
                return self.value(a, ctx);
            }
            "Integer" => {
                let [ast::Arg::Positional(a)] = args else {
                    return Err(Diagnostic::error(
                        "`Integer` takes one argument",
                        span,
                        "here",
                    ));
                };
                let val = self.value(a, ctx)?;
                return array::map(&val, &mut |x, _| Ok((x, Ty::Integer)))
                    .map_err(|m| Diagnostic::error(m, a.span, "here"));
            }
            "homotopy" => {
                // At least the actual expression, as the specification allows.
                let mut actual = None;
                for (k, a) in args.iter().enumerate() {
                    match a {
                        ast::Arg::Positional(e) if k == 0 => actual = Some(e),
                        ast::Arg::Named(n, e) if n.name == "actual" => actual = Some(e),
                        ast::Arg::Positional(_) => {}
                        ast::Arg::Named(n, _) if n.name == "simplified" => {}
                        ast::Arg::Named(n, _) => {
                            return Err(Diagnostic::error(
                                format!("`homotopy` has no argument `{}`", n.name),
                                n.span,
                                "here",
                            ))
                        }
                    }
                }
                let Some(e) = actual else {
                    return Err(Diagnostic::error(
                        "`homotopy(actual, simplified)` needs the actual expression",
                        span,
                        "here",
                    ));
                };
                return self.value(e, ctx);
            }
            "initial" | "terminal" => {
                if !args.is_empty() {
                    return Err(Diagnostic::error(
                        format!("`{name}()` takes no arguments"),
                        span,
                        "here",
                    ));
                }
                let b = if name == "initial" {
                    Builtin::Initial
                } else {
                    Builtin::Terminal
                };
                return Ok(Value::Scalar(Expr::Builtin(b, vec![]), Ty::Boolean));
            }
            "pre" | "edge" | "change" => return self.pre_call(name, args, span, ctx),
            "sample" => {
                let [ast::Arg::Positional(start), ast::Arg::Positional(interval)] = args else {
                    return Err(Diagnostic::error(
                        "`sample` takes two arguments: `sample(start, interval)`",
                        span,
                        "here",
                    ));
                };
                let (s, _) = self.scalar_value(start, ctx)?;
                let (i, _) = self.scalar_value(interval, ctx)?;
                for (e, a) in [(&s, start), (&i, interval)] {
                    if !self.is_parameter_expr(e) {
                        return Err(Diagnostic::error(
                            "the start and interval of `sample` must be parameter expressions",
                            a.span,
                            "changes during the simulation",
                        ));
                    }
                }
                match v::constant(&i) {
                    Some(iv) if iv.is_nan() || iv <= 0.0 => {
                        return Err(Diagnostic::error(
                            format!("the interval of `sample` must be positive, it is {iv}"),
                            interval.span,
                            "here",
                        ));
                    }
                    Some(_) => {}
                    // of parameters: checked before the run (`--set`)
                    None => {
                        let location = self.lib.sources.location(interval.span);
                        self.asserts.push(crate::flat::Assert {
                            condition: Expr::bin(BinOp::Gt, i.clone(), Expr::Num(0.0)),
                            message: vec![
                                MessagePart::Text(
                                    "the interval of `sample` must be positive, it is ".into(),
                                ),
                                MessagePart::Value(
                                    i.clone(),
                                    Format {
                                        kind: FormatKind::Real {
                                            significant_digits: 6,
                                        },
                                        min_length: 0,
                                        left_justified: true,
                                    },
                                ),
                            ],
                            level: crate::flat::AssertLevel::Error,
                            kind: crate::flat::CheckKind::Assert,
                            origin: crate::flat::Origin {
                                kind: crate::flat::OriginKind::Equation,
                                component: String::new(),
                                span: interval.span,
                            },
                            location,
                        });
                    }
                }
                return Ok(Value::Scalar(
                    Expr::Builtin(Builtin::Sample, vec![s, i]),
                    Ty::Boolean,
                ));
            }
            "reinit"
            | "terminate"
            | "delay"
            | "floor"
            | "ceil"
            | "integer"
            | "div"
            | "mod"
            | "rem"
            | "semiLinear"
            | "spatialDistribution"
            | "cardinality"
            | "inStream"
            | "actualStream"
            | "getInstanceName" => {
                return Err(Diagnostic::error(
                    format!("the built-in function `{name}` is not supported yet"),
                    name_span,
                    "not supported yet",
                ))
            }
            "size" | "ndims" | "sum" | "product" | "ones" | "zeros" | "fill" | "identity"
            | "diagonal" | "linspace" | "cat" | "vector" | "scalar" | "matrix" | "cross"
            | "skew" | "transpose" | "outerProduct" | "symmetric" | "array" => {
                return self.array_function(name, args, span, ctx)
            }
            "min" | "max" if args.len() == 1 => return self.array_function(name, args, span, ctx),
            "assert" => {
                return Err(Diagnostic::error(
                    "`assert` is an equation or a statement, not an expression",
                    span,
                    "here",
                ))
            }
            _ => {}
        }
        let Some(b) = Builtin::from_name(name) else {
            return Err(Diagnostic::error(
                format!("unknown function `{name}`"),
                name_span,
                "not a built-in or a function of the library",
            ));
        };
        let mut vals = Vec::new();
        for a in args {
            match a {
                ast::Arg::Positional(e) => vals.push(self.value(e, ctx)?),
                ast::Arg::Named(n, _) => {
                    return Err(Diagnostic::error(
                        format!("`{name}` takes no named argument `{}`", n.name),
                        n.span,
                        "here",
                    ))
                }
            }
        }
        if vals.len() != b.arity() {
            return Err(Diagnostic::error(
                format!(
                    "`{name}` takes {} argument(s), {} given",
                    b.arity(),
                    vals.len()
                ),
                span,
                "here",
            ));
        }
        // a scalar function of arrays applies element by element (§12.4.6)
        let dims: Option<Vec<usize>> = vals
            .iter()
            .find(|x| matches!(x, Value::Array(_)))
            .map(|x| x.dims().to_vec());
        let Some(dims) = dims else {
            let mut xs = Vec::with_capacity(vals.len());
            for x in vals {
                match x {
                    Value::Scalar(e, t) => xs.push((e, t)),
                    other => {
                        return Err(Diagnostic::error(
                            format!("`{name}` needs a number, not {}", other.a_describe()),
                            span,
                            "here",
                        ))
                    }
                }
            }
            return Ok(scalar_builtin(b, xs));
        };
        let n: usize = dims.iter().product();
        let mut cols: Vec<Vec<(Expr, Ty)>> = Vec::with_capacity(vals.len());
        for x in &vals {
            let col = match x {
                Value::Array(_) if x.dims() == dims.as_slice() => array::scalars(x),
                Value::Scalar(e, t) => Ok(vec![(e.clone(), *t); n]),
                other => Err(format!(
                    "`{name}` of arrays of sizes {} and {}",
                    array::shape(&dims),
                    array::shape(other.dims())
                )),
            }
            .map_err(|m| Diagnostic::error(m, span, "here"))?;
            cols.push(col);
        }
        let mut elems = Vec::with_capacity(n);
        for k in 0..n {
            let xs: Vec<(Expr, Ty)> = cols.iter().map(|c| c[k].clone()).collect();
            elems.push(scalar_builtin(b, xs));
        }
        Ok(array::make(dims, elems))
    }

    /// `String(x, significantDigits = 6, minimumLength = 0, leftJustified =
    /// true)`, `String(x, format = "…")`, `String(b)`, `String(e)`.
    fn string_call(
        &mut self,
        args: &'a [ast::Arg],
        span: Span,
        ctx: &Ctx<'_>,
    ) -> Result<Value, Diagnostic> {
        let mut value = None;
        let mut digits = 6usize;
        let mut min_length = 0usize;
        let mut left = true;
        let mut printf = None;
        let mut positional = 0;
        for a in args {
            let (key, e) = match a {
                ast::Arg::Positional(e) => {
                    positional += 1;
                    let key = match positional {
                        1 => "x",
                        // `String(r, 6, 0, true)`: the options in order
                        2 => "significantDigits",
                        3 => "minimumLength",
                        4 => "leftJustified",
                        _ => {
                            return Err(Diagnostic::error(
                                "`String` takes at most four arguments",
                                e.span,
                                "extra argument",
                            ))
                        }
                    };
                    (key, e)
                }
                ast::Arg::Named(n, e) => (n.name.as_str(), e),
            };
            match key {
                "x" | "r" | "i" | "b" | "e" => value = Some(self.value(e, ctx)?),
                "significantDigits" | "minimumLength" => {
                    let (x, _) = self.scalar_value(e, ctx)?;
                    let n = self.eval_expr(&x, e.span, "the option of `String`")?;
                    if !(n >= 0.0 && n.fract() == 0.0) {
                        return Err(Diagnostic::error(
                            format!("`{key}` must be a non-negative integer, got {n}"),
                            e.span,
                            "here",
                        ));
                    }
                    if key == "minimumLength" {
                        min_length = n as usize;
                    } else {
                        digits = n as usize;
                    }
                }
                "leftJustified" => {
                    let (x, _) = self.scalar_value(e, ctx)?;
                    left = self.eval_expr(&x, e.span, "the option of `String`")? != 0.0;
                }
                "format" => match self.value(e, ctx)? {
                    Value::Text(parts) => {
                        let mut text = String::new();
                        for p in parts {
                            match p {
                                MessagePart::Text(t) => text.push_str(&t),
                                MessagePart::Value(..) => {
                                    return Err(Diagnostic::error(
                                        "the format of `String` must be a literal string",
                                        e.span,
                                        "here",
                                    ))
                                }
                            }
                        }
                        printf = Some(text);
                    }
                    other => {
                        return Err(Diagnostic::error(
                            format!(
                                "the format of `String` must be a string, not {}",
                                other.a_describe()
                            ),
                            e.span,
                            "here",
                        ))
                    }
                },
                other => {
                    return Err(Diagnostic::error(
                        format!("`String` has no argument `{other}`"),
                        e.span,
                        "here",
                    ))
                }
            }
        }
        let Some(value) = value else {
            return Err(Diagnostic::error("`String` needs a value", span, "here"));
        };
        let (x, ty) = match value {
            Value::Scalar(x, t) => (x, t),
            Value::Text(t) => return Ok(Value::Text(t)),
            other => {
                return Err(Diagnostic::error(
                    format!("`String` of {} is not supported", other.a_describe()),
                    span,
                    "here",
                ))
            }
        };
        let kind = match (printf, ty) {
            (Some(p), _) => FormatKind::Printf(p),
            (None, Ty::Integer) => FormatKind::Integer,
            (None, Ty::Boolean) => FormatKind::Boolean,
            (None, Ty::Enum(k)) => FormatKind::Enum(k),
            (None, _) => FormatKind::Real {
                significant_digits: digits,
            },
        };
        Ok(Value::Text(vec![MessagePart::Value(
            x,
            Format {
                kind,
                min_length,
                left_justified: left,
            },
        )]))
    }

    /// `d/dt` of an expression of variables, parameters and time, by the
    /// chain rule: `der(m*v) = m*der(v)` for a parameter `m`.
    pub fn time_derivative(&self, e: &Expr) -> Result<Expr, String> {
        use crate::flat::Variability as Vb;
        let d = |x: &Expr| self.time_derivative(x);
        Ok(match e {
            Expr::Num(_) | Expr::Bool(_) | Expr::Str(_) => Expr::Num(0.0),
            Expr::Time => Expr::Num(1.0),
            Expr::Var(var) => match self.vars[*var].variability {
                Vb::Constant | Vb::Parameter => Expr::Num(0.0),
                _ => Expr::Der(*var),
            },
            Expr::Der(var) => {
                return Err(format!(
                    "`der(der({}))`: derivatives of a higher order are not supported yet",
                    self.vars[*var].name
                ))
            }
            Expr::Unary(UnOp::Neg, a) => v::neg(d(a)?),
            Expr::Unary(UnOp::Plus, a) => d(a)?,
            Expr::Unary(UnOp::Not, _) => Expr::Num(0.0),
            Expr::Binary(op, a, b) => {
                let (da, db) = (d(a)?, d(b)?);
                let (a, b) = ((**a).clone(), (**b).clone());
                match op.scalar() {
                    BinOp::Add => v::binary(BinOp::Add, da, db),
                    BinOp::Sub => v::binary(BinOp::Sub, da, db),
                    BinOp::Mul => v::binary(
                        BinOp::Add,
                        v::binary(BinOp::Mul, da, b.clone()),
                        v::binary(BinOp::Mul, a, db),
                    ),
                    BinOp::Div => {
                        // (da*b - a*db) / b^2
                        let num = v::binary(
                            BinOp::Sub,
                            v::binary(BinOp::Mul, da, b.clone()),
                            v::binary(BinOp::Mul, a, db),
                        );
                        v::binary(BinOp::Div, num, v::binary(BinOp::Mul, b.clone(), b))
                    }
                    BinOp::Pow => {
                        if v::constant(&db) == Some(0.0) {
                            // b * a^(b-1) * da
                            let bm1 = v::binary(BinOp::Sub, b.clone(), Expr::Num(1.0));
                            v::binary(
                                BinOp::Mul,
                                v::binary(BinOp::Mul, b, v::binary(BinOp::Pow, a, bm1)),
                                da,
                            )
                        } else {
                            // a^b * (db*log(a) + b*da/a)
                            let ln = Expr::Builtin(Builtin::Log, vec![a.clone()]);
                            let inner = v::binary(
                                BinOp::Add,
                                v::binary(BinOp::Mul, db, ln),
                                v::binary(
                                    BinOp::Div,
                                    v::binary(BinOp::Mul, b.clone(), da),
                                    a.clone(),
                                ),
                            );
                            v::binary(BinOp::Mul, v::binary(BinOp::Pow, a, b), inner)
                        }
                    }
                    _ => Expr::Num(0.0),
                }
            }
            Expr::If(branches, other) => {
                let mut bs = Vec::new();
                for (c, x) in branches {
                    bs.push((c.clone(), d(x)?));
                }
                Expr::If(bs, Box::new(d(other)?))
            }
            // piecewise constant: zero between events
            e if e.is_event_operator() => Expr::Num(0.0),
            Expr::Builtin(b, args) => {
                let b = *b;
                let x = &args[0];
                let dx = d(x)?;
                let f = |b: Builtin, a: &Expr| Expr::Builtin(b, vec![a.clone()]);
                let mul = |a: Expr, b: Expr| v::binary(BinOp::Mul, a, b);
                let div = |a: Expr, b: Expr| v::binary(BinOp::Div, a, b);
                match b {
                    Builtin::NoEvent => Expr::Builtin(Builtin::NoEvent, vec![dx]),
                    Builtin::Smooth => {
                        let inner = d(&args[1])?;
                        let n = v::binary(BinOp::Sub, args[0].clone(), Expr::Num(1.0));
                        Expr::Builtin(Builtin::Smooth, vec![n, inner])
                    }
                    Builtin::Abs => mul(f(Builtin::Sign, x), dx),
                    Builtin::Sign => Expr::Num(0.0),
                    Builtin::Sqrt => div(dx, mul(Expr::Num(2.0), f(Builtin::Sqrt, x))),
                    Builtin::Exp => mul(f(Builtin::Exp, x), dx),
                    Builtin::Log => div(dx, x.clone()),
                    Builtin::Log10 => div(dx, mul(x.clone(), Expr::Num(std::f64::consts::LN_10))),
                    Builtin::Sin => mul(f(Builtin::Cos, x), dx),
                    Builtin::Cos => v::neg(mul(f(Builtin::Sin, x), dx)),
                    Builtin::Tan => {
                        let c = f(Builtin::Cos, x);
                        div(dx, mul(c.clone(), c))
                    }
                    Builtin::Asin | Builtin::Acos => {
                        let s = f(
                            Builtin::Sqrt,
                            &v::binary(BinOp::Sub, Expr::Num(1.0), mul(x.clone(), x.clone())),
                        );
                        let q = div(dx, s);
                        if b == Builtin::Asin {
                            q
                        } else {
                            v::neg(q)
                        }
                    }
                    Builtin::Atan => div(
                        dx,
                        v::binary(BinOp::Add, Expr::Num(1.0), mul(x.clone(), x.clone())),
                    ),
                    Builtin::Sinh => mul(f(Builtin::Cosh, x), dx),
                    Builtin::Cosh => mul(f(Builtin::Sinh, x), dx),
                    Builtin::Tanh => {
                        let t = f(Builtin::Tanh, x);
                        mul(v::binary(BinOp::Sub, Expr::Num(1.0), mul(t.clone(), t)), dx)
                    }
                    Builtin::Min | Builtin::Max => {
                        let y = &args[1];
                        let dy = d(y)?;
                        let op = if b == Builtin::Min {
                            BinOp::Lt
                        } else {
                            BinOp::Gt
                        };
                        Expr::If(
                            vec![(Expr::bin(op, x.clone(), y.clone()), dx)],
                            Box::new(dy),
                        )
                    }
                    Builtin::Atan2 => {
                        // d atan2(y, x) = (x dy - y dx) / (x^2 + y^2), args (y, x)
                        let (yy, xx) = (&args[0], &args[1]);
                        let (dy, dxx) = (dx, d(xx)?);
                        let num = v::binary(BinOp::Sub, mul(xx.clone(), dy), mul(yy.clone(), dxx));
                        let den = v::binary(
                            BinOp::Add,
                            mul(xx.clone(), xx.clone()),
                            mul(yy.clone(), yy.clone()),
                        );
                        div(num, den)
                    }
                    Builtin::Pre | Builtin::Initial | Builtin::Terminal | Builtin::Sample => {
                        Expr::Num(0.0)
                    }
                }
            }
        })
    }
}

/// A scalar built-in of scalar arguments (their number checked), folded
/// where the argument is a number.
fn scalar_builtin(b: Builtin, args: Vec<(Expr, Ty)>) -> Value {
    // (min and max of two integers are integers)
    let mut ty = Ty::Real;
    for (k, (_, t)) in args.iter().enumerate() {
        if k == 0 || *t != ty {
            ty = if k == 0 { *t } else { Ty::Real };
        }
    }
    let mut xs: Vec<Expr> = args.into_iter().map(|a| a.0).collect();
    let ty = match b {
        Builtin::Abs | Builtin::Min | Builtin::Max | Builtin::NoEvent => ty,
        Builtin::Smooth => {
            let x = xs.remove(1);
            return Value::Scalar(Expr::Builtin(b, vec![xs.remove(0), x]), Ty::Real);
        }
        Builtin::Sign => Ty::Integer,
        _ => Ty::Real,
    };
    if let (Some(c), 1) = (xs.first().and_then(v::constant), xs.len()) {
        if !matches!(b, Builtin::NoEvent | Builtin::Smooth) {
            return Value::Scalar(Expr::Num(crate::ir::eval_f1(b, c)), ty);
        }
    }
    Value::Scalar(Expr::Builtin(b, xs), ty)
}

impl<'a> Flattener<'a> {
    /// A non-negative Integer known now (a size, a dimension number).
    fn known_count(&mut self, x: &Value, span: Span, what: &str) -> Result<usize, Diagnostic> {
        let Some(e) = x.scalar() else {
            return Err(Diagnostic::error(
                format!("{what} must be an Integer, not {}", x.a_describe()),
                span,
                "here",
            ));
        };
        let e = e.clone();
        let n = self.eval_expr(&e, span, what)?;
        if !(n >= 0.0 && n.fract() == 0.0 && n < 1e9) {
            return Err(Diagnostic::error(
                format!("{what} must be a non-negative Integer, not {n}"),
                span,
                "here",
            ));
        }
        Ok(n as usize)
    }

    /// The array functions of §10.3.
    fn array_function(
        &mut self,
        name: &str,
        args: &'a [ast::Arg],
        span: Span,
        ctx: &Ctx<'_>,
    ) -> Result<Value, Diagnostic> {
        let mut vals = Vec::with_capacity(args.len());
        for a in args {
            match a {
                ast::Arg::Positional(e) => vals.push((self.value(e, ctx)?, e.span)),
                ast::Arg::Named(n, _) => {
                    return Err(Diagnostic::error(
                        format!("`{name}` takes no named argument `{}`", n.name),
                        n.span,
                        "here",
                    ))
                }
            }
        }
        let err = |m: String| Diagnostic::error(m, span, "here");
        let arity = |k: usize| -> Result<(), Diagnostic> {
            if vals.len() == k {
                Ok(())
            } else {
                Err(Diagnostic::error(
                    format!("`{name}` takes {k} argument(s), {} given", vals.len()),
                    span,
                    "here",
                ))
            }
        };
        let int = |x: f64| Value::num(x, Ty::Integer);
        match name {
            "size" => {
                if vals.len() == 2 {
                    let (a, _) = &vals[0];
                    let k = self.known_count(&vals[1].0, vals[1].1, "the dimension of `size`")?;
                    let dims = a.dims();
                    if k == 0 || k > dims.len() {
                        return Err(err(format!(
                            "`size(a, {k})` of {}: it has {} dimension(s)",
                            a.a_describe(),
                            dims.len()
                        )));
                    }
                    return Ok(int(dims[k - 1] as f64));
                }
                arity(1)?;
                let dims: Vec<Value> = vals[0].0.dims().iter().map(|&d| int(d as f64)).collect();
                Ok(array::make(vec![dims.len()], dims))
            }
            "ndims" => {
                arity(1)?;
                Ok(int(vals[0].0.dims().len() as f64))
            }
            "sum" | "product" | "min" | "max" => {
                arity(1)?;
                let xs = array::scalars(&vals[0].0).map_err(err)?;
                array::reduce(name, xs).map_err(err)
            }
            "ones" | "zeros" | "fill" => {
                let (fill, sizes) = match name {
                    "fill" => {
                        let Some(((s, _), rest)) = vals.split_first() else {
                            return Err(err("`fill(s, n1, n2, …)` needs a value".into()));
                        };
                        (s.clone(), rest)
                    }
                    "ones" => (int(1.0), &vals[..]),
                    _ => (int(0.0), &vals[..]),
                };
                if sizes.is_empty() {
                    return Err(err(format!("`{name}` needs at least one size")));
                }
                let mut dims = Vec::with_capacity(sizes.len());
                for (x, sp) in sizes {
                    dims.push(self.known_count(x, *sp, "a size")?);
                }
                let n: usize = dims.iter().product();
                array::assemble(dims, vec![fill; n]).map_err(err)
            }
            "identity" => {
                arity(1)?;
                let n = self.known_count(&vals[0].0, vals[0].1, "the size of `identity`")?;
                Ok(array::identity(n, Ty::Integer))
            }
            "diagonal" => {
                arity(1)?;
                let xs = vector_of(&vals[0].0).map_err(err)?;
                let n = xs.len();
                let ty = xs.first().map_or(Ty::Integer, |x| x.1);
                let mut elems = Vec::with_capacity(n * n);
                for (i, (x, t)) in xs.iter().enumerate() {
                    for j in 0..n {
                        elems.push(if i == j {
                            Value::Scalar(x.clone(), *t)
                        } else {
                            Value::num(0.0, ty)
                        });
                    }
                }
                Ok(array::make(vec![n, n], elems))
            }
            "linspace" => {
                arity(3)?;
                let n =
                    self.known_count(&vals[2].0, vals[2].1, "the number of points of `linspace`")?;
                if n < 2 {
                    return Err(err(format!("`linspace` needs at least 2 points, not {n}")));
                }
                let (Some(a), Some(b)) = (vals[0].0.scalar(), vals[1].0.scalar()) else {
                    return Err(err("`linspace(x1, x2, n)` of two numbers".into()));
                };
                let (a, b) = (a.clone(), b.clone());
                let step = v::binary(
                    BinOp::Div,
                    v::binary(BinOp::Sub, b, a.clone()),
                    Expr::Num((n - 1) as f64),
                );
                let elems = (0..n)
                    .map(|k| {
                        Value::real(v::binary(
                            BinOp::Add,
                            a.clone(),
                            v::binary(BinOp::Mul, Expr::Num(k as f64), step.clone()),
                        ))
                    })
                    .collect();
                Ok(array::make(vec![n], elems))
            }
            "cat" => {
                let Some(((k, ks), rest)) = vals.split_first() else {
                    return Err(err("`cat(k, a, b, …)` needs the dimension".into()));
                };
                let k = self.known_count(k, *ks, "the dimension of `cat`")?;
                let parts: Vec<Value> = rest.iter().map(|x| x.0.clone()).collect();
                array::cat(k, &parts).map_err(err)
            }
            "array" => array::stack(vals.into_iter().map(|x| x.0).collect()).map_err(err),
            "vector" => {
                arity(1)?;
                let a = &vals[0].0;
                if a.dims().iter().filter(|&&d| d > 1).count() > 1 {
                    return Err(err(format!(
                        "`vector` of {}: at most one dimension may be larger than 1",
                        a.a_describe()
                    )));
                }
                let elems = a.elements();
                Ok(array::make(vec![elems.len()], elems))
            }
            "scalar" => {
                arity(1)?;
                let a = &vals[0].0;
                if a.dims().iter().any(|&d| d != 1) {
                    return Err(err(format!(
                        "`scalar` of {}: every dimension must be 1",
                        a.a_describe()
                    )));
                }
                Ok(a.elements().remove(0))
            }
            "matrix" => {
                arity(1)?;
                let a = array::promote(&vals[0].0, 2);
                let dims = a.dims().to_vec();
                if dims[2..].iter().any(|&d| d != 1) {
                    return Err(err(format!(
                        "`matrix` of {}: the dimensions after the second must be 1",
                        a.a_describe()
                    )));
                }
                Ok(array::make(dims[..2].to_vec(), a.elements()))
            }
            "transpose" => {
                arity(1)?;
                array::transpose(&vals[0].0).map_err(err)
            }
            "outerProduct" => {
                arity(2)?;
                let (x, y) = (
                    vector_of(&vals[0].0).map_err(err)?,
                    vector_of(&vals[1].0).map_err(err)?,
                );
                let mut elems = Vec::with_capacity(x.len() * y.len());
                for (a, ta) in &x {
                    for (b, tb) in &y {
                        elems.push(Value::Scalar(
                            v::binary(BinOp::Mul, a.clone(), b.clone()),
                            array::scalar_type(BinOp::Mul, *ta, *tb),
                        ));
                    }
                }
                Ok(array::make(vec![x.len(), y.len()], elems))
            }
            "symmetric" => {
                arity(1)?;
                let a = &vals[0].0;
                let dims = a.dims().to_vec();
                if dims.len() != 2 || dims[0] != dims[1] {
                    return Err(err(format!(
                        "`symmetric` of {}: it needs a square matrix",
                        a.a_describe()
                    )));
                }
                let n = dims[0];
                let e = a.elements();
                let mut elems = Vec::with_capacity(n * n);
                for i in 0..n {
                    for j in 0..n {
                        elems.push(if i <= j {
                            e[i * n + j].clone()
                        } else {
                            e[j * n + i].clone()
                        });
                    }
                }
                Ok(array::make(dims, elems))
            }
            "cross" => {
                arity(2)?;
                let (x, y) = (
                    vector_of(&vals[0].0).map_err(err)?,
                    vector_of(&vals[1].0).map_err(err)?,
                );
                if x.len() != 3 || y.len() != 3 {
                    return Err(err("`cross` of two vectors of 3 elements".into()));
                }
                let m = |a: &Expr, b: &Expr| v::binary(BinOp::Mul, a.clone(), b.clone());
                let c = |i: usize, j: usize| {
                    Value::real(v::binary(
                        BinOp::Sub,
                        m(&x[i].0, &y[j].0),
                        m(&x[j].0, &y[i].0),
                    ))
                };
                Ok(array::make(vec![3], vec![c(1, 2), c(2, 0), c(0, 1)]))
            }
            "skew" => {
                arity(1)?;
                let x = vector_of(&vals[0].0).map_err(err)?;
                if x.len() != 3 {
                    return Err(err("`skew` of a vector of 3 elements".into()));
                }
                let z = || Value::num(0.0, Ty::Real);
                let p = |i: usize| Value::real(x[i].0.clone());
                let n = |i: usize| Value::real(v::neg(x[i].0.clone()));
                Ok(array::make(
                    vec![3, 3],
                    vec![z(), n(2), p(1), p(2), z(), n(0), n(1), p(0), z()],
                ))
            }
            other => Err(err(format!("unknown array function `{other}`"))),
        }
    }

    /// `a:b` or `a:step:b`, its bounds known now.
    pub(super) fn range(
        &mut self,
        start: &'a ast::Expr,
        step: Option<&'a ast::Expr>,
        stop: &'a ast::Expr,
        span: Span,
        ctx: &Ctx<'_>,
    ) -> Result<Value, Diagnostic> {
        let mut integer = true;
        let mut known = |f: &mut Self, e: &'a ast::Expr| -> Result<f64, Diagnostic> {
            let (x, t) = f.scalar_value(e, ctx)?;
            integer &= t == Ty::Integer;
            f.eval_expr(&x, e.span, "the bounds of a range")
        };
        let a = known(self, start)?;
        let s = match step {
            Some(s) => known(self, s)?,
            None => 1.0,
        };
        let b = known(self, stop)?;
        if s == 0.0 || !s.is_finite() || !a.is_finite() || !b.is_finite() {
            return Err(Diagnostic::error(
                format!("the range {a}:{s}:{b} has no finite number of values"),
                span,
                "here",
            ));
        }
        let n = ((b - a) / s + 1e-9).floor();
        let count = if n < 0.0 { 0 } else { n as usize + 1 };
        if count > MAX_RANGE {
            return Err(Diagnostic::error(
                format!("the range {a}:{s}:{b} has more than {MAX_RANGE} values"),
                span,
                "here",
            ));
        }
        let ty = if integer { Ty::Integer } else { Ty::Real };
        let elems = (0..count)
            .map(|k| Value::num(a + s * k as f64, ty))
            .collect();
        Ok(array::make(vec![count], elems))
    }

    /// The values an iterator takes: the elements of its range, a vector.
    pub fn iterator_values(
        &mut self,
        idx: &'a ast::ForIndex,
        ctx: &Ctx<'_>,
        span: Span,
    ) -> Result<Vec<Value>, Diagnostic> {
        let Some(range) = &idx.range else {
            return Err(Diagnostic::error(
                format!(
                    "the iterator `{}` needs its range (`for {} in 1:n`)",
                    idx.name.name, idx.name.name
                ),
                span,
                "here",
            )
            .with_help("hydro does not deduce a range from the subscripts it is used in"));
        };
        let val = self.value(range, ctx)?;
        match &val {
            Value::Array(a) if a.dims.len() == 1 => Ok(a.elems.clone()),
            other => Err(Diagnostic::error(
                format!(
                    "the range of an iterator must be a vector, not {}",
                    other.a_describe()
                ),
                range.span,
                "here",
            )),
        }
    }

    /// Call `f` for each combination of the iterators' values (the first
    /// iterator outermost), with the iterators among the local names.
    pub fn iterate(
        &mut self,
        indices: &'a [ast::ForIndex],
        ctx: &Ctx<'_>,
        span: Span,
        f: &mut dyn FnMut(&mut Self, &Ctx<'_>) -> Result<(), Diagnostic>,
    ) -> Result<(), Diagnostic> {
        let Some((first, rest)) = indices.split_first() else {
            return f(self, ctx);
        };
        let vals = self.iterator_values(first, ctx, span)?;
        let mut locals: Locals = ctx.locals.cloned().unwrap_or_default();
        for x in vals {
            locals.set(&first.name.name, x);
            let inner = ctx.with_locals(&locals);
            self.iterate(rest, &inner, span, f)?;
        }
        Ok(())
    }

    /// `sum(e for i in r)`, and `product`, `min`, `max`.
    pub(super) fn reduction(
        &mut self,
        func: &'a ast::Name,
        body: &'a ast::Expr,
        indices: &'a [ast::ForIndex],
        span: Span,
        ctx: &Ctx<'_>,
    ) -> Result<Value, Diagnostic> {
        let name = func.dotted();
        // `array(e for i in r)` is the comprehension `{e for i in r}`
        if name == "array" {
            return self.comprehension(body, indices, ctx);
        }
        if !matches!(name.as_str(), "sum" | "product" | "min" | "max") {
            return Err(Diagnostic::error(
                format!("`{name}(… for …)`: the reductions are sum, product, min and max (and `array` the constructor)"),
                func.span,
                "here",
            ));
        }
        let mut vals = Vec::new();
        self.iterate(indices, ctx, span, &mut |f, c| {
            vals.push(f.value(body, c)?);
            Ok(())
        })?;
        let op = match name.as_str() {
            "sum" => BinOp::Add,
            "product" => BinOp::EMul,
            _ => {
                let mut xs = Vec::with_capacity(vals.len());
                for x in &vals {
                    xs.extend(
                        array::scalars(x).map_err(|m| Diagnostic::error(m, body.span, "here"))?,
                    );
                    if !x.dims().is_empty() {
                        return Err(Diagnostic::error(
                            format!("`{name}(… for …)` of arrays"),
                            body.span,
                            "here",
                        ));
                    }
                }
                return array::reduce(&name, xs).map_err(|m| Diagnostic::error(m, span, "here"));
            }
        };
        let mut it = vals.into_iter();
        let Some(mut acc) = it.next() else {
            return array::reduce(&name, Vec::new())
                .map_err(|m| Diagnostic::error(m, span, "here"));
        };
        for x in it {
            acc = array::binary_owned(op, acc, x)
                .map_err(|m| Diagnostic::error(m, body.span, "here"))?;
        }
        Ok(acc)
    }

    /// `{e for i in u, j in v}`: the last iterator gives the first
    /// dimension (§10.4.2.1: it is `{{e for i in u} for j in v}`).
    pub(super) fn comprehension(
        &mut self,
        body: &'a ast::Expr,
        indices: &'a [ast::ForIndex],
        ctx: &Ctx<'_>,
    ) -> Result<Value, Diagnostic> {
        let Some((last, init)) = indices.split_last() else {
            return self.value(body, ctx);
        };
        let vals = self.iterator_values(last, ctx, body.span)?;
        let mut locals: Locals = ctx.locals.cloned().unwrap_or_default();
        let mut out = Vec::with_capacity(vals.len());
        for x in vals {
            locals.set(&last.name.name, x);
            let inner = ctx.with_locals(&locals);
            out.push(self.comprehension(body, init, &inner)?);
        }
        array::stack(out).map_err(|m| Diagnostic::error(m, body.span, "here"))
    }
}

/// Most values of a range.
const MAX_RANGE: usize = 10_000_000;

/// The scalar elements of a vector.
fn vector_of(a: &Value) -> Result<Vec<(Expr, Ty)>, String> {
    if a.dims().len() != 1 {
        return Err(format!("expected a vector, found {}", a.a_describe()));
    }
    array::scalars(a)
}
