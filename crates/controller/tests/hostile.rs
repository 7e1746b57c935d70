//! Hostile and random parameter files: every one ends in a typed error naming the file and the
//! field, or in parameters that pass their own validation; never in a panic.
//!
//! - `hostile_corpus`: the fuzz campaign's cases (issue 15) and their neighbours, each with the
//!   field it must name;
//! - property tests over mutated bundled files and random text (`PROPTEST_CASES` sets the
//!   number of cases; 256 by default);
//! - on Linux the corpus runs again in a child process under `setrlimit(RLIMIT_AS)` = 1 GiB.

use std::path::PathBuf;

use proptest::prelude::*;
use tg_controller::limits::{MAX_TARE_TRAVEL, MIN_START_GAP};
use tg_controller::{ControllerError, ControllerParams};

fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data/params")
}

fn default_text() -> String {
    std::fs::read_to_string(data_dir().join("default.toml")).unwrap()
}

/// (replace this, with this, the field the error must name). Every `from` is in default.toml.
const CASES: &[(&str, &str, &str)] = &[
    // Sizes and durations taken on trust.
    ("tare_time = 0.2", "tare_time = 1e9", "estimator.tare_time"),
    ("tare_time = 0.2", "tare_time = 1.5", "estimator.tare_time"),
    ("tare_time = 0.2", "tare_time = -0.1", "estimator.tare_time"),
    ("tare_time = 0.2", "tare_time = nan", "estimator.tare_time"),
    // A tare under the 1 s cap that still lets the hand travel 10 mm at 5.5 mm/s.
    ("tare_time = 0.2", "tare_time = 0.95", "estimator.tare_time"),
    // A zero that would follow the rise of a touch, or one that follows nothing.
    (
        "zero_tracking_time = 2.0",
        "zero_tracking_time = 0.5",
        "estimator.zero_tracking_time",
    ),
    (
        "zero_tracking_time = 2.0",
        "zero_tracking_time = 1e9",
        "estimator.zero_tracking_time",
    ),
    (
        "zero_tracking_time = 2.0",
        "zero_tracking_time = -1.0",
        "estimator.zero_tracking_time",
    ),
    (
        "zero_tracking_time = 2.0",
        "zero_tracking_time = nan",
        "estimator.zero_tracking_time",
    ),
    // A start check that would outlast the smallest start gap refuses real touches.
    (
        "contact_min_travel = 0.002",
        "contact_min_travel = 0.01",
        "closing.contact_min_travel",
    ),
    (
        "contact_min_travel = 0.002",
        "contact_min_travel = -0.001",
        "closing.contact_min_travel",
    ),
    ("v_dz = 0.0055", "v_dz = 1e308", "laws.v_dz"),
    ("v_dz = 0.0055", "v_dz = inf", "laws.v_dz"),
    ("v_dz = 0.0055", "v_dz = -0.01", "laws.v_dz"),
    // Faster than the 0.05 m/s hand speed cap: the cap would scale it silently.
    ("v_dz = 0.0055", "v_dz = 0.06", "laws.v_dz"),
    (
        "max_linear_speed = 0.05",
        "max_linear_speed = 2.0",
        "safety.max_linear_speed",
    ),
    (
        "max_angular_speed = 0.3",
        "max_angular_speed = 10.0",
        "safety.max_angular_speed",
    ),
    (
        "retreat_speed = 0.01",
        "retreat_speed = 0.5",
        "safety.retreat_speed",
    ),
    (
        "retreat_time = 0.5",
        "retreat_time = 1e9",
        "safety.retreat_time",
    ),
    ("speed = 0.02", "speed = 1.0", "lift.speed"),
    ("height = 0.08", "height = 1e9", "lift.height"),
    (
        "force_limit = 40.0",
        "force_limit = 1e6",
        "safety.force_limit",
    ),
    (
        "torque_limit = 3.0",
        "torque_limit = 1e6",
        "safety.torque_limit",
    ),
    ("alpha_vz = 0.4", "alpha_vz = 1e9", "laws.alpha_vz"),
    // The set force 1/alpha_vz = 100 N is past the 40 N force limit.
    ("alpha_vz = 0.4", "alpha_vz = 0.01", "laws.alpha_vz"),
    ("alpha_wz = 0.1", "alpha_wz = 1e300", "laws.alpha_wz"),
    ("beta_wz = 0.01", "beta_wz = 1e300", "laws.beta_wz"),
    (
        "b_v = [1.0, 1.0, 1.0]",
        "b_v = [1.0, 1e9, 1.0]",
        "laws.b_v[1]",
    ),
    (
        "low_pass_hz = 20.0",
        "low_pass_hz = 1e9",
        "estimator.low_pass_hz",
    ),
];

/// Cases that must fail to parse (wrong shapes), with a word the message must contain.
const SYNTAX_CASES: &[(&str, &str, &str)] = &[
    ("b_v = [1.0, 1.0, 1.0]", "b_v = [1.0, 1.0, 1.0, 1.0]", "b_v"),
    ("b_w = [1.0, 1.0, 1.0]", "b_w = [1.0, 1.0]", "b_w"),
    (
        "deadband_force = [0.3, 0.3, 0.3]",
        "deadband_force = [0.3, 0.3, 0.3, 0.3, 0.3]",
        "deadband_force",
    ),
    ("b_v = [1.0, 1.0, 1.0]", "b_v = []", "b_v"),
];

/// Runs every case; returns the failures as text (so the child process can report them).
fn run_corpus() -> Vec<String> {
    let text = default_text();
    let mut failures = Vec::new();
    for &(from, to, field) in CASES {
        assert!(text.contains(from), "{from}");
        match ControllerParams::from_toml_str(&text.replacen(from, to, 1), "hostile.toml") {
            Err(ControllerError::InvalidParameter { field: f, file, .. })
                if f == field && file == "hostile.toml" => {}
            other => failures.push(format!("{to}: expected {field}, got {other:?}")),
        }
    }
    for &(from, to, word) in SYNTAX_CASES {
        assert!(text.contains(from), "{from}");
        match ControllerParams::from_toml_str(&text.replacen(from, to, 1), "hostile.toml") {
            Err(e @ ControllerError::ParamsSyntax { .. })
                if e.to_string().contains(word) && e.to_string().contains("hostile.toml") => {}
            other => failures.push(format!("{to}: expected a syntax error, got {other:?}")),
        }
    }
    failures
}

#[test]
fn hostile_corpus() {
    let failures = run_corpus();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn every_committed_parameter_file_loads() {
    let mut n = 0;
    for entry in std::fs::read_dir(data_dir()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            ControllerParams::from_toml_file(&path)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            n += 1;
        }
    }
    assert!(n >= 4, "{n} files");
}

#[test]
fn the_tare_window_ends_before_the_hand_reaches_the_nearest_start() {
    // By construction: the largest accepted tare travels less than the smallest start gap.
    const { assert!(MAX_TARE_TRAVEL < MIN_START_GAP) };
    for name in ControllerParams::bundled_names() {
        let p = ControllerParams::named(name).unwrap();
        assert!(
            p.estimator.tare_time * p.laws.v_dz <= MAX_TARE_TRAVEL,
            "{name}"
        );
    }
    // The largest tare accepted at the default approach speed, and one tick more.
    let text = default_text();
    let longest = MAX_TARE_TRAVEL / 0.0055;
    let ok = text.replacen(
        "tare_time = 0.2",
        &format!("tare_time = {}", longest * 0.999),
        1,
    );
    ControllerParams::from_toml_str(&ok, "ok.toml").unwrap();
    let bad = text.replacen(
        "tare_time = 0.2",
        &format!("tare_time = {}", longest * 1.01),
        1,
    );
    assert!(ControllerParams::from_toml_str(&bad, "bad.toml").is_err());
}

#[cfg(target_os = "linux")]
#[test]
fn hostile_corpus_under_an_address_space_limit() {
    tg_test_support::in_child_under_address_limit(
        "hostile_corpus_under_an_address_space_limit",
        tg_test_support::HOSTILE_ADDRESS_SPACE_BYTES,
        || {
            let failures = run_corpus();
            assert!(failures.is_empty(), "{}", failures.join("\n"));
        },
    );
}

/// A number as TOML text: ordinary values, boundaries and garbage.
fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<f64>().prop_map(|v| format!("{v:?}")),
        (-1e3f64..1e3).prop_map(|v| format!("{v:?}")),
        (0.0f64..1.0).prop_map(|v| format!("{v:?}")),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("9223372036854775807".to_string()),
        Just("\"text\"".to_string()),
        Just("[1.0, 2.0, 3.0, 4.0]".to_string()),
        Just("true".to_string()),
    ]
}

/// The result of a load: a typed error naming the file, or parameters that validate.
fn check(text: &str) -> Result<(), TestCaseError> {
    match ControllerParams::from_toml_str(text, "fuzz.toml") {
        Ok(p) => {
            prop_assert!(p.validate().is_ok());
            // What loads must also round-trip through the bundled layout.
            let again = ControllerParams::from_toml_str(&p.to_toml_string(), "round").unwrap();
            prop_assert_eq!(again, p);
        }
        Err(e) => prop_assert!(e.to_string().contains("fuzz.toml"), "{}", e),
    }
    Ok(())
}

/// `default` property-test cases, or `PROPTEST_CASES` when set; failures are not persisted
/// (no test writes into the repository).
fn config(default: u32) -> ProptestConfig {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default);
    ProptestConfig {
        failure_persistence: None,
        ..ProptestConfig::with_cases(cases)
    }
}

proptest! {
    #![proptest_config(config(256))]

    /// One value of a bundled file replaced by a random one.
    #[test]
    fn one_value_replaced(line in 0usize..80, value in number()) {
        let text = default_text();
        let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
        let numeric: Vec<usize> = lines
            .iter()
            .enumerate()
            .filter(|(_, l)| l.contains(" = ") && !l.trim_start().starts_with('#'))
            .map(|(i, _)| i)
            .collect();
        let i = numeric[line % numeric.len()];
        let key = lines[i].split(" = ").next().unwrap().to_string();
        lines[i] = format!("{key} = {value}");
        check(&lines.join("\n"))?;
    }

    /// Bytes of a bundled file flipped, deleted or duplicated.
    #[test]
    fn bytes_mutated(edits in prop::collection::vec((any::<usize>(), any::<u8>(), 0u8..3), 1..8)) {
        let mut bytes = default_text().into_bytes();
        for (at, b, op) in edits {
            let i = at % bytes.len();
            match op {
                0 => bytes[i] = b,
                1 => { bytes.remove(i); }
                _ => bytes.insert(i, b),
            }
        }
        check(&String::from_utf8_lossy(&bytes))?;
    }

    /// Arbitrary text.
    #[test]
    fn random_text(text in ".{0,400}") {
        check(&text)?;
    }
}
