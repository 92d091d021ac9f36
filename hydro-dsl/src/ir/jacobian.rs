//! The Jacobian by forward symbolic differentiation of the tape: each
//! register's sparse gradient, as new instructions on the same tape.

use crate::ast::BinOp;
use crate::flat::Builtin;

use super::lower::Lower;
use super::tape::{Op, Reg};

/// Forward symbolic differentiation: the sparse gradient (column, register)
/// of every register with respect to `[x; z]`.
pub(super) fn differentiate(l: &mut Lower<'_>, n: usize, nx: usize) -> Vec<Vec<(u32, Reg)>> {
    let mut grads: Vec<Vec<(u32, Reg)>> = Vec::with_capacity(n);
    for i in 0..n {
        let op = l.ops[i];
        let g: Vec<(u32, Reg)> = match op {
            Op::State(k) => vec![(k, l.konst(1.0))],
            Op::Alg(k) => vec![(nx as u32 + k, l.konst(1.0))],
            Op::Const(_)
            | Op::Time
            | Op::Param(_)
            | Op::Mode(_)
            | Op::Disc(_)
            | Op::Sample(..)
            | Op::Cmp(..)
            | Op::And(..)
            | Op::Or(..)
            | Op::Not(_) => vec![],
            Op::Neg(a) => map(l, &grads[a as usize], |l, d| l.neg(d)),
            Op::Add(a, b) => combine(l, &grads[a as usize], &grads[b as usize], |l, x, y| {
                l.add(x, y)
            }),
            Op::Sub(a, b) => combine(l, &grads[a as usize], &grads[b as usize], |l, x, y| {
                l.sub(x, y)
            }),
            Op::Mul(a, b) => {
                let ga: Vec<_> = map(l, &grads[a as usize].clone(), |l, d| l.mul(d, b));
                let gb: Vec<_> = map(l, &grads[b as usize].clone(), |l, d| l.mul(a, d));
                combine(l, &ga, &gb, |l, x, y| l.add(x, y))
            }
            Op::Div(a, b) => {
                // d(a/b) = (da - (a/b) db) / b
                let q = i as Reg;
                let gb: Vec<_> = map(l, &grads[b as usize].clone(), |l, d| l.mul(q, d));
                let num = combine(l, &grads[a as usize].clone(), &gb, |l, x, y| l.sub(x, y));
                map(l, &num, |l, d| l.div(d, b))
            }
            Op::Pow(a, b) => {
                let this = i as Reg;
                if grads[b as usize].is_empty() {
                    // d(a^b) = b a^(b-1) da
                    let one = l.konst(1.0);
                    let bm1 = l.sub(b, one);
                    let p = l.push(Op::Pow(a, bm1));
                    let coef = l.mul(b, p);
                    map(l, &grads[a as usize].clone(), |l, d| l.mul(coef, d))
                } else {
                    // d(a^b) = a^b (db ln a + b da / a)
                    let ln = l.push(Op::F1(Builtin::Log, a));
                    let t1: Vec<_> = map(l, &grads[b as usize].clone(), |l, d| l.mul(d, ln));
                    let ba = l.div(b, a);
                    let t2: Vec<_> = map(l, &grads[a as usize].clone(), |l, d| l.mul(ba, d));
                    let s = combine(l, &t1, &t2, |l, x, y| l.add(x, y));
                    map(l, &s, |l, d| l.mul(this, d))
                }
            }
            Op::F1(f, a) => {
                let ga = grads[a as usize].clone();
                if ga.is_empty() {
                    vec![]
                } else {
                    let this = i as Reg;
                    let coef = f1_derivative(l, f, a, this);
                    match coef {
                        Some(c) => map(l, &ga, |l, d| l.mul(c, d)),
                        None => vec![],
                    }
                }
            }
            Op::F2(f, a, b) => {
                let (ga, gb) = (grads[a as usize].clone(), grads[b as usize].clone());
                match f {
                    Builtin::Atan2 => {
                        // d atan2(a, b) = (b da - a db) / (a^2 + b^2)
                        let aa = l.mul(a, a);
                        let bb = l.mul(b, b);
                        let den = l.add(aa, bb);
                        let t1: Vec<_> = map(l, &ga, |l, d| l.mul(b, d));
                        let t2: Vec<_> = map(l, &gb, |l, d| l.mul(a, d));
                        let s = combine(l, &t1, &t2, |l, x, y| l.sub(x, y));
                        map(l, &s, |l, d| l.div(d, den))
                    }
                    _ => {
                        let op = if f == Builtin::Min {
                            BinOp::Lt
                        } else {
                            BinOp::Gt
                        };
                        let c = l.push(Op::Cmp(op, a, b));
                        combine(l, &ga, &gb, |l, x, y| l.push(Op::Select(c, x, y)))
                    }
                }
            }
            Op::Select(c, a, b) => {
                let (ga, gb) = (grads[a as usize].clone(), grads[b as usize].clone());
                combine(l, &ga, &gb, |l, x, y| {
                    if x == y {
                        x
                    } else {
                        l.push(Op::Select(c, x, y))
                    }
                })
            }
        };
        grads.push(g);
    }
    grads
}

fn f1_derivative(l: &mut Lower<'_>, f: Builtin, a: Reg, this: Reg) -> Option<Reg> {
    use Builtin::*;
    let one = l.konst(1.0);
    Some(match f {
        Sqrt => {
            let two = l.konst(2.0);
            let d = l.mul(two, this);
            l.div(one, d)
        }
        Exp => this,
        Log => l.div(one, a),
        Log10 => {
            let ln10 = l.konst(std::f64::consts::LN_10);
            let d = l.mul(a, ln10);
            l.div(one, d)
        }
        Sin => l.push(Op::F1(Cos, a)),
        Cos => {
            let s = l.push(Op::F1(Sin, a));
            l.neg(s)
        }
        Tan => {
            let c = l.push(Op::F1(Cos, a));
            let cc = l.mul(c, c);
            l.div(one, cc)
        }
        Asin | Acos => {
            let aa = l.mul(a, a);
            let s = l.sub(one, aa);
            let r = l.push(Op::F1(Sqrt, s));
            let d = l.div(one, r);
            if f == Asin {
                d
            } else {
                l.neg(d)
            }
        }
        Atan => {
            let aa = l.mul(a, a);
            let s = l.add(one, aa);
            l.div(one, s)
        }
        Sinh => l.push(Op::F1(Cosh, a)),
        Cosh => l.push(Op::F1(Sinh, a)),
        Tanh => {
            let tt = l.mul(this, this);
            l.sub(one, tt)
        }
        Abs => l.push(Op::F1(Sign, a)),
        Sign => return None,
        NoEvent | Smooth | Min | Max | Atan2 => one,
        Pre | Initial | Terminal | Sample => return None,
    })
}

fn map(
    l: &mut Lower<'_>,
    g: &[(u32, Reg)],
    mut f: impl FnMut(&mut Lower<'_>, Reg) -> Reg,
) -> Vec<(u32, Reg)> {
    let mut out = Vec::with_capacity(g.len());
    for &(c, d) in g {
        let r = f(l, d);
        if !l.is_const(r, 0.0) {
            out.push((c, r));
        }
    }
    out
}

/// Merge two sparse gradients; a missing entry is zero.
fn combine(
    l: &mut Lower<'_>,
    a: &[(u32, Reg)],
    b: &[(u32, Reg)],
    mut f: impl FnMut(&mut Lower<'_>, Reg, Reg) -> Reg,
) -> Vec<(u32, Reg)> {
    let zero = l.konst(0.0);
    let (mut i, mut j) = (0, 0);
    let mut out = Vec::with_capacity(a.len() + b.len());
    while i < a.len() || j < b.len() {
        let (c, x, y) = match (a.get(i), b.get(j)) {
            (Some(&(ca, xa)), Some(&(cb, _))) if ca < cb => {
                i += 1;
                (ca, xa, zero)
            }
            (Some(&(ca, _)), Some(&(cb, yb))) if cb < ca => {
                j += 1;
                (cb, zero, yb)
            }
            (Some(&(ca, xa)), Some(&(_, yb))) => {
                i += 1;
                j += 1;
                (ca, xa, yb)
            }
            (Some(&(ca, xa)), None) => {
                i += 1;
                (ca, xa, zero)
            }
            (None, Some(&(cb, yb))) => {
                j += 1;
                (cb, zero, yb)
            }
            (None, None) => break,
        };
        let r = f(l, x, y);
        if !l.is_const(r, 0.0) {
            out.push((c, r));
        }
    }
    out
}
