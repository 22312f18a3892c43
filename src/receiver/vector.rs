//! Vector mode: the navigation filter ([`crate::deep::vector`]) closes every channel's code and
//! frequency loops, once per block (20 ms by default), through the channels' steering seam.
//!
//! Inputs: after each block, every slot's measurements of that block (code and frequency
//! discriminator outputs with their noise variances), the NCO state at the block's end (the
//! replica's transmit time, from the observables' anchors), the navigation store and the
//! latest scalar fix (the filter starts from it). Outputs: each steered channel's next
//! [`VectorCommand`] (code rate with the code-phase correction, carrier frequency aid), and
//! per-channel innovation statistics.
//! Units: m, m/s, Hz, chips/s, s.
//! References: Kaplan & Hegarty, 3rd ed., section 9.3 (vector delay/frequency lock loops);
//! Lashley, Bevly & Hung, IEEE JSTSP 3(4), 2009 (VDFLL); IS-GPS-200 20.3.3.3.3.1 (satellite
//! clock), 20.3.3.4.3.4 (Earth rotation during the signal's travel).
//!
//! # Measurements
//! At the block's end `S` (all channels' NCOs there, receive tag `t_rx`), channel `k`'s
//! replica has transmit time `t_tx` (anchor + code count), so its pseudorange is
//! `rho_nco = c (t_rx - t_tx)`. The code discriminator (chips, signal minus replica) gives the
//! measured pseudorange `rho_nco - lambda_chip * mean(dll)` over the block's integrations
//! (tagged at `S`: with the replica following the filter, signal minus replica moves only by
//! the residual rate over at most one block); the frequency discriminator gives the measured
//! pseudorange rate `-lambda_L1 (f_nco + mean(fll))`. Both are compared with the filter's
//! prediction by the one measurement model ([`crate::pvt::model`], as WLS uses it) from the
//! satellite state at `t_tx`: geometric range with the Sagnac rotation, receiver clock,
//! satellite clock, ionosphere (broadcast Klobuchar) and troposphere.
//!
//! # Commands
//! After the update, each steered channel gets the predicted Doppler `f = -rho_rate / lambda`
//! as its carrier aid (its PLL adds the residual) and the code rate `1.023 MHz (1 + f / L1) +
//! (rho_nco - rho_pred) / (lambda_chip T)`: the replica's code phase reaches the filter's
//! prediction over the next block `T`.
//!
//! # Entry and exit
//! A channel enters once the filter runs (it starts at the first scalar fix with a velocity)
//! and the channel is bit-synchronised, phase-locked, anchored and its satellite was used in
//! the last fix. A channel whose signal fails the signal-present test coasts on the filter's
//! prediction; after [`VectorTracking::max_coast_s`] it is handed back to its own loops.

use super::slot::Slot;
use crate::atmosphere::AtmosphereModel;
use crate::deep::vector::{Innovation, VectorConfig, VectorError, VectorFilter};
use crate::frames::{Ecef, Vector};
use crate::navdata::{EphemerisStore, IonoParams, SatState};
use crate::observables::tracking::{ChannelSnapshot, ObservablesBuilder};
use crate::pvt::{model, PvtConfig, PvtSolution};
use crate::signal::{CA_CHIP_RATE_HZ, L1_HZ};
use crate::time::GpsTime;
use crate::tracking::{ChannelState, Steering, VectorCommand};
use crate::units::{SampleIndex, SPEED_OF_LIGHT_M_S};
use serde::Serialize;

/// L1 wavelength, m.
const L1_WAVELENGTH_M: f64 = SPEED_OF_LIGHT_M_S / L1_HZ;
/// Length of one C/A chip, m.
const CHIP_M: f64 = SPEED_OF_LIGHT_M_S / CA_CHIP_RATE_HZ;
/// Largest replica-to-prediction difference a command may correct, chips (a whole code
/// period of difference would keep the correlation and silently move the bit edges).
const MAX_CORRECTION_CHIPS: f64 = 3.0;

/// Per-channel innovation statistics.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct InnovationStats {
    /// Code and rate innovations offered to the filter.
    pub updates: u64,
    /// Those the NIS gate rejected.
    pub rejected: u64,
    /// Mean NIS of the accepted ones (about 1 when the noise model is right).
    pub nis_mean: Option<f64>,
    #[serde(skip)]
    nis_sum: f64,
}

/// The vector loop's state across blocks.
pub struct VectorTracking {
    cfg: VectorConfig,
    filter: Option<VectorFilter>,
    /// Sample of the filter's state.
    at: SampleIndex,
    /// The observables' clock steps (ms) already applied to the filter's clock bias.
    steps_ms: i64,
    /// Fixes seen (a new scalar fix starts the filter).
    fixes_seen: usize,
    /// Time a channel may coast before it goes back to its own loops, s.
    pub max_coast_s: f64,
    /// Per PRN (index prn - 1).
    stats: Vec<InnovationStats>,
    /// Per slot, this block's replica pseudorange and satellite state (reused buffer).
    tx: Vec<Option<TransmitTime>>,
    fs_hz: f64,
}

/// The predicted measurement of one satellite from the filter's state.
struct Prediction {
    pseudorange_m: f64,
    rate_m_s: f64,
    los: Vector<Ecef>,
}

impl VectorTracking {
    /// A vector loop with filter settings `cfg` at sample rate `fs_hz`.
    pub fn new(cfg: VectorConfig, fs_hz: f64) -> Result<VectorTracking, VectorError> {
        cfg.validate()?;
        Ok(VectorTracking {
            cfg,
            filter: None,
            at: SampleIndex(0),
            steps_ms: 0,
            fixes_seen: 0,
            max_coast_s: 30.0,
            stats: vec![InnovationStats::default(); 32],
            tx: Vec::new(),
            fs_hz,
        })
    }

    /// The filter, once it runs.
    pub fn filter(&self) -> Option<&VectorFilter> {
        self.filter.as_ref()
    }

    /// Innovation statistics of PRN `prn`.
    pub fn stats(&self, prn: u8) -> Option<InnovationStats> {
        self.stats.get(prn as usize - 1).copied()
    }

    /// After the block ending at `end`: start the filter at a new fix, predict, update with
    /// the steered channels' measurements, and command every steered (or entering) channel.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn on_block(
        &mut self,
        end: SampleIndex,
        slots: &mut [Slot],
        obs: &ObservablesBuilder,
        store: &EphemerisStore,
        iono: Option<&IonoParams>,
        pvt: &PvtConfig,
        fix: Option<(usize, &PvtSolution)>,
    ) {
        // The time tag's whole-millisecond steps since the last block (made right after this
        // block's fix, if any) move the clock bias relative to the tag.
        let steps = obs.clock_steps_ms();
        let step_m = (steps - self.steps_ms) as f64 * 1e-3 * SPEED_OF_LIGHT_M_S;
        self.steps_ms = steps;
        if let Some(f) = self.filter.as_mut() {
            f.shift_clock_m(-step_m);
        } else if let Some((n, sol)) = fix.filter(|(n, _)| *n > self.fixes_seen) {
            self.fixes_seen = n;
            self.start(end, sol, step_m);
        }
        let Some(t_rx) = obs.receive_time(end) else {
            return;
        };
        let Some(filter) = self.filter.as_mut() else {
            return;
        };
        filter.predict((end.0 as f64 - self.at.0 as f64) / self.fs_hz);
        self.at = end;
        let block_s = slots
            .iter()
            .flat_map(|s| s.output.epochs.first().zip(s.output.epochs.last()))
            .map(|(a, b)| (b.end() - a.start) as f64 / self.fs_hz)
            .fold(0.0f64, f64::max)
            .max(1e-3);
        let ctx = Ctx {
            t_rx,
            store,
            atmosphere: AtmosphereModel {
                iono: if pvt.iono { iono.copied() } else { None },
                tropo: pvt.tropo,
                tropo_mapping: pvt.tropo_mapping,
            },
        };
        self.tx.clear();
        self.tx.extend(
            slots
                .iter()
                .enumerate()
                .map(|(k, s)| transmit_time(obs, k, s, &ctx)),
        );
        // Measurement updates (steered channels with a signal this block).
        for (k, slot) in slots.iter().enumerate() {
            if !matches!(slot.channel.steering(), Steering::Vector(_))
                || slot.channel.state() != ChannelState::BitSynced
            {
                continue;
            }
            let Some(tx) = &self.tx[k] else {
                continue;
            };
            let stats = &mut self.stats[slot.prn().0 as usize - 1];
            update_channel(filter, slot, &ctx, tx, stats);
        }
        // Commands.
        let fix_used = fix.map_or(&[][..], |(_, s)| s.sats_used.as_slice());
        for (k, slot) in slots.iter_mut().enumerate() {
            let steered = matches!(slot.channel.steering(), Steering::Vector(_));
            if steered && slot.channel.coasted_ms() as f64 * 1e-3 > self.max_coast_s {
                slot.channel.release();
                continue;
            }
            let ready = !slot.awaiting_anchor
                && slot.channel.state() == ChannelState::BitSynced
                && slot.channel.phase_locked()
                && fix_used.contains(&slot.prn());
            if !(steered || ready) || !slot.is_active() {
                continue;
            }
            let Some(tx) = &self.tx[k] else {
                continue;
            };
            let p = predict(filter, tx, &ctx);
            let doppler_hz = -p.rate_m_s / L1_WAVELENGTH_M;
            let correction_chips = (tx.pseudorange_m - p.pseudorange_m) / CHIP_M;
            if correction_chips.abs() > MAX_CORRECTION_CHIPS {
                // The replica and the filter disagree by more than the code loop can pull in
                // (a wrong fix or a false lock): this channel stays on, or returns to, its own
                // loops.
                slot.channel.release();
                continue;
            }
            let cmd = VectorCommand {
                code_rate_hz: CA_CHIP_RATE_HZ * (1.0 + doppler_hz / L1_HZ)
                    + correction_chips / block_s,
                carrier_aid_hz: doppler_hz,
            };
            // A refused entry (not ready after all) leaves the channel on its own loops.
            let _ = slot.channel.steer(cmd);
        }
    }

    /// Start the filter from fix `sol` (its clock bias before the tag stepped by `step_m`
    /// after it).
    fn start(&mut self, end: SampleIndex, sol: &PvtSolution, step_m: f64) {
        let (Some(v), Some(d)) = (sol.velocity_m_s, sol.clock_drift_m_s) else {
            return;
        };
        let sigma_pos = 3.0 * sol.dop.pdop.max(1.0);
        self.filter = VectorFilter::new(
            self.cfg,
            &sol.position,
            &v,
            sol.clock_bias_m - step_m,
            d,
            sigma_pos,
            0.5,
            (sigma_pos, 0.5),
        )
        .ok();
        self.at = end;
    }
}

/// What the predictions need besides the filter.
struct Ctx<'a> {
    t_rx: GpsTime,
    store: &'a EphemerisStore,
    atmosphere: AtmosphereModel,
}

/// A replica's pseudorange at the block's end and the satellite's state at its transmit
/// time (found once per block, shared by the updates and the command).
struct TransmitTime {
    /// `c (t_rx - t_sv)`, with `t_sv` the replica's transmit time by the satellite clock, m.
    pseudorange_m: f64,
    sat: SatState,
}

fn transmit_time(
    obs: &ObservablesBuilder,
    k: usize,
    slot: &Slot,
    ctx: &Ctx,
) -> Option<TransmitTime> {
    if slot.awaiting_anchor || !slot.is_active() {
        return None;
    }
    let snap = ChannelSnapshot::of(&slot.channel);
    let tow = obs.transmit_tow_s(k, &snap)?;
    let dt = GpsTime::tow_difference(ctx.t_rx.tow_s(), tow);
    if !(0.0..0.2).contains(&dt) {
        return None;
    }
    let pseudorange_m = SPEED_OF_LIGHT_M_S * dt;
    let (_, sat) =
        model::transmit_state_from_pseudorange(ctx.store, slot.prn(), ctx.t_rx, pseudorange_m)?;
    Some(TransmitTime { pseudorange_m, sat })
}

/// The filter's predicted pseudorange, rate and line of sight of `prn` for a replica whose
/// pseudorange at the block's end is `tx` (the measurement model of [`crate::pvt::model`]: the
/// satellite state at the replica's transmit time, Sagnac, clocks and atmosphere).
fn predict(f: &VectorFilter, tx: &TransmitTime, ctx: &Ctx) -> Prediction {
    let sat = &tx.sat;
    let rx = model::ReceiverPoint::new(f.position());
    let pr = model::predict_pseudorange(sat, &rx, f.clock_bias_m(), &ctx.atmosphere, ctx.t_rx);
    let rate = model::predict_range_rate(
        sat,
        &pr.geometry,
        &rx.position,
        &f.velocity(),
        f.clock_drift_m_s(),
    );
    Prediction {
        pseudorange_m: pr.pseudorange_m,
        rate_m_s: rate.range_rate_m_s,
        los: Vector::from_vec(pr.geometry.los),
    }
}

/// The code and rate updates of one steered channel from this block's integrations.
fn update_channel(
    f: &mut VectorFilter,
    slot: &Slot,
    ctx: &Ctx,
    tx: &TransmitTime,
    stats: &mut InnovationStats,
) {
    let (mut dll, mut dll_var, mut fll, mut fll_var, mut n) = (0.0, 0.0, 0.0, 0.0, 0usize);
    let mut f_nco = 0.0;
    for e in &slot.output.epochs {
        let (Some(vd), Some(vf)) = (e.dll_var_chips2, e.fll_var_hz2) else {
            continue;
        };
        if e.state != ChannelState::BitSynced || !e.code_lock {
            continue;
        }
        dll += e.dll_error_chips;
        dll_var += vd;
        fll += e.fll_error_hz;
        fll_var += vf;
        f_nco += e.carrier_freq_hz;
        n += 1;
    }
    if n == 0 {
        return;
    }
    let nf = n as f64;
    let p = predict(f, tx, ctx);
    let code = Innovation::code(
        tx.pseudorange_m - CHIP_M * dll / nf - p.pseudorange_m,
        CHIP_M * CHIP_M * dll_var / (nf * nf),
        &p.los,
    );
    let o = f.update(&code);
    record(stats, o);
    // The rate prediction after the code update (linear rows: only the state moved).
    let p = predict(f, tx, ctx);
    let rate_meas = -L1_WAVELENGTH_M * (f_nco + fll) / nf;
    let rate = Innovation::rate(
        rate_meas - p.rate_m_s,
        L1_WAVELENGTH_M * L1_WAVELENGTH_M * fll_var / (nf * nf),
        &p.los,
    );
    let o = f.update(&rate);
    record(stats, o);
}

fn record(stats: &mut InnovationStats, o: crate::deep::vector::UpdateOutcome) {
    stats.updates += 1;
    if o.accepted {
        stats.nis_sum += o.nis;
    } else {
        stats.rejected += 1;
    }
    let n = stats.updates - stats.rejected;
    stats.nis_mean = (n > 0).then(|| stats.nis_sum / n as f64);
}
