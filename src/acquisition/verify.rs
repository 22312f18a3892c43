//! Verification dwell of the multiple-dwell detector: the non-coherent power of a few cells
//! around a first-dwell candidate, on fresh samples, in the time domain.
//!
//! Inputs: one block of complex baseband samples starting `lag_stride` samples before a
//! candidate code start (length `N + 2·lag_stride`), the carrier wipe-off ramp of the
//! candidate's Doppler row over the same span, and the PRN's replica of `N` samples (code
//! sampled at the sample rate from chip 0). Outputs: the complex correlations of the three lags
//! `−lag_stride, 0, +lag_stride` over each of [`PARTS`] equal parts of the block, and from them
//! the correlations at [`HYPOTHESES`] Doppler offsets around the row (a piecewise-constant
//! phase correction per part). Units: samples; Doppler offsets in units of the grid step.
//!
//! References: Kaplan & Hegarty, *Understanding GPS* (2nd ed.) 5.3 (verification / multiple
//! dwell search); IS-GPS-200 3.2.1.3 (C/A code).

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

/// `Σ w[i]·c[i]` with eight independent lanes (vectorisable).
#[inline]
fn dot(w: &[Complex32], c: &[f32]) -> Complex32 {
    let mut re = [0.0f32; 8];
    let mut im = [0.0f32; 8];
    let wc = w.chunks_exact(8);
    let cc = c.chunks_exact(8);
    let (wr, cr) = (wc.remainder(), cc.remainder());
    for (wv, cv) in wc.zip(cc) {
        for i in 0..8 {
            re[i] += wv[i].re * cv[i];
            im[i] += wv[i].im * cv[i];
        }
    }
    let mut sum = Complex32::new(re.iter().sum(), im.iter().sum());
    for (a, b) in wr.iter().zip(cr) {
        sum += a * *b;
    }
    sum
}

/// Fill `ramp[m] = e^{-j2π f m / fs}` (f64 recursion, renormalised every 1024 samples).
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
/// `x` and `ramp` hold `replica.len() + 2·stride` samples; `wiped` is scratch of that length.
pub(super) fn accumulate_block(
    x: &[Complex32],
    ramp: &[Complex32],
    replica: &[f32],
    stride: usize,
    phasors: &[[Complex32; PARTS]; 4],
    wiped: &mut [Complex32],
    power: &mut [[f32; LAGS]; 4],
) {
    let n = replica.len();
    let wiped = &mut wiped[..n + 2 * stride];
    for ((w, a), r) in wiped.iter_mut().zip(x).zip(ramp) {
        *w = a * r;
    }
    let bounds: [usize; PARTS + 1] = std::array::from_fn(|q| q * n / PARTS);
    for d in 0..LAGS {
        let off = d * stride;
        let mut parts = [Complex32::new(0.0, 0.0); PARTS];
        for (q, p) in parts.iter_mut().enumerate() {
            let (a, b) = (bounds[q], bounds[q + 1]);
            *p = dot(&wiped[off + a..off + b], &replica[a..b]);
        }
        for (pw, ph) in power.iter_mut().zip(phasors) {
            let y: Complex32 = parts.iter().zip(ph).map(|(p, f)| p * f).sum();
            pw[d] += y.norm_sqr();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dot_matches_scalar_sum() {
        let w: Vec<Complex32> = (0..37)
            .map(|k| Complex32::new(k as f32 * 0.5, 1.0 - k as f32))
            .collect();
        let c: Vec<f32> = (0..37)
            .map(|k| if k % 3 == 0 { 1.0 } else { -1.0 })
            .collect();
        let want: Complex32 = w.iter().zip(&c).map(|(a, b)| a * *b).sum();
        assert!((dot(&w, &c) - want).norm() < 1e-4);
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
        let mut wiped = vec![Complex32::new(0.0, 0.0); n];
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
