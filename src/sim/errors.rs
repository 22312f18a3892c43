//! Simulator error budget: a truth that differs from what the satellites broadcast and from the
//! receiver's atmosphere models (scenario table `[errors]`).
//!
//! Inputs: [`ErrorsConfig`] (a named preset and explicit overrides), the scenario seed, and per
//! evaluation the broadcast satellite state, the receiver position, azimuth/elevation and time.
//! Outputs: [`ErrorBudget`] (the resolved 1-sigma values), [`SatErrors`] (one satellite's
//! deterministic orbit, clock and multipath error processes) and [`TruthAtmosphere`] (the
//! simulator's own ionosphere and troposphere, never the `atmosphere` room's functions).
//! Units: metres, seconds, radians; chips for the multipath delay; dB for its amplitude.
//!
//! Models (each deterministic from the scenario seed and the PRN):
//! - Orbit and clock: the true satellite position is the broadcast one plus a radial, along-
//!   track and cross-track offset, and the true clock the broadcast one plus an offset (in
//!   metres). Each is `sigma * g(t)` with `g` a sum of [`N_HARMONICS`] cosines of periods
//!   between 2 h and 12 h and random phases, amplitude `sqrt(2 / N)`: zero mean and unit RMS
//!   over the ensemble, slowly varying (what a broadcast ephemeris fit leaves).
//!   The SISRE that results is [`ErrorBudget::sisre_m`].
//! - Ionosphere: a thin shell at [`IONO_SHELL_HEIGHT_M`] with the exact spherical pierce point
//!   and mapping `1 / sqrt(1 - (Re cos E / (Re + h))^2)`; the vertical delay at the pierce
//!   point has the shape of the ICD's model (night floor 5 ns plus a half-cosine in local time,
//!   amplitude and period from the broadcast coefficients at the geomagnetic latitude of the
//!   pierce point, written out here) times `1 + s g(ipp, t)`, a spatially varying scale
//!   (`g`: unit-RMS field of wavelengths 1500-4000 km, periods 2-6 h). The residual after the
//!   broadcast correction is therefore about `s` times the broadcast delay.
//! - Troposphere: zenith hydrostatic delay from Saastamoinen-Davis with a Berg standard
//!   atmosphere, zenith wet delay from the Magnus vapour pressure at the preset's relative
//!   humidity, plus `sigma_z g(t)` (a site-wide wet-delay variation, periods 1-4 h), mapped by
//!   Niell's continued fractions (hydrostatic and wet, mid-latitude average coefficients).
//! - Multipath: one reflected ray per satellite, amplitude `amplitude_db - slope * E_deg`
//!   relative to the direct ray, code delay `delay_chips` (times a per-satellite factor in
//!   0.5..1.5 when `spread`), carrier phase `phase_rad + 2 pi phase_rate_hz t` (rate times a
//!   per-satellite factor in 0.5..1.5 with a random sign when `spread`). `sim::run` adds the
//!   ray to the IF samples; [`multipath_code_error_chips`] is the error envelope of a coherent
//!   early-minus-late DLL on an unfiltered code.
//!
//! References: Parkinson & Spilker, *GPS: Theory and Applications* vol. I (1996), ch. 11
//! (UERE budget: ephemeris 2.1, clock 2.0, ionosphere 4.0, troposphere 0.7, multipath 1.4,
//! receiver 0.5 m); IS-GPS-200 20.3.3.5.2.5 (Klobuchar); Saastamoinen (1972), Davis et al.
//! (1985); Berg (1948); Niell (1996) mapping functions; Misra & Enge 2nd ed. ch. 5.4
//! (thin-shell mapping) and 6.2 (multipath error envelope, van Dierendonck et al. 1992).

use crate::atmosphere::IonoParams;
use crate::frames::{Ecef, Lla, Position, Vector};
use crate::sim::synth::splitmix;
use crate::time::GpsTime;
use crate::units::SPEED_OF_LIGHT_M_S;
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

/// Cosines per random process.
pub const N_HARMONICS: usize = 6;
/// Height of the ionosphere's thin shell, m.
pub const IONO_SHELL_HEIGHT_M: f64 = 350_000.0;
/// Mean Earth radius for the shell geometry, m.
const EARTH_RADIUS_M: f64 = 6_371_000.0;
/// C/A chip length, m.
pub const CHIP_M: f64 = SPEED_OF_LIGHT_M_S / 1.023e6;

/// A named error budget.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ErrorPreset {
    /// No orbit, clock or multipath error; the atmosphere is the broadcast Klobuchar and the
    /// receiver's Saastamoinen (the simulator's behaviour before `[errors]`).
    #[default]
    Ideal,
    /// Today's GPS: broadcast SISRE about 0.55 m, Klobuchar leaving 25 % of the delay, a
    /// 6 cm zenith troposphere residual, multipath of about 0.5 m (-24 dB at the horizon,
    /// 0.2 dB/deg, 0.1 chip).
    Modern,
    /// The budget of Parkinson & Spilker (1996): ephemeris 2.1 m, clock 2.0 m, ionosphere
    /// 50 % after Klobuchar, troposphere 0.25 m at the zenith, multipath of about 1.4 m
    /// (-20 dB at the horizon, 0.15 dB/deg, 0.15 chip).
    #[serde(rename = "seed-1996")]
    Seed1996,
}

/// The multipath table `[errors.multipath]` (every field optional: the preset's values).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct MultipathConfig {
    /// Reflected/direct amplitude ratio at 0 deg elevation, dB (e.g. -6).
    pub amplitude_db: Option<f64>,
    /// Fall of the ratio with elevation, dB per degree (>= 0).
    pub slope_db_per_deg: Option<f64>,
    /// Extra code delay of the reflected ray, chips (0 < d < 1.5).
    pub delay_chips: Option<f64>,
    /// Rate of the reflected ray's carrier phase relative to the direct ray, Hz.
    pub phase_rate_hz: Option<f64>,
    /// Relative carrier phase at the start, rad (0: in phase).
    pub phase_rad: Option<f64>,
    /// Per-satellite random factors on delay and phase rate (and a random start phase).
    pub spread: Option<bool>,
    /// `false` switches multipath off whatever the preset.
    pub enabled: Option<bool>,
}

/// The scenario's `[errors]` table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ErrorsConfig {
    #[serde(default)]
    pub preset: ErrorPreset,
    /// Radial orbit error RMS, m.
    pub orbit_radial_rms_m: Option<f64>,
    /// Along-track orbit error RMS, m.
    pub orbit_along_rms_m: Option<f64>,
    /// Cross-track orbit error RMS, m.
    pub orbit_cross_rms_m: Option<f64>,
    /// Satellite clock error RMS, m (times 1/c: s).
    pub clock_rms_m: Option<f64>,
    /// RMS of the ionosphere's relative scale about the broadcast model (0.25: 25 %).
    pub iono_scale_rms: Option<f64>,
    /// RMS of the zenith tropospheric delay variation, m.
    pub tropo_zenith_rms_m: Option<f64>,
    /// Relative humidity of the truth troposphere, 0..1.
    pub tropo_humidity: Option<f64>,
    /// `true`: the simulator's own atmosphere; `false`: the receiver's models (default: own
    /// for every preset but `ideal`).
    pub own_atmosphere: Option<bool>,
    #[serde(default)]
    pub multipath: MultipathConfig,
}

/// The resolved multipath model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MultipathBudget {
    pub amplitude_db: f64,
    pub slope_db_per_deg: f64,
    pub delay_chips: f64,
    pub phase_rate_hz: f64,
    pub phase_rad: f64,
    pub spread: bool,
}

/// The resolved budget: 1-sigma values; `truth_atmosphere` false keeps the receiver's models.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorBudget {
    pub preset: ErrorPreset,
    pub orbit_radial_rms_m: f64,
    pub orbit_along_rms_m: f64,
    pub orbit_cross_rms_m: f64,
    pub clock_rms_m: f64,
    /// Use the simulator's own ionosphere and troposphere (every preset but `ideal`).
    pub truth_atmosphere: bool,
    pub iono_scale_rms: f64,
    pub tropo_zenith_rms_m: f64,
    pub tropo_humidity: f64,
    pub multipath: Option<MultipathBudget>,
}

impl ErrorsConfig {
    /// The preset with the overrides applied; `Err((field, expected))` on a bad value.
    pub fn resolve(&self) -> Result<ErrorBudget, (String, String)> {
        let mut b = match self.preset {
            ErrorPreset::Ideal => ErrorBudget {
                preset: ErrorPreset::Ideal,
                orbit_radial_rms_m: 0.0,
                orbit_along_rms_m: 0.0,
                orbit_cross_rms_m: 0.0,
                clock_rms_m: 0.0,
                truth_atmosphere: false,
                iono_scale_rms: 0.0,
                tropo_zenith_rms_m: 0.0,
                tropo_humidity: 0.7,
                multipath: None,
            },
            ErrorPreset::Modern => ErrorBudget {
                preset: ErrorPreset::Modern,
                orbit_radial_rms_m: 0.2,
                orbit_along_rms_m: 0.8,
                orbit_cross_rms_m: 0.5,
                clock_rms_m: 0.5,
                truth_atmosphere: true,
                iono_scale_rms: 0.25,
                tropo_zenith_rms_m: 0.06,
                tropo_humidity: 0.6,
                multipath: Some(MultipathBudget {
                    amplitude_db: -24.0,
                    slope_db_per_deg: 0.2,
                    delay_chips: 0.1,
                    phase_rate_hz: 0.01,
                    phase_rad: 0.0,
                    spread: true,
                }),
            },
            ErrorPreset::Seed1996 => ErrorBudget {
                preset: ErrorPreset::Seed1996,
                orbit_radial_rms_m: 2.0,
                orbit_along_rms_m: 4.5,
                orbit_cross_rms_m: 3.0,
                clock_rms_m: 2.0,
                truth_atmosphere: true,
                iono_scale_rms: 0.5,
                tropo_zenith_rms_m: 0.25,
                tropo_humidity: 0.8,
                multipath: Some(MultipathBudget {
                    amplitude_db: -20.0,
                    slope_db_per_deg: 0.15,
                    delay_chips: 0.15,
                    phase_rate_hz: 0.01,
                    phase_rad: 0.0,
                    spread: true,
                }),
            },
        };
        let check = |field: &str, v: Option<f64>, lo: f64, hi: f64| match v {
            Some(x) if !(x.is_finite() && (lo..=hi).contains(&x)) => Err((
                format!("errors.{field}"),
                format!("expected {lo}..={hi}, got {x}"),
            )),
            _ => Ok(v),
        };
        let set = |dst: &mut f64, v: Option<f64>| {
            if let Some(x) = v {
                *dst = x;
            }
        };
        set(
            &mut b.orbit_radial_rms_m,
            check("orbit_radial_rms_m", self.orbit_radial_rms_m, 0.0, 1000.0)?,
        );
        set(
            &mut b.orbit_along_rms_m,
            check("orbit_along_rms_m", self.orbit_along_rms_m, 0.0, 1000.0)?,
        );
        set(
            &mut b.orbit_cross_rms_m,
            check("orbit_cross_rms_m", self.orbit_cross_rms_m, 0.0, 1000.0)?,
        );
        set(
            &mut b.clock_rms_m,
            check("clock_rms_m", self.clock_rms_m, 0.0, 1000.0)?,
        );
        let iono = check("iono_scale_rms", self.iono_scale_rms, 0.0, 2.0)?;
        let tropo = check("tropo_zenith_rms_m", self.tropo_zenith_rms_m, 0.0, 2.0)?;
        let humidity = check("tropo_humidity", self.tropo_humidity, 0.0, 1.0)?;
        if iono.is_some() || tropo.is_some() || humidity.is_some() {
            b.truth_atmosphere = true;
        }
        set(&mut b.iono_scale_rms, iono);
        set(&mut b.tropo_zenith_rms_m, tropo);
        set(&mut b.tropo_humidity, humidity);
        if let Some(own) = self.own_atmosphere {
            b.truth_atmosphere = own;
        }
        let m = &self.multipath;
        let m_amp = check("multipath.amplitude_db", m.amplitude_db, -60.0, 0.0)?;
        let m_slope = check("multipath.slope_db_per_deg", m.slope_db_per_deg, 0.0, 10.0)?;
        let m_delay = check("multipath.delay_chips", m.delay_chips, 1e-3, 1.5)?;
        let m_rate = check("multipath.phase_rate_hz", m.phase_rate_hz, -50.0, 50.0)?;
        let m_phase = check("multipath.phase_rad", m.phase_rad, -TAU, TAU)?;
        let any = m_amp.is_some()
            || m_slope.is_some()
            || m_delay.is_some()
            || m_rate.is_some()
            || m_phase.is_some()
            || m.spread.is_some();
        if m.enabled == Some(false) {
            b.multipath = None;
        } else if any || m.enabled == Some(true) {
            let mut mp = b.multipath.unwrap_or(MultipathBudget {
                amplitude_db: -6.0,
                slope_db_per_deg: 0.0,
                delay_chips: 0.25,
                phase_rate_hz: 0.0,
                phase_rad: 0.0,
                spread: false,
            });
            set(&mut mp.amplitude_db, m_amp);
            set(&mut mp.slope_db_per_deg, m_slope);
            set(&mut mp.delay_chips, m_delay);
            set(&mut mp.phase_rate_hz, m_rate);
            set(&mut mp.phase_rad, m_phase);
            if let Some(s) = m.spread {
                mp.spread = s;
            }
            b.multipath = Some(mp);
        }
        Ok(b)
    }
}

impl ErrorBudget {
    /// Nothing differs from the broadcast models (the `ideal` behaviour).
    pub fn is_ideal(&self) -> bool {
        !self.truth_atmosphere
            && self.multipath.is_none()
            && self.orbit_radial_rms_m == 0.0
            && self.orbit_along_rms_m == 0.0
            && self.orbit_cross_rms_m == 0.0
            && self.clock_rms_m == 0.0
    }

    /// Global-average signal-in-space range error, m: `sqrt(R^2 + C_clk^2 + (A^2 + X^2) / 49)`
    /// (radial and clock independent; the 1/49 weighting of along/cross-track errors for
    /// GPS altitude, e.g. Montenbruck et al. 2015).
    pub fn sisre_m(&self) -> f64 {
        (self.orbit_radial_rms_m.powi(2)
            + self.clock_rms_m.powi(2)
            + (self.orbit_along_rms_m.powi(2) + self.orbit_cross_rms_m.powi(2)) / 49.0)
            .sqrt()
    }
}

/// A uniform number in [0, 1) from a key.
fn unit(key: u64) -> f64 {
    (splitmix(key) >> 11) as f64 / (1u64 << 53) as f64
}

/// The key of process `what` of satellite `prn` under scenario seed `seed`.
fn key(seed: u64, prn: u8, what: u64) -> u64 {
    splitmix(splitmix(seed ^ 0x5EED_E44E_0000_0000) ^ ((prn as u64) << 8) ^ (what << 20))
}

/// A zero-mean, unit-RMS random function of time: `sqrt(2/N) sum cos(w_i t + phi_i)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlowProcess {
    omega_rad_s: [f64; N_HARMONICS],
    phase_rad: [f64; N_HARMONICS],
}

impl SlowProcess {
    /// Periods uniform in `period_s.0 .. period_s.1`, phases uniform, from `key`.
    pub fn new(key: u64, period_s: (f64, f64)) -> SlowProcess {
        let mut omega_rad_s = [0.0; N_HARMONICS];
        let mut phase_rad = [0.0; N_HARMONICS];
        for i in 0..N_HARMONICS {
            let p = period_s.0 + (period_s.1 - period_s.0) * unit(key ^ (2 * i as u64 + 1));
            omega_rad_s[i] = TAU / p;
            phase_rad[i] = TAU * unit(key ^ ((2 * i as u64 + 2) << 32));
        }
        SlowProcess {
            omega_rad_s,
            phase_rad,
        }
    }

    /// Value at `t_s` (seconds on any fixed time axis).
    pub fn at(&self, t_s: f64) -> f64 {
        let a = (2.0 / N_HARMONICS as f64).sqrt();
        a * self
            .omega_rad_s
            .iter()
            .zip(&self.phase_rad)
            .map(|(w, p)| (w * t_s + p).cos())
            .sum::<f64>()
    }
}

/// A zero-mean, unit-RMS random field over the sphere and time:
/// `sqrt(2/N) sum cos(k_i . u + w_i t + phi_i)`, `u` the unit vector of a point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpatialField {
    k: [[f64; 3]; N_HARMONICS],
    time: SlowProcess,
}

impl SpatialField {
    /// Wavelengths uniform in `wavelength_m`, directions uniform on the sphere, periods in
    /// `period_s`, from `key`.
    pub fn new(key: u64, wavelength_m: (f64, f64), period_s: (f64, f64)) -> SpatialField {
        let mut k = [[0.0; 3]; N_HARMONICS];
        for (i, ki) in k.iter_mut().enumerate() {
            let base = key ^ ((i as u64 + 1) << 40);
            let lam = wavelength_m.0 + (wavelength_m.1 - wavelength_m.0) * unit(base ^ 11);
            let z = 2.0 * unit(base ^ 12) - 1.0;
            let az = TAU * unit(base ^ 13);
            let r = (1.0 - z * z).sqrt();
            let mag = TAU * EARTH_RADIUS_M / lam;
            *ki = [mag * r * az.cos(), mag * r * az.sin(), mag * z];
        }
        SpatialField {
            k,
            time: SlowProcess::new(key ^ 0xF1E1D, period_s),
        }
    }

    /// Value at the point of unit vector `u` at time `t_s`.
    pub fn at(&self, u: [f64; 3], t_s: f64) -> f64 {
        let a = (2.0 / N_HARMONICS as f64).sqrt();
        a * (0..N_HARMONICS)
            .map(|i| {
                let ku = self.k[i][0] * u[0] + self.k[i][1] * u[1] + self.k[i][2] * u[2];
                (ku + self.time.omega_rad_s[i] * t_s + self.time.phase_rad[i]).cos()
            })
            .sum::<f64>()
    }
}

/// One reflected ray at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reflection {
    /// Reflected/direct amplitude ratio.
    pub amplitude: f64,
    /// Extra code delay, chips.
    pub delay_chips: f64,
    /// Carrier phase relative to the direct ray, rad.
    pub phase_rad: f64,
}

/// The multipath of one satellite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SatMultipath {
    pub amplitude_db: f64,
    pub slope_db_per_deg: f64,
    pub delay_chips: f64,
    pub phase_rate_hz: f64,
    pub phase_rad: f64,
}

impl SatMultipath {
    /// The ray at receiver time `t_s` (s since the start) and elevation `elevation_rad`.
    pub fn at(&self, t_s: f64, elevation_rad: f64) -> Reflection {
        let db = self.amplitude_db - self.slope_db_per_deg * elevation_rad.max(0.0).to_degrees();
        Reflection {
            amplitude: 10f64.powf(db / 20.0),
            delay_chips: self.delay_chips,
            phase_rad: self.phase_rad + TAU * self.phase_rate_hz * t_s,
        }
    }
}

/// The error processes of one satellite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SatErrors {
    pub radial_rms_m: f64,
    pub along_rms_m: f64,
    pub cross_rms_m: f64,
    pub clock_rms_m: f64,
    radial: SlowProcess,
    along: SlowProcess,
    cross: SlowProcess,
    clock: SlowProcess,
    seed: u64,
    prn: u8,
    multipath_budget: Option<MultipathBudget>,
}

/// Orbit and clock offsets (truth minus broadcast) at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbitClockOffset {
    pub radial_m: f64,
    pub along_m: f64,
    pub cross_m: f64,
    /// True minus broadcast satellite clock, m.
    pub clock_m: f64,
    /// The position offset in ECEF.
    pub ecef_m: Vector<Ecef>,
}

/// Orbit periods of the ephemeris-fit error, s.
const ORBIT_PERIODS_S: (f64, f64) = (2.0 * 3600.0, 12.0 * 3600.0);

impl SatErrors {
    /// The processes of satellite `prn` under `budget` and scenario `seed`.
    pub fn new(budget: &ErrorBudget, seed: u64, prn: u8) -> SatErrors {
        SatErrors {
            seed,
            prn,
            multipath_budget: budget.multipath,
            radial_rms_m: budget.orbit_radial_rms_m,
            along_rms_m: budget.orbit_along_rms_m,
            cross_rms_m: budget.orbit_cross_rms_m,
            clock_rms_m: budget.clock_rms_m,
            radial: SlowProcess::new(key(seed, prn, 1), ORBIT_PERIODS_S),
            along: SlowProcess::new(key(seed, prn, 2), ORBIT_PERIODS_S),
            cross: SlowProcess::new(key(seed, prn, 3), ORBIT_PERIODS_S),
            clock: SlowProcess::new(key(seed, prn, 4), ORBIT_PERIODS_S),
        }
    }

    /// The reflected ray of this satellite at antenna `station` (each antenna of each
    /// receiver has its own surroundings: the per-satellite random factors differ).
    pub fn multipath(&self, station: u64) -> Option<SatMultipath> {
        let (seed, prn) = (self.seed ^ station.wrapping_mul(0x9E37_79B9), self.prn);
        self.multipath_budget.map(|m| {
            let (fd, fr, sign, ph) = if m.spread {
                (
                    0.5 + unit(key(seed, prn, 20)),
                    0.5 + unit(key(seed, prn, 21)),
                    if unit(key(seed, prn, 22)) < 0.5 {
                        -1.0
                    } else {
                        1.0
                    },
                    TAU * unit(key(seed, prn, 23)),
                )
            } else {
                (1.0, 1.0, 1.0, 0.0)
            };
            SatMultipath {
                amplitude_db: m.amplitude_db,
                slope_db_per_deg: m.slope_db_per_deg,
                delay_chips: (m.delay_chips * fd).min(1.5),
                phase_rate_hz: m.phase_rate_hz * fr * sign,
                phase_rad: m.phase_rad + ph,
            }
        })
    }

    /// Truth minus broadcast at GPS time `t` for a satellite whose broadcast position and
    /// velocity are `p`, `v` (ECEF; the velocity only orients the along/cross axes).
    pub fn orbit_clock(
        &self,
        t: GpsTime,
        p: &Position<Ecef>,
        v: &Vector<Ecef>,
    ) -> OrbitClockOffset {
        let ts = t.week() as f64 * 604_800.0 + t.tow_s();
        let radial_m = self.radial_rms_m * self.radial.at(ts);
        let along_m = self.along_rms_m * self.along.at(ts);
        let cross_m = self.cross_rms_m * self.cross.at(ts);
        let clock_m = self.clock_rms_m * self.clock.at(ts);
        let r = p.xyz_m.normalize();
        let c = p.xyz_m.cross(&v.xyz);
        let c = if c.norm() > 0.0 {
            c.normalize()
        } else {
            nalgebra::Vector3::zeros()
        };
        let a = c.cross(&r);
        OrbitClockOffset {
            radial_m,
            along_m,
            cross_m,
            clock_m,
            ecef_m: Vector::from_vec(r * radial_m + a * along_m + c * cross_m),
        }
    }
}

/// The simulator's own ionosphere and troposphere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthAtmosphere {
    /// Broadcast coefficients shaping the vertical delay, or `None` for no ionosphere.
    pub iono: Option<IonoParams>,
    pub iono_scale_rms: f64,
    iono_field: SpatialField,
    pub tropo: bool,
    pub tropo_zenith_rms_m: f64,
    pub tropo_humidity: f64,
    tropo_process: SlowProcess,
}

/// Night-time vertical delay of the ICD model, s.
const NIGHT_DELAY_S: f64 = 5e-9;
/// Local time of the daily peak, s.
const PEAK_LOCAL_TIME_S: f64 = 50_400.0;

impl TruthAtmosphere {
    /// The model of `budget` under scenario `seed`; `iono`/`tropo` switch each off.
    pub fn new(
        budget: &ErrorBudget,
        seed: u64,
        iono: Option<IonoParams>,
        tropo: bool,
    ) -> TruthAtmosphere {
        TruthAtmosphere {
            iono,
            iono_scale_rms: budget.iono_scale_rms,
            iono_field: SpatialField::new(
                key(seed, 0, 30),
                (1.5e6, 4.0e6),
                (2.0 * 3600.0, 6.0 * 3600.0),
            ),
            tropo,
            tropo_zenith_rms_m: budget.tropo_zenith_rms_m,
            tropo_humidity: budget.tropo_humidity,
            tropo_process: SlowProcess::new(key(seed, 0, 31), (3600.0, 4.0 * 3600.0)),
        }
    }

    /// Thin-shell pierce point (lat, lon, rad) and slant factor for a satellite at
    /// azimuth/elevation seen from `rx`.
    pub fn pierce_point(rx: &Lla, azimuth_rad: f64, elevation_rad: f64) -> (f64, f64, f64) {
        let el = elevation_rad.max(0.0);
        let ratio = EARTH_RADIUS_M / (EARTH_RADIUS_M + IONO_SHELL_HEIGHT_M) * el.cos();
        let psi = PI / 2.0 - el - ratio.asin();
        let lat = (rx.lat_rad.sin() * psi.cos() + rx.lat_rad.cos() * psi.sin() * azimuth_rad.cos())
            .clamp(-1.0, 1.0)
            .asin();
        let lon = rx.lon_rad
            + (psi.sin() * azimuth_rad.sin()).atan2(
                rx.lat_rad.cos() * psi.cos() - rx.lat_rad.sin() * psi.sin() * azimuth_rad.cos(),
            );
        let slant = 1.0 / (1.0 - ratio * ratio).sqrt();
        (lat, lon, slant)
    }

    /// Vertical delay of the broadcast shape at a pierce point (rad) and GPS time, m.
    fn vertical_shape_m(p: &IonoParams, lat: f64, lon: f64, t: GpsTime) -> f64 {
        // Geomagnetic latitude of a dipole with its pole at 78.3 N, 291.0 E.
        let (pole_lat, pole_lon) = (78.3f64.to_radians(), 291.0f64.to_radians());
        let sin_m =
            lat.sin() * pole_lat.sin() + lat.cos() * pole_lat.cos() * (lon - pole_lon).cos();
        let phi_m_sc = sin_m.clamp(-1.0, 1.0).asin() / PI;
        let local_s = (43_200.0 * lon / PI + t.tow_s()).rem_euclid(86_400.0);
        let poly = |c: &[f64; 4]| c[0] + phi_m_sc * (c[1] + phi_m_sc * (c[2] + phi_m_sc * c[3]));
        let amp_s = poly(&p.alpha).max(0.0);
        let per_s = poly(&p.beta).max(72_000.0);
        let x = TAU * (local_s - PEAK_LOCAL_TIME_S) / per_s;
        let day = if x.abs() < PI / 2.0 {
            amp_s * x.cos()
        } else {
            0.0
        };
        (NIGHT_DELAY_S + day) * SPEED_OF_LIGHT_M_S
    }

    /// Slant L1 ionospheric group delay, m (the carrier is advanced by the same amount).
    pub fn iono_m(&self, rx: &Lla, azimuth_rad: f64, elevation_rad: f64, t: GpsTime) -> f64 {
        let Some(p) = &self.iono else {
            return 0.0;
        };
        let (lat, lon, slant) = Self::pierce_point(rx, azimuth_rad, elevation_rad);
        let u = [lat.cos() * lon.cos(), lat.cos() * lon.sin(), lat.sin()];
        let ts = t.week() as f64 * 604_800.0 + t.tow_s();
        let scale = (1.0 + self.iono_scale_rms * self.iono_field.at(u, ts)).max(0.05);
        slant * Self::vertical_shape_m(p, lat, lon, t) * scale
    }

    /// Zenith (hydrostatic, wet plus the variation) delays, m, at `rx` and GPS time `t`.
    pub fn tropo_zenith_m(&self, rx: &Lla, t: GpsTime) -> (f64, f64) {
        let h = rx.height_m.clamp(-100.0, 9000.0);
        // Berg (1948) standard atmosphere.
        let pressure_hpa = 1013.25 * (1.0 - 2.26e-5 * h).powf(5.225);
        let temp_k = 288.15 - 6.5e-3 * h;
        // Magnus vapour pressure over water.
        let tc = temp_k - 273.15;
        let e_hpa = self.tropo_humidity * 6.112 * (17.62 * tc / (243.12 + tc)).exp();
        let zhd = 0.002_276_8 * pressure_hpa
            / (1.0 - 0.002_66 * (2.0 * rx.lat_rad).cos() - 0.000_28 * h * 1e-3);
        let ts = t.week() as f64 * 604_800.0 + t.tow_s();
        // The variation stands for the whole model residual (pressure and humidity), so the
        // wet part may go below zero; the total slant delay is kept non-negative.
        let zwd = 0.002_277 * (1255.0 / temp_k + 0.05) * e_hpa
            + self.tropo_zenith_rms_m * self.tropo_process.at(ts);
        (zhd, zwd)
    }

    /// Slant tropospheric delay, m.
    pub fn tropo_m(&self, rx: &Lla, elevation_rad: f64, t: GpsTime) -> f64 {
        if !self.tropo {
            return 0.0;
        }
        let (zhd, zwd) = self.tropo_zenith_m(rx, t);
        (zhd * niell_hydrostatic(elevation_rad) + zwd * niell_wet(elevation_rad)).max(0.0)
    }
}

/// Herring's continued fraction normalised to 1 at the zenith.
fn continued_fraction(elevation_rad: f64, a: f64, b: f64, c: f64) -> f64 {
    let s = elevation_rad.max(0.02).sin();
    (1.0 + a / (1.0 + b / (1.0 + c))) / (s + a / (s + b / (s + c)))
}

/// Niell (1996) hydrostatic mapping with the 45-degree-latitude average coefficients.
pub fn niell_hydrostatic(elevation_rad: f64) -> f64 {
    continued_fraction(elevation_rad, 1.2465397e-3, 2.9288445e-3, 62.837393e-3)
}

/// Niell (1996) wet mapping with the 45-degree-latitude coefficients.
pub fn niell_wet(elevation_rad: f64) -> f64 {
    continued_fraction(elevation_rad, 5.8266837e-4, 1.4572752e-3, 4.3908931e-2)
}

/// Triangle autocorrelation of an unfiltered C/A code (1 - |tau|, 0 beyond one chip).
fn triangle(tau_chips: f64) -> f64 {
    (1.0 - tau_chips.abs()).max(0.0)
}

/// The tracking error (chips, positive = late) of a coherent early-minus-late DLL with
/// early-late spacing `spacing_chips` on an unfiltered code, for one reflected ray of
/// relative amplitude `amplitude`, delay `delay_chips` and relative carrier phase `phase_rad`
/// (the discriminator `Re{(E - L) P*}`, its zero found by bisection within +-0.5 chip).
pub fn multipath_code_error_chips(
    amplitude: f64,
    delay_chips: f64,
    phase_rad: f64,
    spacing_chips: f64,
) -> f64 {
    let h = spacing_chips / 2.0;
    let c = amplitude * phase_rad.cos();
    let s = amplitude * phase_rad.sin();
    // Composite correlation at offset x: R(x) + a e^{j theta} R(x - delay).
    let corr = |x: f64| {
        (
            triangle(x) + c * triangle(x - delay_chips),
            s * triangle(x - delay_chips),
        )
    };
    let disc = |tau: f64| {
        let e = corr(tau - h);
        let l = corr(tau + h);
        let p = corr(tau);
        (e.0 - l.0) * p.0 + (e.1 - l.1) * p.1
    };
    // The replica at tau correlates as R(tau - ...): disc > 0 means the replica is early.
    let (mut lo, mut hi) = (-0.5, 0.5);
    let (mut f_lo, _) = (disc(lo), ());
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        let f = disc(mid);
        if (f > 0.0) == (f_lo > 0.0) {
            lo = mid;
            f_lo = f;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn envelope_matches_the_closed_forms() {
        // Early-late spacing d = 0.4 (h = 0.2). Short delay (the reflected ray's early and
        // late correlators straddle its peak, tau > delay - h): error = a delay / (1 + a).
        let a = 0.5;
        let e = multipath_code_error_chips(a, 0.1, 0.0, 0.4);
        assert!((e - a * 0.1 / (1.0 + a)).abs() < 1e-9, "{e}");
        let e = multipath_code_error_chips(a, 0.25, 0.0, 0.4);
        assert!((e - a * 0.25 / (1.0 + a)).abs() < 1e-9, "{e}");
        // Longer delay (both on the reflected ray's rising slope): error = +-a h.
        let e = multipath_code_error_chips(a, 0.5, 0.0, 0.4);
        assert!((e - a * 0.2).abs() < 1e-9, "{e}");
        let e = multipath_code_error_chips(a, 0.5, PI, 0.4);
        assert!((e + a * 0.2).abs() < 1e-9, "{e}");
        // Beyond 1 + h the reflection no longer reaches the correlators.
        let e = multipath_code_error_chips(a, 1.3, 0.0, 0.4);
        assert!(e.abs() < 1e-9, "{e}");
    }

    #[test]
    fn processes_have_unit_rms() {
        let mut sum2 = 0.0;
        let mut n = 0.0;
        for k in 0..400u64 {
            let p = SlowProcess::new(splitmix(k), ORBIT_PERIODS_S);
            for j in 0..10 {
                let v = p.at(j as f64 * 5000.0);
                sum2 += v * v;
                n += 1.0;
            }
        }
        let rms = (sum2 / n).sqrt();
        assert!((rms - 1.0).abs() < 0.05, "{rms}");
    }

    #[test]
    fn presets_resolve_and_overrides_apply() {
        let ideal = ErrorsConfig::default().resolve().unwrap();
        assert!(ideal.is_ideal());
        let modern = ErrorsConfig {
            preset: ErrorPreset::Modern,
            ..Default::default()
        }
        .resolve()
        .unwrap();
        assert!(!modern.is_ideal());
        assert!(
            (modern.sisre_m() - 0.555).abs() < 0.01,
            "{}",
            modern.sisre_m()
        );
        let bad = ErrorsConfig {
            clock_rms_m: Some(-1.0),
            ..Default::default()
        }
        .resolve()
        .unwrap_err();
        assert_eq!(bad.0, "errors.clock_rms_m");
    }
}
