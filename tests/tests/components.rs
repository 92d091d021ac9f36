//! The library's components against hand calculations, each through a test
//! rig of `Hydro.Examples` compiled from `.hyd` and simulated; and the
//! conservation of fluid volume over a whole Fig16 run.

use hydro::interpreted::InterpretedModel;
use hydro::{OutputTimes, SimulationOptions, SolverOptions, Tolerance, Trajectory};
use hydro_dsl::diagnostic::render_all;
use hydro_dsl::library::Library;

fn run(model: &str, t_end: f64, dt: f64, rtol: f64) -> Trajectory {
    let mut lib = Library::new();
    lib.load(&Library::builtin_dir());
    let m = match InterpretedModel::compile(&lib, model) {
        Ok((m, _)) => m,
        Err(d) => panic!("{}", render_all(&d, &lib.sources, false)),
    };
    let opts = SimulationOptions {
        t0: 0.0,
        t_end,
        output: OutputTimes::Every(dt),
        solver: SolverOptions {
            rtol: Tolerance::Scalar(rtol),
            atol: Tolerance::Scalar(rtol * 1e-3),
            ..Default::default()
        },
    };
    hydro::simulate(&m, &opts)
        .map_err(|e| e.0)
        .expect("the rig runs")
}

fn col(t: &Trajectory, name: &str) -> Vec<f64> {
    t.column(name).unwrap_or_else(|| panic!("no column {name}"))
}

fn reg_root(x: f64, d: f64) -> f64 {
    x / (x * x + d * d).powf(0.25)
}

fn close(a: f64, b: f64, rel: f64, abs: f64) -> bool {
    (a - b).abs() <= rel * b.abs().max(a.abs()) + abs
}

#[test]
fn orifice_and_nozzle_flow_at_many_pressure_drops() {
    let t = run("Hydro.Examples.OrificeCharacteristic", 1.0, 1e-3, 1e-6);
    let (dp, q) = (col(&t, "orifice.dp"), col(&t, "orifice.q"));
    let (dpn, qn) = (col(&t, "nozzle.dp"), col(&t, "nozzle.q"));
    let up = col(&t, "upstream.port.p");
    let k = 0.7 * 9.621e-6 * (2.0f64 / 870.0).sqrt();
    let kn = 0.7 * std::f64::consts::PI / 4.0 * 3.5e-3f64.powi(2) * (2.0f64 / 870.0).sqrt();
    let mut reverse = 0;
    let mut near_zero = 0;
    for i in 0..t.len() {
        assert!(
            close(dp[i], up[i], 1e-12, 1e-6),
            "dp is the upstream pressure"
        );
        let want = k * reg_root(dp[i], 1e4);
        assert!(
            close(q[i], want, 1e-9, 1e-15),
            "orifice at dp = {}: {} vs {want}",
            dp[i],
            q[i]
        );
        assert!(close(qn[i], kn * reg_root(dpn[i], 1e4), 1e-9, 1e-15));
        reverse += usize::from(dp[i] < 0.0 && q[i] < 0.0);
        near_zero += usize::from(dp[i].abs() < 1e4);
    }
    assert!(reverse > 400, "reverse flow is covered");
    assert!(near_zero >= 3, "dp -> 0 is covered");
    // Far from dp_tr the law is the square root: Q = k sqrt(dp).
    let last = t.len() - 1;
    assert!(close(q[last], k * 2e6f64.sqrt(), 2e-5, 0.0));
}

#[test]
fn pump_delivery_and_efficiency_follow_eqs_1_and_2() {
    let t = run("Hydro.Examples.PumpCharacteristic", 1.0, 1e-3, 1e-6);
    let (dp, qp, eta) = (
        col(&t, "pump.dp"),
        col(&t, "pump.Qp"),
        col(&t, "pump.eta_v"),
    );
    let omega = 2.0 * std::f64::consts::PI * 1450.0 / 60.0;
    for i in (0..t.len()).step_by(50) {
        let e = 1.0 - 2.3e-7 * dp[i] / omega - 6.8e-4 * reg_root(dp[i], 1e4) / omega;
        assert!(close(eta[i], e, 1e-12, 1e-12), "eta_v at {} Pa", dp[i]);
        let q = 28e-6 * omega / (2.0 * std::f64::consts::PI) * e;
        assert!(close(qp[i], q, 1e-12, 1e-15), "Qp at {} Pa", dp[i]);
    }
    // At 25 MPa: eta_v = 1 - 2.3e-7*25e6/151.84 - 6.8e-4*5000/151.84 = 0.9397 (by hand).
    let last = t.len() - 1;
    assert!((eta[last] - 0.9397).abs() < 2e-4, "{}", eta[last]);
}

#[test]
fn relief_valve_static_characteristic() {
    let t = run("Hydro.Examples.ReliefCharacteristic", 2.0, 1e-3, 1e-6);
    let (dp, q) = (col(&t, "relief.dp"), col(&t, "relief.q"));
    for i in 0..t.len() {
        let want = 6.8e-10 * (dp[i] - 25e6).max(0.0);
        assert!(
            close(q[i], want, 1e-9, 1e-14),
            "at {} Pa: {} vs {want}",
            dp[i],
            q[i]
        );
    }
    assert!(q[0] == 0.0 && q[t.len() - 1] > 3e-3);
}

#[test]
fn closed_volume_pressure_rises_as_b_q_t_over_v() {
    let t = run("Hydro.Examples.VolumeCompression", 1.0, 1e-2, 1e-8);
    let p = col(&t, "volume.p");
    for (i, &ti) in t.t.iter().enumerate() {
        let want = 1.2e9 * 1e-5 * ti / 1.5e-3;
        assert!(
            close(p[i], want, 1e-7, 1e-3),
            "t = {ti}: {} vs {want}",
            p[i]
        );
    }
}

#[test]
fn loaded_cylinder_rests_on_its_stop() {
    let t = run("Hydro.Examples.CylinderOnStop", 1.0, 1e-2, 1e-8);
    let (x, f, p) = (col(&t, "cyl.x"), col(&t, "cyl.F_stop"), col(&t, "cyl.p"));
    let mg = 50e3;
    for i in 0..t.len() {
        assert!(close(f[i], mg, 1e-9, 1e-6), "F_stop = m g: {}", f[i]);
        assert!(
            close(x[i], -mg / 1e8, 1e-9, 1e-15),
            "x = -m g / k_e: {}",
            x[i]
        );
        assert!(p[i].abs() < 1e-6);
    }
}

/// The divider's quasi-static state for inlet flow `q_in` against fixed
/// load pressures, solved independently here by Newton on the static
/// equations of the spec (eqs 4-12 with d/dt = 0).
#[allow(clippy::needless_range_loop)] // a 4x4 Gaussian elimination reads best with indices
fn divider_static(q_in: f64, pa: f64, pb: f64) -> [f64; 4] {
    let rho: f64 = 870.0;
    let c = (2.0 / rho).sqrt();
    let sd = std::f64::consts::PI / 4.0 * 3.5e-3f64.powi(2);
    let s = std::f64::consts::PI / 4.0 * 0.016f64.powi(2);
    let w = std::f64::consts::PI * 0.016;
    let res = |u: &[f64; 4]| {
        let [pz, psa, psb, xs] = *u;
        let qda = 0.7 * sd * c * reg_root(pz - psa, 1e4);
        let qdb = 0.7 * sd * c * reg_root(pz - psb, 1e4);
        let sa = w * (0.5e-3 + xs).max(0.0) + 1e-9;
        let sb = w * (0.5e-3 - xs).max(0.0) + 1e-9;
        let qa = 0.65 * sa * c * reg_root(psa - pa, 1e4);
        let qb = 0.65 * sb * c * reg_root(psb - pb, 1e4);
        let fa = 0.36 * qa * (2.0 * rho).sqrt() * reg_root(psa - pa, 1e4);
        let fb = 0.36 * qb * (2.0 * rho).sqrt() * reg_root(psb - pb, 1e4);
        [
            qda - qa,
            qdb - qb,
            qda + qdb - q_in,
            (s * (psa - psb) - 2.0 * 4000.0 * xs - fa + fb) / s,
        ]
    };
    let mut u = [8e6, 7e6, 6e6, 1e-4];
    for _ in 0..100 {
        let r = res(&u);
        let mut j = [[0.0; 4]; 4];
        for k in 0..4 {
            let mut v = u;
            let h = 1e-7 * u[k].abs().max(1e-9);
            v[k] += h;
            let rv = res(&v);
            for i in 0..4 {
                j[i][k] = (rv[i] - r[i]) / h;
            }
        }
        // Solve j du = -r by Gaussian elimination with partial pivoting.
        let mut a = j;
        let mut b = r.map(|x| -x);
        for col in 0..4 {
            let piv = (col..4)
                .max_by(|&p, &q| a[p][col].abs().total_cmp(&a[q][col].abs()))
                .unwrap_or(col);
            a.swap(col, piv);
            b.swap(col, piv);
            for row in col + 1..4 {
                let f = a[row][col] / a[col][col];
                for k in col..4 {
                    a[row][k] -= f * a[col][k];
                }
                b[row] -= f * b[col];
            }
        }
        let mut du = [0.0; 4];
        for row in (0..4).rev() {
            let mut s = b[row];
            for k in row + 1..4 {
                s -= a[row][k] * du[k];
            }
            du[row] = s / a[row][row];
        }
        for k in 0..4 {
            u[k] += du[k];
        }
        if du
            .iter()
            .zip(&u)
            .all(|(d, x)| d.abs() <= 1e-12 * x.abs().max(1e-9))
        {
            break;
        }
    }
    u
}

#[test]
fn divider_static_dividing_error_matches_the_quasi_static_estimate() {
    let t = run("Hydro.Examples.DividerStatic", 1.0, 1e-2, 1e-8);
    let last = t.len() - 1;
    let get = |n: &str| col(&t, n)[last];
    let [pz, psa, psb, xs] = divider_static(6.5e-4, 6.4e6, 3.2e6);
    assert!(
        close(get("supply.p"), pz, 1e-5, 0.0),
        "pz {} vs {pz}",
        get("supply.p")
    );
    assert!(close(get("divider.psA"), psa, 1e-5, 0.0));
    assert!(close(get("divider.psB"), psb, 1e-5, 0.0));
    assert!(
        close(get("divider.xs"), xs, 1e-4, 1e-9),
        "xs {} vs {xs}",
        get("divider.xs")
    );
    // The dividing error itself.
    let err_sim = (get("divider.Q_A") - get("divider.Q_B")) / 6.5e-4;
    let rho: f64 = 870.0;
    let c = (2.0 / rho).sqrt();
    let w = std::f64::consts::PI * 0.016;
    let qa = 0.65 * (w * (0.5e-3 + xs) + 1e-9) * c * reg_root(psa - 6.4e6, 1e4);
    let qb = 0.65 * (w * (0.5e-3 - xs) + 1e-9) * c * reg_root(psb - 3.2e6, 1e4);
    let err_static = (qa - qb) / 6.5e-4;
    assert!(
        (err_sim - err_static).abs() < 1e-6,
        "{err_sim} vs {err_static}"
    );
    // A closed-form quasi-static estimate, linearised about equal branch
    // flows Q = Q_in/2: the gaps set a common chamber pressure ps and the
    // spool position, the spring and the flow forces set psA - psB, and the
    // nozzles turn that into a flow difference.
    let q: f64 = 6.5e-4 / 2.0;
    let k_g = 0.65 * c;
    let k_d = 0.7 * std::f64::consts::PI / 4.0 * 3.5e-3f64.powi(2) * c;
    let (pa, pb, x0): (f64, f64, f64) = (6.4e6, 3.2e6, 0.5e-3);
    // 2 x0 = Q/(k_g w) (1/sqrt(ps - pA) + 1/sqrt(ps - pB)), monotone in ps.
    let (mut lo, mut hi) = (pa + 1.0, pa + 1e8);
    for _ in 0..200 {
        let ps = 0.5 * (lo + hi);
        let g = q / (k_g * w) * (1.0 / (ps - pa).sqrt() + 1.0 / (ps - pb).sqrt()) - 2.0 * x0;
        if g > 0.0 {
            lo = ps
        } else {
            hi = ps
        }
    }
    let ps = 0.5 * (lo + hi);
    let xs_est = q / (k_g * w * (ps - pa).sqrt()) - x0;
    let f_hd = 0.36 * q * (2.0 * rho).sqrt() * ((ps - pa).sqrt() - (ps - pb).sqrt());
    let s_area = std::f64::consts::PI / 4.0 * 0.016f64.powi(2);
    let dps = (2.0 * 4000.0 * xs_est + f_hd) / s_area;
    let dp_nozzle = (q / k_d).powi(2);
    let err_closed = -dps / (4.0 * dp_nozzle);
    println!("dividing error: simulated {err_sim:e}, closed form {err_closed:e}; xs {xs:e} vs {xs_est:e}");
    assert!(
        (xs - xs_est).abs() < 0.02 * xs.abs(),
        "spool position {xs} vs estimate {xs_est}"
    );
    assert!(
        (err_sim - err_closed).abs() < 0.05 * err_sim.abs(),
        "dividing error {err_sim} vs closed form {err_closed}"
    );
    assert!(
        err_sim.abs() < 0.05,
        "a flow divider divides: error {err_sim}"
    );
}

#[test]
fn fluid_volume_is_conserved_over_fig16() {
    let t = run("Fig16", 5.0, 1e-4, 1e-8);
    let g = |n: &str| col(&t, n);
    let (qp, qrv) = (g("pump.Qp"), g("relief.q"));
    let (pz, psa, psb) = (g("supply.p"), g("divider.psA"), g("divider.psB"));
    let (vsa, vsb) = (g("divider.VsA"), g("divider.VsB"));
    let (pa, pb, xa, xb) = (g("cylA.p"), g("cylB.p"), g("cylA.x"), g("cylB.x"));
    let sc = std::f64::consts::PI / 4.0 * 0.1f64.powi(2);
    let (bz, bab) = (1.2e9, 1.0e9);
    let mut delivered = 0.0;
    let mut stored = 0.0;
    for i in 1..t.len() {
        let dt = t.t[i] - t.t[i - 1];
        let mid = |v: &[f64]| 0.5 * (v[i] + v[i - 1]);
        delivered += dt * (mid(&qp) - mid(&qrv));
        let dp = |v: &[f64]| v[i] - v[i - 1];
        stored += 1.5e-3 / bz * dp(&pz)
            + mid(&vsa) / bz * dp(&psa)
            + mid(&vsb) / bz * dp(&psb)
            + (1e-3 + sc * mid(&xa)) / bab * dp(&pa)
            + (3e-3 + sc * mid(&xb)) / bab * dp(&pb);
    }
    let n = t.len() - 1;
    let swept = sc * ((xa[n] - xa[0]) + (xb[n] - xb[0]));
    let balance = delivered - stored - swept;
    println!("delivered {delivered:e} m3, stored {stored:e}, swept {swept:e}, balance {balance:e}");
    assert!(delivered > 3e-3);
    assert!(
        balance.abs() < 1e-4 * delivered,
        "volume not conserved: {balance:e} of {delivered:e}"
    );
}

/// A model of `text` (with the built-in library), run.
fn run_text(text: &str, model: &str, t_end: f64, dt: f64) -> Trajectory {
    let mut lib = Library::new();
    lib.load(&Library::builtin_dir());
    lib.load_text("rig.hyd", text);
    assert!(
        lib.diagnostics.is_empty(),
        "{}",
        render_all(&lib.diagnostics, &lib.sources, false)
    );
    let m = match InterpretedModel::compile(&lib, model) {
        Ok((m, _)) => m,
        Err(d) => panic!("{}", render_all(&d, &lib.sources, false)),
    };
    let opts = SimulationOptions {
        t0: 0.0,
        t_end,
        output: OutputTimes::Every(dt),
        solver: SolverOptions {
            rtol: Tolerance::Scalar(1e-8),
            atol: Tolerance::Scalar(1e-11),
            ..Default::default()
        },
    };
    hydro::simulate(&m, &opts)
        .map_err(|e| e.0)
        .expect("the rig runs")
}

#[test]
fn the_orifice_takes_a_redeclared_laminar_law_and_its_oil() {
    let rig = r#"
model Rig
  parameter Hydro.Media.Oil cold(rho = 880, nu = 200e-6) "Cold oil";
  Hydro.Blocks.Ramp ramp(height = 1e6, duration = 1);
  Hydro.Sources.PressureSource source;
  Hydro.Sources.Tank tank;
  Hydro.Valves.Orifice laminar(A = 2e-6, oil = cold,
    redeclare block Characteristic = Hydro.Valves.Characteristics.Laminar(delta = 0.25));
  Hydro.Valves.Orifice turbulent(A = 2e-6, oil = cold);
equation
  connect(ramp.y, source.p_in);
  connect(source.port, laminar.port_a);
  connect(laminar.port_b, tank.port);
  connect(source.port, turbulent.port_a);
  connect(turbulent.port_b, tank.port);
end Rig;
"#;
    let t = run_text(rig, "Rig", 1.0, 0.05);
    let a = 2e-6f64;
    let d_h = (4.0 * a / std::f64::consts::PI).sqrt();
    let (dp, ql, qt) = (
        col(&t, "laminar.dp"),
        col(&t, "laminar.q"),
        col(&t, "turbulent.q"),
    );
    for i in 0..t.len() {
        let laminar = 0.25 * a * d_h * dp[i] / (880.0 * 200e-6);
        assert!(
            close(ql[i], laminar, 1e-12, 1e-18),
            "laminar at {}: {} vs {laminar}",
            dp[i],
            ql[i]
        );
        // the default law, with the record's density
        let turbulent = 0.7 * a * (2.0f64 / 880.0).sqrt() * reg_root(dp[i], 1e4);
        assert!(
            close(qt[i], turbulent, 1e-12, 1e-18),
            "turbulent: {} vs {turbulent}",
            qt[i]
        );
    }
    assert!(
        dp.last().is_some_and(|&p| p > 9.9e5),
        "the ramp reached 1 MPa"
    );
}

#[test]
fn the_tandem_centre_passes_the_supply_to_tank_and_the_closed_one_does_not() {
    let rig = r#"
model Rig
  parameter Hydro.Types.SpoolCentre centre = Hydro.Types.SpoolCentre.tandem;
  Hydro.Blocks.Constant p(k = 1e6);
  Hydro.Blocks.Constant spool(k = 0);
  Hydro.Sources.PressureSource supply;
  Hydro.Sources.Tank tank;
  Hydro.Valves.DirectionalValve43 valve(centre = centre, x_c = 1e-3, w = 2e-2);
equation
  connect(p.y, supply.p_in);
  connect(spool.y, valve.x);
  connect(supply.port, valve.port_P);
  connect(valve.port_T, tank.port);
end Rig;
"#;
    let t = run_text(rig, "Rig", 0.1, 0.05);
    // the centre edge: A_PT = w*x_c + A_leak at x = 0, the orifice law at 1 MPa
    let a_pt = 2e-2 * 1e-3 + 1e-12;
    let q = 0.65 * a_pt * (2.0f64 / 870.0).sqrt() * reg_root(1e6, 1e4);
    let qp = col(&t, "valve.port_P.q");
    assert!(close(qp[0], q, 1e-6, 0.0), "tandem: {} vs {q}", qp[0]);
    // the closed centre: leakage only, a million times less
    let closed = rig.replace(
        "SpoolCentre centre = Hydro.Types.SpoolCentre.tandem",
        "SpoolCentre centre = Hydro.Types.SpoolCentre.closed",
    );
    let t = run_text(&closed, "Rig", 0.1, 0.05);
    let qp = col(&t, "valve.port_P.q");
    assert!(qp[0].abs() < q * 1e-6, "closed: {}", qp[0]);
}

#[test]
fn continuous_blocks_follow_their_closed_forms() {
    let rig = r#"
model Blocks
  Hydro.Blocks.Step step(height = 2, startTime = 0.5);
  Hydro.Blocks.Ramp ramp(height = 4, duration = 2);
  Hydro.Blocks.Continuous.FirstOrder lag(k = 3, T = 0.2);
  Hydro.Blocks.Continuous.PI pi(k = 1.5, T = 0.4);
  Hydro.Blocks.Continuous.Gain gain(k = -2);
  Hydro.Blocks.Continuous.Add add(k1 = 1, k2 = 0.5);
  Hydro.Blocks.Continuous.Feedback fb;
  Hydro.Blocks.Continuous.Limiter lim(uMax = 1.5, uMin = -0.5);
equation
  connect(step.y, lag.u);
  connect(step.y, pi.u);
  connect(ramp.y, gain.u);
  connect(step.y, add.u1);
  connect(ramp.y, add.u2);
  connect(ramp.y, fb.u1);
  connect(step.y, fb.u2);
  connect(fb.y, lim.u);
end Blocks;
"#;
    let t = run_text(rig, "Blocks", 2.0, 0.01);
    let (lag, pi, gain, add, fb, lim) = (
        col(&t, "lag.y"),
        col(&t, "pi.y"),
        col(&t, "gain.y"),
        col(&t, "add.y"),
        col(&t, "fb.y"),
        col(&t, "lim.y"),
    );
    for (k, &s) in t.t.iter().enumerate() {
        // (the row at the step's instant holds the values before it)
        if (s - 0.5).abs() < 1e-9 {
            continue;
        }
        let u = if s >= 0.5 { 2.0 } else { 0.0 };
        let r = 2.0 * s;
        let after = (s - 0.5).max(0.0);
        // T y' + y = k u from 0: k h (1 - exp(-t/T)) after the step
        let want = if s >= 0.5 {
            3.0 * 2.0 * (1.0 - (-after / 0.2).exp())
        } else {
            0.0
        };
        assert!(
            close(lag[k], want, 1e-6, 1e-7),
            "lag at {s}: {} against {want}",
            lag[k]
        );
        // k (u + x), T x' = u: k h (1 + t/T) after the step
        let want = if s >= 0.5 {
            1.5 * 2.0 * (1.0 + after / 0.4)
        } else {
            0.0
        };
        assert!(
            close(pi[k], want, 1e-6, 1e-7),
            "PI at {s}: {} against {want}",
            pi[k]
        );
        assert!(close(gain[k], -2.0 * r, 1e-12, 1e-12));
        assert!(close(add[k], u + 0.5 * r, 1e-12, 1e-12));
        assert!(close(fb[k], r - u, 1e-12, 1e-12));
        assert!(
            close(lim[k], (r - u).clamp(-0.5, 1.5), 1e-12, 1e-12),
            "limiter at {s}"
        );
    }
}

#[test]
fn proportional_valve_spool_is_second_order_and_its_edges_meter_the_flow() {
    let rig = r#"
model Rig
  Hydro.Blocks.Step command(height = 0.5, startTime = 0.01);
  Hydro.Valves.ProportionalValve valve(x_max = 1e-3, omega = 2 * Hydro.Constants.pi * 50, zeta = 0.3, w = 1e-2);
  Hydro.Blocks.Constant pP(k = 10e6);
  Hydro.Blocks.Constant pA(k = 4e6);
  Hydro.Blocks.Constant pB(k = 1e6);
  Hydro.Sources.PressureSource P;
  Hydro.Sources.PressureSource A;
  Hydro.Sources.PressureSource B;
  Hydro.Sources.Tank tank;
equation
  connect(pP.y, P.p_in);
  connect(pA.y, A.p_in);
  connect(pB.y, B.p_in);
  connect(command.y, valve.command);
  connect(P.port, valve.port_P);
  connect(A.port, valve.port_A);
  connect(B.port, valve.port_B);
  connect(tank.port, valve.port_T);
end Rig;
"#;
    let t = run_text(rig, "Rig", 0.2, 1e-4);
    let (x, q_a, q_b) = (
        col(&t, "valve.x"),
        col(&t, "valve.port_A.q"),
        col(&t, "valve.port_B.q"),
    );
    // the step response of the underdamped second-order spool to 0.5 mm
    let (w, z, xc) = (2.0 * std::f64::consts::PI * 50.0, 0.3f64, 0.5e-3);
    let wd = w * (1.0 - z * z).sqrt();
    let rho = 870.0;
    let reg = |dp: f64| dp / (dp * dp + 1e4 * 1e4).powf(0.25);
    for (k, &s) in t.t.iter().enumerate() {
        let tau = (s - 0.01).max(0.0);
        let want =
            xc * (1.0 - (-z * w * tau).exp() * ((wd * tau).cos() + z * w / wd * (wd * tau).sin()));
        assert!(
            close(x[k], want, 1e-5, 1e-10),
            "x at {s}: {} against {want}",
            x[k]
        );
        // the edges P-A and B-T open by the spool (within its stroke),
        // the others leak
        let xs = x[k].clamp(-1e-3, 1e-3);
        let open = 1e-2 * xs.max(0.0) + 1e-12;
        let shut = 1e-2 * (-xs).max(0.0) + 1e-12;
        let q_pa = 0.65 * open * (2.0f64 / rho).sqrt() * reg(6e6);
        let q_at = 0.65 * shut * (2.0f64 / rho).sqrt() * reg(4e6);
        let q_bt = 0.65 * open * (2.0f64 / rho).sqrt() * reg(1e6);
        let q_pb = 0.65 * shut * (2.0f64 / rho).sqrt() * reg(9e6);
        // into the valve at A: A-T less P-A; at B: B-T less P-B
        assert!(close(q_a[k], q_at - q_pa, 1e-9, 1e-15), "q_A at {s}");
        assert!(close(q_b[k], q_bt - q_pb, 1e-9, 1e-15), "q_B at {s}");
    }
    // the overshoot of zeta = 0.3: exp(-pi zeta / sqrt(1 - zeta^2)) = 37 %
    let peak = x.iter().copied().fold(0.0, f64::max);
    let over = (-std::f64::consts::PI * z / (1.0 - z * z).sqrt()).exp();
    assert!(close(peak, xc * (1.0 + over), 1e-4, 0.0), "peak {peak}");
}

#[test]
fn a_position_loop_follows_its_ramp_with_the_error_of_its_gain() {
    let t = run("Hydro.Examples.PositionControl", 5.0, 0.01, 1e-6);
    let (r, x, xs) = (
        col(&t, "reference.y"),
        col(&t, "cyl.x"),
        col(&t, "valve.x_s"),
    );
    let v_ref = 0.2 / 3.0;
    let k = t.t.iter().position(|&s| s >= 3.0).expect("t = 3 s");
    // in the ramp the piston moves at the ramp's speed: its flow Sc v
    // through the valve needs the opening x_s, which the gain Kp makes
    // from the error e = x_s / (Kp x_max)
    let sc = std::f64::consts::PI / 4.0 * 0.1f64.powi(2);
    let v = (x[k + 10] - x[k - 10]) / (t.t[k + 10] - t.t[k - 10]);
    assert!(close(v, v_ref, 2e-3, 0.0), "v = {v}, the ramp {v_ref}");
    let e = r[k] - x[k];
    assert!(close(e, xs[k] / (20.0 * 1e-3), 1e-3, 0.0), "e = {e}");
    // and the opening meters Sc v at the pressures of the moment
    let (pp, pa) = (col(&t, "supply.p")[k], col(&t, "cyl.p")[k]);
    let q = 0.65 * 2e-2 * xs[k] * (2.0f64 / 870.0).sqrt() * reg_root(pp - pa, 1e4);
    assert!(close(q, sc * v, 3e-3, 0.0), "Q_PA = {q}, Sc v = {}", sc * v);
    // after the ramp it settles on the target, the closed centre holding
    // the load
    let last = *x.last().expect("rows");
    assert!((last - 0.2).abs() < 2e-4, "x = {last}");
}

#[test]
fn discrete_and_logical_blocks_on_known_signals() {
    let t = run("Hydro.Examples.DiscreteBlocks", 4.0, 1e-3, 1e-8);
    let tau = std::f64::consts::TAU;
    let (hold, y, x) = (col(&t, "hold.y"), col(&t, "pi.y"), col(&t, "pi.x"));
    let (hyst, above, below) = (
        col(&t, "hysteresis.y"),
        col(&t, "above.y"),
        col(&t, "below.y"),
    );
    let a = 0.8f64.asin() / tau;
    for (i, &ti) in t.t.iter().enumerate() {
        // the sample held: rows at a sample instant show the value before it
        let r = ti / 0.1;
        let k = if (r - r.round()).abs() < 1e-9 {
            (r.round() - 1.0).max(0.0)
        } else {
            r.floor()
        };
        assert!(
            close(hold[i], (tau * 0.1 * k).sin(), 1e-12, 1e-12),
            "hold at {ti}: {} against sample {k}",
            hold[i]
        );
        // the PI: x grows by 0.1 per sample up to 1, where the output
        // reaches its limit 2, and stays; at t = 2 the error is -1 and the
        // output leaves the limit at once
        if ti > 1.0 + 1e-9 && ti <= 2.0 {
            assert!(close(x[i], 1.0, 1e-12, 1e-12), "x at {ti}: {}", x[i]);
            assert!(close(y[i], 2.0, 1e-12, 1e-12), "y at {ti}: {}", y[i]);
        }
        if ti > 2.0 + 1e-9 && ti < 2.1 - 1e-9 {
            assert!(close(y[i], -0.1, 1e-12, 1e-12), "y at {ti}: {}", y[i]);
        }
        assert!(
            y[i].abs() <= 2.0 + 1e-12 && x[i].abs() <= 1.0 + 1e-9,
            "windup at {ti}"
        );
        // away from the switching instants (a row there shows the value
        // before the event)
        let frac = ti.fract();
        let near = |s: f64| (frac - s).abs() < 2e-3;
        if !(near(1.0 / 12.0) || near(7.0 / 12.0)) {
            let on = frac > 1.0 / 12.0 && frac < 7.0 / 12.0;
            assert_eq!(hyst[i] != 0.0, on, "hysteresis at {ti}");
        }
        if !(near(a) || near(0.5 - a) || near(0.5 + a) || near(1.0 - a)) {
            assert_eq!(above[i] != 0.0, frac > a && frac < 0.5 - a, "above at {ti}");
            assert_eq!(
                below[i] != 0.0,
                frac > 0.5 + a && frac < 1.0 - a,
                "below at {ti}"
            );
        }
    }
}
