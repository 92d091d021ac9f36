//! A hand-written, independent implementation of the shared spec's lifting
//! system (`docs/reference/lifting-system.md`: pump, supply line, relief
//! valve, flow divider, two cylinders with end stops), implementing
//! [`hydro::Model`] with an analytic Jacobian and the spec's event
//! semantics: every relation (`time >= t_on`, the comparisons inside each
//! `max` and `if`) is a zero-crossing function whose branch is frozen in the
//! mode vector between events.
//!
//! Parameter names and defaults are those of the spec's table (Figure 16
//! case); [`LiftingSystem::fig17`] applies the Figure 17 overrides.

use hydro::Model;

pub(crate) const G: f64 = 9.81;

/// Names of the parameters, in index order (the spec's table).
pub const PARAMETER_NAMES: [&str; 36] = [
    "rho",
    "dp_tr",
    "p_T",
    "omega",
    "q_max",
    "Cvmu",
    "Cvrho",
    "eps_on",
    "t_on",
    "Vz",
    "Bz",
    "p_cr",
    "G_rv",
    "mu_d",
    "d_d",
    "Vs0",
    "d_s",
    "m_s",
    "f_s",
    "c_s",
    "mu_g",
    "x0",
    "S_leak",
    "B_AB",
    "V_A0",
    "V_B0",
    "D",
    "d_rod",
    "alpha",
    "L",
    "k_e",
    "d_e",
    "F_A",
    "F_B",
    "F_ext_amp",
    "F_ext_f",
];

/// Defaults of the parameters (Figure 16).
pub const FIG16_DEFAULTS: [f64; 36] = [
    870.0,
    1.0e4,
    0.0,
    2.0 * std::f64::consts::PI * 1450.0 / 60.0,
    28e-6,
    2.3e-7,
    6.8e-4,
    1.0,
    0.05,
    1.5e-3,
    1.2e9,
    25e6,
    6.8e-10,
    0.7,
    3.5e-3,
    5e-6,
    16e-3,
    0.06,
    30.0,
    4000.0,
    0.65,
    0.5e-3,
    1e-9,
    1.0e9,
    1e-3,
    3e-3,
    0.1,
    0.056,
    2000.0,
    0.5,
    1e8,
    1e6,
    50e3,
    25e3,
    0.0,
    3.0,
];

/// Names of the states, in index order.
pub const STATE_NAMES: [&str; 11] = [
    "supply.p",
    "divider.psA",
    "divider.psB",
    "divider.xs",
    "divider.vs",
    "cylA.p",
    "cylA.x",
    "cylA.v",
    "cylB.p",
    "cylB.x",
    "cylB.v",
];

const OUTPUT_NAMES: [&str; 15] = [
    "supply.p",
    "divider.psA",
    "divider.psB",
    "divider.xs",
    "divider.vs",
    "cylA.p",
    "cylA.x",
    "cylA.v",
    "cylB.p",
    "cylB.x",
    "cylB.v",
    "pump.Q",
    "reliefValve.Q",
    "divider.QA",
    "divider.QB",
];

const RELATION_NAMES: [&str; 12] = [
    "time >= t_on",
    "supply.p - p_cr > 0",
    "x0 + divider.xs > 0",
    "x0 - divider.xs > 0",
    "cylA.x < 0",
    "-k_e*cylA.x - d_e*cylA.v > 0",
    "cylA.x > L",
    "k_e*(cylA.x - L) + d_e*cylA.v > 0",
    "cylB.x < 0",
    "-k_e*cylB.x - d_e*cylB.v > 0",
    "cylB.x > L",
    "k_e*(cylB.x - L) + d_e*cylB.v > 0",
];

// state indices
const PZ: usize = 0;
const PSA: usize = 1;
const PSB: usize = 2;
const XS: usize = 3;
const VS: usize = 4;
const PA: usize = 5;
const XA: usize = 6;
const VA: usize = 7;
const PB: usize = 8;
const XB: usize = 9;
const VB: usize = 10;

/// The lifting system with its parameters.
#[derive(Debug, Clone)]
pub struct LiftingSystem {
    p: [f64; 36],
}

impl Default for LiftingSystem {
    fn default() -> Self {
        Self::fig16()
    }
}

/// `regRoot(x, δ) = x / (x² + δ²)^(1/4)` and its derivative.
#[inline]
pub(crate) fn reg_root(x: f64, d: f64) -> (f64, f64) {
    let s = x * x + d * d;
    // s^(-1/4) by two square roots: the same value to an ulp, and several
    // times cheaper than `powf` (which was a fifth of a simulation's cost)
    let q = 1.0 / s.sqrt().sqrt();
    (x * q, (0.5 * x * x + d * d) * q / s)
}

/// All intermediate quantities of one evaluation.
pub(crate) struct Flows {
    pub(crate) qp: f64,
    pub(crate) q_rv: f64,
    q_da: f64,
    q_db: f64,
    q_a: f64,
    q_b: f64,
}

impl LiftingSystem {
    /// The Figure 16 case (the defaults).
    pub fn fig16() -> Self {
        Self { p: FIG16_DEFAULTS }
    }

    /// The Figure 17 case: `F_B = 50e3`, `V_B0 = 1.2e-3`, `F_ext_amp = 10e3`.
    pub fn fig17() -> Self {
        let mut s = Self::fig16();
        s.set("F_B", 50e3);
        s.set("V_B0", 1.2e-3);
        s.set("F_ext_amp", 10e3);
        s
    }

    /// Set a parameter by name (panics on an unknown name: test code).
    pub fn set(&mut self, name: &str, v: f64) {
        match PARAMETER_NAMES.iter().position(|n| *n == name) {
            Some(i) => self.p[i] = v,
            None => panic!("no parameter {name}"),
        }
    }

    /// A parameter by name.
    pub fn get(&self, name: &str) -> f64 {
        match PARAMETER_NAMES.iter().position(|n| *n == name) {
            Some(i) => self.p[i],
            None => panic!("no parameter {name}"),
        }
    }

    #[inline]
    pub(crate) fn par(&self) -> P {
        let p = &self.p;
        P {
            rho: p[0],
            dp_tr: p[1],
            p_t: p[2],
            omega: p[3],
            q_max: p[4],
            cvmu: p[5],
            cvrho: p[6],
            eps_on: p[7],
            t_on: p[8],
            vz: p[9],
            bz: p[10],
            p_cr: p[11],
            g_rv: p[12],
            mu_d: p[13],
            d_d: p[14],
            vs0: p[15],
            d_s: p[16],
            m_s: p[17],
            f_s: p[18],
            c_s: p[19],
            mu_g: p[20],
            x0: p[21],
            s_leak: p[22],
            b_ab: p[23],
            v_a0: p[24],
            v_b0: p[25],
            d: p[26],
            d_rod: p[27],
            alpha: p[28],
            l: p[29],
            k_e: p[30],
            d_e: p[31],
            f_a: p[32],
            f_b: p[33],
            f_ext_amp: p[34],
            f_ext_f: p[35],
        }
    }

    pub(crate) fn flows(&self, x: &[f64], m: &[bool]) -> Flows {
        let p = self.par();
        let sq = (2.0 / p.rho).sqrt();
        let dp = x[PZ] - p.p_t;
        let eps = if m[0] { p.eps_on } else { 0.0 };
        let (rr_p, _) = reg_root(dp, p.dp_tr);
        let eta = 1.0 - p.cvmu * dp / p.omega - p.cvrho * rr_p / p.omega;
        let qp = eps * p.q_max * p.omega / (2.0 * std::f64::consts::PI) * eta;
        let q_rv = if m[1] { p.g_rv * (x[PZ] - p.p_cr) } else { 0.0 };
        let sd = std::f64::consts::PI / 4.0 * p.d_d * p.d_d;
        let q_da = p.mu_d * sd * sq * reg_root(x[PZ] - x[PSA], p.dp_tr).0;
        let q_db = p.mu_d * sd * sq * reg_root(x[PZ] - x[PSB], p.dp_tr).0;
        let w = std::f64::consts::PI * p.d_s;
        let s_a = w * if m[2] { p.x0 + x[XS] } else { 0.0 } + p.s_leak;
        let s_b = w * if m[3] { p.x0 - x[XS] } else { 0.0 } + p.s_leak;
        let q_a = p.mu_g * s_a * sq * reg_root(x[PSA] - x[PA], p.dp_tr).0;
        let q_b = p.mu_g * s_b * sq * reg_root(x[PSB] - x[PB], p.dp_tr).0;
        Flows {
            qp,
            q_rv,
            q_da,
            q_db,
            q_a,
            q_b,
        }
    }
}

/// The parameters by name.
pub(crate) struct P {
    pub(crate) rho: f64,
    pub(crate) dp_tr: f64,
    pub(crate) p_t: f64,
    pub(crate) omega: f64,
    pub(crate) q_max: f64,
    pub(crate) cvmu: f64,
    pub(crate) cvrho: f64,
    pub(crate) eps_on: f64,
    pub(crate) t_on: f64,
    pub(crate) vz: f64,
    pub(crate) bz: f64,
    pub(crate) p_cr: f64,
    pub(crate) g_rv: f64,
    pub(crate) mu_d: f64,
    pub(crate) d_d: f64,
    pub(crate) vs0: f64,
    pub(crate) d_s: f64,
    pub(crate) m_s: f64,
    pub(crate) f_s: f64,
    pub(crate) c_s: f64,
    pub(crate) mu_g: f64,
    pub(crate) x0: f64,
    pub(crate) s_leak: f64,
    pub(crate) b_ab: f64,
    pub(crate) v_a0: f64,
    pub(crate) v_b0: f64,
    pub(crate) d: f64,
    pub(crate) d_rod: f64,
    pub(crate) alpha: f64,
    pub(crate) l: f64,
    pub(crate) k_e: f64,
    pub(crate) d_e: f64,
    pub(crate) f_a: f64,
    pub(crate) f_b: f64,
    pub(crate) f_ext_amp: f64,
    pub(crate) f_ext_f: f64,
}

/// End-stop force and its partial derivatives (∂/∂x, ∂/∂v) with frozen
/// modes `[x<0, -k x - d v > 0, x>L, k (x-L) + d v > 0]`.
#[inline]
pub(crate) fn stop_force(p: &P, x: f64, v: f64, m: &[bool]) -> (f64, f64, f64) {
    let mut f = 0.0;
    let mut fx = 0.0;
    let mut fv = 0.0;
    if m[0] && m[1] {
        f += -p.k_e * x - p.d_e * v;
        fx -= p.k_e;
        fv -= p.d_e;
    }
    if m[2] && m[3] {
        f -= p.k_e * (x - p.l) + p.d_e * v;
        fx -= p.k_e;
        fv -= p.d_e;
    }
    (f, fx, fv)
}

impl Model for LiftingSystem {
    fn n_states(&self) -> usize {
        11
    }
    fn n_zero_crossings(&self) -> usize {
        12
    }
    fn n_outputs(&self) -> usize {
        OUTPUT_NAMES.len()
    }
    fn state_name(&self, i: usize) -> &str {
        STATE_NAMES[i]
    }
    fn output_name(&self, i: usize) -> &str {
        OUTPUT_NAMES[i]
    }
    fn relation_name(&self, i: usize) -> &str {
        RELATION_NAMES[i]
    }
    fn n_parameters(&self) -> usize {
        36
    }
    fn parameter_name(&self, i: usize) -> &str {
        PARAMETER_NAMES[i]
    }
    fn parameter(&self, i: usize) -> f64 {
        self.p[i]
    }
    fn set_parameter(&mut self, i: usize, v: f64) {
        self.p[i] = v;
    }

    fn start(&self, x: &mut [f64], _z: &mut [f64]) {
        let p = self.par();
        x.fill(0.0);
        x[PZ] = p.p_t;
        x[PSA] = p.p_t;
        x[PSB] = p.p_t;
        x[PA] = p.p_t;
        x[PB] = p.p_t;
        x[XA] = -(p.f_a / G) * G / p.k_e;
        x[XB] = -(p.f_b / G) * G / p.k_e;
    }

    fn eval(&self, t: f64, x: &[f64], _z: &[f64], m: &[bool], f: &mut [f64], _g: &mut [f64]) {
        let p = self.par();
        let fl = self.flows(x, m);
        let s = std::f64::consts::PI / 4.0 * p.d_s * p.d_s;
        let sc = std::f64::consts::PI / 4.0 * p.d * p.d;
        let sct = sc - std::f64::consts::PI / 4.0 * p.d_rod * p.d_rod;
        let k2 = 0.36 * (2.0 * p.rho).sqrt();
        let f_hda = k2 * fl.q_a * reg_root(x[PSA] - x[PA], p.dp_tr).0;
        let f_hdb = k2 * fl.q_b * reg_root(x[PSB] - x[PB], p.dp_tr).0;
        let m_a = p.f_a / G;
        let m_b = p.f_b / G;
        let f_ext = p.f_ext_amp * (2.0 * std::f64::consts::PI * p.f_ext_f * t).sin();
        let (fs_a, _, _) = stop_force(&p, x[XA], x[VA], &m[4..8]);
        let (fs_b, _, _) = stop_force(&p, x[XB], x[VB], &m[8..12]);
        f[PZ] = p.bz / p.vz * (fl.qp - fl.q_rv - fl.q_da - fl.q_db);
        f[PSA] = p.bz / (p.vs0 + s * x[XS]) * (fl.q_da - fl.q_a - s * x[VS]);
        f[PSB] = p.bz / (p.vs0 - s * x[XS]) * (fl.q_db - fl.q_b + s * x[VS]);
        f[XS] = x[VS];
        f[VS] =
            (s * (x[PSA] - x[PSB]) - 2.0 * p.c_s * x[XS] - p.f_s * x[VS] - f_hda + f_hdb) / p.m_s;
        f[PA] = p.b_ab / (p.v_a0 + sc * x[XA]) * (fl.q_a - sc * x[VA]);
        f[XA] = x[VA];
        f[VA] = (x[PA] * sc - p.p_t * sct - p.alpha * x[VA] - m_a * G - f_ext + fs_a) / m_a;
        f[PB] = p.b_ab / (p.v_b0 + sc * x[XB]) * (fl.q_b - sc * x[VB]);
        f[XB] = x[VB];
        f[VB] = (x[PB] * sc - p.p_t * sct - p.alpha * x[VB] - m_b * G + fs_b) / m_b;
    }

    fn jacobian_dense(&self, _t: f64, x: &[f64], _z: &[f64], m: &[bool], j: &mut [f64]) -> bool {
        let p = self.par();
        let n = 11;
        let mut set = |r: usize, c: usize, v: f64| j[r + n * c] += v;
        let sq = (2.0 / p.rho).sqrt();
        let pi = std::f64::consts::PI;
        let s = pi / 4.0 * p.d_s * p.d_s;
        let sc = pi / 4.0 * p.d * p.d;
        let sd = pi / 4.0 * p.d_d * p.d_d;
        let w = pi * p.d_s;
        let fl = self.flows(x, m);
        // pump
        let dp = x[PZ] - p.p_t;
        let eps = if m[0] { p.eps_on } else { 0.0 };
        let (_, drr_p) = reg_root(dp, p.dp_tr);
        let dqp =
            eps * p.q_max * p.omega / (2.0 * pi) * (-p.cvmu / p.omega - p.cvrho * drr_p / p.omega);
        let dqrv = if m[1] { p.g_rv } else { 0.0 };
        let (_, dra) = reg_root(x[PZ] - x[PSA], p.dp_tr);
        let (_, drb) = reg_root(x[PZ] - x[PSB], p.dp_tr);
        let dqda = p.mu_d * sd * sq * dra; // d/dpz, and minus for d/dpsA
        let dqdb = p.mu_d * sd * sq * drb;
        // gaps
        let s_a = w * if m[2] { p.x0 + x[XS] } else { 0.0 } + p.s_leak;
        let s_b = w * if m[3] { p.x0 - x[XS] } else { 0.0 } + p.s_leak;
        let ds_a = if m[2] { w } else { 0.0 };
        let ds_b = if m[3] { -w } else { 0.0 };
        let (rga, drga) = reg_root(x[PSA] - x[PA], p.dp_tr);
        let (rgb, drgb) = reg_root(x[PSB] - x[PB], p.dp_tr);
        let qa_d = p.mu_g * s_a * sq * drga; // dQ_A/dpsA (= -dQ_A/dpA)
        let qa_x = p.mu_g * ds_a * sq * rga; // dQ_A/dxs
        let qb_d = p.mu_g * s_b * sq * drgb;
        let qb_x = p.mu_g * ds_b * sq * rgb;
        // flow forces F = k2 Q rr
        let k2 = 0.36 * (2.0 * p.rho).sqrt();
        let fa_d = k2 * (qa_d * rga + fl.q_a * drga);
        let fa_x = k2 * qa_x * rga;
        let fb_d = k2 * (qb_d * rgb + fl.q_b * drgb);
        let fb_x = k2 * qb_x * rgb;

        // supply
        let cz = p.bz / p.vz;
        set(PZ, PZ, cz * (dqp - dqrv - dqda - dqdb));
        set(PZ, PSA, cz * dqda);
        set(PZ, PSB, cz * dqdb);
        // chamber A
        let va = p.vs0 + s * x[XS];
        let ra = fl.q_da - fl.q_a - s * x[VS];
        set(PSA, PZ, p.bz / va * dqda);
        set(PSA, PSA, p.bz / va * (-dqda - qa_d));
        set(PSA, PA, p.bz / va * qa_d);
        set(PSA, XS, p.bz / va * (-qa_x) - p.bz * s / (va * va) * ra);
        set(PSA, VS, -p.bz / va * s);
        // chamber B
        let vb = p.vs0 - s * x[XS];
        let rb = fl.q_db - fl.q_b + s * x[VS];
        set(PSB, PZ, p.bz / vb * dqdb);
        set(PSB, PSB, p.bz / vb * (-dqdb - qb_d));
        set(PSB, PB, p.bz / vb * qb_d);
        set(PSB, XS, p.bz / vb * (-qb_x) + p.bz * s / (vb * vb) * rb);
        set(PSB, VS, p.bz / vb * s);
        // spool
        set(XS, VS, 1.0);
        let ims = 1.0 / p.m_s;
        set(VS, PSA, ims * (s - fa_d));
        set(VS, PA, ims * fa_d);
        set(VS, PSB, ims * (-s + fb_d));
        set(VS, PB, -ims * fb_d);
        set(VS, XS, ims * (-2.0 * p.c_s - fa_x + fb_x));
        set(VS, VS, -ims * p.f_s);
        // cylinder A
        let vla = p.v_a0 + sc * x[XA];
        let rla = fl.q_a - sc * x[VA];
        set(PA, PSA, p.b_ab / vla * qa_d);
        set(PA, PA, -p.b_ab / vla * qa_d);
        set(PA, XS, p.b_ab / vla * qa_x);
        set(PA, XA, -p.b_ab * sc / (vla * vla) * rla);
        set(PA, VA, -p.b_ab / vla * sc);
        set(XA, VA, 1.0);
        let m_a = p.f_a / G;
        let (_, fxa, fva) = stop_force(&p, x[XA], x[VA], &m[4..8]);
        set(VA, PA, sc / m_a);
        set(VA, XA, fxa / m_a);
        set(VA, VA, (-p.alpha + fva) / m_a);
        // cylinder B
        let vlb = p.v_b0 + sc * x[XB];
        let rlb = fl.q_b - sc * x[VB];
        set(PB, PSB, p.b_ab / vlb * qb_d);
        set(PB, PB, -p.b_ab / vlb * qb_d);
        set(PB, XS, p.b_ab / vlb * qb_x);
        set(PB, XB, -p.b_ab * sc / (vlb * vlb) * rlb);
        set(PB, VB, -p.b_ab / vlb * sc);
        set(XB, VB, 1.0);
        let m_b = p.f_b / G;
        let (_, fxb, fvb) = stop_force(&p, x[XB], x[VB], &m[8..12]);
        set(VB, PB, sc / m_b);
        set(VB, XB, fxb / m_b);
        set(VB, VB, (-p.alpha + fvb) / m_b);
        true
    }

    fn zero_crossings(&self, t: f64, x: &[f64], _z: &[f64], _m: &[bool], zc: &mut [f64]) {
        let p = self.par();
        zc[0] = t - p.t_on;
        zc[1] = x[PZ] - p.p_cr;
        zc[2] = p.x0 + x[XS];
        zc[3] = p.x0 - x[XS];
        for (k, (xi, vi)) in [(XA, VA), (XB, VB)].into_iter().enumerate() {
            let o = 4 + 4 * k;
            zc[o] = -x[xi];
            zc[o + 1] = -p.k_e * x[xi] - p.d_e * x[vi];
            zc[o + 2] = x[xi] - p.l;
            zc[o + 3] = p.k_e * (x[xi] - p.l) + p.d_e * x[vi];
        }
    }

    fn initial_modes(&self, t: f64, x: &[f64], _z: &[f64], m: &mut [bool]) {
        let p = self.par();
        m[0] = t >= p.t_on;
        m[1] = x[PZ] - p.p_cr > 0.0;
        m[2] = p.x0 + x[XS] > 0.0;
        m[3] = p.x0 - x[XS] > 0.0;
        for (k, (xi, vi)) in [(XA, VA), (XB, VB)].into_iter().enumerate() {
            let o = 4 + 4 * k;
            m[o] = x[xi] < 0.0;
            m[o + 1] = -p.k_e * x[xi] - p.d_e * x[vi] > 0.0;
            m[o + 2] = x[xi] > p.l;
            m[o + 3] = p.k_e * (x[xi] - p.l) + p.d_e * x[vi] > 0.0;
        }
    }

    fn is_time_relation(&self, i: usize) -> bool {
        i == 0
    }

    fn next_time_event(&self, t: f64) -> f64 {
        let t_on = self.par().t_on;
        if t < t_on {
            t_on
        } else {
            f64::INFINITY
        }
    }

    fn time_event_modes(&self, t: f64, m: &mut [bool]) {
        m[0] = t >= self.par().t_on;
    }

    fn outputs(&self, _t: f64, x: &[f64], _z: &[f64], m: &[bool], y: &mut [f64]) {
        y[..11].copy_from_slice(x);
        let fl = self.flows(x, m);
        y[11] = fl.qp;
        y[12] = fl.q_rv;
        y[13] = fl.q_a;
        y[14] = fl.q_b;
    }
}

/// The lifting system with the two cylinders under one rigid beam
/// (`Fig16Rigid` of `models/lifting_system.hyd`), written by hand in the
/// reduced coordinates: the beam's heave `z` (of its centre of mass) and
/// pitch `θ` are the states, the rods follow them, `x_A = z − r_a sin θ`,
/// `x_B = z + r_b sin θ` (`r_a = a + c`, `r_b = a − c`), and the two
/// accelerations come from the 2×2 mass matrix of beam and rods. The loads
/// of the spec become the beam's weight, placed (`c = a (f_B − f_A) /
/// (f_A + f_B)`, `f = F − m_rod g`) so that the static forces on the
/// cylinders are `F_A` and `F_B`; the beam's inertia is that of the two
/// loads at the rods, `J = (f_A r_a² + f_B r_b²)/g`. The rest is
/// [`LiftingSystem`]'s, evaluated at the rods' positions and velocities.
#[derive(Debug, Clone)]
pub struct RigidLiftingSystem {
    /// the spec's parameters (F_A and F_B are the static forces)
    pub spec: LiftingSystem,
    /// mass of each piston and rod
    pub m_rod: f64,
    /// half the distance between the cylinders
    pub a: f64,
}

/// Names of the states of [`RigidLiftingSystem`].
pub const RIGID_STATE_NAMES: [&str; 11] = [
    "supply.p",
    "divider.psA",
    "divider.psB",
    "divider.xs",
    "divider.vs",
    "cylA.p",
    "cylB.p",
    "beam.z",
    "beam.v",
    "beam.theta",
    "beam.w",
];

/// The outputs of [`RigidLiftingSystem`] after its states: the rods.
const RIGID_ROD_NAMES: [&str; 4] = ["cylA.x", "cylA.v", "cylB.x", "cylB.v"];

impl Default for RigidLiftingSystem {
    fn default() -> Self {
        Self {
            spec: LiftingSystem::fig16(),
            m_rod: 20.0,
            a: 1.0,
        }
    }
}

/// The beam's geometry and inertia: (m, r_a, r_b, J).
struct Beam {
    m: f64,
    ra: f64,
    rb: f64,
    j: f64,
}

impl RigidLiftingSystem {
    fn beam(&self) -> Beam {
        let p = self.spec.par();
        let (fa, fb) = (p.f_a - self.m_rod * G, p.f_b - self.m_rod * G);
        let c = self.a * (fb - fa) / (fa + fb);
        let (ra, rb) = (self.a + c, self.a - c);
        Beam {
            m: (fa + fb) / G,
            ra,
            rb,
            j: (fa * ra * ra + fb * rb * rb) / G,
        }
    }

    /// The state vector of [`LiftingSystem`] at rigid state `x`: the rods'
    /// positions and velocities from the beam's.
    fn cylinders(&self, x: &[f64]) -> [f64; 11] {
        let b = self.beam();
        let (z, vz, th, w) = (x[7], x[8], x[9], x[10]);
        let (s, c) = th.sin_cos();
        [
            x[0],
            x[1],
            x[2],
            x[3],
            x[4],
            x[5],
            z - b.ra * s,
            vz - b.ra * c * w,
            x[6],
            z + b.rb * s,
            vz + b.rb * c * w,
        ]
    }
}

impl Model for RigidLiftingSystem {
    fn n_states(&self) -> usize {
        11
    }
    fn n_zero_crossings(&self) -> usize {
        12
    }
    fn n_outputs(&self) -> usize {
        RIGID_STATE_NAMES.len() + RIGID_ROD_NAMES.len()
    }
    fn state_name(&self, i: usize) -> &str {
        RIGID_STATE_NAMES[i]
    }
    fn output_name(&self, i: usize) -> &str {
        RIGID_STATE_NAMES
            .get(i)
            .unwrap_or_else(|| &RIGID_ROD_NAMES[i - RIGID_STATE_NAMES.len()])
    }
    fn relation_name(&self, i: usize) -> &str {
        RELATION_NAMES[i]
    }

    fn start(&self, x: &mut [f64], _z: &mut [f64]) {
        let p = self.spec.par();
        let b = self.beam();
        x.fill(0.0);
        for i in [0, 1, 2, 5, 6] {
            x[i] = p.p_t;
        }
        // at rest on the bottom stops, each pressed by its static force
        let (xa, xb) = (-p.f_a / p.k_e, -p.f_b / p.k_e);
        let th = ((xb - xa) / (2.0 * self.a)).asin();
        x[7] = xa + b.ra * th.sin();
        x[9] = th;
    }

    fn eval(&self, t: f64, x: &[f64], _z: &[f64], m: &[bool], f: &mut [f64], _g: &mut [f64]) {
        let p = self.spec.par();
        let b = self.beam();
        let y = self.cylinders(x);
        let mut full = [0.0; 11];
        self.spec.eval(t, &y, &[], m, &mut full, &mut []);
        // the supply, the divider and the two line pressures as the spec's
        f[..5].copy_from_slice(&full[..5]);
        f[5] = full[PA];
        f[6] = full[PB];
        // the rods' forces on the beam: each rod's hydraulic, friction,
        // weight, load and stop forces less its own inertia
        let sc = std::f64::consts::PI / 4.0 * p.d * p.d;
        let sct = sc - std::f64::consts::PI / 4.0 * p.d_rod * p.d_rod;
        let f_ext = p.f_ext_amp * (2.0 * std::f64::consts::PI * p.f_ext_f * t).sin();
        let (fs_a, _, _) = stop_force(&p, y[XA], y[VA], &m[4..8]);
        let (fs_b, _, _) = stop_force(&p, y[XB], y[VB], &m[8..12]);
        let mr = self.m_rod;
        let ha = y[PA] * sc - p.p_t * sct - p.alpha * y[VA] - mr * G - f_ext + fs_a;
        let hb = y[PB] * sc - p.p_t * sct - p.alpha * y[VB] - mr * G + fs_b;
        let (th, w) = (x[9], x[10]);
        let (s, c) = th.sin_cos();
        let (ra, rb) = (b.ra, b.rb);
        // [M + 2 m_r, m_r (r_b − r_a) cos θ; same, J + m_r cos²θ (r_a² + r_b²)]
        let a11 = b.m + 2.0 * mr;
        let a12 = mr * (rb - ra) * c;
        let a22 = b.j + mr * c * c * (ra * ra + rb * rb);
        let r1 = ha + hb - b.m * G + mr * (rb - ra) * s * w * w;
        let r2 = c * (rb * hb - ra * ha + mr * (ra * ra + rb * rb) * s * w * w);
        let det = a11 * a22 - a12 * a12;
        f[7] = x[8];
        f[8] = (r1 * a22 - a12 * r2) / det;
        f[9] = w;
        f[10] = (a11 * r2 - a12 * r1) / det;
    }

    fn zero_crossings(&self, t: f64, x: &[f64], z: &[f64], m: &[bool], zc: &mut [f64]) {
        self.spec.zero_crossings(t, &self.cylinders(x), z, m, zc);
    }

    fn initial_modes(&self, t: f64, x: &[f64], z: &[f64], m: &mut [bool]) {
        self.spec.initial_modes(t, &self.cylinders(x), z, m);
    }

    fn is_time_relation(&self, i: usize) -> bool {
        i == 0
    }

    fn next_time_event(&self, t: f64) -> f64 {
        self.spec.next_time_event(t)
    }

    fn time_event_modes(&self, t: f64, m: &mut [bool]) {
        self.spec.time_event_modes(t, m);
    }

    fn outputs(&self, _t: f64, x: &[f64], _z: &[f64], _m: &[bool], y: &mut [f64]) {
        y[..11].copy_from_slice(x);
        let c = self.cylinders(x);
        y[11] = c[XA];
        y[12] = c[VA];
        y[13] = c[XB];
        y[14] = c[VB];
    }
}
