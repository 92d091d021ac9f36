//! Array values (Modelica chapter 10): shapes, construction, subscripts,
//! element-wise and matrix arithmetic, and the array built-ins that need
//! no evaluation.
//!
//! Arrays are scalarised while flattening: an array value is its elements
//! (scalars or records, never arrays) in row-major order with its
//! dimensions, and every operation here works element by element on the
//! scalar expressions. Nothing after flattening sees an array.

use std::rc::Rc;

use crate::ast::{BinOp, UnOp};
use crate::flat::{Builtin, Expr};

use super::value::{self as v, Ty, Value};

/// An array: its dimensions and its elements in row-major order.
#[derive(Debug, Clone, PartialEq)]
pub struct Array {
    pub dims: Vec<usize>,
    pub elems: Vec<Value>,
}

/// One subscript, known when the model is translated (0-based).
#[derive(Debug, Clone, PartialEq)]
pub enum Sub {
    /// One index: the dimension goes away.
    One(usize),
    /// Several indices (a range, a vector): the dimension stays.
    Many(Vec<usize>),
    /// `:`, every index.
    All,
}

/// `[3, 2]`, for messages.
pub fn shape(dims: &[usize]) -> String {
    let d: Vec<String> = dims.iter().map(|d| d.to_string()).collect();
    format!("[{}]", d.join(", "))
}

/// A value from dimensions and elements; no dimensions is the element.
pub fn make(dims: Vec<usize>, mut elems: Vec<Value>) -> Value {
    if dims.is_empty() && elems.len() == 1 {
        return elems.remove(0);
    }
    Value::Array(Rc::new(Array { dims, elems }))
}

impl Value {
    /// The dimensions (none for a scalar or a record).
    pub fn dims(&self) -> &[usize] {
        match self {
            Value::Array(a) => &a.dims,
            _ => &[],
        }
    }

    /// The elements in row-major order (the value itself if not an array).
    pub fn elements(&self) -> Vec<Value> {
        match self {
            Value::Array(a) => a.elems.clone(),
            other => vec![other.clone()],
        }
    }

    /// What the value is, with its size: `Real[3]`, `record`.
    pub fn describe(&self) -> String {
        match self {
            Value::Array(a) => {
                let elem = a.elems.first().map_or("Real", |e| e.kind());
                format!("{elem}{}", shape(&a.dims))
            }
            other => other.kind().to_string(),
        }
    }

    /// [`Self::describe`] with its article: `a Real[3]`, `an Integer`.
    pub fn a_describe(&self) -> String {
        let d = self.describe();
        let vowel = d.starts_with(['A', 'E', 'I', 'O', 'U', 'a', 'e', 'i', 'o', 'u']);
        format!("{} {d}", if vowel { "an" } else { "a" })
    }
}

/// Row-major strides of `dims`.
fn strides(dims: &[usize]) -> Vec<usize> {
    let mut s = vec![1; dims.len()];
    for k in (0..dims.len().saturating_sub(1)).rev() {
        s[k] = s[k + 1] * dims[k + 1];
    }
    s
}

/// The multi-index (0-based) of flat position `flat` in an array of `dims`.
pub fn unflatten(dims: &[usize], mut flat: usize) -> Vec<usize> {
    let st = strides(dims);
    let mut idx = Vec::with_capacity(dims.len());
    for s in st {
        idx.push(flat / s);
        flat %= s;
    }
    idx
}

/// Subscripts `subs` of an array of `dims` (missing trailing subscripts
/// take everything): the dimensions of the result and the flat positions
/// it takes, in order.
pub fn select(dims: &[usize], subs: &[Sub]) -> Result<(Vec<usize>, Vec<usize>), String> {
    if subs.len() > dims.len() {
        return Err(format!(
            "{} subscripts for an array of {} dimension(s) {}",
            subs.len(),
            dims.len(),
            shape(dims)
        ));
    }
    let st = strides(dims);
    let mut out_dims = Vec::new();
    let mut flats = vec![0usize];
    for (k, &d) in dims.iter().enumerate() {
        let idx: Vec<usize> = match subs.get(k).unwrap_or(&Sub::All) {
            Sub::One(i) => vec![*i],
            Sub::Many(is) => is.clone(),
            Sub::All => (0..d).collect(),
        };
        if let Some(bad) = idx.iter().find(|&&i| i >= d) {
            return Err(format!(
                "index {} is out of range: the dimension has size {d}",
                bad + 1
            ));
        }
        if !matches!(subs.get(k), Some(Sub::One(_))) {
            out_dims.push(idx.len());
        }
        let mut next = Vec::with_capacity(flats.len() * idx.len());
        for f in &flats {
            for i in &idx {
                next.push(f + i * st[k]);
            }
        }
        flats = next;
    }
    Ok((out_dims, flats))
}

/// `a[subs]`.
pub fn subscript(a: &Value, subs: &[Sub]) -> Result<Value, String> {
    let Value::Array(arr) = a else {
        return Err(format!("{} has no elements to subscript", a.a_describe()));
    };
    let (dims, flats) = select(&arr.dims, subs)?;
    Ok(make(
        dims,
        flats.into_iter().map(|f| arr.elems[f].clone()).collect(),
    ))
}

/// Values in the shape `dims` (each of one size, which becomes the
/// trailing dimensions).
pub fn assemble(dims: Vec<usize>, vals: Vec<Value>) -> Result<Value, String> {
    if dims.is_empty() {
        return vals
            .into_iter()
            .next()
            .ok_or_else(|| "an empty selection".to_string());
    }
    let inner: Vec<usize> = vals.first().map(|x| x.dims().to_vec()).unwrap_or_default();
    let mut elems = Vec::with_capacity(vals.len());
    for x in &vals {
        if x.dims() != inner.as_slice() {
            return Err(format!(
                "the elements differ in size: {} and {}",
                shape(&inner),
                shape(x.dims())
            ));
        }
        match x {
            Value::Array(a) => elems.extend(a.elems.iter().cloned()),
            other => elems.push(other.clone()),
        }
    }
    let mut d = dims;
    d.extend(inner);
    Ok(Value::Array(Rc::new(Array { dims: d, elems })))
}

/// `{a, b, c}`: the values (all of one size) along a new first dimension.
pub fn stack(vals: Vec<Value>) -> Result<Value, String> {
    let inner: Vec<usize> = vals.first().map(|x| x.dims().to_vec()).unwrap_or_default();
    let mut elems = Vec::new();
    for x in &vals {
        if x.dims() != inner.as_slice() {
            return Err(format!(
                "the elements of an array constructor differ in size: {} and {}",
                shape(&inner),
                shape(x.dims())
            ));
        }
        elems.extend(x.elements());
    }
    let mut dims = vec![vals.len()];
    dims.extend(inner);
    Ok(Value::Array(Rc::new(Array { dims, elems })))
}

/// At least `n` dimensions, adding dimensions of size one at the end
/// (`promote` of the specification).
pub fn promote(a: &Value, n: usize) -> Value {
    let mut dims = a.dims().to_vec();
    if dims.len() >= n {
        return a.clone();
    }
    while dims.len() < n {
        dims.push(1);
    }
    Value::Array(Rc::new(Array {
        dims,
        elems: a.elements(),
    }))
}

/// `cat(k, a, b, …)`: along dimension `k` (1-based).
pub fn cat(k: usize, vals: &[Value]) -> Result<Value, String> {
    let Some(first) = vals.first() else {
        return Err("`cat` needs at least one array".into());
    };
    let nd = first.dims().len();
    if k == 0 || k > nd {
        return Err(format!(
            "`cat` along dimension {k} of arrays of {nd} dimension(s)"
        ));
    }
    let d = k - 1;
    for x in vals {
        let (a, b) = (first.dims(), x.dims());
        if a.len() != b.len() || (0..nd).any(|j| j != d && a[j] != b[j]) {
            return Err(format!(
                "`cat` along dimension {k} of arrays of sizes {} and {}",
                shape(a),
                shape(b)
            ));
        }
    }
    let mut dims = first.dims().to_vec();
    dims[d] = vals.iter().map(|x| x.dims()[d]).sum();
    // the blocks of elements below dimension d are contiguous
    let outer: usize = dims[..d].iter().product();
    let mut elems = Vec::with_capacity(dims.iter().product());
    for o in 0..outer {
        for x in vals {
            let block: usize = x.dims()[d..].iter().product();
            let xs = x.elements();
            elems.extend_from_slice(&xs[o * block..(o + 1) * block]);
        }
    }
    Ok(Value::Array(Rc::new(Array { dims, elems })))
}

/// `[a, b; c, d]`: each row concatenated along the second dimension, the
/// rows along the first.
pub fn matrix_literal(rows: Vec<Vec<Value>>) -> Result<Value, String> {
    let mut rs = Vec::new();
    for row in rows {
        let parts: Vec<Value> = row.iter().map(|x| promote(x, 2)).collect();
        rs.push(cat(2, &parts)?);
    }
    cat(1, &rs)
}

/// Apply `f` to every scalar element.
pub fn map(
    a: &Value,
    f: &mut dyn FnMut(Expr, Ty) -> Result<(Expr, Ty), String>,
) -> Result<Value, String> {
    match a {
        Value::Scalar(x, t) => {
            let (y, u) = f(x.clone(), *t)?;
            Ok(Value::Scalar(y, u))
        }
        Value::Array(arr) => {
            let mut elems = Vec::with_capacity(arr.elems.len());
            for e in &arr.elems {
                elems.push(map(e, f)?);
            }
            Ok(Value::Array(Rc::new(Array {
                dims: arr.dims.clone(),
                elems,
            })))
        }
        other => Err(format!("expected a number, found {}", other.a_describe())),
    }
}

/// The elements of two arrays of one size, or of an array and a scalar
/// (broadcast where `broadcast` allows), paired.
/// The size and the pairs of elements of two operands.
type Pairs = (Vec<usize>, Vec<(Value, Value)>);

fn zip(a: &Value, b: &Value, broadcast: bool) -> Result<Pairs, String> {
    match (a, b) {
        (Value::Array(x), Value::Array(y)) => {
            if x.dims != y.dims {
                return Err(format!(
                    "the sizes {} and {} differ",
                    shape(&x.dims),
                    shape(&y.dims)
                ));
            }
            Ok((
                x.dims.clone(),
                x.elems
                    .iter()
                    .cloned()
                    .zip(y.elems.iter().cloned())
                    .collect(),
            ))
        }
        (Value::Array(x), s) if broadcast => Ok((
            x.dims.clone(),
            x.elems.iter().map(|e| (e.clone(), s.clone())).collect(),
        )),
        (s, Value::Array(y)) if broadcast => Ok((
            y.dims.clone(),
            y.elems.iter().map(|e| (s.clone(), e.clone())).collect(),
        )),
        _ => Err("an array and a scalar".into()),
    }
}

/// The type of `a op b` on scalars.
pub fn scalar_type(op: BinOp, ta: Ty, tb: Ty) -> Ty {
    let op = op.scalar();
    if op.is_relation() || matches!(op, BinOp::And | BinOp::Or) {
        Ty::Boolean
    } else if matches!(op, BinOp::Add | BinOp::Sub | BinOp::Mul)
        && ta == Ty::Integer
        && tb == Ty::Integer
    {
        Ty::Integer
    } else {
        Ty::Real
    }
}

fn scalar_op(op: BinOp, a: &Value, b: &Value) -> Result<Value, String> {
    match (a, b) {
        (Value::Scalar(x, tx), Value::Scalar(y, ty)) => Ok(Value::Scalar(
            v::binary(op, x.clone(), y.clone()),
            scalar_type(op, *tx, *ty),
        )),
        (Value::Text(x), Value::Text(y)) if op.scalar() == BinOp::Add => {
            let mut x = x.clone();
            x.extend(y.iter().cloned());
            Ok(Value::Text(x))
        }
        (a, b) => Err(format!(
            "`{}` cannot be applied to {} and {}",
            op.symbol(),
            a.a_describe(),
            b.a_describe()
        )),
    }
}

fn elementwise(op: BinOp, a: &Value, b: &Value, broadcast: bool) -> Result<Value, String> {
    let (dims, pairs) = zip(a, b, broadcast).map_err(|m| {
        format!(
            "`{}` of {} and {}: {m}",
            op.symbol(),
            a.a_describe(),
            b.a_describe()
        )
    })?;
    let mut elems = Vec::with_capacity(pairs.len());
    for (x, y) in &pairs {
        elems.push(scalar_op(op, x, y)?);
    }
    Ok(Value::Array(Rc::new(Array { dims, elems })))
}

/// The sum of products of pairs of scalars.
fn dot(pairs: impl Iterator<Item = (Value, Value)>) -> Result<Value, String> {
    let mut acc: Option<Value> = None;
    for (x, y) in pairs {
        let p = scalar_op(BinOp::Mul, &x, &y)?;
        acc = Some(match acc {
            None => p,
            Some(s) => scalar_op(BinOp::Add, &s, &p)?,
        });
    }
    Ok(acc.unwrap_or(Value::num(0.0, Ty::Real)))
}

/// Matrix and vector products (`*` of two arrays).
fn product(a: &Array, b: &Array) -> Result<Value, String> {
    let mismatch = || {
        format!(
            "`*` of arrays of sizes {} and {}: the inner dimensions differ",
            shape(&a.dims),
            shape(&b.dims)
        )
    };
    match (a.dims.as_slice(), b.dims.as_slice()) {
        ([n], [m]) => {
            if n != m {
                return Err(mismatch());
            }
            dot(a.elems.iter().cloned().zip(b.elems.iter().cloned()))
        }
        ([n, m], [k]) => {
            if m != k {
                return Err(mismatch());
            }
            let mut elems = Vec::with_capacity(*n);
            for i in 0..*n {
                elems.push(dot(
                    (0..*m).map(|j| (a.elems[i * m + j].clone(), b.elems[j].clone()))
                )?);
            }
            Ok(make(vec![*n], elems))
        }
        ([k], [m, p]) => {
            if k != m {
                return Err(mismatch());
            }
            let mut elems = Vec::with_capacity(*p);
            for j in 0..*p {
                elems.push(dot(
                    (0..*m).map(|i| (a.elems[i].clone(), b.elems[i * p + j].clone()))
                )?);
            }
            Ok(make(vec![*p], elems))
        }
        ([n, m], [k, p]) => {
            if m != k {
                return Err(mismatch());
            }
            let mut elems = Vec::with_capacity(n * p);
            for i in 0..*n {
                for j in 0..*p {
                    elems.push(dot((0..*m).map(|l| {
                        (a.elems[i * m + l].clone(), b.elems[l * p + j].clone())
                    }))?);
                }
            }
            Ok(make(vec![*n, *p], elems))
        }
        _ => Err(format!(
            "`*` of arrays of sizes {} and {} is not defined",
            shape(&a.dims),
            shape(&b.dims)
        )),
    }
}

/// The identity matrix of size `n`.
pub fn identity(n: usize, ty: Ty) -> Value {
    let mut elems = Vec::with_capacity(n * n);
    for i in 0..n {
        for j in 0..n {
            elems.push(Value::num(if i == j { 1.0 } else { 0.0 }, ty));
        }
    }
    make(vec![n, n], elems)
}

/// [`binary`] of owned operands: two scalars are combined without a copy
/// of their expressions (a sum of n terms built term by term would copy
/// n²/2 nodes otherwise).
pub fn binary_owned(op: BinOp, a: Value, b: Value) -> Result<Value, String> {
    match (a, b) {
        (Value::Scalar(x, tx), Value::Scalar(y, ty)) => {
            Ok(Value::Scalar(v::binary(op, x, y), scalar_type(op, tx, ty)))
        }
        (a, b) => binary(op, &a, &b),
    }
}

/// `a op b` of values of any shape, as Modelica defines the operators on
/// arrays (§10.6).
pub fn binary(op: BinOp, a: &Value, b: &Value) -> Result<Value, String> {
    let (aa, ba) = (matches!(a, Value::Array(_)), matches!(b, Value::Array(_)));
    if !aa && !ba {
        return scalar_op(op, a, b);
    }
    match op {
        BinOp::EAdd | BinOp::ESub | BinOp::EMul | BinOp::EDiv | BinOp::EPow => {
            elementwise(op, a, b, true)
        }
        BinOp::Add | BinOp::Sub => {
            if aa && ba {
                elementwise(op, a, b, false)
            } else {
                Err(format!(
                    "`{}` of {} and {}: the sizes differ (to add a scalar to every element, write `.{}`)",
                    op.symbol(),
                    a.a_describe(),
                    b.a_describe(),
                    op.symbol()
                ))
            }
        }
        BinOp::And | BinOp::Or => elementwise(op, a, b, false),
        BinOp::Mul => match (a, b) {
            (Value::Array(x), Value::Array(y)) => product(x, y),
            _ => elementwise(op, a, b, true),
        },
        BinOp::Div => {
            if ba {
                Err(format!(
                    "`/` by {}: divide by a scalar, or element-wise with `./`",
                    b.a_describe()
                ))
            } else {
                elementwise(op, a, b, true)
            }
        }
        BinOp::Pow => {
            let Value::Array(m) = a else {
                return Err(format!(
                    "`^` with the exponent {}: use `.^` element-wise",
                    b.a_describe()
                ));
            };
            let k = match b {
                Value::Scalar(e, _) => v::constant(e),
                _ => None,
            };
            let square = m.dims.len() == 2 && m.dims[0] == m.dims[1];
            match k {
                Some(k) if square && k >= 0.0 && k.fract() == 0.0 => {
                    let mut acc = identity(m.dims[0], Ty::Integer);
                    for _ in 0..(k as usize) {
                        let Value::Array(x) = &acc else { break };
                        acc = product(x, m)?;
                    }
                    Ok(acc)
                }
                _ => Err(format!(
                    "`^` of {}: a square matrix to a constant non-negative Integer power (`.^` is element-wise)",
                    a.a_describe()
                )),
            }
        }
        _ => Err(format!(
            "`{}` is not defined for arrays ({} and {})",
            op.symbol(),
            a.a_describe(),
            b.a_describe()
        )),
    }
}

/// `op a` of a value of any shape.
pub fn unary(op: UnOp, a: &Value) -> Result<Value, String> {
    map(a, &mut |x, t| {
        Ok(match op {
            UnOp::Neg => (v::neg(x), t),
            UnOp::Plus => (x, t),
            UnOp::Not => (v::not(x), Ty::Boolean),
        })
    })
}

/// The scalar elements of an array, with their types.
pub fn scalars(a: &Value) -> Result<Vec<(Expr, Ty)>, String> {
    a.elements()
        .into_iter()
        .map(|e| match e {
            Value::Scalar(x, t) => Ok((x, t)),
            other => Err(format!("expected numbers, found {}", other.a_describe())),
        })
        .collect()
}

/// `sum`, `product`, `min`, `max` of the elements of an array.
pub fn reduce(func: &str, elems: Vec<(Expr, Ty)>) -> Result<Value, String> {
    let ty = if elems.iter().all(|(_, t)| *t == Ty::Integer) && !elems.is_empty() {
        Ty::Integer
    } else {
        Ty::Real
    };
    let mut it = elems.into_iter().map(|e| e.0);
    let Some(first) = it.next() else {
        // the reductions of nothing (§10.3.4)
        let empty = match func {
            "sum" => 0.0,
            "product" => 1.0,
            "min" => f64::INFINITY,
            "max" => f64::NEG_INFINITY,
            _ => return Err(format!("`{func}` is not a reduction")),
        };
        return Ok(Value::num(
            empty,
            if func == "sum" || func == "product" {
                Ty::Integer
            } else {
                Ty::Real
            },
        ));
    };
    let mut acc = first;
    for x in it {
        acc = match func {
            "sum" => v::binary(BinOp::Add, acc, x),
            "product" => v::binary(BinOp::Mul, acc, x),
            "min" | "max" => {
                let b = if func == "min" {
                    Builtin::Min
                } else {
                    Builtin::Max
                };
                match (v::constant(&acc), v::constant(&x)) {
                    (Some(p), Some(q)) => {
                        Expr::Num(if func == "min" { p.min(q) } else { p.max(q) })
                    }
                    _ => Expr::Builtin(b, vec![acc, x]),
                }
            }
            _ => return Err(format!("`{func}` is not a reduction")),
        };
    }
    Ok(Value::Scalar(acc, ty))
}

/// `transpose(a)`: the first two dimensions swapped.
pub fn transpose(a: &Value) -> Result<Value, String> {
    let Value::Array(m) = a else {
        return Err(format!("`transpose` of {}", a.a_describe()));
    };
    if m.dims.len() < 2 {
        return Err(format!(
            "`transpose` of {}: it needs a matrix",
            a.a_describe()
        ));
    }
    let (n, p) = (m.dims[0], m.dims[1]);
    let block: usize = m.dims[2..].iter().product();
    let mut elems = Vec::with_capacity(m.elems.len());
    for j in 0..p {
        for i in 0..n {
            let at = (i * p + j) * block;
            elems.extend_from_slice(&m.elems[at..at + block]);
        }
    }
    let mut dims = m.dims.clone();
    dims.swap(0, 1);
    Ok(make(dims, elems))
}

/// `if c then a else b` of arrays, element by element.
pub fn select_arrays(c: &Expr, a: &Array, b: &Array) -> Result<Value, String> {
    if a.dims != b.dims {
        return Err(format!(
            "the two branches are arrays of sizes {} and {}",
            shape(&a.dims),
            shape(&b.dims)
        ));
    }
    let mut elems = Vec::with_capacity(a.elems.len());
    for (x, y) in a.elems.iter().zip(&b.elems) {
        elems.push(v::select_value(c, x.clone(), y.clone())?);
    }
    Ok(make(a.dims.clone(), elems))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vec_of(xs: &[f64]) -> Value {
        make(
            vec![xs.len()],
            xs.iter().map(|&x| Value::num(x, Ty::Real)).collect(),
        )
    }

    fn nums(a: &Value) -> Vec<f64> {
        scalars(a)
            .unwrap()
            .into_iter()
            .map(|(e, _)| v::constant(&e).unwrap())
            .collect()
    }

    #[test]
    fn matrix_products_and_transpose() {
        // [1, 2; 3, 4] * {1, 1} = {3, 7}; {1, 1} * [1, 2; 3, 4] = {4, 6}
        let m = matrix_literal(vec![
            vec![Value::num(1.0, Ty::Real), Value::num(2.0, Ty::Real)],
            vec![Value::num(3.0, Ty::Real), Value::num(4.0, Ty::Real)],
        ])
        .unwrap();
        assert_eq!(m.dims(), &[2, 2]);
        let x = vec_of(&[1.0, 1.0]);
        assert_eq!(nums(&binary(BinOp::Mul, &m, &x).unwrap()), vec![3.0, 7.0]);
        assert_eq!(nums(&binary(BinOp::Mul, &x, &m).unwrap()), vec![4.0, 6.0]);
        assert_eq!(nums(&transpose(&m).unwrap()), vec![1.0, 3.0, 2.0, 4.0]);
        let sq = binary(BinOp::Pow, &m, &Value::num(2.0, Ty::Integer)).unwrap();
        assert_eq!(nums(&sq), vec![7.0, 10.0, 15.0, 22.0]);
        assert_eq!(nums(&binary(BinOp::Mul, &x, &x).unwrap()), vec![2.0]);
        assert!(binary(BinOp::Add, &m, &x).is_err());
        assert!(binary(BinOp::Add, &x, &Value::num(1.0, Ty::Real)).is_err());
        assert_eq!(
            nums(&binary(BinOp::EAdd, &x, &Value::num(1.0, Ty::Real)).unwrap()),
            vec![2.0, 2.0]
        );
    }

    #[test]
    fn subscripts_select_in_row_major_order() {
        let a = make(
            vec![2, 3],
            (1..=6).map(|k| Value::num(k as f64, Ty::Integer)).collect(),
        );
        assert_eq!(
            nums(&subscript(&a, &[Sub::One(1)]).unwrap()),
            vec![4.0, 5.0, 6.0]
        );
        assert_eq!(
            nums(&subscript(&a, &[Sub::All, Sub::One(2)]).unwrap()),
            vec![3.0, 6.0]
        );
        let s = subscript(&a, &[Sub::All, Sub::Many(vec![0, 2])]).unwrap();
        assert_eq!(s.dims(), &[2, 2]);
        assert_eq!(nums(&s), vec![1.0, 3.0, 4.0, 6.0]);
        assert!(subscript(&a, &[Sub::One(2)]).is_err());
        // cat along each dimension
        let c = cat(2, &[a.clone(), a.clone()]).unwrap();
        assert_eq!(c.dims(), &[2, 6]);
        assert_eq!(nums(&c)[..6], [1.0, 2.0, 3.0, 1.0, 2.0, 3.0]);
        let r = cat(1, &[a.clone(), a]).unwrap();
        assert_eq!(r.dims(), &[4, 3]);
        assert_eq!(unflatten(&[2, 3], 4), vec![1, 1]);
    }
}
