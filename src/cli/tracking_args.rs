//! Command-line flags for the tracking loops, shared by `process` and `track`.
//!
//! Inputs: `--pll-bw --fll-bw --dll-bw --coherent-ms --correlator-spacing` (the settings after
//! bit sync, where a channel spends its run; the pull-in and 1 ms phases keep their defaults).
//! Outputs: a [`ChannelConfig`] for [`crate::receiver::ReceiverConfig::tracking`].
//! Units: Hz, ms, chips. References: Kaplan & Hegarty, 3rd ed., section 8.5 (loop bandwidth
//! and coherent time: Bn T below about 0.3 for a stable loop).

use crate::tracking::ChannelConfig;
use clap::Args;

/// Tracking-loop settings after bit sync [defaults: the receiver's documented ones].
#[derive(Args, Debug, Clone, PartialEq, Default)]
pub struct TrackingArgs {
    /// PLL noise bandwidth after bit sync, Hz [default: 15]
    #[arg(long = "pll-bw", value_name = "HZ")]
    pub pll_bn_hz: Option<f64>,
    /// FLL-assist noise bandwidth after bit sync, Hz (0: none) [default: 0]
    #[arg(long = "fll-bw", value_name = "HZ")]
    pub fll_bn_hz: Option<f64>,
    /// DLL noise bandwidth after bit sync, Hz [default: 0.5]
    #[arg(long = "dll-bw", value_name = "HZ")]
    pub dll_bn_hz: Option<f64>,
    /// Coherent integration after bit sync, ms: 1, 2, 4, 5, 10 or 20 [default: 10]
    #[arg(long = "coherent-ms", value_name = "MS")]
    pub coherent_ms: Option<u32>,
    /// Early-late correlator spacing after bit sync, chips [default: 0.4]
    #[arg(long = "correlator-spacing", value_name = "CHIPS")]
    pub spacing_chips: Option<f64>,
}

impl TrackingArgs {
    /// `base` with the flags given applied (checked by `ChannelConfig::validate` at the
    /// source's sample rate when the receiver starts).
    pub fn apply(&self, base: ChannelConfig) -> ChannelConfig {
        let mut c = base;
        let n = &mut c.narrow;
        if let Some(v) = self.pll_bn_hz {
            n.pll_bn_hz = v;
        }
        if let Some(v) = self.fll_bn_hz {
            n.fll_bn_hz = v;
        }
        if let Some(v) = self.dll_bn_hz {
            n.dll_bn_hz = v;
        }
        if let Some(v) = self.coherent_ms {
            n.coherent_ms = v;
        }
        if let Some(v) = self.spacing_chips {
            n.early_offset_chips = v / 2.0;
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each flag lands in the narrow (after bit sync) settings; the spacing is twice the
    /// early-prompt offset; unset flags keep the defaults.
    #[test]
    fn flags_set_the_narrow_settings() {
        let base = ChannelConfig::new(4e6);
        let a = TrackingArgs {
            pll_bn_hz: Some(8.0),
            dll_bn_hz: Some(0.2),
            coherent_ms: Some(20),
            spacing_chips: Some(0.2),
            ..Default::default()
        };
        let c = a.apply(base);
        assert_eq!(c.narrow.pll_bn_hz, 8.0);
        assert_eq!(c.narrow.dll_bn_hz, 0.2);
        assert_eq!(c.narrow.coherent_ms, 20);
        assert_eq!(c.narrow.early_offset_chips, 0.1);
        assert_eq!(c.narrow.fll_bn_hz, base.narrow.fll_bn_hz);
        assert_eq!(c.pull_in, base.pull_in);
        assert_eq!(TrackingArgs::default().apply(base), base);
    }
}
