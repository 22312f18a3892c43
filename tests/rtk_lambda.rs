//! LAMBDA against the 12 reference cases of `../shared/testdata/lambda/lambda_vectors.json`
//! (RTKLIB's unit-test vectors, the de Jonge & Tiberius textbook example and GNSS-like
//! double-difference covariances up to n = 14, each confirmed by exhaustive enumeration): the
//! best and second-best integer vectors exactly, their squared norms to 1e-7 relative.

use gnssrx::rtk::lambda::lambda;
use gnssrx::testkit::shared_testdata;

/// Relative tolerance of the squared norms (the file's own advice: entries reach 1e9 and some
/// Q are ill-conditioned).
const NORM_RELATIVE_TOLERANCE: f64 = 1e-7;

fn numbers(v: &serde_json::Value, what: &str) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("{what}: expected an array"))
        .iter()
        .map(|x| {
            x.as_f64()
                .unwrap_or_else(|| panic!("{what}: expected numbers"))
        })
        .collect()
}

#[test]
fn lambda_reproduces_all_reference_cases() {
    let Some(path) = shared_testdata("lambda/lambda_vectors.json") else {
        return;
    };
    let text = std::fs::read_to_string(&path).expect("read lambda_vectors.json");
    let doc: serde_json::Value = serde_json::from_str(&text).expect("parse lambda_vectors.json");
    let cases = doc["cases"].as_array().expect("cases: an array");
    assert_eq!(cases.len(), 12, "{}: expected 12 cases", path.display());
    for case in cases {
        let name = case["name"].as_str().unwrap_or("?");
        let a = numbers(&case["a"], name);
        let q: Vec<f64> = case["Q"]
            .as_array()
            .expect("Q rows")
            .iter()
            .flat_map(|r| numbers(r, name))
            .collect();
        let best = numbers(&case["best"], name);
        let second = numbers(&case["second"], name);
        let norms = numbers(&case["squared_norms"], name);
        let s = lambda(&a, &q, 2).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(s.candidates[0], best, "{name}: best candidate");
        assert_eq!(s.candidates[1], second, "{name}: second candidate");
        assert_eq!(s.squared_norms.len(), 2, "{name}: two norms");
        for (k, (got, want)) in s.squared_norms.iter().zip(&norms).enumerate() {
            let rel = (got - want).abs() / want.abs().max(1e-12);
            assert!(
                rel <= NORM_RELATIVE_TOLERANCE,
                "{name}: squared norm {k}: {got} vs {want} (relative {rel:.2e})"
            );
        }
        let ratio = s.ratio();
        eprintln!(
            "{name}: n = {}, ratio {ratio:.4}, bootstrapped success {:.6}",
            a.len(),
            s.success_rate()
        );
    }
}
