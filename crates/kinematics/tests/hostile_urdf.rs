//! Hostile URDF input: every case ends in a typed error or a valid model, never a panic, a stack
//! overflow or an unbounded read.
//!
//! - a fixed corpus (deep nesting at and around the limit and 30,000 levels, huge attributes,
//!   many elements, `/dev/zero`, a directory, a FIFO, NaN and infinite numbers, negative masses,
//!   cyclic and very long trees), run once more in a child process (this binary re-executed)
//!   under `setrlimit(RLIMIT_AS)` of 1 GiB, as `crates/recorder/tests/hostile.rs` does;
//! - property tests (a seeded generator, `TG_URDF_CASES` cases, default 300): random mutations
//!   of the Mico URDF, and generated deep and wide documents.

use std::path::PathBuf;

use tg_kinematics::{mico, Description, KinematicsError, UrdfLimits};

fn temp_dir() -> PathBuf {
    // Cargo's scratch directory for tests (under target/): nothing is left in the system's
    // temporary directory, and the files are overwritten on the next run.
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("tg-kin-hostile");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `depth` nested elements (the `<robot>` element included), optionally inside a link.
fn nested(depth: usize, in_link: bool) -> String {
    let inner = depth.saturating_sub(if in_link { 2 } else { 1 });
    let (open, close) = if in_link {
        ("<link name='a'>", "</link>")
    } else {
        ("", "")
    };
    format!(
        "<robot name='r'>{open}{}{}{close}</robot>",
        "<x>".repeat(inner),
        "</x>".repeat(inner)
    )
}

/// A mass and an inertia on one link of an otherwise valid two-link robot.
fn one_link(mass: &str, ixx: &str, origin: &str) -> String {
    format!(
        r#"<robot name="t"><link name="base"/><link name="arm"><inertial>
        <origin xyz="{origin}"/><mass value="{mass}"/>
        <inertia ixx="{ixx}" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial></link>
        <joint name="j" type="revolute"><parent link="base"/><child link="arm"/>
        <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"#
    )
}

/// A chain base -> a -> tip and, hanging off `a`, `n` links in a row (a deep tree, flat XML).
fn long_tree(n: usize) -> String {
    let mut s =
        String::from("<robot name='long'><link name='base'/><link name='a'/><link name='tip'/>");
    let joint = |name: &str, parent: &str, child: &str| {
        format!("<joint name='{name}' type='revolute'><parent link='{parent}'/><child link='{child}'/><axis xyz='0 0 1'/><limit lower='-1' upper='1' effort='1' velocity='1'/></joint>")
    };
    s += &joint("j0", "base", "a");
    s += &joint("j1", "a", "tip");
    for i in 0..n {
        s += &format!("<link name='l{i}'><inertial><mass value='0.001'/><inertia ixx='1e-6' ixy='0' ixz='0' iyy='1e-6' iyz='0' izz='1e-6'/></inertial></link>");
        let parent = if i == 0 {
            "a".to_string()
        } else {
            format!("l{}", i - 1)
        };
        s += &joint(&format!("k{i}"), &parent, &format!("l{i}"));
    }
    s + "</robot>"
}

fn limit(
    name: &'static str,
) -> impl Fn(&Result<Description, KinematicsError>) -> Result<(), String> {
    move |r| match r {
        Err(KinematicsError::UrdfLimitExceeded { limit, .. }) if *limit == name => Ok(()),
        other => Err(format!("expected the {name} limit, got {other:?}")),
    }
}

/// Judges one outcome: `Err` is a failure message.
type Verdict<'a> = dyn Fn(&Result<Description, KinematicsError>) -> Result<(), String> + 'a;

fn any_outcome(_: &Result<Description, KinematicsError>) -> Result<(), String> {
    Ok(())
}

/// Every case of the corpus: its name and its verdict. Runs in-process and in the child.
fn run_corpus() -> Vec<String> {
    let mut failures = Vec::new();
    let mut check =
        |name: &str, result: Result<Description, KinematicsError>, verdict: &Verdict<'_>| {
            if let Err(e) = verdict(&result) {
                failures.push(format!("{name}: {e}"));
            }
        };
    let max = UrdfLimits::default().max_depth;
    for depth in [
        max - 1,
        max,
        max + 1,
        1_000,
        29_999,
        30_000,
        30_001,
        100_000,
    ] {
        for in_link in [false, true] {
            let text = nested(depth, in_link);
            let r = Description::from_urdf_str(&text);
            if depth > max {
                check(
                    &format!("nested {depth} in_link={in_link}"),
                    r,
                    &limit("max_depth"),
                );
            } else {
                // Within the limit the parser runs: a robot without joints, or a malformed link.
                check(
                    &format!("nested {depth} in_link={in_link}"),
                    r,
                    &|r: &Result<_, _>| match r {
                        Err(KinematicsError::UrdfLimitExceeded { .. }) => {
                            Err(format!("refused within the limit: {r:?}"))
                        }
                        _ => Ok(()),
                    },
                );
            }
        }
    }
    // Nesting hidden in a comment or CDATA is text, not elements.
    let commented = format!("{}<!-- {} -->", mico::URDF.trim_end(), "<x>".repeat(30_000));
    check(
        "nesting in a comment",
        Description::from_urdf_str(&commented),
        &|r: &Result<_, _>| r.as_ref().map(|_| ()).map_err(|e| format!("{e}")),
    );
    // A huge attribute, within and over a lowered size limit.
    let huge = mico::URDF.replacen(
        "name=\"m1n6s200\"",
        &format!("name=\"{}\"", "m".repeat(8 << 20)),
        1,
    );
    check(
        "8 MiB attribute",
        Description::from_urdf_str(&huge),
        &|r: &Result<_, _>| match r {
            Ok(d) if d.name.len() == 8 << 20 => Ok(()),
            other => Err(format!("{other:?}")),
        },
    );
    let small = UrdfLimits {
        max_bytes: 1 << 20,
        ..UrdfLimits::default()
    };
    check(
        "over max_bytes",
        Description::from_urdf_str_with_limits(&huge, &small),
        &limit("max_bytes"),
    );
    // Many elements, flat.
    let wide = format!("<robot name='w'>{}</robot>", "<x/>".repeat(1_000_001));
    check(
        "1,000,002 elements",
        Description::from_urdf_str(&wide),
        &limit("max_elements"),
    );
    // "Billion laughs": nine levels of ten-fold entity references (10^9 'a's once expanded),
    // as a DOCTYPE internal subset or a bare declaration: refused before any parser expands it.
    let mut entities = String::from("<!ENTITY e0 'aaaaaaaaaa'>");
    for k in 1..9 {
        entities += &format!("<!ENTITY e{k} '{}'>", format!("&e{};", k - 1).repeat(10));
    }
    for text in [
        format!("<?xml version='1.0'?><!DOCTYPE robot [{entities}]><robot name='&e8;'/>"),
        format!("{entities}<robot name='&e8;'/>"),
        mico::URDF.replacen("<robot", &format!("<!DOCTYPE robot [{entities}]><robot"), 1),
    ] {
        check(
            "entity declarations",
            Description::from_urdf_str(&text),
            &|r: &Result<_, _>| match r {
                Err(KinematicsError::MalformedUrdf { message, .. })
                    if message.contains("<!ENTITY") =>
                {
                    Ok(())
                }
                other => Err(format!("{other:?}")),
            },
        );
    }
    // Unterminated markup stops the scan; the parser reports it.
    for text in [
        "<robot name='r'><link name='a",
        "<robot name='r'><!-- ",
        "<robot name='r'><![CDATA[",
        "<",
        "",
        "<<<<>>>>",
    ] {
        check(
            &format!("truncated {text:?}"),
            Description::from_urdf_str(text),
            &|r: &Result<_, _>| match r {
                Err(KinematicsError::MalformedUrdf { .. }) => Ok(()),
                other => Err(format!("{other:?}")),
            },
        );
    }
    // NaN and infinite numbers, negative masses.
    for (mass, ixx, origin) in [
        ("nan", "1e-3", "0 0 0"),
        ("inf", "1e-3", "0 0 0"),
        ("-1", "1e-3", "0 0 0"),
        ("-0.0001", "1e-3", "0 0 0"),
        ("1", "nan", "0 0 0"),
        ("1", "-inf", "0 0 0"),
        ("1", "1e-3", "nan 0 0"),
        ("1", "1e-3", "0 inf 0"),
        ("1e308", "1e308", "1e308 0 0"),
    ] {
        let r = Description::from_urdf_str(&one_link(mass, ixx, origin));
        check(
            &format!("mass {mass} ixx {ixx} origin {origin}"),
            r,
            &|r: &Result<_, _>| match r {
                Err(KinematicsError::InvalidMass { link, .. }) if link == "arm" => Ok(()),
                Err(KinematicsError::NonFiniteModel { what }) if what.contains("arm") => Ok(()),
                // Finite extremes load; the algorithms then report overflow as an error.
                Ok(_) if mass == "1e308" => Ok(()),
                other => Err(format!("{other:?}")),
            },
        );
    }
    // Joints in a cycle: no root to walk to.
    let cycle = "<robot name='c'><link name='a'/><link name='b'/>\
        <joint name='ab' type='fixed'><parent link='a'/><child link='b'/></joint>\
        <joint name='ba' type='fixed'><parent link='b'/><child link='a'/></joint></robot>";
    check("cycle", Description::from_urdf_str(cycle), &|r: &Result<
        _,
        _,
    >| match r {
        Err(KinematicsError::InvalidTree { message }) if message.contains("cycle") => Ok(()),
        other => Err(format!("{other:?}")),
    });
    // A deep tree in flat XML: lumping 20,000 links in a row neither recurses nor goes quadratic.
    let long = Description::from_urdf_str(&long_tree(20_000)).and_then(|d| {
        let r = d.chain("base", "tip")?;
        assert!((r.moving_mass() - 20.0).abs() < 1e-9, "{}", r.moving_mass());
        Ok(d)
    });
    check("20,000 links in a row", long, &|r: &Result<_, _>| {
        r.as_ref().map(|_| ()).map_err(|e| e.to_string())
    });
    // Paths that are not regular files, and files over the limit.
    let dir = temp_dir();
    check(
        "directory",
        Description::from_urdf_file(&dir),
        &|r: &Result<_, _>| match r {
            Err(
                e @ KinematicsError::NotARegularFile {
                    kind: "a directory",
                    ..
                },
            ) if e.to_string().contains("tg-kin-hostile") => Ok(()),
            other => Err(format!("{other:?}")),
        },
    );
    #[cfg(unix)]
    {
        check(
            "/dev/zero",
            Description::from_urdf_file("/dev/zero"),
            &|r: &Result<_, _>| match r {
                Err(e @ KinematicsError::NotARegularFile { .. })
                    if e.to_string().contains("/dev/zero") =>
                {
                    Ok(())
                }
                other => Err(format!("{other:?}")),
            },
        );
        let fifo = dir.join("fifo.urdf");
        let _ = std::fs::remove_file(&fifo);
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: mkfifo with a valid NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        check("FIFO", Description::from_urdf_file(&fifo), &|r: &Result<
            _,
            _,
        >| match r {
            Err(KinematicsError::NotARegularFile { kind: "a FIFO", .. }) => Ok(()),
            other => Err(format!("{other:?}")),
        });
    }
    let big = dir.join("big.urdf");
    std::fs::write(&big, mico::URDF).unwrap();
    let tiny = UrdfLimits {
        max_bytes: 1000,
        ..UrdfLimits::default()
    };
    check(
        "file over max_bytes",
        Description::from_urdf_file_with_limits(&big, &tiny),
        &|r: &Result<_, _>| match r {
            Err(
                e @ KinematicsError::UrdfLimitExceeded {
                    file: Some(_),
                    limit: "max_bytes",
                    ..
                },
            ) if e.to_string().contains("big.urdf") => Ok(()),
            other => Err(format!("{other:?}")),
        },
    );
    let deep_file = dir.join("deep.urdf");
    std::fs::write(&deep_file, nested(30_000, true)).unwrap();
    check(
        "deep file",
        Description::from_urdf_file(&deep_file),
        &|r: &Result<_, _>| match r {
            Err(
                e @ KinematicsError::UrdfLimitExceeded {
                    limit: "max_depth", ..
                },
            ) if e.to_string().contains("deep.urdf") && e.to_string().contains("max_depth") => {
                Ok(())
            }
            other => Err(format!("{other:?}")),
        },
    );
    check(
        "the real file",
        Description::from_urdf_file(&big),
        &any_outcome,
    );
    failures
}

#[test]
fn the_hostile_corpus_ends_in_typed_errors() {
    let failures = run_corpus();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Within the default depth limit urdf-rs's recursion fits a small thread stack: the limit is
/// what keeps the parser safe, so it must be low enough for that.
#[test]
fn the_deepest_accepted_document_parses_on_a_256_kib_stack() {
    let text = nested(UrdfLimits::default().max_depth, true);
    let outcome = std::thread::Builder::new()
        .stack_size(256 << 10)
        .spawn(move || {
            Description::from_urdf_str(&text)
                .map(|_| ())
                .map_err(|e| e.to_string())
        })
        .unwrap()
        .join();
    let result = outcome.expect("no panic");
    assert!(
        !matches!(&result, Err(e) if e.contains("exceeds")),
        "{result:?}"
    );
}

/// The corpus once more in a child process whose address space is capped at 1 GiB.
#[cfg(target_os = "linux")]
#[test]
fn the_hostile_corpus_under_an_address_space_limit() {
    tg_test_support::in_child_under_address_limit(
        "the_hostile_corpus_under_an_address_space_limit",
        tg_test_support::HOSTILE_ADDRESS_SPACE_BYTES,
        || {
            let failures = run_corpus();
            assert!(failures.is_empty(), "{}", failures.join("\n"));
        },
    );
}

/// A small seeded generator (SplitMix64): the property tests below are reproducible from the
/// case number printed on failure, without a property-testing dependency.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

const MARKUP: &[&str] = &[
    "<",
    ">",
    "/",
    "\"",
    "'",
    "=",
    " ",
    "-",
    "e",
    "1",
    "0",
    ".",
    "nan",
    "inf",
    "1e308",
    "<link name='x'>",
    "</link>",
    "<joint",
    "<!--",
    "-->",
    "<![CDATA[",
    "]]>",
    "<?",
    "?>",
    "<inertial>",
    "<mass value='-1'/>",
    "<texture/>",
    "<visual>",
    "</visual>",
    "&amp;",
    "&#0;",
    "\u{0}",
    "é",
];

/// The nearest char boundary at or below `at`.
fn boundary(text: &str, at: usize) -> usize {
    let mut i = at.min(text.len());
    while !text.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// One random edit: delete, duplicate or overwrite a range, or insert markup.
fn mutate(text: &mut String, rng: &mut Rng) {
    let a = boundary(text, rng.below(text.len() + 1));
    let markup: String = (0..1 + rng.below(5))
        .map(|_| MARKUP[rng.below(MARKUP.len())])
        .collect();
    match rng.below(4) {
        0 => {
            let b = boundary(text, a + rng.below(200));
            text.replace_range(a..b.max(a), "");
        }
        1 => {
            let b = boundary(text, a + rng.below(400)).max(a);
            let piece = text[a..b].to_string();
            text.insert_str(b, &piece);
        }
        2 => text.insert_str(a, &markup),
        _ => {
            let b = boundary(text, a + markup.len()).max(a);
            text.replace_range(a..b, &markup);
        }
    }
}

/// Whatever loads must also survive the algorithms: chain extraction and dynamics.
fn exercise(d: &Description) {
    if let Ok(r) = d.chain(
        tg_kinematics::mico::BASE_LINK,
        tg_kinematics::mico::HAND_LINK,
    ) {
        let mut ws = r.workspace();
        let n = r.dof();
        let mut out = vec![0.0; n];
        let q = vec![0.1; n];
        let _ = r.inverse_dynamics(&q, &q, &q, &mut ws, &mut out);
        let _ = r.gravity_torques(&q, &mut ws, &mut out);
    }
}

fn cases() -> u64 {
    std::env::var("TG_URDF_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(300)
}

#[test]
fn mutated_mico_urdfs_load_or_fail_with_a_typed_error() {
    for case in 0..cases() {
        let mut rng = Rng(case);
        let mut text = mico::URDF.to_string();
        for _ in 0..1 + rng.below(8) {
            mutate(&mut text, &mut rng);
        }
        // A panic fails the test; the case number reproduces it.
        let outcome = std::panic::catch_unwind(|| {
            if let Ok(d) = Description::from_urdf_str(&text) {
                exercise(&d);
            }
        });
        assert!(outcome.is_ok(), "case {case} panicked on:\n{text}");
    }
}

#[test]
fn generated_deep_and_wide_documents_respect_the_limits() {
    let limits = UrdfLimits {
        max_elements: 5_000,
        ..UrdfLimits::default()
    };
    let names = [
        "x", "link", "visual", "inertial", "material", "robot", "joint",
    ];
    for case in 0..cases() {
        let mut rng = Rng(1 << 32 | case);
        let depth = rng.below(400);
        let width = rng.below(300);
        let name = names[rng.below(names.len())];
        let in_link = rng.below(2) == 1;
        let self_closing = rng.below(2) == 1;
        let (open, close) = if in_link {
            ("<link name='a'>", "</link>")
        } else {
            ("", "")
        };
        let leaf = if self_closing {
            format!("<{name}/>")
        } else {
            format!("<{name}></{name}>")
        };
        let text = format!(
            "<robot name='g'>{open}{}{}{}{close}</robot>",
            format!("<{name}>").repeat(depth),
            leaf.repeat(width),
            format!("</{name}>").repeat(depth),
        );
        let total_depth =
            1 + usize::from(in_link) + depth + usize::from(width > 0 && !self_closing);
        let elements = 1 + usize::from(in_link) + depth + width;
        let r = Description::from_urdf_str_with_limits(&text, &limits);
        let context = format!("case {case}: depth {total_depth}, {elements} elements: {r:?}");
        match &r {
            Err(KinematicsError::UrdfLimitExceeded { limit, .. }) => assert!(
                (*limit == "max_depth" && total_depth > limits.max_depth)
                    || (*limit == "max_elements" && elements > limits.max_elements),
                "{context}"
            ),
            _ => assert!(
                total_depth <= limits.max_depth && elements <= limits.max_elements,
                "{context}"
            ),
        }
        if let Ok(d) = &r {
            exercise(d);
        }
    }
}
