//! Special functions shared by the stages: the standard-normal quantile (simulator noise
//! tables), and the Gamma / chi-square survival functions and their inverses (acquisition
//! CFAR thresholds, RAIM residual test; any degrees of freedom, odd included).
//!
//! Inputs/outputs: probabilities in (0, 1), quantiles, shapes and degrees of freedom
//! (dimensionless).
//! References: P. J. Acklam, "An algorithm for computing the inverse normal cumulative
//! distribution function" (2003), rational approximation with relative error < 1.2e-9;
//! Press et al., *Numerical Recipes* (3rd ed.) 6.1-6.2 (Lanczos ln Γ, incomplete gamma function
//! by series and continued fraction); Abramowitz & Stegun 26.4.19 (χ²(ν) survival
//! `= Q(ν/2, x/2)`), 6.5 (incomplete gamma function).

/// Standard normal quantile (Acklam's approximation, relative error < 1.2e-9).
pub fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let p = p.clamp(1e-300, 1.0 - 1e-16);
    let p_low = 0.024_25;
    if p < p_low {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else if p <= 1.0 - p_low {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -normal_quantile(1.0 - p)
    }
}

/// `ln Γ(a)` for `a > 0` (Lanczos approximation, g = 7, 9 terms; relative error ~1e-15).
pub fn ln_gamma(a: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if a < 0.5 {
        // Reflection: Γ(a)Γ(1-a) = π / sin(πa).
        let pi = std::f64::consts::PI;
        return (pi / (pi * a).sin()).ln() - ln_gamma(1.0 - a);
    }
    let a = a - 1.0;
    let mut x = C[0];
    for (i, &c) in C.iter().enumerate().skip(1) {
        x += c / (a + i as f64);
    }
    let t = a + G + 0.5;
    0.5 * (2.0 * std::f64::consts::PI).ln() + (a + 0.5) * t.ln() - t + x.ln()
}

/// `ln Q(a, x)`, the log of the regularised upper incomplete gamma function (the survival
/// function of a Gamma(shape `a`, scale 1) variable), accurate far into the tail: series for
/// `x < a + 1`, Lentz continued fraction otherwise (Numerical Recipes 3rd ed. 6.2).
pub fn gamma_ln_survival(x: f64, a: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let ln_prefix = -x + a * x.ln() - ln_gamma(a);
    if x < a + 1.0 {
        let (mut term, mut sum, mut ap) = (1.0 / a, 1.0 / a, a);
        for _ in 0..10_000 {
            ap += 1.0;
            term *= x / ap;
            sum += term;
            if term.abs() < sum.abs() * 1e-16 {
                break;
            }
        }
        let p = (ln_prefix + sum.ln()).exp();
        (1.0 - p).max(f64::MIN_POSITIVE).ln()
    } else {
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-16 {
                break;
            }
        }
        ln_prefix + h.ln()
    }
}

/// The `x` with `Q(a, x) = p` (bisection on the log survival; `p` in (0, 1)).
pub fn gamma_inverse_survival(p: f64, a: f64) -> f64 {
    let target = p.ln();
    let mut lo = 0.0f64;
    let mut hi = a + 10.0;
    while gamma_ln_survival(hi, a) > target {
        lo = hi;
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if gamma_ln_survival(mid, a) > target {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-12 * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// Survival function `P(X > x)` of chi-square with `dof` degrees of freedom (any `dof > 0`):
/// `Q(dof/2, x/2)` (Abramowitz & Stegun 26.4.19).
pub fn chi2_survival(x: f64, dof: f64) -> f64 {
    gamma_ln_survival(x / 2.0, dof / 2.0).exp()
}

/// The `x` with `P(χ²(dof) > x) = p`, `p` in (0, 1).
pub fn chi2_inverse_survival(p: f64, dof: f64) -> f64 {
    2.0 * gamma_inverse_survival(p, dof / 2.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_quantiles_match_tables() {
        assert!((normal_quantile(0.975) - 1.959_964).abs() < 1e-5);
        assert!((normal_quantile(0.5)).abs() < 1e-12);
        assert!((normal_quantile(1e-5) + 4.264_891).abs() < 1e-4);
    }

    #[test]
    fn closed_forms_for_one_two_and_four_dof() {
        for &x in &[0.1, 1.0, 5.0, 30.0, 200.0] {
            let q2 = chi2_survival(x, 2.0);
            assert!((q2 - (-x / 2.0f64).exp()).abs() <= 1e-12 * q2.max(1e-300));
            let q4 = chi2_survival(x, 4.0);
            let want = (-x / 2.0f64).exp() * (1.0 + x / 2.0);
            assert!((q4 - want).abs() <= 1e-12 * want, "{x}: {q4} {want}");
        }
        // χ²(1) survival at 4 = erfc(√2) = 0.045500263896358 (Abramowitz & Stegun table 7.1).
        let q1 = chi2_survival(4.0, 1.0);
        assert!((q1 / 0.045_500_263_896_358 - 1.0).abs() < 1e-10, "{q1}");
    }

    /// Upper critical values of the chi-square distribution, NIST/SEMATECH e-Handbook of
    /// Statistical Methods, table 1.3.6.7.4 (even and odd ν), and Abramowitz & Stegun
    /// table 26.8 (99.9 % points).
    #[test]
    fn inverse_matches_tables() {
        let cases = [
            (0.05, 10.0, 18.307),
            (0.001, 20.0, 45.315),
            (0.01, 2.0, 9.210),
            (0.001, 1.0, 10.828),
            (0.05, 5.0, 11.070),
            (0.01, 3.0, 11.345),
            (0.001, 4.0, 18.467),
            (0.001, 8.0, 26.124),
            (0.1, 7.0, 12.017),
        ];
        for (p, dof, want) in cases {
            let x = chi2_inverse_survival(p, dof);
            assert!((x - want).abs() < 2e-3, "p {p} dof {dof}: {x} vs {want}");
        }
    }

    #[test]
    fn tiny_probabilities_round_trip() {
        for dof in [1.0, 2.0, 3.0, 20.0, 200.0] {
            for p in [1e-3, 1e-9, 1e-15] {
                let x = chi2_inverse_survival(p, dof);
                let back = chi2_survival(x, dof);
                assert!((back / p - 1.0).abs() < 1e-6, "dof {dof} p {p}: {back}");
            }
        }
    }

    /// Non-integer shape: Q(0.5, x) = erfc(√x); erfc(2) = 4.677734981047266e-3
    /// (Abramowitz & Stegun table 7.1); Γ(0.5) = √π.
    #[test]
    fn half_integer_shape() {
        let q = gamma_ln_survival(4.0, 0.5).exp();
        assert!((q / 4.677_734_981_047_266e-3 - 1.0).abs() < 1e-10, "{q}");
        let lg = ln_gamma(0.5);
        assert!((lg - std::f64::consts::PI.sqrt().ln()).abs() < 1e-13);
        assert!((ln_gamma(11.0) - 3_628_800f64.ln()).abs() < 1e-12);
        let q = gamma_ln_survival(0.3, 0.5).exp();
        let x = gamma_inverse_survival(q, 0.5);
        assert!((x - 0.3).abs() < 1e-9);
    }
}
