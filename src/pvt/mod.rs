//! Position, velocity and time from one epoch of GPS L1 C/A observables: iterative weighted
//! least squares with a Bancroft start, elevation mask, DOP, velocity and clock drift from
//! Doppler, and RAIM (residual chi-square test, exclusion of one faulty satellite).
//!
//! The predictions and their design rows come from the measurement model ([`model`]), which
//! the navigation filters share.
//!
//! Inputs: an [`ObservationEpoch`] (pseudoranges tagged with the receiver clock's GPS time),
//! an [`OrbitSource`] (broadcast ephemerides), optional Klobuchar coefficients, a
//! [`PvtConfig`]. Outputs: [`PvtSolution`] (ECEF position, velocity, clock bias and drift, DOP,
//! satellites used, integrity status, residuals) or a [`NoFix`] reason.
//! Units: metres, metres per second, seconds; clock bias in metres (c * dt), drift in m/s;
//! angles in radians inside, degrees in configuration and output.
//! References: IS-GPS-200 20.3.3.3.3.1 (user time correction), 20.3.3.4.3.4 (Earth
//! rotation); P. Misra and P. Enge, "Global Positioning System: Signals, Measurements, and
//! Performance", 2nd ed., sections 6.1-6.2 (linearised least squares, DOP) and 6.3 (velocity);
//! Parkinson & Axelrad 1988 (RAIM, see [`raim`]); Bancroft 1985 (see [`bancroft`]).
//!
//! Integrity ([`integrity`]): [`PvtSolver`] screens each epoch's measurements first (C/N0
//! floor, prediction check); every solution carries its protection levels and whether it is
//! valid (RAIM passed or excluded, HPL within the alert limit).

pub mod bancroft;
pub mod corrections;
pub mod integrity;
pub mod model;
pub mod raim;
pub mod smoothing;
pub mod stats;

pub use corrections::{ErrorModel, TropoMapping, TropoModel, Weighting};
pub use integrity::{
    Integrity, MeasurementScreen, ProtectionLevels, ScreenConfig, ScreenCounts, ScreenedOut,
};
pub use raim::RaimStatus;
pub use smoothing::{HatchConfig, HatchFilter};
pub use stats::{AccuracyStats, StatsReference};

use crate::atmosphere::AtmosphereModel;
use crate::frames::{Ecef, Position, Vector};
use crate::navdata::{IonoParams, OrbitSource, SatState};
use crate::observables::ObservationEpoch;
use crate::signal::{Prn, L1_WAVELENGTH_M};
use crate::time::GpsTime;
use crate::units::SPEED_OF_LIGHT_M_S;
use model::{ReceiverPoint, SatGeometry};
use nalgebra::{Matrix4, Vector3, Vector4};
use serde::{Serialize, Serializer};

/// Solver settings. Defaults: 10 deg mask, Klobuchar on (when coefficients are given),
/// Saastamoinen troposphere with Black-Eisner mapping, elevation weighting, RAIM with a false-alarm probability of 1e-5,
/// at most 10 iterations, convergence at 0.1 mm, GDOP limit 30, [`ErrorModel::default`],
/// protection levels at a missed-detection probability of 1e-3 against a 50 m horizontal alert
/// limit, the measurement screen of [`ScreenConfig::default`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PvtConfig {
    /// Satellites below this elevation are not used, deg.
    pub elevation_mask_deg: f64,
    /// Apply the Klobuchar correction (when coefficients are available).
    pub iono: bool,
    pub tropo: TropoModel,
    pub tropo_mapping: TropoMapping,
    pub weighting: Weighting,
    /// Run the residual test and fault exclusion.
    pub raim: bool,
    /// False-alarm probability of the chi-square test.
    pub raim_p_false_alarm: f64,
    pub max_iterations: usize,
    /// Stop iterating when the position/clock update is below this, m.
    pub convergence_m: f64,
    /// Reject solutions whose GDOP exceeds this.
    pub max_gdop: f64,
    /// A-priori measurement errors (weights and RAIM scale).
    pub errors: ErrorModel,
    /// Missed-detection probability of the protection levels.
    pub p_missed_detection: f64,
    /// Horizontal alert limit: a fix whose HPL exceeds it is invalid, m.
    pub alert_limit_m: f64,
    /// The per-satellite screen before the solver ([`PvtSolver`] only).
    pub screen: ScreenConfig,
}

impl Default for PvtConfig {
    fn default() -> Self {
        PvtConfig {
            elevation_mask_deg: 10.0,
            iono: true,
            tropo: TropoModel::Saastamoinen,
            tropo_mapping: TropoMapping::BlackEisner,
            weighting: Weighting::Elevation,
            raim: true,
            raim_p_false_alarm: 1e-5,
            max_iterations: 10,
            convergence_m: 1e-4,
            max_gdop: 30.0,
            errors: ErrorModel::default(),
            p_missed_detection: integrity::DEFAULT_P_MISSED_DETECTION,
            alert_limit_m: integrity::DEFAULT_ALERT_LIMIT_M,
            screen: ScreenConfig::default(),
        }
    }
}

/// A configuration value out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("PVT configuration: {field} = {value}: expected {expected}")]
pub struct ConfigError {
    pub field: &'static str,
    pub value: f64,
    pub expected: &'static str,
}

impl PvtConfig {
    /// Check every field's range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let check = |ok: bool, field, value, expected| {
            if ok {
                Ok(())
            } else {
                Err(ConfigError {
                    field,
                    value,
                    expected,
                })
            }
        };
        let m = self.elevation_mask_deg;
        check(
            (0.0..90.0).contains(&m),
            "elevation_mask_deg",
            m,
            "0 <= mask < 90",
        )?;
        let p = self.raim_p_false_alarm;
        check(p > 0.0 && p < 0.5, "raim_p_false_alarm", p, "0 < p < 0.5")?;
        let it = self.max_iterations as f64;
        check(self.max_iterations >= 1, "max_iterations", it, "at least 1")?;
        let c = self.convergence_m;
        check(
            c > 0.0 && c.is_finite(),
            "convergence_m",
            c,
            "a positive number",
        )?;
        let g = self.max_gdop;
        check(g > 1.0, "max_gdop", g, "greater than 1")?;
        let p = self.p_missed_detection;
        check(p > 0.0 && p < 0.5, "p_missed_detection", p, "0 < p < 0.5")?;
        let a = self.alert_limit_m;
        check(
            a > 0.0 && a.is_finite(),
            "alert_limit_m",
            a,
            "a positive number of metres",
        )?;
        if let Some(f) = self.screen.cn0_floor_dbhz {
            check(
                f.is_finite() && (0.0..=60.0).contains(&f),
                "screen.cn0_floor_dbhz",
                f,
                "0..60 dB-Hz",
            )?;
        }
        if let Some(g) = self.screen.prediction_gate_m {
            check(
                g > 0.0 && g.is_finite(),
                "screen.prediction_gate_m",
                g,
                "a positive number of metres",
            )?;
        }
        self.errors.validate()
    }
}

/// Dilution of precision (from the unweighted geometry, ENU axes at the solution).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Dop {
    pub gdop: f64,
    pub pdop: f64,
    pub hdop: f64,
    pub vdop: f64,
    pub tdop: f64,
}

/// One satellite's part in a solution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SatResidual {
    pub prn: Prn,
    pub azimuth_deg: f64,
    pub elevation_deg: f64,
    /// Measured minus modelled pseudorange after the final iteration, m (None below the mask,
    /// where the satellite was not modelled).
    pub residual_m: Option<f64>,
    /// Ionosphere and troposphere corrections applied, m.
    pub iono_m: f64,
    pub tropo_m: f64,
    /// Whether the satellite entered the final solution (false: below the mask or excluded).
    pub used: bool,
}

fn ser_position<S: Serializer>(p: &Position<Ecef>, s: S) -> Result<S::Ok, S::Error> {
    p.to_array().serialize(s)
}

fn ser_opt_vector<S: Serializer>(v: &Option<Vector<Ecef>>, s: S) -> Result<S::Ok, S::Error> {
    v.map(|v| v.to_array()).serialize(s)
}

/// The solution of one epoch.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PvtSolution {
    /// GPS time of the fix (receiver time tag corrected by the estimated clock bias).
    pub t: GpsTime,
    /// The epoch's receiver time tag.
    pub t_rx: GpsTime,
    #[serde(serialize_with = "ser_position", rename = "position_ecef_m")]
    pub position: Position<Ecef>,
    /// ECEF velocity from Doppler, m/s (None when fewer than 4 used satellites have Doppler).
    #[serde(serialize_with = "ser_opt_vector")]
    pub velocity_m_s: Option<Vector<Ecef>>,
    /// Receiver clock bias times c, m.
    pub clock_bias_m: f64,
    /// Receiver clock drift times c, m/s (with the velocity).
    pub clock_drift_m_s: Option<f64>,
    pub dop: Dop,
    pub sats_used: Vec<Prn>,
    pub raim: RaimStatus,
    /// Sum of squared normalised residuals and the test threshold (None with < 5 satellites).
    pub chi2: Option<f64>,
    pub chi2_threshold: Option<f64>,
    pub iterations: usize,
    pub residuals: Vec<SatResidual>,
    /// Protection levels and validity.
    pub integrity: Integrity,
    /// Measurements the screen kept out before the solver.
    pub screened_out: Vec<ScreenedOut>,
}

impl PvtSolution {
    /// Whether the fix may be used (RAIM passed or excluded and HPL within the alert limit).
    pub fn valid(&self) -> bool {
        self.integrity.valid
    }
}

/// Why an epoch gave no fix (an outcome, not an error).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum NoFix {
    /// Fewer than 4 satellites with an ephemeris above the mask.
    #[error("{usable} usable satellites (4 needed)")]
    TooFewSatellites { usable: usize },
    /// The normal equations are singular or the iteration diverged.
    #[error("least squares did not converge")]
    NotConverged,
    /// The geometry is too weak.
    #[error("GDOP {gdop:.1} above the limit")]
    PoorGeometry { gdop: f64 },
}

/// One satellite ready for the solver: measurement and state at its transmit time.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    prn: Prn,
    pseudorange_m: f64,
    doppler_hz: Option<f64>,
    cn0_dbhz: Option<f64>,
    state: SatState,
}

/// The linearised model at one state, for the included satellites.
struct Linearised {
    rows: Vec<Row>,
    /// Satellites below the mask: (candidate index, azimuth rad, elevation rad).
    below_mask: Vec<(usize, f64, f64)>,
}

/// One measurement row: design [-los, 1], residual, weight and the geometry behind them.
#[derive(Debug, Clone, Copy)]
struct Row {
    idx: usize,
    geometry: SatGeometry,
    residual_m: f64,
    weight: f64,
    iono_m: f64,
    tropo_m: f64,
}

struct Fit {
    position: Position<Ecef>,
    clock_m: f64,
    lin: Linearised,
    iterations: usize,
}

/// What every linearisation of one epoch shares.
#[derive(Clone, Copy)]
struct EpochContext<'a> {
    cfg: &'a PvtConfig,
    /// The corrections applied (the Klobuchar coefficients only when `cfg.iono`).
    atmosphere: AtmosphereModel,
    t_rx: GpsTime,
}

fn linearise(
    cands: &[Candidate],
    include: &[bool],
    pos: &Position<Ecef>,
    clock_m: f64,
    ctx: EpochContext<'_>,
    apply_mask: bool,
) -> Linearised {
    let EpochContext {
        cfg,
        atmosphere,
        t_rx,
    } = ctx;
    let rx = ReceiverPoint::new(*pos);
    let mask = cfg.elevation_mask_deg.to_radians();
    let mut rows = Vec::with_capacity(cands.len());
    let mut below_mask = Vec::new();
    for (i, c) in cands.iter().enumerate() {
        if !include[i] {
            continue;
        }
        let geometry = model::sat_geometry(&c.state, &rx);
        let (az, el) = (geometry.azimuth_rad, geometry.elevation_rad);
        if apply_mask && rx.near_earth && el < mask {
            below_mask.push((i, az, el));
            continue;
        }
        let (iono_m, tropo_m) = model::atmosphere_delays_m(&atmosphere, &rx, &geometry, t_rx);
        let predicted = model::pseudorange_from_parts(&c.state, geometry, clock_m, iono_m, tropo_m);
        let var = cfg.errors.variance_m2(
            cfg.weighting,
            el,
            c.cn0_dbhz,
            iono_m,
            atmosphere.iono.is_some(),
            cfg.tropo,
        );
        rows.push(Row {
            idx: i,
            geometry,
            residual_m: c.pseudorange_m - predicted.pseudorange_m,
            weight: 1.0 / var,
            iono_m,
            tropo_m,
        });
    }
    Linearised { rows, below_mask }
}

/// Weighted normal matrix and right-hand side for rows with design [-los, 1].
fn normal_equations(rows: &[Row], weighted: bool) -> (Matrix4<f64>, Vector4<f64>) {
    let mut n = Matrix4::zeros();
    let mut b = Vector4::zeros();
    for r in rows {
        let h = Vector4::from(model::design_row(&r.geometry.los));
        let w = if weighted { r.weight } else { 1.0 };
        n += h * h.transpose() * w;
        b += h * (w * r.residual_m);
    }
    (n, b)
}

fn iterate(
    cands: &[Candidate],
    include: &[bool],
    start: (Position<Ecef>, f64),
    ctx: EpochContext<'_>,
) -> Result<Fit, NoFix> {
    let cfg = ctx.cfg;
    let (mut pos, mut clock) = start;
    for it in 1..=cfg.max_iterations {
        let lin = linearise(cands, include, &pos, clock, ctx, true);
        if lin.rows.len() < 4 {
            return Err(NoFix::TooFewSatellites {
                usable: lin.rows.len(),
            });
        }
        let (n, b) = normal_equations(&lin.rows, true);
        let dx = n.try_inverse().ok_or(NoFix::NotConverged)? * b;
        if !dx.iter().all(|v| v.is_finite()) {
            return Err(NoFix::NotConverged);
        }
        pos = Position::from_vec(pos.xyz_m + Vector3::new(dx.x, dx.y, dx.z));
        clock += dx.w;
        if dx.norm() < cfg.convergence_m {
            let lin = linearise(cands, include, &pos, clock, ctx, true);
            if lin.rows.len() < 4 {
                return Err(NoFix::TooFewSatellites {
                    usable: lin.rows.len(),
                });
            }
            return Ok(Fit {
                position: pos,
                clock_m: clock,
                lin,
                iterations: it,
            });
        }
    }
    Err(NoFix::NotConverged)
}

/// DOP from line-of-sight unit vectors given in ENU (receiver to satellite).
pub fn dop_from_enu_los(los_enu: &[Vector3<f64>]) -> Option<Dop> {
    let mut n = Matrix4::zeros();
    for e in los_enu {
        let h = Vector4::new(-e.x, -e.y, -e.z, 1.0);
        n += h * h.transpose();
    }
    let q = n.try_inverse()?;
    let d = |v: f64| v.max(0.0).sqrt();
    Some(Dop {
        gdop: d(q.trace()),
        pdop: d(q[(0, 0)] + q[(1, 1)] + q[(2, 2)]),
        hdop: d(q[(0, 0)] + q[(1, 1)]),
        vdop: d(q[(2, 2)]),
        tdop: d(q[(3, 3)]),
    })
}

fn chi2_of(rows: &[Row]) -> f64 {
    rows.iter()
        .map(|r| r.weight * r.residual_m * r.residual_m)
        .sum()
}

/// Solve one epoch. `prior` (position, clock bias m) seeds the iteration; without it, a
/// Bancroft solution does. Satellites without a valid ephemeris, repeated PRNs and
/// pseudoranges outside 1e4..1e5 km (not a GPS range plus a receiver clock offset of up to
/// tens of ms) are left out.
pub fn solve_epoch(
    cfg: &PvtConfig,
    epoch: &ObservationEpoch,
    orbits: &dyn OrbitSource,
    iono: Option<&IonoParams>,
    prior: Option<(Position<Ecef>, f64)>,
) -> Result<PvtSolution, NoFix> {
    let mut cands: Vec<Candidate> = Vec::with_capacity(epoch.sats.len());
    for s in &epoch.sats {
        if cands.iter().any(|c| c.prn == s.prn)
            || !s.pseudorange_m.is_finite()
            || !(1.0e7..1.0e8).contains(&s.pseudorange_m)
        {
            continue;
        }
        let Some((_, state)) =
            model::transmit_state_from_pseudorange(orbits, s.prn, epoch.t_rx, s.pseudorange_m)
        else {
            continue;
        };
        cands.push(Candidate {
            prn: s.prn,
            pseudorange_m: s.pseudorange_m,
            doppler_hz: s.doppler_hz,
            cn0_dbhz: s.cn0_dbhz,
            state,
        });
    }
    if cands.len() < 4 {
        return Err(NoFix::TooFewSatellites {
            usable: cands.len(),
        });
    }
    let ctx = EpochContext {
        cfg,
        atmosphere: AtmosphereModel {
            iono: if cfg.iono { iono.copied() } else { None },
            tropo: cfg.tropo,
            tropo_mapping: cfg.tropo_mapping,
        },
        t_rx: epoch.t_rx,
    };
    let all = vec![true; cands.len()];
    let start = match prior {
        Some(p) => p,
        None => {
            let sats: Vec<Position<Ecef>> = cands.iter().map(|c| c.state.position).collect();
            let pr: Vec<f64> = cands
                .iter()
                .map(|c| c.pseudorange_m + SPEED_OF_LIGHT_M_S * c.state.clock_bias_s)
                .collect();
            bancroft::bancroft(&sats, &pr).ok_or(NoFix::NotConverged)?
        }
    };
    let mut fit = iterate(&cands, &all, start, ctx)?;
    let mut include = all.clone();
    let mut raim_status = RaimStatus::Unavailable;
    let mut chi2 = None;
    let mut threshold = None;
    let n = fit.lin.rows.len();
    if cfg.raim && n >= 5 {
        let t = chi2_of(&fit.lin.rows);
        let thr = raim::chi2_threshold(n - 4, cfg.raim_p_false_alarm);
        chi2 = Some(t);
        threshold = Some(thr);
        if t <= thr {
            raim_status = RaimStatus::Passed;
        } else {
            raim_status = RaimStatus::Failed;
            if n >= 6 {
                let mut best: Option<(f64, usize, Fit, f64, f64)> = None;
                for row in &fit.lin.rows {
                    let mut inc = all.clone();
                    inc[row.idx] = false;
                    let start = (fit.position, fit.clock_m);
                    let Ok(f) = iterate(&cands, &inc, start, ctx) else {
                        continue;
                    };
                    let m = f.lin.rows.len();
                    if m < 5 {
                        continue;
                    }
                    let tk = chi2_of(&f.lin.rows);
                    let thk = raim::chi2_threshold(m - 4, cfg.raim_p_false_alarm);
                    let ratio = tk / thk;
                    if ratio <= 1.0 && best.as_ref().map_or(true, |b| ratio < b.0) {
                        best = Some((ratio, row.idx, f, tk, thk));
                    }
                }
                if let Some((_, idx, f, tk, thk)) = best {
                    include[idx] = false;
                    raim_status = RaimStatus::Excluded {
                        prn: cands[idx].prn,
                    };
                    fit = f;
                    chi2 = Some(tk);
                    threshold = Some(thk);
                }
            }
        }
    }
    let rot = fit.position.enu_rotation();
    let los_enu: Vec<Vector3<f64>> = fit.lin.rows.iter().map(|r| rot * r.geometry.los).collect();
    let dop = dop_from_enu_los(&los_enu).ok_or(NoFix::NotConverged)?;
    if dop.gdop > cfg.max_gdop {
        return Err(NoFix::PoorGeometry { gdop: dop.gdop });
    }
    let weights: Vec<f64> = fit
        .lin
        .rows
        .iter()
        .map(|r| {
            let sigma = integrity::measurement_sigma_m(
                cands[r.idx].cn0_dbhz,
                r.geometry.elevation_rad,
                &cfg.errors,
            );
            1.0 / (sigma * sigma)
        })
        .collect();
    let protection = integrity::protection_levels(
        &los_enu,
        &weights,
        cfg.raim_p_false_alarm,
        cfg.p_missed_detection,
    );
    let raim_ok = matches!(
        raim_status,
        RaimStatus::Passed | RaimStatus::Excluded { .. }
    );
    let integrity = Integrity::judge(protection, raim_ok, cfg.alert_limit_m);
    let (velocity, drift) = match solve_velocity(&cands, &fit) {
        Some((v, d)) => (Some(v), Some(d)),
        None => (None, None),
    };
    let mut residuals: Vec<SatResidual> = fit
        .lin
        .rows
        .iter()
        .map(|r| SatResidual {
            prn: cands[r.idx].prn,
            azimuth_deg: r.geometry.azimuth_rad.to_degrees(),
            elevation_deg: r.geometry.elevation_rad.to_degrees(),
            residual_m: Some(r.residual_m),
            iono_m: r.iono_m,
            tropo_m: r.tropo_m,
            used: true,
        })
        .collect();
    let unused = linearise(
        &cands,
        &include.iter().map(|b| !b).collect::<Vec<_>>(),
        &fit.position,
        fit.clock_m,
        ctx,
        false,
    );
    for r in unused.rows {
        residuals.push(SatResidual {
            prn: cands[r.idx].prn,
            azimuth_deg: r.geometry.azimuth_rad.to_degrees(),
            elevation_deg: r.geometry.elevation_rad.to_degrees(),
            residual_m: Some(r.residual_m),
            iono_m: r.iono_m,
            tropo_m: r.tropo_m,
            used: false,
        });
    }
    for &(i, az, el) in &fit.lin.below_mask {
        residuals.push(SatResidual {
            prn: cands[i].prn,
            azimuth_deg: az.to_degrees(),
            elevation_deg: el.to_degrees(),
            residual_m: None,
            iono_m: 0.0,
            tropo_m: 0.0,
            used: false,
        });
    }
    residuals.sort_by_key(|r| r.prn);
    let mut sats_used: Vec<Prn> = fit.lin.rows.iter().map(|r| cands[r.idx].prn).collect();
    sats_used.sort();
    Ok(PvtSolution {
        t: epoch.t_rx.add_seconds(-fit.clock_m / SPEED_OF_LIGHT_M_S),
        t_rx: epoch.t_rx,
        position: fit.position,
        velocity_m_s: velocity,
        clock_bias_m: fit.clock_m,
        clock_drift_m_s: drift,
        dop,
        sats_used,
        raim: raim_status,
        chi2,
        chi2_threshold: threshold,
        iterations: fit.iterations,
        residuals,
        integrity,
        screened_out: Vec::new(),
    })
}

/// Velocity and clock drift from the Doppler of the used satellites (Misra & Enge 6.3):
/// -lambda * D = the range rate of [`model::predict_range_rate`], solved for the receiver's
/// velocity and clock drift.
fn solve_velocity(cands: &[Candidate], fit: &Fit) -> Option<(Vector<Ecef>, f64)> {
    let rows: Vec<(&Row, f64)> = fit
        .lin
        .rows
        .iter()
        .filter_map(|r| cands[r.idx].doppler_hz.map(|d| (r, d)))
        .collect();
    if rows.len() < 4 {
        return None;
    }
    let mut v = Vector4::<f64>::zeros();
    for _ in 0..3 {
        let mut n = Matrix4::zeros();
        let mut b = Vector4::zeros();
        let vr = Vector::new(v.x, v.y, v.z);
        for (r, doppler_hz) in &rows {
            let c = &cands[r.idx];
            let modelled =
                model::predict_range_rate(&c.state, &r.geometry, &fit.position, &vr, v.w);
            let observed = -L1_WAVELENGTH_M * doppler_hz;
            let h = Vector4::from(modelled.h_row);
            let w = r.geometry.elevation_rad.sin().powi(2).max(1e-3);
            n += h * h.transpose() * w;
            b += h * (w * (observed - modelled.range_rate_m_s));
        }
        let dx = n.try_inverse()? * b;
        v += dx;
        if dx.norm() < 1e-6 {
            break;
        }
    }
    v.iter()
        .all(|x| x.is_finite())
        .then(|| (Vector::new(v.x, v.y, v.z), v.w))
}

/// A stateful solver over a sequence of epochs: keeps the last fix as the next prior.
#[derive(Debug, Clone)]
pub struct PvtSolver {
    config: PvtConfig,
    iono: Option<IonoParams>,
    prior: Option<(Position<Ecef>, f64)>,
    screen: MeasurementScreen,
}

impl PvtSolver {
    /// A solver with a validated configuration; `iono` the broadcast Klobuchar coefficients.
    pub fn new(config: PvtConfig, iono: Option<IonoParams>) -> Result<PvtSolver, ConfigError> {
        config.validate()?;
        Ok(PvtSolver {
            screen: MeasurementScreen::new(config.screen),
            config,
            iono,
            prior: None,
        })
    }

    pub fn config(&self) -> &PvtConfig {
        &self.config
    }

    /// The measurements the screen has excluded so far.
    pub fn screen_counts(&self) -> integrity::ScreenCounts {
        self.screen.counts()
    }

    /// Replace the ionosphere coefficients (e.g. when a new subframe 4 page 18 arrives).
    pub fn set_iono(&mut self, iono: Option<IonoParams>) {
        self.iono = iono;
    }

    /// Solve one epoch after the measurement screen, seeded by the previous fix; when that
    /// fails, from a Bancroft start.
    pub fn solve(
        &mut self,
        epoch: &ObservationEpoch,
        orbits: &dyn OrbitSource,
    ) -> Result<PvtSolution, NoFix> {
        let (screened, out) = self.screen.screen(epoch);
        let epoch = &screened;
        let iono = self.iono.as_ref();
        let first = solve_epoch(&self.config, epoch, orbits, iono, self.prior);
        let result = match (first, self.prior) {
            (Err(NoFix::NotConverged), Some(_)) => {
                solve_epoch(&self.config, epoch, orbits, iono, None)
            }
            (r, _) => r,
        };
        match &result {
            Ok(s) if s.raim != RaimStatus::Failed => {
                self.prior = Some((s.position, s.clock_bias_m));
            }
            Ok(_) => {}
            Err(_) => self.prior = None,
        }
        result.map(|mut s| {
            s.screened_out = out;
            s
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dop_hand_case() {
        // One satellite at zenith, three on the horizon 120 deg apart. Normal matrix
        // H^T H = [[1.5,0,0,0],[0,1.5,0,0],[0,0,1,-1],[0,0,-1,4]]; its inverse gives
        // HDOP = sqrt(4/3), VDOP = sqrt(4/3), TDOP = sqrt(1/3), PDOP = sqrt(8/3), GDOP = sqrt(3).
        let s3 = 3f64.sqrt() / 2.0;
        let los = [
            Vector3::new(0.0, 0.0, 1.0),
            Vector3::new(0.0, 1.0, 0.0),
            Vector3::new(s3, -0.5, 0.0),
            Vector3::new(-s3, -0.5, 0.0),
        ];
        let d = dop_from_enu_los(&los).unwrap();
        assert!((d.hdop - (4.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!((d.vdop - (4.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!((d.tdop - (1.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!((d.pdop - (8.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!((d.gdop - 3f64.sqrt()).abs() < 1e-12);
        assert!(dop_from_enu_los(&los[..3]).is_none());
    }

    #[test]
    fn config_validation() {
        assert!(PvtConfig::default().validate().is_ok());
        let bad = PvtConfig {
            elevation_mask_deg: 95.0,
            ..Default::default()
        };
        assert_eq!(bad.validate().unwrap_err().field, "elevation_mask_deg");
        let bad = PvtConfig {
            raim_p_false_alarm: 0.0,
            ..Default::default()
        };
        assert!(bad.validate().is_err());
        let bad = PvtConfig {
            errors: ErrorModel {
                sisre_m: f64::NAN,
                ..Default::default()
            },
            ..Default::default()
        };
        assert_eq!(bad.validate().unwrap_err().field, "errors.sisre_m");
    }
}
