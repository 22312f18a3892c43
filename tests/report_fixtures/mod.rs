//! Synthetic PVT solutions and observation epochs for the report tests: a receiver near a
//! given point, satellites on straight az/el tracks, DOP computed from the geometry, C/N0
//! rising with elevation, seeded noise.
// Each test crate uses a different subset of these helpers.
#![allow(dead_code)]

use gnssrx::frames::{Ecef, Enu, Lla, Position, Vector};
use gnssrx::observables::{ObservationEpoch, SatObservation};
use gnssrx::pvt::{dop_from_enu_los, Integrity, PvtSolution, RaimStatus, SatResidual};
use gnssrx::signal::Prn;
use gnssrx::time::GpsTime;
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Elevation mask of the synthetic solutions, deg.
pub const MASK_DEG: f64 = 10.0;

/// A satellite on a straight track: azimuth/elevation at t = 0 and their rates, deg and deg/s.
#[derive(Debug, Clone, Copy)]
pub struct Track {
    pub prn: u8,
    pub az0_deg: f64,
    pub el0_deg: f64,
    pub az_rate_deg_s: f64,
    pub el_rate_deg_s: f64,
}

impl Track {
    pub fn at(&self, t_s: f64) -> (f64, f64) {
        (
            (self.az0_deg + self.az_rate_deg_s * t_s).rem_euclid(360.0),
            self.el0_deg + self.el_rate_deg_s * t_s,
        )
    }
}

/// Nine satellites, some rising, some setting over two hours.
pub fn tracks() -> Vec<Track> {
    let tr = |prn, az0_deg, el0_deg, az_rate_deg_s, el_rate_deg_s| Track {
        prn,
        az0_deg,
        el0_deg,
        az_rate_deg_s,
        el_rate_deg_s,
    };
    vec![
        tr(2, 40.0, 5.0, 0.004, 0.008),
        tr(5, 120.0, 60.0, 0.006, -0.007),
        tr(12, 200.0, 35.0, -0.003, 0.004),
        tr(13, 300.0, 75.0, 0.010, -0.006),
        tr(15, 260.0, 20.0, 0.002, -0.004),
        tr(18, 80.0, 45.0, -0.005, 0.002),
        tr(20, 160.0, 12.0, 0.003, 0.006),
        tr(29, 340.0, 30.0, -0.004, -0.003),
        tr(30, 10.0, -5.0, 0.002, 0.009),
    ]
}

/// One solution at `t` with position `pos`, optional ENU velocity, and the satellites of
/// `tracks` at `t_s`: used above the mask, residuals for all above the horizon.
pub fn solution(
    t: GpsTime,
    t_s: f64,
    pos: Position<Ecef>,
    vel_enu_m_s: Option<[f64; 3]>,
    tracks: &[Track],
) -> PvtSolution {
    let mut residuals = Vec::new();
    let mut los = Vec::new();
    let mut used = Vec::new();
    for tr in tracks {
        let (az, el) = tr.at(t_s);
        if el < 0.0 {
            continue;
        }
        let use_it = el >= MASK_DEG;
        if use_it {
            let (a, e) = (az.to_radians(), el.to_radians());
            los.push(Vector3::new(a.sin() * e.cos(), a.cos() * e.cos(), e.sin()));
            used.push(Prn(tr.prn));
        }
        residuals.push(SatResidual {
            prn: Prn(tr.prn),
            azimuth_deg: az,
            elevation_deg: el,
            residual_m: use_it.then_some(0.0),
            iono_m: 0.0,
            tropo_m: 0.0,
            used: use_it,
        });
    }
    let dop = dop_from_enu_los(&los).expect("at least four satellites above the mask");
    let velocity_m_s = vel_enu_m_s.map(|v| {
        let enu: Vector<Enu> = Vector::new(v[0], v[1], v[2]);
        enu.to_ecef_at(&pos)
    });
    PvtSolution {
        t,
        t_rx: t,
        position: pos,
        velocity_m_s,
        clock_bias_m: 0.0,
        clock_drift_m_s: velocity_m_s.map(|_| 0.0),
        dop,
        raim: if used.len() >= 5 {
            RaimStatus::Passed
        } else {
            RaimStatus::Unavailable
        },
        chi2: None,
        chi2_threshold: None,
        iterations: 3,
        integrity: Integrity {
            protection: None,
            alert_limit_m: 50.0,
            valid: used.len() >= 5,
        },
        screened_out: vec![],
        sats_used: used,
        residuals,
    }
}

/// The epoch of observations belonging to a solution: C/N0 from 35 dB-Hz at the horizon to
/// 50 dB-Hz at the zenith.
pub fn epoch_for(sol: &PvtSolution) -> ObservationEpoch {
    ObservationEpoch {
        t_rx: sol.t_rx,
        sample: None,
        sats: sol
            .residuals
            .iter()
            .map(|r| SatObservation {
                prn: r.prn,
                pseudorange_m: 2.2e7,
                carrier_phase_cycles: None,
                doppler_hz: None,
                cn0_dbhz: Some(35.0 + 15.0 * r.elevation_deg.to_radians().sin()),
                lli: 0,
            })
            .collect(),
    }
}

/// The start of the synthetic runs: 2022-01-01 00:00:00 UTC (GPS week 2190, tow 518418 with
/// 18 leap seconds).
pub fn start() -> GpsTime {
    GpsTime::new(2190, 518_418.0)
}

/// A static run of `n` fixes every `dt_s` seconds about `reference`, with seeded Gaussian
/// noise of `sigma_h_m` per horizontal axis and `sigma_v_m` vertically; epochs in
/// `gap` are left out.
pub fn static_run(
    reference: &Lla,
    n: usize,
    dt_s: f64,
    sigma_h_m: f64,
    sigma_v_m: f64,
    gap: std::ops::Range<usize>,
    seed: u64,
) -> Vec<PvtSolution> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let nh = Normal::new(0.0, sigma_h_m).expect("valid sigma");
    let nv = Normal::new(0.0, sigma_v_m).expect("valid sigma");
    let origin = reference.to_ecef();
    let tracks = tracks();
    (0..n)
        .filter(|i| !gap.contains(i))
        .map(|i| {
            let t_s = i as f64 * dt_s;
            let e: Vector<Enu> = Vector::new(
                nh.sample(&mut rng),
                nh.sample(&mut rng),
                nv.sample(&mut rng),
            );
            let pos = origin + e.to_ecef_at(&origin);
            let v = [
                0.02 * nh.sample(&mut rng),
                0.02 * nh.sample(&mut rng),
                0.02 * nv.sample(&mut rng),
            ];
            solution(start().add_seconds(t_s), t_s, pos, Some(v), &tracks)
        })
        .collect()
}

/// Check that `xml` is one well-formed element tree (start/end tags balanced, attribute
/// values quoted, no raw '<' or unescaped '&' in text) and return the element names in
/// document order.
pub fn check_xml(xml: &str) -> Vec<String> {
    let mut stack: Vec<String> = Vec::new();
    let mut names = Vec::new();
    let mut rest = xml.trim_start();
    assert!(rest.starts_with("<?xml version=\"1.0\" encoding=\"UTF-8\"?>"));
    rest = &rest[rest.find("?>").unwrap() + 2..];
    let mut roots = 0;
    while let Some(open) = rest.find('<') {
        let text = &rest[..open];
        for (i, _) in text.match_indices('&') {
            let ent = &text[i..];
            assert!(
                ["&amp;", "&lt;", "&gt;", "&quot;", "&apos;"]
                    .iter()
                    .any(|e| ent.starts_with(e)),
                "unescaped & in {text:?}"
            );
        }
        assert!(!text.contains('>'), "stray '>' in text {text:?}");
        let close = rest[open..].find('>').unwrap() + open;
        let tag = &rest[open + 1..close];
        rest = &rest[close + 1..];
        if let Some(name) = tag.strip_prefix('/') {
            assert_eq!(stack.pop().as_deref(), Some(name), "mismatched </{name}>");
            continue;
        }
        let self_closing = tag.ends_with('/');
        let tag = tag.trim_end_matches('/');
        let name = tag.split_whitespace().next().unwrap().to_string();
        let attrs = tag[name.len()..].trim();
        assert_eq!(
            attrs.matches('"').count() % 2,
            0,
            "unbalanced quotes in <{tag}>"
        );
        assert!(!attrs.contains('<'));
        if stack.is_empty() {
            roots += 1;
        }
        names.push(name.clone());
        if !self_closing {
            stack.push(name);
        }
    }
    assert!(stack.is_empty(), "unclosed elements {stack:?}");
    assert!(rest.trim().is_empty());
    assert_eq!(roots, 1, "exactly one root element");
    names
}
