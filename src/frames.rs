//! Reference frames and WGS-84 geodesy.
//!
//! Inputs/outputs: positions and vectors tagged with their frame as a type parameter
//! (`Position<Ecef> - Position<Ecef> = Vector<Ecef>`), geodetic coordinates [`Lla`] (radians
//! inside, degrees only at the edges via the `_deg` helpers), typed rotations between frames
//! ([`Rotation<From, To>`], a unit quaternion that maps `Vector<From>` to `Vector<To>`),
//! the local north-east-down and east-north-up frames, and azimuth/elevation.
//!
//! # Frames
//! - [`Ecef`]: WGS-84 Earth-centred, Earth-fixed.
//! - [`Ned`]: local north-east-down at a geodetic point (down along the ellipsoid normal).
//! - [`Enu`]: local east-north-up at a geodetic point (the same axes as `Ned`, swapped).
//! - [`Body`]: vehicle body axes FRD (x forward, y right, z down).
//!
//! The one construction of the local-level axes is [`Lla::ned_to_ecef`] (`C_n^e`); the ENU
//! rotation ([`enu_rotation`], [`Lla::enu_to_ecef`]) is derived from it by the fixed axis swap
//! [`enu_to_ned`].
//!
//! # Euler angles
//! Aerospace ZYX (roll, pitch, yaw) rotating NED into body: `C_b^n = Rz(yaw) Ry(pitch)
//! Rx(roll)` ([`Rotation::from_euler_rad`] on `Rotation<Body, Ned>`). The extraction
//! ([`Rotation::to_euler_rad`]) is unique for |pitch| < 90 deg.
//!
//! Units: metres, metres per second, radians.
//! References: NIMA TR8350.2 (WGS-84 ellipsoid); IS-GPS-200 Table 20-IV (mu, Earth rotation
//! rate used by the GPS orbit equations); Groves, *Principles of GNSS, Inertial, and
//! Multisensor Integrated Navigation Systems*, 2nd ed., sec. 2.2 (frames), 2.2.2 (Euler angles,
//! eqs. 2.22-2.24), 2.4.3 (eq. 2.150, `C_e^n`).

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::marker::PhantomData;
use std::ops::{Add, Mul, Neg, Sub};

/// WGS-84 semi-major axis, m.
pub const WGS84_A_M: f64 = 6_378_137.0;
/// WGS-84 flattening.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;
/// WGS-84 first eccentricity squared.
pub const WGS84_E2: f64 = WGS84_F * (2.0 - WGS84_F);
/// WGS-84 Earth rotation rate, rad/s (IS-GPS-200 Table 20-IV).
pub const OMEGA_EARTH_RAD_S: f64 = 7.292_115_146_7e-5;
/// WGS-84 Earth gravitational constant mu, m^3/s^2 (IS-GPS-200 Table 20-IV).
pub const GM_EARTH_M3_S2: f64 = 3.986_005e14;

/// Earth-centred, Earth-fixed frame (WGS-84).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ecef;
/// Local east-north-up frame at some reference point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Enu;
/// Local north-east-down frame at some reference point (down along the ellipsoid normal).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ned;
/// Vehicle body frame: x forward, y right, z down (FRD).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Body;

/// A point in frame `F`, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Position<F> {
    pub xyz_m: Vector3<f64>,
    frame: PhantomData<F>,
}

/// A displacement (or velocity, with the unit in the variable name) in frame `F`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vector<F> {
    pub xyz: Vector3<f64>,
    frame: PhantomData<F>,
}

impl<F> Position<F> {
    pub fn new(x_m: f64, y_m: f64, z_m: f64) -> Self {
        Self::from_vec(Vector3::new(x_m, y_m, z_m))
    }
    pub fn from_vec(xyz_m: Vector3<f64>) -> Self {
        Position {
            xyz_m,
            frame: PhantomData,
        }
    }
    pub fn to_array(&self) -> [f64; 3] {
        [self.xyz_m.x, self.xyz_m.y, self.xyz_m.z]
    }
    /// Euclidean distance to `other`, metres.
    pub fn distance_m(&self, other: &Position<F>) -> f64 {
        (self.xyz_m - other.xyz_m).norm()
    }
}

impl<F> Vector<F> {
    pub fn new(x: f64, y: f64, z: f64) -> Self {
        Self::from_vec(Vector3::new(x, y, z))
    }
    pub fn from_vec(xyz: Vector3<f64>) -> Self {
        Vector {
            xyz,
            frame: PhantomData,
        }
    }
    pub fn zero() -> Self {
        Self::from_vec(Vector3::zeros())
    }
    pub fn norm(&self) -> f64 {
        self.xyz.norm()
    }
    pub fn dot(&self, other: &Vector<F>) -> f64 {
        self.xyz.dot(&other.xyz)
    }
    pub fn to_array(&self) -> [f64; 3] {
        [self.xyz.x, self.xyz.y, self.xyz.z]
    }
}

impl<F> Sub for Position<F> {
    type Output = Vector<F>;
    fn sub(self, rhs: Position<F>) -> Vector<F> {
        Vector::from_vec(self.xyz_m - rhs.xyz_m)
    }
}
impl<F> Add<Vector<F>> for Position<F> {
    type Output = Position<F>;
    fn add(self, rhs: Vector<F>) -> Position<F> {
        Position::from_vec(self.xyz_m + rhs.xyz)
    }
}
impl<F> Sub<Vector<F>> for Position<F> {
    type Output = Position<F>;
    fn sub(self, rhs: Vector<F>) -> Position<F> {
        Position::from_vec(self.xyz_m - rhs.xyz)
    }
}
impl<F> Add for Vector<F> {
    type Output = Vector<F>;
    fn add(self, rhs: Vector<F>) -> Vector<F> {
        Vector::from_vec(self.xyz + rhs.xyz)
    }
}
impl<F> Sub for Vector<F> {
    type Output = Vector<F>;
    fn sub(self, rhs: Vector<F>) -> Vector<F> {
        Vector::from_vec(self.xyz - rhs.xyz)
    }
}
impl<F> Neg for Vector<F> {
    type Output = Vector<F>;
    fn neg(self) -> Vector<F> {
        Vector::from_vec(-self.xyz)
    }
}
impl<F> Mul<f64> for Vector<F> {
    type Output = Vector<F>;
    fn mul(self, rhs: f64) -> Vector<F> {
        Vector::from_vec(self.xyz * rhs)
    }
}

/// Geodetic coordinates on WGS-84: latitude and longitude in radians, ellipsoidal height in m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Lla {
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub height_m: f64,
}

impl Lla {
    pub fn new(lat_rad: f64, lon_rad: f64, height_m: f64) -> Lla {
        Lla {
            lat_rad,
            lon_rad,
            height_m,
        }
    }
    /// From degrees (the edge form used by users and files).
    pub fn from_deg(lat_deg: f64, lon_deg: f64, height_m: f64) -> Lla {
        Lla::new(lat_deg.to_radians(), lon_deg.to_radians(), height_m)
    }
    pub fn lat_deg(&self) -> f64 {
        self.lat_rad.to_degrees()
    }
    pub fn lon_deg(&self) -> f64 {
        self.lon_rad.to_degrees()
    }

    /// ECEF position of this geodetic point.
    pub fn to_ecef(&self) -> Position<Ecef> {
        let (sl, cl) = self.lat_rad.sin_cos();
        let (so, co) = self.lon_rad.sin_cos();
        let n = WGS84_A_M / (1.0 - WGS84_E2 * sl * sl).sqrt();
        Position::new(
            (n + self.height_m) * cl * co,
            (n + self.height_m) * cl * so,
            (n * (1.0 - WGS84_E2) + self.height_m) * sl,
        )
    }

    /// The matrix `C_n^e` of [`Lla::ned_to_ecef`]: columns north, east, down in ECEF axes
    /// (Groves eq. 2.150 transposed). The one construction of the local-level axes.
    pub fn ned_to_ecef_matrix(&self) -> Matrix3<f64> {
        let (sl, cl) = self.lat_rad.sin_cos();
        let (so, co) = self.lon_rad.sin_cos();
        Matrix3::new(
            -sl * co,
            -so,
            -cl * co,
            -sl * so,
            co,
            -cl * so,
            cl,
            0.0,
            -sl,
        )
    }

    /// Rotation from the local NED frame at this point to ECEF (`C_n^e`).
    pub fn ned_to_ecef(&self) -> Rotation<Ned, Ecef> {
        Rotation::from_matrix_orthonormal(&self.ned_to_ecef_matrix())
    }

    /// Rotation from the local ENU frame at this point to ECEF (`C_n^e` after the axis swap).
    pub fn enu_to_ecef(&self) -> Rotation<Enu, Ecef> {
        self.ned_to_ecef() * enu_to_ned()
    }
}

/// A rotation taking vectors resolved in frame `From` to the same vectors resolved in frame
/// `To` (a direction cosine matrix `C_from^to`, held as a unit quaternion).
///
/// `Rotation<B, C> * Rotation<A, B> = Rotation<A, C>`; `r * Vector<From> = Vector<To>`.
pub struct Rotation<From, To> {
    q: UnitQuaternion<f64>,
    frames: PhantomData<fn(From) -> To>,
}

impl<From, To> Clone for Rotation<From, To> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<From, To> Copy for Rotation<From, To> {}
impl<From, To> PartialEq for Rotation<From, To> {
    fn eq(&self, other: &Self) -> bool {
        self.q == other.q
    }
}
impl<From, To> std::fmt::Debug for Rotation<From, To> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Rotation<{}, {}>({:?})",
            short_type_name::<From>(),
            short_type_name::<To>(),
            self.q.coords.as_slice()
        )
    }
}

fn short_type_name<T>() -> &'static str {
    let n = std::any::type_name::<T>();
    n.rsplit("::").next().unwrap_or(n)
}

impl<From, To> Rotation<From, To> {
    /// The identity (the two frames share their axes at this instant).
    pub fn identity() -> Self {
        Self::from_quaternion(UnitQuaternion::identity())
    }
    /// Wrap a unit quaternion that maps `From` vectors to `To` vectors.
    pub fn from_quaternion(q: UnitQuaternion<f64>) -> Self {
        Rotation {
            q,
            frames: PhantomData,
        }
    }
    /// From a direction cosine matrix `C_from^to` that is orthonormal with determinant +1
    /// (not checked beyond what the quaternion extraction tolerates).
    pub fn from_matrix_orthonormal(m: &Matrix3<f64>) -> Self {
        Self::from_quaternion(UnitQuaternion::from_rotation_matrix(
            &Rotation3::from_matrix_unchecked(*m),
        ))
    }
    /// The underlying unit quaternion.
    pub fn quaternion(&self) -> &UnitQuaternion<f64> {
        &self.q
    }
    /// The direction cosine matrix `C_from^to`.
    pub fn matrix(&self) -> Matrix3<f64> {
        self.q.to_rotation_matrix().into_inner()
    }
    /// The reverse rotation `C_to^from`.
    pub fn inverse(&self) -> Rotation<To, From> {
        Rotation::from_quaternion(self.q.inverse())
    }
    /// Resolve `v` (given in `From`) in `To`.
    pub fn apply(&self, v: &Vector<From>) -> Vector<To> {
        Vector::from_vec(self.q * v.xyz)
    }
    /// Angle of the rotation between `self` and `other`, rad (0..pi).
    pub fn angle_to(&self, other: &Self) -> f64 {
        self.q.angle_to(&other.q)
    }
    /// The same rotation with its quaternion renormalised (after many compositions).
    pub fn renormalized(&self) -> Self {
        let mut q = self.q;
        q.renormalize();
        Self::from_quaternion(q)
    }
}

impl<A, B, C> Mul<Rotation<A, B>> for Rotation<B, C> {
    type Output = Rotation<A, C>;
    fn mul(self, rhs: Rotation<A, B>) -> Rotation<A, C> {
        Rotation::from_quaternion(self.q * rhs.q)
    }
}

impl<From, To> Mul<Vector<From>> for Rotation<From, To> {
    type Output = Vector<To>;
    fn mul(self, rhs: Vector<From>) -> Vector<To> {
        self.apply(&rhs)
    }
}

impl Rotation<Body, Ned> {
    /// Attitude from aerospace ZYX Euler angles (roll, pitch, yaw), rad: `C_b^n = Rz(yaw)
    /// Ry(pitch) Rx(roll)` (Groves eq. 2.24 transposed).
    pub fn from_euler_rad(roll_rad: f64, pitch_rad: f64, yaw_rad: f64) -> Self {
        Self::from_quaternion(UnitQuaternion::from_euler_angles(
            roll_rad, pitch_rad, yaw_rad,
        ))
    }
    /// (roll, pitch, yaw), rad: roll and yaw in (-pi, pi], pitch in [-pi/2, pi/2]. Unique for
    /// |pitch| < pi/2; at +-pi/2 only yaw - roll (or yaw + roll) is defined.
    pub fn to_euler_rad(&self) -> (f64, f64, f64) {
        self.q.euler_angles()
    }
}

/// The fixed axis swap ENU -> NED: (e, n, u) -> (n, e, -u).
pub fn enu_to_ned() -> Rotation<Enu, Ned> {
    Rotation::from_matrix_orthonormal(&Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0))
}

impl Vector<Ned> {
    /// The same vector in ENU axes (exact axis swap).
    pub fn to_enu(&self) -> Vector<Enu> {
        Vector::new(self.xyz.y, self.xyz.x, -self.xyz.z)
    }
}

impl Vector<Enu> {
    /// The same vector in NED axes (exact axis swap).
    pub fn to_ned(&self) -> Vector<Ned> {
        Vector::new(self.xyz.y, self.xyz.x, -self.xyz.z)
    }
}

impl Position<Ecef> {
    /// Geodetic coordinates (iterative solution on the WGS-84 ellipsoid, converged to well
    /// below a millimetre from the Earth's centre region outwards to beyond GNSS orbits).
    pub fn to_lla(&self) -> Lla {
        let (x, y, z) = (self.xyz_m.x, self.xyz_m.y, self.xyz_m.z);
        let p = x.hypot(y);
        let lon = if p > 0.0 { y.atan2(x) } else { 0.0 };
        if p < 1e-9 {
            // On the polar axis.
            let b = WGS84_A_M * (1.0 - WGS84_F);
            let lat = if z >= 0.0 {
                std::f64::consts::FRAC_PI_2
            } else {
                -std::f64::consts::FRAC_PI_2
            };
            return Lla::new(lat, lon, z.abs() - b);
        }
        let mut lat = z.atan2(p * (1.0 - WGS84_E2));
        let mut h = 0.0;
        for _ in 0..20 {
            let (sl, cl) = lat.sin_cos();
            let n = WGS84_A_M / (1.0 - WGS84_E2 * sl * sl).sqrt();
            // Height along the normal, stable at all latitudes.
            let new_h = p * cl + z * sl - WGS84_A_M * (1.0 - WGS84_E2 * sl * sl).sqrt();
            let new_lat = z.atan2(p * (1.0 - WGS84_E2 * n / (n + new_h)));
            let done = (new_lat - lat).abs() < 1e-15 && (new_h - h).abs() < 1e-6;
            lat = new_lat;
            h = new_h;
            if done {
                break;
            }
        }
        Lla::new(lat, lon, h)
    }

    /// Rotation from ECEF to the local ENU frame at this point.
    pub fn enu_rotation(&self) -> Matrix3<f64> {
        enu_rotation(&self.to_lla())
    }

    /// Express the ECEF vector `v` in the ENU frame at this point.
    pub fn to_enu(&self, v: &Vector<Ecef>) -> Vector<Enu> {
        Vector::from_vec(self.enu_rotation() * v.xyz)
    }

    /// Azimuth (from north, clockwise, 0..2pi) and elevation (radians) of `target` seen from
    /// this point.
    pub fn azimuth_elevation(&self, target: &Position<Ecef>) -> (f64, f64) {
        let enu = self.to_enu(&(*target - *self)).xyz;
        let horiz = enu.x.hypot(enu.y);
        let el = enu.z.atan2(horiz);
        let az = enu.x.atan2(enu.y).rem_euclid(std::f64::consts::TAU);
        (az, el)
    }
}

impl Vector<Enu> {
    /// Back to ECEF, given the ENU frame's reference point.
    pub fn to_ecef_at(&self, origin: &Position<Ecef>) -> Vector<Ecef> {
        Vector::from_vec(origin.enu_rotation().transpose() * self.xyz)
    }
}

/// Rotation matrix from ECEF to ENU at geodetic point `lla` (rows: east, north, up), derived
/// from [`Lla::ned_to_ecef_matrix`] by the axis swap (exact: a permutation and a sign).
pub fn enu_rotation(lla: &Lla) -> Matrix3<f64> {
    let c_n_e = lla.ned_to_ecef_matrix();
    let (north, east, down) = (c_n_e.column(0), c_n_e.column(1), c_n_e.column(2));
    Matrix3::from_rows(&[east.transpose(), north.transpose(), -down.transpose()])
}

/// Rotate an ECEF vector by the Earth's rotation during `dt_s` seconds (the Sagnac / Earth
/// rotation correction: a satellite position at transmit time expressed in the ECEF frame of
/// the receive time, IS-GPS-200 20.3.3.4.3.4).
pub fn rotate_earth(p: &Position<Ecef>, dt_s: f64) -> Position<Ecef> {
    let (s, c) = (OMEGA_EARTH_RAD_S * dt_s).sin_cos();
    let v = p.xyz_m;
    Position::new(c * v.x + s * v.y, -s * v.x + c * v.y, v.z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn known_point() {
        // GSI base 3040 (shared/testdata/README.md) lies in Japan, near 35.2 N, 139.6 E.
        let p = Position::<Ecef>::new(-3978241.958, 3382840.234, 3649900.853);
        let lla = p.to_lla();
        assert!((lla.lat_deg() - 35.1).abs() < 0.5, "{}", lla.lat_deg());
        assert!((lla.lon_deg() - 139.6).abs() < 0.5, "{}", lla.lon_deg());
        assert!(lla.height_m.abs() < 500.0);
        let equator = Lla::from_deg(0.0, 0.0, 0.0).to_ecef();
        assert!((equator.xyz_m.x - WGS84_A_M).abs() < 1e-9);
    }

    #[test]
    fn azimuth_elevation_of_zenith_and_north() {
        let here = Lla::from_deg(45.0, 10.0, 100.0);
        let p = here.to_ecef();
        let up = Lla::from_deg(45.0, 10.0, 20_000_000.0).to_ecef();
        let (_, el) = p.azimuth_elevation(&up);
        assert!((el.to_degrees() - 90.0).abs() < 1e-6);
        let north = Lla::from_deg(45.01, 10.0, 100.0).to_ecef();
        let (az, el) = p.azimuth_elevation(&north);
        assert!(az.to_degrees() < 0.01 || az.to_degrees() > 359.99);
        assert!(el.to_degrees().abs() < 0.1);
        let east = Lla::from_deg(45.0, 10.01, 100.0).to_ecef();
        let (az, _) = p.azimuth_elevation(&east);
        assert!((az.to_degrees() - 90.0).abs() < 0.01);
    }

    #[test]
    fn earth_rotation_moves_eastward_points_west() {
        let p = Position::<Ecef>::new(26_000_000.0, 0.0, 0.0);
        let q = rotate_earth(&p, 0.07);
        assert!(q.xyz_m.y < 0.0);
        assert!((q.xyz_m.norm() - p.xyz_m.norm()).abs() < 1e-6);
    }

    proptest! {
        #[test]
        fn lla_round_trip(lat in -90.0f64..=90.0, lon in -180.0f64..180.0, h in -1000.0f64..30_000_000.0) {
            let lla = Lla::from_deg(lat, lon, h);
            let p = lla.to_ecef();
            let back = p.to_lla().to_ecef();
            prop_assert!((back.xyz_m - p.xyz_m).norm() < 1e-3, "{:?} -> {:?}", p, back);
        }

        /// ZYX Euler angles round trip away from pitch +-90 deg, and the quaternion equals
        /// the explicit product Rz(yaw) Ry(pitch) Rx(roll).
        #[test]
        fn euler_round_trip(roll in -179.9f64..179.9, pitch in -89.0f64..89.0, yaw in -179.9f64..179.9) {
            let (r, p, y) = (roll.to_radians(), pitch.to_radians(), yaw.to_radians());
            let c = Rotation::<Body, Ned>::from_euler_rad(r, p, y);
            let (r2, p2, y2) = c.to_euler_rad();
            prop_assert!((r2 - r).abs() < 1e-9 && (p2 - p).abs() < 1e-9 && (y2 - y).abs() < 1e-9,
                "({r}, {p}, {y}) -> ({r2}, {p2}, {y2})");
            let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, r.cos(), -r.sin(), 0.0, r.sin(), r.cos());
            let ry = Matrix3::new(p.cos(), 0.0, p.sin(), 0.0, 1.0, 0.0, -p.sin(), 0.0, p.cos());
            let rz = Matrix3::new(y.cos(), -y.sin(), 0.0, y.sin(), y.cos(), 0.0, 0.0, 0.0, 1.0);
            prop_assert!((c.matrix() - rz * ry * rx).abs().max() < 1e-12);
            // A body-forward vector points along the yaw / pitch direction in NED.
            let fwd = c * Vector::<Body>::new(1.0, 0.0, 0.0);
            prop_assert!((fwd.xyz - Vector3::new(p.cos() * y.cos(), p.cos() * y.sin(), -p.sin())).norm() < 1e-12);
        }

        /// Composition and inverse: (C_n^e C_b^n) v = C_n^e (C_b^n v); r^-1 r = identity;
        /// (b a)^-1 = a^-1 b^-1.
        #[test]
        fn composition_and_inverse(lat in -89.0f64..89.0, lon in -180.0f64..180.0,
                                   roll in -180.0f64..180.0, pitch in -90.0f64..90.0, yaw in -180.0f64..180.0,
                                   x in -10.0f64..10.0, y in -10.0f64..10.0, z in -10.0f64..10.0) {
            let c_n_e = Lla::from_deg(lat, lon, 0.0).ned_to_ecef();
            let c_b_n = Rotation::<Body, Ned>::from_euler_rad(roll.to_radians(), pitch.to_radians(), yaw.to_radians());
            let v = Vector::<Body>::new(x, y, z);
            let c_b_e: Rotation<Body, Ecef> = c_n_e * c_b_n;
            prop_assert!(((c_b_e * v).xyz - (c_n_e * (c_b_n * v)).xyz).norm() < 1e-12);
            prop_assert!((c_b_e.inverse() * (c_b_e * v) - v).norm() < 1e-12);
            prop_assert!((c_b_e.inverse() * c_b_e).angle_to(&Rotation::identity()) < 1e-7);
            let lhs = (c_n_e * c_b_n).inverse();
            let rhs = c_b_n.inverse() * c_n_e.inverse();
            prop_assert!(lhs.angle_to(&rhs) < 1e-7);
            prop_assert!((c_b_e.matrix() - c_n_e.matrix() * c_b_n.matrix()).abs().max() < 1e-12);
            prop_assert!((c_b_e.inverse().matrix() - c_b_e.matrix().transpose()).abs().max() < 1e-12);
        }

        /// NED and ENU are the same axes swapped: the typed ENU rotation, the ENU matrix and
        /// the axis swap of a NED vector agree; down is minus the geodetic up.
        #[test]
        fn ned_enu_axis_swap(lat in -90.0f64..=90.0, lon in -180.0f64..180.0,
                             n in -10.0f64..10.0, e in -10.0f64..10.0, d in -10.0f64..10.0) {
            let lla = Lla::from_deg(lat, lon, 0.0);
            let v_n = Vector::<Ned>::new(n, e, d);
            let v_enu = v_n.to_enu();
            prop_assert_eq!(v_enu.to_array(), [e, n, -d]);
            prop_assert_eq!(v_enu.to_ned().to_array(), [n, e, d]);
            prop_assert!(((enu_to_ned() * v_enu).xyz - v_n.xyz).norm() < 1e-12);
            let from_ned = lla.ned_to_ecef() * v_n;
            let from_enu = lla.enu_to_ecef() * v_enu;
            prop_assert!((from_ned - from_enu).norm() < 1e-12);
            prop_assert!((enu_rotation(&lla).transpose() * v_enu.xyz - from_ned.xyz).norm() < 1e-12);
            // Down is the inward ellipsoid normal: one metre down lowers the height by one metre.
            let p = lla.to_ecef();
            let below = p + lla.ned_to_ecef() * Vector::<Ned>::new(0.0, 0.0, 1.0);
            prop_assert!((below.to_lla().height_m + 1.0).abs() < 1e-6);
        }

        #[test]
        fn enu_rotation_orthonormal(lat in -90.0f64..=90.0, lon in -180.0f64..180.0) {
            let r = enu_rotation(&Lla::from_deg(lat, lon, 0.0));
            let e = r * r.transpose() - Matrix3::identity();
            prop_assert!(e.abs().max() < 1e-12);
            prop_assert!((r.determinant() - 1.0).abs() < 1e-12);
        }
    }
}
