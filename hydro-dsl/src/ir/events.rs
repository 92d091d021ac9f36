//! Time events: a relation of time and parameters only, affine in time,
//! holds before or after one instant, which the solver steps onto.

use crate::ast::BinOp;
use crate::flat::{Expr, FlatModel};

/// The threshold `c` of a relation of time and parameters only, and whether
/// it holds after `c` (else before): `time OP c`, `c OP time`, or any
/// `a OP b` with `a - b = A·time + B`, `A` a nonzero number and `B` of
/// parameters (`time - t0 > 1`, `2*time >= T`), at `c = -B/A`.
pub(super) fn time_threshold(m: &FlatModel, op: BinOp, a: &Expr, b: &Expr) -> Option<(Expr, bool)> {
    let param_only = |e: &Expr| m.reads_parameters_only(e);
    match (a, b) {
        // time > c, time >= c hold after c; time < c, time <= c before.
        (Expr::Time, c) if param_only(c) => Some((c.clone(), matches!(op, BinOp::Gt | BinOp::Ge))),
        (c, Expr::Time) if param_only(c) => Some((c.clone(), matches!(op, BinOp::Lt | BinOp::Le))),
        _ => {
            use crate::analysis::{affine_in, constant_value, neg, sub};
            let is_time = |s: &Expr| matches!(s, Expr::Time);
            let (ca, ba) = affine_in(a, &is_time)?;
            let (cb, bb) = affine_in(b, &is_time)?;
            let slope = constant_value(&sub(ca, cb)?)?;
            let rest = sub(ba, bb);
            if slope == 0.0 || !slope.is_finite() || !rest.as_ref().is_none_or(param_only) {
                return None;
            }
            // A·time + B OP 0: time OP c for A > 0, the reverse for A < 0
            let c = match rest {
                Some(r) => Expr::bin(BinOp::Div, neg(r), Expr::Num(slope)),
                None => Expr::Num(0.0),
            };
            let greater = matches!(op, BinOp::Gt | BinOp::Ge);
            Some((c, greater == (slope > 0.0)))
        }
    }
}
