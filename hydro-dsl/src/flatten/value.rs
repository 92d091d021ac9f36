//! Values of expressions during flattening: a scalar flat expression with
//! its type, a record (its fields), or a string built of parts (for the
//! messages of assertions), or an array of them ([`super::array`]). The
//! constructors fold
//! constants, so that conditions known at flattening (a guard of a function
//! body, a loop condition) are seen as such.

use std::rc::Rc;

use crate::ast::{BinOp, UnOp};
use crate::flat::{Expr, MessagePart};
use crate::library::ClassId;

/// The type of a scalar value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ty {
    Real,
    Integer,
    Boolean,
    String,
    /// An enumeration, by its index in [`crate::flat::FlatModel::enums`].
    Enum(usize),
}

impl Ty {
    pub fn name(self) -> &'static str {
        match self {
            Ty::Real => "Real",
            Ty::Integer => "Integer",
            Ty::Boolean => "Boolean",
            Ty::String => "String",
            Ty::Enum(_) => "enumeration",
        }
    }
}

/// A record value: its class and its fields in declaration order.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    pub class: ClassId,
    pub fields: Vec<(String, Value)>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Scalar(Expr, Ty),
    Record(Rc<Record>),
    /// A string: literal text and formatted values.
    Text(Vec<MessagePart>),
    /// An array of scalars or records.
    Array(Rc<super::array::Array>),
    /// The value of a function variable not assigned yet.
    Unassigned,
}

impl Value {
    pub fn real(e: Expr) -> Value {
        Value::Scalar(e, Ty::Real)
    }

    pub fn num(v: f64, ty: Ty) -> Value {
        Value::Scalar(Expr::Num(v), ty)
    }

    pub fn boolean(b: bool) -> Value {
        Value::Scalar(Expr::Bool(b), Ty::Boolean)
    }

    /// The scalar expression, if this is a scalar.
    pub fn scalar(&self) -> Option<&Expr> {
        match self {
            Value::Scalar(e, _) => Some(e),
            _ => None,
        }
    }

    /// What the value is, for messages.
    pub fn kind(&self) -> &'static str {
        match self {
            Value::Scalar(_, t) => t.name(),
            Value::Record(_) => "record",
            Value::Text(_) => "String",
            Value::Array(_) => "array",
            Value::Unassigned => "unassigned",
        }
    }

    pub fn field(&self, name: &str) -> Option<&Value> {
        match self {
            Value::Record(r) => r.fields.iter().find(|f| f.0 == name).map(|f| &f.1),
            _ => None,
        }
    }
}

/// The value of an expression of numbers only.
pub fn constant(e: &Expr) -> Option<f64> {
    match e {
        Expr::Num(v) => Some(*v),
        Expr::Bool(b) => Some(f64::from(u8::from(*b))),
        _ => None,
    }
}

/// A constant truth value.
pub fn truth(e: &Expr) -> Option<bool> {
    constant(e).map(|v| v != 0.0)
}

fn num(v: f64) -> Expr {
    Expr::Num(v)
}

fn tf(b: bool) -> Expr {
    Expr::Bool(b)
}

/// `a op b`, folded where both are numbers (and the trivial cases of 0 and
/// 1, and of known truth values).
pub fn binary(op: BinOp, a: Expr, b: Expr) -> Expr {
    let op = op.scalar();
    if let (Some(x), Some(y)) = (constant(&a), constant(&b)) {
        let folded = match op {
            BinOp::Add => Some(num(x + y)),
            BinOp::Sub => Some(num(x - y)),
            BinOp::Mul => Some(num(x * y)),
            BinOp::Div if y != 0.0 => Some(num(x / y)),
            BinOp::Pow if y.fract() == 0.0 && y.abs() < 64.0 => Some(num(x.powi(y as i32))),
            BinOp::Lt => Some(tf(x < y)),
            BinOp::Le => Some(tf(x <= y)),
            BinOp::Gt => Some(tf(x > y)),
            BinOp::Ge => Some(tf(x >= y)),
            BinOp::Eq => Some(tf(x == y)),
            BinOp::Ne => Some(tf(x != y)),
            BinOp::And => Some(tf(x != 0.0 && y != 0.0)),
            BinOp::Or => Some(tf(x != 0.0 || y != 0.0)),
            _ => None,
        };
        if let Some(f) = folded {
            return f;
        }
    }
    let zero = |e: &Expr| constant(e) == Some(0.0);
    let one = |e: &Expr| constant(e) == Some(1.0);
    match op {
        // the identities of symbolic simplification (as Modelica tools
        // apply them: `0*x` is 0 even where `x` would be infinite)
        BinOp::Add if zero(&a) => return b,
        BinOp::Add | BinOp::Sub if zero(&b) => return a,
        BinOp::Sub if zero(&a) => return neg(b),
        BinOp::Mul if zero(&a) || zero(&b) => return num(0.0),
        BinOp::Mul if one(&a) => return b,
        BinOp::Mul | BinOp::Div if one(&b) => return a,
        BinOp::Div if zero(&a) => return num(0.0),
        _ => {}
    }
    match op {
        BinOp::And => match (truth(&a), truth(&b)) {
            (Some(false), _) | (_, Some(false)) => return tf(false),
            (Some(true), _) => return b,
            (_, Some(true)) => return a,
            _ => {}
        },
        BinOp::Or => match (truth(&a), truth(&b)) {
            (Some(true), _) | (_, Some(true)) => return tf(true),
            (Some(false), _) => return b,
            (_, Some(false)) => return a,
            _ => {}
        },
        _ => {}
    }
    Expr::bin(op, a, b)
}

pub fn not(a: Expr) -> Expr {
    match truth(&a) {
        Some(b) => tf(!b),
        None => match a {
            Expr::Unary(UnOp::Not, inner) => *inner,
            a => Expr::Unary(UnOp::Not, Box::new(a)),
        },
    }
}

pub fn and(a: Expr, b: Expr) -> Expr {
    binary(BinOp::And, a, b)
}

pub fn or(a: Expr, b: Expr) -> Expr {
    binary(BinOp::Or, a, b)
}

pub fn neg(a: Expr) -> Expr {
    match a {
        Expr::Num(v) => num(-v),
        Expr::Unary(UnOp::Neg, inner) => *inner,
        a => Expr::Unary(UnOp::Neg, Box::new(a)),
    }
}

/// `if c then a else b`, folded where `c` is known or both sides agree.
pub fn select(c: Expr, a: Expr, b: Expr) -> Expr {
    match truth(&c) {
        Some(true) => a,
        Some(false) => b,
        None if a == b => a,
        None if a == Expr::Bool(true) && b == Expr::Bool(false) => c,
        None if a == Expr::Bool(false) && b == Expr::Bool(true) => not(c),
        None => match b {
            // if c then a else (if d then e else f) = if c then a elseif d …
            Expr::If(mut branches, other) => {
                branches.insert(0, (c, a));
                Expr::If(branches, other)
            }
            b => Expr::If(vec![(c, a)], Box::new(b)),
        },
    }
}

/// `if c then a else b` of two values of the same shape.
pub fn select_value(c: &Expr, a: Value, b: Value) -> Result<Value, String> {
    if let Some(t) = truth(c) {
        return Ok(if t { a } else { b });
    }
    match (a, b) {
        (Value::Scalar(x, t), Value::Scalar(y, _)) => Ok(Value::Scalar(select(c.clone(), x, y), t)),
        (Value::Scalar(x, t), Value::Unassigned) => {
            Ok(Value::Scalar(select(c.clone(), x, num(f64::NAN)), t))
        }
        (Value::Unassigned, Value::Scalar(y, t)) => {
            Ok(Value::Scalar(select(c.clone(), num(f64::NAN), y), t))
        }
        (Value::Unassigned, Value::Unassigned) => Ok(Value::Unassigned),
        (Value::Record(x), Value::Record(y)) if x.class == y.class => {
            let mut fields = Vec::with_capacity(x.fields.len());
            for ((n, a), (_, b)) in x.fields.iter().zip(&y.fields) {
                fields.push((n.clone(), select_value(c, a.clone(), b.clone())?));
            }
            Ok(Value::Record(Rc::new(Record {
                class: x.class,
                fields,
            })))
        }
        (Value::Record(x), Value::Unassigned) | (Value::Unassigned, Value::Record(x)) => {
            Ok(Value::Record(x))
        }
        (Value::Text(x), Value::Text(y)) if x == y => Ok(Value::Text(x)),
        (Value::Array(x), Value::Array(y)) => super::array::select_arrays(c, &x, &y),
        (Value::Array(x), Value::Unassigned) => {
            let other = super::array::Array {
                dims: x.dims.clone(),
                elems: vec![Value::Unassigned; x.elems.len()],
            };
            super::array::select_arrays(c, &x, &other)
        }
        (Value::Unassigned, Value::Array(y)) => {
            let other = super::array::Array {
                dims: y.dims.clone(),
                elems: vec![Value::Unassigned; y.elems.len()],
            };
            super::array::select_arrays(c, &other, &y)
        }
        (a, b) => Err(format!(
            "the two branches give {} and {}, which cannot be chosen between at run time",
            a.a_describe(),
            b.a_describe()
        )),
    }
}
