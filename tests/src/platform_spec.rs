//! `Platform4Rigid` (`models/platform4.hyd`) written by hand in its reduced
//! coordinates, independent of the compiler: the cascade of three flow
//! dividers (the spec's divider equations of [`crate::lifting_spec`], one
//! function per divider), the two stage lines, the four corner cylinders
//! whose rods follow the platform (small angles, `x_i = z + px_i θ +
//! py_i φ`), and the platform's heave, pitch and roll, whose accelerations
//! come from the 3×3 mass matrix of platform and rods. Parameters are the
//! spec's (Figure 16 values), with Platform4's stage lines, corner loads
//! and corner layout.

use hydro::Model;

use crate::lifting_spec::{reg_root, stop_force, LiftingSystem, G, P};

/// The rigid four-cylinder platform.
#[derive(Debug, Clone)]
pub struct RigidPlatform4 {
    /// the shared parameters (pump, relief, dividers, cylinders, stops)
    pub spec: LiftingSystem,
    /// static loads on the corners
    pub f: [f64; 4],
    /// volume of each stage line
    pub v_line: f64,
    /// line volume of each corner cylinder
    pub v: [f64; 4],
    /// mass of each piston and rod
    pub m_rod: f64,
    /// half distances between the cylinders along x and y
    pub lx: f64,
    pub ly: f64,
}

impl Default for RigidPlatform4 {
    fn default() -> Self {
        Self {
            spec: LiftingSystem::fig16(),
            f: [25e3, 20e3, 17.5e3, 12.5e3],
            v_line: 0.5e-3,
            v: [1e-3; 4],
            m_rod: 20.0,
            lx: 1.0,
            ly: 0.75,
        }
    }
}

/// State names, in index order.
pub const STATES: [&str; 25] = [
    "supply.p",
    "divider1.psA",
    "divider1.psB",
    "divider1.xs",
    "divider1.vs",
    "line[1].p",
    "line[2].p",
    "divider[1].psA",
    "divider[1].psB",
    "divider[1].xs",
    "divider[1].vs",
    "divider[2].psA",
    "divider[2].psB",
    "divider[2].xs",
    "divider[2].vs",
    "cyl[1].p",
    "cyl[2].p",
    "cyl[3].p",
    "cyl[4].p",
    "platform.z",
    "platform.v",
    "platform.theta",
    "platform.w_theta",
    "platform.phi",
    "platform.w_phi",
];

/// The outputs after the states: the rods' positions and velocities.
const RODS: [&str; 8] = [
    "cyl[1].x", "cyl[2].x", "cyl[3].x", "cyl[4].x", "cyl[1].v", "cyl[2].v", "cyl[3].v", "cyl[4].v",
];

/// One divider: inlet pressure, its four states and the outlet pressures;
/// the gap modes `[x0 + xs > 0, x0 - xs > 0]`. Returns the inlet flow, the
/// two outlet flows and the four derivatives.
fn divider(p: &P, pin: f64, s: &[f64], pa: f64, pb: f64, m: &[bool]) -> (f64, f64, f64, [f64; 4]) {
    let (psa, psb, xs, vs) = (s[0], s[1], s[2], s[3]);
    let sq = (2.0 / p.rho).sqrt();
    let sd = std::f64::consts::PI / 4.0 * p.d_d * p.d_d;
    let q_da = p.mu_d * sd * sq * reg_root(pin - psa, p.dp_tr).0;
    let q_db = p.mu_d * sd * sq * reg_root(pin - psb, p.dp_tr).0;
    let w = std::f64::consts::PI * p.d_s;
    let s_a = w * if m[0] { p.x0 + xs } else { 0.0 } + p.s_leak;
    let s_b = w * if m[1] { p.x0 - xs } else { 0.0 } + p.s_leak;
    let (ra, rb) = (reg_root(psa - pa, p.dp_tr).0, reg_root(psb - pb, p.dp_tr).0);
    let q_a = p.mu_g * s_a * sq * ra;
    let q_b = p.mu_g * s_b * sq * rb;
    let k2 = 0.36 * (2.0 * p.rho).sqrt();
    let (f_hda, f_hdb) = (k2 * q_a * ra, k2 * q_b * rb);
    let area = std::f64::consts::PI / 4.0 * p.d_s * p.d_s;
    let d = [
        p.bz / (p.vs0 + area * xs) * (q_da - q_a - area * vs),
        p.bz / (p.vs0 - area * xs) * (q_db - q_b + area * vs),
        vs,
        (area * (psa - psb) - 2.0 * p.c_s * xs - p.f_s * vs - f_hda + f_hdb) / p.m_s,
    ];
    (q_da + q_db, q_a, q_b, d)
}

/// The platform's layout and inertia.
struct Layout {
    px: [f64; 4],
    py: [f64; 4],
    m: f64,
    jt: f64,
    jp: f64,
    jtp: f64,
}

impl RigidPlatform4 {
    fn layout(&self) -> Layout {
        let x = [-self.lx, self.lx, -self.lx, self.lx];
        let y = [-self.ly, -self.ly, self.ly, self.ly];
        let f: Vec<f64> = self.f.iter().map(|fi| fi - self.m_rod * G).collect();
        let w: f64 = f.iter().sum();
        let xc = (0..4).map(|i| f[i] * x[i]).sum::<f64>() / w;
        let yc = (0..4).map(|i| f[i] * y[i]).sum::<f64>() / w;
        let px = x.map(|v| v - xc);
        let py = y.map(|v| v - yc);
        let sum = |g: &dyn Fn(usize) -> f64| (0..4).map(g).sum::<f64>() / G;
        Layout {
            px,
            py,
            m: w / G,
            jt: sum(&|i| f[i] * px[i] * px[i]),
            jp: sum(&|i| f[i] * py[i] * py[i]),
            jtp: sum(&|i| f[i] * px[i] * py[i]),
        }
    }

    /// The rods' positions and velocities.
    fn rods(&self, x: &[f64]) -> ([f64; 4], [f64; 4]) {
        let l = self.layout();
        let mut s = [0.0; 4];
        let mut v = [0.0; 4];
        for i in 0..4 {
            s[i] = x[19] + l.px[i] * x[21] + l.py[i] * x[23];
            v[i] = x[20] + l.px[i] * x[22] + l.py[i] * x[24];
        }
        (s, v)
    }
}

/// Solve the 3×3 system `a·u = b` (Cramer's rule; `a` is symmetric
/// positive definite here).
fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> [f64; 3] {
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    let mut u = [0.0; 3];
    for (k, uk) in u.iter_mut().enumerate() {
        let mut m = a;
        for r in 0..3 {
            m[r][k] = b[r];
        }
        *uk = det(m) / d;
    }
    u
}

impl Model for RigidPlatform4 {
    fn n_states(&self) -> usize {
        25
    }
    // t_on, relief, 3 dividers × 2 gaps, 4 rods × 4 stop relations
    fn n_zero_crossings(&self) -> usize {
        24
    }
    fn n_outputs(&self) -> usize {
        STATES.len() + RODS.len()
    }
    fn state_name(&self, i: usize) -> &str {
        STATES[i]
    }
    fn output_name(&self, i: usize) -> &str {
        STATES.get(i).unwrap_or_else(|| &RODS[i - STATES.len()])
    }

    fn start(&self, x: &mut [f64], _z: &mut [f64]) {
        let p = self.spec.par();
        let l = self.layout();
        x.fill(p.p_t);
        for k in [3, 4, 9, 10, 13, 14] {
            x[k] = 0.0;
        }
        let s0 = self.f.map(|f| -f / p.k_e);
        let th = (s0[1] - s0[0]) / (2.0 * self.lx);
        let ph = (s0[2] - s0[0]) / (2.0 * self.ly);
        x[19] = s0[0] - l.px[0] * th - l.py[0] * ph;
        x[20] = 0.0;
        x[21] = th;
        x[22] = 0.0;
        x[23] = ph;
        x[24] = 0.0;
    }

    fn eval(&self, _t: f64, x: &[f64], _z: &[f64], m: &[bool], f: &mut [f64], _g: &mut [f64]) {
        let p = self.spec.par();
        let l = self.layout();
        // pump and relief from the spec (they read the supply pressure only)
        let mut probe = [0.0; 11];
        probe[0] = x[0];
        let fl = self.spec.flows(&probe, &[m[0], m[1], true, true]);
        let (q1, q1a, q1b, d1) = divider(&p, x[0], &x[1..5], x[5], x[6], &m[2..4]);
        let (s, v) = self.rods(x);
        let (q2, q2a, q2b, d2) = divider(&p, x[5], &x[7..11], x[15], x[16], &m[4..6]);
        let (q3, q3a, q3b, d3) = divider(&p, x[6], &x[11..15], x[17], x[18], &m[6..8]);
        f[0] = p.bz / p.vz * (fl.qp - fl.q_rv - q1);
        f[1..5].copy_from_slice(&d1);
        f[5] = p.bz / self.v_line * (q1a - q2);
        f[6] = p.bz / self.v_line * (q1b - q3);
        f[7..11].copy_from_slice(&d2);
        f[11..15].copy_from_slice(&d3);
        let sc = std::f64::consts::PI / 4.0 * p.d * p.d;
        let sct = sc - std::f64::consts::PI / 4.0 * p.d_rod * p.d_rod;
        let q = [q2a, q2b, q3a, q3b];
        let mut h = [0.0; 4];
        for i in 0..4 {
            f[15 + i] = p.b_ab / (self.v[i] + sc * s[i]) * (q[i] - sc * v[i]);
            let (fs, _, _) = stop_force(&p, s[i], v[i], &m[8 + 4 * i..12 + 4 * i]);
            h[i] = x[15 + i] * sc - p.p_t * sct - p.alpha * v[i] - self.m_rod * G + fs;
        }
        // the rods' forces on the platform are h_i − m_rod·a_i, a_i = z'' +
        // px_i θ'' + py_i φ''
        let mr = self.m_rod;
        let sum = |g: &dyn Fn(usize) -> f64| (0..4).map(g).sum::<f64>();
        let (spx, spy) = (sum(&|i| l.px[i]), sum(&|i| l.py[i]));
        let (spxx, spyy, spxy) = (
            sum(&|i| l.px[i] * l.px[i]),
            sum(&|i| l.py[i] * l.py[i]),
            sum(&|i| l.px[i] * l.py[i]),
        );
        let a = [
            [l.m + 4.0 * mr, mr * spx, mr * spy],
            [mr * spx, l.jt + mr * spxx, l.jtp + mr * spxy],
            [mr * spy, l.jtp + mr * spxy, l.jp + mr * spyy],
        ];
        let b = [
            sum(&|i| h[i]) - l.m * G,
            sum(&|i| l.px[i] * h[i]),
            sum(&|i| l.py[i] * h[i]),
        ];
        let acc = solve3(a, b);
        f[19] = x[20];
        f[20] = acc[0];
        f[21] = x[22];
        f[22] = acc[1];
        f[23] = x[24];
        f[24] = acc[2];
    }

    fn zero_crossings(&self, t: f64, x: &[f64], _z: &[f64], _m: &[bool], zc: &mut [f64]) {
        let p = self.spec.par();
        let (s, v) = self.rods(x);
        zc[0] = t - p.t_on;
        zc[1] = x[0] - p.p_cr;
        for (k, xs) in [x[3], x[9], x[13]].into_iter().enumerate() {
            zc[2 + 2 * k] = p.x0 + xs;
            zc[3 + 2 * k] = p.x0 - xs;
        }
        for i in 0..4 {
            let o = 8 + 4 * i;
            zc[o] = -s[i];
            zc[o + 1] = -p.k_e * s[i] - p.d_e * v[i];
            zc[o + 2] = s[i] - p.l;
            zc[o + 3] = p.k_e * (s[i] - p.l) + p.d_e * v[i];
        }
    }

    fn initial_modes(&self, t: f64, x: &[f64], z: &[f64], m: &mut [bool]) {
        let mut zc = [0.0; 24];
        self.zero_crossings(t, x, z, m, &mut zc);
        m[0] = zc[0] >= 0.0;
        m[1] = zc[1] > 0.0;
        for k in 2..8 {
            m[k] = zc[k] > 0.0;
        }
        for i in 0..4 {
            let o = 8 + 4 * i;
            m[o] = zc[o] > 0.0;
            m[o + 1] = zc[o + 1] > 0.0;
            m[o + 2] = zc[o + 2] > 0.0;
            m[o + 3] = zc[o + 3] > 0.0;
        }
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
        y[..25].copy_from_slice(x);
        let (s, v) = self.rods(x);
        y[25..29].copy_from_slice(&s);
        y[29..33].copy_from_slice(&v);
    }
}
