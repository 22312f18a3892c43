//! Strapdown inertial navigation in the ECEF frame, and the WGS-84 normal gravity model.
//!
//! Inputs: an initial [`NavState`] (position, velocity, body->ECEF attitude) and a stream of
//! [`ImuSample`] increments (delta-velocity and delta-angle over each interval, body axes).
//! Outputs: the propagated [`NavState`] after every sample.
//! Units: s, m, m/s, rad; gravity in m/s^2.
//!
//! # Mechanisation (Groves 2nd ed. sec. 5.2 and 5.5; Savage 1998)
//! Per interval of length `T` with increments `dtheta_k`, `dv_k`:
//! - attitude: coning-compensated rotation vector `alpha = dtheta_k + (1/12) dtheta_{k-1} x
//!   dtheta_k` (two-sample algorithm), `C_b^e(k) = C_z(-w_ie T) C_b^e(k-1) exp(alpha)`;
//! - specific-force velocity increment in body axes at the interval start, with rotation and
//!   two-sample sculling compensation `dv_k + 1/2 dtheta_k x dv_k + 1/12 (dtheta_{k-1} x dv_k +
//!   dv_{k-1} x dtheta_k)` plus the second-order rotation term `1/6 dtheta_k x (dtheta_k x
//!   dv_k)` (exact for constant rates; it removes an error that grows with the square of the
//!   interval in sustained high-g turns), resolved in ECEF with the attitude at the interval
//!   start and a first-order correction for the Earth's rotation across the interval;
//! - velocity: `v(k) = v(k-1) + dv_sf + T (g(r(k-1)) + g(r(k)))/2 - 2 w_ie x (r(k) - r(k-1))`
//!   (the Coriolis integral is exact given the position increment);
//! - position: `r(k) = r(k-1) + T v(k-1) + T (5 dv_sf(k) + dv_sf(k-1))/12 + T^2/2 (g - 2 w_ie
//!   x v)` (the specific-force double integral for linearly varying acceleration), iterated
//!   twice with the velocity update.
//!
//! Gravity is the WGS-84 normal gravity: Somigliana's formula on the ellipsoid with the
//! second-order height correction and the north component above the ellipsoid (Groves eqs.
//! 2.134 and 2.139), resolved from the local NED frame into ECEF. It includes the centrifugal
//! acceleration, so the specific force is `f = a_e + 2 w_ie x v_e - g`.
//!
//! Checked against an outside reference (`tests/ins_reference.rs`, gnss-ins-sim's 120 s car
//! run): from the true initial state the error-free IMU ends 0.010 m from the truth, all of it
//! the reference's own position/velocity inconsistency (0.5 mm from the integral of its
//! velocity), velocity within 1e-5 m/s, attitude within 1e-8 deg.
//!
//! References: Groves, *Principles of GNSS, Inertial, and Multisensor Integrated Navigation
//! Systems*, 2nd ed., sections 2.4.7 (gravity), 5.2 (ECEF mechanisation), 5.5 (precise
//! integration); P. G. Savage, "Strapdown inertial navigation integration algorithm design",
//! J. Guidance, Control, and Dynamics 21(1) and 21(2), 1998; NIMA TR8350.2 (WGS-84 constants).

use crate::frames::{
    Body, Ecef, Position, Rotation, Vector, OMEGA_EARTH_RAD_S, WGS84_A_M, WGS84_F,
};
use crate::inertial::imu::ImuSample;
use nalgebra::{UnitQuaternion, Vector3};

/// WGS-84 equatorial normal gravity, m/s^2 (NIMA TR8350.2 Table 3.4).
pub const WGS84_GAMMA_E_M_S2: f64 = 9.780_325_335_9;
/// Somigliana's constant k = (b gamma_p)/(a gamma_e) - 1 (NIMA TR8350.2 Table 3.4).
pub const WGS84_SOMIGLIANA_K: f64 = 0.001_931_852_652_41;
/// WGS-84 first eccentricity squared (NIMA TR8350.2 Table 3.3).
pub const WGS84_E2_GRAVITY: f64 = 6.694_379_990_14e-3;
/// WGS-84 gravitational constant (with the atmosphere), m^3/s^2 (NIMA TR8350.2 Table 3.1).
pub const WGS84_GM_M3_S2: f64 = 3.986_004_418e14;

/// WGS-84 normal gravity (gravitation plus centrifugal) at `position`, ECEF axes, m/s^2.
pub fn normal_gravity_ecef(position: &Position<Ecef>) -> Vector3<f64> {
    let lla = position.to_lla();
    let sl = lla.lat_rad.sin();
    let s2 = sl * sl;
    let g0 =
        WGS84_GAMMA_E_M_S2 * (1.0 + WGS84_SOMIGLIANA_K * s2) / (1.0 - WGS84_E2_GRAVITY * s2).sqrt();
    let a = WGS84_A_M;
    let b = a * (1.0 - WGS84_F);
    let m = OMEGA_EARTH_RAD_S * OMEGA_EARTH_RAD_S * a * a * b / WGS84_GM_M3_S2;
    let h = lla.height_m;
    let down = g0 * (1.0 - 2.0 / a * (1.0 + WGS84_F + m) * h + 3.0 * h * h / (a * a));
    let north = -8.08e-9 * h * (2.0 * lla.lat_rad).sin();
    lla.ned_to_ecef_matrix() * Vector3::new(north, 0.0, down)
}

/// Navigation state: position, velocity w.r.t. the Earth and attitude, all ECEF.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavState {
    /// Time, s from scenario start.
    pub t_s: f64,
    pub position: Position<Ecef>,
    pub velocity_m_s: Vector<Ecef>,
    /// Rotation body -> ECEF (`C_b^e`: `v_e = attitude * v_b`), body axes x fwd, y right, z
    /// down.
    pub attitude: Rotation<Body, Ecef>,
}

/// Increments of the previous interval, for the two-sample corrections.
#[derive(Debug, Clone, Copy)]
struct Previous {
    dtheta: Vector3<f64>,
    dv_body: Vector3<f64>,
    dv_sf_e: Vector3<f64>,
}

/// Strapdown INS integrating IMU increments in the ECEF frame.
#[derive(Debug, Clone)]
pub struct Strapdown {
    state: NavState,
    prev: Option<Previous>,
}

impl Strapdown {
    /// Start from `initial`.
    pub fn new(initial: NavState) -> Strapdown {
        Strapdown {
            state: initial,
            prev: None,
        }
    }

    /// The current navigation state.
    pub fn state(&self) -> &NavState {
        &self.state
    }

    /// Replace the state (e.g. after a filter correction), keeping the sample history.
    pub fn set_state(&mut self, state: NavState) {
        self.state = state;
    }

    /// Integrate one IMU sample covering `(s.t_s - s.dt_s, s.t_s]`.
    pub fn update(&mut self, s: &ImuSample) {
        let dt = s.dt_s;
        let dtheta = Vector3::from(s.delta_angle_rad);
        let dv = Vector3::from(s.delta_velocity_m_s);
        let (pth, pdv) = match self.prev {
            Some(p) => (p.dtheta, p.dv_body),
            // First sample: assume constant rates (no coning or sculling).
            None => (dtheta, dv),
        };
        let omega = Vector3::new(0.0, 0.0, OMEGA_EARTH_RAD_S);
        let q0 = *self.state.attitude.quaternion();

        // Specific-force increment in body axes at the interval start, then ECEF.
        let dv_b = dv
            + 0.5 * dtheta.cross(&dv)
            + (pth.cross(&dv) + pdv.cross(&dtheta)) / 12.0
            + dtheta.cross(&dtheta.cross(&dv)) / 6.0;
        let dv_e0 = q0 * dv_b;
        let dv_sf_e = dv_e0 - 0.5 * dt * omega.cross(&(q0 * dv));
        let prev_sf = self.prev.map(|p| p.dv_sf_e).unwrap_or(dv_sf_e);

        // Attitude.
        let alpha = dtheta + pth.cross(&dtheta) / 12.0;
        let earth = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -OMEGA_EARTH_RAD_S * dt);
        let mut q1 = earth * q0 * UnitQuaternion::from_scaled_axis(alpha);
        q1.renormalize();

        // Velocity and position, iterated on the end-point gravity and Coriolis terms.
        let r0 = self.state.position.xyz_m;
        let v0 = self.state.velocity_m_s.xyz;
        let g0 = normal_gravity_ecef(&self.state.position);
        let sf_double = dt * (5.0 * dv_sf_e + prev_sf) / 12.0;
        let mut g1 = g0;
        let mut v1 = v0 + dv_sf_e + dt * (g0 - 2.0 * omega.cross(&v0));
        let mut r1 = r0;
        for _ in 0..2 {
            let v_mid = 0.5 * (v0 + v1);
            let a_mid = 0.5 * (g0 + g1) - 2.0 * omega.cross(&v_mid);
            // The non-specific-force acceleration contributes a_mid T^2/2 to the position.
            r1 = r0 + dt * v0 + sf_double + 0.5 * dt * dt * a_mid;
            g1 = normal_gravity_ecef(&Position::from_vec(r1));
            v1 = v0 + dv_sf_e + 0.5 * dt * (g0 + g1) - 2.0 * omega.cross(&(r1 - r0));
        }

        self.state = NavState {
            t_s: s.t_s,
            position: Position::from_vec(r1),
            velocity_m_s: Vector::from_vec(v1),
            attitude: Rotation::from_quaternion(q1),
        };
        self.prev = Some(Previous {
            dtheta,
            dv_body: dv,
            dv_sf_e,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::Lla;

    #[test]
    fn normal_gravity_values() {
        // Equator and pole on the ellipsoid: gamma_e and gamma_p (NIMA TR8350.2 Table 3.4).
        let eq = normal_gravity_ecef(&Lla::from_deg(0.0, 0.0, 0.0).to_ecef());
        assert!((eq.norm() - 9.780_325_335_9).abs() < 1e-9);
        assert!(eq.x < 0.0 && eq.y.abs() < 1e-12);
        let pole = normal_gravity_ecef(&Lla::from_deg(90.0, 0.0, 0.0).to_ecef());
        assert!(
            (pole.norm() - 9.832_184_937_8).abs() < 1e-6,
            "{}",
            pole.norm()
        );
        // Free-air gradient about 3.086e-6 s^-2.
        let p = Lla::from_deg(45.0, 10.0, 0.0);
        let up = Lla::from_deg(45.0, 10.0, 1000.0);
        let dg =
            normal_gravity_ecef(&p.to_ecef()).norm() - normal_gravity_ecef(&up.to_ecef()).norm();
        assert!((dg - 3.086e-3).abs() < 2e-5, "{dg}");
    }

    /// A stationary IMU measuring exactly -g and the Earth rate stays put.
    #[test]
    fn stationary_ins_stays_still() {
        let lla = Lla::from_deg(51.0, -1.0, 100.0);
        let p = lla.to_ecef();
        let q: Rotation<Body, Ecef> = lla.ned_to_ecef() * Rotation::identity();
        let g_b = q.inverse().quaternion() * normal_gravity_ecef(&p);
        let w_b = q.inverse().quaternion() * Vector3::new(0.0, 0.0, OMEGA_EARTH_RAD_S);
        let dt = 0.01;
        let mut ins = Strapdown::new(NavState {
            t_s: 0.0,
            position: p,
            velocity_m_s: Vector::zero(),
            attitude: q,
        });
        for k in 1..=6000 {
            ins.update(&ImuSample {
                t_s: k as f64 * dt,
                dt_s: dt,
                delta_velocity_m_s: (-g_b * dt).into(),
                delta_angle_rad: (w_b * dt).into(),
            });
        }
        let err = ins.state().position.distance_m(&p);
        assert!(err < 1e-3, "{err}");
        assert!(ins.state().velocity_m_s.norm() < 1e-4);
        assert!(ins.state().attitude.angle_to(&q) < 1e-9);
    }
}
