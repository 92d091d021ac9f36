//! Problems of the Test Set for IVP Solvers (Bari) against their published
//! reference solutions, measured in significant correct digits.
//!
//! The thresholds are the test set's mixed measure (mescd) half a digit
//! below what the solver reaches today, so that losing a factor of three
//! in accuracy fails. The tightest problems fall short of `-log10(rtol)`
//! at 1e-6 (HIRES 4.8, OREGO 4.3, van der Pol 4.9 digits): the tolerance
//! bounds the local error, and the global error of a long run
//! accumulates it.
//! Robertson's runs also check the work counters against their meaning.
//!
//! Every problem is also solved by Radau IIA ([`Method::Radau5`]), with
//! its own thresholds set the same way. It reaches the digits its
//! tolerance asks for where BDF falls short (at 1e-6: HIRES 6.7, OREGO
//! 7.3, van der Pol 8.4), except Pollution at a loose absolute tolerance
//! (5.6 digits at atol 1e-6, against components of 1e-7).

use hydro::Method;
use hydro_tests::problems::{self, mescd, scd, Problem};
use hydro_tests::run_problem_with;

fn check<M: hydro::Model>(p: &Problem<M>, rtol: f64, atol: f64, min_scd: f64) -> hydro::Stats {
    check_with(p, rtol, atol, min_scd, Method::Ndf)
}

fn check_with<M: hydro::Model>(
    p: &Problem<M>,
    rtol: f64,
    atol: f64,
    min_scd: f64,
    method: Method,
) -> hydro::Stats {
    let (y, stats) = match run_problem_with(p, rtol, atol, method) {
        Ok(v) => v,
        Err(e) => panic!("{} at rtol {rtol:e}: {e}", p.name),
    };
    let s = scd(&y, &p.reference);
    let m = mescd(&y, &p.reference, rtol, atol);
    println!(
        "{:10} {method:?} rtol {:7.0e}: scd {:5.2} mescd {:5.2} steps {:5} rejected {}+{} f {} jac {} lu {}",
        p.name,
        rtol,
        s,
        m,
        stats.steps,
        stats.rejected_error_test,
        stats.rejected_convergence,
        stats.f_evals,
        stats.jac_evals,
        stats.lu_factorizations
    );
    assert!(
        m >= min_scd,
        "{} ({method:?}): mescd {m:.2} < {min_scd} at rtol {rtol:e} (scd {s:.2}, y = {y:?})",
        p.name
    );
    stats
}

#[test]
fn robertson_ode() {
    let p = problems::robertson::ode();
    let stats = check(&p, 1e-7, 1e-11, 7.0);
    // the Jacobian and the LU are reused across steps: a fresh Jacobian
    // about every 50 steps, a refactorization when h/α moved by 30 %
    assert!(stats.jac_evals * 10 < stats.steps, "{stats:?}");
    assert!(stats.lu_factorizations * 3 < stats.steps, "{stats:?}");
    assert!(stats.jac_evals <= stats.lu_factorizations, "{stats:?}");
    // analytic Jacobian: no f evaluations for finite differences
    assert_eq!(stats.f_evals_jacobian, 0, "{stats:?}");
    // at least one Newton iteration, hence one f evaluation, per attempt
    let attempts = stats.steps + stats.rejected_error_test + stats.rejected_convergence;
    assert!(stats.newton_iterations >= attempts, "{stats:?}");
    assert!(stats.f_evals >= stats.newton_iterations, "{stats:?}");
    assert!(stats.wall_time > std::time::Duration::ZERO, "{stats:?}");
    check(&p, 1e-10, 1e-14, 9.25);
    check_with(&p, 1e-7, 1e-11, 9.75, Method::Radau5);
    check_with(&p, 1e-10, 1e-14, 13.0, Method::Radau5);
}

#[test]
fn robertson_dae() {
    let p = problems::robertson::dae();
    check(&p, 1e-7, 1e-11, 6.5);
    check(&p, 1e-10, 1e-14, 9.25);
    check_with(&p, 1e-7, 1e-11, 10.0, Method::Radau5);
    check_with(&p, 1e-10, 1e-14, 13.0, Method::Radau5);
}

#[test]
fn van_der_pol_stiff() {
    let p = problems::vdpol::problem();
    check(&p, 1e-6, 1e-6, 4.25);
    check(&p, 1e-9, 1e-9, 7.0);
    check_with(&p, 1e-6, 1e-6, 7.75, Method::Radau5);
    check_with(&p, 1e-9, 1e-9, 11.5, Method::Radau5);
}

#[test]
fn hires() {
    let p = problems::hires::problem();
    check(&p, 1e-6, 1e-6, 4.25);
    check(&p, 1e-9, 1e-9, 7.0);
    check_with(&p, 1e-6, 1e-6, 6.0, Method::Radau5);
    check_with(&p, 1e-9, 1e-9, 10.0, Method::Radau5);
}

#[test]
fn pollution() {
    let p = problems::pollution::problem();
    check(&p, 1e-6, 1e-6, 5.0);
    check(&p, 1e-9, 1e-9, 7.5);
    check_with(&p, 1e-6, 1e-6, 5.0, Method::Radau5);
    check_with(&p, 1e-9, 1e-9, 10.0, Method::Radau5);
}

#[test]
fn orego() {
    let p = problems::orego::problem();
    check(&p, 1e-6, 1e-6, 3.75);
    check(&p, 1e-9, 1e-9, 6.5);
    check_with(&p, 1e-6, 1e-6, 6.75, Method::Radau5);
    check_with(&p, 1e-9, 1e-9, 10.25, Method::Radau5);
}

#[test]
fn chemical_akzo_nobel_dae() {
    let p = problems::akzo::problem();
    check(&p, 1e-6, 1e-6, 6.0);
    check(&p, 1e-9, 1e-9, 8.0);
    check_with(&p, 1e-6, 1e-6, 8.0, Method::Radau5);
    check_with(&p, 1e-9, 1e-9, 11.25, Method::Radau5);
}
