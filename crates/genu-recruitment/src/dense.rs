//! Small dense kernels on preallocated column-major buffers: the solvers
//! call them once per Newton step, so they must not allocate.

/// Householder QR with column pivoting of an m x k matrix (the free columns
/// D): D P = Q [R; 0]. Its rank separates range(D) (first `rank` columns of
/// Q) from the null space of D^T (the rest), on which the multipliers live.
#[derive(Debug, Clone, Default)]
pub(crate) struct PivotedQr {
    pub m: usize,
    pub k: usize,
    pub rank: usize,
    /// R in the upper triangle (column-major m x k).
    pub r: Vec<f64>,
    /// Householder vectors, column j has entries j..m.
    pub v: Vec<f64>,
    pub beta: Vec<f64>,
    /// Column j of D P is column perm[j] of D.
    pub perm: Vec<usize>,
    norms: Vec<f64>,
}

impl PivotedQr {
    pub fn resize(&mut self, m: usize, k: usize) {
        self.m = m;
        self.k = k;
        self.r.resize(m * k, 0.0);
        self.v.resize(m * k, 0.0);
        self.beta.resize(k, 0.0);
        self.perm.resize(k, 0);
        self.norms.resize(k, 0.0);
    }

    /// Factors `d` (column-major m x k, as nalgebra stores it). Columns whose
    /// remaining norm is below 1e-12 of the largest column are dependent.
    pub fn factor(&mut self, d: &[f64]) {
        let (m, k) = (self.m, self.k);
        self.r.copy_from_slice(d);
        for j in 0..k {
            self.perm[j] = j;
        }
        let mut largest: f64 = 0.0;
        for j in 0..k {
            largest = largest.max(norm(&self.r[j * m..(j + 1) * m]));
        }
        let tol = 1e-12 * largest.max(f64::MIN_POSITIVE) * (m.max(k) as f64);
        self.rank = 0;
        for j in 0..k.min(m) {
            for c in j..k {
                self.norms[c] = norm(&self.r[c * m + j..(c + 1) * m]);
            }
            let (piv, &pn) = self.norms[j..k]
                .iter()
                .enumerate()
                .max_by(|a, b| a.1.total_cmp(b.1))
                .map(|(i, v)| (i + j, v))
                .unwrap_or((j, &0.0));
            if pn <= tol {
                break;
            }
            if piv != j {
                for row in 0..m {
                    self.r.swap(j * m + row, piv * m + row);
                }
                self.perm.swap(j, piv);
            }
            // Householder vector v = x - alpha e1, alpha = -sign(x0) |x|.
            let x0 = self.r[j * m + j];
            let alpha = if x0 >= 0.0 { -pn } else { pn };
            let vcol = &mut self.v[j * m..(j + 1) * m];
            vcol[..j].fill(0.0);
            vcol[j..].copy_from_slice(&self.r[j * m + j..(j + 1) * m]);
            vcol[j] -= alpha;
            let vv: f64 = vcol[j..].iter().map(|x| x * x).sum();
            self.beta[j] = if vv > 0.0 { 2.0 / vv } else { 0.0 };
            for c in j..k {
                let (beta, vcol) = (self.beta[j], &self.v[j * m..(j + 1) * m]);
                let col = &mut self.r[c * m..(c + 1) * m];
                let s = beta * dot(&vcol[j..], &col[j..]);
                for row in j..m {
                    col[row] -= s * vcol[row];
                }
            }
            self.rank = j + 1;
        }
    }

    /// x <- Q^T x.
    pub fn apply_qt(&self, x: &mut [f64]) {
        let m = self.m;
        for j in 0..self.rank {
            let v = &self.v[j * m + j..(j + 1) * m];
            let s = self.beta[j] * dot(v, &x[j..]);
            for (xi, vi) in x[j..].iter_mut().zip(v) {
                *xi -= s * vi;
            }
        }
    }

    /// x <- Q x.
    pub fn apply_q(&self, x: &mut [f64]) {
        let m = self.m;
        for j in (0..self.rank).rev() {
            let v = &self.v[j * m + j..(j + 1) * m];
            let s = self.beta[j] * dot(v, &x[j..]);
            for (xi, vi) in x[j..].iter_mut().zip(v) {
                *xi -= s * vi;
            }
        }
    }

    /// Given y = Q^T x (length m), writes the basic solution of D w = x in the
    /// least-squares sense: w for independent columns from R, dependent ones 0.
    /// `tmp` has length >= rank.
    pub fn solve_r(&self, y: &[f64], w: &mut [f64], tmp: &mut [f64]) {
        let m = self.m;
        let rk = self.rank;
        for i in (0..rk).rev() {
            let mut s = y[i];
            for j in i + 1..rk {
                s -= self.r[j * m + i] * tmp[j];
            }
            tmp[i] = s / self.r[i * m + i];
        }
        w.fill(0.0);
        for j in 0..rk {
            w[self.perm[j]] = tmp[j];
        }
    }

    /// Solves R^T z = u (u indexed by the pivoted columns 0..rank) in place.
    pub fn solve_rt(&self, u: &mut [f64]) {
        let m = self.m;
        for i in 0..self.rank {
            let mut s = u[i];
            for j in 0..i {
                s -= self.r[i * m + j] * u[j];
            }
            u[i] = s / self.r[i * m + i];
        }
    }
}

/// In-place Cholesky of the lower triangle of a column-major d x d matrix.
/// Returns false when a pivot is not positive (matrix not positive definite).
pub(crate) fn cholesky(a: &mut [f64], d: usize) -> bool {
    for j in 0..d {
        let mut s = a[j * d + j];
        for l in 0..j {
            s -= a[l * d + j] * a[l * d + j];
        }
        if s.is_nan() || s <= 0.0 || s.is_infinite() {
            return false;
        }
        let ljj = s.sqrt();
        a[j * d + j] = ljj;
        for i in j + 1..d {
            let mut s = a[j * d + i];
            for l in 0..j {
                s -= a[l * d + i] * a[l * d + j];
            }
            a[j * d + i] = s / ljj;
        }
    }
    true
}

/// Solves L L^T x = b in place with the factor from [`cholesky`].
pub(crate) fn cholesky_solve(l: &[f64], d: usize, x: &mut [f64]) {
    for i in 0..d {
        let mut s = x[i];
        for j in 0..i {
            s -= l[j * d + i] * x[j];
        }
        x[i] = s / l[i * d + i];
    }
    for i in (0..d).rev() {
        let mut s = x[i];
        for j in i + 1..d {
            s -= l[i * d + j] * x[j];
        }
        x[i] = s / l[i * d + i];
    }
}

#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[inline]
pub(crate) fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// Max-norm that propagates NaN (f64::max would drop it and let a broken
/// iterate pass a convergence test).
#[inline]
pub(crate) fn norm_inf(a: &[f64]) -> f64 {
    a.iter().fold(0.0, |m: f64, x| {
        if x.is_nan() || m.is_nan() {
            f64::NAN
        } else {
            m.max(x.abs())
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn qr_separates_range_and_null_space() {
        // 4 x 3 with the third column = first + second: rank 2.
        let d = [1.0, 2.0, 0.0, -1.0, 0.5, 0.0, 3.0, 1.0, 1.5, 2.0, 3.0, 0.0];
        let mut qr = PivotedQr::default();
        qr.resize(4, 3);
        qr.factor(&d);
        assert_eq!(qr.rank, 2);
        // Null-space basis vectors Q e_j, j >= rank, are orthogonal to every column.
        for j in qr.rank..4 {
            let mut e = [0.0; 4];
            e[j] = 1.0;
            qr.apply_q(&mut e);
            for c in 0..3 {
                assert!(dot(&e, &d[c * 4..c * 4 + 4]).abs() < 1e-14);
            }
        }
        // Q^T Q = I on a vector.
        let mut x = [0.3, -1.0, 2.0, 0.7];
        let x0 = x;
        qr.apply_qt(&mut x);
        qr.apply_q(&mut x);
        for i in 0..4 {
            assert!((x[i] - x0[i]).abs() < 1e-14);
        }
        // A right-hand side in the range is reproduced by the basic solution.
        let w_true = [0.5, -2.0, 0.0];
        let mut b = [0.0; 4];
        for c in 0..3 {
            for row in 0..4 {
                b[row] += d[c * 4 + row] * w_true[c];
            }
        }
        let mut y = b;
        qr.apply_qt(&mut y);
        let mut w = [0.0; 3];
        let mut tmp = [0.0; 3];
        qr.solve_r(&y, &mut w, &mut tmp);
        for row in 0..4 {
            let s: f64 = (0..3).map(|c| d[c * 4 + row] * w[c]).sum();
            assert!((s - b[row]).abs() < 1e-13, "row {row}: {s} vs {}", b[row]);
        }
    }

    #[test]
    fn cholesky_solves_and_rejects_indefinite() {
        let mut a = [4.0, 2.0, 0.0, 2.0, 5.0, 1.0, 0.0, 1.0, 3.0];
        let a0 = a;
        assert!(cholesky(&mut a, 3));
        let mut x = [1.0, 2.0, 3.0];
        cholesky_solve(&a, 3, &mut x);
        for i in 0..3 {
            let s: f64 = (0..3).map(|j| a0[j * 3 + i] * x[j]).sum();
            assert!((s - [1.0, 2.0, 3.0][i]).abs() < 1e-13);
        }
        let mut b = [1.0, 2.0, 2.0, 1.0];
        assert!(!cholesky(&mut b, 2));
    }
}
