//! `[output] noise = false`: the samples are the sum of the satellites' signals alone, scaled
//! by the AGC to `agc_rms`.
//!
//! Two satellites A and B of equal C/N0 are simulated together and each alone (cf32, so no
//! quantisation). Without noise the AGC gain is `agc_rms / sqrt(sum of signal powers)`, so
//! `sqrt(2) x_AB = x_A + x_B` sample by sample, and the RMS per component is `agc_rms`. With
//! noise on the same identity fails by the size of the noise (the check is not vacuous).

use gnssrx::io::SampleFormat;
use gnssrx::sim::run::{simulate_to_memory, Simulation};
use gnssrx::sim::scenario::Scenario;
use num_complex::Complex32;

/// Largest |sqrt(2) x_AB - x_A - x_B| relative to agc_rms (f32 rounding of the sums).
const MAX_SUPERPOSITION_ERR: f32 = 1e-4;
/// RMS per component of the noise-free samples against agc_rms (the AGC uses the mean signal
/// power; the code/carrier products give a sample RMS within a few per cent of it).
const MAX_RMS_ERR: f64 = 0.05;
const AGC_RMS: f64 = 1.0;

fn scenario(prns: &[u8], noise: bool) -> Scenario {
    let mut sc = Scenario::default_static();
    sc.duration_s = 0.02;
    sc.output.sample_rate_hz = 2.0e6;
    sc.output.format = SampleFormat::Cf32;
    sc.output.agc_rms = Some(AGC_RMS);
    sc.output.noise = noise;
    sc.satellites.prns = Some(prns.to_vec());
    sc
}

fn samples(prns: &[u8], noise: bool) -> Vec<Complex32> {
    simulate_to_memory(&scenario(prns, noise)).unwrap().0
}

/// Largest superposition error and the RMS per component of x_AB.
fn superposition(a: u8, b: u8, noise: bool) -> (f32, f64) {
    let ab = samples(&[a, b], noise);
    let (xa, xb) = (samples(&[a], noise), samples(&[b], noise));
    assert_eq!(ab.len(), xa.len());
    let worst = ab
        .iter()
        .zip(xa.iter().zip(&xb))
        .map(|(s, (p, q))| (s * std::f32::consts::SQRT_2 - p - q).norm())
        .fold(0.0f32, f32::max);
    let rms = (ab
        .iter()
        .map(|z| (z.re as f64).powi(2) + (z.im as f64).powi(2))
        .sum::<f64>()
        / (2 * ab.len()) as f64)
        .sqrt();
    (worst / AGC_RMS as f32, rms)
}

#[test]
fn noise_off_gives_the_sum_of_the_signals() {
    let sim = Simulation::new(&Scenario::default_static()).unwrap();
    let (a, b) = (sim.satellites[0].eph.prn.0, sim.satellites[1].eph.prn.0);
    let (err, rms) = superposition(a, b, false);
    eprintln!("noise off: superposition error {err:.2e}, rms {rms:.4}");
    assert!(err <= MAX_SUPERPOSITION_ERR, "{err}");
    assert!((rms / AGC_RMS - 1.0).abs() <= MAX_RMS_ERR, "rms {rms}");
    let (err_noisy, _) = superposition(a, b, true);
    eprintln!("noise on: superposition error {err_noisy:.2e}");
    assert!(err_noisy > 0.1, "{err_noisy}");
}

#[test]
fn noise_off_parses_and_defaults_to_on() {
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("testdata/scenarios");
    let text = std::fs::read_to_string(dir.join("static.toml")).unwrap();
    let on = Scenario::from_toml(&text, std::path::Path::new("s.toml"), &dir).unwrap();
    assert!(on.output.noise);
    let off = Scenario::from_toml(
        &text.replace("format = \"ci8\"", "format = \"ci8\"\nnoise = false"),
        std::path::Path::new("s.toml"),
        &dir,
    )
    .unwrap();
    assert!(!off.output.noise);
}
