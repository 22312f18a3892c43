//! GNSS/INS coupling driver of the receiver (`--mode loose|tight` with `--imu`): the scalar
//! receiver tracks as usual; after each observation epoch the error-state EKF
//! ([`crate::deep::ekf`]) propagates with the IMU samples up to the epoch and updates with the
//! raw PVT position and velocity (loose) or with every satellite's pseudorange and Doppler
//! (tight, any number of satellites).
//!
//! Inputs: an [`InsConfig`] (the IMU file, its error model, mounting, an optional given
//! heading, the navigation output rate), the receiver's events (it sits between the receiver
//! and the caller's [`ReceiverSink`], forwarding everything): observation epochs, raw
//! solutions, ephemerides and ionosphere parameters (added to those of the assisting file).
//! Outputs: [`InsNavRecord`]s at `nav_rate_hz` (to [`ReceiverSink::ins_nav`]) and an
//! [`InsReport`] (epochs updated, gate counts, how the filter was initialised, or why the IMU
//! file does not cover the signal).
//! Units: s, m, m/s, rad; clock bias m, drift m/s.
//!
//! Time: the IMU stamps are mapped to the receiver's time through GPS time: an epoch's
//! receive tag `t_rx` minus the receiver clock bias (the raw fix's at the first fix, the
//! filter's afterwards) is GPS time; a receiver-clock-stamped file is mapped through the
//! epoch's sample. An IMU sample that straddles an epoch is split there (increments scaled by
//! the fraction of its interval), so the filter state is at the epoch instant.
//!
//! Initialisation at the first fix with a velocity: position and velocity from the fix;
//! attitude by levelling ([`crate::inertial::align`]) when the IMU data of the last
//! [`STATIC_WINDOW_S`] before the fix are static, the heading given (`--imu-heading`), else by
//! gyrocompassing when the gyro grade allows it, else from the GNSS velocity once the speed
//! exceeds [`AlignConfig::min_gnss_speed_m_s`]. A receiver moving at the first fix is aligned
//! in motion ([`align::in_motion`], TRIAD) over [`MOTION_WINDOW_S`]: the accelerometers' mean
//! specific force against the one the GNSS velocity change gives, and the velocity along the
//! body x axis (a given heading instead keeps roll = pitch = 0 at [`UNLEVELLED_SIGMA_RAD`]).
//! A static receiver with no heading starts with yaw 0 at a 1-sigma of
//! [`UNKNOWN_YAW_SIGMA_RAD`] and is re-initialised with the GNSS-velocity heading once moving.
//!
//! Measurement noise: pseudoranges carry the code loop's thermal noise (Kaplan eq. 8.46 at each
//! satellite's C/N0), weighed as white noise at the observation interval although the loop's
//! error is correlated over `1 / (4 Bn)` ([`CodeTrackingNoise::white_equivalent`]); a loose fix
//! carries the solver's least-squares covariance of that noise. Taking 10 Hz pseudoranges from
//! a 0.5 Hz DLL as independent made the filter ten times overconfident. The observables'
//! Doppler is the endpoint slope of a quadratic through the carrier phase of the last
//! [`DOPPLER_FIT_EPOCHS`] epochs; under jerk it is off by about `0.0078 s^2 x j` (0.77 m/s at
//! 10 g/s), which the driver computes from the INS acceleration and removes from each range
//! rate (tight) and from the fix's velocity (loose).
//!
//! Clock steps: the observables step their time tag in whole milliseconds toward GPS time;
//! a step shifts every pseudorange by the same multiple of c * 1 ms, which the tight update
//! detects (median residual) and takes up in an offset added to the filter's clock bias.
//!
//! Frames: the body origin is the antenna phase centre; `--imu-lever-arm` is the IMU's
//! position in body axes (so the antenna lies at minus it from the IMU), `--imu-rotation` the
//! body-to-IMU rotation (samples are turned into body axes before the filter).
//!
//! References: Groves, *Principles of GNSS, Inertial, and Multisensor Integrated Navigation
//! Systems*, 2nd ed. (2013), ch. 14 (loosely and tightly coupled integration), sec. 5.6
//! (alignment); IS-GPS-200 20.3.3.3.3.1 (transmit time from the pseudorange).

use super::{Mode, ReceiverSink, SolutionKind};
use crate::atmosphere::AtmosphereModel;
use crate::deep::coupling::{LooseFix, SatMeasurement};
use crate::deep::ekf::{Ekf, EkfConfig, EkfInit, EkfSnapshot, GateCounts, InitialUncertainty, POS};
use crate::deep::oscillator::Oscillator;
use crate::frames::{Body, Ned, Position, Rotation, Vector};
use crate::inertial::align::{self, AlignConfig, HeadingSource, SensorSigmas, Stillness};
use crate::inertial::imu::{ImuErrorConfig, ImuSample};
use crate::inertial::imu_file::{ImuClock, ImuFile, ImuMounting, ImuStamp};
use crate::inertial::strapdown::NavState;
use crate::io::rinex::nav::NavFile;
use crate::navdata::lnav::NavEvent;
use crate::navdata::{EphemerisStore, IonoParams};
use crate::observables::tracking::{fit_endpoint_slope, DOPPLER_FIT_EPOCHS};
use crate::observables::ObservationEpoch;
use crate::pvt::{model, PvtConfig, PvtSolution};
use crate::signal::{Prn, CA_CHIP_RATE_HZ, L1_WAVELENGTH_M};
use crate::time::GpsTime;
use crate::tracking::{ChannelOutput, CodeTrackingNoise, LoopSettings};
use crate::units::SPEED_OF_LIGHT_M_S;
use nalgebra::{Matrix3, SMatrix, Vector3};
use serde::Serialize;
use std::path::PathBuf;
use std::sync::Arc;

/// Window before the first fix checked for stillness (levelling), s.
pub const STATIC_WINDOW_S: f64 = 2.0;
/// Roll and pitch 1-sigma when the receiver was not static before the first fix, rad (2 deg:
/// a road vehicle).
pub const UNLEVELLED_SIGMA_RAD: f64 = 0.035;
/// Window of the in-motion alignment (velocity change and mean specific force), s.
pub const MOTION_WINDOW_S: f64 = 0.5;
/// Sideslip (velocity direction off the body x axis) 1-sigma assumed by the in-motion
/// alignment, rad (2 deg: a road vehicle in a turn; an aircraft in coordinated flight less).
pub const SIDESLIP_SIGMA_RAD: f64 = 0.035;
/// Yaw 1-sigma while the heading is unknown, rad.
pub const UNKNOWN_YAW_SIGMA_RAD: f64 = 1.0;
/// Range-rate 1-sigma at 45 dB-Hz, m/s (scaled by 10^((45 - C/N0) / 20)): the Doppler's
/// error after the common clock term is removed measured 0.018 m/s RMS on drive.toml; the
/// Doppler fit's bias under jerk is modelled ([`InsDriver::doppler_fit_bias_m_s`]), not in
/// this sigma.
pub const RANGE_RATE_SIGMA_45_M_S: f64 = 0.025;
/// C/N0 assumed for a satellite whose observation carries none, dB-Hz.
const DEFAULT_CN0_DBHZ: f64 = 40.0;
/// Observation interval assumed before two epochs have been seen, s.
const DEFAULT_INTERVAL_S: f64 = 0.1;
/// Length of one C/A chip, m.
const CHIP_M: f64 = SPEED_OF_LIGHT_M_S / CA_CHIP_RATE_HZ;
/// One millisecond of range, m (the observables' clock step).
const MS_RANGE_M: f64 = SPEED_OF_LIGHT_M_S * 1e-3;

/// The coupling's settings.
#[derive(Debug, Clone)]
pub struct InsConfig {
    /// The IMU file (for error messages).
    pub imu_path: PathBuf,
    /// Its samples.
    pub imu: Arc<ImuFile>,
    /// The IMU's error model (the filter's process noise).
    pub errors: ImuErrorConfig,
    pub mounting: ImuMounting,
    /// A given initial heading, rad.
    pub heading_rad: Option<f64>,
    /// The receiver's oscillator (the filter's clock noise).
    pub oscillator: Oscillator,
    /// Rate of the navigation output, Hz (default 100).
    pub nav_rate_hz: f64,
}

/// One navigation output row.
#[derive(Debug, Clone, Copy)]
pub struct InsNavRecord {
    /// GPS time.
    pub time: GpsTime,
    /// The filter's estimate (clock bias including the clock-step offset).
    pub snapshot: EkfSnapshot,
    /// Covariance of position, velocity and attitude (for the NEES against truth).
    pub p9: SMatrix<f64, 9, 9>,
}

impl InsNavRecord {
    /// Roll, pitch, yaw relative to local NED, rad.
    pub fn euler_rad(&self) -> (f64, f64, f64) {
        let lla = self.snapshot.nav.position.to_lla();
        let c: Rotation<Body, Ned> = lla.ned_to_ecef().inverse() * self.snapshot.nav.attitude;
        c.to_euler_rad()
    }
}

/// What the coupling did (in the run report).
#[derive(Debug, Clone, Default, Serialize)]
pub struct InsReport {
    pub mode: &'static str,
    /// Epochs with a measurement update.
    pub epochs_updated: usize,
    pub gate: GateCounts,
    /// How the attitude was initialised (e.g. `level+gnss_velocity`).
    pub init: Option<String>,
    /// GPS time of week of the filter start, s.
    pub start_tow_s: Option<f64>,
    /// The IMU file does not cover the signal (the coupling stopped there).
    pub uncovered: Option<String>,
    /// Clock steps taken up, ms.
    pub clock_steps_ms: i64,
}

/// The driver: a [`ReceiverSink`] between the receiver and the caller's sink.
pub struct InsDriver<'a> {
    inner: &'a mut dyn ReceiverSink,
    cfg: InsConfig,
    mode: Mode,
    store: EphemerisStore,
    iono: Option<IonoParams>,
    pvt: PvtConfig,
    /// The tracking loop settings whose noise the measurements carry (DLL: pseudoranges; PLL
    /// bandwidth: the Doppler's averaging time).
    code_loop: LoopSettings,
    /// Receive time of the previous observation epoch and the interval to it, s.
    last_epoch: Option<GpsTime>,
    interval_s: f64,
    samples: Vec<ImuSample>,
    origin: ImuStamp,
    next: usize,
    carry: Option<ImuSample>,
    ekf: Option<Ekf>,
    yaw_pending: bool,
    /// IMU times of the last epochs (the Doppler fit's span), the INS acceleration (ECEF,
    /// from its velocity between samples, so free of the updates' corrections) over that span,
    /// the last INS velocity, and per PRN the epochs in a row with a Doppler and no slip.
    history: std::collections::VecDeque<f64>,
    accel: std::collections::VecDeque<(f64, f64, Vector3<f64>)>,
    last_velocity: Option<Vector3<f64>>,
    doppler_run: [usize; 256],
    /// IMU time and GNSS velocity (ECEF) of the fix that starts the in-motion window.
    motion_anchor: Option<(f64, Vector3<f64>)>,
    pending: Option<ObservationEpoch>,
    clock_offset_m: f64,
    next_nav_s: f64,
    /// IMU time and GPS time of the last mapped epoch.
    map: Option<(f64, GpsTime)>,
    report: InsReport,
    stopped: bool,
}

impl<'a> InsDriver<'a> {
    /// A driver forwarding to `inner`; `assist` the assisting navigation file, `code_loop`
    /// the tracking loop settings of the channels' code (their noise weighs the measurements).
    pub fn new(
        inner: &'a mut dyn ReceiverSink,
        cfg: &InsConfig,
        mode: Mode,
        assist: Option<&NavFile>,
        pvt: PvtConfig,
        code_loop: LoopSettings,
    ) -> InsDriver<'a> {
        let c = cfg.mounting.body_to_imu().inverse();
        let origin = cfg
            .imu
            .records
            .first()
            .map(|r| r.end)
            .unwrap_or(ImuStamp::Gps(GpsTime::new(0, 0.0)));
        let samples = cfg
            .imu
            .samples_since(origin)
            .unwrap_or_default()
            .into_iter()
            .map(|s| ImuSample {
                delta_velocity_m_s: (c * Vector3::from(s.delta_velocity_m_s)).into(),
                delta_angle_rad: (c * Vector3::from(s.delta_angle_rad)).into(),
                ..s
            })
            .collect();
        InsDriver {
            inner,
            cfg: cfg.clone(),
            mode,
            store: assist.map(NavFile::store).unwrap_or_default(),
            iono: assist.and_then(|a| a.iono),
            pvt,
            code_loop,
            last_epoch: None,
            interval_s: DEFAULT_INTERVAL_S,
            samples,
            origin,
            next: 0,
            carry: None,
            ekf: None,
            yaw_pending: false,
            motion_anchor: None,
            history: std::collections::VecDeque::with_capacity(DOPPLER_FIT_EPOCHS),
            accel: std::collections::VecDeque::new(),
            last_velocity: None,
            doppler_run: [0; 256],
            pending: None,
            clock_offset_m: 0.0,
            next_nav_s: f64::NEG_INFINITY,
            map: None,
            report: InsReport {
                mode: mode.as_str(),
                ..InsReport::default()
            },
            stopped: false,
        }
    }

    /// Process the last held epoch and give the report.
    pub fn finish(mut self) -> InsReport {
        if let Some(e) = self.pending.take() {
            self.process(&e, None);
        }
        if let Some(k) = &self.ekf {
            self.report.gate = k.gate_counts();
        }
        self.report
    }

    /// IMU time (s since the file's first stamp) of GPS time `t` / receiver sample of `e`.
    fn imu_time(&self, t: GpsTime, e: &ObservationEpoch) -> Option<f64> {
        match (self.cfg.imu.clock, self.origin) {
            (ImuClock::Gps, ImuStamp::Gps(o)) => Some(t.seconds_since(o)),
            (ImuClock::Receiver { sample_rate_hz }, ImuStamp::Receiver(o)) => {
                let s = e.sample?;
                Some((s.0 as f64 - o.0 as f64) / sample_rate_hz)
            }
            _ => None,
        }
    }

    fn uncovered(&mut self, what: String) {
        self.report.uncovered = Some(format!("IMU file {}: {what}", self.cfg.imu_path.display()));
        self.stopped = true;
    }

    fn process(&mut self, e: &ObservationEpoch, sol: Option<&PvtSolution>) {
        if let Some(prev) = self.last_epoch.replace(e.t_rx) {
            let dt = e.t_rx.seconds_since(prev);
            // Whole-millisecond tag steps are not part of the interval.
            if dt > 1e-3 {
                self.interval_s = dt;
            }
        }
        if self.stopped || self.samples.is_empty() {
            if self.samples.is_empty() && !self.stopped {
                self.uncovered("no samples".into());
            }
            return;
        }
        if self.ekf.is_none() {
            if let Some(s) = sol {
                self.start(e, s);
            }
            return;
        }
        let clock_m = match (self.mode, sol) {
            (Mode::Loose, Some(s)) => s.clock_bias_m,
            _ => self.ekf.as_ref().map_or(0.0, |k| k.clock().0) + self.clock_offset_m,
        };
        let t_gps = e.t_rx.add_seconds(-clock_m / SPEED_OF_LIGHT_M_S);
        let Some(tau) = self.imu_time(t_gps, e) else {
            return;
        };
        if !self.propagate_to(tau, t_gps) {
            return;
        }
        let updated = match self.mode {
            Mode::Tight => self.update_tight(e, t_gps, tau),
            _ => sol.is_some_and(|s| self.update_loose(s, e, tau)),
        };
        if updated {
            self.report.epochs_updated += 1;
        }
        self.remember_epoch(e, tau);
        if self.yaw_pending {
            if let Some(s) = sol {
                self.resolve_yaw(s);
            }
        }
    }

    /// Start the filter at fix `sol` of epoch `e`.
    fn start(&mut self, e: &ObservationEpoch, sol: &PvtSolution) {
        let (Some(v), Some(drift)) = (sol.velocity_m_s, sol.clock_drift_m_s) else {
            return;
        };
        let Some(tau) = self.imu_time(sol.t, e) else {
            return;
        };
        let first = self.samples[0].t_s - self.samples[0].dt_s;
        let last = self.samples[self.samples.len() - 1].t_s;
        if tau < first || tau > last {
            self.uncovered(format!(
                "covers {first:.3}..{last:.3} s from its first stamp, the first fix (GPS tow \
                 {:.3} s) is at {tau:.3} s",
                sol.t.tow_s()
            ));
            return;
        }
        let lla = sol.position.to_lla();
        let acfg = AlignConfig::default();
        let sensors = SensorSigmas::from_error_config(&self.cfg.errors);
        let window: Vec<ImuSample> = self
            .samples
            .iter()
            .filter(|s| s.t_s <= tau && s.t_s > tau - STATIC_WINDOW_S)
            .copied()
            .collect();
        let still = window.len() >= acfg.min_samples
            && align::WindowStats::of(&window)
                .is_ok_and(|st| matches!(align::stillness(&st, &lla, &acfg), Stillness::Static));
        let ned_v = lla.ned_to_ecef().inverse() * v;
        let gnss_heading = || HeadingSource::GnssVelocity {
            velocity_m_s: ned_v,
            sigma_m_s: 0.1,
        };
        let (euler, sigma, how) = if still {
            let given = self.cfg.heading_rad.map(|y| HeadingSource::Given {
                yaw_rad: y,
                sigma_rad: 0.02,
            });
            let tries: Vec<(HeadingSource, &str)> = match given {
                Some(g) => vec![(g, "level+given")],
                None => vec![
                    (HeadingSource::Gyrocompass, "level+gyrocompass"),
                    (gnss_heading(), "level+gnss_velocity"),
                ],
            };
            let got = tries.iter().find_map(|(h, how)| {
                align::align(&window, &lla, h, &sensors, &acfg)
                    .ok()
                    .map(|a| (a.euler_rad, a.sigma_rad, how.to_string()))
            });
            match got {
                Some(g) => g,
                None => {
                    // Levelled, heading unknown until moving.
                    let Ok(a) = align::align(
                        &window,
                        &lla,
                        &HeadingSource::Given {
                            yaw_rad: 0.0,
                            sigma_rad: UNKNOWN_YAW_SIGMA_RAD,
                        },
                        &sensors,
                        &acfg,
                    ) else {
                        return;
                    };
                    self.yaw_pending = true;
                    (
                        a.euler_rad,
                        a.sigma_rad,
                        "level+heading_pending".to_string(),
                    )
                }
            }
        } else if let Some(y) = self.cfg.heading_rad {
            (
                [0.0, 0.0, y],
                [UNLEVELLED_SIGMA_RAD, UNLEVELLED_SIGMA_RAD, 0.02],
                "unlevelled+given".to_string(),
            )
        } else {
            let anchor = self
                .motion_anchor
                .filter(|a| tau - a.0 <= 2.0 * MOTION_WINDOW_S);
            let Some((t1, v1)) = anchor.filter(|a| tau - a.0 >= MOTION_WINDOW_S) else {
                if anchor.is_none() {
                    self.motion_anchor = Some((tau, v.xyz));
                }
                return;
            };
            let Some(got) = self.in_motion(e, sol, t1, &v1, tau, &lla, &acfg) else {
                self.motion_anchor = Some((tau, v.xyz));
                return;
            };
            got
        };
        let att_ned = Rotation::<Body, Ned>::from_euler_rad(euler[0], euler[1], euler[2]);
        let attitude = lla.ned_to_ecef() * att_ned;
        let lever = self.lever_arm_body_m();
        let imu_pos = sol.position.xyz_m - attitude.quaternion() * Vector3::from(lever);
        let nav = NavState {
            t_s: tau,
            position: Position::from_vec(imu_pos),
            velocity_m_s: v,
            attitude,
        };
        let mut ecfg = EkfConfig::new(self.cfg.errors);
        ecfg.lever_arm_body_m = lever;
        ecfg.oscillator = self.cfg.oscillator;
        ecfg.frequency_averaging_s = 1.0 / (4.0 * self.code_loop.pll_bn_hz.max(0.1));
        let sigma_pos = 3.0 * self.pseudorange_sigma_m(None) * sol.dop.pdop.max(1.0);
        let init = EkfInit {
            nav,
            clock_bias_m: sol.clock_bias_m,
            clock_drift_m_s: drift,
            sigma: InitialUncertainty {
                position_m: sigma_pos,
                velocity_m_s: 0.3,
                attitude_ned_rad: sigma.map(|s| s.max(1e-4)),
                clock_bias_m: sigma_pos,
                clock_drift_m_s: 0.3,
            },
        };
        let Ok(ekf) = Ekf::new(ecfg, &init) else {
            return;
        };
        self.ekf = Some(ekf);
        self.report.init = Some(how);
        self.report.start_tow_s = Some(sol.t.tow_s());
        // Samples before the start are skipped; the one straddling it is split.
        self.next = self.samples.partition_point(|s| s.t_s <= tau);
        self.carry = self
            .samples
            .get(self.next)
            .and_then(|s| split(s, tau).map(|(_, b)| b));
        if self.carry.is_some() {
            self.next += 1;
        }
        // The output grid is on whole multiples of the period in GPS time.
        let rate = self.cfg.nav_rate_hz;
        let g0 = sol.t.tow_s() - tau;
        self.next_nav_s = ((tau + g0) * rate - 1e-6).ceil() / rate - g0;
        self.map = Some((tau, sol.t));
        self.emit_due(tau);
    }

    /// In-motion alignment ([`align::in_motion`]) over the IMU samples of `(t1, tau]` (IMU
    /// time) with the GNSS velocities `v1` (ECEF, at `t1`) and the fix `sol` (at `tau`): the
    /// specific force rotated into the body axes at `tau` by the gyro increments, against the
    /// one the velocity change gives.
    #[allow(clippy::too_many_arguments)]
    fn in_motion(
        &self,
        e: &ObservationEpoch,
        sol: &PvtSolution,
        t1: f64,
        v1: &Vector3<f64>,
        tau: f64,
        lla: &crate::frames::Lla,
        acfg: &AlignConfig,
    ) -> Option<([f64; 3], [f64; 3], String)> {
        let v2 = sol.velocity_m_s?.xyz;
        let mut q = nalgebra::UnitQuaternion::identity();
        let mut sum_dv = Vector3::zeros();
        let mut span_s = 0.0;
        for s in self
            .samples
            .iter()
            .rev()
            .filter(|s| s.t_s > t1 && s.t_s <= tau)
        {
            let dtheta = Vector3::from(s.delta_angle_rad);
            let half = nalgebra::UnitQuaternion::from_scaled_axis(-0.5 * dtheta);
            sum_dv += q * (half * Vector3::from(s.delta_velocity_m_s));
            q *= nalgebra::UnitQuaternion::from_scaled_axis(-dtheta);
            span_s += s.dt_s;
        }
        let t = tau - t1;
        if span_s < 0.5 * t {
            return None;
        }
        let f_body = sum_dv / span_s;
        let omega = Vector3::new(0.0, 0.0, crate::frames::OMEGA_EARTH_RAD_S);
        let g = crate::inertial::strapdown::normal_gravity_ecef(&sol.position);
        let f_ecef = (v2 - v1) / t - g + 2.0 * omega.cross(&(0.5 * (v1 + v2)));
        let to_ned = lla.ned_to_ecef().inverse();
        let f_ned = to_ned.matrix() * f_ecef;
        let v_ned = to_ned.matrix() * v2;
        let sigma_v = self
            .fix_covariance(sol, e)
            .map_or(0.1, |[_, vc]| (vc.trace() / 3.0).max(0.0).sqrt());
        let ug = 1e-6 * 9.806_65;
        let bias = self.cfg.errors.accel_turn_on_bias_ug * ug;
        let sigma_f = (2.0 * (sigma_v / t).powi(2) + bias * bias).sqrt();
        let a = align::in_motion(
            &f_body,
            &f_ned,
            &v_ned,
            sigma_f,
            sigma_v,
            SIDESLIP_SIGMA_RAD,
            acfg,
        )
        .ok()?;
        Some((a.euler_rad, a.sigma_rad, "in_motion".to_string()))
    }

    /// Antenna relative to the IMU, body axes, m.
    fn lever_arm_body_m(&self) -> [f64; 3] {
        self.cfg.mounting.lever_arm_m.map(|x| -x)
    }

    /// Propagate through every sample up to IMU time `tau` (GPS time `t_gps`); false when the
    /// file ends before it.
    fn propagate_to(&mut self, tau: f64, t_gps: GpsTime) -> bool {
        self.map = Some((tau, t_gps));
        loop {
            let s = match self.carry.take() {
                Some(c) => c,
                None => match self.samples.get(self.next) {
                    Some(s) => {
                        self.next += 1;
                        *s
                    }
                    None => {
                        let last = self.samples.last().map_or(0.0, |s| s.t_s);
                        self.uncovered(format!(
                            "ends {last:.3} s after its first stamp, before the epoch at GPS \
                             tow {:.3} s ({tau:.3} s)",
                            t_gps.tow_s()
                        ));
                        return false;
                    }
                },
            };
            let (now, rest) = if s.t_s <= tau {
                (Some(s), None)
            } else {
                match split(&s, tau) {
                    Some((a, b)) => (Some(a), Some(b)),
                    None => (None, Some(s)),
                }
            };
            if let Some(a) = now {
                let Some(k) = self.ekf.as_mut() else {
                    return false;
                };
                if k.propagate(&a).is_err() {
                    self.uncovered(format!("sample at {:.3} s refused by the filter", a.t_s));
                    return false;
                }
                let v = k.nav_state().velocity_m_s.xyz;
                if let Some(prev) = self.last_velocity.replace(v) {
                    self.accel
                        .push_back((a.t_s - a.dt_s, a.t_s, (v - prev) / a.dt_s));
                }
                self.emit_due(a.t_s);
            }
            if let Some(b) = rest {
                self.carry = Some(b);
                return true;
            }
            if s.t_s >= tau {
                return true;
            }
        }
    }

    /// Emit the navigation records due at or before IMU time `t_s` (the filter is there).
    fn emit_due(&mut self, t_s: f64) {
        let (Some(k), Some((tau, t_gps))) = (self.ekf.as_ref(), self.map) else {
            return;
        };
        if t_s + 1e-9 < self.next_nav_s {
            return;
        }
        let mut snapshot = k.snapshot();
        snapshot.clock_bias_m += self.clock_offset_m;
        let p9 = k.covariance().fixed_view::<9, 9>(POS, POS).into_owned();
        let rec = InsNavRecord {
            time: t_gps.add_seconds(t_s - tau),
            snapshot,
            p9,
        };
        self.inner.ins_nav(&rec);
        let step = 1.0 / self.cfg.nav_rate_hz;
        while self.next_nav_s <= t_s + 1e-9 {
            self.next_nav_s += step;
        }
    }

    /// Pseudorange 1-sigma for the filter at C/N0 `cn0_dbhz`, m: the code loop's thermal noise,
    /// weighed as white noise at the observation interval (its correlation taken into account,
    /// [`CodeTrackingNoise::white_equivalent`]). The errors the broadcast models leave
    /// (ephemeris, clock, atmosphere) are slowly varying biases that no white-noise term
    /// represents, and are not in it: on a real recording the filter is optimistic by their
    /// share until they are estimated as states.
    fn pseudorange_sigma_m(&self, cn0_dbhz: Option<f64>) -> f64 {
        let n = CodeTrackingNoise::at(cn0_dbhz.unwrap_or(DEFAULT_CN0_DBHZ), &self.code_loop);
        CodeTrackingNoise::white_equivalent(n.var_chips2, n.correlation_s, self.interval_s).sqrt()
            * CHIP_M
    }

    /// Range-rate 1-sigma at C/N0 `cn0_dbhz`, m/s.
    fn range_rate_sigma_m_s(cn0_dbhz: Option<f64>) -> f64 {
        let c = cn0_dbhz.unwrap_or(DEFAULT_CN0_DBHZ);
        RANGE_RATE_SIGMA_45_M_S * 10f64.powf(((45.0 - c) / 20.0).max(0.0))
    }

    /// Covariances (ECEF, m^2 and (m/s)^2) of the fix `s` of epoch `e`: the solver's weighted
    /// least squares applied to the measurement noise of [`Self::pseudorange_sigma_m`] and
    /// [`Self::range_rate_sigma_m_s`] (the sandwich `A G^T W S W G A`, `A = (G^T W G)^-1`, with
    /// the solver's weights `W` and the noise covariance `S`).
    fn fix_covariance(&self, s: &PvtSolution, e: &ObservationEpoch) -> Option<[Matrix3<f64>; 2]> {
        let lla = s.position.to_lla();
        let enu_to_ecef = crate::frames::enu_rotation(&lla).transpose();
        let iono_on = self.pvt.iono;
        let mut cov = [Matrix3::zeros(); 2];
        for (which, c) in cov.iter_mut().enumerate() {
            let mut n = nalgebra::Matrix4::<f64>::zeros();
            let mut m = nalgebra::Matrix4::<f64>::zeros();
            for r in s.residuals.iter().filter(|r| r.used) {
                let cn0 = e
                    .sats
                    .iter()
                    .find(|o| o.prn == r.prn)
                    .and_then(|o| o.cn0_dbhz);
                let (az, el) = (r.azimuth_deg.to_radians(), r.elevation_deg.to_radians());
                let u = Vector3::new(el.cos() * az.sin(), el.cos() * az.cos(), el.sin());
                let g = nalgebra::Vector4::new(-u.x, -u.y, -u.z, 1.0);
                let (w, var) = if which == 0 {
                    let w = 1.0
                        / self.pvt.errors.variance_m2(
                            self.pvt.weighting,
                            el,
                            cn0,
                            r.iono_m,
                            iono_on,
                            self.pvt.tropo,
                        );
                    (w, self.pseudorange_sigma_m(cn0).powi(2))
                } else {
                    (
                        el.sin().powi(2).max(1e-3),
                        Self::range_rate_sigma_m_s(cn0).powi(2),
                    )
                };
                n += g * g.transpose() * w;
                m += g * g.transpose() * (w * w * var);
            }
            let a = n.try_inverse()?;
            let p = a * m * a;
            let enu = p.fixed_view::<3, 3>(0, 0).into_owned();
            *c = enu_to_ecef * enu * enu_to_ecef.transpose();
        }
        cov.iter()
            .all(|c| c.iter().all(|x| x.is_finite()))
            .then_some(cov)
    }

    fn update_loose(&mut self, s: &PvtSolution, e: &ObservationEpoch, tau: f64) -> bool {
        let Some([pos_cov, vel_cov]) = self.fix_covariance(s, e) else {
            return false;
        };
        // The solver's velocity carries the Doppler fit's bias of every satellite (when all
        // come from full runs, which a fix after a slip may not: then the bias is left in).
        let full = e
            .sats
            .iter()
            .all(|o| self.doppler_run[usize::from(o.prn.0)] + 1 >= DOPPLER_FIT_EPOCHS);
        let fit_bias = self
            .doppler_fit_bias_m_s(tau)
            .filter(|_| full)
            .unwrap_or_else(Vector3::zeros);
        let Some(k) = self.ekf.as_mut() else {
            return false;
        };
        let fix = LooseFix {
            position: s.position,
            position_cov_m2: pos_cov,
            velocity: s
                .velocity_m_s
                .map(|v| (Vector::from_vec(v.xyz - fit_bias), vel_cov)),
        };
        k.update_loose(&fix).is_ok()
    }

    fn update_tight(&mut self, e: &ObservationEpoch, t_gps: GpsTime, tau: f64) -> bool {
        let Some(k) = self.ekf.as_ref() else {
            return false;
        };
        let snap = k.snapshot();
        let lever = Vector3::from(self.lever_arm_body_m());
        let ant = snap.nav.position.xyz_m + snap.nav.attitude.quaternion() * lever;
        let rx = model::ReceiverPoint::new(Position::from_vec(ant));
        let atm = AtmosphereModel {
            iono: if self.pvt.iono {
                Some(
                    self.iono
                        .unwrap_or(crate::navdata::klobuchar::DEFAULT_KLOBUCHAR),
                )
            } else {
                None
            },
            tropo: self.pvt.tropo,
            tropo_mapping: self.pvt.tropo_mapping,
        };
        let clock_m = snap.clock_bias_m + self.clock_offset_m;
        let fit_bias = self.doppler_fit_bias_m_s(tau);
        let mut meas: Vec<SatMeasurement> = Vec::with_capacity(e.sats.len());
        let mut residuals: Vec<f64> = Vec::with_capacity(e.sats.len());
        for o in &e.sats {
            if !self.healthy(o.prn) {
                continue;
            }
            let Some((_, sat)) =
                model::transmit_state_from_pseudorange(&self.store, o.prn, e.t_rx, o.pseudorange_m)
            else {
                continue;
            };
            let pred = model::predict_pseudorange(&sat, &rx, clock_m, &atm, t_gps);
            if rx.near_earth
                && pred.geometry.elevation_rad.to_degrees() < self.pvt.elevation_mask_deg
            {
                continue;
            }
            residuals.push(o.pseudorange_m - pred.pseudorange_m);
            let bias = match &fit_bias {
                Some(b) if self.doppler_run[usize::from(o.prn.0)] + 1 >= DOPPLER_FIT_EPOCHS => {
                    -(sat.position.xyz_m - ant).normalize().dot(b)
                }
                _ => 0.0,
            };
            meas.push(SatMeasurement {
                sat,
                pseudorange_m: o.pseudorange_m - pred.iono_m - pred.tropo_m - self.clock_offset_m,
                pseudorange_sigma_m: self.pseudorange_sigma_m(o.cn0_dbhz),
                range_rate_m_s: o.doppler_hz.map(|d| -L1_WAVELENGTH_M * d - bias),
                range_rate_sigma_m_s: Self::range_rate_sigma_m_s(o.cn0_dbhz),
            });
        }
        if meas.is_empty() {
            return false;
        }
        residuals.sort_by(f64::total_cmp);
        let median = residuals[residuals.len() / 2];
        let steps = (median / MS_RANGE_M).round();
        if steps != 0.0 && (median - steps * MS_RANGE_M).abs() < 0.1 * MS_RANGE_M {
            let shift = steps * MS_RANGE_M;
            self.clock_offset_m += shift;
            self.report.clock_steps_ms += steps as i64;
            for m in meas.iter_mut() {
                m.pseudorange_m -= shift;
            }
        }
        let Some(k) = self.ekf.as_mut() else {
            return false;
        };
        k.update_tight(&meas).is_ok_and(|u| u.accepted > 0)
    }

    /// Keep this epoch's IMU time and the Doppler runs; the INS velocity after the update
    /// starts the next acceleration interval.
    fn remember_epoch(&mut self, e: &ObservationEpoch, tau: f64) {
        let Some(k) = self.ekf.as_ref() else {
            return;
        };
        self.last_velocity = Some(k.nav_state().velocity_m_s.xyz);
        if self
            .history
            .back()
            .is_some_and(|t| tau - t > 2.5 * self.interval_s)
        {
            self.history.clear();
        }
        if self.history.len() == DOPPLER_FIT_EPOCHS - 1 {
            self.history.pop_front();
        }
        self.history.push_back(tau);
        if let Some(&first) = self.history.front() {
            while self.accel.front().is_some_and(|a| a.1 <= first) {
                self.accel.pop_front();
            }
        }
        let mut seen = [false; 256];
        for o in &e.sats {
            seen[usize::from(o.prn.0)] = o.doppler_hz.is_some() && o.lli == 0;
        }
        for (run, seen) in self.doppler_run.iter_mut().zip(seen) {
            *run = if seen { *run + 1 } else { 0 };
        }
    }

    /// What the observables' Doppler fit ([`fit_endpoint_slope`] over
    /// [`DOPPLER_FIT_EPOCHS`] epochs) makes of the antenna's own motion at IMU time `tau`, as
    /// a velocity (ECEF, m/s) minus the instantaneous one: the fit's bias under jerk (0.77 m/s
    /// at 10 g/s). It is linear in the trajectory and zero for a quadratic, so it is the fit
    /// applied to `D(t) = r(t) - r(0) - v(0) t = int_t^0 (s - t) a(s) ds` with the INS
    /// acceleration `a`; a range rate along the unit line of sight `u` (antenna to satellite)
    /// is off by `-u . B` (the satellite's own motion is fitted exactly). `None` before
    /// [`DOPPLER_FIT_EPOCHS`] epochs in a row.
    fn doppler_fit_bias_m_s(&self, tau: f64) -> Option<Vector3<f64>> {
        if self.history.len() + 1 < DOPPLER_FIT_EPOCHS {
            return None;
        }
        let d = |t_i: f64| -> Vector3<f64> {
            self.accel
                .iter()
                .filter(|(a, b, _)| *a >= t_i - 1e-9 && *b <= tau + 1e-9)
                .map(|(a, b, acc)| acc * ((0.5 * (a + b) - t_i) * (b - a)))
                .sum()
        };
        let ds: Vec<(f64, Vector3<f64>)> = self
            .history
            .iter()
            .map(|&t| (t - tau, d(t)))
            .chain(std::iter::once((0.0, Vector3::zeros())))
            .collect();
        let mut b = Vector3::zeros();
        for axis in 0..3 {
            b[axis] = fit_endpoint_slope(ds.iter().map(|(t, v)| (*t, v[axis])))?;
        }
        Some(b)
    }

    fn healthy(&self, prn: Prn) -> bool {
        self.store
            .iter()
            .filter(|e| e.prn == prn)
            .all(|e| e.health == 0)
    }

    /// The heading was unknown at the start: re-initialise the attitude's yaw from the GNSS
    /// velocity once moving.
    fn resolve_yaw(&mut self, sol: &PvtSolution) {
        let (Some(v), Some(k)) = (sol.velocity_m_s, self.ekf.as_ref()) else {
            return;
        };
        let lla = sol.position.to_lla();
        let ned_v = lla.ned_to_ecef().inverse() * v;
        let Ok(h) = align::heading_from_velocity(&ned_v, 0.1, &AlignConfig::default()) else {
            return;
        };
        let snap = k.snapshot();
        let c: Rotation<Body, Ned> = lla.ned_to_ecef().inverse() * snap.nav.attitude;
        let (r, p, _) = c.to_euler_rad();
        let sig = k.sigmas();
        let att_ned = Rotation::<Body, Ned>::from_euler_rad(r, p, h.yaw_rad);
        let init = EkfInit {
            nav: NavState {
                attitude: lla.ned_to_ecef() * att_ned,
                ..snap.nav
            },
            clock_bias_m: snap.clock_bias_m,
            clock_drift_m_s: snap.clock_drift_m_s,
            sigma: InitialUncertainty {
                position_m: sig[0].max(0.1),
                velocity_m_s: sig[3].max(0.05),
                attitude_ned_rad: [
                    UNLEVELLED_SIGMA_RAD.min(sig[6].max(1e-3)),
                    UNLEVELLED_SIGMA_RAD.min(sig[7].max(1e-3)),
                    h.sigma_rad.max(0.01),
                ],
                clock_bias_m: sig[15].max(0.1),
                clock_drift_m_s: sig[16].max(0.01),
            },
        };
        let gate = k.gate_counts();
        if let Ok(new) = Ekf::new(*k.config(), &init) {
            // Gate counts carry over in the report.
            self.report.gate.accepted += gate.accepted;
            self.report.gate.rejected += gate.rejected;
            self.ekf = Some(new);
            self.yaw_pending = false;
            if let Some(i) = self.report.init.as_mut() {
                *i = i.replace("heading_pending", "gnss_velocity");
            }
        }
    }
}

/// Split sample `s` at time `tau` inside its interval: the part up to `tau` and the rest.
fn split(s: &ImuSample, tau: f64) -> Option<(ImuSample, ImuSample)> {
    let start = s.t_s - s.dt_s;
    if !(tau > start && tau < s.t_s) {
        return None;
    }
    let f = (tau - start) / s.dt_s;
    let part = |k: f64, t_s: f64, dt_s: f64| ImuSample {
        t_s,
        dt_s,
        delta_velocity_m_s: s.delta_velocity_m_s.map(|x| x * k),
        delta_angle_rad: s.delta_angle_rad.map(|x| x * k),
    };
    Some((part(f, tau, tau - start), part(1.0 - f, s.t_s, s.t_s - tau)))
}

impl ReceiverSink for InsDriver<'_> {
    fn tracking(&mut self, k: usize, prn: Prn, out: &ChannelOutput, frame_sync: bool) {
        self.inner.tracking(k, prn, out, frame_sync);
    }

    fn nav_event(&mut self, prn: Prn, event: &NavEvent) {
        match event {
            NavEvent::Ephemeris(e) => self.store.insert(*e),
            NavEvent::Iono(p) => self.iono = Some(*p),
            _ => {}
        }
        self.inner.nav_event(prn, event);
    }

    fn observation(&mut self, epoch: &ObservationEpoch) {
        self.inner.observation(epoch);
        if let Some(e) = self.pending.take() {
            self.process(&e, None);
        }
        self.pending = Some(epoch.clone());
    }

    fn solution(&mut self, kind: SolutionKind, sol: &PvtSolution, epoch: &ObservationEpoch) {
        self.inner.solution(kind, sol, epoch);
        if kind == SolutionKind::Raw && self.pending.as_ref().is_some_and(|p| p.t_rx == epoch.t_rx)
        {
            if let Some(e) = self.pending.take() {
                self.process(&e, Some(sol));
            }
        }
    }

    fn ins_nav(&mut self, rec: &InsNavRecord) {
        self.inner.ins_nav(rec);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sample split at a time inside its interval keeps the sum of its increments.
    #[test]
    fn split_keeps_increments() {
        let s = ImuSample {
            t_s: 1.0,
            dt_s: 0.01,
            delta_velocity_m_s: [0.1, 0.2, -0.098],
            delta_angle_rad: [1e-4, 0.0, 2e-4],
        };
        let (a, b) = split(&s, 0.9925).unwrap();
        assert!((a.dt_s - 0.0025).abs() < 1e-12 && (b.dt_s - 0.0075).abs() < 1e-12);
        for i in 0..3 {
            let sum = a.delta_velocity_m_s[i] + b.delta_velocity_m_s[i];
            assert!((sum - s.delta_velocity_m_s[i]).abs() < 1e-15);
        }
        assert!(split(&s, 1.0).is_none() && split(&s, 0.99).is_none());
    }
}
