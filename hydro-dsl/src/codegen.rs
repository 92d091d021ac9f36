//! Phase 6 (native backend): the tape as straight-line Rust.
//!
//! [`rust_model`] prints a [`Tape`] as a type implementing `hydro::Model`:
//! each entry point (`eval`, the Jacobian, the zero crossings, the outputs)
//! is the program of the tape for it, one `let` per instruction, with no
//! allocation and no dynamic dispatch. The interpreter
//! ([`Tape::run`](crate::ir::Tape::run)) evaluates the same programs with the
//! same arithmetic (`hydro::dsl::ir::pow` for powers), so both backends give
//! the same numbers.

use std::collections::HashMap;

use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::{format_ident, quote};

use crate::ast::{BinOp, UnOp};
use crate::flat::{AssertLevel, BaseType, Builtin, CheckKind, Expr, FormatKind};
use crate::ir::{MessageOp, Op, Reg, Tape};

fn lit(v: f64) -> TokenStream {
    if v.is_nan() {
        quote!(f64::NAN)
    } else if v == f64::INFINITY {
        quote!(f64::INFINITY)
    } else if v == f64::NEG_INFINITY {
        quote!(f64::NEG_INFINITY)
    } else {
        let l = Literal::f64_suffixed(v);
        quote!(#l)
    }
}

fn usize_lit(v: usize) -> Literal {
    Literal::usize_unsuffixed(v)
}

fn f1(b: Builtin, a: TokenStream) -> TokenStream {
    use Builtin::*;
    match b {
        Abs => quote!((#a).abs()),
        Sign => quote!(::hydro::dsl::ir::eval_f1(::hydro::dsl::flat::Builtin::Sign, #a)),
        Sqrt => quote!((#a).sqrt()),
        Exp => quote!((#a).exp()),
        Log => quote!((#a).ln()),
        Log10 => quote!((#a).log10()),
        Sin => quote!((#a).sin()),
        Cos => quote!((#a).cos()),
        Tan => quote!((#a).tan()),
        Asin => quote!((#a).asin()),
        Acos => quote!((#a).acos()),
        Atan => quote!((#a).atan()),
        Sinh => quote!((#a).sinh()),
        Cosh => quote!((#a).cosh()),
        Tanh => quote!((#a).tanh()),
        NoEvent | Smooth | Min | Max | Atan2 => a,
        // (lowered to their own instructions, never to `F1`)
        Pre | Initial | Terminal | Sample => quote!(f64::NAN),
    }
}

/// Most instructions in one generated function: per-function work in rustc
/// and LLVM (scheduling, register allocation) over straight-line code grows
/// faster than its length, and parts bound it. Measured with
/// `HYD_BENCH_RUSTC=1 cargo bench -p hydro-tests --bench compiler`: a
/// cascade of 64 dividers (21k instructions) builds in 11 s in parts of 2000
/// against 23 s as one function, and the build time per instruction in
/// parts is flat from 8 to 64 dividers; models up to ~2000 instructions
/// (Fig16 has 500) are not split at all.
pub const PART_SIZE: usize = 2000;

/// Most parameters recomputed in one generated function (or the part size
/// given to [`rust_model_in_parts`], if smaller).
const RECOMPUTE_PART: usize = 256;

/// An entry point of the generated model: its name (for the helper
/// functions its body is split into), and its output parameters with their
/// lengths (`dx`, `n_states`).
struct Entry {
    name: &'static str,
    outs: Vec<(Ident, usize)>,
}

/// `let x: &[f64; 4] = x.first_chunk().expect(…);` (`&mut` for outputs):
/// the program reads and writes arrays of fixed length, whose constant
/// indices rustc checks at compile time, instead of slices, each index of
/// which would be a run-time bounds check (a branch, a basic block and a
/// panic `Location` for rustc and LLVM to build, ~20k in Chain64). A slice
/// shorter than the `Model` contract says is a caller's bug: the panic
/// names the argument and the length it needs.
fn as_array(name: &Ident, elem: TokenStream, len: usize, out: bool) -> TokenStream {
    let n = usize_lit(len);
    let msg = format!("`{name}` must hold at least {len} values");
    if out {
        quote!(let #name: &mut [#elem; #n] = #name.first_chunk_mut().expect(#msg);)
    } else {
        quote!(let #name: &[#elem; #n] = #name.first_chunk().expect(#msg);)
    }
}

/// Straight-line code for the instructions of `prog` that hands result `k`
/// (the value of register `results[k]`) to `write(k, value)` as soon as it
/// is computed.
///
/// Values live in a few reused local variables `s0, s1, …` (a linear scan
/// over the straight-line code frees a variable after the last read of its
/// value), and leaves (constants, parameters, states, time, modes) are
/// written into the expressions that read them. Not one `let` per
/// instruction: rustc nests one lexical scope per `let` in the debug
/// information, and a few thousand of them overflowed its stack in a debug
/// build (a cascade of 16 dividers did); and a local array instead costs
/// rustc a trait-resolved, bounds-checked index per access.
///
/// A program longer than `part_size` is split into `#[inline(never)]`
/// helper functions (appended to `helpers`, their names to `fn_names`); a
/// value one part computes and a later one reads passes through a stack
/// array `c`.
#[allow(clippy::too_many_arguments)]
fn program(
    tape: &Tape,
    prog: &[u32],
    results: &[Reg],
    write: &dyn Fn(usize, TokenStream) -> TokenStream,
    part_size: usize,
    entry: &Entry,
    helpers: &mut TokenStream,
    fn_names: &mut Vec<String>,
) -> TokenStream {
    let leaf = |op: &Op| {
        matches!(
            op,
            Op::Const(_)
                | Op::Time
                | Op::State(_)
                | Op::Alg(_)
                | Op::Param(_)
                | Op::Mode(_)
                | Op::Disc(_)
        )
    };
    let part_size = part_size.max(1);
    let (nx, nz, nm) = (
        usize_lit(tape.n_states),
        usize_lit(tape.n_alg),
        usize_lit(tape.relations.len()),
    );
    let part_of = |pos: usize| pos / part_size;
    let n_parts = prog.len().div_ceil(part_size).max(1);
    let mut pos_of: HashMap<Reg, usize> = HashMap::new();
    for (pos, &i) in prog.iter().enumerate() {
        pos_of.insert(i, pos);
    }
    // Last read of each register within its own part, and the registers
    // read by a later part (they cross through `c`).
    let mut last_use: HashMap<Reg, usize> = HashMap::new();
    let mut cross: HashMap<Reg, usize> = HashMap::new();
    for (pos, &i) in prog.iter().enumerate() {
        for a in tape.ops[i as usize].args() {
            let Some(&def) = pos_of.get(&a) else { continue };
            if part_of(def) == part_of(pos) {
                last_use.insert(a, pos);
            } else if !leaf(&tape.ops[a as usize]) {
                let n = cross.len();
                cross.entry(a).or_insert(n);
            }
        }
    }
    let mut result_of: HashMap<Reg, Vec<usize>> = HashMap::new();
    for (k, &reg) in results.iter().enumerate() {
        result_of.entry(reg).or_default().push(k);
    }
    let mut read: HashMap<Reg, TokenStream> = HashMap::new();
    let mut slot_of: HashMap<Reg, usize> = HashMap::new();
    let mut free: Vec<usize> = Vec::new();
    let mut n_slots = 0usize;
    let mut stmts = TokenStream::new();
    // The slice parameters the program reads or writes as arrays (all of
    // them where the parts' signatures take them).
    let reads = |f: fn(&Op) -> bool| {
        n_parts > 1
            || prog
                .iter()
                .chain(results)
                .any(|&i| f(&tape.ops[i as usize]))
    };
    let mut body = TokenStream::new();
    if reads(|op| matches!(op, Op::State(_))) {
        body.extend(as_array(
            &format_ident!("x"),
            quote!(f64),
            tape.n_states,
            false,
        ));
    }
    if reads(|op| matches!(op, Op::Alg(_))) {
        body.extend(as_array(
            &format_ident!("z"),
            quote!(f64),
            tape.n_alg,
            false,
        ));
    }
    if reads(|op| matches!(op, Op::Mode(_))) {
        let m = format_ident!("modes");
        body.extend(as_array(&m, quote!(bool), tape.relations.len(), false));
    }
    if n_parts > 1 || !results.is_empty() {
        for (id, len) in &entry.outs {
            body.extend(as_array(id, quote!(f64), *len, true));
        }
    }
    let ids: Vec<&Ident> = entry.outs.iter().map(|o| &o.0).collect();
    let lens: Vec<Literal> = entry.outs.iter().map(|o| usize_lit(o.1)).collect();
    let outs = quote!(#(#ids: &mut [f64; #lens]),*);
    let args = quote!(#(#ids),*);
    let nc = usize_lit(cross.len().max(1));
    if n_parts > 1 {
        body.extend(quote!(let mut c = [0.0f64; #nc];));
    }
    let mut close_part = |k: usize, stmts: &mut TokenStream, body: &mut TokenStream| {
        if n_parts == 1 {
            body.extend(std::mem::take(stmts));
            return;
        }
        let f = format_ident!("{}_part{}", entry.name, k);
        fn_names.push(f.to_string());
        let code = std::mem::take(stmts);
        helpers.extend(quote! {
            #[inline(never)]
            fn #f(&self, t: f64, x: &[f64; #nx], z: &[f64; #nz], modes: &[bool; #nm], c: &mut [f64; #nc], #outs) {
                #code
            }
        });
        body.extend(quote!(self.#f(t, x, z, modes, &mut c, #args);));
    };
    for (pos, &i) in prog.iter().enumerate() {
        if pos > 0 && part_of(pos) != part_of(pos - 1) {
            close_part(part_of(pos - 1), &mut stmts, &mut body);
            // Values of the part just closed are read through `c` from now on.
            for (reg, &ci) in &cross {
                if pos_of
                    .get(reg)
                    .is_some_and(|&d| part_of(d) == part_of(pos - 1))
                {
                    let ci = usize_lit(ci);
                    read.insert(*reg, quote!(c[#ci]));
                }
            }
            slot_of.clear();
            free.clear();
            n_slots = 0;
        }
        let op = tape.ops[i as usize];
        let r =
            |k: Reg| -> TokenStream { read.get(&k).cloned().unwrap_or_else(|| quote!(f64::NAN)) };
        let b = |v: TokenStream| quote!((if #v { 1.0 } else { 0.0 }));
        let value = match op {
            Op::Const(c) => lit(c),
            Op::Time => quote!(t),
            Op::State(k) => {
                let k = usize_lit(k as usize);
                quote!(x[#k])
            }
            Op::Alg(k) => {
                let k = usize_lit(k as usize);
                quote!(z[#k])
            }
            Op::Param(k) => {
                let k = usize_lit(k as usize);
                quote!(self.p[#k])
            }
            Op::Mode(k) => {
                let k = usize_lit(k as usize);
                b(quote!(modes[#k]))
            }
            Op::Neg(a) => {
                let a = r(a);
                quote!(-#a)
            }
            Op::Add(a, c) => {
                let (a, c) = (r(a), r(c));
                quote!(#a + #c)
            }
            Op::Sub(a, c) => {
                let (a, c) = (r(a), r(c));
                quote!(#a - #c)
            }
            Op::Mul(a, c) => {
                let (a, c) = (r(a), r(c));
                quote!(#a * #c)
            }
            Op::Div(a, c) => {
                let (a, c) = (r(a), r(c));
                quote!(#a / #c)
            }
            Op::Pow(a, c) => {
                let (a, c) = (r(a), r(c));
                quote!(::hydro::dsl::ir::pow(#a, #c))
            }
            Op::F1(f, a) => {
                let a = r(a);
                f1(f, quote!(#a))
            }
            Op::F2(f, a, c) => {
                let (a, c) = (r(a), r(c));
                match f {
                    Builtin::Min => quote!(#a.min(#c)),
                    Builtin::Max => quote!(#a.max(#c)),
                    _ => quote!(#a.atan2(#c)),
                }
            }
            Op::Cmp(o, a, c) => {
                let (a, c) = (r(a), r(c));
                b(match o {
                    BinOp::Lt => quote!(#a < #c),
                    BinOp::Le => quote!(#a <= #c),
                    BinOp::Gt => quote!(#a > #c),
                    BinOp::Ge => quote!(#a >= #c),
                    BinOp::Eq => quote!(#a == #c),
                    _ => quote!(#a != #c),
                })
            }
            Op::And(a, c) => {
                let (a, c) = (r(a), r(c));
                b(quote!(#a != 0.0 && #c != 0.0))
            }
            Op::Or(a, c) => {
                let (a, c) = (r(a), r(c));
                b(quote!(#a != 0.0 || #c != 0.0))
            }
            Op::Not(a) => {
                let a = r(a);
                b(quote!(#a == 0.0))
            }
            Op::Select(c, a, e) => {
                let (c, a, e) = (r(c), r(a), r(e));
                quote!(if #c != 0.0 { #a } else { #e })
            }
            Op::Disc(k) => {
                let k = usize_lit(k as usize);
                quote!(self.d[#k].get())
            }
            Op::Sample(s, iv, a) => {
                let (s, iv, a) = (r(s), r(iv), r(a));
                b(quote!(#a != 0.0 && ::hydro::dsl::ir::sample_instant(t, #s, #iv)))
            }
        };
        if leaf(&op) {
            read.insert(i, value);
            continue;
        }
        // The operands dying here free their variables before the result
        // takes one.
        for a in op.args() {
            if last_use.get(&a) == Some(&pos) {
                if let Some(k) = slot_of.remove(&a) {
                    free.push(k);
                }
            }
        }
        let var = match free.pop() {
            Some(k) => {
                let var = format_ident!("s{}", k);
                stmts.extend(quote!(#var = #value;));
                (k, var)
            }
            None => {
                n_slots += 1;
                let var = format_ident!("s{}", n_slots - 1);
                stmts.extend(quote!(let mut #var: f64 = #value;));
                (n_slots - 1, var)
            }
        };
        let (k, var) = var;
        for &out in result_of.get(&i).map(Vec::as_slice).unwrap_or(&[]) {
            stmts.extend(write(out, quote!(#var)));
        }
        if let Some(&ci) = cross.get(&i) {
            let ci = usize_lit(ci);
            stmts.extend(quote!(c[#ci] = #var;));
        }
        if last_use.contains_key(&i) {
            slot_of.insert(i, k);
        } else {
            free.push(k);
        }
        read.insert(i, quote!(#var));
    }
    close_part(n_parts - 1, &mut stmts, &mut body);
    // Results that are leaves (a constant Jacobian entry, a state output).
    for (k, &reg) in results.iter().enumerate() {
        if leaf(&tape.ops[reg as usize]) {
            let v = read.get(&reg).cloned().unwrap_or_else(|| quote!(f64::NAN));
            body.extend(write(k, v));
        }
    }
    body
}

/// An expression over parameters (`Var(i)` is `p[i]`).
fn param_expr(e: &Expr, p: &TokenStream) -> TokenStream {
    match e {
        Expr::Num(v) => lit(*v),
        Expr::Bool(b) => lit(f64::from(u8::from(*b))),
        Expr::Var(i) => {
            let i = usize_lit(*i);
            quote!(#p[#i])
        }
        Expr::Str(_) | Expr::Time | Expr::Der(_) => quote!(f64::NAN),
        Expr::Unary(UnOp::Neg, a) => {
            let a = param_expr(a, p);
            quote!((-(#a)))
        }
        Expr::Unary(UnOp::Plus, a) => param_expr(a, p),
        Expr::Unary(UnOp::Not, a) => {
            let a = param_expr(a, p);
            quote!((if (#a) == 0.0 { 1.0 } else { 0.0 }))
        }
        Expr::Binary(op, a, b) => {
            let (a, b) = (param_expr(a, p), param_expr(b, p));
            let t = |c: TokenStream| quote!((if #c { 1.0 } else { 0.0 }));
            match op.scalar() {
                BinOp::Add => quote!((#a + #b)),
                BinOp::Sub => quote!((#a - #b)),
                BinOp::Mul => quote!((#a * #b)),
                BinOp::Div => quote!((#a / #b)),
                BinOp::Pow => quote!(f64::powf(#a, #b)),
                BinOp::Lt => t(quote!(#a < #b)),
                BinOp::Le => t(quote!(#a <= #b)),
                BinOp::Gt => t(quote!(#a > #b)),
                BinOp::Ge => t(quote!(#a >= #b)),
                BinOp::Eq => t(quote!(#a == #b)),
                BinOp::Ne => t(quote!(#a != #b)),
                BinOp::And => t(quote!((#a != 0.0) && (#b != 0.0))),
                BinOp::Or => t(quote!((#a != 0.0) || (#b != 0.0))),
                // (element-wise operators are scalar ones after `scalar()`)
                BinOp::EAdd | BinOp::ESub | BinOp::EMul | BinOp::EDiv | BinOp::EPow => {
                    quote!(f64::NAN)
                }
            }
        }
        Expr::If(branches, other) => {
            let mut acc = param_expr(other, p);
            for (c, v) in branches.iter().rev() {
                let (c, v) = (param_expr(c, p), param_expr(v, p));
                acc = quote!((if (#c) != 0.0 { #v } else { #acc }));
            }
            acc
        }
        Expr::Builtin(b, args) => match b {
            Builtin::NoEvent => param_expr(&args[0], p),
            Builtin::Smooth => param_expr(&args[1], p),
            Builtin::Min | Builtin::Max | Builtin::Atan2 => {
                let (a, c) = (param_expr(&args[0], p), param_expr(&args[1], p));
                let f = match b {
                    Builtin::Min => quote!(f64::min),
                    Builtin::Max => quote!(f64::max),
                    _ => quote!(f64::atan2),
                };
                quote!(#f(#a, #c))
            }
            _ => {
                let a = param_expr(&args[0], p);
                let name = format_ident!("{}", builtin_variant(*b));
                quote!(::hydro::dsl::ir::eval_f1(::hydro::dsl::flat::Builtin::#name, #a))
            }
        },
    }
}

fn builtin_variant(b: Builtin) -> &'static str {
    use Builtin::*;
    match b {
        Abs => "Abs",
        Sign => "Sign",
        Sqrt => "Sqrt",
        Exp => "Exp",
        Log => "Log",
        Log10 => "Log10",
        Sin => "Sin",
        Cos => "Cos",
        Tan => "Tan",
        Asin => "Asin",
        Acos => "Acos",
        Atan => "Atan",
        Atan2 => "Atan2",
        Sinh => "Sinh",
        Cosh => "Cosh",
        Tanh => "Tanh",
        Min => "Min",
        Max => "Max",
        NoEvent => "NoEvent",
        Smooth => "Smooth",
        Pre => "Pre",
        Initial => "Initial",
        Terminal => "Terminal",
        Sample => "Sample",
    }
}

/// A Rust identifier for a flat name: `cylA.m` becomes `cylA_m`.
pub fn rust_ident(name: &str) -> String {
    let mut s: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    if s.is_empty() || s.starts_with(|c: char| c.is_ascii_digit()) {
        s.insert(0, '_');
    }
    s
}

/// Generated code as source text for a file (a build script's output, the
/// benchmark's crates): the tokens of `code`, with a line break after each
/// statement and brace.
///
/// Not `TokenStream::to_string`, which prints everything on one line: rustc
/// finds the column of a span (for the `Location` of each bounds check's
/// panic, thousands in a large model) by counting the characters from the
/// start of its line, so on a single line of a megabyte each look-up costs
/// its offset in the file and a model's build time grows with the square of
/// its size (a cascade of 64 dividers: 37 s on one line, 12 s in lines).
/// `hydro_model!` is not concerned: its tokens carry the span of the macro
/// call.
pub fn rust_source(code: &TokenStream) -> String {
    use proc_macro2::{Delimiter, Spacing, TokenTree};
    // (`in_list`: inside brackets, where a long table of constants breaks
    // its line after each element)
    fn walk(ts: &TokenStream, out: &mut String, in_list: bool) {
        for tt in ts.clone() {
            match tt {
                TokenTree::Group(g) => {
                    let (open, close) = match g.delimiter() {
                        Delimiter::Brace => ("{\n", "}\n"),
                        Delimiter::Parenthesis => ("(", ") "),
                        Delimiter::Bracket => ("[", "] "),
                        Delimiter::None => ("", " "),
                    };
                    out.push_str(open);
                    walk(&g.stream(), out, g.delimiter() == Delimiter::Bracket);
                    out.push_str(close);
                }
                TokenTree::Punct(p) => {
                    out.push(p.as_char());
                    if p.as_char() == ';' || (in_list && p.as_char() == ',') {
                        out.push('\n');
                    } else if p.spacing() == Spacing::Alone {
                        out.push(' ');
                    }
                }
                TokenTree::Ident(i) => {
                    out.push_str(&i.to_string());
                    out.push(' ');
                }
                TokenTree::Literal(l) => {
                    out.push_str(&l.to_string());
                    out.push(' ');
                }
            }
        }
    }
    let mut out = String::new();
    walk(code, &mut out, false);
    out
}

/// The whole generated model: `pub struct <type_name>` and its impls.
pub fn rust_model(tape: &Tape, type_name: &str) -> TokenStream {
    rust_model_in_parts(tape, type_name, PART_SIZE)
}

/// [`rust_model`] with functions of at most `part_size` instructions
/// (`usize::MAX`: one function per entry point). For benchmarks and tests of
/// the splitting; `hydro_model!` uses [`PART_SIZE`].
pub fn rust_model_in_parts(tape: &Tape, type_name: &str, part_size: usize) -> TokenStream {
    let ty = Ident::new(type_name, Span::call_site());
    let np = usize_lit(tape.params.len());
    let nx = usize_lit(tape.n_states);
    let nz = usize_lit(tape.n_alg);
    let nzc = usize_lit(tape.relations.len());
    let nout = usize_lit(tape.outputs.len());
    let n = tape.n_states + tape.n_alg;
    let n_lit = usize_lit(n);
    let nnz = usize_lit(tape.jac.len());
    let strs = |v: Vec<&str>| quote!(&[#(#v),*]);
    let state_names = strs(tape.state_names.iter().map(String::as_str).collect());
    let alg_names = strs(tape.alg_names.iter().map(String::as_str).collect());
    let out_names = strs(tape.outputs.iter().map(|o| o.0.as_str()).collect());
    let rel_names = strs(tape.relations.iter().map(|r| r.text.as_str()).collect());
    let par_names = strs(tape.params.iter().map(|p| p.name.as_str()).collect());
    let finals: Vec<bool> = tape.params.iter().map(|p| p.final_).collect();
    let inclusive: Vec<bool> = tape.relations.iter().map(|r| r.inclusive).collect();
    let opt = |v: Option<f64>| match v {
        Some(x) => {
            let l = lit(x);
            quote!(Some(#l))
        }
        None => quote!(None),
    };
    let ex_start = opt(tape.experiment.start_time);
    let ex_stop = opt(tape.experiment.stop_time);
    let ex_interval = opt(tape.experiment.interval);
    let ex_tol = opt(tape.experiment.tolerance);
    let pv = quote!(p);
    // Parameter recomputation in dependency order, with pinned values.
    let recompute: Vec<TokenStream> = tape
        .params
        .iter()
        .enumerate()
        .map(|(i, par)| {
            let e = param_expr(&par.binding, &pv);
            let i = usize_lit(i);
            quote!(p[#i] = match self.pinned[#i] { Some(v) => v, None => #e };)
        })
        .collect();
    // Thousands of parameters in one function, each a branch, made rustc's
    // build of a large model superlinear (Chain64: recompute was the largest
    // function, 210 KB of Rust); in parts of a bounded number of parameters
    // its cost is linear.
    let mut recompute_names: Vec<String> = Vec::new();
    let mut recompute_parts = TokenStream::new();
    let per_part = RECOMPUTE_PART.min(part_size.max(1));
    let recompute: Vec<TokenStream> = if recompute.len() <= per_part {
        recompute
    } else {
        recompute
            .chunks(per_part)
            .enumerate()
            .map(|(k, stmts)| {
                let f = format_ident!("recompute_part{}", k);
                recompute_names.push(f.to_string());
                recompute_parts.extend(quote! {
                    #[inline(never)]
                    fn #f(&self, p: &mut [f64; #np]) {
                        #(#stmts)*
                    }
                });
                quote!(self.#f(&mut p);)
            })
            .collect()
    };
    let thresholds: Vec<TokenStream> = tape
        .relations
        .iter()
        .map(|rel| match &rel.time_event {
            Some((c, _)) => param_expr(c, &pv),
            None => quote!(f64::NAN),
        })
        .collect();
    let after: Vec<TokenStream> = tape
        .relations
        .iter()
        .enumerate()
        .filter_map(|(i, rel)| {
            rel.time_event.as_ref().map(|(_, after)| {
                let i = usize_lit(i);
                if *after {
                    quote!(modes[#i] = t >= self.th[#i];)
                } else {
                    quote!(modes[#i] = t < self.th[#i];)
                }
            })
        })
        .collect();
    let time_rel: Vec<bool> = tape
        .relations
        .iter()
        .map(|r| r.time_event.is_some())
        .collect();
    let start_x: Vec<TokenStream> = tape
        .start_x
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let v = param_expr(e, &quote!(self.p));
            let i = usize_lit(i);
            quote!(x[#i] = #v;)
        })
        .collect();
    let start_z: Vec<TokenStream> = tape
        .start_z
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let v = param_expr(e, &quote!(self.p));
            let i = usize_lit(i);
            quote!(z[#i] = #v;)
        })
        .collect();
    let mut start_arrays = TokenStream::new();
    if !start_x.is_empty() {
        let x = format_ident!("x");
        start_arrays.extend(as_array(&x, quote!(f64), tape.n_states, true));
    }
    if !start_z.is_empty() {
        let z = format_ident!("z");
        start_arrays.extend(as_array(&z, quote!(f64), tape.n_alg, true));
    }
    // One program per entry point, its results written through `write`.
    let mut helpers = TokenStream::new();
    let mut fn_names: Vec<String> = Vec::new();
    let mut emit = |prog: &[u32],
                    results: &[Reg],
                    entry: Entry,
                    write: &dyn Fn(usize, TokenStream) -> TokenStream| {
        program(
            tape,
            prog,
            results,
            write,
            part_size,
            &entry,
            &mut helpers,
            &mut fn_names,
        )
    };
    let entry = |name: &'static str, outs: &[(&str, usize)]| Entry {
        name,
        outs: outs
            .iter()
            .map(|&(o, len)| (format_ident!("{}", o), len))
            .collect(),
    };
    let (nx_, nz_, nzc_) = (tape.n_states, tape.n_alg, tape.relations.len());
    let results: Vec<Reg> = tape.f.iter().chain(&tape.g).copied().collect();
    let nf = tape.f.len();
    let eval_body = emit(
        &tape.prog_eval,
        &results,
        entry("eval", &[("dx", nx_), ("res", nz_)]),
        &|k, v| {
            if k < nf {
                let i = usize_lit(k);
                quote!(dx[#i] = #v;)
            } else {
                let i = usize_lit(k - nf);
                quote!(res[#i] = #v;)
            }
        },
    );
    let results: Vec<Reg> = tape.jac.iter().map(|j| j.2).collect();
    let jac_body = emit(
        &tape.prog_jac,
        &results,
        entry("jac", &[("values", tape.jac.len())]),
        &|k, v| {
            let k = usize_lit(k);
            quote!(values[#k] = #v;)
        },
    );
    // The run-time checks: their conditions, the values their messages
    // show, and the messages built from them.
    let n_checks = tape.checks.len();
    let (check_fns, check_impls) = if n_checks == 0 {
        (TokenStream::new(), TokenStream::new())
    } else {
        let conds: Vec<Reg> = tape.checks.iter().map(|c| c.cond).collect();
        let prog = tape.program_for(&conds);
        let cond_body = emit(
            &prog,
            &conds,
            entry("check_conds", &[("conds", n_checks)]),
            &|k, v| {
                let k = usize_lit(k);
                quote!(conds[#k] = #v;)
            },
        );
        let mut values: Vec<Reg> = Vec::new();
        let mut arms = Vec::new();
        for (i, c) in tape.checks.iter().enumerate() {
            let mut parts = Vec::new();
            for p in &c.message {
                match p {
                    MessageOp::Text(t) => parts.push(quote!(s.push_str(#t);)),
                    MessageOp::Value(r, f) => {
                        let k = usize_lit(values.len());
                        values.push(*r);
                        let format = match &f.kind {
                            FormatKind::Real { significant_digits } => {
                                let d = usize_lit(*significant_digits);
                                quote!(::hydro::model::Format::Real { significant_digits: #d })
                            }
                            FormatKind::Integer => quote!(::hydro::model::Format::Integer),
                            FormatKind::Boolean => quote!(::hydro::model::Format::Boolean),
                            FormatKind::Enum(e) => {
                                let lits: Vec<&str> = tape
                                    .enums
                                    .get(*e)
                                    .map(|x| x.literals.iter().map(String::as_str).collect())
                                    .unwrap_or_default();
                                quote!(::hydro::model::Format::Enum(&[#(#lits),*]))
                            }
                            FormatKind::Printf(spec) => {
                                quote!(::hydro::model::Format::Printf(#spec))
                            }
                        };
                        let ml = usize_lit(f.min_length);
                        let left = f.left_justified;
                        parts.push(quote!(s.push_str(&::hydro::model::format_value(vals[#k], #format, #ml, #left));));
                    }
                }
            }
            let i = usize_lit(i);
            arms.push(quote!(#i => { #(#parts)* }));
        }
        let nv = values.len();
        let nv_lit = usize_lit(nv.max(1));
        let prog = tape.program_for(&values);
        let value_body = emit(
            &prog,
            &values,
            entry("check_values", &[("vals", nv)]),
            &|k, v| {
                let k = usize_lit(k);
                quote!(vals[#k] = #v;)
            },
        );
        let infos: Vec<TokenStream> = tape
            .checks
            .iter()
            .map(|c| {
                let level = match c.level {
                    AssertLevel::Error => quote!(::hydro::model::CheckLevel::Error),
                    AssertLevel::Warning => quote!(::hydro::model::CheckLevel::Warning),
                };
                let kind = match c.kind {
                    CheckKind::Assert => quote!(::hydro::model::CheckKind::Assertion),
                    CheckKind::Min(_) => quote!(::hydro::model::CheckKind::Min),
                    CheckKind::Max(_) => quote!(::hydro::model::CheckKind::Max),
                    CheckKind::Initial(_) => quote!(::hydro::model::CheckKind::Initial),
                };
                let loc = &c.location;
                let po = c.parameters_only;
                let var = c.variable.as_deref().unwrap_or("");
                quote!(::hydro::model::CheckInfo { level: #level, kind: #kind, location: #loc, parameters_only: #po, variable: #var })
            })
            .collect();
        let nc = usize_lit(n_checks);
        let fns = quote! {
            fn n_checks(&self) -> usize { #nc }
            fn check_info(&self, i: usize) -> ::hydro::model::CheckInfo<'_> {
                const CHECKS: &[::hydro::model::CheckInfo<'static>] = &[#(#infos),*];
                CHECKS.get(i).copied().unwrap_or_default()
            }
            fn checks(&self, t: f64, x: &[f64], z: &[f64], modes: &[bool], holds: &mut [bool]) {
                let mut conds = [0.0f64; #nc];
                self.check_conds(t, x, z, modes, &mut conds);
                for (h, c) in holds.iter_mut().zip(conds) {
                    *h = c != 0.0;
                }
            }
            fn check_message(&self, i: usize, t: f64, x: &[f64], z: &[f64], modes: &[bool]) -> String {
                let mut vals = [0.0f64; #nv_lit];
                self.check_values(t, x, z, modes, &mut vals);
                let mut s = String::new();
                match i {
                    #(#arms)*
                    _ => {}
                }
                s
            }
        };
        let impls = quote! {
            /// The conditions of the checks (nonzero where they hold).
            #[inline(never)]
            fn check_conds(&self, t: f64, x: &[f64], z: &[f64], modes: &[bool], conds: &mut [f64]) {
                #cond_body
            }
            /// The values the messages of the checks show.
            #[inline(never)]
            fn check_values(&self, t: f64, x: &[f64], z: &[f64], modes: &[bool], vals: &mut [f64]) {
                #value_body
            }
        };
        (fns, impls)
    };
    let vtype = |t: &BaseType| match t {
        BaseType::Real | BaseType::String => quote!(::hydro::model::ValueType::Real),
        BaseType::Integer => quote!(::hydro::model::ValueType::Integer),
        BaseType::Boolean => quote!(::hydro::model::ValueType::Boolean),
        BaseType::Enumeration(k) => {
            let k = usize_lit(*k);
            quote!(::hydro::model::ValueType::Enumeration(#k))
        }
    };
    let structural: Vec<bool> = tape.params.iter().map(|p| p.structural).collect();
    let param_types: Vec<TokenStream> = tape.params.iter().map(|p| vtype(&p.ty)).collect();
    let output_types: Vec<TokenStream> = tape.output_types.iter().map(vtype).collect();
    let enum_names: Vec<&str> = tape.enums.iter().map(|e| e.name.as_str()).collect();
    let enum_literals: Vec<TokenStream> = tape
        .enums
        .iter()
        .map(|e| {
            let lits: Vec<&str> = e.literals.iter().map(String::as_str).collect();
            quote!(&[#(#lits),*])
        })
        .collect();
    let nominals: Vec<TokenStream> = tape
        .nominal
        .iter()
        .map(|e| match e {
            Some(e) => param_expr(e, &quote!(self.p)),
            None => quote!(f64::NAN),
        })
        .collect();
    let nn_lit = usize_lit(tape.nominal.len());
    let pattern: Vec<TokenStream> = tape
        .jac
        .iter()
        .map(|&(row, col, _)| {
            let (row, col) = (usize_lit(row), usize_lit(col));
            quote!((#row, #col))
        })
        .collect();
    let results: Vec<Reg> = tape.relations.iter().map(|r| r.zc).collect();
    let zc_body = emit(
        &tape.prog_zc,
        &results,
        entry("zc", &[("zc", nzc_)]),
        &|k, v| {
            let k = usize_lit(k);
            quote!(zc[#k] = #v;)
        },
    );
    let results: Vec<Reg> = tape.outputs.iter().map(|o| o.1).collect();
    let out_body = emit(
        &tape.prog_out,
        &results,
        entry("out", &[("y", tape.outputs.len())]),
        &|k, v| {
            let k = usize_lit(k);
            quote!(y[#k] = #v;)
        },
    );
    // The initialization problem, only where the model has one.
    let init_fns = if tape.init_states.is_empty() {
        TokenStream::new()
    } else {
        let k = tape.init_res.len();
        let states: Vec<Literal> = tape.init_states.iter().map(|&i| usize_lit(i)).collect();
        let res_body = emit(
            &tape.prog_init,
            &tape.init_res,
            entry("init", &[("res", k)]),
            &|i, v| {
                let i = usize_lit(i);
                quote!(res[#i] = #v;)
            },
        );
        let results: Vec<Reg> = tape.init_jac.iter().map(|j| j.2).collect();
        let jac_body = emit(
            &tape.prog_init_jac,
            &results,
            entry("init_jac", &[("jac", k * n)]),
            &|e, v| {
                let (row, col, _) = tape.init_jac[e];
                let idx = usize_lit(row + col * k);
                quote!(jac[#idx] = #v;)
            },
        );
        quote! {
            fn initial_unknowns(&self) -> &[usize] { &[#(#states),*] }
            fn initial_residual(&self, t: f64, x: &[f64], z: &[f64], modes: &[bool], res: &mut [f64]) {
                #res_body
            }
            fn initial_jacobian(&self, t: f64, x: &[f64], z: &[f64], modes: &[bool], jac: &mut [f64]) -> bool {
                #jac_body
                true
            }
        }
    };
    // The discrete state, only where the model reads one (cells: the model
    // keeps it, and evaluation takes `&self`).
    let has_disc = tape.ops.iter().any(|o| matches!(o, Op::Disc(_)));
    let nd = tape.n_discrete();
    let nd_all = usize_lit(Tape::discrete_entries(nd));
    let pre0 = usize_lit(Tape::pre_entry(nd, 0));
    let pre_end = usize_lit(Tape::pre_entry(nd, nd));
    let ns = usize_lit(tape.samples.len());
    let samples: Vec<TokenStream> = tape
        .samples
        .iter()
        .map(|(s, i)| {
            let (s, i) = (param_expr(s, &pv), param_expr(i, &pv));
            quote!((#s, #i))
        })
        .collect();
    let (disc_field, disc_init, disc_inherent, disc_fns) = if !has_disc {
        (
            TokenStream::new(),
            TokenStream::new(),
            TokenStream::new(),
            TokenStream::new(),
        )
    } else {
        let nr = tape.reinits.len();
        let nrr = 2 * nr + tape.terminates.len();
        let results: Vec<Reg> = tape
            .update
            .iter()
            .copied()
            .chain(tape.reinits.iter().flat_map(|r| [r.0, r.2]))
            .chain(tape.terminates.iter().map(|t| t.0))
            .collect();
        let update_body = emit(
            &tape.prog_update,
            &results,
            entry("update", &[("d", nd), ("rr", nrr)]),
            &|k, v| {
                if k < nd {
                    let i = usize_lit(k);
                    quote!(d[#i] = #v;)
                } else {
                    let i = usize_lit(k - nd);
                    quote!(rr[#i] = #v;)
                }
            },
        );
        let nd_lit = usize_lit(nd);
        let nrr_lit = usize_lit(nrr.max(1));
        let flag = |f: usize| usize_lit(nd + f);
        let (fi, fs, ft) = (
            flag(Tape::FLAG_INITIAL),
            flag(Tape::FLAG_INSTANT),
            flag(Tape::FLAG_TERMINAL),
        );
        let reinit_apply: Vec<TokenStream> = tape
            .reinits
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let (c, v, s) = (
                    usize_lit(2 * i),
                    usize_lit(2 * i + 1),
                    usize_lit(r.1 as usize),
                );
                quote!(if rr[#c] != 0.0 { x_new[#s] = rr[#v]; effects.reinit = true; })
            })
            .collect();
        let term_check: Vec<TokenStream> = (0..tape.terminates.len())
            .map(|j| {
                let (k, jl) = (usize_lit(2 * nr + j), usize_lit(j));
                quote!(if effects.terminate.is_none() && rr[#k] != 0.0 { effects.terminate = Some(#jl); })
            })
            .collect();
        let names: Vec<&str> = tape.discrete_names.iter().map(String::as_str).collect();
        let messages: Vec<&str> = tape.terminates.iter().map(|t| t.1.as_str()).collect();
        let starts: Vec<TokenStream> = tape
            .discrete_start
            .iter()
            .enumerate()
            .map(|(i, e)| {
                let v = param_expr(e, &quote!(self.p));
                let i = usize_lit(i);
                quote!(d[#i] = #v;)
            })
            .collect();
        (
            quote!(d: [::core::cell::Cell<f64>; #nd_all],),
            quote!(d: ::core::array::from_fn(|_| ::core::cell::Cell::new(0.0)),),
            quote! {
                /// The discrete update's new values and effects.
                #[inline(never)]
                fn update_values(&self, t: f64, x: &[f64], z: &[f64], modes: &[bool], d: &mut [f64], rr: &mut [f64]) {
                    #update_body
                }
            },
            quote! {
                fn n_discrete(&self) -> usize { #nd_lit }
                fn discrete_name(&self, i: usize) -> &str { let names: &[&str] = &[#(#names),*]; names[i] }
                fn discrete_start(&self, d: &mut [f64]) { #(#starts)* }
                fn discrete(&self, d: &mut [f64]) {
                    for (v, c) in d.iter_mut().zip(&self.d[..#nd_lit]) { *v = c.get(); }
                }
                fn set_discrete(&self, d: &[f64]) {
                    for (c, v) in self.d[..#nd_lit].iter().zip(d) { c.set(*v); }
                    for (c, v) in self.d[#pre0..#pre_end].iter().zip(d) { c.set(*v); }
                }
                fn set_discrete_current(&self, d: &[f64]) {
                    for (c, v) in self.d[..#nd_lit].iter().zip(d) { c.set(*v); }
                }
                fn discrete_update(
                    &self, t: f64, x: &[f64], z: &[f64], modes: &[bool],
                    flags: ::hydro::model::EventFlags, d: &mut [f64], x_new: &mut [f64],
                ) -> ::hydro::model::UpdateEffects {
                    let b = |v: bool| if v { 1.0 } else { 0.0 };
                    self.d[#fi].set(b(flags.initial));
                    self.d[#fs].set(b(flags.instant));
                    self.d[#ft].set(b(flags.terminal));
                    let mut rr = [0.0f64; #nrr_lit];
                    self.update_values(t, x, z, modes, d, &mut rr);
                    self.d[#fi].set(0.0);
                    self.d[#fs].set(0.0);
                    self.d[#ft].set(0.0);
                    let mut effects = ::hydro::model::UpdateEffects::default();
                    #(#reinit_apply)*
                    #(#term_check)*
                    effects
                }
                fn terminate_message(&self, i: usize) -> &str {
                    let m: &[&str] = &[#(#messages),*];
                    m.get(i).copied().unwrap_or("")
                }
            },
        )
    };
    // Named parameter indices: `Fig16::F_A`, `Fig16::cylA_m`.
    // Names the impl already uses are taken.
    let mut used: std::collections::HashSet<String> = [
        "set",
        "recompute",
        "parameter_is_final",
        "PARAMETER_NAMES",
        "FINAL",
        "INCLUSIVE",
        "TIME_RELATION",
        "PATTERN",
        "default",
        "jacobian_values",
        "check_conds",
        "check_values",
        "STRUCTURAL",
        "PARAMETER_TYPES",
        "OUTPUT_TYPES",
        "ENUM_NAMES",
        "ENUM_LITERALS",
        "EXPERIMENT",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain(fn_names)
    .chain(recompute_names)
    .collect();
    let consts: Vec<TokenStream> = tape
        .params
        .iter()
        .enumerate()
        .map(|(i, par)| {
            let mut id = rust_ident(&par.name);
            if !used.insert(id.clone()) {
                id = format!("{id}_{i}");
                used.insert(id.clone());
            }
            let name = format_ident!("{}", id);
            let doc = format!("Index of parameter `{}`.", par.name);
            let i = usize_lit(i);
            quote!(#[doc = #doc] pub const #name: usize = #i;)
        })
        .collect();
    let doc = format!(
        "The model `{}`, compiled from `.hyd` by `hydro_model!`: {} states, {} algebraic unknowns, {} relations, {} parameters.",
        tape.name,
        tape.n_states,
        tape.n_alg,
        tape.relations.len(),
        tape.params.len()
    );
    quote! {
        #[doc = #doc]
        #[derive(Debug, Clone)]
        pub struct #ty {
            p: [f64; #np],
            pinned: [Option<f64>; #np],
            th: [f64; #nzc],
            nom: [f64; #nn_lit],
            sm: [(f64, f64); #ns],
            #disc_field
        }

        #[allow(non_upper_case_globals, unused_parens, unused_variables, unused_mut, unused_assignments, dead_code, clippy::all)]
        impl #ty {
            #(#consts)*
            /// Parameter names, in index order.
            pub const PARAMETER_NAMES: &'static [&'static str] = #par_names;
            const FINAL: &'static [bool] = &[#(#finals),*];
            const INCLUSIVE: &'static [bool] = &[#(#inclusive),*];
            const TIME_RELATION: &'static [bool] = &[#(#time_rel),*];
            const PATTERN: &'static [(usize, usize)] = &[#(#pattern),*];
            const STRUCTURAL: &'static [bool] = &[#(#structural),*];
            const PARAMETER_TYPES: &'static [::hydro::model::ValueType] = &[#(#param_types),*];
            const OUTPUT_TYPES: &'static [::hydro::model::ValueType] = &[#(#output_types),*];
            const ENUM_NAMES: &'static [&'static str] = &[#(#enum_names),*];
            const ENUM_LITERALS: &'static [&'static [&'static str]] = &[#(#enum_literals),*];

                        /// The model's `experiment` annotation.
            pub const EXPERIMENT: ::hydro::dsl::flat::Experiment = ::hydro::dsl::flat::Experiment {
                start_time: #ex_start,
                stop_time: #ex_stop,
                interval: #ex_interval,
                tolerance: #ex_tol,
            };


            /// Set a parameter by its full name; derived parameters follow. A
            /// `final` or structural parameter is refused, and so is a value
            /// its type does not have.
            pub fn set(&mut self, name: &str, value: f64) -> Result<(), ::hydro::model::ParameterError> {
                ::hydro::model::set_parameter_by_name(self, name, value)
            }

            #check_impls

            /// The Jacobian's non-zeros, in the order of `PATTERN`.
            #[inline(never)]
            fn jacobian_values(&self, t: f64, x: &[f64], z: &[f64], modes: &[bool], values: &mut [f64]) {
                #jac_body
            }

            #helpers
            #recompute_parts
            #disc_inherent

            fn recompute(&mut self) {
                let mut p = [0.0f64; #np];
                #(#recompute)*
                self.p = p;
                let p = &self.p;
                let _ = p;
                self.th = [#(#thresholds),*];
                self.sm = [#(#samples),*];
                self.nom = [#(#nominals),*];
            }
        }

        impl ::core::default::Default for #ty {
            fn default() -> Self {
                let mut m = #ty { p: [0.0; #np], pinned: [None; #np], th: [0.0; #nzc], nom: [f64::NAN; #nn_lit], sm: [(0.0, 0.0); #ns], #disc_init };
                m.recompute();
                m
            }
        }

        #[allow(unused_variables, unused_mut, unused_parens, unused_assignments, clippy::all)]
        impl ::hydro::Model for #ty {
            fn n_states(&self) -> usize { #nx }
            fn n_algebraic(&self) -> usize { #nz }
            fn n_zero_crossings(&self) -> usize { #nzc }
            fn n_outputs(&self) -> usize { #nout }
            fn state_name(&self, i: usize) -> &str { let names: &[&str] = #state_names; names[i] }
            fn algebraic_name(&self, i: usize) -> &str { let names: &[&str] = #alg_names; names[i] }
            fn output_name(&self, i: usize) -> &str { let names: &[&str] = #out_names; names[i] }
            fn relation_name(&self, i: usize) -> &str { let names: &[&str] = #rel_names; names[i] }
            fn n_parameters(&self) -> usize { #np }
            fn parameter_name(&self, i: usize) -> &str { Self::PARAMETER_NAMES[i] }
                        fn parameter(&self, i: usize) -> f64 { self.p.get(i).copied().unwrap_or(f64::NAN) }
            fn parameter_is_final(&self, i: usize) -> bool { Self::FINAL.get(i).copied().unwrap_or(true) }
            fn parameter_is_structural(&self, i: usize) -> bool { Self::STRUCTURAL.get(i).copied().unwrap_or(false) }
            fn parameter_type(&self, i: usize) -> ::hydro::model::ValueType { Self::PARAMETER_TYPES.get(i).copied().unwrap_or_default() }
            fn output_type(&self, i: usize) -> ::hydro::model::ValueType { Self::OUTPUT_TYPES.get(i).copied().unwrap_or_default() }
            fn enumeration_name(&self, e: usize) -> &str { Self::ENUM_NAMES.get(e).copied().unwrap_or("") }
            fn enumeration_literal(&self, e: usize, k: usize) -> Option<&str> { Self::ENUM_LITERALS.get(e)?.get(k).copied() }
            fn nominal(&self, i: usize) -> f64 { self.nom.get(i).copied().unwrap_or(f64::NAN) }
            #check_fns
            fn set_parameter(&mut self, i: usize, value: f64) {
                if i < #np {
                    self.pinned[i] = Some(value);
                    self.recompute();
                }
            }
            fn start(&self, x: &mut [f64], z: &mut [f64]) {
                #start_arrays
                #(#start_x)*
                #(#start_z)*
            }
            #init_fns
            #[inline]
            fn eval(&self, t: f64, x: &[f64], z: &[f64], modes: &[bool], dx: &mut [f64], res: &mut [f64]) {
                #eval_body
            }
            fn jacobian_dense(&self, t: f64, x: &[f64], z: &[f64], modes: &[bool], jac: &mut [f64]) -> bool {
                let mut values = [0.0f64; #nnz];
                self.jacobian_values(t, x, z, modes, &mut values);
                for (v, &(i, j)) in values.iter().zip(Self::PATTERN) {
                    jac[i + j * #n_lit] = *v;
                }
                true
            }
            fn jacobian_pattern(&self) -> &[(usize, usize)] { Self::PATTERN }
            fn jacobian_sparse(&self, t: f64, x: &[f64], z: &[f64], modes: &[bool], values: &mut [f64]) -> bool {
                self.jacobian_values(t, x, z, modes, values);
                true
            }
            fn zero_crossings(&self, t: f64, x: &[f64], z: &[f64], modes: &[bool], zc: &mut [f64]) {
                #zc_body
            }
            fn initial_modes(&self, t: f64, x: &[f64], z: &[f64], modes: &mut [bool]) {
                ::hydro::model::modes_from_relations(self, t, x, z, modes, |i| Self::INCLUSIVE[i]);
            }
            fn is_time_relation(&self, i: usize) -> bool { Self::TIME_RELATION[i] }
            fn relation_inclusive(&self, i: usize) -> bool { Self::INCLUSIVE.get(i).copied().unwrap_or(false) }
            fn next_time_event(&self, t: f64) -> f64 {
                let te = self.th.iter().copied().filter(|c| c.is_finite() && *c > t).fold(f64::INFINITY, f64::min);
                self.sm.iter().fold(te, |te, &(s, i)| te.min(::hydro::dsl::ir::next_sample(t, s, i)))
            }
            fn time_event_modes(&self, t: f64, modes: &mut [bool]) {
                #(#after)*
            }
            fn outputs(&self, t: f64, x: &[f64], z: &[f64], modes: &[bool], y: &mut [f64]) {
                #out_body
            }
            #disc_fns
        }
    }
}
