//! IF synthesis kernel: satellites summed into a block of complex baseband samples, thermal
//! noise, quantisation.
//!
//! Inputs: per block and satellite a [`SatBlock`] (fixed-point code and carrier phase at the
//! first sample and their per-sample increments, the amplitude times data sign of each code
//! period the block touches); the block's first sample index and a noise key.
//! Outputs: `Complex32` samples in the output format's integer units (quantised).
//! Units: code phase in chips as u64 with 32 fractional bits; carrier phase in cycles as u32
//! (2^32 = one cycle); amplitudes relative to a per-component noise standard deviation of 1.
//!
//! Signal and noise model: satellite i contributes `A_i d_i(t) c_i(t) exp(j 2 pi phi_i(t))` and
//! the noise is complex white Gaussian with variance `sigma^2` per component (I and Q each),
//! i.e. `2 sigma^2` in total spread over the sample rate `fs`. Carrier power is `C = A^2`, the
//! one-sided noise density is `N0 = 2 sigma^2 / fs`, so
//!
//! `C/N0 = A^2 fs / (2 sigma^2)`, `A = sigma sqrt(2 (C/N0) / fs)`.
//!
//! For a real output the real part of a signal of amplitude `sqrt(2) A` is taken with real
//! noise of variance `sigma^2` (C = A^2, N0 = 2 sigma^2 / fs: the same C/N0).
//!
//! Noise: counter-based and deterministic: sample `n` of a stream with key `k` is a function of
//! (k, n) only (a splitmix64 hash giving four 16-bit uniforms per pair of complex samples,
//! mapped through a 4096-entry table of Gaussian quantiles normalised to unit variance, tails
//! truncated at 3.6 sigma), so blocks can be made in any order on any thread with identical
//! bytes.
//!
//! References: C/A code and carrier structure IS-GPS-200 3.2.1.3, 3.3.1.1; Max (1960),
//! "Quantizing for minimum distortion" (optimal uniform step sizes used for the default AGC
//! levels of 2-7 bit quantisers).

use crate::io::SampleFormat;
use crate::signal::{CaCode, CA_CODE_LENGTH};
use crate::special::normal_quantile;
use num_complex::Complex32;

/// log2 of the carrier sin/cos table size.
const CARRIER_TABLE_BITS: u32 = 10;
const CARRIER_TABLE_LEN: usize = 1 << CARRIER_TABLE_BITS;
/// log2 of the Gaussian quantile table size.
const GAUSS_TABLE_BITS: u32 = 12;
const GAUSS_TABLE_LEN: usize = 1 << GAUSS_TABLE_BITS;
/// One chip in the fixed-point code phase (32 fractional bits).
pub const CODE_ONE_CHIP: u64 = 1 << 32;
/// One code period in the fixed-point code phase.
pub const CODE_PERIOD_FP: u64 = CA_CODE_LENGTH as u64 * CODE_ONE_CHIP;
/// Most code periods one block may touch.
pub const MAX_PERIODS_PER_BLOCK: usize = 4;

/// One satellite's parameters over one block.
#[derive(Debug, Clone, Copy)]
pub struct SatBlock {
    /// Code phase at the first sample, chips * 2^32, in [0, 1023 * 2^32).
    pub code_phase_fp: u64,
    /// Code phase increment per sample, chips * 2^32.
    pub code_step_fp: u64,
    /// Carrier phase at the first sample, cycles * 2^32 (wrapping).
    pub carrier_phase_fp: u32,
    /// Carrier phase increment per sample, cycles * 2^32 (wrapping; negative frequencies wrap).
    pub carrier_step_fp: u32,
    /// Amplitude times data sign of the code period in progress at the first sample and of the
    /// following ones.
    pub amplitude: [f32; MAX_PERIODS_PER_BLOCK],
}

/// Tables shared by every block: sin/cos of the carrier and the C/A codes as f32, padded to
/// 1024 entries so that masked indexing needs no bounds check.
pub struct SynthTables {
    carrier: Box<[[f32; 2]; CARRIER_TABLE_LEN]>,
    gauss: Box<[f32; GAUSS_TABLE_LEN]>,
}

/// A C/A code as f32 chips padded to 1024 entries (the last entry is never read).
pub type CodeTable = [f32; 1024];

/// The code of a PRN as a [`CodeTable`].
pub fn code_table(code: &CaCode) -> Box<CodeTable> {
    let mut t = Box::new([0.0f32; 1024]);
    for (o, &c) in t.iter_mut().zip(code.iter()) {
        *o = c as f32;
    }
    t
}

impl SynthTables {
    pub fn new() -> SynthTables {
        let mut carrier = Box::new([[0.0f32; 2]; CARRIER_TABLE_LEN]);
        for (k, e) in carrier.iter_mut().enumerate() {
            // Table entry k holds the phase at the centre of its bin.
            let ph = std::f64::consts::TAU * (k as f64 + 0.5) / CARRIER_TABLE_LEN as f64;
            *e = [ph.cos() as f32, ph.sin() as f32];
        }
        let mut q: Vec<f64> = (0..GAUSS_TABLE_LEN)
            .map(|k| normal_quantile((k as f64 + 0.5) / GAUSS_TABLE_LEN as f64))
            .collect();
        let var = q.iter().map(|x| x * x).sum::<f64>() / GAUSS_TABLE_LEN as f64;
        let norm = var.sqrt();
        for x in q.iter_mut() {
            *x /= norm;
        }
        let mut gauss = Box::new([0.0f32; GAUSS_TABLE_LEN]);
        for (o, x) in gauss.iter_mut().zip(q) {
            *o = x as f32;
        }
        SynthTables { carrier, gauss }
    }

    /// Add one satellite's signal over `out` (the whole block).
    pub fn add_satellite(&self, code: &CodeTable, p: &SatBlock, out: &mut [Complex32]) {
        let mut code_fp = p.code_phase_fp;
        let mut carrier_fp = p.carrier_phase_fp;
        let step = p.code_step_fp.max(1);
        let mut start = 0usize;
        let mut period = 0usize;
        while start < out.len() {
            // Samples before the code phase reaches the end of this period.
            let to_wrap = CODE_PERIOD_FP.saturating_sub(code_fp).div_ceil(step) as usize;
            let end = out.len().min(start + to_wrap);
            let amp = p.amplitude[period.min(MAX_PERIODS_PER_BLOCK - 1)];
            let run = &mut out[start..end];
            if amp != 0.0 {
                add_run(
                    &self.carrier,
                    code,
                    amp,
                    code_fp,
                    step,
                    carrier_fp,
                    p.carrier_step_fp,
                    run,
                );
            }
            let n = (end - start) as u64;
            code_fp += n * step;
            carrier_fp = carrier_fp.wrapping_add(p.carrier_step_fp.wrapping_mul(n as u32));
            if code_fp >= CODE_PERIOD_FP {
                code_fp -= CODE_PERIOD_FP;
                period += 1;
            }
            start = end;
        }
    }

    /// Add complex Gaussian noise of unit variance per component to `out`, whose first sample
    /// is sample `first_sample` of the stream with key `key`. Only the real part gets noise
    /// when `real` is set.
    pub fn add_noise(&self, key: u64, first_sample: u64, real: bool, out: &mut [Complex32]) {
        let g = &self.gauss;
        let shift = 16 - GAUSS_TABLE_BITS;
        let mask = (GAUSS_TABLE_LEN - 1) as u64;
        // One hash per pair of samples, aligned to even stream indices.
        let mut n = first_sample;
        let mut i = 0usize;
        while i < out.len() {
            let h = splitmix(key ^ (n >> 1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            let lanes = [
                (h >> shift) & mask,
                (h >> (16 + shift)) & mask,
                (h >> (32 + shift)) & mask,
                (h >> (48 + shift)) & mask,
            ];
            let odd = (n & 1) as usize;
            for j in odd..2 {
                if i >= out.len() {
                    break;
                }
                out[i].re += g[lanes[2 * j] as usize];
                if !real {
                    out[i].im += g[lanes[2 * j + 1] as usize];
                }
                i += 1;
                n += 1;
            }
        }
    }
}

impl Default for SynthTables {
    fn default() -> Self {
        Self::new()
    }
}

/// The inner loop: one run of samples inside one code period with one amplitude.
#[inline]
#[allow(clippy::too_many_arguments)]
fn add_run(
    carrier: &[[f32; 2]; CARRIER_TABLE_LEN],
    code: &CodeTable,
    amp: f32,
    code_fp: u64,
    code_step: u64,
    carrier_fp: u32,
    carrier_step: u32,
    out: &mut [Complex32],
) {
    let mut c = code_fp;
    let mut ph = carrier_fp;
    for o in out.iter_mut() {
        let chip = code[((c >> 32) as usize) & 1023];
        let cs = carrier[(ph >> (32 - CARRIER_TABLE_BITS)) as usize];
        let a = amp * chip;
        o.re += a * cs[0];
        o.im += a * cs[1];
        c += code_step;
        ph = ph.wrapping_add(carrier_step);
    }
}

/// splitmix64 finaliser (Steele, Lea, Flood 2014): a strong 64-bit mixing function.
#[inline]
pub fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// 1.5 * 2^23: for |v| <= 2^22, `(v + M) - M` is `v` rounded to the nearest integer (ties to
/// even) in IEEE-754 round-to-nearest arithmetic.
const ROUND_MAGIC: f32 = 12_582_912.0;

/// `v` rounded to the nearest integer, ties to even, for |v| <= 2^22 (vectorises).
#[inline(always)]
fn round_nearest(v: f32) -> f32 {
    (v + ROUND_MAGIC) - ROUND_MAGIC
}

/// How samples are mapped to the output format's values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Quantiser {
    /// No quantisation (float formats).
    Float,
    /// Clamp to [min, max], round to the nearest integer (ties to even; native 8/16-bit
    /// formats).
    MidTread { min: f32, max: f32 },
    /// `bits`-bit mid-rise quantiser: levels `scale * (2k + 1)`, |2k + 1| <= 2^bits - 1
    /// (2-bit formats give {-3, -1, 1, 3}; offset-binary cu8 uses scale 0.5).
    MidRise { bits: u8, scale: f32 },
}

impl Quantiser {
    /// The quantiser for `format` with `bits` bits (None: the format's native width).
    /// Returns `Err(reason)` when the format cannot hold `bits`.
    pub fn for_format(format: SampleFormat, bits: Option<u8>) -> Result<Quantiser, String> {
        let native: Option<u8> = match format {
            SampleFormat::Ci8 | SampleFormat::Ri8 | SampleFormat::Cu8 => Some(8),
            SampleFormat::Ci16 | SampleFormat::Ri16 | SampleFormat::Wav => Some(16),
            SampleFormat::R2 | SampleFormat::C2 => Some(2),
            SampleFormat::Cf32 | SampleFormat::Rf32 => None,
        };
        let Some(native) = native else {
            return match bits {
                None => Ok(Quantiser::Float),
                Some(b) => Err(format!(
                    "{format} is a float format; quantisation bits {b} need an integer format"
                )),
            };
        };
        let b = bits.unwrap_or(native);
        if b == 0 || b > native {
            return Err(format!("{format} holds 1 to {native} bits, not {b}"));
        }
        Ok(match (format, b == native) {
            (SampleFormat::R2 | SampleFormat::C2, _) => Quantiser::MidRise {
                bits: 2,
                scale: 1.0,
            },
            (SampleFormat::Cu8, true) => Quantiser::MidRise {
                bits: 8,
                scale: 0.5,
            },
            (SampleFormat::Cu8, false) => Quantiser::MidRise {
                bits: b,
                scale: 0.5,
            },
            (_, true) if native == 8 => Quantiser::MidTread {
                min: -128.0,
                max: 127.0,
            },
            (_, true) => Quantiser::MidTread {
                min: -32768.0,
                max: 32767.0,
            },
            (_, false) => Quantiser::MidRise {
                bits: b,
                scale: 1.0,
            },
        })
    }

    /// Default AGC level: RMS per component (output units) before quantisation. Mid-rise
    /// quantisers use the minimum-distortion step of Max (1960) for Gaussian input; 8-bit
    /// formats put full scale near 5 sigma, 16-bit formats near 8 sigma.
    pub fn default_rms(&self) -> f64 {
        match *self {
            Quantiser::Float => 1.0,
            Quantiser::MidTread { max, .. } if max < 200.0 => 25.0,
            Quantiser::MidTread { .. } => 4000.0,
            Quantiser::MidRise { bits, scale } => {
                // Step (in sigma) of the optimal uniform quantiser, Max (1960) Table II.
                let step_sigma = match bits {
                    1 => 1.596,
                    2 => 0.9957,
                    3 => 0.586,
                    4 => 0.3352,
                    5 => 0.1881,
                    6 => 0.1041,
                    7 => 0.0568,
                    _ => 0.0310,
                };
                2.0 * scale as f64 / step_sigma
            }
        }
    }

    /// Quantise one value. Written without `round`/`floor` (library calls on baseline
    /// x86-64) and without float-to-int casts (saturating in Rust) so that
    /// [`Quantiser::apply_block`] vectorises: values are clamped into range first, then
    /// rounded to the nearest integer (ties to even) by adding and subtracting 1.5 * 2^23.
    #[inline(always)]
    pub fn apply(&self, x: f32) -> f32 {
        match *self {
            Quantiser::Float => x,
            Quantiser::MidTread { min, max } => round_nearest(x.max(min).min(max)),
            Quantiser::MidRise { bits, scale } => {
                let k = (1u32 << (bits - 1)) as f32;
                // floor(y) for y in [-k, k - 1].
                let y = (x / (2.0 * scale)).max(-k).min(k - 1.0);
                let r = round_nearest(y);
                let fl = if r > y { r - 1.0 } else { r };
                scale * (2.0 * fl + 1.0)
            }
        }
    }

    /// Scale by `gain` and quantise a block in place (one loop per quantiser kind, so each
    /// vectorises).
    pub fn apply_block(&self, gain: f32, real: bool, out: &mut [Complex32]) {
        let q = *self;
        let im_gain = if real { 0.0 } else { gain };
        match q {
            Quantiser::Float => {
                for o in out.iter_mut() {
                    o.re *= gain;
                    o.im *= im_gain;
                }
            }
            Quantiser::MidTread { .. } => {
                for o in out.iter_mut() {
                    o.re = q.apply(o.re * gain);
                    o.im = q.apply(o.im * im_gain);
                }
            }
            Quantiser::MidRise { .. } => {
                for o in out.iter_mut() {
                    o.re = q.apply(o.re * gain);
                    o.im = if real { 0.0 } else { q.apply(o.im * gain) };
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signal::{ca_code, Prn};

    #[test]
    fn gaussian_table_has_unit_variance() {
        let t = SynthTables::new();
        let mut out = vec![Complex32::new(0.0, 0.0); 200_000];
        t.add_noise(7, 0, false, &mut out);
        let n = out.len() as f64;
        let mean = out.iter().map(|c| c.re as f64).sum::<f64>() / n;
        let var_re = out.iter().map(|c| (c.re as f64).powi(2)).sum::<f64>() / n;
        let var_im = out.iter().map(|c| (c.im as f64).powi(2)).sum::<f64>() / n;
        let cross = out.iter().map(|c| c.re as f64 * c.im as f64).sum::<f64>() / n;
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var_re - 1.0).abs() < 0.01 && (var_im - 1.0).abs() < 0.01);
        assert!(cross.abs() < 0.01);
        // Adjacent samples uncorrelated.
        let lag = out
            .windows(2)
            .map(|w| w[0].re as f64 * w[1].re as f64)
            .sum::<f64>()
            / n;
        assert!(lag.abs() < 0.01, "{lag}");
    }

    #[test]
    fn noise_is_block_split_invariant() {
        let t = SynthTables::new();
        let mut whole = vec![Complex32::new(0.0, 0.0); 1001];
        t.add_noise(99, 5, false, &mut whole);
        let mut parts = vec![Complex32::new(0.0, 0.0); 1001];
        let (a, b) = parts.split_at_mut(333);
        t.add_noise(99, 5, false, a);
        t.add_noise(99, 5 + 333, false, b);
        assert_eq!(whole, parts);
    }

    #[test]
    fn kernel_matches_direct_evaluation() {
        let t = SynthTables::new();
        let code = ca_code(Prn(3));
        let table = code_table(&code);
        let fs = 4.0e6;
        let cp0 = 1020.3;
        let rate = 1.023e6 * (1.0 + 2e-6) / fs;
        let f_hz = -3210.5;
        let ph0 = 0.3;
        let p = SatBlock {
            code_phase_fp: (cp0 * CODE_ONE_CHIP as f64) as u64,
            code_step_fp: (rate * CODE_ONE_CHIP as f64) as u64,
            carrier_phase_fp: (ph0 * 2f64.powi(32)) as u32,
            carrier_step_fp: ((f_hz / fs).rem_euclid(1.0) * 2f64.powi(32)) as u32,
            amplitude: [1.0, -1.0, 1.0, 1.0],
        };
        let mut out = vec![Complex32::new(0.0, 0.0); 4000];
        t.add_satellite(&table, &p, &mut out);
        for (k, o) in out.iter().enumerate() {
            let cp = cp0 + k as f64 * rate;
            let sign = if cp >= 1023.0 { -1.0 } else { 1.0 };
            let chip = code[(cp as usize) % 1023] as f64 * sign;
            let ph = std::f64::consts::TAU * (ph0 + f_hz * k as f64 / fs);
            // Away from chip edges the chip must match; phase within the table resolution.
            if (cp - cp.round()).abs() > 1e-3 {
                assert!((o.re as f64 - chip * ph.cos()).abs() < 4e-3, "{k}");
                assert!((o.im as f64 - chip * ph.sin()).abs() < 4e-3, "{k}");
            }
        }
    }

    #[test]
    fn quantisers() {
        let q = Quantiser::for_format(SampleFormat::C2, None).unwrap();
        assert_eq!(
            [q.apply(-9.0), q.apply(-0.1), q.apply(0.1), q.apply(2.5)],
            [-3.0, -1.0, 1.0, 3.0]
        );
        let q = Quantiser::for_format(SampleFormat::Ci8, None).unwrap();
        assert_eq!(q.apply(300.0), 127.0);
        assert_eq!(q.apply(-2.6), -3.0);
        for k in -2000..2000 {
            let x = k as f32 * 0.125;
            assert_eq!(q.apply(x), x.round_ties_even().clamp(-128.0, 127.0), "{x}");
        }
        let q4 = Quantiser::for_format(SampleFormat::Ci8, Some(4)).unwrap();
        for k in -400..400 {
            let x = k as f32 * 0.0625;
            let expected = 2.0 * (x / 2.0).floor().clamp(-8.0, 7.0) + 1.0;
            assert_eq!(q4.apply(x), expected, "{x}");
        }
        let q = Quantiser::for_format(SampleFormat::Ci8, Some(3)).unwrap();
        assert_eq!(q.apply(100.0), 7.0);
        assert_eq!(q.apply(2.1), 3.0);
        assert!(Quantiser::for_format(SampleFormat::Cf32, Some(4)).is_err());
        assert!(Quantiser::for_format(SampleFormat::Ci8, Some(9)).is_err());
    }
}
