//! The interpreted backend: a compiled tape ([`hydro_dsl::ir::Tape`])
//! evaluated at run time, behind the [`Model`] trait, so that any `.hyd`
//! model runs without compiling Rust.

use std::cell::RefCell;
use std::path::{Path, PathBuf};

use hydro_dsl::diagnostic::Diagnostic;
use hydro_dsl::flat::FlatModel;
use hydro_dsl::ir::Tape;
use hydro_dsl::library::Library;
use hydro_dsl::{analysis, flatten, ir};

use crate::model::{
    CheckInfo, CheckKind, CheckLevel, EventFlags, Format, Model, UpdateEffects, ValueType,
};
use hydro_dsl::flat::{self, BaseType};
use hydro_dsl::ir::MessageOp;

/// A model compiled to a tape and interpreted.
#[derive(Debug)]
pub struct InterpretedModel {
    tape: Tape,
    /// Parameter values (bindings evaluated, overrides pinned).
    p: Vec<f64>,
    overrides: Vec<(usize, f64)>,
    /// Time-event thresholds, per relation (NaN for a state relation).
    thresholds: Vec<f64>,
    pattern: Vec<(usize, usize)>,
    /// Nominal values of `[x; z]` (NaN where none is declared).
    nominal: Vec<f64>,
    regs: RefCell<Vec<f64>>,
    /// The discrete state and the flags of the update after it.
    d: RefCell<Vec<f64>>,
    /// The samples' (start, interval).
    samples: Vec<(f64, f64)>,
}

/// Everything a front end needs to report compile errors: the diagnostics
/// and the sources they point into.
#[derive(Debug)]
pub struct CompileError {
    pub diagnostics: Vec<Diagnostic>,
    pub library: Library,
}

impl InterpretedModel {
    /// Flatten, analyse and lower `model` of `lib`.
    pub fn compile(
        lib: &Library,
        model: &str,
    ) -> Result<(InterpretedModel, FlatModel), Vec<Diagnostic>> {
        InterpretedModel::compile_with(lib, model, &flatten::Options::default())
    }

    /// [`InterpretedModel::compile`] with flattening options (the values of
    /// structural parameters, say).
    pub fn compile_with(
        lib: &Library,
        model: &str,
        options: &flatten::Options,
    ) -> Result<(InterpretedModel, FlatModel), Vec<Diagnostic>> {
        let mut flat = flatten::flatten_with(lib, model, options)?;
        let sorted = analysis::analyse(&mut flat)?;
        let tape = ir::lower(&flat, &sorted)?;
        Ok((InterpretedModel::new(tape), flat))
    }

    /// Load the built-in library, the user's library directories
    /// (`HYDRO_PATH`) and `file` (see [`library_for`]) and compile `model`.
    pub fn from_file(
        file: &Path,
        model: &str,
    ) -> Result<(InterpretedModel, FlatModel, Library), Box<CompileError>> {
        InterpretedModel::from_file_on(file, model, &[])
    }

    /// As [`InterpretedModel::from_file`], with the library directories
    /// `dirs` searched before those of `HYDRO_PATH`.
    pub fn from_file_on(
        file: &Path,
        model: &str,
        dirs: &[PathBuf],
    ) -> Result<(InterpretedModel, FlatModel, Library), Box<CompileError>> {
        InterpretedModel::from_file_with(file, model, dirs, &flatten::Options::default())
    }

    /// [`InterpretedModel::from_file_on`] with flattening options.
    pub fn from_file_with(
        file: &Path,
        model: &str,
        dirs: &[PathBuf],
        options: &flatten::Options,
    ) -> Result<(InterpretedModel, FlatModel, Library), Box<CompileError>> {
        // the classes the file can reach; where that fails, the whole
        // library, for its diagnostics
        let path = library_path(dirs);
        let reachable = Library::for_file_on_reachable(file, &file.display().to_string(), &path);
        if reachable.diagnostics.is_empty() {
            if let Ok((m, f)) = InterpretedModel::compile_with(&reachable, model, options) {
                return Ok((m, f, reachable));
            }
        }
        let lib = library_on(file, dirs);
        if !lib.diagnostics.is_empty() {
            let diagnostics = lib.diagnostics.clone();
            return Err(Box::new(CompileError {
                diagnostics,
                library: lib,
            }));
        }
        match InterpretedModel::compile_with(&lib, model, options) {
            Ok((m, f)) => Ok((m, f, lib)),
            Err(diagnostics) => Err(Box::new(CompileError {
                diagnostics,
                library: lib,
            })),
        }
    }

    pub fn new(tape: Tape) -> InterpretedModel {
        let pattern = tape.jac.iter().map(|&(r, c, _)| (r, c)).collect();
        let regs = RefCell::new(vec![0.0; tape.ops.len()]);
        let d = RefCell::new(vec![0.0; Tape::discrete_entries(tape.n_discrete())]);
        let mut m = InterpretedModel {
            p: Vec::new(),
            overrides: Vec::new(),
            thresholds: Vec::new(),
            nominal: Vec::new(),
            pattern,
            regs,
            d,
            samples: Vec::new(),
            tape,
        };
        m.recompute();
        m
    }

    pub fn tape(&self) -> &Tape {
        &self.tape
    }

    fn recompute(&mut self) {
        self.p = self.tape.parameter_values(&self.overrides);
        self.thresholds = self
            .tape
            .relations
            .iter()
            .map(|r| match &r.time_event {
                Some((c, _)) => Tape::eval_start(c, &self.p),
                None => f64::NAN,
            })
            .collect();
        self.samples = self
            .tape
            .samples
            .iter()
            .map(|(s, i)| (Tape::eval_start(s, &self.p), Tape::eval_start(i, &self.p)))
            .collect();
        self.nominal = self
            .tape
            .nominal
            .iter()
            .map(|e| {
                e.as_ref()
                    .map_or(f64::NAN, |e| Tape::eval_start(e, &self.p))
            })
            .collect();
    }

    /// Run `prog` at `(t, x, z, modes)` with the parameters and the
    /// discrete state: the registers, borrowed.
    fn run(
        &self,
        prog: &[u32],
        t: f64,
        x: &[f64],
        z: &[f64],
        modes: &[bool],
    ) -> std::cell::RefMut<'_, Vec<f64>> {
        let mut regs = self.regs.borrow_mut();
        self.tape
            .run(prog, t, x, z, &self.p, &self.d.borrow(), modes, &mut regs);
        regs
    }

    /// Run `prog` at `(t, x, z, modes)` and scatter the registers of
    /// `entries` (row, column, register) into the column-major `out` with
    /// `rows` rows.
    fn dense(
        &self,
        prog: &[u32],
        entries: &[(usize, usize, ir::Reg)],
        rows: usize,
        (t, x, z, modes): (f64, &[f64], &[f64], &[bool]),
        out: &mut [f64],
    ) {
        let regs = self.run(prog, t, x, z, modes);
        for &(row, col, r) in entries {
            out[row + col * rows] = regs[r as usize];
        }
    }

    /// The unit of parameter `i`, if declared.
    pub fn parameter_unit(&self, i: usize) -> Option<&str> {
        self.tape.params.get(i).and_then(|p| p.unit.as_deref())
    }
}

fn value_type(t: BaseType) -> ValueType {
    match t {
        BaseType::Real | BaseType::String => ValueType::Real,
        BaseType::Integer => ValueType::Integer,
        BaseType::Boolean => ValueType::Boolean,
        BaseType::Enumeration(k) => ValueType::Enumeration(k),
    }
}

/// The built-in library, the user's library directories of `HYDRO_PATH`,
/// and `file` (unless it is part of one of them).
pub fn library_for(file: &Path) -> Library {
    library_on(file, &[])
}

/// As [`library_for`], with the directories `dirs` (the command line's
/// `--library`) searched before those of `HYDRO_PATH`.
pub fn library_on(file: &Path, dirs: &[PathBuf]) -> Library {
    Library::for_file_on(file, &file.display().to_string(), &library_path(dirs))
}

/// The user's library directories: `dirs`, then those of `HYDRO_PATH`.
fn library_path(dirs: &[PathBuf]) -> Vec<PathBuf> {
    let mut path = dirs.to_vec();
    path.extend(Library::path_from_env());
    path
}

/// The directory of the built-in library.
pub fn builtin_library() -> PathBuf {
    Library::builtin_dir()
}

impl Model for InterpretedModel {
    fn n_states(&self) -> usize {
        self.tape.n_states
    }
    fn n_algebraic(&self) -> usize {
        self.tape.n_alg
    }
    fn n_zero_crossings(&self) -> usize {
        self.tape.relations.len()
    }
    fn n_outputs(&self) -> usize {
        self.tape.outputs.len()
    }
    fn state_name(&self, i: usize) -> &str {
        &self.tape.state_names[i]
    }
    fn algebraic_name(&self, i: usize) -> &str {
        &self.tape.alg_names[i]
    }
    fn output_name(&self, i: usize) -> &str {
        &self.tape.outputs[i].0
    }
    fn relation_name(&self, i: usize) -> &str {
        &self.tape.relations[i].text
    }
    fn relation_inclusive(&self, i: usize) -> bool {
        self.tape.relations.get(i).is_some_and(|r| r.inclusive)
    }
    fn n_parameters(&self) -> usize {
        self.tape.params.len()
    }
    fn parameter_name(&self, i: usize) -> &str {
        &self.tape.params[i].name
    }
    fn parameter(&self, i: usize) -> f64 {
        self.p.get(i).copied().unwrap_or(f64::NAN)
    }
    fn parameter_is_final(&self, i: usize) -> bool {
        self.tape.params.get(i).is_some_and(|p| p.final_)
    }
    fn parameter_is_structural(&self, i: usize) -> bool {
        self.tape.params.get(i).is_some_and(|p| p.structural)
    }
    fn parameter_type(&self, i: usize) -> ValueType {
        self.tape
            .params
            .get(i)
            .map_or(ValueType::Real, |p| value_type(p.ty))
    }
    fn output_type(&self, i: usize) -> ValueType {
        self.tape
            .output_types
            .get(i)
            .map_or(ValueType::Real, |t| value_type(*t))
    }
    fn enumeration_name(&self, e: usize) -> &str {
        self.tape.enums.get(e).map_or("", |x| x.name.as_str())
    }
    fn enumeration_literal(&self, e: usize, k: usize) -> Option<&str> {
        self.tape.enums.get(e)?.literals.get(k).map(String::as_str)
    }
    fn nominal(&self, i: usize) -> f64 {
        self.nominal.get(i).copied().unwrap_or(f64::NAN)
    }
    fn n_checks(&self) -> usize {
        self.tape.checks.len()
    }
    fn check_info(&self, i: usize) -> CheckInfo<'_> {
        let Some(c) = self.tape.checks.get(i) else {
            return CheckInfo::default();
        };
        CheckInfo {
            level: match c.level {
                flat::AssertLevel::Error => CheckLevel::Error,
                flat::AssertLevel::Warning => CheckLevel::Warning,
            },
            kind: match c.kind {
                flat::CheckKind::Assert => CheckKind::Assertion,
                flat::CheckKind::Min(_) => CheckKind::Min,
                flat::CheckKind::Max(_) => CheckKind::Max,
                flat::CheckKind::Initial(_) => CheckKind::Initial,
            },
            location: &c.location,
            parameters_only: c.parameters_only,
            variable: c.variable.as_deref().unwrap_or(""),
        }
    }
    fn checks(&self, t: f64, x: &[f64], z: &[f64], modes: &[bool], holds: &mut [bool]) {
        let regs = self.run(&self.tape.prog_checks, t, x, z, modes);
        for (h, c) in holds.iter_mut().zip(&self.tape.checks) {
            *h = regs[c.cond as usize] != 0.0;
        }
    }
    fn check_message(&self, i: usize, t: f64, x: &[f64], z: &[f64], modes: &[bool]) -> String {
        let Some(c) = self.tape.checks.get(i) else {
            return String::new();
        };
        let regs = self.run(&self.tape.prog_checks, t, x, z, modes);
        let mut out = String::new();
        for part in &c.message {
            match part {
                MessageOp::Text(s) => out.push_str(s),
                MessageOp::Value(r, f) => {
                    let lits: Vec<&str> = match &f.kind {
                        flat::FormatKind::Enum(k) => self
                            .tape
                            .enums
                            .get(*k)
                            .map(|e| e.literals.iter().map(String::as_str).collect())
                            .unwrap_or_default(),
                        _ => Vec::new(),
                    };
                    let format = match &f.kind {
                        flat::FormatKind::Real { significant_digits } => Format::Real {
                            significant_digits: *significant_digits,
                        },
                        flat::FormatKind::Integer => Format::Integer,
                        flat::FormatKind::Boolean => Format::Boolean,
                        flat::FormatKind::Enum(_) => Format::Enum(&lits),
                        flat::FormatKind::Printf(p) => Format::Printf(p),
                    };
                    out.push_str(&crate::model::format_value(
                        regs[*r as usize],
                        format,
                        f.min_length,
                        f.left_justified,
                    ));
                }
            }
        }
        out
    }
    fn set_parameter(&mut self, i: usize, value: f64) {
        if i < self.tape.params.len() {
            self.overrides.retain(|o| o.0 != i);
            self.overrides.push((i, value));
            self.recompute();
        }
    }
    fn start(&self, x: &mut [f64], z: &mut [f64]) {
        for (xi, e) in x.iter_mut().zip(&self.tape.start_x) {
            *xi = Tape::eval_start(e, &self.p);
        }
        for (zi, e) in z.iter_mut().zip(&self.tape.start_z) {
            *zi = Tape::eval_start(e, &self.p);
        }
    }
    fn initial_unknowns(&self) -> &[usize] {
        &self.tape.init_states
    }
    fn initial_residual(&self, t: f64, x: &[f64], z: &[f64], modes: &[bool], res: &mut [f64]) {
        let regs = self.run(&self.tape.prog_init, t, x, z, modes);
        for (d, &r) in res.iter_mut().zip(&self.tape.init_res) {
            *d = regs[r as usize];
        }
    }
    fn initial_jacobian(
        &self,
        t: f64,
        x: &[f64],
        z: &[f64],
        modes: &[bool],
        jac: &mut [f64],
    ) -> bool {
        let k = self.tape.init_res.len();
        let (prog, entries) = (&self.tape.prog_init_jac, &self.tape.init_jac);
        self.dense(prog, entries, k, (t, x, z, modes), jac);
        true
    }
    fn eval(&self, t: f64, x: &[f64], z: &[f64], modes: &[bool], dx: &mut [f64], res: &mut [f64]) {
        let regs = self.run(&self.tape.prog_eval, t, x, z, modes);
        for (d, &r) in dx.iter_mut().zip(&self.tape.f) {
            *d = regs[r as usize];
        }
        for (d, &r) in res.iter_mut().zip(&self.tape.g) {
            *d = regs[r as usize];
        }
    }
    fn jacobian_dense(
        &self,
        t: f64,
        x: &[f64],
        z: &[f64],
        modes: &[bool],
        jac: &mut [f64],
    ) -> bool {
        let n = self.tape.n_states + self.tape.n_alg;
        self.dense(
            &self.tape.prog_jac,
            &self.tape.jac,
            n,
            (t, x, z, modes),
            jac,
        );
        true
    }
    fn jacobian_pattern(&self) -> &[(usize, usize)] {
        &self.pattern
    }
    fn jacobian_sparse(
        &self,
        t: f64,
        x: &[f64],
        z: &[f64],
        modes: &[bool],
        values: &mut [f64],
    ) -> bool {
        let regs = self.run(&self.tape.prog_jac, t, x, z, modes);
        for (v, &(_, _, r)) in values.iter_mut().zip(&self.tape.jac) {
            *v = regs[r as usize];
        }
        true
    }
    fn zero_crossings(&self, t: f64, x: &[f64], z: &[f64], modes: &[bool], zc: &mut [f64]) {
        let regs = self.run(&self.tape.prog_zc, t, x, z, modes);
        for (o, rel) in zc.iter_mut().zip(&self.tape.relations) {
            *o = regs[rel.zc as usize];
        }
    }
    fn initial_modes(&self, t: f64, x: &[f64], z: &[f64], modes: &mut [bool]) {
        let rels = &self.tape.relations;
        crate::model::modes_from_relations(self, t, x, z, modes, |i| rels[i].inclusive);
    }
    fn is_time_relation(&self, i: usize) -> bool {
        self.tape.relations[i].time_event.is_some()
    }
    fn next_time_event(&self, t: f64) -> f64 {
        let te = self
            .thresholds
            .iter()
            .copied()
            .filter(|c| c.is_finite() && *c > t)
            .fold(f64::INFINITY, f64::min);
        self.samples
            .iter()
            .fold(te, |te, &(s, i)| te.min(ir::next_sample(t, s, i)))
    }
    fn n_discrete(&self) -> usize {
        self.tape.n_discrete()
    }
    fn discrete_name(&self, i: usize) -> &str {
        &self.tape.discrete_names[i]
    }
    fn discrete_start(&self, d: &mut [f64]) {
        for (v, e) in d.iter_mut().zip(&self.tape.discrete_start) {
            *v = Tape::eval_start(e, &self.p);
        }
    }
    fn discrete(&self, d: &mut [f64]) {
        d.copy_from_slice(&self.d.borrow()[..self.tape.n_discrete()]);
    }
    fn set_discrete(&self, d: &[f64]) {
        let nd = self.tape.n_discrete();
        let mut held = self.d.borrow_mut();
        held[..nd].copy_from_slice(&d[..nd]);
        let pre = Tape::pre_entry(nd, 0);
        held[pre..pre + nd].copy_from_slice(&d[..nd]);
    }
    fn set_discrete_current(&self, d: &[f64]) {
        let nd = self.tape.n_discrete();
        self.d.borrow_mut()[..nd].copy_from_slice(&d[..nd]);
    }
    fn discrete_update(
        &self,
        t: f64,
        x: &[f64],
        z: &[f64],
        modes: &[bool],
        flags: EventFlags,
        d: &mut [f64],
        x_new: &mut [f64],
    ) -> UpdateEffects {
        let nd = self.tape.n_discrete();
        let b = |v: bool| if v { 1.0 } else { 0.0 };
        {
            let mut held = self.d.borrow_mut();
            held[nd + Tape::FLAG_INITIAL] = b(flags.initial);
            held[nd + Tape::FLAG_INSTANT] = b(flags.instant);
            held[nd + Tape::FLAG_TERMINAL] = b(flags.terminal);
        }
        let regs = self.run(&self.tape.prog_update, t, x, z, modes);
        {
            let mut held = self.d.borrow_mut();
            for f in 0..Tape::N_FLAGS {
                held[nd + f] = 0.0;
            }
        }
        for (v, &r) in d.iter_mut().zip(&self.tape.update) {
            *v = regs[r as usize];
        }
        let mut effects = UpdateEffects::default();
        for &(c, k, v) in &self.tape.reinits {
            if regs[c as usize] != 0.0 {
                x_new[k as usize] = regs[v as usize];
                effects.reinit = true;
            }
        }
        effects.terminate = self
            .tape
            .terminates
            .iter()
            .position(|&(c, _)| regs[c as usize] != 0.0);
        effects
    }
    fn terminate_message(&self, i: usize) -> &str {
        self.tape.terminates.get(i).map_or("", |t| t.1.as_str())
    }
    fn time_event_modes(&self, t: f64, modes: &mut [bool]) {
        for (i, rel) in self.tape.relations.iter().enumerate() {
            if let Some((_, after)) = &rel.time_event {
                let c = self.thresholds[i];
                modes[i] = if *after { t >= c } else { t < c };
            }
        }
    }
    fn outputs(&self, t: f64, x: &[f64], z: &[f64], modes: &[bool], y: &mut [f64]) {
        let regs = self.run(&self.tape.prog_out, t, x, z, modes);
        for (o, (_, r)) in y.iter_mut().zip(&self.tape.outputs) {
            *o = regs[*r as usize];
        }
    }
}
