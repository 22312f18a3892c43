//! The sample source: an IF file read in streamed chunks and handed out as complex baseband
//! blocks.
//!
//! Inputs: a [`SourceConfig`] (path, format, sample rate, IF, Q negation, window) and any
//! metadata the file carries (a SigMF sidecar, a WAV header). Outputs: blocks of
//! `Complex32` complex baseband at `fs`, stamped with [`SampleIndex`] (index 0 is the first
//! sample after `--skip-s`). Units: Hz, seconds; sample values in the format's integer units.
//!
//! Memory: the file is read with positioned reads (`pread`) of at most [`READ_CHUNK_BYTES`]
//! into one reused buffer, so the resident memory of a run does not grow with the file length
//! (a memory map counted every page read towards the resident set: 320 MB for a 40 s, 4 MHz
//! ci8 file). [`SampleSource::from_memory`] reads the same bytes from memory instead of a file
//! (the simulator's in-memory path for sweeps): the caller holds the whole recording (ci8:
//! 2 bytes a sample, 8 MB/s at 4 MHz), and the chunks are copied from it and decoded by the
//! same code, so the samples are bit-identical to those of the file.
//!
//! Precedence: command-line values first, then metadata; when both are given and disagree the
//! open fails with [`IoError::Conflict`] naming both values (never a guess).
//! Real input (any IF, including IFs above fs/2 when bandpass sampled) and complex input with a
//! non-zero `--if` are mixed to 0 Hz here, at the door (see [`crate::io::decode`] for the image
//! this leaves at -2·IF and why the correlators reject it); the rest of the receiver sees only
//! complex baseband.
//!
//! References: SigMF v1.0.0; GNSS-SDR `File_Signal_Source` (item types); MAX2771 data sheet
//! (the PocketSDR front end's I - jQ output, read with `--q-negate`).

use crate::io::decode::{Decoder, Mixer};
use crate::io::format::{SampleFormat, TwoBitOptions};
use crate::io::sigmf::{find_sidecar, read_sigmf, SigmfMeta, DATA_EXT, META_EXT};
use crate::io::wav::wav_layout;
use crate::io::{IoError, IoWarning};
use crate::units::SampleIndex;
use num_complex::Complex32;
use std::fs::File;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, PoisonError};

/// Lowest sample rate accepted for complex samples, Hz (C/A main lobe is 2.046 MHz wide; a
/// complex rate of 1 MHz keeps its central half).
pub const MIN_COMPLEX_FS_HZ: f64 = 1.0e6;
/// Lowest sample rate accepted for real samples, Hz (twice the complex minimum, Nyquist).
pub const MIN_REAL_FS_HZ: f64 = 2.0e6;
/// Half-width of the band around 0 Hz that the real-input image must avoid, Hz (C/A chip rate,
/// IS-GPS-200 3.3.2.3: main lobe ±1.023 MHz).
pub const IMAGE_GUARD_HZ: f64 = 1.023e6;
/// Relative tolerance when comparing a flag's sample rate with the metadata's.
const RATE_REL_TOL: f64 = 1e-9;
/// Most bytes read from the file per positioned read, and the size of the one read buffer.
pub const READ_CHUNK_BYTES: usize = 1 << 18;

/// How to open a sample file. Unset options come from the metadata (sidecar or WAV header).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SourceConfig {
    /// The sample file (raw, `.sigmf-data`, `.wav`; a `.sigmf-meta` path opens its data file).
    pub path: PathBuf,
    /// Sample format; `None` = from the sidecar or the `.wav` extension.
    pub format: Option<SampleFormat>,
    /// Sample rate, Hz; `None` = from the sidecar or WAV header.
    pub fs_hz: Option<f64>,
    /// Intermediate frequency to mix to 0 Hz, Hz; `None` = 0.
    pub if_hz: Option<f64>,
    /// Negate Q (front ends that store I - jQ); for real input, conjugate after mixing.
    pub q_negate: bool,
    /// Seconds to skip at the start of the file.
    pub skip_s: f64,
    /// Seconds to read after the skip; `None` = to the end.
    pub duration_s: Option<f64>,
    /// 2-bit coding and bit order; `None` = from the sidecar, else the default
    /// (sign-magnitude, MSB first).
    pub two_bit: Option<TwoBitOptions>,
}

impl SourceConfig {
    /// A config for `path` with everything else unset.
    pub fn new(path: impl Into<PathBuf>) -> SourceConfig {
        SourceConfig {
            path: path.into(),
            format: None,
            fs_hz: None,
            if_hz: None,
            q_negate: false,
            skip_s: 0.0,
            duration_s: None,
            two_bit: None,
        }
    }

    /// Set the format.
    pub fn with_format(mut self, format: SampleFormat) -> Self {
        self.format = Some(format);
        self
    }

    /// Set the sample rate, Hz.
    pub fn with_fs_hz(mut self, fs_hz: f64) -> Self {
        self.fs_hz = Some(fs_hz);
        self
    }

    /// Set the IF, Hz.
    pub fn with_if_hz(mut self, if_hz: f64) -> Self {
        self.if_hz = Some(if_hz);
        self
    }
}

/// Where the bytes come from.
enum Backing {
    File(File),
    /// The whole recording, as a file would hold it.
    Memory(Arc<[u8]>),
}

impl std::fmt::Debug for Backing {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Backing::File(file) => f.debug_tuple("File").field(file).finish(),
            Backing::Memory(b) => write!(f, "Memory({} bytes)", b.len()),
        }
    }
}

/// What opening found about the data layout, before the rate and window are resolved.
struct Layout {
    format: SampleFormat,
    raw_format: SampleFormat,
    two_bit: TwoBitOptions,
    /// Byte offset of the first sample, and the bytes of sample data from there.
    data_offset: u64,
    data_len: u64,
    /// Length of the whole file (or memory buffer), bytes.
    file_len: u64,
    /// The sample rate a WAV header states, Hz.
    header_fs: Option<f64>,
}

impl Layout {
    /// Raw samples of `format` from byte 0 to the end of `len` bytes.
    fn raw(format: SampleFormat, two_bit: TwoBitOptions, len: u64) -> Layout {
        Layout {
            format,
            raw_format: format,
            two_bit,
            data_offset: 0,
            data_len: len,
            file_len: len,
            header_fs: None,
        }
    }
}

/// A sample file (or a recording in memory), read in chunks and decoded at the door to complex
/// baseband.
#[derive(Debug)]
pub struct SampleSource {
    path: PathBuf,
    data: Backing,
    /// Byte offset of the first sample in the file (WAV header length; 0 for raw files).
    data_offset: u64,
    /// Bytes of sample data from `data_offset`.
    data_len: u64,
    /// The read buffer, reused by every read (`read_at` takes `&self`: channels may share it).
    scratch: Mutex<Vec<u8>>,
    /// A read error met by [`Self::read_at`], handed out by the next [`Self::read_block`].
    read_error: Mutex<Option<IoError>>,
    format: SampleFormat,
    raw_format: SampleFormat,
    decoder: Decoder,
    mixer: Option<Mixer>,
    fs_hz: f64,
    if_hz: f64,
    q_negate: bool,
    center_freq_hz: Option<f64>,
    file_samples: u64,
    window_start: u64,
    window_len: u64,
    pos: u64,
    sidecar: Option<PathBuf>,
    warnings: Vec<IoWarning>,
}

fn conflict(
    path: &Path,
    field: &str,
    first_origin: &str,
    first: String,
    second_origin: &str,
    second: String,
) -> IoError {
    IoError::Conflict {
        path: path.to_path_buf(),
        field: field.to_string(),
        detail: format!("{first_origin} says {first}, {second_origin} says {second}"),
    }
}

fn rates_agree(a: f64, b: f64) -> bool {
    (a - b).abs() <= RATE_REL_TOL * a.abs().max(b.abs())
}

fn open_err(path: &Path) -> impl FnOnce(std::io::Error) -> IoError + '_ {
    move |source| IoError::Open {
        path: path.to_path_buf(),
        source,
    }
}

impl SampleSource {
    /// Open a sample file; see [`SourceConfig`] for where each value comes from.
    pub fn open(cfg: &SourceConfig) -> Result<SampleSource, IoError> {
        let mut path = cfg.path.clone();
        if path.extension().and_then(|e| e.to_str()) == Some(META_EXT) {
            path = path.with_extension(DATA_EXT);
        }
        let file = std::fs::File::open(&path).map_err(open_err(&path))?;
        let sidecar = find_sidecar(&path);
        let meta = match &sidecar {
            Some(p) => read_sigmf(p)?,
            None => SigmfMeta::default(),
        };
        let meta_name = sidecar
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_default();

        // Format: flag, then sidecar, then extension.
        let is_wav_ext = path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case("wav"));
        let format = match (cfg.format, meta.format) {
            (Some(f), Some(m)) if f != m && !(f == SampleFormat::Wav && is_wav_ext) => {
                return Err(conflict(
                    sidecar.as_deref().unwrap_or(&path),
                    "format",
                    "--format",
                    f.name().to_string(),
                    &meta_name,
                    m.name().to_string(),
                ))
            }
            (Some(f), _) => f,
            (None, Some(m)) if !is_wav_ext => m,
            (None, _) if is_wav_ext => SampleFormat::Wav,
            (None, _) => return Err(IoError::NoFormat { path }),
        };

        // 2-bit options: flag, then sidecar.
        let two_bit = match (cfg.two_bit, meta.two_bit) {
            (Some(c), Some(m))
                if c != m && matches!(format, SampleFormat::R2 | SampleFormat::C2) =>
            {
                return Err(conflict(
                    sidecar.as_deref().unwrap_or(&path),
                    "2-bit packing",
                    "--two-bit-coding/--two-bit-order",
                    format!("{}/{}", c.coding.name(), c.order.name()),
                    &meta_name,
                    format!("{}/{}", m.coding.name(), m.order.name()),
                ))
            }
            (Some(c), _) => c,
            (None, Some(m)) => m,
            (None, None) => TwoBitOptions::default(),
        };

        // Layout and header rate (WAV), else the raw file.
        let file_len = file.metadata().map_err(open_err(&path))?.len();
        let layout = if format == SampleFormat::Wav {
            let w = wav_layout(&path)?;
            Layout {
                raw_format: w.format,
                data_offset: w.data_offset,
                data_len: w.data_len,
                header_fs: Some(w.fs_hz),
                ..Layout::raw(format, two_bit, file_len)
            }
        } else {
            Layout::raw(format, two_bit, file_len)
        };
        Self::assemble(cfg, path, Backing::File(file), sidecar, meta, layout)
    }

    /// A source over a recording held in memory: `bytes` as the file would hold them (e.g. the
    /// simulator's [`crate::sim::run::simulate_in_memory`]). `cfg.path` only names the data in
    /// messages; the format and sample rate must be given (there is no sidecar), and raw
    /// formats only (a WAV header is a file's). The window, IF, Q negation and 2-bit options
    /// apply as for a file, and the samples handed out are bit-identical to the file's.
    pub fn from_memory(cfg: &SourceConfig, bytes: Arc<[u8]>) -> Result<SampleSource, IoError> {
        let path = cfg.path.clone();
        let format = cfg
            .format
            .ok_or_else(|| IoError::NoFormat { path: path.clone() })?;
        if format == SampleFormat::Wav {
            return Err(IoError::Wav {
                path,
                reason: "in-memory samples hold a raw format (ci8, ci16, ...); a WAV recording \
                         must be read from its file"
                    .to_string(),
            });
        }
        let layout = Layout::raw(format, cfg.two_bit.unwrap_or_default(), bytes.len() as u64);
        let meta = SigmfMeta::default();
        Self::assemble(cfg, path, Backing::Memory(bytes), None, meta, layout)
    }

    /// Resolve the rate, IF and window of an opened layout (shared by files and memory).
    fn assemble(
        cfg: &SourceConfig,
        path: PathBuf,
        data: Backing,
        sidecar: Option<PathBuf>,
        meta: SigmfMeta,
        layout: Layout,
    ) -> Result<SampleSource, IoError> {
        let Layout {
            format,
            raw_format,
            two_bit,
            data_offset,
            data_len,
            file_len,
            header_fs,
        } = layout;
        let meta_name = sidecar
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_default();
        // Sample rate: flag, then sidecar, then header; any two given must agree.
        let mut fs: Option<(f64, String)> = cfg.fs_hz.map(|v| (v, "--fs".to_string()));
        for (value, origin, meta_path) in [
            (meta.sample_rate_hz, meta_name.clone(), sidecar.clone()),
            (header_fs, "the WAV header".to_string(), Some(path.clone())),
        ] {
            if let Some(v) = value {
                match &fs {
                    Some((f, o)) if !rates_agree(*f, v) => {
                        return Err(conflict(
                            meta_path.as_deref().unwrap_or(&path),
                            "sample rate (Hz)",
                            o,
                            format!("{f}"),
                            &origin,
                            format!("{v}"),
                        ))
                    }
                    Some(_) => {}
                    None => fs = Some((v, origin)),
                }
            }
        }
        let fs_hz = fs
            .map(|(v, _)| v)
            .ok_or_else(|| IoError::NoSampleRate { path: path.clone() })?;
        let complex = raw_format.is_complex();
        let (min_hz, kind) = if complex {
            (MIN_COMPLEX_FS_HZ, "complex")
        } else {
            (MIN_REAL_FS_HZ, "real")
        };
        if !(fs_hz.is_finite() && fs_hz >= min_hz) {
            return Err(IoError::SampleRateTooLow {
                path,
                fs_hz,
                min_hz,
                kind,
            });
        }

        let if_hz = cfg.if_hz.unwrap_or(0.0);
        if !if_hz.is_finite() {
            return Err(IoError::InvalidValue {
                path,
                field: "--if",
                value: if_hz,
                expected: "a finite frequency in Hz",
            });
        }

        let mut warnings = Vec::new();
        let decoder = Decoder::new(raw_format, two_bit, cfg.q_negate && complex);
        let (mut file_samples, tail) = decoder.samples_in(data_len as usize);
        if tail > 0 {
            warnings.push(IoWarning::PartialSample {
                path: path.clone(),
                tail_bytes: tail,
            });
        }
        if let Some(n) = meta.sample_count {
            file_samples = file_samples.min(n);
        }
        if file_samples == 0 {
            return Err(IoError::Empty {
                path,
                bytes: data_len,
                format: raw_format.name().to_string(),
            });
        }

        // Window.
        if !(cfg.skip_s.is_finite() && cfg.skip_s >= 0.0) {
            return Err(IoError::InvalidValue {
                path,
                field: "--skip-s",
                value: cfg.skip_s,
                expected: "a non-negative number of seconds",
            });
        }
        let window_start = (cfg.skip_s * fs_hz).round() as u64;
        if window_start >= file_samples {
            return Err(IoError::SkipBeyondEnd {
                path,
                skip_s: cfg.skip_s,
                file_duration_s: file_samples as f64 / fs_hz,
            });
        }
        let available = file_samples - window_start;
        let window_len = match cfg.duration_s {
            None => available,
            Some(d) => {
                if !(d.is_finite() && d > 0.0) {
                    return Err(IoError::InvalidValue {
                        path,
                        field: "--duration-s",
                        value: d,
                        expected: "a positive number of seconds",
                    });
                }
                let want = ((d * fs_hz).round() as u64).max(1);
                if want > available {
                    warnings.push(IoWarning::DurationTruncated {
                        path: path.clone(),
                        requested_s: d,
                        available_s: available as f64 / fs_hz,
                    });
                }
                want.min(available)
            }
        };

        let conjugate = cfg.q_negate && !complex;
        let mixer = (if_hz != 0.0 || conjugate).then(|| Mixer::new(if_hz, fs_hz, conjugate));
        if !complex {
            let image_hz = (-2.0 * if_hz).rem_euclid(fs_hz);
            let image_hz = if image_hz > fs_hz / 2.0 {
                image_hz - fs_hz
            } else {
                image_hz
            };
            if image_hz.abs() < IMAGE_GUARD_HZ && if_hz != 0.0 {
                warnings.push(IoWarning::ImageOverlap {
                    path: path.clone(),
                    if_hz,
                    image_hz,
                });
            }
        }

        let data_len = data_len.min(file_len.saturating_sub(data_offset));

        Ok(SampleSource {
            path,
            data,
            data_offset,
            data_len,
            scratch: Mutex::new(Vec::new()),
            read_error: Mutex::new(None),
            format,
            raw_format,
            decoder,
            mixer,
            fs_hz,
            if_hz,
            q_negate: cfg.q_negate,
            center_freq_hz: meta.frequency_hz,
            file_samples,
            window_start,
            window_len,
            pos: 0,
            sidecar,
            warnings,
        })
    }

    /// The data file being read.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The sidecar that was read, if any.
    pub fn sidecar(&self) -> Option<&Path> {
        self.sidecar.as_deref()
    }

    /// The file's format (as named: `wav` for WAV files).
    pub fn format(&self) -> SampleFormat {
        self.format
    }

    /// The raw layout decoded (for WAV: ci16, cf32, ri16 or rf32).
    pub fn raw_format(&self) -> SampleFormat {
        self.raw_format
    }

    /// The 2-bit packing in use (meaningful for r2/c2).
    pub fn two_bit(&self) -> TwoBitOptions {
        self.decoder.two_bit()
    }

    /// True when the file holds complex samples (false: real, mixed to baseband at the door).
    pub fn is_complex(&self) -> bool {
        self.raw_format.is_complex()
    }

    /// Sample rate, Hz (the output rate too: mixing does not resample).
    pub fn fs_hz(&self) -> f64 {
        self.fs_hz
    }

    /// The IF mixed to 0 Hz, Hz.
    pub fn if_hz(&self) -> f64 {
        self.if_hz
    }

    /// Whether Q is negated (complex) or the mixed output conjugated (real).
    pub fn q_negate(&self) -> bool {
        self.q_negate
    }

    /// RF centre frequency from the sidecar, Hz.
    pub fn center_freq_hz(&self) -> Option<f64> {
        self.center_freq_hz
    }

    /// Samples in the window (after `--skip-s`, limited by `--duration-s`).
    pub fn len_samples(&self) -> u64 {
        self.window_len
    }

    /// Duration of the window, s.
    pub fn duration_s(&self) -> f64 {
        self.window_len as f64 / self.fs_hz
    }

    /// Whole samples in the file.
    pub fn file_samples(&self) -> u64 {
        self.file_samples
    }

    /// Index within the file of the window's first sample (`SampleIndex(0)`).
    pub fn window_start(&self) -> u64 {
        self.window_start
    }

    /// Things tolerated while opening (partial tail, truncated duration, image overlap).
    pub fn warnings(&self) -> &[IoWarning] {
        &self.warnings
    }

    /// The index of the next sample [`Self::read_block`] hands out.
    pub fn position(&self) -> SampleIndex {
        SampleIndex(self.pos)
    }

    /// Move the read position (clamped to the window end).
    pub fn seek(&mut self, at: SampleIndex) {
        self.pos = at.0.min(self.window_len);
    }

    /// Fill `out` from `start` (window index) without moving the read position; returns how
    /// many samples were written (fewer at the window end, 0 past it), or the read error.
    pub fn try_read_at(&self, start: SampleIndex, out: &mut [Complex32]) -> Result<usize, IoError> {
        if start.0 >= self.window_len {
            return Ok(0);
        }
        let n = (self.window_len - start.0).min(out.len() as u64) as usize;
        let (unit_bytes, unit_samples) = self.decoder.format().unit();
        let (unit_bytes_u64, unit_samples_u64) = (unit_bytes as u64, unit_samples as u64);
        let mut buf = self.scratch.lock().unwrap_or_else(PoisonError::into_inner);
        if buf.len() < READ_CHUNK_BYTES {
            buf.resize(READ_CHUNK_BYTES, 0);
        }
        let units_per_chunk = READ_CHUNK_BYTES / unit_bytes;
        let mut done = 0usize;
        while done < n {
            let sample = self.window_start + start.0 + done as u64;
            let byte = sample / unit_samples_u64 * unit_bytes_u64;
            let sub = (sample % unit_samples_u64) as usize;
            let units = (sub + (n - done))
                .div_ceil(unit_samples)
                .min(units_per_chunk);
            let want =
                ((units * unit_bytes) as u64).min(self.data_len.saturating_sub(byte)) as usize;
            if want == 0 {
                break;
            }
            let chunk = &mut buf[..want];
            self.read_exact_at(chunk, self.data_offset + byte)?;
            let got = self.decoder.decode(chunk, sub as u64, &mut out[done..n]);
            if got == 0 {
                break;
            }
            if let Some(m) = &self.mixer {
                m.mix(sample, &mut out[done..done + got]);
            }
            done += got;
        }
        Ok(done)
    }

    /// Fill `buf` from byte `offset` of the file; a file that became shorter than it was when
    /// opened is an error.
    fn read_exact_at(&self, buf: &mut [u8], offset: u64) -> Result<(), IoError> {
        let file = match &self.data {
            Backing::File(file) => file,
            Backing::Memory(bytes) => {
                let start = usize::try_from(offset).unwrap_or(usize::MAX);
                let Some(src) = start
                    .checked_add(buf.len())
                    .and_then(|end| bytes.get(start..end))
                else {
                    return Err(IoError::Open {
                        path: self.path.clone(),
                        source: std::io::Error::new(
                            std::io::ErrorKind::UnexpectedEof,
                            format!(
                                "the samples in memory end at byte {}, before byte {}",
                                bytes.len(),
                                offset + buf.len() as u64
                            ),
                        ),
                    });
                };
                buf.copy_from_slice(src);
                return Ok(());
            }
        };
        let mut filled = 0;
        while filled < buf.len() {
            match file.read_at(&mut buf[filled..], offset + filled as u64) {
                Ok(0) => {
                    return Err(IoError::Open {
                        path: self.path.clone(),
                        source: std::io::Error::new(
                            std::io::ErrorKind::UnexpectedEof,
                            format!(
                                "the file ends at byte {}, before the {} bytes it held when opened",
                                offset + filled as u64,
                                self.data_offset + self.data_len
                            ),
                        ),
                    })
                }
                Ok(k) => filled += k,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(source) => {
                    return Err(IoError::Open {
                        path: self.path.clone(),
                        source,
                    })
                }
            }
        }
        Ok(())
    }

    /// As [`Self::try_read_at`], for callers that treat a short read as the end of the data:
    /// on a read error it returns 0 and keeps the error, which the next [`Self::read_block`]
    /// returns.
    pub fn read_at(&self, start: SampleIndex, out: &mut [Complex32]) -> usize {
        match self.try_read_at(start, out) {
            Ok(n) => n,
            Err(e) => {
                *self
                    .read_error
                    .lock()
                    .unwrap_or_else(PoisonError::into_inner) = Some(e);
                0
            }
        }
    }

    /// The next block: fills up to `out.len()` samples and returns the index of the first one
    /// and how many were written, or `None` at the end of the window.
    pub fn read_block(
        &mut self,
        out: &mut [Complex32],
    ) -> Result<Option<(SampleIndex, usize)>, IoError> {
        if let Some(e) = self
            .read_error
            .get_mut()
            .unwrap_or_else(PoisonError::into_inner)
            .take()
        {
            return Err(e);
        }
        let at = SampleIndex(self.pos);
        let n = self.try_read_at(at, out)?;
        if n == 0 {
            return Ok(None);
        }
        self.pos += n as u64;
        Ok(Some((at, n)))
    }

    /// The whole window as one vector (from index 0, whatever the read position).
    pub fn read_all(&self) -> Vec<Complex32> {
        let mut v = vec![Complex32::new(0.0, 0.0); self.window_len as usize];
        let n = self.read_at(SampleIndex(0), &mut v);
        v.truncate(n);
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn source_can_be_shared_across_threads() {
        // `read_at` takes `&self`, so channels may read one file in parallel (rayon).
        fn assert_send_sync<T: Send + Sync>() {}
        assert_send_sync::<SampleSource>();
        assert_send_sync::<IoError>();
    }

    fn temp_file(tag: &str, bytes: &[u8]) -> PathBuf {
        let p = std::env::temp_dir().join(format!("gnssrx_source_{tag}_{}", std::process::id()));
        std::fs::write(&p, bytes).unwrap();
        p
    }

    #[test]
    fn chunked_reads_equal_one_decode_of_the_whole_file() {
        use rand::{Rng, SeedableRng};
        const SEED: u64 = 0x5eed_50c5;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(SEED);
        let bytes: Vec<u8> = (0..3 * READ_CHUNK_BYTES + 13).map(|_| rng.gen()).collect();
        for format in [
            SampleFormat::R2,
            SampleFormat::C2,
            SampleFormat::Ci8,
            SampleFormat::Ci16,
            SampleFormat::Cf32,
        ] {
            let path = temp_file(format.name(), &bytes);
            let src = SampleSource::open(
                &SourceConfig::new(&path)
                    .with_format(format)
                    .with_fs_hz(4.0e6),
            )
            .unwrap();
            let decoder = Decoder::new(format, TwoBitOptions::default(), false);
            let total = src.len_samples() as usize;
            let mut whole = vec![Complex32::new(0.0, 0.0); total];
            assert_eq!(decoder.decode(&bytes, 0, &mut whole), total);
            // Odd starts and lengths across chunk and byte boundaries, and the file end.
            for (start, len) in [(0, total), (1, 7), (3, total - 3), (total / 2 + 1, total)] {
                let mut out = vec![Complex32::new(0.0, 0.0); len];
                let n = src
                    .try_read_at(SampleIndex(start as u64), &mut out)
                    .unwrap();
                assert_eq!(n, len.min(total - start), "{format:?} {start}");
                // Bitwise: random cf32 bytes hold NaNs.
                let bits = |v: &[Complex32]| -> Vec<(u32, u32)> {
                    v.iter().map(|c| (c.re.to_bits(), c.im.to_bits())).collect()
                };
                assert!(
                    bits(&out[..n]) == bits(&whole[start..start + n]),
                    "{format:?} {start}"
                );
            }
            std::fs::remove_file(&path).ok();
        }
    }

    #[test]
    fn a_file_truncated_after_opening_is_a_read_error() {
        let path = temp_file("truncated", &[1u8; 4096]);
        let mut src = SampleSource::open(
            &SourceConfig::new(&path)
                .with_format(SampleFormat::Ci8)
                .with_fs_hz(2.0e6),
        )
        .unwrap();
        std::fs::write(&path, [1u8; 100]).unwrap();
        let mut out = vec![Complex32::new(0.0, 0.0); 2048];
        assert_eq!(src.read_at(SampleIndex(0), &mut out), 0);
        let err = src.read_block(&mut out).unwrap_err().to_string();
        assert!(err.contains(&path.display().to_string()), "{err}");
        assert!(err.contains("ends at byte 100"), "{err}");
        std::fs::remove_file(&path).ok();
    }
}
