//! Carrier-to-noise density estimators: narrow/wide-band power ratio (NWPR), moments (M2M4)
//! and a noise-reference estimator (the correlator's signal-free tap).
//!
//! Inputs: prompt correlation sums of `t_s` seconds each (complex); for NWPR, groups of `m`
//! consecutive prompts that share one data bit (aligned by bit sync). Outputs: C/N0 in dB-Hz
//! once a window is complete; NWPR and M2M4 (the reported estimates) give nothing for a
//! window whose estimate is undefined (no noise left to measure, as in a noise-free input, or
//! no signal: at or below 0 dB-Hz), never a negative or floor value. References: Van Dierendonck in Parkinson & Spilker (1996),
//! vol. I ch. 8 (NWPR: C/N0 = 10 log10((mu - 1) / (M - mu) / T)); Pauluzzi & Beaulieu,
//! IEEE Trans. Commun. 48(10) 2000 (M2M4: Pd = sqrt(2 M2^2 - M4), Pn = M2 - Pd, for complex
//! signals in complex Gaussian noise); Kaplan & Hegarty, 3rd ed., section 8.9.

use num_complex::Complex64;

/// dB of a power ratio, with a floor of -30 dB for non-positive ratios (the noise-reference
/// estimator's signal-present test reads the floor as "absent").
fn db(x: f64) -> f64 {
    if x > 1e-3 {
        10.0 * x.log10()
    } else {
        -30.0
    }
}

/// A reported C/N0 estimate, dB-Hz: `None` (not measurable) unless the estimated ratio is
/// above 1 Hz (0 dB-Hz) and finite, so no reported estimate is negative or a floor value.
fn reported_db(x: f64) -> Option<f64> {
    (x.is_finite() && x > 1.0).then(|| 10.0 * x.log10())
}

/// NWPR estimator over `k` groups of `m` prompts.
#[derive(Debug, Clone)]
pub struct Nwpr {
    m: usize,
    k: usize,
    t_s: f64,
    sum: Complex64,
    wide: f64,
    in_group: usize,
    ratio_sum: f64,
    groups: usize,
}

impl Nwpr {
    /// `m` prompts of `t_s` seconds per group (one data bit: m = 20, t = 1 ms), `k` groups per
    /// estimate.
    pub fn new(m: usize, k: usize, t_s: f64) -> Self {
        Nwpr {
            m,
            k,
            t_s,
            sum: Complex64::new(0.0, 0.0),
            wide: 0.0,
            in_group: 0,
            ratio_sum: 0.0,
            groups: 0,
        }
    }

    /// Restart the window (e.g. on a new group alignment).
    pub fn reset(&mut self) {
        self.sum = Complex64::new(0.0, 0.0);
        self.wide = 0.0;
        self.in_group = 0;
        self.ratio_sum = 0.0;
        self.groups = 0;
    }

    /// Drop a partial group (call at each data-bit edge so groups never straddle one).
    pub fn align(&mut self) {
        self.sum = Complex64::new(0.0, 0.0);
        self.wide = 0.0;
        self.in_group = 0;
    }

    /// Add one prompt; returns C/N0 (dB-Hz) when `k` groups are complete.
    pub fn push(&mut self, p: Complex64) -> Option<f64> {
        match self.push_window(p) {
            Cn0Window::Estimate(v) => Some(v),
            _ => None,
        }
    }

    /// Add one prompt; says whether a window completed and what it found.
    pub fn push_window(&mut self, p: Complex64) -> Cn0Window {
        self.sum += p;
        self.wide += p.norm_sqr();
        self.in_group += 1;
        if self.in_group < self.m {
            return Cn0Window::Pending;
        }
        if self.wide > 0.0 {
            self.ratio_sum += self.sum.norm_sqr() / self.wide;
        }
        self.sum = Complex64::new(0.0, 0.0);
        self.wide = 0.0;
        self.in_group = 0;
        self.groups += 1;
        if self.groups < self.k {
            return Cn0Window::Pending;
        }
        let mu = self.ratio_sum / self.k as f64;
        self.ratio_sum = 0.0;
        self.groups = 0;
        let m = self.m as f64;
        // mu >= m: no noise left to measure (a noise-free input); mu <= 1: no signal.
        if mu >= m {
            return Cn0Window::NoNoise;
        }
        match reported_db((mu - 1.0) / (m - mu) / self.t_s) {
            Some(v) => Cn0Window::Estimate(v),
            None => Cn0Window::NoSignal,
        }
    }
}

/// What one prompt did to a windowed C/N0 estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Cn0Window {
    /// The window is not complete yet.
    Pending,
    /// The window's estimate, dB-Hz.
    Estimate(f64),
    /// The window found no signal power above the noise (the estimate is undefined).
    NoSignal,
    /// The window found no noise to measure (a noise-free input: a very strong signal).
    NoNoise,
}

/// M2M4 estimator over windows of `n` prompts.
#[derive(Debug, Clone)]
pub struct M2m4 {
    n: usize,
    t_s: f64,
    m2: f64,
    m4: f64,
    count: usize,
}

impl M2m4 {
    /// Windows of `n` prompts of `t_s` seconds each.
    pub fn new(n: usize, t_s: f64) -> Self {
        M2m4 {
            n,
            t_s,
            m2: 0.0,
            m4: 0.0,
            count: 0,
        }
    }

    /// Add one prompt; returns C/N0 (dB-Hz) when the window is complete.
    pub fn push(&mut self, p: Complex64) -> Option<f64> {
        let e = p.norm_sqr();
        self.m2 += e;
        self.m4 += e * e;
        self.count += 1;
        if self.count < self.n {
            return None;
        }
        let n = self.count as f64;
        let (m2, m4) = (self.m2 / n, self.m4 / n);
        self.m2 = 0.0;
        self.m4 = 0.0;
        self.count = 0;
        let pd = (2.0 * m2 * m2 - m4).max(0.0).sqrt();
        let pn = m2 - pd;
        // No noise power left to measure (a noise-free input): the ratio is undefined.
        if pn <= 0.0 {
            return None;
        }
        reported_db(pd / pn / self.t_s)
    }
}

/// Noise-reference estimator: signal power from the prompt, noise power from a signal-free
/// correlator tap of the same length, C/N0 = (|P|^2 - |N|^2) / (|N|^2 T), both averaged over
/// the window (the noise average also smoothed across windows with weight `alpha`).
#[derive(Debug, Clone)]
pub struct NoiseReferenceCn0 {
    n: usize,
    t_s: f64,
    sig: f64,
    noise: f64,
    count: usize,
    noise_smoothed: Option<f64>,
    alpha: f64,
}

impl NoiseReferenceCn0 {
    /// Windows of `n` prompt/noise pairs of `t_s` each; noise smoothing weight `alpha` (0..1,
    /// the weight of the newest window).
    pub fn new(n: usize, t_s: f64, alpha: f64) -> Self {
        NoiseReferenceCn0 {
            n,
            t_s,
            sig: 0.0,
            noise: 0.0,
            count: 0,
            noise_smoothed: None,
            alpha,
        }
    }

    /// The smoothed noise power per prompt (input units squared), if known.
    pub fn noise_power(&self) -> Option<f64> {
        self.noise_smoothed
    }

    /// Add one prompt `p` and noise-tap value `noise_power` (|N|^2 scaled to one prompt's
    /// integration); returns C/N0 (dB-Hz) when the window is complete.
    pub fn push(&mut self, p: Complex64, noise_power: f64) -> Option<f64> {
        self.sig += p.norm_sqr();
        self.noise += noise_power;
        self.count += 1;
        if self.count < self.n {
            return None;
        }
        let n = self.count as f64;
        let (s, w) = (self.sig / n, self.noise / n);
        self.sig = 0.0;
        self.noise = 0.0;
        self.count = 0;
        let ns = match self.noise_smoothed {
            Some(v) => v + self.alpha * (w - v),
            None => w,
        };
        self.noise_smoothed = Some(ns);
        if ns <= 0.0 {
            return Some(-30.0);
        }
        Some(db((s - ns) / ns / self.t_s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    /// Prompts of a BPSK signal at `cn0_dbhz` with 1 ms integration: amplitude A with
    /// complex noise of variance 1 (0.5 per component): A^2 = C/N0 * T.
    fn prompts(cn0_dbhz: f64, n: usize, seed: u64) -> Vec<Complex64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let g = Normal::new(0.0, (0.5f64).sqrt()).unwrap();
        let a = (10f64.powf(cn0_dbhz / 10.0) * 1e-3).sqrt();
        (0..n)
            .map(|k| {
                let bit = if (k / 20) % 3 == 0 { -1.0 } else { 1.0 };
                Complex64::new(bit * a + g.sample(&mut rng), g.sample(&mut rng))
            })
            .collect()
    }

    #[test]
    fn estimators_recover_cn0() {
        for &cn0 in &[30.0, 40.0, 45.0] {
            let p = prompts(cn0, 20_000, 7);
            let mut nw = Nwpr::new(20, 50, 1e-3);
            let mut mm = M2m4::new(1000, 1e-3);
            let mut nr = NoiseReferenceCn0::new(1000, 1e-3, 0.1);
            let mut rng = ChaCha8Rng::seed_from_u64(9);
            let g = Normal::new(0.0, (0.5f64).sqrt()).unwrap();
            let (mut a, mut b, mut c) = (vec![], vec![], vec![]);
            for z in &p {
                let noise = Complex64::new(g.sample(&mut rng), g.sample(&mut rng));
                a.extend(nw.push(*z));
                b.extend(mm.push(*z));
                c.extend(nr.push(*z, noise.norm_sqr()));
            }
            for (name, v) in [("nwpr", a), ("m2m4", b), ("noise-ref", c)] {
                let mean = v.iter().sum::<f64>() / v.len() as f64;
                assert!((mean - cn0).abs() < 1.0, "{name} at {cn0}: {mean}");
            }
        }
    }
}
