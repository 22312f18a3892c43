//! Inertial measurement samples, sensor error models with grade presets, and IMU CSV files.
//!
//! Inputs: ideal IMU samples (from [`crate::sim::imu`] or a file), an [`ImuErrorConfig`] (or
//! an [`ImuGrade`] preset) and a seed.
//! Outputs: corrupted samples ([`ImuErrorModel::corrupt`]); CSV files with a header row and
//! units in the column names ([`write_csv`], [`read_csv`]: seconds from an unstated start, kept
//! for existing callers; files with a stated clock, axes and kind are `inertial::imu_file`).
//!
//! # Samples
//! An [`ImuSample`] holds *increments* over the interval `(t_s - dt_s, t_s]`: the integral of
//! the body-frame specific force (delta-velocity, m/s) and of the body-frame angular rate with
//! respect to inertial space (delta-angle, rad), body axes x forward, y right, z down. Integral
//! samples are what strapdown algorithms with coning and sculling corrections consume, and they
//! lose nothing between samples. Mean rates over the interval are
//! [`ImuSample::specific_force_m_s2`] and [`ImuSample::angular_rate_rad_s`].
//!
//! # Error model (Groves 2nd ed. eqs. 4.16-4.17, per sensor triad)
//! `measured = (I + M) * true + b * dt + noise`, with
//! - `M`: scale-factor errors on the diagonal (ppm) and misalignment / cross-coupling off the
//!   diagonal (mrad), each drawn once from N(0, sigma^2);
//! - `b = b_turn_on + b_gm(t)`: a turn-on bias drawn once per run from N(0, sigma^2), plus an
//!   in-run bias instability modelled as a first-order Gauss-Markov process whose steady-state
//!   standard deviation is the quoted bias instability and whose correlation time is given;
//! - white noise: angle random walk (ARW) and velocity random walk (VRW), so an increment over
//!   `dt` carries noise of standard deviation `ARW * sqrt(dt)` (`VRW * sqrt(dt)`).
//!
//! Units: SI inside; the configuration uses the datasheet units named in each field.
//! References: Groves, *Principles of GNSS, Inertial, and Multisensor Integrated Navigation
//! Systems*, 2nd ed., sec. 4.4 (error characteristics), Tables 4.1-4.2 (biases by grade);
//! El-Sheimy & Youssef, "Inertial sensors technologies for navigation applications: state of the
//! art and future trends", Satellite Navigation 1:2 (2020), Table 1 (grade classification);
//! IEEE Std 952-1997 (ARW, bias instability definitions); the datasheets named at each preset.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};

/// Standard gravity for converting micro-g, m/s^2.
const G0_M_S2: f64 = 9.806_65;
/// Seconds per hour.
const S_PER_H: f64 = 3600.0;

/// One IMU output: increments over `(t_s - dt_s, t_s]`, body axes (x fwd, y right, z down).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ImuSample {
    /// End of the integration interval, s from scenario start.
    pub t_s: f64,
    /// Interval length, s.
    pub dt_s: f64,
    /// Integral of the specific force over the interval, m/s.
    pub delta_velocity_m_s: [f64; 3],
    /// Integral of the angular rate w.r.t. inertial space over the interval, rad.
    pub delta_angle_rad: [f64; 3],
}

impl ImuSample {
    /// Mean specific force over the interval, m/s^2.
    pub fn specific_force_m_s2(&self) -> [f64; 3] {
        self.delta_velocity_m_s.map(|x| x / self.dt_s)
    }
    /// Mean angular rate over the interval, rad/s.
    pub fn angular_rate_rad_s(&self) -> [f64; 3] {
        self.delta_angle_rad.map(|x| x / self.dt_s)
    }
}

/// Sensor error parameters, one set for all three axes of each triad (1-sigma values).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuErrorConfig {
    /// Gyro angle random walk, deg/sqrt(h).
    pub gyro_arw_deg_rt_h: f64,
    /// Gyro in-run bias instability (Gauss-Markov steady-state sigma), deg/h.
    pub gyro_bias_instability_deg_h: f64,
    /// Gyro bias Gauss-Markov correlation time, s.
    pub gyro_bias_corr_time_s: f64,
    /// Gyro turn-on bias sigma, deg/h.
    pub gyro_turn_on_bias_deg_h: f64,
    /// Gyro scale-factor error sigma, ppm.
    pub gyro_scale_factor_ppm: f64,
    /// Gyro misalignment / cross-coupling sigma, mrad.
    pub gyro_misalignment_mrad: f64,
    /// Accelerometer velocity random walk, m/s/sqrt(h).
    pub accel_vrw_m_s_rt_h: f64,
    /// Accelerometer in-run bias instability (Gauss-Markov steady-state sigma), micro-g.
    pub accel_bias_instability_ug: f64,
    /// Accelerometer bias Gauss-Markov correlation time, s.
    pub accel_bias_corr_time_s: f64,
    /// Accelerometer turn-on bias sigma, micro-g.
    pub accel_turn_on_bias_ug: f64,
    /// Accelerometer scale-factor error sigma, ppm.
    pub accel_scale_factor_ppm: f64,
    /// Accelerometer misalignment / cross-coupling sigma, mrad.
    pub accel_misalignment_mrad: f64,
}

/// IMU grade presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ImuGrade {
    /// No errors at all.
    Ideal,
    /// Consumer MEMS (smartphone class).
    Consumer,
    /// Automotive / industrial MEMS.
    Automotive,
    /// Tactical grade (ring-laser or fibre-optic gyros, quartz / high-end MEMS accelerometers).
    Tactical,
    /// Navigation grade (aviation RLG INS).
    Navigation,
}

impl ImuGrade {
    /// The preset's error parameters.
    pub fn errors(self) -> ImuErrorConfig {
        match self {
            ImuGrade::Ideal => ImuErrorConfig {
                gyro_arw_deg_rt_h: 0.0,
                gyro_bias_instability_deg_h: 0.0,
                gyro_bias_corr_time_s: 100.0,
                gyro_turn_on_bias_deg_h: 0.0,
                gyro_scale_factor_ppm: 0.0,
                gyro_misalignment_mrad: 0.0,
                accel_vrw_m_s_rt_h: 0.0,
                accel_bias_instability_ug: 0.0,
                accel_bias_corr_time_s: 100.0,
                accel_turn_on_bias_ug: 0.0,
                accel_scale_factor_ppm: 0.0,
                accel_misalignment_mrad: 0.0,
            },
            // Consumer MEMS, after a TDK InvenSense ICM-20948 class datasheet: gyro rate noise
            // 0.015 deg/s/sqrt(Hz) (= 0.9 deg/sqrt(h)), accelerometer noise 230 ug/sqrt(Hz)
            // (= 0.135 m/s/sqrt(h)), cross-axis sensitivity +-2 % (~20 mrad, 10 mrad sigma),
            // sensitivity tolerance ~1 %. Turn-on biases (1 deg/s, 25 mg) and bias instability
            // (20 deg/h, 100 ug) follow the consumer rows of Groves Tables 4.1-4.2 and
            // El-Sheimy & Youssef 2020 Table 1 (drift ~0.1 deg/s, bias > 1 mg).
            ImuGrade::Consumer => ImuErrorConfig {
                gyro_arw_deg_rt_h: 0.9,
                gyro_bias_instability_deg_h: 20.0,
                gyro_bias_corr_time_s: 100.0,
                gyro_turn_on_bias_deg_h: 3600.0,
                gyro_scale_factor_ppm: 10_000.0,
                gyro_misalignment_mrad: 10.0,
                accel_vrw_m_s_rt_h: 0.135,
                accel_bias_instability_ug: 100.0,
                accel_bias_corr_time_s: 100.0,
                accel_turn_on_bias_ug: 25_000.0,
                accel_scale_factor_ppm: 10_000.0,
                accel_misalignment_mrad: 10.0,
            },
            // Automotive / industrial MEMS, after an Xsens MTi-1 class datasheet: gyro noise
            // 0.007 deg/s/sqrt(Hz) (= 0.42 deg/sqrt(h)), gyro bias instability 10 deg/h,
            // accelerometer noise 120 ug/sqrt(Hz) (= 0.071 m/s/sqrt(h)), accelerometer bias
            // instability 30 ug; turn-on biases 0.2 deg/s and 5 mg, scale factor 0.5 %,
            // misalignment 2 mrad (typical factory-calibrated MEMS; Groves Tables 4.1-4.2
            // "automotive": accelerometer bias > 10 mg uncalibrated, gyro 10-1000 deg/h).
            ImuGrade::Automotive => ImuErrorConfig {
                gyro_arw_deg_rt_h: 0.42,
                gyro_bias_instability_deg_h: 10.0,
                gyro_bias_corr_time_s: 300.0,
                gyro_turn_on_bias_deg_h: 720.0,
                gyro_scale_factor_ppm: 5_000.0,
                gyro_misalignment_mrad: 2.0,
                accel_vrw_m_s_rt_h: 0.071,
                accel_bias_instability_ug: 30.0,
                accel_bias_corr_time_s: 300.0,
                accel_turn_on_bias_ug: 5_000.0,
                accel_scale_factor_ppm: 5_000.0,
                accel_misalignment_mrad: 2.0,
            },
            // Tactical grade, after a Honeywell HG1700 (RLG) class datasheet: gyro bias 1 deg/h,
            // ARW 0.125 deg/sqrt(h), gyro scale factor 150 ppm; accelerometer bias 1 mg, VRW
            // ~0.03 m/s/sqrt(h), scale factor 300 ppm; misalignment 0.5 mrad. Groves Tables
            // 4.1-4.2 and El-Sheimy & Youssef Table 1: tactical gyro 1-10 deg/h, accelerometer
            // 1-5 mg; in-run instability taken as about a third of the turn-on bias.
            ImuGrade::Tactical => ImuErrorConfig {
                gyro_arw_deg_rt_h: 0.125,
                gyro_bias_instability_deg_h: 0.35,
                gyro_bias_corr_time_s: 1000.0,
                gyro_turn_on_bias_deg_h: 1.0,
                gyro_scale_factor_ppm: 150.0,
                gyro_misalignment_mrad: 0.5,
                accel_vrw_m_s_rt_h: 0.03,
                accel_bias_instability_ug: 50.0,
                accel_bias_corr_time_s: 1000.0,
                accel_turn_on_bias_ug: 1000.0,
                accel_scale_factor_ppm: 300.0,
                accel_misalignment_mrad: 0.5,
            },
            // Navigation grade, after a Honeywell HG9900 class datasheet: gyro bias 0.003 deg/h,
            // ARW 0.002 deg/sqrt(h), scale factor 5 ppm; accelerometer bias 25 ug, VRW
            // ~0.002 m/s/sqrt(h), scale factor 100 ppm; misalignment 0.05 mrad. Groves Tables
            // 4.1-4.2 ("aviation": gyro 0.01 deg/h, accelerometer 30-100 ug) and El-Sheimy &
            // Youssef Table 1 (navigation: < 0.01 deg/h, < 100 ug).
            ImuGrade::Navigation => ImuErrorConfig {
                gyro_arw_deg_rt_h: 0.002,
                gyro_bias_instability_deg_h: 0.003,
                gyro_bias_corr_time_s: 3600.0,
                gyro_turn_on_bias_deg_h: 0.003,
                gyro_scale_factor_ppm: 5.0,
                gyro_misalignment_mrad: 0.05,
                accel_vrw_m_s_rt_h: 0.002,
                accel_bias_instability_ug: 10.0,
                accel_bias_corr_time_s: 3600.0,
                accel_turn_on_bias_ug: 25.0,
                accel_scale_factor_ppm: 100.0,
                accel_misalignment_mrad: 0.05,
            },
        }
    }
}

/// Why an IMU model or file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ImuError {
    /// An error-model field is out of range.
    #[error("IMU error model field `{field}`: {reason}")]
    InvalidField { field: &'static str, reason: String },
    /// The file could not be opened, read or written.
    #[error("IMU file {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A line of an IMU CSV file is malformed.
    #[error("IMU file {path}, line {line}: {reason}")]
    Csv {
        path: PathBuf,
        line: usize,
        reason: String,
    },
    /// A field of an IMU file (see `inertial::imu_file`) is malformed: the column or header
    /// key is named.
    #[error("IMU file {path}, line {line}, `{field}`: {reason}")]
    Field {
        path: PathBuf,
        line: usize,
        field: String,
        reason: String,
    },
}

impl ImuErrorConfig {
    /// Check every field is finite and non-negative and the correlation times positive.
    pub fn validate(&self) -> Result<(), ImuError> {
        let fields: [(&'static str, f64); 12] = [
            ("gyro_arw_deg_rt_h", self.gyro_arw_deg_rt_h),
            (
                "gyro_bias_instability_deg_h",
                self.gyro_bias_instability_deg_h,
            ),
            ("gyro_bias_corr_time_s", self.gyro_bias_corr_time_s),
            ("gyro_turn_on_bias_deg_h", self.gyro_turn_on_bias_deg_h),
            ("gyro_scale_factor_ppm", self.gyro_scale_factor_ppm),
            ("gyro_misalignment_mrad", self.gyro_misalignment_mrad),
            ("accel_vrw_m_s_rt_h", self.accel_vrw_m_s_rt_h),
            ("accel_bias_instability_ug", self.accel_bias_instability_ug),
            ("accel_bias_corr_time_s", self.accel_bias_corr_time_s),
            ("accel_turn_on_bias_ug", self.accel_turn_on_bias_ug),
            ("accel_scale_factor_ppm", self.accel_scale_factor_ppm),
            ("accel_misalignment_mrad", self.accel_misalignment_mrad),
        ];
        for (field, x) in fields {
            if !(x.is_finite() && x >= 0.0) {
                return Err(ImuError::InvalidField {
                    field,
                    reason: format!("expected a finite value >= 0, got {x}"),
                });
            }
        }
        for (field, x) in [
            ("gyro_bias_corr_time_s", self.gyro_bias_corr_time_s),
            ("accel_bias_corr_time_s", self.accel_bias_corr_time_s),
        ] {
            if x <= 0.0 {
                return Err(ImuError::InvalidField {
                    field,
                    reason: "expected a correlation time > 0".into(),
                });
            }
        }
        Ok(())
    }
}

/// Error state of one sensor triad, in SI.
#[derive(Debug, Clone)]
struct Triad {
    /// `I + M` (scale factor and misalignment).
    gain: nalgebra::Matrix3<f64>,
    turn_on: [f64; 3],
    gm: [f64; 3],
    gm_sigma: f64,
    gm_tau_s: f64,
    /// White-noise density, unit/sqrt(s) of the increment.
    white: f64,
}

impl Triad {
    fn new(
        rng: &mut ChaCha8Rng,
        sf_ppm: f64,
        mis_mrad: f64,
        turn_on: f64,
        gm_sigma: f64,
        gm_tau_s: f64,
        white: f64,
    ) -> Triad {
        let mut n = || -> f64 { StandardNormal.sample(&mut *rng) };
        let mut gain = nalgebra::Matrix3::identity();
        for r in 0..3 {
            for c in 0..3 {
                gain[(r, c)] += if r == c {
                    sf_ppm * 1e-6 * n()
                } else {
                    mis_mrad * 1e-3 * n()
                };
            }
        }
        let turn_on = [turn_on * n(), turn_on * n(), turn_on * n()];
        let gm = [gm_sigma * n(), gm_sigma * n(), gm_sigma * n()];
        Triad {
            gain,
            turn_on,
            gm,
            gm_sigma,
            gm_tau_s,
            white,
        }
    }

    /// Corrupt the increment `x` over `dt_s`; the GM bias is stepped across the interval and
    /// integrated by the trapezoid.
    fn apply(&mut self, rng: &mut ChaCha8Rng, x: [f64; 3], dt_s: f64) -> [f64; 3] {
        let v = self.gain * nalgebra::Vector3::from(x);
        let phi = (-dt_s / self.gm_tau_s).exp();
        let q = self.gm_sigma * (1.0 - phi * phi).max(0.0).sqrt();
        let sw = self.white * dt_s.sqrt();
        let mut out = [0.0; 3];
        for (i, o) in out.iter_mut().enumerate() {
            let before = self.gm[i];
            let w_gm: f64 = StandardNormal.sample(&mut *rng);
            let w: f64 = StandardNormal.sample(&mut *rng);
            self.gm[i] = phi * before + q * w_gm;
            let bias = self.turn_on[i] + 0.5 * (before + self.gm[i]);
            *o = v[i] + bias * dt_s + sw * w;
        }
        out
    }
}

/// A seeded, deterministic realisation of the sensor errors of one IMU.
#[derive(Debug, Clone)]
pub struct ImuErrorModel {
    rng: ChaCha8Rng,
    gyro: Triad,
    accel: Triad,
}

impl ImuErrorModel {
    /// Draw the constant errors (turn-on biases, scale factors, misalignments) and the initial
    /// Gauss-Markov biases from `seed`.
    pub fn new(cfg: &ImuErrorConfig, seed: u64) -> Result<ImuErrorModel, ImuError> {
        cfg.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let deg_h = std::f64::consts::PI / 180.0 / S_PER_H;
        let ug = 1e-6 * G0_M_S2;
        let gyro = Triad::new(
            &mut rng,
            cfg.gyro_scale_factor_ppm,
            cfg.gyro_misalignment_mrad,
            cfg.gyro_turn_on_bias_deg_h * deg_h,
            cfg.gyro_bias_instability_deg_h * deg_h,
            cfg.gyro_bias_corr_time_s,
            cfg.gyro_arw_deg_rt_h.to_radians() / S_PER_H.sqrt(),
        );
        let accel = Triad::new(
            &mut rng,
            cfg.accel_scale_factor_ppm,
            cfg.accel_misalignment_mrad,
            cfg.accel_turn_on_bias_ug * ug,
            cfg.accel_bias_instability_ug * ug,
            cfg.accel_bias_corr_time_s,
            cfg.accel_vrw_m_s_rt_h / S_PER_H.sqrt(),
        );
        Ok(ImuErrorModel { rng, gyro, accel })
    }

    /// The next measured sample for the ideal increments `ideal` (call in time order).
    pub fn corrupt(&mut self, ideal: &ImuSample) -> ImuSample {
        let dt = ideal.dt_s;
        ImuSample {
            t_s: ideal.t_s,
            dt_s: dt,
            delta_velocity_m_s: self
                .accel
                .apply(&mut self.rng, ideal.delta_velocity_m_s, dt),
            delta_angle_rad: self.gyro.apply(&mut self.rng, ideal.delta_angle_rad, dt),
        }
    }

    /// Current total gyro bias (turn-on + in-run), rad/s, per body axis.
    pub fn gyro_bias_rad_s(&self) -> [f64; 3] {
        std::array::from_fn(|i| self.gyro.turn_on[i] + self.gyro.gm[i])
    }

    /// Current total accelerometer bias (turn-on + in-run), m/s^2, per body axis.
    pub fn accel_bias_m_s2(&self) -> [f64; 3] {
        std::array::from_fn(|i| self.accel.turn_on[i] + self.accel.gm[i])
    }
}

/// Header of the IMU CSV format (units in the column names).
pub const CSV_HEADER: &str =
    "t_s,dt_s,dv_x_m_s,dv_y_m_s,dv_z_m_s,dtheta_x_rad,dtheta_y_rad,dtheta_z_rad";

/// Write `samples` as CSV (shortest round-trip decimal representation, so reading the file
/// back gives the identical numbers).
pub fn write_csv(path: &Path, samples: &[ImuSample]) -> Result<(), ImuError> {
    let io_err = |source| ImuError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::create(path).map_err(io_err)?;
    let mut w = std::io::BufWriter::new(file);
    writeln!(w, "{CSV_HEADER}").map_err(io_err)?;
    for s in samples {
        let [dvx, dvy, dvz] = s.delta_velocity_m_s;
        let [dax, day, daz] = s.delta_angle_rad;
        writeln!(
            w,
            "{},{},{dvx},{dvy},{dvz},{dax},{day},{daz}",
            s.t_s, s.dt_s
        )
        .map_err(io_err)?;
    }
    w.flush().map_err(io_err)
}

/// Read an IMU CSV file written by [`write_csv`] (the header row must match [`CSV_HEADER`]).
pub fn read_csv(path: &Path) -> Result<Vec<ImuSample>, ImuError> {
    let file = std::fs::File::open(path).map_err(|source| ImuError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let csv_err = |line: usize, reason: String| ImuError::Csv {
        path: path.to_path_buf(),
        line,
        reason,
    };
    let mut out = Vec::new();
    for (i, line) in std::io::BufReader::new(file).lines().enumerate() {
        let line = line.map_err(|source| ImuError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let n = i + 1;
        if i == 0 {
            if line.trim() != CSV_HEADER {
                return Err(csv_err(n, format!("expected the header `{CSV_HEADER}`")));
            }
            continue;
        }
        if line.trim().is_empty() {
            continue;
        }
        let mut v = [0.0f64; 8];
        let mut count = 0;
        for (k, field) in line.split(',').enumerate() {
            if k >= 8 {
                count = k + 1;
                break;
            }
            v[k] = field.trim().parse::<f64>().map_err(|e| {
                let col = CSV_HEADER.split(',').nth(k).unwrap_or("?");
                csv_err(
                    n,
                    format!("column `{col}`: `{field}` is not a number ({e})"),
                )
            })?;
            count = k + 1;
        }
        if count != 8 {
            return Err(csv_err(n, format!("expected 8 columns, got {count}")));
        }
        if !(v[1] > 0.0 && v.iter().all(|x| x.is_finite())) {
            return Err(csv_err(n, "expected finite values and dt_s > 0".into()));
        }
        out.push(ImuSample {
            t_s: v[0],
            dt_s: v[1],
            delta_velocity_m_s: [v[2], v[3], v[4]],
            delta_angle_rad: [v[5], v[6], v[7]],
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn still(t_s: f64, dt_s: f64) -> ImuSample {
        ImuSample {
            t_s,
            dt_s,
            delta_velocity_m_s: [0.0; 3],
            delta_angle_rad: [0.0; 3],
        }
    }

    #[test]
    fn ideal_grade_changes_nothing_and_seed_repeats() {
        let mut m = ImuErrorModel::new(&ImuGrade::Ideal.errors(), 3).unwrap();
        let s = ImuSample {
            t_s: 0.01,
            dt_s: 0.01,
            delta_velocity_m_s: [0.1, -0.2, -0.098],
            delta_angle_rad: [1e-3, 2e-3, -3e-3],
        };
        assert_eq!(m.corrupt(&s), s);
        let mut a = ImuErrorModel::new(&ImuGrade::Consumer.errors(), 9).unwrap();
        let mut b = ImuErrorModel::new(&ImuGrade::Consumer.errors(), 9).unwrap();
        for k in 0..10 {
            assert_eq!(
                a.corrupt(&still(k as f64, 0.01)),
                b.corrupt(&still(k as f64, 0.01))
            );
        }
    }

    /// White noise only: the sample standard deviation of the increments matches ARW sqrt(dt).
    #[test]
    fn angle_random_walk_level() {
        let mut cfg = ImuGrade::Ideal.errors();
        cfg.gyro_arw_deg_rt_h = 0.5;
        let mut m = ImuErrorModel::new(&cfg, 17).unwrap();
        let dt = 0.005;
        let n = 40_000;
        let var: f64 = (0..n)
            .map(|k| m.corrupt(&still(k as f64 * dt, dt)).delta_angle_rad[1].powi(2))
            .sum::<f64>()
            / n as f64;
        let want = 0.5f64.to_radians() / 60.0 * dt.sqrt();
        assert!(
            (var.sqrt() / want - 1.0).abs() < 0.02,
            "{} vs {want}",
            var.sqrt()
        );
    }

    /// Bias instability: the Gauss-Markov bias has the configured steady-state sigma and an
    /// autocorrelation of 1/e at one correlation time.
    #[test]
    fn gauss_markov_bias_statistics() {
        let mut cfg = ImuGrade::Ideal.errors();
        cfg.gyro_bias_instability_deg_h = 36.0;
        cfg.gyro_bias_corr_time_s = 10.0;
        let mut m = ImuErrorModel::new(&cfg, 5).unwrap();
        let dt = 0.1;
        let n = 200_000;
        let lag = 100; // one correlation time
        let b: Vec<f64> = (0..n)
            .map(|k| {
                m.corrupt(&still(k as f64 * dt, dt));
                m.gyro_bias_rad_s()[2]
            })
            .collect();
        let var = b.iter().map(|x| x * x).sum::<f64>() / n as f64;
        let sigma = 36.0f64.to_radians() / 3600.0;
        assert!(
            (var.sqrt() / sigma - 1.0).abs() < 0.08,
            "{} vs {sigma}",
            var.sqrt()
        );
        let cov = (0..n - lag).map(|k| b[k] * b[k + lag]).sum::<f64>() / (n - lag) as f64;
        assert!((cov / var - (-1.0f64).exp()).abs() < 0.06, "{}", cov / var);
    }

    /// Scale factor and misalignment: the spread over many seeds of the gain matrix entries
    /// matches the configured sigmas.
    #[test]
    fn scale_factor_and_misalignment_spread() {
        let mut cfg = ImuGrade::Ideal.errors();
        cfg.accel_scale_factor_ppm = 1000.0;
        cfg.accel_misalignment_mrad = 2.0;
        let n = 4000;
        let (mut sf2, mut mis2) = (0.0, 0.0);
        for seed in 0..n {
            let mut m = ImuErrorModel::new(&cfg, seed).unwrap();
            let out = m.corrupt(&ImuSample {
                t_s: 0.01,
                dt_s: 0.01,
                delta_velocity_m_s: [1.0, 0.0, 0.0],
                delta_angle_rad: [0.0; 3],
            });
            sf2 += (out.delta_velocity_m_s[0] - 1.0).powi(2);
            mis2 += out.delta_velocity_m_s[1].powi(2);
        }
        let sf = (sf2 / n as f64).sqrt();
        let mis = (mis2 / n as f64).sqrt();
        assert!((sf / 1e-3 - 1.0).abs() < 0.05, "{sf}");
        assert!((mis / 2e-3 - 1.0).abs() < 0.05, "{mis}");
    }

    #[test]
    fn bad_config_names_field() {
        let mut cfg = ImuGrade::Tactical.errors();
        cfg.accel_bias_corr_time_s = 0.0;
        let e = ImuErrorModel::new(&cfg, 1).unwrap_err().to_string();
        assert!(e.contains("accel_bias_corr_time_s"), "{e}");
    }
}
