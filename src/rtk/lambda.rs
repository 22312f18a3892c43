//! LAMBDA integer least squares: the best and second-best integer vectors of a float
//! ambiguity vector, the ratio test, the bootstrapped success rate and partial ambiguity
//! resolution.
//!
//! Inputs: float ambiguities `a` (cycles, length n) and their covariance `Q` (cycles^2, n x n,
//! symmetric positive definite, row-major). Outputs: [`IlsSolution`]: the `m` best integer
//! vectors in ascending order of the squared norm `(a - z)^T Q^-1 (a - z)` (cycles^2 over
//! cycles^2, dimensionless), with the decorrelated conditional variances for the success rate.
//! Method: LtDL decomposition `Q = L^T D L` (L unit lower triangular), integer Gauss
//! transformations and permutations (Z-decorrelation, `z = Z^T a`), then a depth-first search
//! in a shrinking ellipsoid (the bound shrinks to the m-th best norm found so far); the
//! candidates are mapped back by `Z^-T` (kept exactly as an integer matrix).
//! References: P. J. G. Teunissen, "The least-squares ambiguity decorrelation adjustment",
//! J. Geodesy 70 (1995); P. de Jonge and C. Tiberius, "The LAMBDA method for integer
//! ambiguity estimation: implementation aspects", LGR-12, Delft 1996; X.-W. Chang, X. Yang,
//! T. Zhou, "MLAMBDA", J. Geodesy 79 (2005) (the search as in RTKLIB 2.4 `lambda.c`);
//! Teunissen, "Success probability of integer GPS ambiguity rounding and bootstrapping",
//! J. Geodesy 72 (1998).

/// Most search steps before giving up (a well-posed GNSS problem takes a few hundred).
const SEARCH_LOOP_MAX: usize = 100_000;

/// Why the integer search could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LambdaError {
    /// `a` and `Q` sizes disagree, n is 0 or `m` is 0.
    #[error("lambda: expected a ({n}) and Q ({rows} x {cols}) of one size n >= 1 and m >= 1 candidates, found m = {m}")]
    Shape {
        n: usize,
        rows: usize,
        cols: usize,
        m: usize,
    },
    /// `Q` is not positive definite (a pivot of the LtDL decomposition is <= 0 or not finite).
    #[error("lambda: Q is not positive definite (pivot {index} = {pivot})")]
    NotPositiveDefinite { index: usize, pivot: f64 },
    /// A value of `a` is not finite or too large to be an integer in f64 (|a| >= 2^52).
    #[error("lambda: float ambiguity {index} = {value} is not a finite value below 2^52")]
    BadFloat { index: usize, value: f64 },
    /// The search did not finish within its step budget.
    #[error("lambda: the search did not converge within {SEARCH_LOOP_MAX} steps")]
    SearchLimit,
}

/// The outcome of an integer least-squares search.
#[derive(Debug, Clone, PartialEq)]
pub struct IlsSolution {
    /// The best `m` integer vectors (each of length n), best first.
    pub candidates: Vec<Vec<f64>>,
    /// Their squared norms (a - z)^T Q^-1 (a - z), ascending.
    pub squared_norms: Vec<f64>,
    /// Conditional variances D of the decorrelated ambiguities (cycles^2), in search order
    /// from the last index to the first.
    pub decorrelated_variances: Vec<f64>,
}

impl IlsSolution {
    /// Ratio of the second-best to the best squared norm (infinite when the best is 0, NaN
    /// with fewer than two candidates).
    pub fn ratio(&self) -> f64 {
        match self.squared_norms.as_slice() {
            [best, second, ..] => {
                if *best > 0.0 {
                    second / best
                } else {
                    f64::INFINITY
                }
            }
            _ => f64::NAN,
        }
    }

    /// Bootstrapped success rate of the decorrelated ambiguities (see [`bootstrap_success`]).
    pub fn success_rate(&self) -> f64 {
        bootstrap_success(&self.decorrelated_variances)
    }
}

/// A square matrix stored column-major (`(i, j)` at `i + j * n`), the layout the algorithm
/// is written in.
#[derive(Debug, Clone)]
struct Square {
    n: usize,
    v: Vec<f64>,
}

impl Square {
    fn zeros(n: usize) -> Square {
        Square {
            n,
            v: vec![0.0; n * n],
        }
    }
    fn identity(n: usize) -> Square {
        let mut s = Square::zeros(n);
        for i in 0..n {
            s.v[i + i * n] = 1.0;
        }
        s
    }
    #[inline]
    fn at(&self, i: usize, j: usize) -> f64 {
        self.v[i + j * self.n]
    }
    #[inline]
    fn at_mut(&mut self, i: usize, j: usize) -> &mut f64 {
        &mut self.v[i + j * self.n]
    }
}

/// The decorrelated problem: `z = Z^T a` with `Z^T Q Z = L^T D L`, and `Z^-1` exactly.
#[derive(Debug, Clone)]
pub struct Decorrelated {
    n: usize,
    l: Square,
    /// Conditional variances, cycles^2.
    pub d: Vec<f64>,
    /// Z (integer entries, unimodular).
    z: Square,
    /// Z^-1 (integer entries), kept by the same transformations.
    z_inv: Square,
    /// The decorrelated float ambiguities Z^T a.
    pub z_float: Vec<f64>,
}

/// `round` as the search uses it (halves up).
#[inline]
fn round_half_up(x: f64) -> f64 {
    (x + 0.5).floor()
}

/// Sign for the zig-zag enumeration: -1 for x <= 0, +1 otherwise.
#[inline]
fn sgn(x: f64) -> f64 {
    if x <= 0.0 {
        -1.0
    } else {
        1.0
    }
}

/// LtDL decomposition of the row-major symmetric `q` (n x n): Q = L^T diag(D) L.
fn ltdl(n: usize, q: &[f64]) -> Result<(Square, Vec<f64>), LambdaError> {
    let mut a = Square::zeros(n);
    for i in 0..n {
        for j in 0..n {
            *a.at_mut(i, j) = q[i * n + j];
        }
    }
    let mut l = Square::zeros(n);
    let mut d = vec![0.0; n];
    for i in (0..n).rev() {
        d[i] = a.at(i, i);
        if d[i].is_nan() || d[i] <= 0.0 || !d[i].is_finite() {
            return Err(LambdaError::NotPositiveDefinite {
                index: i,
                pivot: d[i],
            });
        }
        let s = d[i].sqrt();
        for j in 0..=i {
            *l.at_mut(i, j) = a.at(i, j) / s;
        }
        for j in 0..i {
            for k in 0..=j {
                let v = l.at(i, k) * l.at(i, j);
                *a.at_mut(j, k) -= v;
            }
        }
        let lii = l.at(i, i);
        for j in 0..=i {
            *l.at_mut(i, j) /= lii;
        }
    }
    Ok((l, d))
}

impl Decorrelated {
    /// Decompose and decorrelate `(a, q)` (q row-major n x n).
    pub fn new(a: &[f64], q: &[f64]) -> Result<Decorrelated, LambdaError> {
        let n = a.len();
        if n == 0 || q.len() != n * n {
            return Err(LambdaError::Shape {
                n,
                rows: (q.len() as f64).sqrt() as usize,
                cols: (q.len() as f64).sqrt() as usize,
                m: 2,
            });
        }
        if let Some((index, &value)) = a
            .iter()
            .enumerate()
            .find(|(_, v)| !v.is_finite() || v.abs() >= 4.5e15)
        {
            return Err(LambdaError::BadFloat { index, value });
        }
        let (l, d) = ltdl(n, q)?;
        let mut s = Decorrelated {
            n,
            l,
            d,
            z: Square::identity(n),
            z_inv: Square::identity(n),
            z_float: Vec::new(),
        };
        let z = s.reduce();
        s.z = z.clone();
        // z_float = Z^T a.
        s.z_float = (0..n)
            .map(|j| (0..n).map(|k| z.at(k, j) * a[k]).sum())
            .collect();
        Ok(s)
    }

    /// Integer Gauss transformation of column j by row i (L(i, j) made |.| <= 1/2).
    fn gauss(&mut self, z: &mut Square, i: usize, j: usize) {
        let n = self.n;
        let mu = round_half_up(self.l.at(i, j));
        if mu != 0.0 {
            for k in i..n {
                let v = mu * self.l.at(k, i);
                *self.l.at_mut(k, j) -= v;
            }
            for k in 0..n {
                let v = mu * z.at(k, i);
                *z.at_mut(k, j) -= v;
                // Z' = Z (I - mu e_i e_j^T) => Z'^-1 = (I + mu e_i e_j^T) Z^-1: row i += mu row j.
                let w = mu * self.z_inv.at(j, k);
                *self.z_inv.at_mut(i, k) += w;
            }
        }
    }

    /// Permutation of j and j+1 with the new conditional variance `del`.
    fn perm(&mut self, z: &mut Square, j: usize, del: f64) {
        let n = self.n;
        let eta = self.d[j] / del;
        let lam = self.d[j + 1] * self.l.at(j + 1, j) / del;
        self.d[j] = eta * self.d[j + 1];
        self.d[j + 1] = del;
        for k in 0..j {
            let a0 = self.l.at(j, k);
            let a1 = self.l.at(j + 1, k);
            *self.l.at_mut(j, k) = -self.l.at(j + 1, j) * a0 + a1;
            *self.l.at_mut(j + 1, k) = eta * a0 + lam * a1;
        }
        *self.l.at_mut(j + 1, j) = lam;
        for k in j + 2..n {
            self.l.v.swap(k + j * n, k + (j + 1) * n);
        }
        for k in 0..n {
            z.v.swap(k + j * n, k + (j + 1) * n);
            // Z' = Z P => Z'^-1 = P Z^-1: swap rows j and j+1.
            self.z_inv.v.swap(j + k * n, j + 1 + k * n);
        }
    }

    /// Z-decorrelation (de Jonge & Tiberius 1996, section 3.5); returns Z.
    fn reduce(&mut self) -> Square {
        let n = self.n;
        let mut z = Square::identity(n);
        if n < 2 {
            return z;
        }
        let mut j = n as isize - 2;
        let mut k = n as isize - 2;
        while j >= 0 {
            let ju = j as usize;
            if j <= k {
                for i in ju + 1..n {
                    self.gauss(&mut z, i, ju);
                }
            }
            let lj = self.l.at(ju + 1, ju);
            let del = self.d[ju] + lj * lj * self.d[ju + 1];
            if del + 1e-6 < self.d[ju + 1] {
                self.perm(&mut z, ju, del);
                k = j;
                j = n as isize - 2;
            } else {
                j -= 1;
            }
        }
        z
    }

    /// The `m` best integer vectors of the trailing `p` decorrelated ambiguities
    /// (indices n-p..n), in the decorrelated space, with their squared norms, ascending.
    fn search_tail(&self, p: usize, m: usize) -> Result<(Vec<Vec<f64>>, Vec<f64>), LambdaError> {
        let n = self.n;
        let off = n - p;
        let l = |i: usize, j: usize| self.l.at(off + i, off + j);
        let d = &self.d[off..];
        let zs = &self.z_float[off..];
        let mut s_mat = vec![0.0; p * p];
        let mut dist = vec![0.0; p];
        let mut zb = vec![0.0; p];
        let mut z = vec![0.0; p];
        let mut step = vec![0.0; p];
        let mut found: Vec<(Vec<f64>, f64)> = Vec::with_capacity(m);
        let mut imax = 0usize;
        let mut maxdist = f64::INFINITY;
        let mut k = p - 1;
        dist[k] = 0.0;
        zb[k] = zs[k];
        z[k] = round_half_up(zb[k]);
        let mut y = zb[k] - z[k];
        step[k] = sgn(y);
        let mut finished = false;
        for _ in 0..SEARCH_LOOP_MAX {
            let newdist = dist[k] + y * y / d[k];
            if newdist < maxdist {
                if k != 0 {
                    k -= 1;
                    dist[k] = newdist;
                    for i in 0..=k {
                        s_mat[k + i * p] =
                            s_mat[k + 1 + i * p] + (z[k + 1] - zb[k + 1]) * l(k + 1, i);
                    }
                    zb[k] = zs[k] + s_mat[k + k * p];
                    z[k] = round_half_up(zb[k]);
                    y = zb[k] - z[k];
                    step[k] = sgn(y);
                } else {
                    if found.len() < m {
                        if found.is_empty() || newdist > found[imax].1 {
                            imax = found.len();
                        }
                        found.push((z.clone(), newdist));
                    } else {
                        if newdist < found[imax].1 {
                            found[imax] = (z.clone(), newdist);
                            imax = (0..m)
                                .max_by(|&a, &b| found[a].1.total_cmp(&found[b].1))
                                .unwrap_or(0);
                        }
                        maxdist = found[imax].1;
                    }
                    z[0] += step[0];
                    y = zb[0] - z[0];
                    step[0] = -step[0] - sgn(step[0]);
                }
            } else if k == p - 1 {
                finished = true;
                break;
            } else {
                k += 1;
                z[k] += step[k];
                y = zb[k] - z[k];
                step[k] = -step[k] - sgn(step[k]);
            }
        }
        if !finished {
            return Err(LambdaError::SearchLimit);
        }
        found.sort_by(|a, b| a.1.total_cmp(&b.1));
        Ok(found.into_iter().unzip())
    }

    /// Map a decorrelated integer vector (full length n) back: `Z^-T z`.
    fn back(&self, z: &[f64]) -> Vec<f64> {
        let n = self.n;
        (0..n)
            .map(|i| (0..n).map(|k| self.z_inv.at(k, i) * z[k]).sum())
            .collect()
    }

    /// Column k of Z: the coefficients of decorrelated ambiguity `z_k = sum_i Z(i, k) a_i`.
    fn z_column(&self, k: usize) -> Vec<f64> {
        (0..self.n).map(|i| self.z.at(i, k)).collect()
    }
}

/// The `m` best integer vectors of `a` (cycles) with covariance `q` (row-major n x n).
pub fn lambda(a: &[f64], q: &[f64], m: usize) -> Result<IlsSolution, LambdaError> {
    let n = a.len();
    if m == 0 || n == 0 || q.len() != n * n {
        let side = (q.len() as f64).sqrt() as usize;
        return Err(LambdaError::Shape {
            n,
            rows: side,
            cols: side,
            m,
        });
    }
    let dec = Decorrelated::new(a, q)?;
    let (cands, norms) = dec.search_tail(n, m)?;
    Ok(IlsSolution {
        candidates: cands.iter().map(|z| dec.back(z)).collect(),
        squared_norms: norms,
        decorrelated_variances: dec.d.clone(),
    })
}

/// Standard normal cumulative distribution (erfc by the Chebyshev fit of Numerical Recipes
/// 6.2, fractional error < 1.2e-7).
pub fn normal_cdf(x: f64) -> f64 {
    let z = (x / std::f64::consts::SQRT_2).abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87
                                        + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    if x >= 0.0 {
        1.0 - 0.5 * r
    } else {
        0.5 * r
    }
}

/// Bootstrapped success rate prod_i (2 Phi(1 / (2 sqrt(D_i))) - 1) of conditional variances
/// `d` (cycles^2) (Teunissen 1998): a lower bound of the integer least-squares success rate.
pub fn bootstrap_success(d: &[f64]) -> f64 {
    d.iter()
        .map(|&di| 2.0 * normal_cdf(0.5 / di.max(1e-300).sqrt()) - 1.0)
        .product()
}

/// Settings of the validated (partial) ambiguity resolution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArConfig {
    /// Ratio of the second-best to the best squared norm a fix must reach (default 3).
    pub ratio_threshold: f64,
    /// Bootstrapped success rate the full set must reach besides the ratio test (default 0:
    /// the ratio test alone decides, as in RTKLIB; the bootstrapped rate is a lower bound
    /// and is pessimistic for the first epochs of an L1-only float solution).
    pub min_success_rate_full: f64,
    /// Bootstrapped success rate a partial set must reach before it is searched (default
    /// 0.999).
    pub min_success_rate: f64,
    /// Fewest ambiguities a partial fix may hold (default 4).
    pub min_fixed: usize,
}

impl Default for ArConfig {
    fn default() -> Self {
        ArConfig {
            ratio_threshold: 3.0,
            min_success_rate_full: 0.0,
            min_success_rate: 0.999,
            min_fixed: 4,
        }
    }
}

/// A validated fix of some linear combinations of the ambiguities: `rows[k] . a = values[k]`
/// (integers). With a full fix `rows` are the decorrelating combinations of all ambiguities.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidatedFix {
    /// Combinations fixed, each of length n (integer coefficients).
    pub rows: Vec<Vec<f64>>,
    /// Their integer values, cycles.
    pub values: Vec<f64>,
    /// The fixed ambiguities themselves when all n are fixed (full fix), else `None`.
    pub full: Option<Vec<f64>>,
    /// Ratio of the second-best to the best norm of the set fixed.
    pub ratio: f64,
    /// Bootstrapped success rate of the set fixed.
    pub success_rate: f64,
}

/// The outcome of [`resolve`]: a validated fix, or the best ratio reached without one.
#[derive(Debug, Clone, PartialEq)]
pub enum ArOutcome {
    Fixed(ValidatedFix),
    /// No (sub)set passed; `ratio` of the full set (NaN if it could not be searched).
    Float {
        ratio: f64,
    },
}

/// Validated ambiguity resolution with partial fixing: the full set is searched first and
/// fixed when its ratio passes (and its success rate reaches `min_success_rate_full`); if not,
/// the largest trailing subset of the
/// decorrelated ambiguities whose bootstrapped success rate reaches `min_success_rate` is
/// searched and fixed if its ratio passes (Teunissen, Joosten, Tiberius, "A comparison of
/// TCAR, CIR and LAMBDA GNSS ambiguity resolution", ION GPS 2002: PAR on the decorrelated
/// ambiguities).
pub fn resolve(a: &[f64], q: &[f64], config: &ArConfig) -> Result<ArOutcome, LambdaError> {
    let n = a.len();
    if n == 0 {
        return Ok(ArOutcome::Float { ratio: f64::NAN });
    }
    let dec = Decorrelated::new(a, q)?;
    let full_ratio;
    {
        let sr = bootstrap_success(&dec.d);
        let (cands, norms) = dec.search_tail(n, 2)?;
        full_ratio = ratio_of(&norms);
        if full_ratio >= config.ratio_threshold && sr >= config.min_success_rate_full {
            let rows: Vec<Vec<f64>> = (0..n).map(|k| dec.z_column(k)).collect();
            return Ok(ArOutcome::Fixed(ValidatedFix {
                rows,
                values: cands[0].clone(),
                full: Some(dec.back(&cands[0])),
                ratio: full_ratio,
                success_rate: sr,
            }));
        }
    }
    // Largest trailing subset with enough success rate.
    let mut p = n - 1;
    while p >= config.min_fixed.max(1) {
        let sr = bootstrap_success(&dec.d[n - p..]);
        if sr >= config.min_success_rate {
            let (cands, norms) = dec.search_tail(p, 2)?;
            let ratio = ratio_of(&norms);
            if ratio >= config.ratio_threshold {
                let rows: Vec<Vec<f64>> = (n - p..n).map(|k| dec.z_column(k)).collect();
                return Ok(ArOutcome::Fixed(ValidatedFix {
                    rows,
                    values: cands[0].clone(),
                    full: None,
                    ratio,
                    success_rate: sr,
                }));
            }
            break;
        }
        p -= 1;
    }
    Ok(ArOutcome::Float { ratio: full_ratio })
}

fn ratio_of(norms: &[f64]) -> f64 {
    match norms {
        [b, s, ..] if *b > 0.0 => s / b,
        [_, _, ..] => f64::INFINITY,
        _ => f64::NAN,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn textbook_case() {
        // de Jonge & Tiberius (1996): best (5, 3, 4), second (6, 4, 4).
        let a = [5.45, 3.10, 2.97];
        let q = [
            6.290, 5.978, 0.544, 5.978, 6.292, 2.340, 0.544, 2.340, 6.288,
        ];
        let s = lambda(&a, &q, 2).unwrap();
        assert_eq!(s.candidates[0], vec![5.0, 3.0, 4.0]);
        assert_eq!(s.candidates[1], vec![6.0, 4.0, 4.0]);
        assert!(s.squared_norms[0] <= s.squared_norms[1]);
    }

    #[test]
    fn not_positive_definite_is_an_error() {
        let q = [1.0, 2.0, 2.0, 1.0];
        assert!(matches!(
            lambda(&[0.1, 0.2], &q, 2),
            Err(LambdaError::NotPositiveDefinite { .. })
        ));
    }

    #[test]
    fn success_rate_of_precise_ambiguities_is_one() {
        assert!(bootstrap_success(&[1e-4; 5]) > 0.999_999);
        let one = bootstrap_success(&[0.25]);
        // 2 Phi(1) - 1 = 0.682689.
        assert!((one - 0.682_689).abs() < 1e-5, "{one}");
    }

    #[test]
    fn partial_fix_keeps_the_precise_ambiguities() {
        // Three precise ambiguities and one very poor one.
        let a = [3.02, -1.97, 7.01, 0.5];
        let mut q = vec![0.0; 16];
        for i in 0..3 {
            q[i * 4 + i] = 1e-3;
        }
        q[15] = 4.0;
        let cfg = ArConfig {
            min_fixed: 3,
            ..Default::default()
        };
        match resolve(&a, &q, &cfg).unwrap() {
            ArOutcome::Fixed(f) => {
                assert!(f.full.is_none());
                assert_eq!(f.rows.len(), 3);
                for (r, v) in f.rows.iter().zip(&f.values) {
                    let comb: f64 = r.iter().zip(&a).map(|(c, x)| c * x).sum();
                    assert!((comb - v).abs() < 0.1, "{comb} vs {v}");
                    assert_eq!(r[3], 0.0);
                }
            }
            other => panic!("expected a partial fix, got {other:?}"),
        }
    }
}
