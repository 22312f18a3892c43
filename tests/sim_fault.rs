//! Satellite code faults (`[[fault]]`): the samples carry a code delay step from the start
//! time and nothing else (carrier untouched), and the truth file says so.
//!
//! Oracle: the same scenario without the fault (same seed, so the same noise): samples before
//! the step are identical, the truth pseudoranges differ by exactly the step afterwards and the
//! carrier phases not at all. The code phase and carrier phase in the samples are measured by
//! brute-force correlation against a replica built from the fault-free truth rows (f64 phases,
//! the signal module's code generator): the code moves by the step, the carrier does not.

use gnssrx::signal::{ca_code, Prn, CA_CHIP_RATE_HZ};
use gnssrx::sim::clock::ClockConfig;
use gnssrx::sim::run::{simulate_to_memory, Simulation};
use gnssrx::sim::scenario::{CodeFault, NavDataMode, Scenario};
use gnssrx::sim::truth::SatTruthRow;
use gnssrx::units::SPEED_OF_LIGHT_M_S;
use num_complex::{Complex32, Complex64};

const STEP_M: f64 = 50.0;
const FAULT_START_S: f64 = 0.15;
/// Measured code step against the scenario's step, chips (0.02 chip is the simulator's code
/// phase budget of issue 3, about 6 m).
const MAX_CODE_STEP_ERROR_CHIPS: f64 = 0.02;
/// Carrier phase change across the step, cycles (the carrier is untouched).
const MAX_CARRIER_STEP_CYCLES: f64 = 0.02;
/// Half the early-late spacing of the code measurement, chips.
const HALF_SPACING_CHIPS: f64 = 0.125;

fn scenario() -> Scenario {
    let mut sc = Scenario::default_static();
    sc.duration_s = 0.3;
    sc.nav_data = NavDataMode::Pilot;
    sc.satellites.max_count = Some(1);
    sc.cn0.dbhz = Some(55.0);
    sc.truth.satellite_rate_hz = 100.0;
    // No oscillator noise: the replica follows the truth rows linearly between them.
    sc.receiver[0].clock = ClockConfig::noiseless(1e-4, 2e-7);
    sc
}

/// Truth code phase (chips, not wrapped) and carrier phase (cycles) at `t`, linear between
/// the rows around it.
fn truth_phases(rows: &[&SatTruthRow], t: f64) -> (f64, f64) {
    let i = rows.partition_point(|r| r.t_rx_s <= t) - 1;
    let (a, b) = (rows[i], rows[i + 1]);
    let dt = b.t_rx_s - a.t_rx_s;
    let w = (t - a.t_rx_s) / dt;
    // Whole code periods between the rows: the nominal chip count plus the wrapped remainder.
    let nominal = CA_CHIP_RATE_HZ * dt;
    let rest = b.code_phase_chips - a.code_phase_chips - nominal;
    let dcp = nominal + rest - 1023.0 * (rest / 1023.0).round();
    (
        a.code_phase_chips + w * dcp,
        a.carrier_phase_cycles + w * (b.carrier_phase_cycles - a.carrier_phase_cycles),
    )
}

/// Correlation of `x[first..first + n]` with the replica of the truth `rows`, code shifted by
/// `offset_chips`.
fn correlate(
    x: &[Complex32],
    rows: &[&SatTruthRow],
    prn: Prn,
    fs: f64,
    first: usize,
    n: usize,
    offset_chips: f64,
) -> Complex64 {
    let code = ca_code(prn);
    let mut acc = Complex64::new(0.0, 0.0);
    for (k, s) in x.iter().enumerate().skip(first).take(n) {
        let t = k as f64 / fs;
        let (cp, cyc) = truth_phases(rows, t);
        let chip = code[((cp + offset_chips).rem_euclid(1023.0)) as usize % 1023] as f64;
        // The signal's phase is -carrier_phase_cycles (zero IF): multiply by its conjugate.
        let ph = Complex64::from_polar(1.0, std::f64::consts::TAU * cyc);
        acc += Complex64::new(s.re as f64, s.im as f64) * ph * chip;
    }
    acc
}

/// Code offset of the signal against the replica (early-minus-late zero by bisection) and the
/// prompt phase in cycles, over 40 ms from `t_s`.
fn measure(x: &[Complex32], rows: &[&SatTruthRow], prn: Prn, fs: f64, t_s: f64) -> (f64, f64) {
    let first = (t_s * fs) as usize;
    let n = (0.04 * fs) as usize;
    let power = |o: f64| correlate(x, rows, prn, fs, first, n, o).norm_sqr();
    let (mut lo, mut hi) = (-0.5, 0.6);
    for _ in 0..16 {
        let mid = 0.5 * (lo + hi);
        if power(mid - HALF_SPACING_CHIPS) > power(mid + HALF_SPACING_CHIPS) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let offset = 0.5 * (lo + hi);
    let p = correlate(x, rows, prn, fs, first, n, offset);
    (offset, p.arg() / std::f64::consts::TAU)
}

#[test]
fn code_fault_moves_the_code_only() {
    let clean = scenario();
    let prn = Simulation::new(&clean).unwrap().satellites[0].eph.prn;
    let mut faulty = clean.clone();
    faulty.fault.push(CodeFault {
        prn: prn.0,
        start_s: FAULT_START_S,
        duration_s: None,
        pseudorange_step_m: STEP_M,
    });
    let fs = clean.output.sample_rate_hz;
    let (x0, truth0) = simulate_to_memory(&clean).unwrap();
    let (x1, truth1) = simulate_to_memory(&faulty).unwrap();

    // Samples: identical up to the step, different after it.
    let k0 = (FAULT_START_S * fs) as usize;
    assert_eq!(x0[..k0], x1[..k0]);
    assert_ne!(x0[k0..k0 + 4000], x1[k0..k0 + 4000]);

    // Truth: the pseudorange carries the step, the carrier phase does not.
    let rows0: Vec<&SatTruthRow> = truth0.antennas[0].rows_of(prn).collect();
    let rows1: Vec<&SatTruthRow> = truth1.antennas[0].rows_of(prn).collect();
    for (a, b) in rows0.iter().zip(&rows1) {
        let expected = if a.t_rx_s >= FAULT_START_S {
            STEP_M
        } else {
            0.0
        };
        assert_eq!(b.code_fault_m, expected, "t {}", a.t_rx_s);
        assert!((b.pseudorange_m - a.pseudorange_m - expected).abs() < 1e-6);
        assert_eq!(b.carrier_phase_cycles, a.carrier_phase_cycles);
        assert_eq!(b.range_m, a.range_m);
    }

    // Samples, measured against the fault-free replica: before the step no offset, after it
    // the code is later by the step (a longer pseudorange is an earlier transmit time, i.e.
    // a smaller code phase at reception) and the carrier phase has not moved.
    let step_chips = STEP_M / SPEED_OF_LIGHT_M_S * CA_CHIP_RATE_HZ;
    let (before_chips, before_cyc) = measure(&x1, &rows0, prn, fs, 0.1);
    let (after_chips, after_cyc) = measure(&x1, &rows0, prn, fs, 0.2);
    eprintln!(
        "{prn}: code offset {before_chips:.4} -> {after_chips:.4} chip (step {step_chips:.4}), \
         carrier {before_cyc:.4} -> {after_cyc:.4} cycle"
    );
    assert!(
        before_chips.abs() < MAX_CODE_STEP_ERROR_CHIPS,
        "{before_chips}"
    );
    assert!(
        (after_chips + step_chips).abs() < MAX_CODE_STEP_ERROR_CHIPS,
        "{after_chips} vs -{step_chips}"
    );
    let d = after_cyc - before_cyc;
    assert!(
        (d - d.round()).abs() < MAX_CARRIER_STEP_CYCLES,
        "carrier moved by {d} cycles"
    );
}

#[test]
fn fault_on_a_satellite_not_simulated_is_an_error() {
    let mut sc = scenario();
    let prn = Simulation::new(&sc).unwrap().satellites[0].eph.prn;
    let other = if prn.0 == 32 { 31 } else { prn.0 + 1 };
    sc.fault.push(CodeFault {
        prn: other,
        start_s: 0.1,
        duration_s: None,
        pseudorange_step_m: STEP_M,
    });
    let e = Simulation::new(&sc).err().expect("error").to_string();
    assert!(e.contains("fault[0].prn") && e.contains("simulated"), "{e}");
}
