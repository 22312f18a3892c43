//! Simulation orchestration: scenario -> constellation, geometry grids, IF blocks, truth.
//!
//! Inputs: a validated [`Scenario`]. Outputs: IF samples through a [`SampleSink`] per antenna
//! (files via `io::SampleWriter`, or memory), [`Truth`], the broadcast navigation data
//! ([`Simulation::broadcast_nav`], written as `nav.rnx`), and a [`RunSummary`].
//! Units: seconds, Hz, metres.
//!
//! Time base: sample `n` of every file is taken at receiver-clock time `t_rx = n / fs` after
//! the scenario start (the start is the receiver-clock reading of sample 0). Antennas of one
//! receiver share its clock; separate receivers have independent clocks (seeded from the
//! scenario seed and the receiver index) and independent noise.
//!
//! Synthesis: blocks of `ceil(fs / 1000)` samples (about 1 ms). For each block and satellite
//! the code and carrier phase at the first and one-past-last sample come from the satellite's
//! [`SatTrack`] (exact geometry every [`GRID_STEP_S`], cubic interpolation), giving a start
//! phase and a constant rate within the block (the phase error of that linearisation is
//! a T^2 / (8 lambda) = 3e-5 cycles at 5 g over 1 ms). Blocks are computed in parallel (rayon)
//! in chunks and written in order; every block depends only on (scenario, block index), so the
//! output is identical for any thread count.
//!
//! References: see `geometry` (signal model), `synth` (kernel, noise, C/N0), IS-GPS-200
//! 20.3.2 (data bit timing: bit edges on code epochs, subframes on 6 s of GPS time).

use crate::atmosphere::{TropoMapping, TropoModel};
use crate::frames::{Ecef, Position, Vector};
use crate::io::rinex::nav::{write_nav, NavFile};
use crate::io::{IoError, SampleFormat, SampleSource, SampleWriter, SourceConfig, TwoBitOptions};
use crate::navdata::{Ephemeris, IonoParams, UtcParams};
use crate::signal::{ca_code, Prn, L1_WAVELENGTH_M};
use crate::sim::clock::ReceiverClock;
use crate::sim::constellation::{ephemerides_at, nominal_ephemerides, NOMINAL_IONO};
use crate::sim::errors::{
    multipath_code_error_chips, ErrorBudget, ErrorPreset, SatErrors, SatMultipath, TruthAtmosphere,
    CHIP_M,
};
use crate::sim::geometry::TruthModel;
use crate::sim::geometry::{
    AntennaPath, AtmosphereModel, ClockModel, LineOfSight, LosSample, SatTrack, GRID_STEP_S,
};
use crate::sim::navbits;
use crate::sim::scenario::{CodeFault, ConstellationSource, NavDataMode, Scenario, ScenarioError};
use crate::sim::synth::{
    code_table, splitmix, CodeTable, Quantiser, SatBlock, SynthTables, CODE_ONE_CHIP,
    MAX_PERIODS_PER_BLOCK,
};
use crate::sim::trajectory::Trajectory;
use crate::sim::truth::{AntennaTruth, ReceiverTruthRow, SatTruthRow, Truth};
use crate::time::GpsTime;
use crate::units::SPEED_OF_LIGHT_M_S;
use nalgebra::Vector3;
use num_complex::Complex32;
use rayon::prelude::*;
use std::sync::Arc;

/// Early-late spacing for which the truth's `multipath_code_m` is given (the receiver's
/// default `--correlator-spacing`), chips.
pub const TRUTH_CORRELATOR_SPACING_CHIPS: f64 = 0.4;
/// Name of the navigation file `simulate_to_dir` writes beside the IF files.
pub const NAV_FILE: &str = "nav.rnx";
/// Blocks per parallel chunk (50 ms at the usual block length).
const CHUNK_BLOCKS: usize = 50;
/// Taps of the optional front-end filter (windowed sinc, Blackman window).
const LOWPASS_TAPS: usize = 31;
/// Spacing of the elevation checks that decide which satellites rise above the mask, s.
const VISIBILITY_CHECK_S: f64 = 10.0;
/// Seconds of navigation data before the start (transmit times precede reception by ~70 ms;
/// the data stream starts at the subframe boundary at least this long before the start).
const NAV_LEAD_S: f64 = 1.0;
/// Subframe length, s (IS-GPS-200 20.3.2: 300 bits at 50 bit/s).
const SUBFRAME_S: f64 = 6.0;
/// SV health of `satellites.unhealthy` PRNs: all six bits set (IS-GPS-200 20.3.3.3.1.4: MSB
/// "some or all LNAV data bad", 5 LSBs 11111 "more than one combination").
pub const UNHEALTHY: u8 = 63;

/// Why a simulation failed.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// No satellite is above the mask for the first receiver.
    #[error("scenario {path}: no satellite above the {mask_deg} deg elevation mask")]
    NoSatellites { path: String, mask_deg: f64 },
    /// A satellite's LNAV message could not be encoded (a field out of its range).
    #[error("LNAV message of PRN {prn}: {reason}")]
    NavData { prn: u8, reason: String },
    /// Writing an output failed.
    #[error("{0}")]
    Output(String),
}

/// Where the samples of one antenna go.
pub trait SampleSink: Send {
    /// Take the next samples (format units; for real formats only `re` is meaningful).
    fn write(&mut self, samples: &[Complex32]) -> Result<(), SimError>;
}

impl SampleSink for Vec<Complex32> {
    fn write(&mut self, samples: &[Complex32]) -> Result<(), SimError> {
        self.extend_from_slice(samples);
        Ok(())
    }
}

/// A receiver clock as the geometry sees it.
struct ClockAdapter<'a>(&'a ReceiverClock);

impl ClockModel for ClockAdapter<'_> {
    fn bias_drift(&self, t_s: f64) -> (f64, f64) {
        (self.0.bias_s(t_s), self.0.drift_s_s(t_s))
    }
}

/// An antenna on a vehicle: body origin plus the lever arm rotated by the attitude.
struct AntennaOnBody<'a> {
    trajectory: &'a dyn Trajectory,
    lever_arm_b: Vector3<f64>,
}

impl AntennaPath for AntennaOnBody<'_> {
    fn position_velocity(&self, t_s: f64) -> (Position<Ecef>, Vector<Ecef>) {
        let s = self.trajectory.state(t_s);
        if self.lever_arm_b == Vector3::zeros() {
            return (s.position, s.velocity_m_s);
        }
        let arm_e = s.attitude * self.lever_arm_b;
        let rate_e = s.attitude * s.angular_rate_wrt_earth_rad_s().cross(&self.lever_arm_b);
        (
            s.position + Vector::from_vec(arm_e),
            s.velocity_m_s + Vector::from_vec(rate_e),
        )
    }
}

/// One receiver, built.
pub struct ReceiverModel {
    pub name: String,
    pub trajectory: Box<dyn Trajectory>,
    pub clock: ReceiverClock,
    pub antennas: Vec<(String, Vector3<f64>)>,
}

/// A satellite of the run with its navigation bit stream.
pub struct SatelliteModel {
    pub eph: Ephemeris,
    /// Data bits (+1/-1) from `Simulation::nav_start`, one per 20 ms of satellite time.
    pub bits: Vec<i8>,
    /// Code faults of this satellite (scenario `[[fault]]` tables).
    pub faults: Vec<CodeFault>,
    /// Truth minus broadcast orbit and clock, and multipath (scenario `[errors]`).
    pub errors: SatErrors,
    code: Box<CodeTable>,
}

impl SatelliteModel {
    /// Data bit of code period `period` (counted from the nav start, satellite time).
    #[inline]
    fn bit(&self, period: i64) -> i8 {
        let k = period.div_euclid(20);
        if k < 0 {
            return 1;
        }
        *self.bits.get(k as usize).unwrap_or(&1)
    }

    /// Code delay added by the faults in force at receiver time `t_s`, m.
    #[inline]
    pub fn code_fault_m(&self, t_s: f64) -> f64 {
        self.faults.iter().fold(0.0, |acc, f| acc + f.step_at(t_s))
    }

    /// The first sample after `from` and before `to` (exclusive bounds on `from`) at which the
    /// fault delay changes, or `to`.
    fn next_fault_change(&self, from: i64, to: i64, fs: f64) -> i64 {
        let mut next = to;
        for f in &self.faults {
            let end = f.duration_s.map(|d| f.start_s + d);
            for b in std::iter::once(f.start_s).chain(end) {
                let m = first_sample_at_or_after(b, fs);
                if m > from && m < next {
                    next = m;
                }
            }
        }
        next
    }
}

/// The first sample index `m` with `m / fs >= t_s` (in the f64 arithmetic the rest uses).
fn first_sample_at_or_after(t_s: f64, fs: f64) -> i64 {
    let mut m = (t_s * fs).ceil() as i64;
    while ((m - 1) as f64 / fs) >= t_s {
        m -= 1;
    }
    while (m as f64 / fs) < t_s {
        m += 1;
    }
    m
}

/// Everything needed to make the samples and truth of a scenario.
pub struct Simulation {
    pub scenario: Scenario,
    /// Receiver-clock reading of sample 0.
    pub start: GpsTime,
    /// GPS time of the first navigation bit (a subframe boundary before the start).
    pub nav_start: GpsTime,
    pub satellites: Vec<SatelliteModel>,
    pub receivers: Vec<ReceiverModel>,
    /// Every ephemeris of the constellation (the almanac source), health applied.
    pub constellation: Vec<Ephemeris>,
    /// Broadcast ionosphere coefficients (also when the ionosphere is switched off).
    pub iono: IonoParams,
    pub utc: UtcParams,
    pub quantiser: Quantiser,
    /// The resolved `[errors]` budget.
    pub errors: ErrorBudget,
    /// The simulator's own atmosphere (every budget but `ideal`'s).
    pub truth_atmosphere: Option<TruthAtmosphere>,
    tables: SynthTables,
}

/// What a run produced.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RunSummary {
    pub files: Vec<String>,
    pub satellites: Vec<SatelliteSummary>,
    pub duration_s: f64,
    pub sample_rate_hz: f64,
    pub elapsed_s: f64,
    pub sat_samples_per_s: f64,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct SatelliteSummary {
    pub prn: u8,
    pub cn0_dbhz: f64,
    pub elevation_deg: f64,
}

/// The seed of stream `what` for receiver `rx` and antenna `ant`.
fn derive_seed(seed: u64, what: u64, rx: usize, ant: usize) -> u64 {
    splitmix(
        splitmix(seed ^ what.wrapping_mul(0xA24B_AED4_963E_E407))
            ^ ((rx as u64) << 16 | ant as u64),
    )
}

impl Simulation {
    /// Build the constellation, receivers and bit streams of `scenario`.
    pub fn new(scenario: &Scenario) -> Result<Simulation, SimError> {
        scenario.validate()?;
        let start = scenario.start_time()?;
        let path = scenario.source_path.display().to_string();
        let invalid = |field: &str, reason: String| {
            SimError::Scenario(ScenarioError::Invalid {
                path: scenario.source_path.clone(),
                field: field.into(),
                reason,
            })
        };
        let budget = scenario.errors.resolve().map_err(|(f, r)| invalid(&f, r))?;
        let mid = start.add_seconds(scenario.duration_s / 2.0);
        let (ephs, iono, utc) = match scenario.constellation.source {
            ConstellationSource::Nominal => (
                nominal_ephemerides(mid),
                NOMINAL_IONO,
                UtcParams {
                    tot_s: 0.0,
                    wnt: (mid.week() % 256) as u16,
                    delta_t_ls_s: 18,
                    wn_lsf: (mid.week() % 256) as u16,
                    dn: 1,
                    delta_t_lsf_s: 18,
                    ..UtcParams::default()
                },
            ),
            ConstellationSource::Rinex => {
                let file = scenario.resolve(
                    scenario
                        .constellation
                        .rinex
                        .as_deref()
                        .unwrap_or_else(|| std::path::Path::new("")),
                );
                let nav = crate::io::rinex::nav::read_nav(&file)
                    .map_err(|e| invalid("constellation.rinex", e.to_string()))?;
                let ephs = ephemerides_at(&nav.store(), mid);
                if ephs.is_empty() {
                    return Err(invalid(
                        "constellation.rinex",
                        format!(
                            "{} has no GPS ephemeris valid at week {} tow {:.0}",
                            file.display(),
                            mid.week(),
                            mid.tow_s()
                        ),
                    ));
                }
                let mut utc = nav.utc.unwrap_or_default();
                if let Some(ls) = nav.leap_seconds {
                    utc.delta_t_ls_s = ls;
                }
                (ephs, nav.iono.unwrap_or(NOMINAL_IONO), utc)
            }
        };
        let mut ephs = ephs;
        for p in &scenario.satellites.unhealthy {
            let Some(e) = ephs.iter_mut().find(|e| e.prn.0 == *p) else {
                return Err(invalid(
                    "satellites.unhealthy",
                    format!("PRN {p} has no ephemeris in the constellation"),
                ));
            };
            e.health = UNHEALTHY;
        }
        let mut receivers = Vec::new();
        for (i, r) in scenario.receiver.iter().enumerate() {
            let trajectory = r
                .trajectory
                .build_in(&scenario.base_dir)
                .map_err(|e| invalid(&format!("receiver[{i}].trajectory"), e.to_string()))?;
            let clock = ReceiverClock::new(
                &r.clock,
                scenario.duration_s + 1.0,
                derive_seed(scenario.seed, 1, i, 0),
            )
            .map_err(|e| invalid(&format!("receiver[{i}].clock"), e.to_string()))?;
            let antennas = r
                .antennas()
                .into_iter()
                .map(|a| (a.name, Vector3::from(a.lever_arm_m)))
                .collect();
            receivers.push(ReceiverModel {
                name: r.name.clone(),
                trajectory,
                clock,
                antennas,
            });
        }
        // Satellite selection, seen from the first antenna of the first receiver.
        let rx0 = &receivers[0];
        let path0 = AntennaOnBody {
            trajectory: rx0.trajectory.as_ref(),
            lever_arm_b: rx0.antennas[0].1,
        };
        let clock0 = ClockAdapter(&rx0.clock);
        let sel = &scenario.satellites;
        let mask = sel.elevation_mask_deg.to_radians();
        let n_checks = (scenario.duration_s / VISIBILITY_CHECK_S).ceil() as usize + 1;
        let mut candidates: Vec<(Ephemeris, f64)> = ephs
            .iter()
            .filter(|e| sel.prns.as_ref().map_or(true, |p| p.contains(&e.prn.0)))
            .filter_map(|e| {
                let los = LineOfSight {
                    eph: *e,
                    t0: start,
                    path: &path0,
                    clock: &clock0,
                    atmosphere: AtmosphereModel::NONE,
                };
                let el0 = los.eval(0.0).elevation_rad;
                let up = (0..n_checks).any(|k| {
                    let t = (k as f64 * VISIBILITY_CHECK_S).min(scenario.duration_s);
                    los.eval(t).elevation_rad >= mask
                });
                up.then_some((*e, el0))
            })
            .collect();
        if let Some(p) = &sel.prns {
            if let Some(missing) = p.iter().find(|p| !ephs.iter().any(|e| e.prn.0 == **p)) {
                return Err(invalid(
                    "satellites.prns",
                    format!("PRN {missing} has no ephemeris in the constellation"),
                ));
            }
        }
        candidates.sort_by(|a, b| b.1.total_cmp(&a.1));
        if let Some(m) = sel.max_count {
            candidates.truncate(m);
        }
        candidates.sort_by_key(|c| c.0.prn);
        if candidates.is_empty() {
            return Err(SimError::NoSatellites {
                path,
                mask_deg: sel.elevation_mask_deg,
            });
        }
        for (i, f) in scenario.fault.iter().enumerate() {
            if !candidates.iter().any(|c| c.0.prn.0 == f.prn) {
                let simulated: Vec<u8> = candidates.iter().map(|c| c.0.prn.0).collect();
                return Err(invalid(
                    &format!("fault[{i}].prn"),
                    format!(
                        "expected one of the simulated satellites {simulated:?}, got PRN {}",
                        f.prn
                    ),
                ));
            }
        }
        let nav_start_tow = ((start.tow_s() - NAV_LEAD_S) / SUBFRAME_S).floor() * SUBFRAME_S;
        let nav_start = GpsTime::new(start.week(), nav_start_tow);
        let n_subframes = ((start.seconds_since(nav_start) + scenario.duration_s + 1.0)
            / SUBFRAME_S)
            .ceil() as usize
            + 1;
        let all_ephs: Vec<Ephemeris> = ephs.clone();
        let mut satellites = Vec::with_capacity(candidates.len());
        for (eph, _) in candidates {
            let bits = match scenario.nav_data {
                NavDataMode::Pilot => Vec::new(),
                NavDataMode::Lnav => navbits::lnav_bits(
                    &eph,
                    &all_ephs,
                    &iono,
                    &utc,
                    nav_start,
                    n_subframes,
                    scenario.subframes_4_5,
                )
                .map_err(|e| SimError::NavData {
                    prn: eph.prn.0,
                    reason: e.to_string(),
                })?,
            };
            satellites.push(SatelliteModel {
                errors: SatErrors::new(&budget, scenario.seed, eph.prn.0),
                faults: scenario
                    .fault
                    .iter()
                    .filter(|f| f.prn == eph.prn.0)
                    .cloned()
                    .collect(),
                eph,
                bits,
                code: code_table(&ca_code(eph.prn)),
            });
        }
        Ok(Simulation {
            quantiser: scenario.quantiser()?,
            scenario: scenario.clone(),
            start,
            nav_start,
            satellites,
            receivers,
            constellation: all_ephs,
            iono,
            utc,
            errors: budget,
            truth_atmosphere: budget.truth_atmosphere.then(|| {
                TruthAtmosphere::new(
                    &budget,
                    scenario.seed,
                    scenario.atmosphere.iono.then_some(iono),
                    scenario.atmosphere.tropo,
                )
            }),
            tables: SynthTables::new(),
        })
    }

    /// The navigation data the simulated signals carry, as a receiver decodes them (see
    /// `navbits::broadcast_ephemeris`): one ephemeris per simulated satellite (each broadcasts
    /// one issue for the whole run), in PRN order, and the subframe 4 page 18 ionosphere and
    /// UTC parameters. This is what `nav.rnx` holds.
    pub fn broadcast_nav(&self) -> Result<NavFile, SimError> {
        let content = |eph: &Ephemeris| {
            navbits::lnav_content(
                eph,
                &self.constellation,
                &self.iono,
                &self.utc,
                self.nav_start,
            )
        };
        let mut ephemerides = Vec::with_capacity(self.satellites.len());
        for s in &self.satellites {
            let e = navbits::broadcast_ephemeris(&content(&s.eph), self.nav_start).map_err(
                |reason| SimError::NavData {
                    prn: s.eph.prn.0,
                    reason,
                },
            )?;
            ephemerides.push(e);
        }
        let first = self.satellites[0].eph;
        let (iono, utc) =
            navbits::broadcast_iono_utc(&content(&first), self.nav_start).map_err(|reason| {
                SimError::NavData {
                    prn: first.prn.0,
                    reason,
                }
            })?;
        Ok(NavFile {
            ephemerides,
            iono: Some(iono),
            utc: Some(utc),
            leap_seconds: Some(utc.delta_t_ls_s),
        })
    }

    /// The delays applied: Klobuchar with the broadcast coefficients, the standard-atmosphere
    /// Saastamoinen troposphere with Black-Eisner mapping (the solver's default corrections).
    fn atmosphere(&self) -> AtmosphereModel {
        let tropo = if self.scenario.atmosphere.tropo {
            TropoModel::Saastamoinen
        } else {
            TropoModel::Off
        };
        AtmosphereModel {
            iono: self.scenario.atmosphere.iono.then_some(self.iono),
            tropo,
            tropo_mapping: TropoMapping::BlackEisner,
        }
    }

    /// The truth of satellite `s` for [`LineOfSight::eval_with`], or `None` under `ideal`
    /// (another preset whose every term is overridden to zero takes the truth path with
    /// zero errors: the same samples, a check of that path).
    pub fn truth_model<'a>(&'a self, s: &'a SatelliteModel) -> Option<TruthModel<'a>> {
        (self.errors.preset != ErrorPreset::Ideal || !self.errors.is_ideal()).then_some(
            TruthModel {
                sat: &s.errors,
                atmosphere: self.truth_atmosphere.as_ref(),
            },
        )
    }

    /// Number of samples in each file.
    pub fn total_samples(&self) -> u64 {
        (self.scenario.duration_s * self.scenario.output.sample_rate_hz).round() as u64
    }

    /// Samples per synthesis block.
    pub fn block_len(&self) -> usize {
        (self.scenario.output.sample_rate_hz * 1e-3).ceil() as usize
    }

    /// Antennas as (receiver index, antenna index, file stem).
    pub fn antennas(&self) -> Vec<(usize, usize, String)> {
        let mut v = Vec::new();
        for (i, r) in self.receivers.iter().enumerate() {
            for (j, (name, _)) in r.antennas.iter().enumerate() {
                let stem = if r.antennas.len() == 1 {
                    r.name.clone()
                } else {
                    format!("{}_{}", r.name, name)
                };
                v.push((i, j, stem));
            }
        }
        v
    }

    /// C/N0 (dB-Hz) of satellite `s` at receiver time `t_s` and elevation, or `None` when off.
    fn cn0_at(&self, prn: Prn, t_s: f64, el_rad: f64) -> Option<f64> {
        if el_rad < self.scenario.satellites.elevation_mask_deg.to_radians() {
            return None;
        }
        self.scenario.cn0.dbhz_at(prn.0, t_s, el_rad)
    }

    /// Amplitude for C/N0 `cn0_dbhz` relative to unit noise per component (see `synth`).
    fn amplitude(&self, cn0_dbhz: Option<f64>) -> f32 {
        let fs = self.scenario.output.sample_rate_hz;
        let real = !self.scenario.output.format.is_complex();
        match cn0_dbhz {
            None => 0.0,
            Some(c) => {
                let a = (2.0 * 10f64.powf(c / 10.0) / fs).sqrt();
                (if real {
                    a * std::f64::consts::SQRT_2
                } else {
                    a
                }) as f32
            }
        }
    }

    /// Run one antenna: samples to `sink`, `progress(samples done)` after each chunk.
    /// Returns the satellite truth of this antenna.
    pub fn run_antenna(
        &self,
        rx: usize,
        ant: usize,
        sink: &mut dyn SampleSink,
        progress: &mut dyn FnMut(u64),
    ) -> Result<AntennaTruth, SimError> {
        let receiver = &self.receivers[rx];
        let path = AntennaOnBody {
            trajectory: receiver.trajectory.as_ref(),
            lever_arm_b: receiver.antennas[ant].1,
        };
        let clock = ClockAdapter(&receiver.clock);
        let atmosphere = self.atmosphere();
        let los: Vec<LineOfSight<'_>> = self
            .satellites
            .iter()
            .map(|s| LineOfSight {
                eph: s.eph,
                t0: self.start,
                path: &path,
                clock: &clock,
                atmosphere,
            })
            .collect();
        let duration = self.scenario.duration_s;
        let tracks: Vec<SatTrack> = los
            .iter()
            .zip(&self.satellites)
            .map(|(l, s)| {
                SatTrack::build_with(l, self.truth_model(s), duration + 0.01, GRID_STEP_S)
            })
            .collect();
        // Each antenna has its own reflections.
        let station = (rx as u64) << 16 | ant as u64;
        let multipath: Vec<Option<SatMultipath>> = self
            .satellites
            .iter()
            .map(|s| s.errors.multipath(station))
            .collect();
        let mut renderer =
            BlockRenderer::new(self, &tracks, derive_seed(self.scenario.seed, 2, rx, ant));
        renderer.multipath = &multipath;
        let total = self.total_samples();
        let n_block = self.block_len() as u64;
        let n_blocks = total.div_ceil(n_block);
        // Double buffering: the sink writes chunk k on its own thread while the pool fills
        // chunk k + 1 (the writer's format conversion is serial).
        let chunk_len = CHUNK_BLOCKS * n_block as usize;
        let mut spare = vec![Complex32::new(0.0, 0.0); chunk_len];
        let mut first_block = 0u64;
        std::thread::scope(|scope| -> Result<(), SimError> {
            let mut sink_slot: Option<&mut dyn SampleSink> = Some(sink);
            let mut pending: Option<std::thread::ScopedJoinHandle<'_, _>> = None;
            while first_block < n_blocks {
                let blocks = (n_blocks - first_block).min(CHUNK_BLOCKS as u64);
                let first_sample = first_block * n_block;
                let samples = ((blocks * n_block).min(total - first_sample)) as usize;
                let mut buf = std::mem::take(&mut spare);
                buf.resize(chunk_len, Complex32::new(0.0, 0.0));
                buf[..samples]
                    .par_chunks_mut(n_block as usize)
                    .enumerate()
                    .for_each(|(j, out)| {
                        renderer.render(first_sample + j as u64 * n_block, out);
                    });
                buf.truncate(samples);
                if let Some(h) = pending.take() {
                    let (s, b, r): (&mut dyn SampleSink, Vec<Complex32>, Result<(), SimError>) = h
                        .join()
                        .map_err(|_| SimError::Output("sample writer thread panicked".into()))?;
                    r?;
                    sink_slot = Some(s);
                    spare = b;
                }
                let s = sink_slot
                    .take()
                    .ok_or_else(|| SimError::Output("sample sink lost".into()))?;
                pending = Some(scope.spawn(move || {
                    let r = s.write(&buf);
                    (s, buf, r)
                }));
                first_block += blocks;
                progress(first_sample + samples as u64);
            }
            if let Some(h) = pending.take() {
                let (_, _, r) = h
                    .join()
                    .map_err(|_| SimError::Output("sample writer thread panicked".into()))?;
                r?;
            }
            Ok(())
        })?;
        // Satellite truth.
        let rate = self.scenario.truth.satellite_rate_hz;
        let n_rows = (duration * rate).floor() as usize + 1;
        let mut rows = Vec::with_capacity(n_rows * self.satellites.len());
        for k in 0..n_rows {
            let t = k as f64 / rate;
            for ((s, l), mp) in self.satellites.iter().zip(&los).zip(&multipath) {
                rows.push(self.sat_truth(s, l, mp.as_ref(), t));
            }
        }
        Ok(AntennaTruth {
            receiver: receiver.name.clone(),
            antenna: receiver.antennas[ant].0.clone(),
            satellites: rows,
        })
    }

    /// Satellite time since the nav start of the signal arriving at receiver time `t_rx_s`
    /// with pseudorange `p_m`, s.
    #[inline]
    fn sv_time(&self, t_rx_s: f64, p_m: f64) -> f64 {
        self.start.seconds_since(self.nav_start) + t_rx_s - p_m / SPEED_OF_LIGHT_M_S
    }

    fn sat_truth(
        &self,
        s: &SatelliteModel,
        los: &LineOfSight<'_>,
        mp: Option<&SatMultipath>,
        t: f64,
    ) -> SatTruthRow {
        let truth = self.truth_model(s);
        let x: LosSample = los.eval_with(t, truth);
        let dt = 1e-3;
        let before = los.eval_with(t - dt, truth).phase_range_m;
        let after = los.eval_with(t + dt, truth).phase_range_m;
        let reflection = mp.map(|m| m.at(t, x.elevation_rad));
        let doppler_hz = -(after - before) / (2.0 * dt) / L1_WAVELENGTH_M;
        let code_fault_m = s.code_fault_m(t);
        let pseudorange_m = x.pseudorange_m + code_fault_m;
        let sv = self.sv_time(t, pseudorange_m);
        let period = (sv * 1e3).floor();
        let code_phase_chips = (sv * 1e3 - period) * 1023.0;
        SatTruthRow {
            t_rx_s: t,
            prn: s.eph.prn,
            range_m: x.range_m,
            pseudorange_m,
            code_fault_m,
            carrier_phase_cycles: x.phase_range_m / L1_WAVELENGTH_M,
            doppler_hz,
            code_phase_chips,
            elevation_rad: x.elevation_rad,
            azimuth_rad: x.azimuth_rad,
            cn0_dbhz: self.cn0_at(s.eph.prn, t, x.elevation_rad),
            iono_m: x.iono_m,
            tropo_m: x.tropo_m,
            sat_clock_s: x.sat_clock_s,
            rx_clock_s: x.rx_clock_s,
            data_bit: s.bit(period as i64),
            t_tx: x.t_tx,
            sat_position: x.sat_position,
            orbit_rac_m: x.orbit_rac_m,
            orbit_los_m: x.orbit_los_m,
            sat_clock_error_m: x.sat_clock_error_m,
            iono_model_m: x.iono_model_m,
            tropo_model_m: x.tropo_model_m,
            reflection,
            multipath_code_m: reflection.map_or(0.0, |r| {
                multipath_code_error_chips(
                    r.amplitude,
                    r.delay_chips,
                    r.phase_rad,
                    TRUTH_CORRELATOR_SPACING_CHIPS,
                ) * CHIP_M
            }),
        }
    }

    /// Receiver truth rows of receiver `rx`.
    pub fn receiver_truth(&self, rx: usize) -> Vec<ReceiverTruthRow> {
        let r = &self.receivers[rx];
        let rate = self.scenario.truth.receiver_rate_hz;
        let n = (self.scenario.duration_s * rate).floor() as usize + 1;
        (0..n)
            .map(|k| {
                let t = k as f64 / rate;
                let s = r.trajectory.state(t);
                let (roll, pitch, heading) = s.euler_ned_rad();
                ReceiverTruthRow {
                    t_s: t,
                    time: self.start.add_seconds(t),
                    position: s.position,
                    velocity_m_s: s.velocity_m_s,
                    acceleration_m_s2: s.acceleration_m_s2,
                    roll_rad: roll,
                    pitch_rad: pitch,
                    heading_rad: heading.rem_euclid(std::f64::consts::TAU),
                    clock_bias_s: r.clock.bias_s(t),
                    clock_drift_s_s: r.clock.drift_s_s(t),
                }
            })
            .collect()
    }

    /// C/N0 and elevation of every satellite at the start, seen by the first antenna.
    pub fn satellite_summary(&self) -> Vec<SatelliteSummary> {
        let r = &self.receivers[0];
        let path = AntennaOnBody {
            trajectory: r.trajectory.as_ref(),
            lever_arm_b: r.antennas[0].1,
        };
        let clock = ClockAdapter(&r.clock);
        self.satellites
            .iter()
            .map(|s| {
                let los = LineOfSight {
                    eph: s.eph,
                    t0: self.start,
                    path: &path,
                    clock: &clock,
                    atmosphere: self.atmosphere(),
                };
                let el = los.eval(0.0).elevation_rad;
                SatelliteSummary {
                    prn: s.eph.prn.0,
                    cn0_dbhz: self.cn0_at(s.eph.prn, 0.0, el).unwrap_or(0.0),
                    elevation_deg: el.to_degrees(),
                }
            })
            .collect()
    }
}

/// Makes the samples of one antenna, block by block.
struct BlockRenderer<'a> {
    sim: &'a Simulation,
    tracks: &'a [SatTrack],
    /// Each satellite's reflected ray at this antenna (empty: none).
    multipath: &'a [Option<SatMultipath>],
    noise_key: u64,
    /// Thermal noise on (scenario `output.noise`).
    noise: bool,
    gain: f32,
    real: bool,
    /// Front-end filter taps (complex, centred on the IF), or empty.
    filter: Vec<Complex32>,
}

impl<'a> BlockRenderer<'a> {
    fn new(sim: &'a Simulation, tracks: &'a [SatTrack], noise_key: u64) -> BlockRenderer<'a> {
        let out = &sim.scenario.output;
        let fs = out.sample_rate_hz;
        let real = !out.format.is_complex();
        let filter = match out.lowpass_hz {
            None => Vec::new(),
            Some(b) => bandpass_taps(b, out.if_hz, fs, real),
        };
        // Noise variance per component after the filter (1 without one, 0 with noise off).
        let noise_var = if !out.noise {
            0.0
        } else if filter.is_empty() {
            1.0
        } else if real {
            filter.iter().map(|h| (h.re as f64).powi(2)).sum::<f64>()
        } else {
            filter.iter().map(|h| h.norm_sqr() as f64).sum::<f64>()
        };
        let signal_var: f64 = sim
            .satellites
            .iter()
            .zip(tracks)
            .map(|(s, tr)| {
                // Per-component power of the signal: a^2 / 2 (complex, or real with the
                // sqrt(2) amplitude of `amplitude`).
                let a = sim.amplitude(sim.cn0_at(s.eph.prn, 0.0, tr.elevation_rad(0.0))) as f64;
                a * a / 2.0
            })
            .sum();
        let rms = out.agc_rms.unwrap_or_else(|| sim.quantiser.default_rms());
        let total_var = noise_var + signal_var;
        // Nothing to scale (noise off and every satellite silent at the start): unit gain.
        let gain = if total_var > 0.0 {
            (rms / total_var.sqrt()) as f32
        } else {
            1.0
        };
        BlockRenderer {
            sim,
            tracks,
            multipath: &[],
            noise_key,
            noise: out.noise,
            gain,
            real,
            filter,
        }
    }

    /// Signal plus noise (or the signal alone with noise off; unquantised) for samples `first .. first + out.len()` (`first` may
    /// be negative for the filter's history).
    fn raw(&self, first: i64, out: &mut [Complex32]) {
        out.fill(Complex32::new(0.0, 0.0));
        let sim = self.sim;
        let fs = sim.scenario.output.sample_rate_hz;
        let n = out.len();
        let t_mid = 0.5 * (first as f64 + (first + n as i64) as f64) / fs;
        for (i, (s, tr)) in sim.satellites.iter().zip(self.tracks).enumerate() {
            let amp = sim.amplitude(sim.cn0_at(s.eph.prn, t_mid, tr.elevation_rad(t_mid)));
            if amp == 0.0 {
                continue;
            }
            if let Some(Some(m)) = self.multipath.get(i) {
                // The reflected ray: delayed code, scaled amplitude, its own carrier phase
                // (linear over the block), added before the direct ray (faults move both).
                let t_a = first as f64 / fs;
                let t_b = (first + n as i64) as f64 / fs;
                let r = m.at(t_mid, tr.elevation_rad(t_mid));
                let turns = |t: f64| m.at(t, 0.0).phase_rad / std::f64::consts::TAU;
                self.add_ray(
                    s,
                    tr,
                    amp * r.amplitude as f32,
                    first,
                    s.code_fault_m(t_mid) + r.delay_chips * CHIP_M,
                    (turns(t_a), turns(t_b)),
                    out,
                );
            }
            if s.faults.is_empty() {
                self.add_signal(s, tr, amp, first, 0.0, out);
                continue;
            }
            // Split the block where a code fault starts or ends: the step is exact to the
            // sample.
            let last = first + n as i64;
            let mut a = first;
            while a < last {
                let b = s.next_fault_change(a, last, fs);
                let range = (a - first) as usize..(b - first) as usize;
                self.add_signal(
                    s,
                    tr,
                    amp,
                    a,
                    s.code_fault_m(a as f64 / fs),
                    &mut out[range],
                );
                a = b;
            }
        }
        if self.noise {
            let noise_first = first.rem_euclid(1 << 62) as u64;
            sim.tables
                .add_noise(self.noise_key, noise_first, self.real, out);
        }
    }

    /// Add satellite `s` (amplitude `amp`, code delayed by `fault_m`) to `out`, whose first
    /// sample is sample `first`.
    fn add_signal(
        &self,
        s: &SatelliteModel,
        tr: &SatTrack,
        amp: f32,
        first: i64,
        fault_m: f64,
        out: &mut [Complex32],
    ) {
        self.add_ray(s, tr, amp, first, fault_m, (0.0, 0.0), out);
    }

    /// [`Self::add_signal`] with the carrier advanced by `carrier_turns` (cycles at the first
    /// and one-past-last sample of the block): a reflected ray.
    #[allow(clippy::too_many_arguments)]
    fn add_ray(
        &self,
        s: &SatelliteModel,
        tr: &SatTrack,
        amp: f32,
        first: i64,
        fault_m: f64,
        carrier_turns: (f64, f64),
        out: &mut [Complex32],
    ) {
        let sim = self.sim;
        let fs = sim.scenario.output.sample_rate_hz;
        let if_hz = sim.scenario.output.if_hz;
        let n = out.len();
        let t_a = first as f64 / fs;
        let t_b = (first + n as i64) as f64 / fs;
        let (pa, phia) = tr.ranges_m(t_a);
        let (pb, phib) = tr.ranges_m(t_b);
        let (pa, pb) = (pa + fault_m, pb + fault_m);
        let sva = sim.sv_time(t_a, pa) * 1e3;
        let svb = sim.sv_time(t_b, pb) * 1e3;
        let period = sva.floor();
        let chips_a = (sva - period) * 1023.0;
        let chips_per_sample = (svb - sva) * 1023.0 / n as f64;
        let cyc_a = if_hz * t_a - phia / L1_WAVELENGTH_M + carrier_turns.0;
        let cyc_b = if_hz * t_b - phib / L1_WAVELENGTH_M + carrier_turns.1;
        let cyc_per_sample = (cyc_b - cyc_a) / n as f64;
        let two32 = 4_294_967_296.0;
        let mut amplitude = [0.0f32; MAX_PERIODS_PER_BLOCK];
        for (i, a) in amplitude.iter_mut().enumerate() {
            *a = amp * s.bit(period as i64 + i as i64) as f32;
        }
        let p = SatBlock {
            code_phase_fp: ((chips_a * CODE_ONE_CHIP as f64) as u64).min(1023 * CODE_ONE_CHIP - 1),
            code_step_fp: (chips_per_sample * CODE_ONE_CHIP as f64).round() as u64,
            carrier_phase_fp: ((cyc_a - cyc_a.floor()) * two32) as u64 as u32,
            carrier_step_fp: (cyc_per_sample * two32).round() as i64 as u32,
            amplitude,
        };
        sim.tables.add_satellite(&s.code, &p, out);
    }

    /// Quantised samples starting at sample `first`.
    fn render(&self, first: u64, out: &mut [Complex32]) {
        if self.filter.is_empty() {
            self.raw(first as i64, out);
        } else {
            let m = self.filter.len() - 1;
            let mut ext = vec![Complex32::new(0.0, 0.0); out.len() + m];
            self.raw(first as i64 - m as i64, &mut ext);
            for (i, o) in out.iter_mut().enumerate() {
                let mut acc = Complex32::new(0.0, 0.0);
                for (k, h) in self.filter.iter().enumerate() {
                    acc += ext[i + m - k] * h;
                }
                *o = acc;
            }
        }
        self.sim.quantiser.apply_block(self.gain, self.real, out);
    }
}

/// Taps of a windowed-sinc low-pass of one-sided bandwidth `b_hz` shifted to `if_hz`
/// (complex), or for real output the real band-pass `2 h(k) cos(2 pi if k / fs)`.
fn bandpass_taps(b_hz: f64, if_hz: f64, fs: f64, real: bool) -> Vec<Complex32> {
    let m = LOWPASS_TAPS;
    let c = (m - 1) as f64 / 2.0;
    let fc = b_hz / fs;
    let mut h: Vec<f64> = (0..m)
        .map(|k| {
            let x = k as f64 - c;
            let sinc = if x == 0.0 {
                2.0 * fc
            } else {
                (std::f64::consts::TAU * fc * x).sin() / (std::f64::consts::PI * x)
            };
            let w = 0.42 - 0.5 * (std::f64::consts::TAU * k as f64 / (m - 1) as f64).cos()
                + 0.08 * (2.0 * std::f64::consts::TAU * k as f64 / (m - 1) as f64).cos();
            sinc * w
        })
        .collect();
    let dc: f64 = h.iter().sum();
    for x in h.iter_mut() {
        *x /= dc;
    }
    h.iter()
        .enumerate()
        .map(|(k, &x)| {
            let ph = std::f64::consts::TAU * if_hz * (k as f64 - c) / fs;
            if real {
                Complex32::new((2.0 * x * ph.cos()) as f32, 0.0)
            } else {
                Complex32::new((x * ph.cos()) as f32, (x * ph.sin()) as f32)
            }
        })
        .collect()
}

/// Simulate the first antenna of the first receiver into memory (tests, demos): the quantised
/// samples (format units) and the full truth (all antennas' satellite truth is computed only
/// for this antenna).
pub fn simulate_to_memory(scenario: &Scenario) -> Result<(Vec<Complex32>, Truth), SimError> {
    let sim = Simulation::new(scenario)?;
    let mut samples = Vec::with_capacity(sim.total_samples() as usize);
    let truth = first_antenna(&sim, &mut samples)?;
    Ok((samples, truth))
}

/// Run the first antenna of the first receiver into `sink`; the truth of that receiver and
/// antenna.
fn first_antenna(sim: &Simulation, sink: &mut dyn SampleSink) -> Result<Truth, SimError> {
    let ant = sim.run_antenna(0, 0, sink, &mut |_| {})?;
    Ok(Truth {
        start: Some(sim.start),
        sample_rate_hz: sim.scenario.output.sample_rate_hz,
        receivers: vec![(sim.receivers[0].name.clone(), sim.receiver_truth(0))],
        antennas: vec![ant],
    })
}

/// Most bytes [`simulate_in_memory`] holds: 1 GiB (134 s of ci8 at 4 MHz, which takes 8 MB/s);
/// a longer recording is an error, to be simulated into files instead.
pub const MAX_IN_MEMORY_BYTES: u64 = 1 << 30;

/// One antenna's IF recording in memory: the bytes [`simulate_to_dir`] writes into its IF file
/// (without the sidecar), with what a reader needs to know.
#[derive(Debug, Clone)]
pub struct MemorySamples {
    /// The encoded samples (ci8: 2 bytes a sample).
    pub bytes: Arc<[u8]>,
    pub format: SampleFormat,
    pub sample_rate_hz: f64,
    /// The IF of a zero-Doppler L1 signal, Hz.
    pub if_hz: f64,
    /// Samples held (complex samples count once).
    pub samples: u64,
}

impl MemorySamples {
    /// How a file of these samples would be opened (format, rate and IF given, as the sidecar
    /// does); `label` names the samples in messages.
    pub fn source_config(&self, label: &str) -> SourceConfig {
        let mut cfg = SourceConfig::new(label)
            .with_format(self.format)
            .with_fs_hz(self.sample_rate_hz);
        if self.if_hz != 0.0 {
            cfg = cfg.with_if_hz(self.if_hz);
        }
        cfg
    }

    /// A [`SampleSource`] over these samples (the file's decode path: bit-identical samples).
    pub fn open(&self, label: &str) -> Result<SampleSource, IoError> {
        SampleSource::from_memory(&self.source_config(label), Arc::clone(&self.bytes))
    }
}

/// Simulate the first antenna of the first receiver into memory, encoded exactly as
/// [`simulate_to_dir`] encodes its IF file, and its truth: the in-memory path for sweeps (no IF
/// file written; open the result with [`MemorySamples::open`]). Memory: the whole recording,
/// duration x rate x bytes per sample (ci8 at 4 MHz: 8 MB/s), at most [`MAX_IN_MEMORY_BYTES`],
/// plus the synthesis's two 50 ms chunk buffers.
pub fn simulate_in_memory(scenario: &Scenario) -> Result<(MemorySamples, Truth), SimError> {
    let sim = Simulation::new(scenario)?;
    let out = &scenario.output;
    let (unit_bytes, unit_samples) = out.format.unit();
    let total = sim.total_samples();
    let bytes = total.div_ceil(unit_samples as u64) * unit_bytes as u64;
    if bytes > MAX_IN_MEMORY_BYTES {
        return Err(SimError::Output(format!(
            "scenario {}: {total} samples of {} take {bytes} bytes, more than the {MAX_IN_MEMORY_BYTES} \
             bytes the in-memory path holds (shorten duration_s or simulate into files)",
            scenario.name.as_deref().unwrap_or("(unnamed)"),
            out.format.name()
        )));
    }
    let label = format!(
        "{}.{} (in memory)",
        sim.receivers[0].name,
        out.format.name()
    );
    let writer = SampleWriter::in_memory(
        &label,
        out.format,
        TwoBitOptions::default(),
        out.sample_rate_hz,
        bytes as usize,
    )
    .map_err(|e| SimError::Output(e.to_string()))?;
    let mut sink = FileSink {
        writer,
        real: !out.format.is_complex(),
        scratch: Vec::new(),
    };
    let truth = first_antenna(&sim, &mut sink)?;
    let (bytes, samples) = sink
        .writer
        .finish_in_memory()
        .map_err(|e| SimError::Output(e.to_string()))?;
    Ok((
        MemorySamples {
            bytes: bytes.into(),
            format: out.format,
            sample_rate_hz: out.sample_rate_hz,
            if_hz: out.if_hz,
            samples,
        },
        truth,
    ))
}

/// Writes one antenna's samples with `io::SampleWriter` (into a file, or into memory).
struct FileSink {
    writer: crate::io::SampleWriter,
    real: bool,
    scratch: Vec<f32>,
}

impl SampleSink for FileSink {
    fn write(&mut self, samples: &[Complex32]) -> Result<(), SimError> {
        let r = if self.real {
            self.scratch.clear();
            self.scratch.extend(samples.iter().map(|c| c.re));
            self.writer.write_real(&self.scratch)
        } else {
            self.writer.write_complex(samples)
        };
        r.map_err(|e| SimError::Output(e.to_string()))
    }
}

/// Run `scenario` and write every output into `out_dir` (created if missing): one IF file and
/// `.sigmf-meta` per antenna (`<receiver>.<format>`, or `<receiver>_<antenna>.<format>` for
/// several antennas), `nav.rnx` (RINEX 3 navigation: [`Simulation::broadcast_nav`], written by
/// the same `io::rinex::nav::write_nav` as `process` uses), `<stem>_sats.csv` per antenna, `<receiver>_truth.csv` per receiver,
/// `<receiver>_imu.csv` and `<receiver>_imu_ideal.csv` for receivers with an IMU, and
/// `scenario.toml` (the scenario text as given, or the built-in one serialised).
/// `progress(done, total)` counts samples over all antennas.
pub fn simulate_to_dir(
    scenario: &Scenario,
    scenario_text: Option<&str>,
    out_dir: &std::path::Path,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<RunSummary, SimError> {
    let started = std::time::Instant::now();
    let out_err = |p: &std::path::Path, e: &dyn std::fmt::Display| {
        SimError::Output(format!("{}: {e}", p.display()))
    };
    std::fs::create_dir_all(out_dir).map_err(|e| out_err(out_dir, &e))?;
    let sim = Simulation::new(scenario)?;
    let mut files = Vec::new();
    let copy = out_dir.join("scenario.toml");
    let text = match scenario_text {
        Some(t) => t.to_string(),
        None => toml::to_string(scenario).map_err(|e| out_err(&copy, &e))?,
    };
    std::fs::write(&copy, text).map_err(|e| out_err(&copy, &e))?;
    files.push(copy.display().to_string());
    let nav_path = out_dir.join(NAV_FILE);
    write_nav(&nav_path, &sim.broadcast_nav()?).map_err(|e| out_err(&nav_path, &e))?;
    files.push(nav_path.display().to_string());
    let out = &scenario.output;
    let antennas = sim.antennas();
    let total = sim.total_samples() * antennas.len() as u64;
    let mut done_before = 0u64;
    for (rx, ant, stem) in &antennas {
        let path = out_dir.join(format!("{stem}.{}", out.format.name()));
        let center = crate::signal::L1_HZ - out.if_hz;
        let writer =
            crate::io::SampleWriter::create(&path, out.format, out.sample_rate_hz, Some(center))
                .map_err(|e| SimError::Output(e.to_string()))?;
        let mut sink = FileSink {
            writer,
            real: !out.format.is_complex(),
            scratch: Vec::new(),
        };
        let truth = sim.run_antenna(*rx, *ant, &mut sink, &mut |d| {
            progress(done_before + d, total)
        })?;
        done_before += sim.total_samples();
        let written = sink
            .writer
            .finish()
            .map_err(|e| SimError::Output(e.to_string()))?;
        files.push(written.path.display().to_string());
        files.push(written.meta_path.display().to_string());
        let sats = out_dir.join(format!("{stem}_sats.csv"));
        crate::sim::truth::write_satellite_csv(&sats, sim.start, &truth.satellites)
            .map_err(|e| out_err(&sats, &e))?;
        files.push(sats.display().to_string());
    }
    for (i, r) in sim.receivers.iter().enumerate() {
        let p = out_dir.join(format!("{}_truth.csv", r.name));
        crate::sim::truth::write_receiver_csv(&p, &sim.receiver_truth(i))
            .map_err(|e| out_err(&p, &e))?;
        files.push(p.display().to_string());
        if let Some(cfg) = &scenario.receiver[i].imu {
            let seed = derive_seed(scenario.seed, 3, i, 0);
            let (ideal, measured) =
                crate::sim::imu::synthesize(r.trajectory.as_ref(), scenario.duration_s, cfg, seed)
                    .map_err(|e| SimError::Output(format!("receiver {} IMU: {e}", r.name)))?;
            for (suffix, samples) in [("imu", &measured), ("imu_ideal", &ideal)] {
                let p = out_dir.join(format!("{}_{suffix}.csv", r.name));
                crate::inertial::imu_file::write_gps_file(&p, sim.start, samples)
                    .map_err(|e| out_err(&p, &e))?;
                files.push(p.display().to_string());
            }
        }
    }
    let elapsed_s = started.elapsed().as_secs_f64();
    let sat_samples = sim.total_samples() as f64 * (antennas.len() * sim.satellites.len()) as f64;
    Ok(RunSummary {
        files,
        satellites: sim.satellite_summary(),
        duration_s: scenario.duration_s,
        sample_rate_hz: out.sample_rate_hz,
        elapsed_s,
        sat_samples_per_s: sat_samples / elapsed_s.max(1e-9),
    })
}
