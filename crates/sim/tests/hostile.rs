//! Hostile and random scene files: object files, object sets, excitation plans and starts
//! inside a body. Each ends in a typed error naming the file and the field (or the bodies in
//! contact), or in a scene that starts with the hand clear of every body; never in a panic.
//!
//! - `hostile_corpus`: the fuzz campaign's cases (issue 15) and their neighbours;
//! - `a_start_inside_a_body_is_refused_before_the_first_tick` and
//!   `every_committed_scene_starts_clear`: the penetration check at reset;
//! - property tests over mutated object files (256 cases), random object sets (256) and random
//!   in-range scenes simulated for one tick (24; `PROPTEST_CASES` sets them all);
//! - on Linux the corpus runs again in a child process under `setrlimit(RLIMIT_AS)` = 1 GiB.

use std::path::PathBuf;

use proptest::prelude::*;
use tg_sim::object::limits::MAX_SET_COUNT;
use tg_sim::{
    collect_free_motion, ExcitationPlan, JointCommand, ObjectSet, ObjectSpec, Sim, SimConfig,
    SimError,
};

fn data(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("data/objects")
        .join(path)
}

fn can_text() -> String {
    std::fs::read_to_string(data("soda_can.toml")).unwrap()
}

/// A scratch file under the test target directory (never the repository).
fn scratch(name: &str, text: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("sim-hostile");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn field_of(e: &SimError) -> Option<&str> {
    match e {
        SimError::InvalidField { field, .. }
        | SimError::MissingField { field, .. }
        | SimError::UnknownField { field, .. } => Some(field),
        _ => None,
    }
}

/// (replace, with, the field the error must name) in soda_can.toml.
const OBJECT_CASES: &[(&str, &str, &str)] = &[
    ("radius = 0.033", "radius = 1e-6", "object.radius"),
    ("radius = 0.033", "radius = 1e300", "object.radius"),
    ("height = 0.122", "height = 1e9", "object.height"),
    ("mass = 0.35", "mass = 1e30", "object.mass"),
    ("mass = 0.35", "mass = 1e-300", "object.mass"),
    (
        "approach_yaw = [-0.1, 0.1]",
        "approach_yaw = -1",
        "approach.approach_yaw",
    ),
    (
        "approach_yaw = [-0.1, 0.1]",
        "approach_yaw = [-0.1, 7.0]",
        "approach.approach_yaw",
    ),
    ("gap = [0.025, 0.035]", "gap = [0.0, 0.035]", "approach.gap"),
    (
        "gap = [0.025, 0.035]",
        "gap = [0.005, 0.035]",
        "approach.gap",
    ),
    ("gap = [0.025, 0.035]", "gap = [0.025, 1e9]", "approach.gap"),
    (
        "lateral = [-0.02, 0.02]",
        "lateral = [-1e9, 0.02]",
        "approach.lateral",
    ),
    ("table = 0.5", "table = 1e9", "friction.table"),
];

fn expect_field(
    r: Result<impl std::fmt::Debug, SimError>,
    file: &str,
    field: &str,
) -> Result<(), String> {
    match r {
        Err(e) if field_of(&e) == Some(field) && e.to_string().contains(file) => Ok(()),
        other => Err(format!("expected {field} in {file}, got {other:?}")),
    }
}

fn run_corpus() -> Vec<String> {
    let mut failures = Vec::new();
    let text = can_text();
    for &(from, to, field) in OBJECT_CASES {
        assert!(text.contains(from), "{from}");
        let r = ObjectSpec::from_toml_str(&text.replacen(from, to, 1), "hostile.toml");
        if let Err(e) = expect_field(r, "hostile.toml", field) {
            failures.push(format!("{to}: {e}"));
        }
    }
    // A bench set entry whose count would allocate i64::MAX episodes.
    let set_cases: &[(&str, &str)] = &[
        ("count = 9223372036854775807", "entry[0].count"),
        (&format!("count = {}", MAX_SET_COUNT + 1), "entry[0].count"),
        ("count = -5", "entry[0].count"),
        ("count = 0", "entry[0].count"),
    ];
    for (i, &(line, field)) in set_cases.iter().enumerate() {
        let path = scratch(
            &format!("set{i}.toml"),
            &format!(
                "name = \"s\"\n[[entry]]\nobject = \"{}\"\n{line}\n",
                data("soda_can.toml").display()
            ),
        );
        let r = ObjectSet::from_file(&path);
        if let Err(e) = expect_field(r, &path.display().to_string(), field) {
            failures.push(format!("{line}: {e}"));
        }
    }
    // Collection durations taken on trust.
    for duration in [1e9, f64::INFINITY, f64::NAN, -1.0, 0.0] {
        let plan = ExcitationPlan {
            duration,
            ..ExcitationPlan::default()
        };
        match collect_free_motion(&SimConfig::default(), &plan) {
            Err(SimError::InvalidConfig {
                setting: "excitation.duration",
                ..
            }) => {}
            other => failures.push(format!("duration {duration}: {:?}", other.map(|l| l.rows))),
        }
    }
    let plan = ExcitationPlan {
        speeds: vec![1e9],
        ..ExcitationPlan::default()
    };
    if !matches!(
        collect_free_motion(&SimConfig::default(), &plan),
        Err(SimError::InvalidConfig {
            setting: "excitation.speeds",
            ..
        })
    ) {
        failures.push("speeds [1e9] accepted".into());
    }
    failures
}

#[test]
fn hostile_corpus() {
    let failures = run_corpus();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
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

/// A box 30 cm across the approach: every field is in range, but the open fingertips, which
/// reach 46 mm past the palm at +-10 cm, start 10-20 mm inside it.
const WIDE_BOX: &str = r#"
name = "wide_box"
category = "attainable"
[object]
shape = "box"
size = [0.06, 0.3, 0.14]
mass = 0.5
[friction]
table = 0.5
hand = 0.9
[approach]
direction = "horizontal"
gap = [0.025, 0.035]
"#;

#[test]
fn a_start_inside_a_body_is_refused_before_the_first_tick() {
    let spec = ObjectSpec::from_toml_str(WIDE_BOX, "wide_box.toml").unwrap();
    let err = Sim::with_object(SimConfig::default(), spec).unwrap_err();
    match &err {
        SimError::StartInContact { file, contacts, .. } => {
            assert_eq!(file, "wide_box.toml");
            assert!(contacts.contains("object"), "{contacts}");
            assert!(contacts.contains("finger"), "{contacts}");
        }
        other => panic!("expected StartInContact, got {other}"),
    }
    assert!(err.to_string().contains("wide_box.toml"), "{err}");
}

#[test]
fn every_committed_scene_starts_clear() {
    for entry in std::fs::read_dir(data("")).unwrap() {
        let path = entry.unwrap().path();
        let text = std::fs::read_to_string(&path).unwrap();
        if !text.contains("[object]") {
            continue;
        }
        let spec = ObjectSpec::from_file(&path).unwrap();
        let mut sim = Sim::with_object(SimConfig::default(), spec)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        for seed in 1..3 {
            sim.reset(seed)
                .unwrap_or_else(|e| panic!("{} seed {seed}: {e}", path.display()));
            sim.step(&JointCommand::default()).unwrap();
            let f = sim
                .ground_truth()
                .contact_wrench_hand
                .fixed_rows::<3>(0)
                .norm();
            assert!(
                f < 1.0,
                "{} seed {seed}: {f} N on the first tick",
                path.display()
            );
        }
    }
    // Every committed set loads (its counts and objects are in range).
    for set in ["bench.toml", "bench_small.toml"] {
        ObjectSet::from_file(data(set)).unwrap();
    }
}

/// A number as TOML text: in range, boundaries, garbage.
fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<f64>().prop_map(|v| format!("{v:?}")),
        (-0.1f64..0.2).prop_map(|v| format!("{v:?}")),
        (any::<f64>(), any::<f64>()).prop_map(|(a, b)| format!("[{a:?}, {b:?}]")),
        (0.0f64..0.1, 0.0f64..0.1).prop_map(|(a, b)| format!("[{a:?}, {b:?}]")),
        any::<i64>().prop_map(|v| v.to_string()),
        Just("nan".to_string()),
        Just("\"cylinder\"".to_string()),
        Just("[1, 2, 3]".to_string()),
    ]
}

/// In-range object files: shape, sizes and approach drawn within the documented limits.
fn in_range_object() -> impl Strategy<Value = String> {
    (
        0usize..3,
        0.005f64..0.06,
        0.02f64..0.3,
        0.01f64..0.2,
        0.01f64..0.2,
        0.01f64..0.05,
        -0.5f64..0.5,
        -0.02f64..0.02,
    )
        .prop_map(|(shape, r, h, a, b, gap, yaw, lateral)| {
            let object = match shape {
                0 => format!("shape = \"cylinder\"\nradius = {r}\nheight = {h}"),
                1 => format!("shape = \"box\"\nsize = [{a}, {b}, {h}]"),
                _ => format!("shape = \"sphere\"\nradius = {r}"),
            };
            format!(
                "name = \"p\"\ncategory = \"hard\"\n[object]\n{object}\nmass = 0.3\n[friction]\ntable = 0.5\nhand = 0.9\n[approach]\ndirection = \"horizontal\"\ngap = {gap}\nlateral = {lateral}\napproach_yaw = {yaw}\n"
            )
        })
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

    /// One value of soda_can.toml replaced: a typed error naming the file, or a spec whose
    /// drawn starts are in range.
    #[test]
    fn one_object_value_replaced(line in 0usize..40, value in number(), seed in any::<u64>()) {
        let text = can_text();
        let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
        let keyed: Vec<usize> = lines
            .iter()
            .enumerate()
            .filter(|(_, l)| l.contains(" = ") && !l.trim_start().starts_with('#'))
            .map(|(i, _)| i)
            .collect();
        let i = keyed[line % keyed.len()];
        let key = lines[i].split(" = ").next().unwrap().to_string();
        lines[i] = format!("{key} = {value}");
        match ObjectSpec::from_toml_str(&lines.join("\n"), "fuzz.toml") {
            Ok(spec) => {
                let s = spec.sample_start(seed);
                prop_assert!(s.gap >= tg_sim::object::limits::MIN_START_GAP && s.gap.is_finite());
                prop_assert!(s.approach_yaw.abs() <= 0.5);
            }
            Err(e) => prop_assert!(e.to_string().contains("fuzz.toml"), "{}", e),
        }
    }

    /// Arbitrary text as an object file.
    #[test]
    fn random_object_text(text in ".{0,300}") {
        if let Err(e) = ObjectSpec::from_toml_str(&text, "fuzz.toml") {
            prop_assert!(e.to_string().contains("fuzz.toml"), "{}", e);
        }
    }

    /// Random set files: counts, seeds and entries.
    #[test]
    fn random_sets(count in any::<i64>(), seed in any::<i64>(), entries in 0usize..4, k in any::<u32>()) {
        let entry = format!(
            "[[entry]]\nobject = \"{}\"\ncount = {count}\nseed = {seed}\n",
            data("soda_can.toml").display()
        );
        let text = format!("name = \"s\"\n{}", entry.repeat(entries));
        let path = scratch(&format!("fuzz-set-{k}.toml"), &text);
        match ObjectSet::from_file(&path) {
            Ok(set) => {
                prop_assert!(set.entries.iter().all(|e| (1..=MAX_SET_COUNT).contains(&e.count)));
                prop_assert!(set.episodes().len() <= MAX_SET_COUNT);
            }
            Err(e) => prop_assert!(e.to_string().contains(&path.display().to_string()), "{}", e),
        }
        let _ = std::fs::remove_file(&path);
    }
}

proptest! {
    // Each case builds a simulation (inverse kinematics and a rapier world): few cases.
    #![proptest_config(config(24))]

    /// In-range random scenes: either refused with a typed error (unreachable, or starting in
    /// contact), or the first tick finds the hand clear of the object.
    #[test]
    fn in_range_scenes_start_clear_or_are_refused(text in in_range_object(), seed in 0u64..1000) {
        let spec = ObjectSpec::from_toml_str(&text, "scene.toml").unwrap();
        match Sim::with_object(SimConfig::default(), spec) {
            Ok(mut sim) => match sim.reset(seed) {
                Ok(_) => {
                    sim.step(&JointCommand::default()).unwrap();
                    let f = sim.ground_truth().contact_wrench_hand.fixed_rows::<3>(0).norm();
                    prop_assert!(f < 5.0, "{} N on the first tick:\n{}", f, text);
                }
                Err(SimError::StartInContact { .. } | SimError::Unreachable { .. }) => {}
                Err(e) => prop_assert!(false, "unexpected error {}", e),
            },
            Err(SimError::StartInContact { file, .. }) => prop_assert_eq!(file, "scene.toml"),
            Err(SimError::Unreachable { .. }) => {}
            Err(e) => prop_assert!(false, "unexpected error {}", e),
        }
    }
}
