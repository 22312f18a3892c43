//! Epoch pairing and the per-satellite single differences (rover minus base) that the float
//! filter double-differences.
//!
//! Inputs: base and rover [`ObservationEpoch`]s, an [`OrbitSource`], the base position, an
//! elevation mask and an [`AtmosphereModel`] (troposphere; applied to both receivers, so only
//! its difference over the baseline remains). Outputs: [`EpochPair`] (indices of epochs
//! matched by GPS time) and [`SatPair`] (one satellite seen by both: the satellite's state at
//! each receiver's own transmit time, the base's predicted range, the measured code and phase
//! single differences and the elevation of each receiver).
//! Each receiver's satellite state comes from its own pseudorange and time tag
//! ([`transmit_state_from_pseudorange`]): two receivers steer their time tags independently
//! (tags differ by up to 0.5 ms, the satellite moves ~2 m in that time), and the receiver clock
//! terms then cancel in the double difference.
//! Units: metres (code, ranges, phase times the L1 wavelength), cycles (raw phase), seconds,
//! radians.
//! References: P. Misra and P. Enge, "Global Positioning System", 2nd ed., section 7.2
//! (double differences); RTKLIB 2.4 `rtkpos.c` `zdres()`/`ddres()`.

use crate::atmosphere::AtmosphereModel;
use crate::frames::{Ecef, Position};
use crate::navdata::{OrbitSource, SatState};
use crate::observables::{ObservationEpoch, SatObservation, LLI_HALF_CYCLE};
use crate::pvt::model::{
    atmosphere_delays_m, sat_geometry, transmit_state_from_pseudorange, ReceiverPoint,
};
use crate::signal::{Prn, L1_WAVELENGTH_M};
use crate::units::SPEED_OF_LIGHT_M_S;

/// Base and rover epochs whose GPS time tags agree within the tolerance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EpochPair {
    pub base: usize,
    pub rover: usize,
}

/// Pair base and rover epochs (each list in time order) whose time tags differ by at most
/// `tolerance_s` (two gnssrx receivers' tags differ by up to 0.5 ms; RINEX files of one
/// network agree exactly). Each epoch is used at most once; unmatched epochs are left out.
pub fn match_epochs(
    base: &[ObservationEpoch],
    rover: &[ObservationEpoch],
    tolerance_s: f64,
) -> Vec<EpochPair> {
    let mut out = Vec::with_capacity(rover.len());
    let mut j = 0;
    for (i, r) in rover.iter().enumerate() {
        while j < base.len() && base[j].t_rx.seconds_since(r.t_rx) < -tolerance_s {
            j += 1;
        }
        if j < base.len() && base[j].t_rx.seconds_since(r.t_rx).abs() <= tolerance_s {
            out.push(EpochPair { base: j, rover: i });
            j += 1;
        }
    }
    out
}

/// One satellite observed by both receivers at one epoch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SatPair {
    pub prn: Prn,
    pub rover: SatObservation,
    pub base: SatObservation,
    /// The satellite's state at the rover's transmit time.
    pub rover_sat: SatState,
    /// Base: range - c dt_sv + troposphere, m (the base position is known).
    pub base_model_m: f64,
    /// Elevations from the base and from the approximate rover position, rad.
    pub base_elevation_rad: f64,
    pub rover_elevation_rad: f64,
    /// Code single difference P_rover - P_base, m.
    pub sd_code_m: f64,
    /// Phase single difference lambda (L_rover - L_base), m; `None` when either phase is
    /// missing or its half-cycle ambiguity is unresolved (LLI bit 1).
    pub sd_phase_m: Option<f64>,
}

impl SatPair {
    /// The rover's model value range - c dt_sv + troposphere at `rover` (m), with its line of
    /// sight (ECEF unit vector rover -> satellite).
    pub fn rover_model(
        &self,
        rover: &ReceiverPoint,
        atmosphere: &AtmosphereModel,
        t: crate::time::GpsTime,
    ) -> (f64, nalgebra::Vector3<f64>) {
        let g = sat_geometry(&self.rover_sat, rover);
        let (_, tropo) = atmosphere_delays_m(atmosphere, rover, &g, t);
        (
            g.range_m - SPEED_OF_LIGHT_M_S * self.rover_sat.clock_bias_s + tropo,
            g.los,
        )
    }
}

/// Whether a satellite's phase is usable: present and without an unresolved half cycle.
fn usable_phase(o: &SatObservation) -> Option<f64> {
    o.carrier_phase_cycles
        .filter(|_| o.lli & LLI_HALF_CYCLE == 0)
        .filter(|p| p.is_finite())
}

/// The satellites of `base` and `rover` seen by both, above `mask_rad` from the base and
/// from the approximate rover position `rover_approx`, with a valid orbit, in PRN order
/// (into `out`, reused between epochs).
#[allow(clippy::too_many_arguments)] // each input is a different thing; no natural group
pub fn common_satellites(
    base: &ObservationEpoch,
    rover: &ObservationEpoch,
    base_position: &ReceiverPoint,
    rover_approx: &ReceiverPoint,
    orbits: &dyn OrbitSource,
    atmosphere: &AtmosphereModel,
    mask_rad: f64,
    out: &mut Vec<SatPair>,
) {
    out.clear();
    for r in &rover.sats {
        let Some(b) = base.sats.iter().find(|b| b.prn == r.prn) else {
            continue;
        };
        if !(r.pseudorange_m.is_finite() && b.pseudorange_m.is_finite())
            || r.pseudorange_m <= 0.0
            || b.pseudorange_m <= 0.0
        {
            continue;
        }
        let Some((_, bs)) =
            transmit_state_from_pseudorange(orbits, b.prn, base.t_rx, b.pseudorange_m)
        else {
            continue;
        };
        let Some((_, rs)) =
            transmit_state_from_pseudorange(orbits, r.prn, rover.t_rx, r.pseudorange_m)
        else {
            continue;
        };
        let gb = sat_geometry(&bs, base_position);
        let gr = sat_geometry(&rs, rover_approx);
        if gb.elevation_rad < mask_rad || gr.elevation_rad < mask_rad {
            continue;
        }
        let (_, tropo_b) = atmosphere_delays_m(atmosphere, base_position, &gb, base.t_rx);
        let sd_phase_m = match (usable_phase(r), usable_phase(b)) {
            (Some(pr), Some(pb)) => Some(L1_WAVELENGTH_M * (pr - pb)),
            _ => None,
        };
        out.push(SatPair {
            prn: r.prn,
            rover: *r,
            base: *b,
            rover_sat: rs,
            base_model_m: gb.range_m - SPEED_OF_LIGHT_M_S * bs.clock_bias_s + tropo_b,
            base_elevation_rad: gb.elevation_rad,
            rover_elevation_rad: gr.elevation_rad,
            sd_code_m: r.pseudorange_m - b.pseudorange_m,
            sd_phase_m,
        });
    }
    out.sort_by_key(|s| s.prn);
}

/// The base position as a [`ReceiverPoint`] (helper for callers).
pub fn point(p: Position<Ecef>) -> ReceiverPoint {
    ReceiverPoint::new(p)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::GpsTime;

    fn epoch(t: f64) -> ObservationEpoch {
        ObservationEpoch {
            t_rx: GpsTime::new(2000, t),
            sample: None,
            sats: Vec::new(),
        }
    }

    #[test]
    fn epochs_pair_within_tolerance_only() {
        let base = [epoch(10.0), epoch(11.0004), epoch(12.0), epoch(14.0)];
        let rover = [
            epoch(9.0),
            epoch(10.0),
            epoch(11.0),
            epoch(13.0),
            epoch(14.002),
        ];
        let m = match_epochs(&base, &rover, 0.0005);
        assert_eq!(
            m,
            vec![
                EpochPair { base: 0, rover: 1 },
                EpochPair { base: 1, rover: 2 }
            ]
        );
    }
}
