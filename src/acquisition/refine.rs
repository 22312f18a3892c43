//! Refinement of a detected peak: sub-sample code offset and residual Doppler.
//!
//! Inputs: the three surface cells around the peak lag (powers), the samples, the coarse
//! Doppler (Hz) and code offset (samples), the C/A code. Outputs: the fractional lag offset and
//! interpolated peak power; the residual Doppler (Hz). Units: samples, Hz.
//!
//! References: the C/A code autocorrelation is a triangle of half-width one chip
//! (IS-GPS-200 3.2.1.3 rectangular chips); Kay, IEEE Trans. ASSP 37 (1989) (frequency from the
//! phase of lag-one products).

use crate::signal::{sample_code_into, CaCode, CA_CHIP_RATE_HZ, CA_CODE_LENGTH, L1_HZ};
use num_complex::{Complex32, Complex64};

/// Fit a symmetric triangle through the amplitudes `√left, √center, √right` (powers at lags
/// −1, 0, +1 samples, `center` the largest). Returns the peak's offset from the centre lag in
/// samples (within ±0.5) and the interpolated peak power.
pub(super) fn triangle_peak(left: f32, center: f32, right: f32) -> (f64, f64) {
    let (l, c, r) = (
        (left.max(0.0) as f64).sqrt(),
        (center.max(0.0) as f64).sqrt(),
        (right.max(0.0) as f64).sqrt(),
    );
    let low = l.min(r);
    let slope = c - low;
    if slope <= 0.0 {
        return (0.0, c * c);
    }
    let delta = ((r - l) / (2.0 * slope)).clamp(-0.5, 0.5);
    let peak = c + slope * delta.abs();
    (delta, peak * peak)
}

/// Like [`triangle_peak`] for three powers of which any may be the largest (sums over two
/// dwells, on the first dwell's peak lag): when a neighbour is larger, the peak lies between
/// it and the centre, and the slope is taken from the centre and the other neighbour (both on
/// the rising side), giving an offset in `[0.5, 1]` samples towards that neighbour.
pub(super) fn triangle_peak_any(left: f32, center: f32, right: f32) -> f64 {
    if center >= left && center >= right {
        return triangle_peak(left, center, right).0;
    }
    let amp = |p: f32| (p.max(0.0) as f64).sqrt();
    let (l, c, r) = (amp(left), amp(center), amp(right));
    let (near, far, sign) = if r > l { (r, l, 1.0) } else { (l, r, -1.0) };
    let slope = c - far;
    if slope <= 0.0 {
        return sign;
    }
    sign * (0.5 + (near - c) / (2.0 * slope)).min(1.0)
}

/// Residual Doppler (Hz) from 1 ms chunks: each chunk (start, relative to `samples[0]`) is
/// correlated with the code replica aligned to a code start at `code_start_samples` after the
/// coarse Doppler wipe-off; the phase of `Σ z_{q+1} z_q^*` over adjacent chunks (starts
/// `chunk_spacing_samples` ± 1 apart) divided by `2π·spacing` is the residual. `None` when no
/// two chunks are adjacent or the sum vanishes.
#[allow(clippy::too_many_arguments)]
pub(super) fn residual_doppler_hz(
    samples: &[Complex32],
    chunk_starts: impl Iterator<Item = usize>,
    chunk_len: usize,
    chunk_spacing_samples: f64,
    fs_hz: f64,
    doppler_hz: f64,
    code_start_samples: f64,
    code: &CaCode,
    replica: &mut [f32],
) -> Option<f64> {
    let chips_per_sample = CA_CHIP_RATE_HZ / fs_hz;
    let code_rate_hz = CA_CHIP_RATE_HZ * (1.0 + doppler_hz / L1_HZ);
    let w = -2.0 * std::f64::consts::PI * doppler_hz / fs_hz;
    let step = Complex64::from_polar(1.0, w);
    let mut prev: Option<(usize, Complex64)> = None;
    let mut sum = Complex64::new(0.0, 0.0);
    let mut pairs = 0usize;
    let replica = &mut replica[..chunk_len];
    for start in chunk_starts {
        let Some(chunk) = samples.get(start..start + chunk_len) else {
            continue;
        };
        let phase = ((start as f64 - code_start_samples) * chips_per_sample)
            .rem_euclid(CA_CODE_LENGTH as f64);
        sample_code_into(code, fs_hz, phase, code_rate_hz, replica);
        let mut rot = Complex64::from_polar(1.0, w * start as f64);
        let mut z = Complex64::new(0.0, 0.0);
        for (k, (x, c)) in chunk.iter().zip(replica.iter()).enumerate() {
            let xc = Complex64::new(x.re as f64, x.im as f64) * (*c as f64);
            z += xc * rot;
            rot *= step;
            if k % 1024 == 1023 {
                rot /= rot.norm();
            }
        }
        if let Some((p_start, p_z)) = prev {
            if ((start - p_start) as f64 - chunk_spacing_samples).abs() <= 1.0 {
                sum += z * p_z.conj();
                pairs += 1;
            }
        }
        prev = Some((start, z));
    }
    if pairs == 0 || sum.norm() == 0.0 {
        return None;
    }
    Some(sum.arg() / (2.0 * std::f64::consts::PI * chunk_spacing_samples / fs_hz))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangle_recovers_offset() {
        for &d in &[-0.4, -0.1, 0.0, 0.2, 0.45] {
            let tri = |x: f64| (1.0 - 0.3 * (x - d).abs()).powi(2) as f32;
            let (delta, peak) = triangle_peak(tri(-1.0), tri(0.0), tri(1.0));
            assert!((delta - d).abs() < 1e-6, "{d}: {delta}");
            assert!((peak - 1.0).abs() < 1e-5);
        }
        for &d in &[-0.9, -0.6, 0.6, 0.8, 1.0] {
            let tri = |x: f64| (1.0 - 0.3 * (x - d).abs()).powi(2) as f32;
            let delta = triangle_peak_any(tri(-1.0), tri(0.0), tri(1.0));
            assert!((delta - d).abs() < 1e-6, "{d}: {delta}");
        }
    }
}
