//! Verification dwell of the multiple-dwell detector: the non-coherent power of a few cells
//! around a first-dwell candidate, on fresh samples, in the time domain; and the cancellation
//! of known strong signals from those samples ([`cancel_known`]).
//!
//! Inputs: one block of complex baseband samples starting `lag_stride` samples before a
//! candidate code start (length `N + 2·lag_stride`), the carrier wipe-off ramp of the
//! candidate's Doppler row over the same span, and the PRN's replica of `N` samples (code
//! sampled at the sample rate from chip 0). Outputs: the complex correlations of the three lags
//! `−lag_stride, 0, +lag_stride` over each of [`PARTS`] equal parts of the block, and from them
//! the correlations at [`HYPOTHESES`] Doppler offsets around the row (a piecewise-constant
//! phase correction per part). Units: samples; Doppler offsets in units of the grid step.
//! Cancellation: a known signal's code, code offset (samples) and Doppler (Hz) in, the
//! samples with its projection removed out.
//!
//! References: Kaplan & Hegarty, *Understanding GPS* (2nd ed.) 5.3 (verification / multiple
//! dwell search); IS-GPS-200 3.2.1.3 (C/A code), 20.3.2 (data bits on code starts); Madhani
//! et al., "Application of successive interference cancellation to the GPS pseudolite
//! near-far problem", IEEE Trans. AES 39 (2003) (cancellation of strong C/A signals).

use num_complex::Complex32;

/// Parts of a block with their own partial correlation (phase resolution of the Doppler
/// hypotheses: the piecewise-constant correction loses `sinc²(δ·T/PARTS)`, under 0.15 dB at
/// `δ = 0.75/(2T)`).
pub(super) const PARTS: usize = 4;
/// Doppler hypotheses per candidate, as offsets from its row in grid steps: they cover
/// ±1 step with at most a quarter step to the nearest one.
pub(super) const HYPOTHESES: [f64; 4] = [-0.75, -0.25, 0.25, 0.75];
/// Lags per candidate (`−stride, 0, +stride`).
pub(super) const LAGS: usize = 3;

/// `Σ a[i]·c[i]` with eight independent lanes (vectorisable).
#[inline(always)]
fn dot_real(a: &[f32], c: &[f32]) -> f32 {
    let mut acc = [0.0f32; 8];
    let ac = a.chunks_exact(8);
    let cc = c.chunks_exact(8);
    let (ar, cr) = (ac.remainder(), cc.remainder());
    for (av, cv) in ac.zip(cc) {
        for i in 0..8 {
            acc[i] += av[i] * cv[i];
        }
    }
    acc.iter().sum::<f32>() + ar.iter().zip(cr).map(|(x, y)| x * y).sum::<f32>()
}

/// Fill `ramp[m] = e^{-j2π f m / fs}` (f64 recursion, renormalised every 1024 samples).
#[inline]
pub(super) fn fill_ramp(doppler_hz: f64, fs_hz: f64, ramp: &mut [Complex32]) {
    let step =
        num_complex::Complex64::from_polar(1.0, -2.0 * std::f64::consts::PI * doppler_hz / fs_hz);
    let mut rot = num_complex::Complex64::new(1.0, 0.0);
    for (m, r) in ramp.iter_mut().enumerate() {
        *r = Complex32::new(rot.re as f32, rot.im as f32);
        rot *= step;
        if m % 1024 == 1023 {
            rot /= rot.norm();
        }
    }
}

/// The phasors `e^{-j2π δ_h t_q}` that move part `q` (centre `t_q`) of a block of `n` samples
/// to Doppler offset `δ_h = HYPOTHESES[h]·step_hz`.
pub(super) fn hypothesis_phasors(step_hz: f64, n: usize, fs_hz: f64) -> [[Complex32; PARTS]; 4] {
    let mut out = [[Complex32::new(0.0, 0.0); PARTS]; 4];
    for (row, &h) in out.iter_mut().zip(HYPOTHESES.iter()) {
        for (q, p) in row.iter_mut().enumerate() {
            let t_s = (q as f64 + 0.5) * (n as f64 / PARTS as f64) / fs_hz;
            let ph = -2.0 * std::f64::consts::PI * h * step_hz * t_s;
            *p = Complex32::new(ph.cos() as f32, ph.sin() as f32);
        }
    }
    out
}

/// Add the powers of one block to `power[h][d]` (hypothesis `h`, lag `d·stride − stride`).
/// `x` and `ramp` hold `replica.len() + 2·stride` samples; `wiped` is scratch of twice that
/// length (the wiped block's real parts, then its imaginary parts, for real dot products).
#[inline(always)]
pub(super) fn accumulate_block(
    x: &[Complex32],
    ramp: &[Complex32],
    replica: &[f32],
    stride: usize,
    phasors: &[[Complex32; PARTS]; 4],
    wiped: &mut [f32],
    power: &mut [[f32; LAGS]; 4],
) {
    let n = replica.len();
    let len = n + 2 * stride;
    let (re, im) = wiped[..2 * len].split_at_mut(len);
    for (((wr, wi), a), r) in re.iter_mut().zip(im.iter_mut()).zip(x).zip(ramp) {
        let w = a * r;
        *wr = w.re;
        *wi = w.im;
    }
    let bounds: [usize; PARTS + 1] = std::array::from_fn(|q| q * n / PARTS);
    for d in 0..LAGS {
        let off = d * stride;
        let mut parts = [Complex32::new(0.0, 0.0); PARTS];
        for (q, p) in parts.iter_mut().enumerate() {
            let (a, b) = (bounds[q], bounds[q + 1]);
            let c = &replica[a..b];
            *p = Complex32::new(
                dot_real(&re[off + a..off + b], c),
                dot_real(&im[off + a..off + b], c),
            );
        }
        for (pw, ph) in power.iter_mut().zip(phasors) {
            let y: Complex32 = parts.iter().zip(ph).map(|(p, f)| p * f).sum();
            pw[d] += y.norm_sqr();
        }
    }
}

/// Most taps per side of the cancellation subspace (see [`cancel_known`]).
pub(super) const MAX_CANCEL_TAPS: usize = 8;

/// Taps per side of the cancellation subspace at `fs_hz`: shifts of whole samples spanning
/// about half a chip, at least one.
pub(super) fn cancel_taps(fs_hz: f64) -> usize {
    ((0.5 * fs_hz / crate::signal::CA_CHIP_RATE_HZ).round() as usize).clamp(1, MAX_CANCEL_TAPS)
}

/// Scratch for [`cancel_known`]: code chips, carrier ramp and the real/imaginary parts of the
/// wiped period and of its projection, each at least one code period plus
/// `2·MAX_CANCEL_TAPS + 1` samples.
pub(super) struct CancelScratch {
    chips: Vec<f32>,
    ramp: Vec<Complex32>,
    re: Vec<f32>,
    im: Vec<f32>,
    proj_re: Vec<f32>,
    proj_im: Vec<f32>,
}

impl CancelScratch {
    /// Buffers for code periods of up to `len` samples.
    pub(super) fn new(len: usize) -> Self {
        let n = len + 2 * MAX_CANCEL_TAPS + 1;
        CancelScratch {
            chips: vec![0.0; n],
            ramp: vec![Complex32::new(0.0, 0.0); n],
            re: vec![0.0; n],
            im: vec![0.0; n],
            proj_re: vec![0.0; n],
            proj_im: vec![0.0; n],
        }
    }
}

/// Remove a known signal from `buf`, which holds samples `lo..lo + buf.len()` of the search
/// (sample 0 is the search's first sample). Over each code period the samples are projected
/// onto the replicas `c(n − τ − l)·e^{j2π f n/fs}`, `l = −L..=L` samples
/// (`L =` [`cancel_taps`]), and the projection is subtracted. The shifted replicas follow a
/// code offset error of a few tenths of a chip and part of the front end's rounding of the
/// chips, so 13-16 dB of the signal goes (what remains are chip edges between samples that
/// whole-sample shifts cannot represent), and with it the cross-correlation it adds to other
/// codes' verification cells. A period holds one data bit (IS-GPS-200 20.3.2: bit edges fall
/// on code starts); the projection's complex amplitudes absorb the carrier phase, so each
/// period's carrier starts at phase 0. `code_offset_samples` is the
/// [`super::AcqResult::code_offset_samples`] convention. Runs the AVX2 build when `avx2`.
#[allow(clippy::too_many_arguments)]
pub(super) fn cancel_known(
    avx2: bool,
    buf: &mut [Complex32],
    lo: usize,
    fs_hz: f64,
    code: &crate::signal::CaCode,
    code_offset_samples: f64,
    doppler_hz: f64,
    scratch: &mut CancelScratch,
) {
    let signal = (code, code_offset_samples, doppler_hz);
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        // SAFETY: the caller detected AVX2 and FMA.
        unsafe { cancel_known_avx2(buf, lo, fs_hz, signal, scratch) };
        return;
    }
    let _ = avx2;
    cancel_known_body(buf, lo, fs_hz, signal, scratch)
}

/// [`cancel_known`] compiled for AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn cancel_known_avx2(
    buf: &mut [Complex32],
    lo: usize,
    fs_hz: f64,
    signal: (&crate::signal::CaCode, f64, f64),
    scratch: &mut CancelScratch,
) {
    cancel_known_body(buf, lo, fs_hz, signal, scratch)
}

#[inline(always)]
fn cancel_known_body(
    buf: &mut [Complex32],
    lo: usize,
    fs_hz: f64,
    (code, code_offset_samples, doppler_hz): (&crate::signal::CaCode, f64, f64),
    scratch: &mut CancelScratch,
) {
    use crate::signal::{sample_code_into, CA_CHIP_RATE_HZ, CA_CODE_PERIOD_S, L1_HZ};
    const M: usize = 2 * MAX_CANCEL_TAPS + 1;
    let taps = cancel_taps(fs_hz);
    let m = 2 * taps + 1;
    let scale = 1.0 + doppler_hz / L1_HZ;
    let period = fs_hz * CA_CODE_PERIOD_S / scale;
    let rate_hz = CA_CHIP_RATE_HZ * scale;
    let hi = lo + buf.len();
    let max_len = (period.ceil() as usize + 1).min(scratch.ramp.len() - 2 * MAX_CANCEL_TAPS);
    // The carrier e^{+j2π f m/fs} over one period from phase 0.
    fill_ramp(-doppler_hz, fs_hz, &mut scratch.ramp[..max_len]);
    let mut start =
        code_offset_samples + ((lo as f64 - code_offset_samples) / period).floor() * period;
    while start < hi as f64 {
        let end = start + period;
        let a = (start.ceil().max(lo as f64)) as usize;
        let b = (end.ceil() as usize).min(hi).min(a + max_len);
        let phase0 = (a as f64 - taps as f64 - start) * rate_hz / fs_hz;
        start = end;
        if b <= a {
            continue;
        }
        let len = b - a;
        // chips[k] is the code at sample a − taps + k; replica `l` (shift l − taps) reads
        // chips[k + 2·taps − l] at sample a + k.
        sample_code_into(
            code,
            fs_hz,
            phase0,
            rate_hz,
            &mut scratch.chips[..len + 2 * taps],
        );
        let c = &scratch.chips[..len + 2 * taps];
        let carrier = &scratch.ramp[..len];
        let x = &mut buf[a - lo..b - lo];
        let (re, im) = (&mut scratch.re[..len], &mut scratch.im[..len]);
        for (((xv, cv), r), i) in x.iter().zip(carrier).zip(re.iter_mut()).zip(im.iter_mut()) {
            let w = xv * cv.conj();
            *r = w.re;
            *i = w.im;
        }
        let shifted = |l: usize| &c[2 * taps - l..2 * taps - l + len];
        let mut z = [Complex32::new(0.0, 0.0); M];
        for (l, zl) in z.iter_mut().enumerate().take(m) {
            *zl = Complex32::new(dot_real(re, shifted(l)), dot_real(im, shifted(l)));
        }
        // Gram matrix of the shifted replicas (Toeplitz over a code period).
        let mut gram = [[0.0f64; M]; M];
        for d in 0..m {
            let g = dot_real(shifted(0), shifted(d)) as f64;
            for l in 0..m - d {
                gram[l][l + d] = g;
                gram[l + d][l] = g;
            }
        }
        let Some(coef) = cholesky_solve(&gram, &z, m) else {
            continue;
        };
        let (pr, pi) = (&mut scratch.proj_re[..len], &mut scratch.proj_im[..len]);
        pr.iter_mut().for_each(|v| *v = 0.0);
        pi.iter_mut().for_each(|v| *v = 0.0);
        for (l, bl) in coef.iter().enumerate().take(m) {
            for ((u, v), &cv) in pr.iter_mut().zip(pi.iter_mut()).zip(shifted(l)) {
                *u += bl.re * cv;
                *v += bl.im * cv;
            }
        }
        for ((((xv, cv), r), i), (u, v)) in x
            .iter_mut()
            .zip(carrier)
            .zip(re.iter())
            .zip(im.iter())
            .zip(pr.iter().zip(pi.iter()))
        {
            *xv = Complex32::new(r - u, i - v) * cv;
        }
    }
}

/// Solve `G·x = z` for the symmetric positive-definite leading `m × m` block of `g` and
/// complex `z` (Cholesky on a fixed-size matrix padded with the identity: no allocation);
/// `None` if that block is not positive definite.
fn cholesky_solve<const M: usize>(
    g: &[[f64; M]; M],
    z: &[Complex32; M],
    m: usize,
) -> Option<[Complex32; M]> {
    use nalgebra::{SMatrix, SVector};
    let a = SMatrix::<f64, M, M>::from_fn(|i, j| match (i < m && j < m, i == j) {
        (true, _) => g[i][j],
        (false, true) => 1.0,
        (false, false) => 0.0,
    });
    let chol = a.cholesky()?;
    let re = chol.solve(&SVector::<f64, M>::from_fn(|i, _| z[i].re as f64));
    let im = chol.solve(&SVector::<f64, M>::from_fn(|i, _| z[i].im as f64));
    Some(std::array::from_fn(|i| {
        Complex32::new(re[i] as f32, im[i] as f32)
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A strong signal plus a weak one of another code, no noise, both band-limited by an
    /// integrate-and-dump front end: cancelling the strong one with its code offset off by 0.3
    /// sample and its Doppler by 3 Hz (as a refined acquisition may be) leaves at most 5 % of
    /// its power (measured 3.4 %; 2.6 % with the exact state: the whole-sample shifts of the
    /// rectangular replica cannot follow the front end's rounding of chip edges that fall
    /// between samples), and the weak one untouched (within 1 %). 13 dB of cancellation is
    /// what matters: a 48 dB-Hz interferer then leaks at most 48 − 13 − 21 = 14 dB-Hz of
    /// cross-correlation, far below the 35 dB-Hz the verification dwell detects.
    #[test]
    fn cancellation_removes_the_known_signal_only() {
        use crate::signal::{ca_code, sample_code_into, Prn, CA_CHIP_RATE_HZ, L1_HZ};
        let fs_hz = 4e6;
        let len = 4000 * 21 + 1234;
        let lo = 5000;
        let synth = |prn: u8, amp: f32, fd: f64, off: f64| -> Vec<Complex32> {
            // Each sample is the mean of the code over its interval (integrate and dump at
            // 16x, a band-limiting front end), so the signal is smooth between samples.
            const OVER: usize = 16;
            let rate = CA_CHIP_RATE_HZ * (1.0 + fd / L1_HZ);
            let mut fine = vec![0.0f32; len * OVER];
            let phase0 = (-off - 0.5 + 0.5 / OVER as f64) * rate / fs_hz;
            sample_code_into(
                &ca_code(Prn(prn)),
                fs_hz * OVER as f64,
                phase0,
                rate,
                &mut fine,
            );
            let c: Vec<f32> = fine
                .chunks_exact(OVER)
                .map(|w| w.iter().sum::<f32>() / OVER as f32)
                .collect();
            c.iter()
                .enumerate()
                .map(|(n, &v)| {
                    // A data bit flip at the code start nearest sample 40 000.
                    let bit = if (n as f64) < off + 10.0 * 4000.0 / (1.0 + fd / L1_HZ) {
                        1.0
                    } else {
                        -1.0
                    };
                    let ph = 2.0 * std::f64::consts::PI * fd * n as f64 / fs_hz + 0.7;
                    Complex32::from_polar(amp * v * bit, ph as f32)
                })
                .collect()
        };
        let strong = synth(7, 1.0, 2345.0, 1234.4);
        let weak = synth(19, 0.1, -1500.0, 321.0);
        let mut buf: Vec<Complex32> = strong
            .iter()
            .zip(&weak)
            .skip(lo)
            .map(|(a, b)| a + b)
            .collect();
        let mut scratch = CancelScratch::new(4001);
        let code = ca_code(Prn(7));
        let avx2 = crate::dsp::kernel::detected_isa() != crate::dsp::kernel::KernelIsa::Portable;
        cancel_known(
            avx2,
            &mut buf,
            lo,
            fs_hz,
            &code,
            1234.1,
            2348.0,
            &mut scratch,
        );
        let residual: f64 = buf
            .iter()
            .zip(weak.iter().skip(lo))
            .map(|(x, w)| (x - w).norm_sqr() as f64)
            .sum::<f64>()
            / buf.len() as f64;
        assert!(residual < 0.05, "residual strong power {residual}");
        let weak_after: Complex32 = buf
            .iter()
            .zip(weak.iter().skip(lo))
            .map(|(x, w)| x * w.conj())
            .sum();
        let weak_power: f32 = weak.iter().skip(lo).map(|w| w.norm_sqr()).sum();
        let ratio = weak_after.norm() / weak_power;
        assert!((ratio - 1.0).abs() < 0.01, "weak signal kept {ratio}");
    }

    #[test]
    fn dot_real_matches_scalar_sum() {
        let a: Vec<f32> = (0..37).map(|k| k as f32 * 0.5 - 3.0).collect();
        let c: Vec<f32> = (0..37)
            .map(|k| if k % 3 == 0 { 1.0 } else { -1.0 })
            .collect();
        let want: f32 = a.iter().zip(&c).map(|(x, y)| x * y).sum();
        assert!((dot_real(&a, &c) - want).abs() < 1e-4);
    }

    /// A tone at `δ` Hz from the row, wiped at the row: the hypothesis nearest `δ` recovers
    /// almost all the power of a correctly wiped block (`N²` for a unit tone).
    #[test]
    fn hypotheses_recover_offset_tone() {
        let (fs_hz, n, step_hz) = (4e6, 4000usize, 500.0);
        let phasors = hypothesis_phasors(step_hz, n, fs_hz);
        let replica = vec![1.0f32; n];
        let mut ramp = vec![Complex32::new(0.0, 0.0); n];
        fill_ramp(1000.0, fs_hz, &mut ramp);
        let mut wiped = vec![0.0f32; 2 * n];
        for (h, &off) in HYPOTHESES.iter().enumerate() {
            let f = 1000.0 + off * step_hz;
            let x: Vec<Complex32> = (0..n)
                .map(|m| {
                    Complex32::from_polar(
                        1.0,
                        (2.0 * std::f64::consts::PI * f * m as f64 / fs_hz) as f32,
                    )
                })
                .collect();
            let mut power = [[0.0f32; LAGS]; 4];
            accumulate_block(&x, &ramp, &replica, 0, &phasors, &mut wiped, &mut power);
            let ratio = power[h][1] as f64 / (n * n) as f64;
            assert!(ratio > 0.96, "hypothesis {h}: {ratio}");
        }
    }
}
