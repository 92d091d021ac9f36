//! The sparse iteration matrix of large models, and its LU.
//!
//! A model's Jacobian has a fixed pattern ([`crate::Model::jacobian_pattern`]).
//! The iteration matrix of the BDF, `[I − c·J_x; J_z]`, has that pattern plus
//! the diagonal. [`Pattern`] holds it in compressed columns, with the slot of
//! every Jacobian entry and of every diagonal entry, so that assembling the
//! matrix is one pass over its values.
//!
//! [`SparseLu`] factors it with faer's sparse LU (COLAMD ordering, then
//! supernodal or simplicial elimination with partial pivoting). The ordering
//! and the symbolic factorization are done once, on the first matrix; every
//! new matrix is only refactored numerically. The work buffers are sized
//! then as well, so neither a refactorization nor a solve allocates, apart
//! from what faer's numeric factorization allocates itself. It runs on one
//! thread: the runs of a sweep are already parallel.

use std::cell::RefCell;

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::lu::{factorize_symbolic_lu, LuRef, NumericLu, SymbolicLu};
use faer::sparse::linalg::LuError;
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, MatMut, Par};

/// From this many unknowns on, a model with a sparse Jacobian runs on the
/// sparse LU. The crossover was measured with `cargo bench -p hydro-tests
/// --bench scale`, on a line of volumes: the sparse LU ties with the dense
/// one at 50 unknowns, and takes 0.85 of its time at 100, 0.62 at 200 and
/// 0.18 at 1000.
pub const SPARSE_MIN: usize = 100;

/// A square sparsity pattern in compressed columns (rows sorted in each
/// column), with the whole diagonal.
#[derive(Debug, Clone)]
pub struct Pattern {
    n: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    /// the slot of diagonal entry `j`
    pub diag: Vec<usize>,
}

impl Pattern {
    /// The pattern of `entries` (row, column; each below `n`, duplicates
    /// allowed) and the diagonal, and the slot of each entry.
    pub fn with_diagonal(n: usize, entries: &[(usize, usize)]) -> (Pattern, Vec<usize>) {
        let mut cols: Vec<Vec<usize>> = vec![Vec::new(); n];
        for &(i, j) in entries {
            if i < n && j < n {
                cols[j].push(i);
            }
        }
        for (j, c) in cols.iter_mut().enumerate() {
            c.push(j);
            c.sort_unstable();
            c.dedup();
        }
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::with_capacity(cols.iter().map(Vec::len).sum());
        col_ptr.push(0);
        for c in &cols {
            row_idx.extend_from_slice(c);
            col_ptr.push(row_idx.len());
        }
        let mut p = Pattern {
            n,
            col_ptr,
            row_idx,
            diag: Vec::new(),
        };
        p.diag = (0..n).map(|j| p.slot(j, j).unwrap_or(usize::MAX)).collect();
        let slots = entries
            .iter()
            .map(|&(i, j)| p.slot(i, j).unwrap_or(usize::MAX))
            .collect();
        (p, slots)
    }

    /// The order of the matrix.
    pub fn n(&self) -> usize {
        self.n
    }

    /// The number of stored entries.
    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }

    /// The slots of column `j`.
    pub fn column(&self, j: usize) -> std::ops::Range<usize> {
        self.col_ptr[j]..self.col_ptr[j + 1]
    }

    /// The row of each slot.
    pub fn rows(&self) -> &[usize] {
        &self.row_idx
    }

    /// The slot of entry `(i, j)`, if it is in the pattern.
    pub fn slot(&self, i: usize, j: usize) -> Option<usize> {
        if j >= self.n {
            return None;
        }
        let r = self.column(j);
        let start = r.start;
        self.row_idx[r].binary_search(&i).ok().map(|k| start + k)
    }
}

/// The LU factorization of matrices of one [`Pattern`], with faer.
pub struct SparseLu {
    pattern: SymbolicSparseColMat<usize>,
    symbolic: Option<SymbolicLu<usize>>,
    numeric: NumericLu<usize, f64>,
    factor_mem: MemBuffer,
    solve_mem: RefCell<MemBuffer>,
    /// the vector of the zero-pivot probe
    probe: Vec<f64>,
    ok: bool,
}

impl std::fmt::Debug for SparseLu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SparseLu")
            .field("n", &self.pattern.nrows())
            .field("nnz", &self.pattern.compute_nnz())
            .field("analysed", &self.symbolic.is_some())
            .field("ok", &self.ok)
            .finish()
    }
}

impl SparseLu {
    /// A solver for matrices of `pattern`.
    pub fn new(pattern: &Pattern) -> SparseLu {
        SparseLu {
            pattern: SymbolicSparseColMat::new_checked(
                pattern.n,
                pattern.n,
                pattern.col_ptr.clone(),
                None,
                pattern.row_idx.clone(),
            ),
            symbolic: None,
            numeric: NumericLu::new(),
            factor_mem: MemBuffer::new(faer::dyn_stack::StackReq::EMPTY),
            solve_mem: RefCell::new(MemBuffer::new(faer::dyn_stack::StackReq::EMPTY)),
            probe: Vec::new(),
            ok: false,
        }
    }

    /// Factor the matrix with `values` in the slots of the pattern. `Err(k)`
    /// names a column where the matrix is singular: structurally (found by
    /// the analysis), or numerically (a pivot of zero or not finite).
    pub fn factor(&mut self, values: &[f64]) -> Result<(), usize> {
        self.ok = false;
        if values.iter().any(|v| !v.is_finite()) {
            let k = values.iter().position(|v| !v.is_finite()).unwrap_or(0);
            return Err(self.column_of(k));
        }
        if self.symbolic.is_none() {
            let s = factorize_symbolic_lu(self.pattern.as_ref(), Default::default())
                .map_err(|_| 0usize)?;
            self.factor_mem =
                MemBuffer::new(s.factorize_numeric_lu_scratch::<f64>(Par::Seq, Default::default()));
            *self.solve_mem.borrow_mut() =
                MemBuffer::new(s.solve_in_place_scratch::<f64>(1, Par::Seq));
            self.symbolic = Some(s);
        }
        let Some(symbolic) = &self.symbolic else {
            return Err(0);
        };
        let a = SparseColMatRef::new(self.pattern.as_ref(), values);
        let stack = MemStack::new(&mut self.factor_mem);
        match symbolic.factorize_numeric_lu(
            &mut self.numeric,
            a,
            Par::Seq,
            stack,
            Default::default(),
        ) {
            Ok(_) => {}
            // (faer's index is an elimination step, in the order of its
            // column permutation: the unknown is that column)
            Err(LuError::SymbolicSingular { index }) => {
                let fwd = symbolic.col_perm().arrays().0;
                return Err(fwd.get(index).copied().unwrap_or(usize::MAX));
            }
            Err(LuError::Generic(_)) => return Err(usize::MAX),
        }
        self.ok = true;
        // a zero pivot is not an error of faer's: its solve gives
        // infinities; find it with one solve of a vector of ones
        let n = self.pattern.nrows();
        let probe = &mut self.probe;
        probe.clear();
        probe.resize(n, 1.0);
        let mut probe = std::mem::take(probe);
        self.solve_in_place(&mut probe);
        let singular = probe.iter().any(|v| !v.is_finite());
        self.probe = probe;
        if singular {
            self.ok = false;
            return Err(self.singular_column(values));
        }
        Ok(())
    }

    /// The unknown where a numerically singular matrix breaks down, by the
    /// dense LU's partial pivoting where the matrix is small enough to make
    /// it dense (`usize::MAX`, no name, above that).
    fn singular_column(&self, values: &[f64]) -> usize {
        let n = self.pattern.nrows();
        if n > 2000 {
            return usize::MAX;
        }
        let mut a = nalgebra::DMatrix::zeros(n, n);
        let (ptr, rows) = (self.pattern.col_ptr(), self.pattern.row_idx());
        for j in 0..n {
            for k in ptr[j]..ptr[j + 1] {
                a[(rows[k], j)] = values[k];
            }
        }
        let mut lu = super::linear::DenseLu::new();
        match super::linear::LinearSolver::factor(&mut lu, &a) {
            Err(k) => k,
            Ok(()) => usize::MAX,
        }
    }

    fn column_of(&self, slot: usize) -> usize {
        let ptr = self.pattern.col_ptr();
        ptr.partition_point(|&p| p <= slot).saturating_sub(1)
    }

    /// Overwrite `b` with the solution of `A x = b` for the last factored
    /// `A` (NaN if that factorization failed).
    pub fn solve_in_place(&self, b: &mut [f64]) {
        let n = self.pattern.nrows();
        let Some(symbolic) = &self.symbolic else {
            b.fill(f64::NAN);
            return;
        };
        if !self.ok || b.len() != n {
            b.fill(f64::NAN);
            return;
        }
        let lu = LuRef::new_unchecked(symbolic, &self.numeric);
        let mut mem = self.solve_mem.borrow_mut();
        let rhs = MatMut::from_column_major_slice_mut(b, n, 1);
        lu.solve_in_place_with_conj(Conj::No, rhs, Par::Seq, MemStack::new(&mut mem));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tridiagonal matrix of a line of volumes, against the dense LU.
    #[test]
    fn sparse_lu_solves_as_the_dense_lu() {
        let n = 300;
        let mut entries = Vec::new();
        for i in 0..n {
            if i > 0 {
                entries.push((i, i - 1));
            }
            if i + 1 < n {
                entries.push((i, i + 1));
            }
        }
        // a far coupling, and one entry twice (its values add)
        entries.push((0, n - 1));
        entries.push((5, 4));
        let (p, slots) = Pattern::with_diagonal(n, &entries);
        assert_eq!(p.nnz(), 3 * n - 2 + 1);
        let mut values = vec![0.0; p.nnz()];
        let mut dense = nalgebra::DMatrix::<f64>::zeros(n, n);
        for (k, &(i, j)) in entries.iter().enumerate() {
            let v = -1.0 - 0.01 * k as f64;
            values[slots[k]] += v;
            dense[(i, j)] += v;
        }
        for j in 0..n {
            values[p.diag[j]] += 2.5;
            dense[(j, j)] += 2.5;
        }
        let mut lu = SparseLu::new(&p);
        lu.factor(&values).expect("regular");
        let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let mut x = b.clone();
        lu.solve_in_place(&mut x);
        let reference = dense
            .clone()
            .lu()
            .solve(&nalgebra::DVector::from_vec(b))
            .unwrap();
        for i in 0..n {
            assert!((x[i] - reference[i]).abs() < 1e-12 * (1.0 + reference[i].abs()));
        }
        // new values, the same pattern: refactored, not analysed again
        for v in values.iter_mut() {
            *v *= 2.0;
        }
        lu.factor(&values).expect("regular");
        let mut y = vec![1.0; n];
        lu.solve_in_place(&mut y);
        let reference = (dense * 2.0)
            .lu()
            .solve(&nalgebra::DVector::from_element(n, 1.0))
            .unwrap();
        for i in 0..n {
            assert!((y[i] - reference[i]).abs() < 1e-12 * (1.0 + reference[i].abs()));
        }
    }

    #[test]
    fn a_singular_matrix_names_a_column() {
        let (p, _) = Pattern::with_diagonal(3, &[(0, 1), (1, 0)]);
        let mut values = vec![0.0; p.nnz()];
        // [[1, 1, 0], [1, 1, 0], [0, 0, 1]]: rank 2, broken down at
        // column 1, as the dense LU finds it
        for j in 0..3 {
            values[p.diag[j]] = 1.0;
        }
        values[p.slot(0, 1).unwrap()] = 1.0;
        values[p.slot(1, 0).unwrap()] = 1.0;
        let mut lu = SparseLu::new(&p);
        assert_eq!(lu.factor(&values), Err(1));
        let mut b = vec![1.0; 3];
        lu.solve_in_place(&mut b);
        assert!(b.iter().all(|v| v.is_nan()));
        // and a non-finite entry, in column 2
        values[p.diag[0]] = 3.0;
        values[p.diag[2]] = f64::NAN;
        assert_eq!(lu.factor(&values), Err(2));
    }
}
