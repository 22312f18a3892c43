//! The inner loops: code replica synthesis from a chip table and the carrier wipe-off plus
//! early/prompt/late/noise multiply-accumulate.
//!
//! Inputs: a contiguous slice of complex baseband samples, a code replica (f32 +-1 per
//! sample, with `tap` extra samples either side), the carrier phase and step in 2^-32 cycle.
//! Outputs: four complex sums (early, prompt, late, noise). Units: the sums are in input
//! sample units (no normalisation).
//!
//! Early and late are the prompt replica shifted by `tap` whole samples (early leads: code
//! phase at a later sample), so the early-prompt offset is `tap * code_rate / fs` chips.
//!
//! Code replica: [`CodeWindows`] holds, for every chip position, the sign bits of the next 32
//! chips; the replica of 8 or 16 consecutive samples is one window load plus a per-lane shift
//! by the lane's chip offset, computed from the exact Q16.48 code phase (so the chip of every
//! sample is the integer part of the exact fixed-point phase, whatever the block splits).
//!
//! Carrier replica: `exp(-j 2 pi phase)` of sample `k0 + i` is the phasor of the base phase
//! at `k0` (odd Taylor polynomial of degree 9 on a quarter-cycle, error below 4e-6, from the
//! NCO's integer phase) times the phasor of `i * step` (same polynomial, once per call), for
//! `i` in `0..4 * LANES`: one complex multiply per sample, no recurrence, so nothing drifts.
//!
//! The loops work on fixed-width lane arrays so the compiler vectorises them (no branches, no
//! gathers); an AVX2+FMA and an AVX-512 build of the same body (with an AVX2-intrinsics
//! replica fill) are chosen at run time with `is_x86_feature_detected!`; the portable build
//! uses the same arithmetic without FMA.
//!
//! References: Kaplan & Hegarty, 3rd ed., section 8.3 (correlator architecture); Abramowitz
//! & Stegun 4.3.65 (sine series).

use num_complex::Complex32;

/// sin and cos of 2 pi x for x in [-0.25, 0.25] via the sine series to x^9 (A&S 4.3.65).
#[inline(always)]
fn sin_quarter(z: f32) -> f32 {
    const C1: f32 = std::f32::consts::TAU;
    const C3: f32 = -41.341_7;
    const C5: f32 = 81.605_25;
    const C7: f32 = -76.705_86;
    const C9: f32 = 42.058_693;
    let w = z * z;
    z * (C1 + w * (C3 + w * (C5 + w * (C7 + w * C9))))
}

/// (sin, cos) of 2 pi * phase / 2^32.
#[inline(always)]
pub fn sincos_turns(phase: u32) -> (f32, f32) {
    let u = (phase as i32) as f32 * (1.0 / 4_294_967_296.0);
    let a = u.abs();
    let zs = (0.25 - (a - 0.25).abs()).copysign(u);
    let zc = 0.25 - a;
    (sin_quarter(zs), sin_quarter(zc))
}

/// Early, prompt, late and noise sums of one segment.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SegmentSums {
    pub early: Complex32,
    pub prompt: Complex32,
    pub late: Complex32,
    pub noise: Complex32,
}

/// Fill `out[i]` with the chip of the sample `i - tap` from a padded chip table.
///
/// `table[j + pad]` holds chip `j` for `j` in `-pad..1023 + pad` (wrapped), and the table
/// length is a power of two (the index is masked, so no bounds checks). `start_q48` is the
/// code phase (Q16.48 chips) of sample `-tap` and may be negative.
#[inline]
pub fn fill_replica(table: &[f32], pad: i64, start_q48: i64, step_q48: i64, out: &mut [f32]) {
    debug_assert!(table.len().is_power_of_two());
    let mask = table.len() - 1;
    for (i, o) in out.iter_mut().enumerate() {
        let ph = start_q48 + i as i64 * step_q48;
        *o = table[(((ph >> 48) + pad) as usize) & mask];
    }
}

/// [`fill_replica`] for two tables of the same length at once (prompt and noise codes share
/// the chip index).
#[inline]
pub fn fill_replica_pair(
    tables: (&[f32], &[f32]),
    pad: i64,
    start_q48: i64,
    step_q48: i64,
    out: (&mut [f32], &mut [f32]),
) {
    let (ta, tb) = tables;
    assert!(ta.len().is_power_of_two() && ta.len() == tb.len());
    let mask = ta.len() - 1;
    let (oa, ob) = out;
    for (i, (a, b)) in oa.iter_mut().zip(ob.iter_mut()).enumerate() {
        let ph = start_q48 + i as i64 * step_q48;
        let j = (((ph >> 48) + pad) as usize) & mask;
        *a = ta[j];
        *b = tb[j];
    }
}

/// `a * b + c`, fused (one rounding, one instruction) in the builds compiled with FMA, plain
/// multiply-add in the portable build (where `mul_add` would be a libm call).
#[inline(always)]
fn madd<const FMA: bool>(a: f32, b: f32, c: f32) -> f32 {
    if FMA {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// Lane vectors sharing one carrier base phasor.
const CARRIER_SUB: usize = 4;

/// Carrier wipe-off and E/P/L/noise multiply-accumulate over a precomputed replica.
///
/// The carrier of sample `k0 + j` (`k0` a multiple of `CARRIER_SUB * LANES`) is the base
/// phasor at `k0` (polynomial from the integer phase) times a rotation by `j * step` (also
/// from the integer phase, once per call): one complex multiply per sample, no recurrence, so
/// no error builds up along the segment.
#[inline(always)]
fn body<const LANES: usize, const FMA: bool>(
    x: &[Complex32],
    rep: &[f32],
    nrep: &[f32],
    tap: usize,
    ph0: u32,
    step: u32,
) -> SegmentSums {
    let n = x.len();
    assert!(rep.len() >= n + 2 * tap && nrep.len() >= n + 2 * tap);
    let early = &rep[2 * tap..2 * tap + n];
    let prompt = &rep[tap..tap + n];
    let late = &rep[..n];
    let noise = &nrep[tap..tap + n];
    let mut acc = [[0.0f32; LANES]; 8];
    let full = n / (CARRIER_SUB * LANES) * (CARRIER_SUB * LANES);
    let mut rot_c = [[0.0f32; LANES]; CARRIER_SUB];
    let mut rot_s = [[0.0f32; LANES]; CARRIER_SUB];
    for q in 0..CARRIER_SUB {
        for j in 0..LANES {
            let (s, c) = sincos_turns(((q * LANES + j) as u32).wrapping_mul(step));
            rot_s[q][j] = s;
            rot_c[q][j] = c;
        }
    }
    let chunk_step = ((CARRIER_SUB * LANES) as u32).wrapping_mul(step);
    let mut ph_base = ph0;
    let mut k0 = 0usize;
    while k0 < full {
        let (sb, cb) = sincos_turns(ph_base);
        for q in 0..CARRIER_SUB {
            let k = k0 + q * LANES;
            let xs = &x[k..k + LANES];
            let es = &early[k..k + LANES];
            let ps = &prompt[k..k + LANES];
            let ls = &late[k..k + LANES];
            let ns = &noise[k..k + LANES];
            let (rc, rs) = (&rot_c[q], &rot_s[q]);
            for j in 0..LANES {
                let c = madd::<FMA>(cb, rc[j], -(sb * rs[j]));
                let s = madd::<FMA>(sb, rc[j], cb * rs[j]);
                let br = madd::<FMA>(xs[j].re, c, xs[j].im * s);
                let bi = madd::<FMA>(xs[j].im, c, -(xs[j].re * s));
                acc[0][j] = madd::<FMA>(br, es[j], acc[0][j]);
                acc[1][j] = madd::<FMA>(bi, es[j], acc[1][j]);
                acc[2][j] = madd::<FMA>(br, ps[j], acc[2][j]);
                acc[3][j] = madd::<FMA>(bi, ps[j], acc[3][j]);
                acc[4][j] = madd::<FMA>(br, ls[j], acc[4][j]);
                acc[5][j] = madd::<FMA>(bi, ls[j], acc[5][j]);
                acc[6][j] = madd::<FMA>(br, ns[j], acc[6][j]);
                acc[7][j] = madd::<FMA>(bi, ns[j], acc[7][j]);
            }
        }
        ph_base = ph_base.wrapping_add(chunk_step);
        k0 += CARRIER_SUB * LANES;
    }
    let mut tot = [0.0f32; 8];
    for (t, a) in tot.iter_mut().zip(acc.iter()) {
        *t = a.iter().sum();
    }
    for k in full..n {
        let (s, c) = sincos_turns(ph0.wrapping_add((k as u32).wrapping_mul(step)));
        let br = x[k].re * c + x[k].im * s;
        let bi = x[k].im * c - x[k].re * s;
        tot[0] += br * early[k];
        tot[1] += bi * early[k];
        tot[2] += br * prompt[k];
        tot[3] += bi * prompt[k];
        tot[4] += br * late[k];
        tot[5] += bi * late[k];
        tot[6] += br * noise[k];
        tot[7] += bi * noise[k];
    }
    SegmentSums {
        early: Complex32::new(tot[0], tot[1]),
        prompt: Complex32::new(tot[2], tot[3]),
        late: Complex32::new(tot[4], tot[5]),
        noise: Complex32::new(tot[6], tot[7]),
    }
}

/// Sign-bit windows of a +-1 code: `bits[p]` bit `k` is set when chip `p - pad + k` (taken
/// modulo 1023) is -1, for `k` in 0..32. Built once per channel; the replica of a run of up
/// to 16 samples is then one window load and a per-lane shift (no gathers).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CodeWindows {
    bits: Vec<u32>,
    pad: i64,
}

/// Window positions per code (a power of two covering 1023 chips plus padding).
const WINDOW_TABLE_LEN: usize = 2048;
/// Chips of padding before chip 0 (the replica starts up to `tap` samples early).
const WINDOW_PAD: i64 = 16;
/// Q16.48 fractional mask.
const FRAC_MASK_Q48: i64 = (1i64 << 48) - 1;
/// Lanes of the replica fill: 16 samples per window, so a window needs 16 chips as long as
/// the code step is below one chip per sample (any sample rate above 1.023 MHz).
const FILL_LANES: usize = 16;

impl CodeWindows {
    /// Windows of `chips` (+1/-1, length 1023) rotated left by `offset` chips.
    pub fn new(chips: &[i8], offset: usize) -> Self {
        let len = chips.len() as i64;
        let bits = (0..WINDOW_TABLE_LEN as i64)
            .map(|p| {
                (0..32).fold(0u32, |w, k| {
                    let chip = (p - WINDOW_PAD + k + offset as i64).rem_euclid(len);
                    w | (((chips[chip as usize] < 0) as u32) << k)
                })
            })
            .collect();
        CodeWindows {
            bits,
            pad: WINDOW_PAD,
        }
    }

    /// The chip (+1/-1) at code phase `phase_q48` (Q16.48 chips, any sign, modulo 1023).
    pub fn chip_at(&self, phase_q48: i64) -> f32 {
        let idx = (((phase_q48 >> 48) + self.pad) as usize) & (WINDOW_TABLE_LEN - 1);
        sign_to_f32(self.bits[idx] & 1)
    }
}

/// +1.0 for bit 0, -1.0 for bit 1 (the bit becomes the IEEE sign).
#[inline(always)]
fn sign_to_f32(bit: u32) -> f32 {
    f32::from_bits(0x3f80_0000 | (bit << 31))
}

/// Fill `out.0[i]` / `out.1[i]` with the chips of two codes at phase `start_q48 + i * step_q48`
/// (Q16.48; the start may be negative), exactly: the chip index is the integer part of the
/// exact fixed-point phase, whatever the block or chunk boundaries.
#[inline(always)]
fn fill_windows_body(
    codes: (&CodeWindows, &CodeWindows),
    start_q48: i64,
    step_q48: u64,
    out: (&mut [f32], &mut [f32]),
) {
    let (ca, cb) = codes;
    let (oa, ob) = out;
    let n = oa.len().min(ob.len());
    let mask = WINDOW_TABLE_LEN - 1;
    assert!(ca.bits.len() == WINDOW_TABLE_LEN && cb.bits.len() == WINDOW_TABLE_LEN);
    let mut p = start_q48;
    let mut i = 0usize;
    if step_q48 < (1u64 << 48) {
        let lane_off: [u64; FILL_LANES] = std::array::from_fn(|j| j as u64 * step_q48);
        let chunk = (FILL_LANES as u64 * step_q48) as i64;
        let full = n / FILL_LANES * FILL_LANES;
        for (ra, rb) in oa[..full]
            .chunks_exact_mut(FILL_LANES)
            .zip(ob[..full].chunks_exact_mut(FILL_LANES))
        {
            let idx = (((p >> 48) + ca.pad) as usize) & mask;
            let f = (p & FRAC_MASK_Q48) as u64;
            let (wa, wb) = (ca.bits[idx], cb.bits[idx]);
            for j in 0..FILL_LANES {
                let d = ((f + lane_off[j]) >> 48) as u32;
                ra[j] = sign_to_f32((wa >> d) & 1);
                rb[j] = sign_to_f32((wb >> d) & 1);
            }
            p += chunk;
        }
        i = full;
    }
    let step = step_q48 as i64;
    for k in i..n {
        oa[k] = ca.chip_at(p);
        ob[k] = cb.chip_at(p);
        p += step;
    }
}

/// The window fill of [`fill_windows_body`] with AVX2 integer lanes: per 8 samples, the
/// exact Q16.48 phases in two 4 x u64 vectors (even and odd samples, so that packing their
/// integer chip offsets into 8 x u32 keeps sample order), a variable shift of the window
/// to each lane's chip, and the bit moved into the f32 sign of +1.0.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn fill_windows_avx2(
    codes: (&CodeWindows, &CodeWindows),
    start_q48: i64,
    step_q48: u64,
    out: (&mut [f32], &mut [f32]),
) {
    use std::arch::x86_64::*;
    let (ca, cb) = codes;
    let (oa, ob) = out;
    let n = oa.len().min(ob.len());
    if step_q48 >= (1u64 << 48) {
        return fill_windows_body(codes, start_q48, step_q48, (oa, ob));
    }
    assert!(ca.bits.len() == WINDOW_TABLE_LEN && cb.bits.len() == WINDOW_TABLE_LEN);
    let mask = WINDOW_TABLE_LEN - 1;
    let st = step_q48 as i64;
    let even = _mm256_setr_epi64x(0, 2 * st, 4 * st, 6 * st);
    let odd = _mm256_setr_epi64x(st, 3 * st, 5 * st, 7 * st);
    let one = _mm256_set1_epi32(0x3f80_0000);
    let full = n / 8 * 8;
    let mut p = start_q48;
    let mut k = 0usize;
    while k < full {
        let idx = (((p >> 48) + ca.pad) as usize) & mask;
        let f = _mm256_set1_epi64x(p & FRAC_MASK_Q48);
        let de = _mm256_srli_epi64::<48>(_mm256_add_epi64(f, even));
        let dodd = _mm256_srli_epi64::<48>(_mm256_add_epi64(f, odd));
        let d = _mm256_or_si256(de, _mm256_slli_epi64::<32>(dodd));
        // SAFETY: idx < WINDOW_TABLE_LEN (masked) and the tables have that length.
        let wa = _mm256_set1_epi32(*ca.bits.get_unchecked(idx) as i32);
        let wb = _mm256_set1_epi32(*cb.bits.get_unchecked(idx) as i32);
        let sa = _mm256_or_si256(one, _mm256_slli_epi32::<31>(_mm256_srlv_epi32(wa, d)));
        let sb = _mm256_or_si256(one, _mm256_slli_epi32::<31>(_mm256_srlv_epi32(wb, d)));
        // SAFETY: k + 8 <= full <= n <= both lengths.
        _mm256_storeu_si256(oa.as_mut_ptr().add(k) as *mut __m256i, sa);
        _mm256_storeu_si256(ob.as_mut_ptr().add(k) as *mut __m256i, sb);
        p += 8 * st;
        k += 8;
    }
    fill_windows_body(codes, p, step_q48, (&mut oa[full..n], &mut ob[full..n]));
}

/// Code replica synthesis and correlation of one segment in one call (see
/// [`correlate_code`]).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn fused<const LANES: usize, const FMA: bool>(
    x: &[Complex32],
    codes: (&CodeWindows, &CodeWindows),
    code_start_q48: i64,
    code_step_q48: u64,
    tap: usize,
    ph0: u32,
    step: u32,
    scratch: (&mut [f32], &mut [f32]),
) -> SegmentSums {
    let m = x.len() + 2 * tap;
    let (ra, rb) = scratch;
    let (ra, rb) = (&mut ra[..m], &mut rb[..m]);
    #[cfg(target_arch = "x86_64")]
    if FMA {
        // SAFETY: the FMA builds are only entered on CPUs with AVX2 and FMA.
        unsafe { fill_windows_avx2(codes, code_start_q48, code_step_q48, (ra, rb)) };
        return body::<LANES, FMA>(x, ra, rb, tap, ph0, step);
    }
    fill_windows_body(codes, code_start_q48, code_step_q48, (ra, rb));
    body::<LANES, FMA>(x, ra, rb, tap, ph0, step)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn body_avx2(
    x: &[Complex32],
    rep: &[f32],
    nrep: &[f32],
    tap: usize,
    ph0: u32,
    step: u32,
) -> SegmentSums {
    body::<8, true>(x, rep, nrep, tap, ph0, step)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
unsafe fn body_avx512(
    x: &[Complex32],
    rep: &[f32],
    nrep: &[f32],
    tap: usize,
    ph0: u32,
    step: u32,
) -> SegmentSums {
    body::<16, true>(x, rep, nrep, tap, ph0, step)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
unsafe fn fused_avx2(
    x: &[Complex32],
    codes: (&CodeWindows, &CodeWindows),
    code_start_q48: i64,
    code_step_q48: u64,
    tap: usize,
    ph0: u32,
    step: u32,
    scratch: (&mut [f32], &mut [f32]),
) -> SegmentSums {
    fused::<8, true>(
        x,
        codes,
        code_start_q48,
        code_step_q48,
        tap,
        ph0,
        step,
        scratch,
    )
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
#[allow(clippy::too_many_arguments)]
unsafe fn fused_avx512(
    x: &[Complex32],
    codes: (&CodeWindows, &CodeWindows),
    code_start_q48: i64,
    code_step_q48: u64,
    tap: usize,
    ph0: u32,
    step: u32,
    scratch: (&mut [f32], &mut [f32]),
) -> SegmentSums {
    fused::<16, true>(
        x,
        codes,
        code_start_q48,
        code_step_q48,
        tap,
        ph0,
        step,
        scratch,
    )
}

/// Code replica synthesis plus carrier wipe-off and E/P/L/noise correlation of `x`: the
/// replica of `codes.0` (signal) and `codes.1` (noise reference) is written to `scratch`
/// (each at least `x.len() + 2 * tap` long) from the code phase `code_start_q48` of sample
/// `-tap` and the step `code_step_q48` (Q16.48 chips), then correlated as in [`correlate`].
/// The whole segment runs in one build chosen by `isa`.
#[allow(clippy::too_many_arguments)]
pub fn correlate_code(
    isa: KernelIsa,
    x: &[Complex32],
    codes: (&CodeWindows, &CodeWindows),
    code_start_q48: i64,
    code_step_q48: u64,
    tap: usize,
    carrier: (u32, u32),
    scratch: (&mut [f32], &mut [f32]),
) -> SegmentSums {
    let (ph0, step) = carrier;
    let m = x.len() + 2 * tap;
    assert!(scratch.0.len() >= m && scratch.1.len() >= m);
    #[cfg(target_arch = "x86_64")]
    {
        match isa {
            KernelIsa::Avx512
                if std::is_x86_feature_detected!("avx512f")
                    && std::is_x86_feature_detected!("avx512vl") =>
            {
                // SAFETY: the CPU supports the features the function is compiled for.
                return unsafe {
                    fused_avx512(
                        x,
                        codes,
                        code_start_q48,
                        code_step_q48,
                        tap,
                        ph0,
                        step,
                        scratch,
                    )
                };
            }
            KernelIsa::Avx2
                if std::is_x86_feature_detected!("avx2")
                    && std::is_x86_feature_detected!("fma") =>
            {
                // SAFETY: as above.
                return unsafe {
                    fused_avx2(
                        x,
                        codes,
                        code_start_q48,
                        code_step_q48,
                        tap,
                        ph0,
                        step,
                        scratch,
                    )
                };
            }
            _ => {}
        }
    }
    let _ = isa;
    fused::<8, false>(
        x,
        codes,
        code_start_q48,
        code_step_q48,
        tap,
        ph0,
        step,
        scratch,
    )
}

/// Which build of the kernel runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KernelIsa {
    Portable,
    Avx2,
    Avx512,
}

/// The best kernel build this CPU supports (detected at run time).
pub fn detected_isa() -> KernelIsa {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("avx512vl") {
            return KernelIsa::Avx512;
        }
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            return KernelIsa::Avx2;
        }
    }
    KernelIsa::Portable
}

/// Carrier wipe-off and E/P/L/noise correlation of `x` (see the module doc), with the kernel
/// build `isa` (use [`detected_isa`]; a build the CPU lacks falls back to portable).
pub fn correlate(
    isa: KernelIsa,
    x: &[Complex32],
    rep: &[f32],
    nrep: &[f32],
    tap: usize,
    ph0: u32,
    step: u32,
) -> SegmentSums {
    #[cfg(target_arch = "x86_64")]
    {
        match isa {
            KernelIsa::Avx512
                if std::is_x86_feature_detected!("avx512f")
                    && std::is_x86_feature_detected!("avx512vl") =>
            {
                // SAFETY: the CPU supports the features the function is compiled for.
                return unsafe { body_avx512(x, rep, nrep, tap, ph0, step) };
            }
            KernelIsa::Avx2
                if std::is_x86_feature_detected!("avx2")
                    && std::is_x86_feature_detected!("fma") =>
            {
                // SAFETY: as above.
                return unsafe { body_avx2(x, rep, nrep, tap, ph0, step) };
            }
            _ => {}
        }
    }
    let _ = isa;
    body::<8, false>(x, rep, nrep, tap, ph0, step)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn sincos_accuracy() {
        for i in 0..100_000u32 {
            let ph = i.wrapping_mul(42_949u32.wrapping_mul(997));
            let (s, c) = sincos_turns(ph);
            let ang = (ph as i32) as f64 / 4_294_967_296.0 * std::f64::consts::TAU;
            assert!((s as f64 - ang.sin()).abs() < 5e-6, "{ph}");
            assert!((c as f64 - ang.cos()).abs() < 5e-6, "{ph}");
        }
    }

    /// Oracle: every kernel build equals a direct f64 evaluation with libm sin/cos.
    #[test]
    fn kernel_matches_direct_sum() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let n = 3999;
        let tap = 2;
        let x: Vec<Complex32> = (0..n)
            .map(|_| Complex32::new(rng.gen_range(-3.0..3.0), rng.gen_range(-3.0..3.0)))
            .collect();
        let rep: Vec<f32> = (0..n + 2 * tap)
            .map(|_| if rng.gen::<bool>() { 1.0 } else { -1.0 })
            .collect();
        let nrep: Vec<f32> = rep.iter().rev().copied().collect();
        let ph0 = 0x9abc_def0u32;
        let step = 0x0123_4567u32;
        let mut want = [num_complex::Complex64::new(0.0, 0.0); 4];
        for k in 0..n {
            let ph = ph0.wrapping_add((k as u32).wrapping_mul(step));
            let ang = -((ph as i32) as f64 / 4_294_967_296.0) * std::f64::consts::TAU;
            let b = num_complex::Complex64::new(x[k].re as f64, x[k].im as f64)
                * num_complex::Complex64::from_polar(1.0, ang);
            want[0] += b * rep[k + 2 * tap] as f64;
            want[1] += b * rep[k + tap] as f64;
            want[2] += b * rep[k] as f64;
            want[3] += b * nrep[k + tap] as f64;
        }
        for isa in [KernelIsa::Portable, KernelIsa::Avx2, KernelIsa::Avx512] {
            let got = correlate(isa, &x, &rep, &nrep, tap, ph0, step);
            for (g, w) in [got.early, got.prompt, got.late, got.noise]
                .iter()
                .zip(&want)
            {
                assert!((g.re as f64 - w.re).abs() < 0.05, "{isa:?} {g} {w}");
                assert!((g.im as f64 - w.im).abs() < 0.05, "{isa:?} {g} {w}");
            }
        }
    }

    /// Oracle for the window fill: every sample's chip equals the chip indexed by the exact
    /// integer part of the fixed-point phase (start negative, several step sizes, lengths
    /// that are not a multiple of the lane count).
    #[test]
    fn window_fill_matches_exact_chip_index() {
        let code = crate::signal::ca_code(crate::signal::Prn(9));
        let noise_off = 517usize;
        let w = CodeWindows::new(&code, 0);
        let wn = CodeWindows::new(&code, noise_off);
        for (fs, n) in [
            (4e6, 4013usize),
            (2.046e6, 2050),
            (1.1e6, 1111),
            (16.368e6, 16371),
        ] {
            let step = (1.023e6 / fs * 2f64.powi(48)).round() as u64;
            let start = 5_i64 - 2 * step as i64;
            let mut a = vec![0.0f32; n];
            let mut b = vec![0.0f32; n];
            fill_windows_body((&w, &wn), start, step, (&mut a, &mut b));
            for i in 0..n {
                let ph = start + i as i64 * step as i64;
                let chip = (ph >> 48).rem_euclid(1023) as usize;
                assert_eq!(a[i], code[chip] as f32, "fs {fs} sample {i}");
                assert_eq!(
                    b[i],
                    code[(chip + noise_off) % 1023] as f32,
                    "fs {fs} sample {i}"
                );
            }
        }
    }

    /// The fused replica + correlation equals the precomputed-replica kernel, in every build.
    #[test]
    fn fused_matches_precomputed_replica() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let code = crate::signal::ca_code(crate::signal::Prn(4));
        let (w, wn) = (CodeWindows::new(&code, 0), CodeWindows::new(&code, 600));
        let n = 4001;
        let tap = 2;
        let x: Vec<Complex32> = (0..n)
            .map(|_| Complex32::new(rng.gen_range(-3.0..3.0), rng.gen_range(-3.0..3.0)))
            .collect();
        let step = (1.023e6 / 4e6 * 2f64.powi(48)).round() as u64;
        let start = (317i64 << 48) + 12345 - tap as i64 * step as i64;
        let rep: Vec<f32> = (0..n + 2 * tap)
            .map(|i| w.chip_at(start + i as i64 * step as i64))
            .collect();
        let nrep: Vec<f32> = (0..n + 2 * tap)
            .map(|i| wn.chip_at(start + i as i64 * step as i64))
            .collect();
        let (ph0, cstep) = (0x1357_9bdfu32, 0x0012_3456u32);
        let want = correlate(KernelIsa::Portable, &x, &rep, &nrep, tap, ph0, cstep);
        let mut sa = vec![0.0f32; n + 2 * tap];
        let mut sb = vec![0.0f32; n + 2 * tap];
        for isa in [KernelIsa::Portable, KernelIsa::Avx2, KernelIsa::Avx512] {
            let got = correlate_code(
                isa,
                &x,
                (&w, &wn),
                start,
                step,
                tap,
                (ph0, cstep),
                (&mut sa, &mut sb),
            );
            assert_eq!(sa, rep);
            assert_eq!(sb, nrep);
            for (g, e) in [
                (got.early, want.early),
                (got.prompt, want.prompt),
                (got.late, want.late),
                (got.noise, want.noise),
            ] {
                assert!((g - e).norm() < 0.05, "{isa:?} {g} {e}");
            }
        }
    }

    #[test]
    fn replica_from_padded_table() {
        let code = crate::signal::ca_code(crate::signal::Prn(3));
        let pad = 8i64;
        let mut table = vec![0.0f32; 2048];
        for (j, t) in table.iter_mut().enumerate().take(1023 + 2 * pad as usize) {
            *t = code[(j as i64 - pad).rem_euclid(1023) as usize] as f32;
        }
        let step = (0.25575 * 2f64.powi(48)) as i64;
        let start = -(step * 2);
        let mut out = vec![0.0f32; 4004];
        fill_replica(&table, pad, start, step, &mut out);
        let direct = crate::signal::sampled_code(
            crate::signal::Prn(3),
            4e6,
            1023.0 + start as f64 / 2f64.powi(48),
            4004,
        );
        let mismatches = out.iter().zip(&direct).filter(|(a, b)| a != b).count();
        // Only samples within 1e-12 chip of a boundary may differ (none expected here).
        assert!(mismatches <= 2, "{mismatches}");
    }
}
