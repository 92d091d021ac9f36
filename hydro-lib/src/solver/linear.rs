//! Linear solvers for the Newton iteration matrix.
//!
//! The integrator only talks to a [`LinearSolver`]: it assembles the
//! iteration matrix densely (column-major, nalgebra's layout), asks the
//! solver to factor it, and then solves with the factors in place. A sparse
//! LU plugs in behind the same trait (it would read the entries of the model's
//! fixed pattern, [`crate::Model::jacobian_pattern`], from the matrix, or get
//! them through a triplet assembly added here later).
//!
//! Two dense solvers: [`DenseLu`] (the default), an allocation-free
//! in-place LU with partial pivoting on nalgebra matrices, tuned for the
//! small systems of lumped hydraulic models; and [`NalgebraLu`], nalgebra's
//! own LU (allocates per factorization), kept as the reference.

use nalgebra::{DMatrix, DVector};

/// A factor-once, solve-many linear solver.
pub trait LinearSolver {
    /// Factor `a` (square). Returns `Err(k)` if the matrix is singular, with
    /// `k` the column (unknown) where the factorization broke down.
    fn factor(&mut self, a: &DMatrix<f64>) -> Result<(), usize>;

    /// Overwrite `b` with the solution of `A x = b` for the last factored
    /// `A` (NaN if the last factorization failed). Must not allocate.
    fn solve_in_place(&self, b: &mut DVector<f64>);
}

/// Dense LU with partial pivoting, in place, allocation-free after the
/// first factorization of a given size.
///
/// Tuned for the many solves per factorization of a modified Newton
/// iteration on small systems: the reciprocals of the pivots are kept, so
/// the back substitution multiplies instead of dividing (a chain of `n`
/// dependent divisions was a third of the solve time on an 11×11 system),
/// and the row interchanges are applied in one pass at the start.
#[derive(Debug, Default, Clone)]
pub struct DenseLu {
    n: usize,
    /// the factors, column-major: unit lower L below the diagonal, U on and
    /// above it
    lu: Vec<f64>,
    /// reciprocals of the diagonal of U
    inv_diag: Vec<f64>,
    /// row interchanges: at step k rows k and piv[k] were swapped
    piv: Vec<usize>,
    ok: bool,
}

impl DenseLu {
    /// A solver with no factorization yet.
    pub fn new() -> Self {
        Self::default()
    }
}

impl LinearSolver for DenseLu {
    fn factor(&mut self, a: &DMatrix<f64>) -> Result<(), usize> {
        let n = a.nrows();
        self.n = n;
        self.lu.resize(n * n, 0.0);
        self.piv.resize(n, 0);
        self.inv_diag.resize(n, 0.0);
        self.lu.copy_from_slice(a.as_slice());
        self.ok = false;
        let (lu, inv, piv) = (&mut self.lu[..], &mut self.inv_diag[..], &mut self.piv[..]);
        // as for the solve: a copy of the kernel per small size, whose
        // constant loop bounds the compiler unrolls
        macro_rules! fixed {
            ($($k:literal)*) => {
                match n {
                    $($k => factor_fixed::<$k>(lu, inv, piv),)*
                    _ => factor_core(n, lu, inv, piv),
                }
            };
        }
        fixed!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16)?;
        self.ok = true;
        Ok(())
    }

    fn solve_in_place(&self, b: &mut DVector<f64>) {
        let n = self.n;
        let b = b.as_mut_slice();
        if !self.ok || b.len() != n {
            b.fill(f64::NAN);
            return;
        }
        if n == 0 {
            return;
        }
        let (lu, inv, piv) = (&self.lu[..n * n], &self.inv_diag[..n], &self.piv[..n]);
        // small systems (lumped hydraulic models): a copy of the kernel per
        // size, with constant loop bounds, which the compiler unrolls; the
        // loop overhead of the generic kernel was most of its cost at n = 11
        macro_rules! fixed {
            ($($k:literal)*) => {
                match n {
                    $($k => solve_fixed::<$k>(lu, inv, piv, b),)*
                    _ => solve_general(n, lu, inv, piv, b),
                }
            };
        }
        fixed!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16);
    }
}

/// [`factor_core`] for `n = N`.
fn factor_fixed<const N: usize>(
    lu: &mut [f64],
    inv_diag: &mut [f64],
    piv: &mut [usize],
) -> Result<(), usize> {
    factor_core(N, lu, inv_diag, piv)
}

/// In-place LU with partial pivoting of the column-major `n × n` matrix in
/// `lu`: unit lower L below the diagonal, U on and above it, the
/// reciprocals of U's diagonal in `inv_diag`, the row interchanges in
/// `piv`. `Err(k)` when no usable pivot is left in column `k`.
#[inline(always)]
fn factor_core(
    n: usize,
    lu: &mut [f64],
    inv_diag: &mut [f64],
    piv: &mut [usize],
) -> Result<(), usize> {
    let (lu, inv_diag, piv) = (&mut lu[..n * n], &mut inv_diag[..n], &mut piv[..n]);
    for k in 0..n {
        // pivot search in column k
        let colk = &lu[k * n..(k + 1) * n];
        let mut p = k;
        let mut best = colk[k].abs();
        for (i, v) in colk.iter().enumerate().skip(k + 1) {
            let v = v.abs();
            if v > best {
                best = v;
                p = i;
            }
        }
        if best == 0.0 || !best.is_finite() {
            return Err(k);
        }
        piv[k] = p;
        if p != k {
            for j in 0..n {
                lu.swap(k + j * n, p + j * n);
            }
        }
        let inv = 1.0 / lu[k + k * n];
        inv_diag[k] = inv;
        for v in &mut lu[k * n + k + 1..(k + 1) * n] {
            *v *= inv;
        }
        let (left, right) = lu.split_at_mut((k + 1) * n);
        let colk = &left[k * n + k + 1..];
        for colj in right.chunks_exact_mut(n) {
            let akj = colj[k];
            if akj != 0.0 {
                for (c, l) in colj[k + 1..].iter_mut().zip(colk) {
                    *c -= l * akj;
                }
            }
        }
    }
    Ok(())
}

/// `b ← A⁻¹ b` from the factors of [`DenseLu`], for `n = N`.
#[inline(always)]
fn solve_fixed<const N: usize>(lu: &[f64], inv: &[f64], piv: &[usize], b: &mut [f64]) {
    let (Some(lu), Some(inv), Some(piv)) = (lu.get(..N * N), inv.get(..N), piv.get(..N)) else {
        return;
    };
    let Some(b) = b.get_mut(..N) else {
        return;
    };
    for (k, &p) in piv.iter().enumerate() {
        if p != k {
            b.swap(k, p);
        }
    }
    for j in 0..N {
        let bj = b[j];
        for i in j + 1..N {
            b[i] -= lu[i + j * N] * bj;
        }
    }
    for j in (0..N).rev() {
        let bj = b[j] * inv[j];
        b[j] = bj;
        for i in 0..j {
            b[i] -= lu[i + j * N] * bj;
        }
    }
}

/// `b ← A⁻¹ b` from the factors of [`DenseLu`], any `n`.
fn solve_general(n: usize, lu: &[f64], inv: &[f64], piv: &[usize], b: &mut [f64]) {
    for (k, &p) in piv.iter().enumerate() {
        b.swap(k, p);
    }
    // forward: unit lower triangular, by columns
    for (j, col) in lu.chunks_exact(n).enumerate() {
        let (head, tail) = b.split_at_mut(j + 1);
        let bj = head[j];
        for (bi, l) in tail.iter_mut().zip(&col[j + 1..]) {
            *bi -= l * bj;
        }
    }
    // backward: upper triangular, by columns, multiplying by the reciprocal
    // pivots
    for (j, col) in lu.chunks_exact(n).enumerate().rev() {
        let (head, tail) = b.split_at_mut(j);
        let bj = tail[0] * inv[j];
        tail[0] = bj;
        for (bi, u) in head.iter_mut().zip(&col[..j]) {
            *bi -= u * bj;
        }
    }
}

/// A factor-once, solve-many solver for complex systems `(R + iI) x = b`,
/// with the matrix and the vectors split into real and imaginary parts
/// (the complex system of Radau IIA).
pub trait ComplexLinearSolver {
    /// Factor `re + i·im` (square, of one size). Returns `Err(k)` if the
    /// matrix is singular, with `k` the column where it broke down.
    fn factor(&mut self, re: &DMatrix<f64>, im: &DMatrix<f64>) -> Result<(), usize>;

    /// Overwrite `(br, bi)` with the solution for the last factored matrix
    /// (NaN if the last factorization failed). Must not allocate.
    fn solve_in_place(&self, br: &mut [f64], bi: &mut [f64]);
}

/// Dense complex LU with partial pivoting (on `|re| + |im|`, as LAPACK's
/// `izamax`), in place, allocation-free after the first factorization of a
/// given size; a copy of the kernels per size up to 16, as [`DenseLu`].
#[derive(Debug, Default, Clone)]
pub struct ComplexDenseLu {
    n: usize,
    re: Vec<f64>,
    im: Vec<f64>,
    /// reciprocals of the diagonal of U
    inv_re: Vec<f64>,
    inv_im: Vec<f64>,
    piv: Vec<usize>,
    ok: bool,
}

impl ComplexDenseLu {
    /// A solver with no factorization yet.
    pub fn new() -> Self {
        Self::default()
    }
}

impl ComplexLinearSolver for ComplexDenseLu {
    fn factor(&mut self, re: &DMatrix<f64>, im: &DMatrix<f64>) -> Result<(), usize> {
        let n = re.nrows();
        if im.nrows() != n || re.ncols() != n || im.ncols() != n {
            self.ok = false;
            return Err(0);
        }
        self.n = n;
        self.re.clear();
        self.re.extend_from_slice(re.as_slice());
        self.im.clear();
        self.im.extend_from_slice(im.as_slice());
        self.inv_re.resize(n, 0.0);
        self.inv_im.resize(n, 0.0);
        self.piv.resize(n, 0);
        self.ok = false;
        let f = &mut ComplexFactors {
            re: &mut self.re,
            im: &mut self.im,
            inv_re: &mut self.inv_re,
            inv_im: &mut self.inv_im,
            piv: &mut self.piv,
        };
        macro_rules! fixed {
            ($($k:literal)*) => {
                match n {
                    $($k => complex_factor_core($k, f),)*
                    _ => complex_factor_core(n, f),
                }
            };
        }
        fixed!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16)?;
        self.ok = true;
        Ok(())
    }

    fn solve_in_place(&self, br: &mut [f64], bi: &mut [f64]) {
        let n = self.n;
        if !self.ok || br.len() != n || bi.len() != n {
            br.fill(f64::NAN);
            bi.fill(f64::NAN);
            return;
        }
        macro_rules! fixed {
            ($($k:literal)*) => {
                match n {
                    $($k => complex_solve_core($k, self, br, bi),)*
                    _ => complex_solve_core(n, self, br, bi),
                }
            };
        }
        fixed!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16);
    }
}

/// The parts of a [`ComplexDenseLu`] a factorization writes.
struct ComplexFactors<'a> {
    re: &'a mut [f64],
    im: &'a mut [f64],
    inv_re: &'a mut [f64],
    inv_im: &'a mut [f64],
    piv: &'a mut [usize],
}

/// In-place complex LU of the column-major `n × n` matrix (inlined per
/// constant `n`, so that the loops unroll).
#[inline(always)]
fn complex_factor_core(n: usize, f: &mut ComplexFactors) -> Result<(), usize> {
    let (re, im) = (&mut f.re[..n * n], &mut f.im[..n * n]);
    for k in 0..n {
        let mut p = k;
        let mut best = re[k + k * n].abs() + im[k + k * n].abs();
        for i in k + 1..n {
            let v = re[i + k * n].abs() + im[i + k * n].abs();
            if v > best {
                best = v;
                p = i;
            }
        }
        if best == 0.0 || !best.is_finite() {
            return Err(k);
        }
        f.piv[k] = p;
        if p != k {
            for j in 0..n {
                re.swap(k + j * n, p + j * n);
                im.swap(k + j * n, p + j * n);
            }
        }
        let (dr, di) = (re[k + k * n], im[k + k * n]);
        let d2 = dr * dr + di * di;
        let (ir, ii) = (dr / d2, -di / d2);
        f.inv_re[k] = ir;
        f.inv_im[k] = ii;
        for i in k + 1..n {
            let (a, b) = (re[i + k * n], im[i + k * n]);
            re[i + k * n] = a * ir - b * ii;
            im[i + k * n] = a * ii + b * ir;
        }
        for j in k + 1..n {
            let (ar, ai) = (re[k + j * n], im[k + j * n]);
            if ar == 0.0 && ai == 0.0 {
                continue;
            }
            for i in k + 1..n {
                let (lr, li) = (re[i + k * n], im[i + k * n]);
                re[i + j * n] -= lr * ar - li * ai;
                im[i + j * n] -= lr * ai + li * ar;
            }
        }
    }
    Ok(())
}

/// `b ← A⁻¹ b` from the factors of a [`ComplexDenseLu`] (inlined per
/// constant `n`).
#[inline(always)]
fn complex_solve_core(n: usize, lu: &ComplexDenseLu, br: &mut [f64], bi: &mut [f64]) {
    let (re, im) = (&lu.re[..n * n], &lu.im[..n * n]);
    let (br, bi) = (&mut br[..n], &mut bi[..n]);
    for (k, &p) in lu.piv[..n].iter().enumerate() {
        if p != k {
            br.swap(k, p);
            bi.swap(k, p);
        }
    }
    for j in 0..n {
        let (xr, xi) = (br[j], bi[j]);
        for i in j + 1..n {
            let (lr, li) = (re[i + j * n], im[i + j * n]);
            br[i] -= lr * xr - li * xi;
            bi[i] -= lr * xi + li * xr;
        }
    }
    for j in (0..n).rev() {
        let (ir, ii) = (lu.inv_re[j], lu.inv_im[j]);
        let (yr, yi) = (br[j], bi[j]);
        let (xr, xi) = (yr * ir - yi * ii, yr * ii + yi * ir);
        br[j] = xr;
        bi[j] = xi;
        for i in 0..j {
            let (ur, ui) = (re[i + j * n], im[i + j * n]);
            br[i] -= ur * xr - ui * xi;
            bi[i] -= ur * xi + ui * xr;
        }
    }
}

/// nalgebra's dense LU with partial pivoting (allocates a copy of the
/// matrix per factorization).
#[derive(Debug, Default)]
pub struct NalgebraLu {
    lu: Option<nalgebra::linalg::LU<f64, nalgebra::Dyn, nalgebra::Dyn>>,
}

impl NalgebraLu {
    /// A solver with no factorization yet.
    pub fn new() -> Self {
        Self { lu: None }
    }
}

impl LinearSolver for NalgebraLu {
    fn factor(&mut self, a: &DMatrix<f64>) -> Result<(), usize> {
        let lu = a.clone().lu();
        let u = lu.u();
        let n = a.nrows();
        if let Some(k) = (0..n).find(|&k| {
            let p = u[(k, k)];
            p == 0.0 || !p.is_finite()
        }) {
            self.lu = None;
            return Err(k);
        }
        self.lu = Some(lu);
        Ok(())
    }

    fn solve_in_place(&self, b: &mut DVector<f64>) {
        match &self.lu {
            Some(lu) => {
                // cannot fail: the factorization was checked for zero pivots
                let _ = lu.solve_mut(b);
            }
            None => b.fill(f64::NAN),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic pseudo-random matrix that needs pivoting.
    fn matrix(n: usize, seed: u64) -> DMatrix<f64> {
        let mut s = seed;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        let mut a = DMatrix::from_fn(n, n, |_, _| next());
        a[(0, 0)] = 0.0; // forces a row interchange at the first step
        a
    }

    #[test]
    fn dense_lu_solves_like_nalgebra() {
        for (n, seed) in [(1, 3), (3, 7), (11, 11), (20, 5)] {
            let a = if n == 1 {
                DMatrix::from_element(1, 1, 2.5)
            } else {
                matrix(n, seed)
            };
            let x: DVector<f64> = DVector::from_fn(n, |i, _| 1.0 + i as f64);
            let b = &a * &x;
            let mut ours = DenseLu::new();
            let mut theirs = NalgebraLu::new();
            assert!(ours.factor(&a).is_ok());
            assert!(theirs.factor(&a).is_ok());
            let mut b1 = b.clone();
            let mut b2 = b.clone();
            ours.solve_in_place(&mut b1);
            theirs.solve_in_place(&mut b2);
            for i in 0..n {
                assert!(
                    (b1[i] - x[i]).abs() < 1e-9 * (1.0 + x[i].abs()),
                    "{n}: {b1}"
                );
                assert!((b1[i] - b2[i]).abs() < 1e-9 * (1.0 + x[i].abs()));
            }
        }
    }

    #[test]
    fn complex_lu_solves_the_real_form() {
        // (R + iI) x = b against the real form [[R, -I], [I, R]] [xr; xi]
        for n in [2, 3, 11, 20] {
            let (r, i) = (matrix(n, 7), matrix(n, 11));
            let mut big = DMatrix::zeros(2 * n, 2 * n);
            for c in 0..n {
                for k in 0..n {
                    big[(k, c)] = r[(k, c)];
                    big[(k + n, c + n)] = r[(k, c)];
                    big[(k, c + n)] = -i[(k, c)];
                    big[(k + n, c)] = i[(k, c)];
                }
            }
            let b: Vec<f64> = (0..2 * n).map(|k| (k as f64 * 0.37).sin()).collect();
            let mut real = NalgebraLu::new();
            assert!(real.factor(&big).is_ok());
            let mut want = DVector::from_vec(b.clone());
            real.solve_in_place(&mut want);
            let mut lu = ComplexDenseLu::new();
            assert!(lu.factor(&r, &i).is_ok());
            let (mut br, mut bi) = (b[..n].to_vec(), b[n..].to_vec());
            lu.solve_in_place(&mut br, &mut bi);
            for k in 0..n {
                assert!(
                    (br[k] - want[k]).abs() < 1e-10 * (1.0 + want[k].abs()),
                    "n {n}"
                );
                assert!((bi[k] - want[k + n]).abs() < 1e-10 * (1.0 + want[k + n].abs()));
            }
        }
        // singular: a zero column
        let z = DMatrix::zeros(3, 3);
        let mut lu = ComplexDenseLu::new();
        assert_eq!(lu.factor(&z, &z), Err(0));
        let (mut br, mut bi) = (vec![1.0; 3], vec![1.0; 3]);
        lu.solve_in_place(&mut br, &mut bi);
        assert!(br.iter().chain(&bi).all(|v| v.is_nan()));
    }

    #[test]
    fn singular_matrix_names_the_column() {
        // the second column is twice the first: breaks down at column 1
        let a = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 0.0, 2.0, 4.0, 1.0, 3.0, 6.0, 5.0]);
        let mut lu = DenseLu::new();
        assert_eq!(lu.factor(&a), Err(1));
        let mut b = DVector::from_element(3, 1.0);
        lu.solve_in_place(&mut b);
        assert!(b.iter().all(|v| v.is_nan()));
    }
}
