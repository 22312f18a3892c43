//! Oracle test of the simulator: brute-force correlation of generated samples against the
//! truth file's code phase, Doppler and C/N0.
//!
//! The replica here is built independently of the synthesis kernel (f64 phases, the signal
//! module's code generator, no tables), so agreement shows that the samples carry what the
//! truth says.

use gnssrx::signal::{ca_code, Prn, CA_CHIP_RATE_HZ};
use gnssrx::sim::clock::ClockConfig;
use gnssrx::sim::run::simulate_to_memory;
use gnssrx::sim::scenario::{NavDataMode, Scenario};
use gnssrx::sim::truth::SatTruthRow;
use num_complex::Complex64;

/// Issue 3 budgets.
const MAX_CODE_PHASE_ERROR_CHIPS: f64 = 0.02;
const MAX_DOPPLER_ERROR_HZ: f64 = 1.0;
const MAX_CN0_ERROR_DB: f64 = 0.5;
/// Half the early-late spacing of the code measurement, chips.
const HALF_SPACING_CHIPS: f64 = 0.125;

fn truth_at(rows: &[SatTruthRow], prn: Prn, t: f64) -> SatTruthRow {
    *rows
        .iter()
        .find(|r| r.prn == prn && (r.t_rx_s - t).abs() < 1e-9)
        .expect("truth row")
}

/// Replica model over the test window: code phase `cp0 + rate (t - t0)` chips, carrier at a
/// constant frequency, both from the truth rows at the window's ends.
struct Replica {
    prn: Prn,
    t0_s: f64,
    cp0_chips: f64,
    code_rate_hz: f64,
    doppler_hz: f64,
}

impl Replica {
    /// Correlation over samples `first..first + n` with the code shifted by `offset_chips`
    /// (positive: later code phase).
    fn correlate(
        &self,
        x: &[num_complex::Complex32],
        fs: f64,
        first: usize,
        n: usize,
        offset_chips: f64,
    ) -> Complex64 {
        let code = ca_code(self.prn);
        let t_first = first as f64 / fs - self.t0_s;
        let cp = self.cp0_chips + offset_chips + t_first * self.code_rate_hz;
        let step = self.code_rate_hz / fs;
        let rot = Complex64::from_polar(1.0, -std::f64::consts::TAU * self.doppler_hz / fs);
        let mut ph = Complex64::from_polar(1.0, -std::f64::consts::TAU * self.doppler_hz * t_first);
        let mut acc = Complex64::new(0.0, 0.0);
        for k in 0..n {
            let chip = code[((cp + k as f64 * step).rem_euclid(1023.0)) as usize % 1023] as f64;
            let s = x[first + k];
            acc += Complex64::new(s.re as f64, s.im as f64) * ph * chip;
            ph *= rot;
        }
        acc
    }
}

#[test]
fn correlation_matches_truth() {
    let mut sc = Scenario::default_static();
    sc.duration_s = 0.35;
    // A clock without oscillator noise: the test isolates the synthesis (a noisy clock bends
    // the Doppler inside the window, which is the clock's truth, not the kernel's).
    sc.receiver[0].clock = ClockConfig::noiseless(1e-4, 2e-7);
    sc.nav_data = NavDataMode::Pilot;
    sc.satellites.max_count = Some(4);
    sc.cn0.dbhz = Some(45.0);
    let fs = sc.output.sample_rate_hz;
    let (x, truth) = simulate_to_memory(&sc).unwrap();
    assert_eq!(x.len(), (0.35 * fs) as usize);
    let ant = &truth.antennas[0];
    // Window [0.1 s, 0.3 s): the truth rows at both ends define the mean Doppler and code rate.
    let (t_a, t_b) = (0.1, 0.3);
    let first = (t_a * fs) as usize;
    let ms = (fs * 1e-3) as usize;
    for prn in ant.prns() {
        let a = truth_at(&ant.satellites, prn, t_a);
        let b = truth_at(&ant.satellites, prn, t_b);
        let mean_doppler_hz = -(b.carrier_phase_cycles - a.carrier_phase_cycles) / (t_b - t_a);
        let mut dcp = b.code_phase_chips - a.code_phase_chips;
        if dcp < -511.5 {
            dcp += 1023.0;
        }
        let mut replica = Replica {
            prn,
            t0_s: t_a,
            cp0_chips: a.code_phase_chips,
            code_rate_hz: CA_CHIP_RATE_HZ + dcp / (t_b - t_a),
            doppler_hz: mean_doppler_hz,
        };
        // Doppler: 100 ms coherent; 0.5 Hz grid over +-3 Hz, then a parabola through the
        // highest point and its neighbours.
        let pw = |f: f64| {
            let r = Replica {
                doppler_hz: f,
                ..replica
            };
            r.correlate(&x, fs, first, 100 * ms, 0.0).norm()
        };
        let grid: Vec<(f64, f64)> = (-6..=6)
            .map(|k| {
                let f = mean_doppler_hz + k as f64 * 0.5;
                (f, pw(f))
            })
            .collect();
        let i = (1..grid.len() - 1)
            .max_by(|p, q| grid[*p].1.total_cmp(&grid[*q].1))
            .unwrap();
        let (ym, y0, yp) = (grid[i - 1].1, grid[i].1, grid[i + 1].1);
        let best = (
            grid[i].0 + 0.5 * 0.5 * (ym - yp) / (ym - 2.0 * y0 + yp),
            0.0,
        );
        let doppler_err = best.0 - mean_doppler_hz;
        replica.doppler_hz = best.0;
        // Code phase: full search over 1023 chips (1/2-chip grid, 2 ms) for the peak, then the
        // zero of the early-minus-late (0.25 chip spacing) power over 20 x 10 ms by bisection.
        let coarse = (0..2046)
            .map(|k| k as f64 * 0.5 - a.code_phase_chips)
            .max_by(|p, q| {
                let pw = |o: f64| replica.correlate(&x, fs, first, 2 * ms, o).norm();
                pw(*p).total_cmp(&pw(*q))
            })
            .unwrap();
        let power = |o: f64| -> f64 {
            (0..20)
                .map(|m| {
                    replica
                        .correlate(&x, fs, first + m * 10 * ms, 10 * ms, o)
                        .norm_sqr()
                })
                .sum()
        };
        let (mut lo, mut hi) = (coarse - 0.6, coarse + 0.6);
        for _ in 0..20 {
            let mid = 0.5 * (lo + hi);
            // Early > late: the peak lies at a smaller offset than mid.
            if power(mid - HALF_SPACING_CHIPS) > power(mid + HALF_SPACING_CHIPS) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        let code_err = (0.5 * (lo + hi) + 511.5).rem_euclid(1023.0) - 511.5;
        eprintln!(
            "{prn}: doppler {mean_doppler_hz:.2} Hz err {doppler_err:.3} Hz, code err {code_err:.4} chip",
        );
        assert!(
            doppler_err.abs() < MAX_DOPPLER_ERROR_HZ,
            "{prn} doppler {doppler_err}"
        );
        assert!(
            code_err.abs() < MAX_CODE_PHASE_ERROR_CHIPS,
            "{prn} code {code_err}"
        );
    }
}

/// Delivered C/N0 of a single satellite (no multiple-access interference): signal amplitude
/// from 500 coherent 1 ms prompt correlations, noise density from the sample power.
#[test]
fn delivered_cn0_matches() {
    for (prn, cn0_set, seed) in [(15u8, 45.0, 11u64), (19, 38.0, 12)] {
        let mut sc = Scenario::default_static();
        sc.duration_s = 0.55;
        sc.seed = seed;
        sc.nav_data = NavDataMode::Pilot;
        sc.satellites.prns = Some(vec![prn]);
        sc.cn0.dbhz = Some(cn0_set);
        sc.receiver[0].clock = ClockConfig::noiseless(1e-4, 2e-7);
        let fs = sc.output.sample_rate_hz;
        let (x, truth) = simulate_to_memory(&sc).unwrap();
        let ant = &truth.antennas[0];
        let (t_a, t_b) = (0.0, 0.5);
        let a = truth_at(&ant.satellites, Prn(prn), t_a);
        let b = truth_at(&ant.satellites, Prn(prn), t_b);
        let mut dcp = b.code_phase_chips - a.code_phase_chips;
        if dcp < -511.5 {
            dcp += 1023.0;
        }
        let replica = Replica {
            prn: Prn(prn),
            t0_s: t_a,
            cp0_chips: a.code_phase_chips,
            code_rate_hz: CA_CHIP_RATE_HZ + dcp / (t_b - t_a),
            doppler_hz: -(b.carrier_phase_cycles - a.carrier_phase_cycles) / (t_b - t_a),
        };
        let ms = (fs * 1e-3) as usize;
        let p: Vec<Complex64> = (0..500)
            .map(|m| replica.correlate(&x, fs, m * ms, ms, 0.0))
            .collect();
        // Signal amplitude per sample from the coherent mean; noise power per sample from the
        // total sample power minus the signal's (a variance estimate from the correlator outputs
        // alone would carry sqrt(2/500) = 6 % = 0.27 dB of scatter).
        let amp = (p.iter().sum::<Complex64>() / p.len() as f64).norm() / ms as f64;
        let n = 500 * ms;
        let total = x[..n].iter().map(|z| z.norm_sqr() as f64).sum::<f64>() / n as f64;
        let noise = total - amp * amp;
        let cn0 = 10.0 * (amp * amp * fs / noise).log10();
        let err = cn0 - a.cn0_dbhz.unwrap();
        eprintln!("PRN {prn}: set {cn0_set} dB-Hz, measured {cn0:.2}, err {err:.2} dB");
        assert!(err.abs() < MAX_CN0_ERROR_DB, "PRN {prn}: {err}");
    }
}

/// The LNAV bits in the signal are the truth file's `data_bit`, with their edges where the
/// truth says (checked on every 1 ms prompt that does not straddle an edge).
#[test]
fn data_bits_in_the_signal_match_truth() {
    let mut sc = Scenario::default_static();
    sc.duration_s = 0.5;
    sc.nav_data = NavDataMode::Lnav;
    sc.satellites.prns = Some(vec![15]);
    sc.cn0.dbhz = Some(45.0);
    sc.truth.satellite_rate_hz = 1000.0;
    sc.receiver[0].clock = ClockConfig::noiseless(1e-4, 2e-7);
    let fs = sc.output.sample_rate_hz;
    let (x, truth) = simulate_to_memory(&sc).unwrap();
    let rows: Vec<SatTruthRow> = truth.antennas[0].rows_of(Prn(15)).copied().collect();
    let (a, b) = (rows[0], rows[400]);
    let mut dcp = b.code_phase_chips - a.code_phase_chips;
    if dcp < -511.5 {
        dcp += 1023.0;
    }
    let replica = Replica {
        prn: Prn(15),
        t0_s: a.t_rx_s,
        cp0_chips: a.code_phase_chips,
        code_rate_hz: CA_CHIP_RATE_HZ + dcp / (b.t_rx_s - a.t_rx_s),
        doppler_hz: -(b.carrier_phase_cycles - a.carrier_phase_cycles) / (b.t_rx_s - a.t_rx_s),
    };
    let ms = (fs * 1e-3) as usize;
    let prompts: Vec<Complex64> = (0..499)
        .map(|m| replica.correlate(&x, fs, m * ms, ms, 0.0))
        .collect();
    let reference = (0..499)
        .find(|&m| rows[m].data_bit == rows[m + 1].data_bit)
        .unwrap();
    let (mut checked, mut flips) = (0, 0);
    for m in 0..499 {
        if rows[m].data_bit != rows[m + 1].data_bit {
            flips += 1;
            continue;
        }
        let same = (prompts[m] * prompts[reference].conj()).re > 0.0;
        let expected = rows[m].data_bit == rows[reference].data_bit;
        assert_eq!(same, expected, "ms {m}");
        checked += 1;
    }
    assert!(
        checked > 450 && flips > 3,
        "checked {checked}, edges {flips}"
    );
}
