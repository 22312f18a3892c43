//! Sample writers: every format the readers take, each with its SigMF sidecar.
//!
//! Inputs: complex (`Complex32`) or real (`f32`) samples in the format's integer units (an
//! int8 file holds `round(x)` clamped to -128..=127, halves to even; cu8 holds
//! `round(x + 127.5)` clamped to 0..=255, halves up; 2-bit files hold the nearest of
//! {-3, -1, +1, +3}; float files hold `x`).
//! Outputs: the data file and `FILE.sigmf-meta` (written by [`SampleWriter::finish`]), or the
//! same bytes in memory ([`SampleWriter::in_memory`], [`SampleWriter::finish_in_memory`]).
//! Units: Hz for the sample rate and centre frequency.
//! References: SigMF v1.0.0; RIFF WAVE (hound) for `.wav`, written as int16.

use crate::io::format::{SampleFormat, TwoBitOptions};
use crate::io::sigmf::write_sigmf;
use crate::io::IoError;
use num_complex::Complex32;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// What [`SampleWriter::finish`] produced.
#[derive(Debug, Clone, PartialEq)]
pub struct WrittenFile {
    /// The data file.
    pub path: PathBuf,
    /// Its SigMF sidecar.
    pub meta_path: PathBuf,
    /// Samples written (complex samples count once).
    pub samples: u64,
}

enum Sink {
    Raw(BufWriter<File>),
    /// The bytes a raw file would hold, kept in memory.
    Memory(Vec<u8>),
    /// Created on the first write, when the channel count (real or complex) is known.
    Wav(Option<hound::WavWriter<BufWriter<File>>>, Option<File>),
}

/// Writes samples in one format, then the sidecar.
pub struct SampleWriter {
    path: PathBuf,
    format: SampleFormat,
    two_bit: TwoBitOptions,
    fs_hz: f64,
    center_freq_hz: Option<f64>,
    sink: Sink,
    buf: Vec<u8>,
    /// Partly filled 2-bit byte and how many 2-bit fields it holds.
    pending: (u8, usize),
    samples: u64,
    wav_complex: Option<bool>,
}

impl std::fmt::Debug for SampleWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SampleWriter")
            .field("path", &self.path)
            .field("format", &self.format)
            .field("samples", &self.samples)
            .finish()
    }
}

#[inline]
fn to_i8(x: f32) -> u8 {
    round_clamped(x, -128.0, 127.0) as i8 as u8
}

#[inline]
fn to_i16(x: f32) -> [u8; 2] {
    (round_clamped(x, -32768.0, 32767.0) as i16).to_le_bytes()
}

#[inline]
fn to_u8_offset(x: f32) -> u8 {
    // round(x + 127.5) with halves rounded up = floor(x + 128).
    let v = (x + 128.0).clamp(0.0, 255.0);
    let r = round_clamped(v, 0.0, 255.0);
    (r - i32::from(r as f32 > v)) as u8
}

/// 1.5 * 2^23: adding it to |v| <= 2^22 leaves round-to-nearest(v) in the low mantissa bits.
const ROUND_MAGIC: f32 = 12_582_912.0;

/// `x` clamped to [lo, hi] (NaN gives `lo`) and rounded to the nearest integer, ties to even,
/// for |lo|, |hi| <= 2^22. Pure float adds and an integer subtract on the bit pattern: no
/// `round` library call and no saturating cast, so the format loops vectorise.
#[inline(always)]
fn round_clamped(x: f32, lo: f32, hi: f32) -> i32 {
    let v = x.max(lo).min(hi);
    ((v + ROUND_MAGIC).to_bits() as i32).wrapping_sub(ROUND_MAGIC.to_bits() as i32)
}

impl SampleWriter {
    /// Create `path` for `format` (2-bit formats: sign-magnitude, MSB first).
    /// `center_freq_hz` (RF centre frequency for the sidecar) takes an `f64` or an `Option`.
    pub fn create(
        path: impl AsRef<Path>,
        format: SampleFormat,
        fs_hz: f64,
        center_freq_hz: impl Into<Option<f64>>,
    ) -> Result<SampleWriter, IoError> {
        Self::create_with(
            path,
            format,
            TwoBitOptions::default(),
            fs_hz,
            center_freq_hz,
        )
    }

    /// Create `path` for `format` with explicit 2-bit packing options.
    pub fn create_with(
        path: impl AsRef<Path>,
        format: SampleFormat,
        two_bit: TwoBitOptions,
        fs_hz: f64,
        center_freq_hz: impl Into<Option<f64>>,
    ) -> Result<SampleWriter, IoError> {
        let center_freq_hz = center_freq_hz.into();
        let path = path.as_ref().to_path_buf();
        if !(fs_hz.is_finite() && fs_hz >= 1.0 && fs_hz <= f64::from(u32::MAX)) {
            return Err(IoError::InvalidValue {
                path,
                field: "sample rate",
                value: fs_hz,
                expected: "a positive finite rate in Hz (at most 2^32-1 for WAV)",
            });
        }
        if format == SampleFormat::Wav && fs_hz.fract() != 0.0 {
            return Err(IoError::InvalidValue {
                path,
                field: "sample rate",
                value: fs_hz,
                expected: "a whole number of hertz (the WAV header holds an integer rate)",
            });
        }
        let file = File::create(&path).map_err(|e| IoError::Write {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        let sink = if format == SampleFormat::Wav {
            Sink::Wav(None, Some(file))
        } else {
            Sink::Raw(BufWriter::with_capacity(1 << 16, file))
        };
        Ok(SampleWriter {
            path,
            format,
            two_bit,
            fs_hz,
            center_freq_hz,
            sink,
            buf: Vec::with_capacity(1 << 16),
            pending: (0, 0),
            samples: 0,
            wav_complex: None,
        })
    }

    /// A writer that keeps the bytes a raw file of `format` would hold in memory (for the
    /// simulator's in-memory path): every raw format, not WAV. `label` names it in messages.
    pub fn in_memory(
        label: impl AsRef<Path>,
        format: SampleFormat,
        two_bit: TwoBitOptions,
        fs_hz: f64,
        capacity_bytes: usize,
    ) -> Result<SampleWriter, IoError> {
        let path = label.as_ref().to_path_buf();
        if format == SampleFormat::Wav {
            return Err(IoError::Wav {
                path,
                reason: "in-memory samples hold a raw format (ci8, ci16, ...), not WAV".into(),
            });
        }
        Ok(SampleWriter {
            path,
            format,
            two_bit,
            fs_hz,
            center_freq_hz: None,
            sink: Sink::Memory(Vec::with_capacity(capacity_bytes)),
            buf: Vec::with_capacity(1 << 16),
            pending: (0, 0),
            samples: 0,
            wav_complex: None,
        })
    }

    /// Finish an [`Self::in_memory`] writer (padding a partial 2-bit byte as [`Self::finish`]
    /// does): the bytes and the sample count.
    pub fn finish_in_memory(mut self) -> Result<(Vec<u8>, u64), IoError> {
        self.pad_2bit()?;
        match std::mem::replace(&mut self.sink, Sink::Wav(None, None)) {
            Sink::Memory(bytes) => Ok((bytes, self.samples)),
            _ => Err(self.write_err("not an in-memory writer (use finish)")),
        }
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Samples written so far.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    fn write_err(&self, e: impl std::fmt::Display) -> IoError {
        IoError::Write {
            path: self.path.clone(),
            reason: e.to_string(),
        }
    }

    fn push_2bit(&mut self, value: f32) {
        let code = self.two_bit.coding.code(value);
        let (byte, k) = self.pending;
        let byte = byte | (code << self.two_bit.order.shift(k));
        if k == 3 {
            self.buf.push(byte);
            self.pending = (0, 0);
        } else {
            self.pending = (byte, k + 1);
        }
    }

    fn wav_samples(
        &mut self,
        complex: bool,
        values: &mut dyn Iterator<Item = f32>,
    ) -> Result<(), IoError> {
        if let Some(c) = self.wav_complex {
            if c != complex {
                return Err(IoError::WrongKind {
                    path: self.path.clone(),
                    given: if complex { "complex" } else { "real" },
                    format: format!("{}-channel wav", if c { 2 } else { 1 }),
                });
            }
        }
        self.wav_complex = Some(complex);
        let path = self.path.clone();
        let fs = self.fs_hz as u32;
        let Sink::Wav(writer, file) = &mut self.sink else {
            return Ok(());
        };
        if writer.is_none() {
            let spec = hound::WavSpec {
                channels: if complex { 2 } else { 1 },
                sample_rate: fs,
                bits_per_sample: 16,
                sample_format: hound::SampleFormat::Int,
            };
            let f = file.take().ok_or_else(|| IoError::Write {
                path: path.clone(),
                reason: "WAV writer already closed".to_string(),
            })?;
            *writer = Some(hound::WavWriter::new(BufWriter::new(f), spec).map_err(|e| {
                IoError::Write {
                    path: path.clone(),
                    reason: e.to_string(),
                }
            })?);
        }
        if let Some(w) = writer.as_mut() {
            for v in values {
                w.write_sample(v.round().clamp(-32768.0, 32767.0) as i16)
                    .map_err(|e| IoError::Write {
                        path: path.clone(),
                        reason: e.to_string(),
                    })?;
            }
        }
        Ok(())
    }

    /// Complete a partial 2-bit byte with +1 codes.
    fn pad_2bit(&mut self) -> Result<(), IoError> {
        if self.pending.1 > 0 {
            while self.pending.1 != 0 {
                self.push_2bit(1.0);
            }
            self.flush_buf()?;
        }
        Ok(())
    }

    fn flush_buf(&mut self) -> Result<(), IoError> {
        match &mut self.sink {
            Sink::Raw(w) => {
                if let Err(e) = w.write_all(&self.buf) {
                    return Err(IoError::Write {
                        path: self.path.clone(),
                        reason: e.to_string(),
                    });
                }
            }
            Sink::Memory(v) => v.extend_from_slice(&self.buf),
            Sink::Wav(..) => {}
        }
        self.buf.clear();
        Ok(())
    }

    /// Write complex samples (complex formats and WAV only).
    pub fn write_complex(&mut self, samples: &[Complex32]) -> Result<(), IoError> {
        if !self.format.is_complex() {
            return Err(IoError::WrongKind {
                path: self.path.clone(),
                given: "complex",
                format: self.format.name().to_string(),
            });
        }
        if self.format == SampleFormat::Wav {
            let mut it = samples.iter().flat_map(|c| [c.re, c.im]);
            self.wav_samples(true, &mut it)?;
            self.samples += samples.len() as u64;
            return Ok(());
        }
        for chunk in samples.chunks(8192) {
            match self.format {
                SampleFormat::Ci8 => {
                    let start = self.buf.len();
                    self.buf.resize(start + 2 * chunk.len(), 0);
                    for (o, c) in self.buf[start..].chunks_exact_mut(2).zip(chunk) {
                        o[0] = to_i8(c.re);
                        o[1] = to_i8(c.im);
                    }
                }
                SampleFormat::Cu8 => {
                    let start = self.buf.len();
                    self.buf.resize(start + 2 * chunk.len(), 0);
                    for (o, c) in self.buf[start..].chunks_exact_mut(2).zip(chunk) {
                        o[0] = to_u8_offset(c.re);
                        o[1] = to_u8_offset(c.im);
                    }
                }
                SampleFormat::Ci16 => {
                    for c in chunk {
                        self.buf.extend_from_slice(&to_i16(c.re));
                        self.buf.extend_from_slice(&to_i16(c.im));
                    }
                }
                SampleFormat::Cf32 => {
                    for c in chunk {
                        self.buf.extend_from_slice(&c.re.to_le_bytes());
                        self.buf.extend_from_slice(&c.im.to_le_bytes());
                    }
                }
                SampleFormat::C2 => {
                    for c in chunk {
                        self.push_2bit(c.re);
                        self.push_2bit(c.im);
                    }
                }
                _ => unreachable!("real formats rejected above"),
            }
            self.flush_buf()?;
        }
        self.samples += samples.len() as u64;
        Ok(())
    }

    /// Write real samples (real formats and WAV only).
    pub fn write_real(&mut self, samples: &[f32]) -> Result<(), IoError> {
        if self.format.is_complex() && self.format != SampleFormat::Wav {
            return Err(IoError::WrongKind {
                path: self.path.clone(),
                given: "real",
                format: self.format.name().to_string(),
            });
        }
        if self.format == SampleFormat::Wav {
            let mut it = samples.iter().copied();
            self.wav_samples(false, &mut it)?;
            self.samples += samples.len() as u64;
            return Ok(());
        }
        for chunk in samples.chunks(8192) {
            match self.format {
                SampleFormat::Ri8 => self.buf.extend(chunk.iter().map(|&x| to_i8(x))),
                SampleFormat::Ri16 => {
                    for &x in chunk {
                        self.buf.extend_from_slice(&to_i16(x));
                    }
                }
                SampleFormat::Rf32 => {
                    for &x in chunk {
                        self.buf.extend_from_slice(&x.to_le_bytes());
                    }
                }
                SampleFormat::R2 => {
                    for &x in chunk {
                        self.push_2bit(x);
                    }
                }
                _ => unreachable!("complex formats rejected above"),
            }
            self.flush_buf()?;
        }
        self.samples += samples.len() as u64;
        Ok(())
    }

    /// Flush the data (padding a partial 2-bit byte with +1 codes), close the file and write
    /// its SigMF sidecar (with the exact sample count, so padding is not read back).
    pub fn finish(mut self) -> Result<WrittenFile, IoError> {
        self.pad_2bit()?;
        let sink = std::mem::replace(&mut self.sink, Sink::Wav(None, None));
        match sink {
            Sink::Raw(mut w) => {
                w.flush().map_err(|e| self.write_err(e))?;
            }
            Sink::Memory(_) => {
                return Err(self.write_err("an in-memory writer (use finish_in_memory)"));
            }
            Sink::Wav(Some(w), _) => w.finalize().map_err(|e| self.write_err(e))?,
            Sink::Wav(None, file) => {
                // No samples: still a valid (empty, 1-channel) WAV file.
                if let Some(f) = file {
                    let spec = hound::WavSpec {
                        channels: 1,
                        sample_rate: self.fs_hz as u32,
                        bits_per_sample: 16,
                        sample_format: hound::SampleFormat::Int,
                    };
                    hound::WavWriter::new(BufWriter::new(f), spec)
                        .and_then(|w| w.finalize())
                        .map_err(|e| self.write_err(e))?;
                }
            }
        }
        // A real (1-channel) WAV file holds ri16 samples; a 2-channel one ci16.
        let datatype = match (self.format, self.wav_complex) {
            (SampleFormat::Wav, Some(false)) => SampleFormat::Ri16.sigmf_datatype(),
            (f, _) => f.sigmf_datatype(),
        };
        let meta_path = write_sigmf(
            &self.path,
            self.format,
            datatype,
            self.two_bit,
            self.fs_hz,
            self.center_freq_hz,
            self.samples,
        )?;
        Ok(WrittenFile {
            path: self.path.clone(),
            meta_path,
            samples: self.samples,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Halves, integers, near-halves and out-of-range values.
    fn probes() -> Vec<f32> {
        let mut v: Vec<f32> = (-1400..=1400).map(|k| k as f32 * 0.25).collect();
        for k in -300..300 {
            let x = k as f32 + 0.5;
            v.extend([x.next_down_compat(), x.next_up_compat()]);
        }
        v.extend([-1e9, 1e9, 40_000.0, -40_000.0, 1e-30, -0.0]);
        v
    }

    trait Ulp {
        fn next_down_compat(self) -> f32;
        fn next_up_compat(self) -> f32;
    }
    impl Ulp for f32 {
        fn next_down_compat(self) -> f32 {
            f32::from_bits(if self > 0.0 {
                self.to_bits() - 1
            } else {
                self.to_bits() + 1
            })
        }
        fn next_up_compat(self) -> f32 {
            f32::from_bits(if self > 0.0 {
                self.to_bits() + 1
            } else {
                self.to_bits() - 1
            })
        }
    }

    #[test]
    fn integer_conversions_round_to_nearest() {
        for x in probes() {
            let even = x.round_ties_even();
            assert_eq!(to_i8(x) as i8 as f32, even.clamp(-128.0, 127.0), "{x}");
            let i16v = i16::from_le_bytes(to_i16(x)) as f32;
            assert_eq!(i16v, even.clamp(-32768.0, 32767.0), "{x}");
            // cu8: halves round up (x + 127.5 is a half-integer for integer x).
            let up = (x + 128.0).floor().clamp(0.0, 255.0);
            assert_eq!(to_u8_offset(x) as f32, up, "{x}");
        }
        assert_eq!(to_u8_offset(0.0), 128);
        assert_eq!(to_u8_offset(-0.5), 127);
        assert_eq!(to_i8(f32::NAN) as i8, -128);
    }
}
