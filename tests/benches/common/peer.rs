//! The diffsol crate's BDF driven by the very same model functions (the
//! `hydro::Model` methods wrapped in diffsol's closures, with exact
//! Jacobian-vector products from the model's dense Jacobian), so that the
//! comparison measures the solvers alone.

use std::cell::{Cell, RefCell};
use std::time::Instant;

use diffsol::{NalgebraLU, NalgebraMat, OdeBuilder, OdeSolverMethod, OdeSolverStopReason, Vector};
use hydro::Model;
use hydro_tests::problems::{mescd, scd, Problem};

/// Evaluation counters and the Jacobian cache shared by the closures.
struct Shared<'a, M: Model> {
    model: &'a M,
    modes: RefCell<Vec<bool>>,
    f_evals: Cell<usize>,
    jac_evals: Cell<usize>,
    jac: RefCell<(f64, Vec<f64>, Vec<f64>)>, // (t, y, J column-major)
}

impl<'a, M: Model> Shared<'a, M> {
    fn new(model: &'a M, modes: Vec<bool>) -> Self {
        let nn = model.n_states() + model.n_algebraic();
        Self {
            model,
            modes: RefCell::new(modes),
            f_evals: Cell::new(0),
            jac_evals: Cell::new(0),
            jac: RefCell::new((f64::NAN, vec![f64::NAN; nn], vec![0.0; nn * nn])),
        }
    }

    fn rhs(&self, x: &[f64], t: f64, y: &mut [f64]) {
        self.f_evals.set(self.f_evals.get() + 1);
        let n = self.model.n_states();
        let (xs, zs) = x.split_at(n);
        let (f, g) = y.split_at_mut(n);
        self.model.eval(t, xs, zs, &self.modes.borrow(), f, g);
    }

    fn jac_mul(&self, x: &[f64], t: f64, v: &[f64], y: &mut [f64]) {
        let nn = x.len();
        let mut c = self.jac.borrow_mut();
        if c.0 != t || c.1 != x {
            self.jac_evals.set(self.jac_evals.get() + 1);
            c.0 = t;
            c.1.copy_from_slice(x);
            c.2.fill(0.0);
            let n = self.model.n_states();
            let (xs, zs) = x.split_at(n);
            let modes = self.modes.borrow();
            if !self.model.jacobian_dense(t, xs, zs, &modes, &mut c.2) {
                c.2.fill(f64::NAN);
            }
        }
        for (i, yi) in y.iter_mut().enumerate().take(nn) {
            *yi = v
                .iter()
                .enumerate()
                .map(|(j, vj)| c.2[i + j * nn] * vj)
                .sum();
        }
    }
}

fn print(
    name: &str,
    rtol: f64,
    acc: String,
    stats: &diffsol::ode_solver::OdeSolverStatistics,
    f: usize,
    jac: usize,
    ms: f64,
) {
    println!(
        "{name:<10} {:<12} {rtol:>6.0e} {acc} {:>8} {:>7} {:>7} {:>6} {:>6} {ms:>9.3}",
        "diffsol",
        stats.number_of_steps,
        stats.number_of_error_test_failures + stats.number_of_nonlinear_solver_fails,
        f,
        jac,
        stats.number_of_linear_solver_setups,
    );
}

/// Integrate `[t0, t_end]` from `y0` (no events) and return the end state.
#[allow(clippy::type_complexity)]
fn solve_plain<M: Model>(
    sh: &Shared<'_, M>,
    rtol: f64,
    atol: &[f64],
    y0: &[f64],
    t_end: f64,
) -> Result<(Vec<f64>, diffsol::ode_solver::OdeSolverStatistics), String> {
    let n = sh.model.n_states();
    let nn = y0.len();
    let y0v = y0.to_vec();
    macro_rules! go {
        ($builder:expr) => {{
            let mut problem = $builder.build().map_err(|e| e.to_string())?;
            problem.ode_options.max_number_timesteps = usize::MAX / 2;
            let mut solver = problem
                .bdf::<NalgebraLU<f64>>()
                .map_err(|e| e.to_string())?;
            solver.set_stop_time(t_end).map_err(|e| e.to_string())?;
            loop {
                match solver.step().map_err(|e| e.to_string())? {
                    OdeSolverStopReason::TstopReached => break,
                    OdeSolverStopReason::InternalTimestep => {}
                    OdeSolverStopReason::RootFound(..) => {}
                }
            }
            let y = solver.state().y.clone_as_vec();
            Ok((y, solver.get_statistics().clone()))
        }};
    }
    let base = OdeBuilder::<NalgebraMat<f64>>::new()
        .rtol(rtol)
        .atol(atol.iter().copied())
        .rhs_implicit(
            |x: &[f64], _p: &[f64], t: f64, y: &mut [f64]| sh.rhs(x, t, y),
            |x: &[f64], _p: &[f64], t: f64, v: &[f64], y: &mut [f64]| sh.jac_mul(x, t, v, y),
        )
        .init(
            move |_p: &[f64], _t: f64, y: &mut [f64]| y.copy_from_slice(&y0v),
            nn,
        );
    if n == nn {
        go!(base)
    } else {
        go!(base.mass(
            move |v: &[f64], _p: &[f64], _t: f64, beta: f64, y: &mut [f64]| {
                for i in 0..nn {
                    let m = if i < n { 1.0 } else { 0.0 };
                    y[i] = m * v[i] + beta * y[i];
                }
            }
        ))
    }
}

/// A test-set problem with diffsol's BDF.
pub fn run_testset<M: Model>(p: &Problem<M>, rtol: f64, atol: f64) {
    let n = p.model.n_states();
    let nn = n + p.model.n_algebraic();
    let mut y0 = vec![0.0; nn];
    {
        let (x, z) = y0.split_at_mut(n);
        p.model.start(x, z);
    }
    let atols = vec![atol; nn];
    let mut best = f64::INFINITY;
    let mut last = None;
    for _ in 0..super::reps(5) {
        let sh = Shared::new(&p.model, vec![false; p.model.n_zero_crossings()]);
        let start = Instant::now();
        let r = super::measured(|| solve_plain(&sh, rtol, &atols, &y0, p.t_end));
        best = best.min(start.elapsed().as_secs_f64() * 1e3);
        last = Some((r, sh.f_evals.get(), sh.jac_evals.get()));
    }
    match last {
        Some((Ok((y, stats)), f, jac)) => {
            let acc = format!(
                "{:>7.2} {:>7.2}",
                scd(&y, &p.reference),
                mescd(&y, &p.reference, rtol, atol)
            );
            print(p.name, rtol, acc, &stats, f, jac, best);
        }
        Some((Err(e), _, _)) => println!("{:<10} diffsol      {rtol:>6.0e} FAILED: {e}", p.name),
        None => {}
    }
}

/// Fig16 with diffsol: events by its root finding on the mode-signed
/// zero-crossing functions, restarting the solver with the flipped mode;
/// the time event by a stop time.
pub fn run_fig16<M: Model>(
    model: &M,
    rtol: f64,
    ranges: &[f64],
    reference: &hydro::Trajectory,
    range_error: fn(&hydro::Trajectory, &hydro::Trajectory) -> f64,
) -> Option<(f64, f64)> {
    let t_end = 5.0;
    let atol: Vec<f64> = ranges.iter().map(|r| rtol * r).collect();
    // best of as many runs as hydro gets
    let mut ms = f64::INFINITY;
    let mut result = Err(String::new());
    for _ in 0..super::reps(3) {
        let start = Instant::now();
        result = super::measured(|| fig16_once(model, rtol, &atol, t_end, reference));
        ms = ms.min(start.elapsed().as_secs_f64() * 1e3);
    }
    match result {
        Ok((tr, stats, f, jac, events)) => {
            let err = range_error(&tr, reference);
            println!(
                "{:<10} {:<12} {rtol:>6.0e} err {err:>9.2e} {:>8} {:>7} {:>7} {jac:>6} {:>6} {ms:>9.3}  events {events}",
                "fig16",
                "diffsol",
                stats.number_of_steps,
                stats.number_of_error_test_failures + stats.number_of_nonlinear_solver_fails,
                f,
                stats.number_of_linear_solver_setups,
            );
            Some((err, ms))
        }
        Err(e) => {
            println!("fig16      diffsol      {rtol:>6.0e} FAILED: {e}");
            None
        }
    }
}

#[allow(clippy::type_complexity)]
fn fig16_once<M: Model>(
    model: &M,
    rtol: f64,
    atol: &[f64],
    t_end: f64,
    reference: &hydro::Trajectory,
) -> Result<
    (
        hydro::Trajectory,
        diffsol::ode_solver::OdeSolverStatistics,
        usize,
        usize,
        usize,
    ),
    String,
> {
    let n = model.n_states();
    let nzc = model.n_zero_crossings();
    let mut y = vec![0.0; n];
    model.start(&mut y, &mut []);
    let mut modes = vec![false; nzc];
    model.initial_modes(0.0, &y, &[], &mut modes);
    let sh = Shared::new(model, modes);
    let out_times = reference.t.clone();
    let mut tr = hydro::Trajectory {
        names: reference.names.clone(),
        ..Default::default()
    };
    let mut next_out = 0;
    let mut t = 0.0;
    let mut total = diffsol::ode_solver::OdeSolverStatistics::default();
    let mut events = 0;
    let mut obuf = vec![0.0; model.n_outputs()];
    while t < t_end {
        let y0 = y.clone();
        let t_stop = model.next_time_event(t).min(t_end);
        let mut problem = OdeBuilder::<NalgebraMat<f64>>::new()
            .t0(t)
            .rtol(rtol)
            .atol(atol.iter().copied())
            .rhs_implicit(
                |x: &[f64], _p: &[f64], tt: f64, yy: &mut [f64]| sh.rhs(x, tt, yy),
                |x: &[f64], _p: &[f64], tt: f64, v: &[f64], yy: &mut [f64]| {
                    sh.jac_mul(x, tt, v, yy)
                },
            )
            .init(
                move |_p: &[f64], _t: f64, yy: &mut [f64]| yy.copy_from_slice(&y0),
                n,
            )
            .root(
                |x: &[f64], _p: &[f64], tt: f64, yy: &mut [f64]| {
                    let m = sh.modes.borrow();
                    sh.model.zero_crossings(tt, x, &[], &m, yy);
                    for i in 0..yy.len() {
                        yy[i] = if sh.model.is_time_relation(i) {
                            1.0
                        } else if m[i] {
                            yy[i]
                        } else {
                            -yy[i]
                        };
                    }
                },
                nzc,
            )
            .build()
            .map_err(|e| e.to_string())?;
        problem.ode_options.max_number_timesteps = usize::MAX / 2;
        let mut solver = problem
            .bdf::<NalgebraLU<f64>>()
            .map_err(|e| e.to_string())?;
        solver.set_stop_time(t_stop).map_err(|e| e.to_string())?;
        macro_rules! record {
            ($upto:expr) => {
                while next_out < out_times.len() && out_times[next_out] <= $upto {
                    let tq = out_times[next_out];
                    let yq = solver
                        .interpolate(tq)
                        .map_err(|e| e.to_string())?
                        .clone_as_vec();
                    model.outputs(tq, &yq, &[], &sh.modes.borrow(), &mut obuf);
                    tr.t.push(tq);
                    tr.values.extend_from_slice(&obuf);
                    next_out += 1;
                }
            };
        }
        loop {
            match solver.step().map_err(|e| e.to_string())? {
                OdeSolverStopReason::InternalTimestep => {
                    let tn = solver.state().t;
                    record!(tn);
                }
                OdeSolverStopReason::RootFound(tr_t, idx) => {
                    record!(tr_t);
                    y = solver
                        .interpolate(tr_t)
                        .map_err(|e| e.to_string())?
                        .clone_as_vec();
                    let mut m = sh.modes.borrow_mut();
                    m[idx] = !m[idx];
                    t = tr_t;
                    events += 1;
                    break;
                }
                OdeSolverStopReason::TstopReached => {
                    record!(t_stop);
                    y = solver.state().y.clone_as_vec();
                    t = t_stop;
                    if t < t_end {
                        let mut m = sh.modes.borrow_mut();
                        model.time_event_modes(t, &mut m);
                        events += 1;
                    }
                    break;
                }
            }
        }
        let s = solver.get_statistics();
        total.number_of_steps += s.number_of_steps;
        total.number_of_error_test_failures += s.number_of_error_test_failures;
        total.number_of_nonlinear_solver_fails += s.number_of_nonlinear_solver_fails;
        total.number_of_linear_solver_setups += s.number_of_linear_solver_setups;
    }
    Ok((tr, total, sh.f_evals.get(), sh.jac_evals.get(), events))
}
