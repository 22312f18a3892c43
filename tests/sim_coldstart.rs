//! The cold-start scenarios (`coldstart.toml`, `coldstart_moving.toml`): the file opens 27 s
//! into the week inside subframe 5, whose words 3-10 are empty ("empty" subframes 4/5), so no
//! satellite's data bits change until the preamble of the first subframe 1 (TOW 30 s of
//! satellite time, about 3.07 s into the file).

use gnssrx::sim::run::{simulate_to_memory, Simulation};
use gnssrx::sim::scenario::{Scenario, Subframes45};
use std::path::PathBuf;

/// Data bits per subframe and per word (IS-GPS-200 20.3.2).
const SUBFRAME_BITS: usize = 300;
const WORD_BITS: usize = 30;
const BIT_S: f64 = 0.02;

fn scenario(name: &str) -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("testdata/scenarios")
        .join(format!("{name}.toml"));
    Scenario::from_file(&path).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn no_bit_transition_before_the_first_subframe_1() {
    for name in ["coldstart", "coldstart_moving"] {
        let mut sc = scenario(name);
        assert_eq!(sc.subframes_4_5, Subframes45::Empty, "{name}");
        assert_eq!(sc.output.sample_rate_hz, 2.6e6, "{name}");
        assert_eq!(sc.duration_s, 40.0, "{name}");
        sc.duration_s = 0.01;
        let sim = Simulation::new(&sc).unwrap();
        // The bit streams start at subframe 5 of the week's first frame (TOW 24 s).
        assert_eq!(sim.nav_start.tow_s(), 24.0, "{name}");
        let (_, truth) = simulate_to_memory(&sc).unwrap();
        for s in &sim.satellites {
            let first_tx = truth.antennas[0]
                .rows_of(s.eph.prn)
                .find(|r| r.t_rx_s == 0.0)
                .unwrap()
                .t_tx;
            // The first sample's signal left the satellite after subframe 5's HOW ...
            let first_bit = (first_tx.seconds_since(sim.nav_start) / BIT_S).floor() as usize;
            assert!(first_bit >= 2 * WORD_BITS, "{name} PRN {}", s.eph.prn.0);
            // ... and from there to the end of subframe 5 every bit is logic 0 (+1).
            assert!(
                s.bits[first_bit..SUBFRAME_BITS].iter().all(|&b| b == 1),
                "{name} PRN {}: a transition before subframe 1",
                s.eph.prn.0
            );
            // Subframe 1 opens with the preamble 10001011: the first bit is logic 1 (-1),
            // reached about 3 s into the file.
            assert_eq!(s.bits[SUBFRAME_BITS], -1);
            let t_sf1 = 6.0 - first_tx.seconds_since(sim.nav_start);
            assert!(
                (2.9..3.2).contains(&t_sf1),
                "{name}: subframe 1 at {t_sf1} s"
            );
        }
        assert!(sim.satellites.len() >= 6, "{name}");
    }
}
