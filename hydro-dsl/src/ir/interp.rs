//! The interpreter of the tape, and the arithmetic both backends share
//! (`pow`, the built-in functions), so that they give the same numbers.

use crate::ast::{BinOp, UnOp};
use crate::flat::{Builtin, Expr, VarId};

use super::tape::{Op, Reg, Tape};

#[inline]
pub fn eval_f1(b: Builtin, x: f64) -> f64 {
    use Builtin::*;
    match b {
        Abs => x.abs(),
        Sign => {
            if x > 0.0 {
                1.0
            } else if x < 0.0 {
                -1.0
            } else {
                0.0
            }
        }
        Sqrt => x.sqrt(),
        Exp => x.exp(),
        Log => x.ln(),
        Log10 => x.log10(),
        Sin => x.sin(),
        Cos => x.cos(),
        Tan => x.tan(),
        Asin => x.asin(),
        Acos => x.acos(),
        Atan => x.atan(),
        Sinh => x.sinh(),
        Cosh => x.cosh(),
        Tanh => x.tanh(),
        NoEvent | Smooth | Min | Max | Atan2 => x,
        Pre | Initial | Terminal | Sample => f64::NAN,
    }
}

pub fn eval_f2(b: Builtin, x: f64, y: f64) -> f64 {
    match b {
        Builtin::Min => x.min(y),
        Builtin::Max => x.max(y),
        _ => x.atan2(y),
    }
}

/// Evaluate an expression of parameters and constants (`var` gives the
/// value of a variable, `None` if it has none).
pub fn eval_expr(e: &Expr, var: &mut dyn FnMut(VarId) -> Option<f64>) -> Option<f64> {
    Some(match e {
        Expr::Num(v) => *v,
        Expr::Bool(b) => f64::from(u8::from(*b)),
        Expr::Var(v) => var(*v)?,
        Expr::Str(_) | Expr::Time | Expr::Der(_) => return None,
        Expr::Unary(UnOp::Neg, a) => -eval_expr(a, var)?,
        Expr::Unary(UnOp::Plus, a) => eval_expr(a, var)?,
        Expr::Unary(UnOp::Not, a) => f64::from(u8::from(eval_expr(a, var)? == 0.0)),
        Expr::Binary(op, a, b) => {
            let (x, y) = (eval_expr(a, var)?, eval_expr(b, var)?);
            let t = |c: bool| f64::from(u8::from(c));
            match op.scalar() {
                BinOp::Add => x + y,
                BinOp::Sub => x - y,
                BinOp::Mul => x * y,
                BinOp::Div => x / y,
                BinOp::Pow => x.powf(y),
                BinOp::Lt => t(x < y),
                BinOp::Le => t(x <= y),
                BinOp::Gt => t(x > y),
                BinOp::Ge => t(x >= y),
                BinOp::Eq => t(x == y),
                BinOp::Ne => t(x != y),
                BinOp::And => t(x != 0.0 && y != 0.0),
                BinOp::Or => t(x != 0.0 || y != 0.0),
                BinOp::EAdd | BinOp::ESub | BinOp::EMul | BinOp::EDiv | BinOp::EPow => f64::NAN,
            }
        }
        Expr::If(branches, other) => {
            for (c, v) in branches {
                if eval_expr(c, var)? != 0.0 {
                    return eval_expr(v, var);
                }
            }
            eval_expr(other, var)?
        }
        Expr::Builtin(b, args) => match b {
            Builtin::NoEvent => eval_expr(&args[0], var)?,
            Builtin::Smooth => eval_expr(&args[1], var)?,
            Builtin::Min | Builtin::Max | Builtin::Atan2 => {
                eval_f2(*b, eval_expr(&args[0], var)?, eval_expr(&args[1], var)?)
            }
            _ => eval_f1(*b, eval_expr(&args[0], var)?),
        },
    })
}

impl Tape {
    /// Evaluate the instructions `prog` into `regs` (length `ops.len()`),
    /// with parameters `p` and the discrete state `d` (with its flags).
    #[allow(clippy::too_many_arguments)]
    pub fn run(
        &self,
        prog: &[u32],
        t: f64,
        x: &[f64],
        z: &[f64],
        p: &[f64],
        d: &[f64],
        modes: &[bool],
        regs: &mut [f64],
    ) {
        let b = |v: bool| if v { 1.0 } else { 0.0 };
        for &i in prog {
            let i = i as usize;
            let r = |k: Reg| regs[k as usize];
            let v = match self.ops[i] {
                Op::Const(c) => c,
                Op::Time => t,
                Op::State(k) => x[k as usize],
                Op::Alg(k) => z[k as usize],
                Op::Param(k) => p[k as usize],
                Op::Mode(k) => b(modes[k as usize]),
                Op::Disc(k) => d[k as usize],
                Op::Sample(s, iv, a) => {
                    b(r(a) != 0.0 && super::tape::sample_instant(t, r(s), r(iv)))
                }
                Op::Neg(a) => -r(a),
                Op::Add(a, c) => r(a) + r(c),
                Op::Sub(a, c) => r(a) - r(c),
                Op::Mul(a, c) => r(a) * r(c),
                Op::Div(a, c) => r(a) / r(c),
                Op::Pow(a, c) => pow(r(a), r(c)),
                Op::F1(f, a) => eval_f1(f, r(a)),
                Op::F2(f, a, c) => eval_f2(f, r(a), r(c)),
                Op::Cmp(o, a, c) => {
                    let (x, y) = (r(a), r(c));
                    b(match o {
                        BinOp::Lt => x < y,
                        BinOp::Le => x <= y,
                        BinOp::Gt => x > y,
                        BinOp::Ge => x >= y,
                        BinOp::Eq => x == y,
                        _ => x != y,
                    })
                }
                Op::And(a, c) => b(r(a) != 0.0 && r(c) != 0.0),
                Op::Or(a, c) => b(r(a) != 0.0 || r(c) != 0.0),
                Op::Not(a) => b(r(a) == 0.0),
                Op::Select(c, a, e) => {
                    if r(c) != 0.0 {
                        r(a)
                    } else {
                        r(e)
                    }
                }
            };
            regs[i] = v;
        }
    }

    /// Parameter values from their bindings, with `overrides` (index, value)
    /// pinned.
    pub fn parameter_values(&self, overrides: &[(usize, f64)]) -> Vec<f64> {
        let mut p: Vec<f64> = Vec::with_capacity(self.params.len());
        for (i, par) in self.params.iter().enumerate() {
            let v = match overrides.iter().rev().find(|o| o.0 == i) {
                Some(o) => o.1,
                None => eval_expr(&par.binding, &mut |k| p.get(k).copied()).unwrap_or(f64::NAN),
            };
            p.push(v);
        }
        p
    }

    /// Evaluate a start-value expression with parameter values `p`.
    pub fn eval_start(e: &Expr, p: &[f64]) -> f64 {
        eval_expr(e, &mut |k| p.get(k).copied()).unwrap_or(f64::NAN)
    }
}

/// `x^y` with the integer exponents of models computed exactly, and the
/// quarter powers of orifice laws (`(dp² + δ²)^0.25` and its derivative's
/// `^-0.75`) by square roots, within an ulp or two of `powf` and several
/// times cheaper. With a constant exponent the branch folds away in
/// generated code.
#[inline]
pub fn pow(x: f64, y: f64) -> f64 {
    if y == 2.0 {
        x * x
    } else if y == 1.0 {
        x
    } else if y == 0.5 {
        x.sqrt()
    } else if y == -0.5 {
        1.0 / x.sqrt()
    } else if y == 0.25 {
        x.sqrt().sqrt()
    } else if y == -0.25 {
        1.0 / x.sqrt().sqrt()
    } else if y == 0.75 {
        let s = x.sqrt();
        s * s.sqrt()
    } else if y == -0.75 {
        let s = x.sqrt();
        1.0 / (s * s.sqrt())
    } else if y == 1.5 {
        x * x.sqrt()
    } else if y.fract() == 0.0 && y.abs() < 64.0 {
        x.powi(y as i32)
    } else {
        x.powf(y)
    }
}

#[cfg(test)]
mod pow_tests {
    use super::pow;

    /// Relative difference in units of the last place.
    fn ulps(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs() / f64::EPSILON
    }

    #[test]
    fn special_exponents_agree_with_powf() {
        let ys = [
            2.0, 1.0, 0.5, -0.5, 0.25, -0.25, 0.75, -0.75, 1.5, 3.0, -2.0, 0.3,
        ];
        // (no underflow or overflow of x^3 or x^-2 in this range)
        let mut x = 1e-100;
        while x < 1e100 {
            for &y in &ys {
                let (ours, reference) = (pow(x, y), x.powf(y));
                assert!(
                    ulps(ours, reference) <= 3.0,
                    "{x}^{y}: {ours} against powf {reference}"
                );
            }
            x *= 1.7;
        }
        // the edges: zero, infinity, negative bases
        for &y in &ys {
            assert_eq!(pow(f64::INFINITY, y), f64::INFINITY.powf(y), "inf^{y}");
            assert_eq!(pow(0.0, y), 0.0f64.powf(y), "0^{y}");
        }
        for y in [0.5, -0.5, 0.25, -0.25, 0.75, -0.75, 1.5, 0.3] {
            assert!(pow(-2.0, y).is_nan(), "(-2)^{y}");
        }
        assert_eq!(pow(-2.0, 3.0), -8.0);
    }
}
