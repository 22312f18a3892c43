//! GPS C/A Gold codes (IS-GPS-200 section 3.2.1.3, Table 3-Ia) and sampled replicas; the SBAS
//! and QZSS codes of the same family, which the acquisition cancels as interferers.
//!
//! Inputs: a PRN 1-32 (GPS), 120-158 (SBAS), 183-191 (QZSS L1S) or 193-202 (QZSS L1 C/A).
//! Outputs: the 1023-chip code as +1/-1 (logic 0
//! -> +1, logic 1 -> -1, the usual correlation convention) and replicas sampled at any rate and
//! fractional code phase. Units: chips, Hz. References: IS-GPS-200 Table 3-Ia (G2 tap
//! selection, G2 delay and first 10 chips); RTCA DO-229 Appendix A (SBAS G2 delays);
//! IS-QZSS-PNT Table 3.2.2-2 (QZSS G2 delays).

use super::{CA_CHIP_RATE_HZ, CA_CODE_LENGTH};

/// A GPS satellite PRN number (1-32 for the C/A codes generated here).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(transparent)]
pub struct Prn(pub u8);

impl Prn {
    /// All PRNs with a C/A code in Table 3-Ia.
    pub fn all() -> impl Iterator<Item = Prn> {
        (1..=32).map(Prn)
    }
    /// A PRN if it is in 1-32.
    pub fn new(n: u8) -> Option<Prn> {
        (1..=32).contains(&n).then_some(Prn(n))
    }
}

impl std::fmt::Display for Prn {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "G{:02}", self.0)
    }
}

/// G2 phase-selector taps (1-based register stages) for PRN 1-32, IS-GPS-200 Table 3-Ia.
const G2_TAPS: [(usize, usize); 32] = [
    (2, 6),
    (3, 7),
    (4, 8),
    (5, 9),
    (1, 9),
    (2, 10),
    (1, 8),
    (2, 9),
    (3, 10),
    (2, 3),
    (3, 4),
    (5, 6),
    (6, 7),
    (7, 8),
    (8, 9),
    (9, 10),
    (1, 4),
    (2, 5),
    (3, 6),
    (4, 7),
    (5, 8),
    (6, 9),
    (1, 3),
    (4, 6),
    (5, 7),
    (6, 8),
    (7, 9),
    (8, 10),
    (1, 6),
    (2, 7),
    (3, 8),
    (4, 9),
];

/// A C/A code: 1023 chips of +1/-1.
pub type CaCode = [i8; CA_CODE_LENGTH];

/// The C/A code of `prn` (1-32) as +1/-1 chips. Panics on a PRN outside 1-32 (a programming
/// error: user input is checked by [`Prn::new`] at the edge).
pub fn ca_code(prn: Prn) -> CaCode {
    assert!((1..=32).contains(&prn.0), "C/A code requested for {prn}");
    let (t1, t2) = G2_TAPS[prn.0 as usize - 1];
    // Registers hold stages 1..10 at indices 0..9, all initialised to ones.
    let mut g1 = [1u8; 10];
    let mut g2 = [1u8; 10];
    let mut code = [0i8; CA_CODE_LENGTH];
    for chip in code.iter_mut() {
        let bit = g1[9] ^ g2[t1 - 1] ^ g2[t2 - 1];
        *chip = if bit == 0 { 1 } else { -1 };
        // G1 = 1 + x^3 + x^10; G2 = 1 + x^2 + x^3 + x^6 + x^8 + x^9 + x^10.
        let f1 = g1[2] ^ g1[9];
        let f2 = g2[1] ^ g2[2] ^ g2[5] ^ g2[7] ^ g2[8] ^ g2[9];
        g1.rotate_right(1);
        g2.rotate_right(1);
        g1[0] = f1;
        g2[0] = f2;
    }
    code
}

/// One period of a 10-stage LFSR (stages 1..10 at indices 0..9, all ones at the start; the
/// output is stage 10; `taps` are the stages XORed into stage 1).
fn lfsr_sequence(taps: &[usize]) -> [u8; CA_CODE_LENGTH] {
    let mut reg = [1u8; 10];
    let mut out = [0u8; CA_CODE_LENGTH];
    for o in out.iter_mut() {
        *o = reg[9];
        let feedback = taps.iter().fold(0u8, |a, &t| a ^ reg[t - 1]);
        reg.rotate_right(1);
        reg[0] = feedback;
    }
    out
}

/// The L1 C/A-family Gold code whose G2 sequence is delayed by `delay_chips` (IS-GPS-200 Table
/// 3-Ia "code delay"): chip `i` is `G1(i) ⊕ G2(i − delay)`, as +1/-1.
pub fn gold_code_g2_delay(delay_chips: usize) -> CaCode {
    let g1 = lfsr_sequence(&[3, 10]);
    let g2 = lfsr_sequence(&[2, 3, 6, 8, 9, 10]);
    let d = delay_chips % CA_CODE_LENGTH;
    std::array::from_fn(|i| {
        let bit = g1[i] ^ g2[(i + CA_CODE_LENGTH - d) % CA_CODE_LENGTH];
        if bit == 0 {
            1
        } else {
            -1
        }
    })
}

/// The other transmitted L1 C/A-family ranging codes: SBAS PRN 120-158 (RTCA DO-229 Appendix
/// A), QZSS L1S PRN 183-191 and QZSS L1 C/A PRN 193-202 (IS-QZSS-PNT Table 3.2.2-2).
pub const OTHER_L1CA_PRNS: [std::ops::RangeInclusive<u8>; 3] = [120..=158, 183..=191, 193..=202];

/// G2 delays of PRN 120-158, chips.
const SBAS_G2_DELAY_CHIPS: [usize; 39] = [
    145, 175, 52, 21, 237, 235, 886, 657, 634, 762, 355, 1012, 176, 603, 130, 359, 595, 68, 386,
    797, 456, 499, 883, 307, 127, 211, 121, 118, 163, 628, 853, 484, 289, 811, 202, 1021, 463, 568,
    904,
];
/// G2 delays of PRN 183-191, chips.
const QZSS_L1S_G2_DELAY_CHIPS: [usize; 9] = [144, 476, 193, 109, 445, 291, 87, 399, 292];
/// G2 delays of PRN 193-202, chips.
const QZSS_G2_DELAY_CHIPS: [usize; 10] = [339, 208, 711, 189, 263, 537, 663, 942, 173, 900];

/// The code of an SBAS (120-158), QZSS L1S (183-191) or QZSS L1 C/A (193-202) PRN, if it is
/// one of those.
pub fn other_l1ca_code(prn: u8) -> Option<CaCode> {
    let delay = match prn {
        120..=158 => SBAS_G2_DELAY_CHIPS[(prn - 120) as usize],
        183..=191 => QZSS_L1S_G2_DELAY_CHIPS[(prn - 183) as usize],
        193..=202 => QZSS_G2_DELAY_CHIPS[(prn - 193) as usize],
        _ => return None,
    };
    Some(gold_code_g2_delay(delay))
}

/// Fill `out` with the code of `prn` sampled at `fs_hz`, the first sample at code phase
/// `code_phase_chips` (fractional, any value: taken modulo 1023), advancing at `code_rate_hz`
/// chips per second. Each sample takes the chip it falls in (rectangular chips).
pub fn sample_code_into(
    code: &CaCode,
    fs_hz: f64,
    code_phase_chips: f64,
    code_rate_hz: f64,
    out: &mut [f32],
) {
    let step = code_rate_hz / fs_hz;
    let len = CA_CODE_LENGTH as f64;
    let inv_len = 1.0 / len;
    let start = code_phase_chips.rem_euclid(len);
    for (k, o) in out.iter_mut().enumerate() {
        let phase = start + k as f64 * step;
        // phase mod 1023 without a libm call (the truncating cast is a floor for phase >= 0;
        // a negative rate is folded by the same correction).
        let mut wrapped = phase - (phase * inv_len) as i64 as f64 * len;
        if wrapped < 0.0 {
            wrapped += len;
        } else if wrapped >= len {
            wrapped -= len;
        }
        let idx = (wrapped as usize).min(CA_CODE_LENGTH - 1);
        *o = code[idx] as f32;
    }
}

/// The code of `prn` sampled at `fs_hz` for `n` samples from `code_phase_chips`, at the
/// nominal chipping rate.
pub fn sampled_code(prn: Prn, fs_hz: f64, code_phase_chips: f64, n: usize) -> Vec<f32> {
    let mut out = vec![0.0f32; n];
    sample_code_into(
        &ca_code(prn),
        fs_hz,
        code_phase_chips,
        CA_CHIP_RATE_HZ,
        &mut out,
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// First 10 chips in octal, IS-GPS-200 Table 3-Ia, PRN 1-32 (first chip is the MSB).
    const FIRST_10_OCTAL: [u16; 32] = [
        0o1440, 0o1620, 0o1710, 0o1744, 0o1133, 0o1455, 0o1131, 0o1454, 0o1626, 0o1504, 0o1642,
        0o1750, 0o1764, 0o1772, 0o1775, 0o1776, 0o1156, 0o1467, 0o1633, 0o1715, 0o1746, 0o1763,
        0o1063, 0o1706, 0o1743, 0o1761, 0o1770, 0o1774, 0o1127, 0o1453, 0o1625, 0o1712,
    ];

    fn correlate(a: &CaCode, b: &CaCode, shift: usize) -> i32 {
        (0..CA_CODE_LENGTH)
            .map(|i| a[i] as i32 * b[(i + shift) % CA_CODE_LENGTH] as i32)
            .sum()
    }

    #[test]
    fn first_ten_chips_match_table() {
        for prn in Prn::all() {
            let code = ca_code(prn);
            let mut v = 0u16;
            for &c in &code[..10] {
                v = (v << 1) | u16::from(c < 0);
            }
            assert_eq!(v, FIRST_10_OCTAL[prn.0 as usize - 1], "{prn}: {v:o}");
        }
    }

    /// G2 delays of PRN 1-32, IS-GPS-200 Table 3-Ia: the delay form of the generator gives
    /// the same codes as the tap form, which checks the generator the QZSS codes use.
    #[test]
    fn g2_delay_form_matches_taps() {
        const GPS_G2_DELAY_CHIPS: [usize; 32] = [
            5, 6, 7, 8, 17, 18, 139, 140, 141, 251, 252, 254, 255, 256, 257, 258, 469, 470, 471,
            472, 473, 474, 509, 512, 513, 514, 515, 516, 859, 860, 861, 862,
        ];
        for prn in Prn::all() {
            let delay = GPS_G2_DELAY_CHIPS[prn.0 as usize - 1];
            assert_eq!(gold_code_g2_delay(delay), ca_code(prn), "{prn}");
        }
    }

    /// SBAS and QZSS codes are balanced Gold codes of the family: their cross-correlation with
    /// every GPS code stays within the three-valued bound (65/1023).
    #[test]
    fn other_codes_are_family_members() {
        for prn in [0, 119, 159, 182, 192, 203] {
            assert!(other_l1ca_code(prn).is_none(), "{prn}");
        }
        let gps: Vec<CaCode> = Prn::all().map(ca_code).collect();
        for prn in OTHER_L1CA_PRNS.into_iter().flatten() {
            let q = other_l1ca_code(prn).expect("SBAS/QZSS PRN");
            assert_eq!(correlate(&q, &q, 0), 1023);
            for g in &gps {
                for shift in (0..CA_CODE_LENGTH).step_by(7) {
                    assert!(correlate(&q, g, shift).abs() <= 65, "{prn} shift {shift}");
                }
            }
        }
    }

    #[test]
    fn autocorrelation_values() {
        for prn in Prn::all() {
            let c = ca_code(prn);
            assert_eq!(correlate(&c, &c, 0), 1023);
            for shift in 1..CA_CODE_LENGTH {
                let r = correlate(&c, &c, shift);
                assert!([-1, -65, 63].contains(&r), "{prn} shift {shift}: {r}");
            }
        }
    }

    #[test]
    fn cross_correlation_bounded() {
        let codes: Vec<CaCode> = Prn::all().map(ca_code).collect();
        for i in 0..32 {
            for j in (i + 1)..32 {
                for shift in 0..CA_CODE_LENGTH {
                    let r = correlate(&codes[i], &codes[j], shift);
                    assert!(
                        r.abs() <= 65,
                        "PRN {} x {} shift {shift}: {r}",
                        i + 1,
                        j + 1
                    );
                }
            }
        }
    }

    #[test]
    fn sampled_replica_follows_phase() {
        let code = ca_code(Prn(7));
        // At exactly 1.023 MHz every sample is one chip.
        let r = sampled_code(Prn(7), CA_CHIP_RATE_HZ, 5.0, 1023);
        for k in 0..1023 {
            assert_eq!(r[k], code[(k + 5) % 1023] as f32);
        }
        // At 4 MHz with half-chip offset the chip boundaries move accordingly.
        let r = sampled_code(Prn(7), 4e6, 0.5, 4000);
        assert_eq!(r[0], code[0] as f32);
        // Sample 2 lies at 0.5 + 2*0.25575 = 1.0115 chips.
        assert_eq!(r[2], code[1] as f32);
        // Wraps modulo 1023.
        let r = sampled_code(Prn(7), CA_CHIP_RATE_HZ, 1022.0 + 1023.0 * 3.0, 2);
        assert_eq!(r, vec![code[1022] as f32, code[0] as f32]);
    }
}
