//! RINEX readers and writers: GPS navigation (RINEX 2.10/2.11, 3.0x) and observation files
//! (RINEX 2.10/2.11 and 3.0x in, RINEX 3.05 out).
//!
//! Inputs: RINEX text files. Outputs: typed records ([`nav::NavFile`], [`obs::ObsFile`]) or
//! errors that name the file, the line and the field.
//!
//! Damage: with [`OnDamage::Fail`] the readers stop at the first record that does not follow
//! the format. With [`OnDamage::Skip`] they drop the damaged data record (an observation epoch,
//! the records of some satellites within an epoch, or an ephemeris), list it in
//! [`Recovered::skipped`] and read on. Damage in the header is an error in both modes. Units: as in the RINEX files (s, m, rad), converted
//! to the crate's SI types.
//! References: RINEX 2.11 and 3.05 format descriptions (IGS/RTCM), in particular the GPS
//! navigation message file tables (A3/A4 of 2.11; A6/A7 of 3.05).

pub mod nav;
pub mod obs;

/// Errors of the RINEX readers and writers.
#[derive(Debug, thiserror::Error)]
pub enum RinexError {
    /// The file could not be opened, read or written.
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// A field did not hold what the format requires at that place.
    #[error("{file}:{line}: field '{field}': {reason}")]
    Field {
        file: String,
        /// 1-based line number.
        line: usize,
        field: String,
        reason: String,
    },
    /// The file is not of the kind the reader takes (e.g. a GLONASS navigation file).
    #[error("{file}: {reason}")]
    Unsupported { file: String, reason: String },
    /// A value cannot be written in the RINEX field width (non-finite or out of range).
    #[error("cannot write field '{field}' = {value}: {reason}")]
    Unwritable {
        field: String,
        value: f64,
        reason: String,
    },
}

/// What a reader does with a damaged data record (the header is always read strictly).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OnDamage {
    /// Stop with the error of the first damaged record.
    #[default]
    Fail,
    /// Drop the damaged record, note it in [`Recovered::skipped`] and read on.
    Skip,
}

/// What a reader dropped because of one damage.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dropped {
    /// A whole observation epoch (its epoch line or its record structure was damaged).
    Epoch,
    /// This many satellite records of an epoch whose other records were kept.
    Satellites(usize),
    /// One navigation record (ephemeris).
    Ephemeris,
}

/// One damaged record that a reader skipped in [`OnDamage::Skip`] mode.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Skipped {
    /// 1-based line of the first damage found.
    pub line: usize,
    /// What was dropped.
    pub dropped: Dropped,
    /// The error that [`OnDamage::Fail`] would have returned (file, line, field, expectation).
    pub error: String,
}

impl std::fmt::Display for Skipped {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.dropped {
            Dropped::Epoch => write!(f, "{}: epoch skipped", self.error),
            Dropped::Satellites(n) => write!(
                f,
                "{}: {n} satellite record{} of the epoch skipped",
                self.error,
                if n == 1 { "" } else { "s" }
            ),
            Dropped::Ephemeris => write!(f, "{}: ephemeris skipped", self.error),
        }
    }
}

/// What a reader made of a file, with the damaged records it skipped (in file order).
#[derive(Debug, Clone, PartialEq)]
pub struct Recovered<T> {
    pub value: T,
    pub skipped: Vec<Skipped>,
}

/// The text of a RINEX file's bytes with its byte columns intact: UTF-8 when valid, otherwise
/// every non-ASCII byte becomes `?` (never a valid character of a RINEX data field).
pub fn text_of_bytes(bytes: &[u8]) -> std::borrow::Cow<'_, str> {
    match std::str::from_utf8(bytes) {
        Ok(s) => std::borrow::Cow::Borrowed(s),
        Err(_) => std::borrow::Cow::Owned(
            bytes
                .iter()
                .map(|&b| if b.is_ascii() { b as char } else { '?' })
                .collect(),
        ),
    }
}

/// Parse a RINEX floating-point field (`D`, `d`, `E` or `e` exponents); blank gives `None`.
/// Non-finite values (`inf`, `NaN`) are rejected.
pub fn parse_rinex_f64(text: &str) -> Result<Option<f64>, String> {
    let t = text.trim();
    if t.is_empty() {
        return Ok(None);
    }
    let fixed: String = t
        .chars()
        .map(|c| if c == 'D' || c == 'd' { 'E' } else { c })
        .collect();
    let valid = fixed
        .chars()
        .all(|c| c.is_ascii_digit() || matches!(c, '+' | '-' | '.' | 'E' | 'e'));
    match fixed.parse::<f64>() {
        Ok(v) if valid && v.is_finite() => Ok(Some(v)),
        _ => Err(format!("expected a number, found '{t}'")),
    }
}

/// Format `value` as a Fortran `Dw.d`-style field with an `E` exponent of two digits
/// (`-1.234567890123E-04` for width 19, 12 decimals), right-aligned in `width` characters.
pub fn format_rinex_f64(
    value: f64,
    width: usize,
    decimals: usize,
    field: &str,
) -> Result<String, RinexError> {
    let unwritable = |reason: &str| RinexError::Unwritable {
        field: field.to_string(),
        value,
        reason: reason.to_string(),
    };
    if !value.is_finite() {
        return Err(unwritable("not a finite number"));
    }
    let v = if value.abs() < 1e-99 { 0.0 } else { value };
    let s = format!("{:.*e}", decimals, v);
    let (mantissa, exp) = s.split_once('e').ok_or_else(|| unwritable("formatting"))?;
    let exp: i32 = exp.parse().map_err(|_| unwritable("formatting"))?;
    if exp.abs() > 99 {
        return Err(unwritable("exponent beyond two digits"));
    }
    let sign = if exp < 0 { '-' } else { '+' };
    let out = format!("{mantissa}E{sign}{:02}", exp.abs());
    if out.len() > width {
        return Err(unwritable("wider than the field"));
    }
    Ok(format!("{out:>width$}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_fortran_exponents() {
        assert_eq!(
            parse_rinex_f64(" 0.469126738608D-03"),
            Ok(Some(0.469126738608e-3))
        );
        assert_eq!(
            parse_rinex_f64("-.200101174414D-03"),
            Ok(Some(-0.200101174414e-3))
        );
        assert_eq!(parse_rinex_f64("   "), Ok(None));
        assert!(parse_rinex_f64("inf").is_err());
        assert!(parse_rinex_f64("NaN").is_err());
        assert!(parse_rinex_f64("1.0X+01").is_err());
    }

    #[test]
    fn formats_like_fortran() {
        let s = format_rinex_f64(-4.691267386080e-4, 19, 12, "af0").unwrap();
        assert_eq!(s, "-4.691267386080E-04");
        let s = format_rinex_f64(518400.0, 19, 12, "toe").unwrap();
        assert_eq!(s, " 5.184000000000E+05");
        assert_eq!(format_rinex_f64(0.0, 12, 4, "x").unwrap(), "  0.0000E+00");
        assert!(format_rinex_f64(f64::NAN, 19, 12, "x").is_err());
        assert!(format_rinex_f64(1e200, 19, 12, "x").is_err());
    }
}
