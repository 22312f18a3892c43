//! The block pump: reads a sample source in blocks that end exactly at every observation
//! epoch and wherever the caller needs a boundary (a search), and hands each block to the
//! channels while the next one is read (double-buffered, file input off the critical path).
//! [`Runner`] drives a fixed set of channels with it (for tools and tests that need tracking
//! only).
//!
//! Inputs: a [`SampleSource`], the block length (ms), the epoch interval (samples). Outputs:
//! blocks ([`SampleBlock`]) in order; for [`Runner`], per-channel [`ChannelOutput`]s after
//! every block and the channels at every epoch sample. Units: samples, ms.
//! References: Kaplan & Hegarty, 3rd ed., section 8.1 (receiver channel architecture).
//!
//! Determinism: each channel only reads the shared block and writes its own state, so the
//! results are identical whatever the thread count. A read error is returned after the block
//! before it has been handled, so a damaged or truncated file yields the results up to there.
//! Memory: two blocks of samples plus per-channel state, independent of file length.

use crate::dsp::SampleBlock;
use crate::io::{IoError, SampleSource};
use crate::tracking::{ChannelConfig, ChannelError, ChannelInit, ChannelOutput, TrackingChannel};
use crate::units::SampleIndex;
use num_complex::Complex32;
use rayon::prelude::*;

/// Double-buffered block reader with epoch-aligned block ends.
pub struct BlockPump {
    block_n: usize,
    epoch_n: u64,
    buf: Vec<Complex32>,
    next_buf: Vec<Complex32>,
    current: Option<(SampleIndex, usize)>,
    pending: Option<Result<Option<(SampleIndex, usize)>, IoError>>,
}

impl BlockPump {
    /// Blocks of at most `block_ms` at `fs_hz`, ending at every multiple of `epoch_samples`
    /// (0: no epochs).
    pub fn new(fs_hz: f64, block_ms: u32, epoch_samples: u64) -> BlockPump {
        let block_n = ((fs_hz * block_ms.max(1) as f64 * 1e-3) as usize).max(1);
        BlockPump {
            block_n,
            epoch_n: epoch_samples,
            buf: vec![Complex32::new(0.0, 0.0); block_n],
            next_buf: vec![Complex32::new(0.0, 0.0); block_n],
            current: None,
            pending: None,
        }
    }

    /// Samples in the block that starts at `pos`: up to the next epoch and to `stop`.
    fn len_at(&self, pos: u64, stop: Option<u64>) -> usize {
        let mut want = self.block_n as u64;
        if self.epoch_n > 0 {
            want = want.min(self.epoch_n - pos % self.epoch_n);
        }
        if let Some(s) = stop {
            if s > pos {
                want = want.min(s - pos);
            }
        }
        want as usize
    }

    /// Read the first block (from the source's position, ending at `stop` at the latest).
    pub fn start(&mut self, src: &mut SampleSource, stop: Option<u64>) -> Result<(), IoError> {
        let n = self.len_at(src.position().0, stop);
        self.current = src.read_block(&mut self.buf[..n])?;
        self.pending = None;
        Ok(())
    }

    /// Whether a block epoch ends at `end`.
    pub fn is_epoch(&self, end: SampleIndex) -> bool {
        self.epoch_n > 0 && end.0 % self.epoch_n == 0
    }

    /// Hand the current block to `work` while the next one (ending at `next_stop` at the
    /// latest) is read; returns the block processed, or `None` at the end of the source (or
    /// the read error of the block after the last one returned).
    pub fn advance<F>(
        &mut self,
        src: &mut SampleSource,
        next_stop: impl FnOnce(SampleIndex) -> Option<u64>,
        work: F,
    ) -> Result<Option<(SampleIndex, usize)>, IoError>
    where
        F: FnOnce(&SampleBlock) + Send,
    {
        if let Some(p) = self.pending.take() {
            self.current = p?;
            std::mem::swap(&mut self.buf, &mut self.next_buf);
        }
        let Some((at, len)) = self.current else {
            return Ok(None);
        };
        let end = at + len as u64;
        let want = self.len_at(end.0, next_stop(end));
        let block = SampleBlock {
            start: at,
            samples: &self.buf[..len],
        };
        let next_buf = &mut self.next_buf;
        let (_, next) = rayon::join(|| work(&block), || src.read_block(&mut next_buf[..want]));
        self.pending = Some(next);
        Ok(Some((at, len)))
    }
}

/// Channels advanced together over a source (no decoding, no observables).
#[derive(Debug, Clone)]
pub struct Runner {
    channels: Vec<TrackingChannel>,
    outputs: Vec<ChannelOutput>,
}

impl Runner {
    /// Channels from `inits` with one configuration.
    pub fn new(cfg: &ChannelConfig, inits: &[ChannelInit]) -> Result<Self, ChannelError> {
        let channels = inits
            .iter()
            .map(|i| TrackingChannel::new(cfg, i))
            .collect::<Result<Vec<_>, _>>()?;
        let outputs = vec![ChannelOutput::default(); channels.len()];
        Ok(Runner { channels, outputs })
    }

    /// The channels, in the order of the inits.
    pub fn channels(&self) -> &[TrackingChannel] {
        &self.channels
    }

    /// Advance every channel through `block` (in parallel); returns the outputs of this block
    /// in channel order.
    pub fn process_block(&mut self, block: &SampleBlock) -> &[ChannelOutput] {
        process_channels(&mut self.channels, &mut self.outputs, block);
        &self.outputs
    }

    /// Run over the whole source in blocks of `block_ms`, calling `on_block(channels,
    /// outputs)` after each block. Returns the number of samples read.
    pub fn run_source(
        &mut self,
        src: &mut SampleSource,
        block_ms: u32,
        on_block: impl FnMut(&[TrackingChannel], &[ChannelOutput]),
    ) -> Result<u64, IoError> {
        self.run_source_epochs(src, block_ms, None, on_block, |_, _| {})
    }

    /// As [`Runner::run_source`], and with `epoch_samples = Some(n)` blocks also end at every
    /// multiple of `n` samples, where `on_epoch(sample, channels)` is called after
    /// `on_block`: every channel's NCO state is then exactly at that sample (the common
    /// receiver epoch for observables).
    pub fn run_source_epochs(
        &mut self,
        src: &mut SampleSource,
        block_ms: u32,
        epoch_samples: Option<u64>,
        mut on_block: impl FnMut(&[TrackingChannel], &[ChannelOutput]),
        mut on_epoch: impl FnMut(SampleIndex, &[TrackingChannel]),
    ) -> Result<u64, IoError> {
        let mut pump = BlockPump::new(src.fs_hz(), block_ms, epoch_samples.unwrap_or(0));
        pump.start(src, None)?;
        let mut total = 0u64;
        loop {
            let (channels, outputs) = (&mut self.channels, &mut self.outputs);
            let Some((start, len)) =
                pump.advance(src, |_| None, |b| process_channels(channels, outputs, b))?
            else {
                break;
            };
            on_block(&self.channels, &self.outputs);
            total += len as u64;
            let end = start + len as u64;
            if pump.is_epoch(end) {
                on_epoch(end, &self.channels);
            }
        }
        Ok(total)
    }
}

/// Every channel through `block`, in parallel, each into its own (cleared) output.
pub fn process_channels(
    channels: &mut [TrackingChannel],
    outputs: &mut [ChannelOutput],
    block: &SampleBlock,
) {
    channels
        .par_iter_mut()
        .zip(outputs.par_iter_mut())
        .for_each(|(ch, out)| {
            out.clear();
            ch.process(block, out);
        });
}
