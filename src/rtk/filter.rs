//! The RTK float filter and its validated fix: an EKF over the rover position and the
//! single-differenced L1 ambiguities, updated with double-differenced code and carrier,
//! LAMBDA with the ratio test, partial fixing and fix-and-hold.
//!
//! Inputs: per epoch a base and a rover [`ObservationEpoch`] (matched by GPS time), an
//! [`OrbitSource`], the base position (ECEF, m). Outputs: [`RtkSolution`] (rover position and
//! baseline, ECEF, m; [`FixStatus`]; ratio; satellites used and fixed; the float covariance).
//! States: rover ECEF position (m) and one single-difference (rover - base) ambiguity per
//! satellite (cycles, index PRN - 1). With single-difference states a change of reference
//! satellite needs no state transformation: the double differences are formed anew each epoch
//! against the highest satellite. In `kinematic` and `dgps` modes the position is
//! re-initialised every epoch at the last estimate with a 30 m standard deviation (RTKLIB's
//! kinematic mode without receiver dynamics); in `static` it is carried.
//! Measurements: double-differenced code (m) and phase (m), weighted by elevation:
//! sigma^2 = a^2 + b^2 / sin^2(el) per receiver and satellite (a = b = 3 mm for phase, the
//! code 100 times that), the reference satellite's variance shared by all rows.
//! Cycle slips reset a satellite's ambiguity: LLI bit 0 on either receiver (a power failure,
//! RINEX epoch flag 1, resets all: [`RtkFilter::reset_ambiguities`]), an outage longer
//! than `max_outage_s`, a jump of code-minus-carrier, a phase change that disagrees with the
//! Doppler (when both receivers give Doppler), and a post-fit phase residual beyond the gate.
//! A phase with an unresolved half cycle (LLI bit 1) is not used.
//! Fix: the DD float ambiguities and their covariance go to [`super::lambda::resolve`]; a
//! fix must pass the ratio test and the bootstrapped success rate, and the fixed solution's
//! phase residuals must pass a chi-square test. After `hold_after_fixes` consecutive fixes the
//! integers are fed back as pseudo-measurements (fix-and-hold).
//! Units: metres, cycles (L1, 19.03 cm), seconds, radians.
//! References: RTKLIB 2.4 `rtkpos.c` (relpos, ddres, udbias, holdamb) and its manual,
//! appendix E.7; P. J. G. Teunissen, "The least-squares ambiguity decorrelation adjustment"
//! (1995); Misra and Enge, section 7.2.

use super::dd::{common_satellites, SatPair};
use super::lambda::{resolve, ArConfig, ArOutcome, LambdaError};
use crate::atmosphere::{AtmosphereModel, TropoMapping, TropoModel};
use crate::frames::{Ecef, Position};
use crate::navdata::OrbitSource;
use crate::observables::{ObservationEpoch, LLI_SLIP};
use crate::pvt::model::ReceiverPoint;
use crate::pvt::{dop_from_enu_los, PvtConfig, PvtSolver};
use crate::signal::{Prn, L1_WAVELENGTH_M};
use crate::special::chi2_inverse_survival;
use crate::time::GpsTime;
use nalgebra::{DMatrix, DVector, Vector3};

/// GPS PRNs 1-32: one ambiguity slot each.
const MAX_PRN: usize = 32;
/// Position states (ECEF x, y, z).
const NP: usize = 3;
/// State vector length.
const NX: usize = NP + MAX_PRN;

/// Processing mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RtkMode {
    /// Code double differences only (differential GPS).
    Dgps,
    /// The rover does not move: its position is carried from epoch to epoch.
    Static,
    /// The rover moves freely: its position is re-initialised every epoch.
    Kinematic,
}

/// Solution quality (RTKLIB's Q: 1 fixed, 2 float, 4 DGPS).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FixStatus {
    Fixed,
    Float,
    Dgps,
}

impl FixStatus {
    /// RTKLIB `.pos` quality flag.
    pub fn rtklib_q(self) -> u8 {
        match self {
            FixStatus::Fixed => 1,
            FixStatus::Float => 2,
            FixStatus::Dgps => 4,
        }
    }
    /// NMEA GGA fix quality (4 RTK fixed, 5 RTK float, 2 DGPS).
    pub fn gga_quality(self) -> u8 {
        match self {
            FixStatus::Fixed => 4,
            FixStatus::Float => 5,
            FixStatus::Dgps => 2,
        }
    }
}

/// Tunables of the RTK filter, with their defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct RtkConfig {
    pub mode: RtkMode,
    /// Elevation mask, deg (default 15).
    pub elevation_mask_deg: f64,
    /// Phase error model sigma^2 = a^2 + b^2 / sin^2(el) per receiver, m (3 mm, 3 mm).
    pub phase_sigma_a_m: f64,
    pub phase_sigma_b_m: f64,
    /// Code sigma over phase sigma (default 100).
    pub code_phase_ratio: f64,
    /// Standard deviation of the position re-initialised each epoch (kinematic, dgps), m.
    pub position_reset_sigma_m: f64,
    /// Initial standard deviation of a new ambiguity, cycles (default 30 m / lambda).
    pub ambiguity_init_sigma_cycles: f64,
    /// Ambiguity random walk, cycles / sqrt(s) (default 1e-4 m / lambda).
    pub ambiguity_noise_cycles_per_sqrt_s: f64,
    /// A satellite unseen for longer than this has its ambiguity reset, s (default 150).
    pub max_outage_s: f64,
    /// Code-minus-carrier jump (either receiver) that flags a slip, m (default 5).
    pub cmc_slip_threshold_m: f64,
    /// Doppler-vs-phase disagreement that flags a slip, cycles per second of interval
    /// (default 1.0, at least 1 cycle).
    pub doppler_slip_cycles_per_s: f64,
    /// Post-fit DD phase residual that flags a slip: beyond this many sigma and 5 cm.
    pub phase_gate_sigma: f64,
    /// Epochs whose common satellites' GDOP (from the rover) exceeds this give no solution
    /// (default 30, the single-point solver's limit).
    pub max_gdop: f64,
    /// A fix whose fixed-position precision (3-D sigma) is worse than this is reported as
    /// float and not held, m (default 0.25: a fixed position no better than a few decimetres
    /// is not worth the risk).
    pub max_fixed_sigma_m: f64,
    /// Ambiguity resolution settings (ratio 3 by default).
    pub ar: ArConfig,
    /// Fix-and-hold after this many consecutive fixed epochs (0: never hold; default 1).
    pub hold_after_fixes: usize,
    /// Variance of the held integers, cycles^2 (default 0.001).
    pub hold_variance_cycles2: f64,
    /// False-alarm probability of the fixed solution's residual test (default 1e-3).
    pub fixed_residual_p_false_alarm: f64,
    /// Apply the Saastamoinen troposphere to both receivers (default on).
    pub tropo: bool,
}

impl Default for RtkConfig {
    fn default() -> Self {
        RtkConfig {
            mode: RtkMode::Kinematic,
            elevation_mask_deg: 15.0,
            phase_sigma_a_m: 0.003,
            phase_sigma_b_m: 0.003,
            code_phase_ratio: 100.0,
            position_reset_sigma_m: 30.0,
            ambiguity_init_sigma_cycles: 30.0 / L1_WAVELENGTH_M,
            ambiguity_noise_cycles_per_sqrt_s: 1e-4 / L1_WAVELENGTH_M,
            max_outage_s: 150.0,
            cmc_slip_threshold_m: 5.0,
            doppler_slip_cycles_per_s: 1.0,
            phase_gate_sigma: 5.0,
            max_gdop: 30.0,
            max_fixed_sigma_m: 0.25,
            ar: ArConfig::default(),
            hold_after_fixes: 1,
            hold_variance_cycles2: 0.001,
            fixed_residual_p_false_alarm: 1e-3,
            tropo: true,
        }
    }
}

/// A configuration value out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("rtk config: {field}: expected {expected}, found {found}")]
pub struct RtkConfigError {
    pub field: &'static str,
    pub expected: &'static str,
    pub found: f64,
}

impl RtkConfig {
    /// Check every value's range.
    pub fn validate(&self) -> Result<(), RtkConfigError> {
        let checks: [(&'static str, f64, bool, &'static str); 9] = [
            (
                "elevation_mask_deg",
                self.elevation_mask_deg,
                (0.0..90.0).contains(&self.elevation_mask_deg),
                "0 <= mask < 90",
            ),
            (
                "phase_sigma_a_m",
                self.phase_sigma_a_m,
                self.phase_sigma_a_m > 0.0,
                "> 0",
            ),
            (
                "phase_sigma_b_m",
                self.phase_sigma_b_m,
                self.phase_sigma_b_m >= 0.0,
                ">= 0",
            ),
            (
                "code_phase_ratio",
                self.code_phase_ratio,
                self.code_phase_ratio >= 1.0,
                ">= 1",
            ),
            (
                "position_reset_sigma_m",
                self.position_reset_sigma_m,
                self.position_reset_sigma_m > 0.0,
                "> 0",
            ),
            (
                "ambiguity_init_sigma_cycles",
                self.ambiguity_init_sigma_cycles,
                self.ambiguity_init_sigma_cycles > 0.0,
                "> 0",
            ),
            (
                "ar.ratio_threshold",
                self.ar.ratio_threshold,
                self.ar.ratio_threshold >= 1.0,
                ">= 1",
            ),
            (
                "ar.min_success_rate",
                self.ar.min_success_rate,
                (0.0..=1.0).contains(&self.ar.min_success_rate),
                "0..1",
            ),
            (
                "hold_variance_cycles2",
                self.hold_variance_cycles2,
                self.hold_variance_cycles2 > 0.0,
                "> 0",
            ),
        ];
        for (field, found, ok, expected) in checks {
            if !ok || !found.is_finite() {
                return Err(RtkConfigError {
                    field,
                    expected,
                    found,
                });
            }
        }
        Ok(())
    }
}

/// One epoch's RTK solution.
#[derive(Debug, Clone, PartialEq)]
pub struct RtkSolution {
    /// The rover's time tag.
    pub t: GpsTime,
    pub rover: Position<Ecef>,
    /// Rover minus base, ECEF, m.
    pub baseline_ecef_m: Vector3<f64>,
    pub status: FixStatus,
    /// Ratio of the last integer search (0 when none ran).
    pub ratio: f64,
    /// Satellites in the double differences (reference included).
    pub sats: usize,
    /// Ambiguity combinations fixed (0 when float).
    pub fixed_ambiguities: usize,
    /// Position covariance of the float solution, ECEF, m^2.
    pub position_covariance_m2: [[f64; 3]; 3],
}

/// Why an epoch gave no RTK solution (an outcome, not an error).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RtkNoSolution {
    /// Fewer than 5 common satellites above the mask (4 double differences).
    #[error("{common} common satellites above the mask (need 5)")]
    TooFewSatellites { common: usize },
    /// No rover position to start from: its single-point fix failed.
    #[error("no single-point fix of the rover to start from")]
    NoSeed,
    /// The common satellites' geometry is too weak (GDOP above the limit).
    #[error("GDOP {gdop:.1} of the common satellites is above {limit}")]
    WeakGeometry { gdop: f64, limit: f64 },
    /// The filter's innovation covariance was not positive definite.
    #[error("the innovation covariance is singular")]
    Singular,
}

/// Counters of what the filter did, for the summary.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct RtkCounters {
    /// Epochs after which every ambiguity was reset (RINEX epoch flag 1).
    pub power_failures: usize,
    pub slips_lli: usize,
    pub slips_outage: usize,
    pub slips_cmc: usize,
    pub slips_doppler: usize,
    pub slips_residual: usize,
    /// Fixes refused by the fixed-solution residual test after passing the ratio test.
    pub fixes_refused_residuals: usize,
    pub partial_fixes: usize,
    pub holds: usize,
}

/// The last observation of a satellite at one receiver (for slip detection).
#[derive(Debug, Clone, Copy, Default)]
struct LastObs {
    t: Option<GpsTime>,
    cmc_m: f64,
    phase_cycles: Option<f64>,
    doppler_hz: Option<f64>,
}

/// The RTK filter for one base-rover pair.
#[derive(Clone)]
pub struct RtkFilter {
    config: RtkConfig,
    base: ReceiverPoint,
    atmosphere: AtmosphereModel,
    spp: PvtSolver,
    x: DVector<f64>,
    p: DMatrix<f64>,
    has_position: bool,
    active: [bool; MAX_PRN],
    last_t: Option<GpsTime>,
    last_rover: [LastObs; MAX_PRN],
    last_base: [LastObs; MAX_PRN],
    consecutive_fixes: usize,
    pub counters: RtkCounters,
    sats: Vec<SatPair>,
}

/// Elevation-dependent variance a^2 + b^2 / sin^2(el), m^2.
fn el_variance(a: f64, b: f64, el_rad: f64) -> f64 {
    let s = el_rad.sin().max(0.05);
    a * a + b * b / (s * s)
}

/// One set of double differences, linearised at a state.
struct DdSystem {
    /// Residuals y - h(x), m: phase rows first, then code rows.
    v: DVector<f64>,
    /// Design matrix over the full state (NX columns).
    h: DMatrix<f64>,
    r: DMatrix<f64>,
    /// PRN index of each phase row's satellite.
    phase_sats: Vec<usize>,
    /// PRN index of the reference satellite.
    ref_k: usize,
    n_phase: usize,
}

impl RtkFilter {
    /// A filter for a base at `base_position` (ECEF, m).
    pub fn new(
        config: RtkConfig,
        base_position: Position<Ecef>,
    ) -> Result<RtkFilter, RtkConfigError> {
        config.validate()?;
        let spp = PvtSolver::new(
            PvtConfig {
                elevation_mask_deg: config.elevation_mask_deg.min(10.0),
                iono: false,
                ..Default::default()
            },
            None,
        )
        .map_err(|_| RtkConfigError {
            field: "elevation_mask_deg",
            expected: "a mask the single-point solver accepts",
            found: config.elevation_mask_deg,
        })?;
        let atmosphere = AtmosphereModel {
            iono: None,
            tropo: if config.tropo {
                TropoModel::Saastamoinen
            } else {
                TropoModel::Off
            },
            tropo_mapping: TropoMapping::BlackEisner,
        };
        Ok(RtkFilter {
            config,
            base: ReceiverPoint::new(base_position),
            atmosphere,
            spp,
            x: DVector::zeros(NX),
            p: DMatrix::zeros(NX, NX),
            has_position: false,
            active: [false; MAX_PRN],
            last_t: None,
            last_rover: [LastObs::default(); MAX_PRN],
            last_base: [LastObs::default(); MAX_PRN],
            consecutive_fixes: 0,
            counters: RtkCounters::default(),
            sats: Vec::with_capacity(MAX_PRN),
        })
    }

    pub fn config(&self) -> &RtkConfig {
        &self.config
    }

    /// Forget every ambiguity (a receiver reported a power failure: RINEX epoch flag 1).
    pub fn reset_ambiguities(&mut self) {
        self.counters.power_failures += 1;
        for k in 0..MAX_PRN {
            self.reset_ambiguity(k);
        }
        self.consecutive_fixes = 0;
    }

    fn reset_ambiguity(&mut self, k: usize) {
        self.active[k] = false;
        self.x[NP + k] = 0.0;
        for j in 0..NX {
            self.p[(NP + k, j)] = 0.0;
            self.p[(j, NP + k)] = 0.0;
        }
    }

    fn rover_position(&self) -> Position<Ecef> {
        Position::new(self.x[0], self.x[1], self.x[2])
    }

    /// Process one matched pair of epochs.
    pub fn step(
        &mut self,
        base: &ObservationEpoch,
        rover: &ObservationEpoch,
        orbits: &dyn OrbitSource,
    ) -> Result<RtkSolution, RtkNoSolution> {
        let cfg = self.config.clone();
        let t = rover.t_rx;
        // Position: seed from the single-point fix, re-initialise (kinematic, dgps).
        let spp = self.spp.solve(rover, orbits).ok();
        if !self.has_position {
            let Some(s) = spp.as_ref() else {
                return Err(RtkNoSolution::NoSeed);
            };
            self.x.fixed_rows_mut::<3>(0).copy_from(&s.position.xyz_m);
            self.has_position = true;
            self.set_position_variance(cfg.position_reset_sigma_m.powi(2));
        } else if cfg.mode != RtkMode::Static {
            self.set_position_variance(cfg.position_reset_sigma_m.powi(2));
        }
        let dt = self.last_t.map_or(0.0, |l| t.seconds_since(l));
        // Ambiguity random walk.
        let q = cfg.ambiguity_noise_cycles_per_sqrt_s.powi(2) * dt.abs();
        for k in 0..MAX_PRN {
            if self.active[k] {
                self.p[(NP + k, NP + k)] += q;
            }
        }
        let rover_point = ReceiverPoint::new(self.rover_position());
        let mut sats = std::mem::take(&mut self.sats);
        common_satellites(
            base,
            rover,
            &self.base,
            &rover_point,
            orbits,
            &self.atmosphere,
            cfg.elevation_mask_deg.to_radians(),
            &mut sats,
        );
        let los_enu: Vec<Vector3<f64>> = sats
            .iter()
            .map(|s| {
                let (_, los) = s.rover_model(&rover_point, &self.atmosphere, t);
                rover_point.position.enu_rotation() * los
            })
            .collect();
        let gdop = dop_from_enu_los(&los_enu).map_or(f64::INFINITY, |d| d.gdop);
        let result = if sats.len() >= 5 && gdop > cfg.max_gdop {
            Err(RtkNoSolution::WeakGeometry {
                gdop,
                limit: cfg.max_gdop,
            })
        } else {
            self.step_with(&sats, base, rover, dt)
        };
        self.sats = sats;
        self.last_t = Some(t);
        result
    }

    fn set_position_variance(&mut self, var: f64) {
        for i in 0..NP {
            for j in 0..NX {
                self.p[(i, j)] = 0.0;
                self.p[(j, i)] = 0.0;
            }
            self.p[(i, i)] = var;
        }
    }

    fn detect_slips(
        &mut self,
        sats: &[SatPair],
        base: &ObservationEpoch,
        rover: &ObservationEpoch,
    ) {
        let cfg = self.config.clone();
        for s in sats {
            let k = s.prn.0 as usize - 1;
            if k >= MAX_PRN {
                continue;
            }
            let mut slip = None;
            for (o, last, t) in [
                (&s.rover, &self.last_rover[k], rover.t_rx),
                (&s.base, &self.last_base[k], base.t_rx),
            ] {
                if o.lli & LLI_SLIP != 0 {
                    slip = slip.or(Some(0));
                }
                let Some(lt) = last.t else {
                    continue;
                };
                let dt = t.seconds_since(lt);
                if dt > cfg.max_outage_s {
                    slip = slip.or(Some(1));
                    continue;
                }
                if let Some(ph) = o.carrier_phase_cycles {
                    let cmc = o.pseudorange_m - L1_WAVELENGTH_M * ph;
                    if last.phase_cycles.is_some()
                        && (cmc - last.cmc_m).abs() > cfg.cmc_slip_threshold_m
                    {
                        slip = slip.or(Some(2));
                    }
                    if let (Some(lp), Some(d0), Some(d1)) =
                        (last.phase_cycles, last.doppler_hz, o.doppler_hz)
                    {
                        // Phase grows with range; Doppler is positive when approaching.
                        let predicted = -0.5 * (d0 + d1) * dt;
                        let gate = (cfg.doppler_slip_cycles_per_s * dt.abs()).max(1.0);
                        if ((ph - lp) - predicted).abs() > gate {
                            slip = slip.or(Some(3));
                        }
                    }
                }
            }
            if let Some(kind) = slip {
                if self.active[k] {
                    match kind {
                        0 => self.counters.slips_lli += 1,
                        1 => self.counters.slips_outage += 1,
                        2 => self.counters.slips_cmc += 1,
                        _ => self.counters.slips_doppler += 1,
                    }
                }
                self.reset_ambiguity(k);
            }
        }
        // Remember this epoch's observations.
        for s in sats {
            let k = s.prn.0 as usize - 1;
            if k >= MAX_PRN {
                continue;
            }
            for (o, last, t) in [
                (&s.rover, &mut self.last_rover[k], rover.t_rx),
                (&s.base, &mut self.last_base[k], base.t_rx),
            ] {
                *last = LastObs {
                    t: Some(t),
                    cmc_m: o
                        .carrier_phase_cycles
                        .map_or(0.0, |ph| o.pseudorange_m - L1_WAVELENGTH_M * ph),
                    phase_cycles: o.carrier_phase_cycles,
                    doppler_hz: o.doppler_hz,
                };
            }
        }
    }

    fn step_with(
        &mut self,
        sats: &[SatPair],
        base: &ObservationEpoch,
        rover: &ObservationEpoch,
        _dt: f64,
    ) -> Result<RtkSolution, RtkNoSolution> {
        let cfg = self.config.clone();
        if sats.len() < 5 {
            return Err(RtkNoSolution::TooFewSatellites { common: sats.len() });
        }
        let use_phase = cfg.mode != RtkMode::Dgps;
        if use_phase {
            self.detect_slips(sats, base, rover);
            // Satellites without phase this epoch lose their ambiguity's continuity only
            // through the outage rule; new ones start from code minus carrier.
            for s in sats {
                let k = s.prn.0 as usize - 1;
                if let (Some(ph), false) = (s.sd_phase_m, self.active[k]) {
                    self.x[NP + k] = (ph - s.sd_code_m) / L1_WAVELENGTH_M;
                    self.p[(NP + k, NP + k)] = cfg.ambiguity_init_sigma_cycles.powi(2);
                    self.active[k] = true;
                }
            }
        }
        // Measurement update, with post-fit slip rejection (at most 3 satellites per epoch).
        let x0 = self.x.clone();
        let p0 = self.p.clone();
        let mut excluded: Vec<usize> = Vec::new();
        let mut sys;
        loop {
            sys = self.dd_system(sats, rover.t_rx, use_phase, &excluded);
            let Some(s) = sys.as_ref() else {
                return Err(RtkNoSolution::TooFewSatellites {
                    common: sats.len() - excluded.len(),
                });
            };
            self.update(&s.v, &s.h, &s.r)?;
            if !use_phase || excluded.len() >= 3 {
                break;
            }
            // Post-fit residuals of the phase rows.
            let post = self.dd_system(sats, rover.t_rx, use_phase, &excluded);
            let Some(post) = post else { break };
            let tripped = (0..post.n_phase).any(|i| {
                post.v[i].abs() / post.r[(i, i)].sqrt() > cfg.phase_gate_sigma
                    && post.v[i].abs() > 0.05
            });
            if !tripped {
                break;
            }
            // Which satellite slipped? A slip of the reference moves every row, so each
            // satellite of the phase rows and the reference is tried in turn: the one whose
            // exclusion leaves the smallest normalised phase residuals is taken.
            let mut cands = post.phase_sats.clone();
            cands.push(post.ref_k);
            let active0 = self.active;
            let mut best: Option<(usize, f64)> = None;
            for &k in &cands {
                self.x.copy_from(&x0);
                self.p.copy_from(&p0);
                self.active = active0;
                self.reset_ambiguity(k);
                let mut ex = excluded.clone();
                ex.push(k);
                let Some(trial) = self.dd_system(sats, rover.t_rx, use_phase, &ex) else {
                    continue;
                };
                if self.update(&trial.v, &trial.h, &trial.r).is_err() {
                    continue;
                }
                let Some(after) = self.dd_system(sats, rover.t_rx, use_phase, &ex) else {
                    continue;
                };
                let score = (0..after.n_phase)
                    .map(|i| after.v[i] * after.v[i] / after.r[(i, i)])
                    .sum::<f64>()
                    / after.n_phase.max(1) as f64;
                if best.map_or(true, |b| score < b.1) {
                    best = Some((k, score));
                }
            }
            self.active = active0;
            let Some((k, _)) = best else { break };
            // Reset that satellite's ambiguity and redo the update from the prior.
            self.counters.slips_residual += 1;
            self.x.copy_from(&x0);
            self.p.copy_from(&p0);
            self.reset_ambiguity(k);
            excluded.push(k);
            self.consecutive_fixes = 0;
        }
        let Some(sys) = sys else {
            return Err(RtkNoSolution::TooFewSatellites { common: sats.len() });
        };
        let n_sats = sys.v.len() - sys.n_phase + 1;
        let mut status = if use_phase {
            FixStatus::Float
        } else {
            FixStatus::Dgps
        };
        let mut ratio = 0.0;
        let mut fixed_count = 0;
        let mut position = self.rover_position();
        if use_phase && sys.n_phase >= cfg.ar.min_fixed {
            match self.try_fix(sats, rover.t_rx, &sys) {
                Ok(Some((pos, r, n, hold))) => {
                    position = pos;
                    ratio = r;
                    fixed_count = n;
                    status = FixStatus::Fixed;
                    self.consecutive_fixes += 1;
                    if cfg.hold_after_fixes > 0 && self.consecutive_fixes >= cfg.hold_after_fixes {
                        if let Some((h, v)) = hold {
                            let rr =
                                DMatrix::identity(v.len(), v.len()) * cfg.hold_variance_cycles2;
                            if self.update(&v, &h, &rr).is_ok() {
                                self.counters.holds += 1;
                            }
                        }
                    }
                }
                Ok(None) => self.consecutive_fixes = 0,
                Err(FixAttempt::Ratio(r)) => {
                    ratio = r;
                    self.consecutive_fixes = 0;
                }
            }
        }
        let mut cov = [[0.0; 3]; 3];
        for (i, row) in cov.iter_mut().enumerate() {
            for (j, c) in row.iter_mut().enumerate() {
                *c = self.p[(i, j)];
            }
        }
        Ok(RtkSolution {
            t: rover.t_rx,
            rover: position,
            baseline_ecef_m: position.xyz_m - self.base.position.xyz_m,
            status,
            ratio,
            sats: n_sats,
            fixed_ambiguities: fixed_count,
            position_covariance_m2: cov,
        })
    }

    /// Double differences at the current state; `None` with fewer than 4.
    fn dd_system(
        &self,
        sats: &[SatPair],
        t: GpsTime,
        use_phase: bool,
        excluded: &[usize],
    ) -> Option<DdSystem> {
        let cfg = &self.config;
        let rover_point = ReceiverPoint::new(self.rover_position());
        struct Row {
            k: usize,
            el: f64,
            model_sd_m: f64,
            los: Vector3<f64>,
            var_phase: f64,
            var_code: f64,
            phase_sd_m: Option<f64>,
            code_sd_m: f64,
        }
        let mut rows: Vec<Row> = Vec::with_capacity(sats.len());
        for s in sats {
            let k = s.prn.0 as usize - 1;
            if excluded.contains(&k) {
                continue;
            }
            let (rm, los) = s.rover_model(&rover_point, &self.atmosphere, t);
            let vp = el_variance(
                cfg.phase_sigma_a_m,
                cfg.phase_sigma_b_m,
                s.rover_elevation_rad,
            ) + el_variance(
                cfg.phase_sigma_a_m,
                cfg.phase_sigma_b_m,
                s.base_elevation_rad,
            );
            let phase_sd_m = if use_phase && self.active[k] {
                s.sd_phase_m
            } else {
                None
            };
            rows.push(Row {
                k,
                el: s.base_elevation_rad,
                model_sd_m: rm - s.base_model_m,
                los,
                var_phase: vp,
                var_code: vp * cfg.code_phase_ratio.powi(2),
                phase_sd_m,
                code_sd_m: s.sd_code_m,
            });
        }
        if rows.len() < 5 {
            return None;
        }
        // Reference: the highest satellite with phase (or the highest, code only).
        let refi = (0..rows.len())
            .filter(|&i| !use_phase || rows[i].phase_sd_m.is_some())
            .max_by(|&a, &b| rows[a].el.total_cmp(&rows[b].el))?;
        let rf = &rows[refi];
        let phase_rows: Vec<usize> = if use_phase {
            (0..rows.len())
                .filter(|&i| i != refi && rows[i].phase_sd_m.is_some())
                .collect()
        } else {
            Vec::new()
        };
        let code_rows: Vec<usize> = (0..rows.len()).filter(|&i| i != refi).collect();
        let m = phase_rows.len() + code_rows.len();
        if code_rows.len() < 4 {
            return None;
        }
        let mut v = DVector::zeros(m);
        let mut h = DMatrix::zeros(m, NX);
        let mut r = DMatrix::zeros(m, m);
        let lam = L1_WAVELENGTH_M;
        for (row, &i) in phase_rows.iter().enumerate() {
            let s = &rows[i];
            let (pi, pr) = (s.phase_sd_m.unwrap_or(0.0), rf.phase_sd_m.unwrap_or(0.0));
            let hx = s.model_sd_m - rf.model_sd_m + lam * (self.x[NP + s.k] - self.x[NP + rf.k]);
            v[row] = (pi - pr) - hx;
            let g = -s.los + rf.los;
            for c in 0..3 {
                h[(row, c)] = g[c];
            }
            h[(row, NP + s.k)] = lam;
            h[(row, NP + rf.k)] = -lam;
            for (col, &j) in phase_rows.iter().enumerate() {
                r[(row, col)] = rf.var_phase + if i == j { s.var_phase } else { 0.0 };
            }
        }
        let np = phase_rows.len();
        for (q, &i) in code_rows.iter().enumerate() {
            let row = np + q;
            let s = &rows[i];
            v[row] = (s.code_sd_m - rf.code_sd_m) - (s.model_sd_m - rf.model_sd_m);
            let g = -s.los + rf.los;
            for c in 0..3 {
                h[(row, c)] = g[c];
            }
            for (qq, &j) in code_rows.iter().enumerate() {
                r[(row, np + qq)] = rf.var_code + if i == j { s.var_code } else { 0.0 };
            }
        }
        Some(DdSystem {
            v,
            h,
            r,
            phase_sats: phase_rows.iter().map(|&i| rows[i].k).collect(),
            ref_k: rows[refi].k,
            n_phase: np,
        })
    }

    /// The active state indices: position and active ambiguities.
    fn active_indices(&self) -> Vec<usize> {
        (0..NP)
            .chain((0..MAX_PRN).filter(|&k| self.active[k]).map(|k| NP + k))
            .collect()
    }

    /// EKF update x += K v, P = (I - K H) P on the active states.
    fn update(
        &mut self,
        v: &DVector<f64>,
        h_full: &DMatrix<f64>,
        r: &DMatrix<f64>,
    ) -> Result<(), RtkNoSolution> {
        let idx = self.active_indices();
        let n = idx.len();
        let m = v.len();
        let h = DMatrix::from_fn(m, n, |i, j| h_full[(i, idx[j])]);
        let p = DMatrix::from_fn(n, n, |i, j| self.p[(idx[i], idx[j])]);
        let ph = &p * h.transpose();
        let s = &h * &ph + r;
        let chol = s.cholesky().ok_or(RtkNoSolution::Singular)?;
        let k = ph * chol.inverse();
        let dx = &k * v;
        let ikh = DMatrix::identity(n, n) - &k * &h;
        // Joseph form keeps P symmetric and positive.
        let pn = &ikh * &p * ikh.transpose() + &k * r * k.transpose();
        for (a, &ia) in idx.iter().enumerate() {
            self.x[ia] += dx[a];
            for (b, &ib) in idx.iter().enumerate() {
                self.p[(ia, ib)] = pn[(a, b)];
            }
        }
        Ok(())
    }

    /// Try to fix the DD ambiguities of the phase rows of `sys`. Ok(Some(position, ratio,
    /// combinations fixed, hold pseudo-measurements)) on a validated fix.
    #[allow(clippy::type_complexity)]
    fn try_fix(
        &mut self,
        sats: &[SatPair],
        t: GpsTime,
        sys: &DdSystem,
    ) -> Result<
        Option<(
            Position<Ecef>,
            f64,
            usize,
            Option<(DMatrix<f64>, DVector<f64>)>,
        )>,
        FixAttempt,
    > {
        let cfg = self.config.clone();
        let n = sys.n_phase;
        // D: DD ambiguities from the state: columns of the phase rows' design over the
        // ambiguity states, divided by lambda.
        let idx = self.active_indices();
        let ni = idx.len();
        let d = DMatrix::from_fn(n, ni, |i, j| {
            sys.h[(i, idx[j])] / L1_WAVELENGTH_M * (if idx[j] >= NP { 1.0 } else { 0.0 })
        });
        let xa = DVector::from_fn(ni, |i, _| self.x[idx[i]]);
        let pa = DMatrix::from_fn(ni, ni, |i, j| self.p[(idx[i], idx[j])]);
        let a = &d * &xa;
        let q = &d * &pa * d.transpose();
        let qv: Vec<f64> = (0..n * n).map(|k| q[(k / n, k % n)]).collect();
        let outcome = match resolve(a.as_slice(), &qv, &cfg.ar) {
            Ok(o) => o,
            Err(LambdaError::NotPositiveDefinite { .. }) | Err(_) => return Ok(None),
        };
        let fix = match outcome {
            ArOutcome::Fixed(f) => f,
            ArOutcome::Float { ratio } => return Err(FixAttempt::Ratio(ratio)),
        };
        let p_rows = fix.rows.len();
        let c = DMatrix::from_fn(p_rows, n, |i, j| fix.rows[i][j]);
        let cd = &c * &d; // combinations over the active states
        let zv = DVector::from_column_slice(&fix.values);
        let innov = &zv - &cd * &xa;
        let s = &cd * &pa * cd.transpose();
        let Some(chol) = s.cholesky() else {
            return Ok(None);
        };
        let x_fix = &xa + &pa * cd.transpose() * chol.solve(&innov);
        // Precision of the fixed position: P - P Cd^T S^-1 Cd P over the position block.
        let pc = &pa * cd.transpose();
        let p_fix = &pa - &pc * chol.solve(&pc.transpose());
        let sigma_fixed_m = (0..NP).map(|i| p_fix[(i, i)]).sum::<f64>().max(0.0).sqrt();
        if sigma_fixed_m > cfg.max_fixed_sigma_m {
            return Err(FixAttempt::Ratio(fix.ratio));
        }
        // Validate: DD phase residuals at the fixed state against a chi-square bound.
        let saved = self.x.clone();
        for (i, &ii) in idx.iter().enumerate() {
            self.x[ii] = x_fix[i];
        }
        let post = self.dd_system(sats, t, true, &[]);
        let pos = self.rover_position();
        self.x.copy_from(&saved);
        let Some(post) = post else { return Ok(None) };
        let np = post.n_phase;
        let rp = post.r.view((0, 0), (np, np)).into_owned();
        let vp = post.v.rows(0, np).into_owned();
        let chi2 = match rp.cholesky() {
            Some(ch) => vp.dot(&ch.solve(&vp)),
            None => return Ok(None),
        };
        let bound = chi2_inverse_survival(cfg.fixed_residual_p_false_alarm, np as f64);
        if chi2 > bound {
            self.counters.fixes_refused_residuals += 1;
            return Err(FixAttempt::Ratio(fix.ratio));
        }
        if fix.full.is_none() {
            self.counters.partial_fixes += 1;
        }
        // Hold: the fixed combinations over the full state.
        let h_hold = DMatrix::from_fn(p_rows, NX, |i, j| {
            idx.iter()
                .position(|&ii| ii == j)
                .map_or(0.0, |col| cd[(i, col)])
        });
        let v_hold = innov;
        Ok(Some((pos, fix.ratio, p_rows, Some((h_hold, v_hold)))))
    }
}

/// A fix attempt that did not validate (the ratio reached).
enum FixAttempt {
    Ratio(f64),
}

/// The PRN of state slot `k` (helper for reports).
pub fn prn_of_slot(k: usize) -> Prn {
    Prn(k as u8 + 1)
}
