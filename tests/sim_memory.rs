//! The in-memory sample path: `testdata/scenarios/static.toml` shortened to 8 s at 2 MHz,
//! simulated once into files (`simulate_to_dir`) and once into memory (`simulate_in_memory`),
//! then run through the receiver (assisted by the simulator's `nav.rnx`, so fixes come within
//! the 8 s) from the file and from memory. The bytes must be the file's, and the observation
//! epochs, the solutions and the run report must be identical (compared through their `Debug`
//! text, which prints every f64 with the digits that round-trip: equal text, equal bits).

use gnssrx::io::rinex::nav::read_nav;
use gnssrx::io::SampleSource;
use gnssrx::observables::ObservationEpoch;
use gnssrx::pvt::PvtSolution;
use gnssrx::receiver::{run, ReceiverConfig, ReceiverSink, SolutionKind};
use gnssrx::sim::run::{simulate_in_memory, simulate_to_dir, NAV_FILE};
use gnssrx::sim::scenario::Scenario;
use std::path::{Path, PathBuf};

const DURATION_S: f64 = 8.0;
const SAMPLE_RATE_HZ: f64 = 2.0e6;
/// The receiver must form epochs (1 Hz) and fixes in 8 s, or the comparison says little.
const MIN_EPOCHS: usize = 5;

/// Records every observation epoch and solution as text.
#[derive(Default)]
struct Record {
    epochs: Vec<String>,
    solutions: Vec<String>,
}

impl ReceiverSink for Record {
    fn observation(&mut self, epoch: &ObservationEpoch) {
        self.epochs.push(format!("{epoch:?}"));
    }
    fn solution(&mut self, kind: SolutionKind, sol: &PvtSolution, _epoch: &ObservationEpoch) {
        self.solutions.push(format!("{kind:?} {sol:?}"));
    }
}

fn scenario() -> Scenario {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("testdata/scenarios/static.toml");
    let mut sc = Scenario::from_file(&file).unwrap();
    sc.duration_s = DURATION_S;
    sc.output.sample_rate_hz = SAMPLE_RATE_HZ;
    sc.truth.receiver_rate_hz = 10.0;
    sc.validate().unwrap();
    sc
}

fn process(src: &mut SampleSource, nav: &gnssrx::io::rinex::nav::NavFile) -> (Record, String) {
    let mut sink = Record::default();
    let cfg = ReceiverConfig::new(2190);
    let report = run(src, &cfg, Some(nav), &mut sink).unwrap();
    (sink, format!("{report:?}"))
}

#[test]
fn memory_path_equals_file_path() {
    let sc = scenario();
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("sim_memory");
    simulate_to_dir(&sc, None, &dir, &mut |_, _| {}).unwrap();
    let (mem, truth) = simulate_in_memory(&sc).unwrap();
    let file = dir.join("rx.ci8");
    let on_disk = std::fs::read(&file).unwrap();
    assert_eq!(mem.samples, (DURATION_S * SAMPLE_RATE_HZ) as u64);
    assert_eq!(mem.bytes.len(), on_disk.len(), "2 bytes a ci8 sample");
    assert!(
        *mem.bytes == on_disk[..],
        "memory bytes differ from {}",
        file.display()
    );
    assert!(truth.start.is_some());

    let nav = read_nav(&dir.join(NAV_FILE)).unwrap();
    let mut from_file = SampleSource::open(&mem.source_config(&file.display().to_string()))
        .expect("the simulated file");
    let mut from_memory = mem.open("rx.ci8 (in memory)").unwrap();
    assert_eq!(from_file.len_samples(), from_memory.len_samples());
    let (rec_file, report_file) = process(&mut from_file, &nav);
    let (rec_mem, report_mem) = process(&mut from_memory, &nav);
    eprintln!(
        "file and memory: {} / {} epochs, {} / {} solutions",
        rec_file.epochs.len(),
        rec_mem.epochs.len(),
        rec_file.solutions.len(),
        rec_mem.solutions.len()
    );
    assert!(
        rec_file.epochs.len() >= MIN_EPOCHS,
        "{}",
        rec_file.epochs.len()
    );
    assert!(!rec_file.solutions.is_empty(), "no fix in {DURATION_S} s");
    assert_eq!(rec_file.epochs.len(), rec_mem.epochs.len());
    for (k, (a, b)) in rec_file.epochs.iter().zip(&rec_mem.epochs).enumerate() {
        assert!(a == b, "epoch {k}:\nfile   {a}\nmemory {b}");
    }
    assert_eq!(rec_file.solutions, rec_mem.solutions);
    assert_eq!(report_file, report_mem);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn memory_source_reports_its_errors() {
    use gnssrx::io::{SampleFormat, SourceConfig};
    use std::sync::Arc;
    let bytes: Arc<[u8]> = vec![0u8; 4000].into();
    // No format: named as for a file.
    let err = SampleSource::from_memory(&SourceConfig::new("mem"), Arc::clone(&bytes))
        .unwrap_err()
        .to_string();
    assert!(err.contains("mem") && err.contains("format"), "{err}");
    // WAV needs its header, so a file.
    let cfg = SourceConfig::new("mem")
        .with_format(SampleFormat::Wav)
        .with_fs_hz(2e6);
    let err = SampleSource::from_memory(&cfg, Arc::clone(&bytes))
        .unwrap_err()
        .to_string();
    assert!(err.contains("raw format"), "{err}");
    // A window beyond the end, as for a file.
    let mut cfg = SourceConfig::new("mem")
        .with_format(SampleFormat::Ci8)
        .with_fs_hz(2e6);
    cfg.skip_s = 1.0;
    assert!(SampleSource::from_memory(&cfg, bytes).is_err());
}
