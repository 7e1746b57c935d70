//! Object and object-set files: every shipped file loads and is reachable; every kind of bad
//! file gives a typed error naming the file and the field.

mod common;

use tg_sim::{
    Category, JointCommand, ObjectSet, ObjectShape, ObjectSpec, Scene, SensorBias, Sim, SimConfig,
    SimError,
};

fn data(path: &str) -> String {
    format!("{}/data/objects/{path}", env!("CARGO_MANIFEST_DIR"))
}

const GOOD: &str = r#"
name = "can"
category = "hard"
[object]
shape = "cylinder"
radius = 0.033
height = 0.122
mass = 0.35
[friction]
table = 0.5
hand = 0.9
[approach]
direction = "horizontal"
gap = [0.025, 0.035]
"#;

fn parse(text: &str) -> Result<ObjectSpec, SimError> {
    ObjectSpec::from_toml_str(text, "test.toml")
}

/// The error for `text`, with its message; asserts that it names the file and `field`.
fn expect_field_error(text: &str, field: &str) -> String {
    let err = parse(text).expect_err("the file is bad");
    let message = err.to_string();
    assert!(message.contains("test.toml"), "names the file: {message}");
    let named = match &err {
        SimError::MissingField { field: f, .. }
        | SimError::InvalidField { field: f, .. }
        | SimError::UnknownField { field: f, .. } => f.clone(),
        other => panic!("expected a field error, got {other:?}"),
    };
    assert_eq!(named, field, "{message}");
    message
}

#[test]
fn the_good_example_parses() {
    let spec = parse(GOOD).unwrap();
    assert_eq!(
        spec.shape,
        ObjectShape::Cylinder {
            radius: 0.033,
            height: 0.122
        }
    );
    assert_eq!(spec.friction.palm, 0.9, "palm defaults to hand");
}

#[test]
fn unknown_shape_is_named() {
    let m = expect_field_error(&GOOD.replace("\"cylinder\"", "\"cube\""), "object.shape");
    assert!(
        m.contains("cube") && m.contains("cylinder, box, sphere or bottle"),
        "{m}"
    );
}

#[test]
fn negative_size_is_named() {
    let m = expect_field_error(
        &GOOD.replace("radius = 0.033", "radius = -0.033"),
        "object.radius",
    );
    assert!(m.contains("-0.033"), "{m}");
    expect_field_error(
        &GOOD.replace("height = 0.122", "height = 0"),
        "object.height",
    );
}

#[test]
fn negative_mass_is_named() {
    let m = expect_field_error(&GOOD.replace("mass = 0.35", "mass = -1.0"), "object.mass");
    assert!(m.contains("must be in [0.001, 10] kg"), "{m}");
}

#[test]
fn missing_fields_are_named() {
    expect_field_error(&GOOD.replace("mass = 0.35", ""), "object.mass");
    expect_field_error(&GOOD.replace("shape = \"cylinder\"", ""), "object.shape");
    expect_field_error(&GOOD.replace("name = \"can\"", ""), "name");
    expect_field_error(&GOOD.replace("hand = 0.9", ""), "friction.hand");
    expect_field_error(&GOOD.replace("gap = [0.025, 0.035]", ""), "approach.gap");
    let no_table = GOOD.replace("[friction]\ntable = 0.5\nhand = 0.9\n", "");
    let m = expect_field_error(&no_table, "friction");
    assert!(m.contains("missing field `friction`"), "{m}");
}

#[test]
fn wrong_types_ranges_and_names_are_named() {
    let m = expect_field_error(
        &GOOD.replace("mass = 0.35", "mass = \"heavy\""),
        "object.mass",
    );
    assert!(m.contains("expected a number"), "{m}");
    expect_field_error(
        &GOOD.replace("[0.025, 0.035]", "[0.035, 0.025]"),
        "approach.gap",
    );
    expect_field_error(
        &GOOD.replace("[0.025, 0.035]", "[-0.01, 0.02]"),
        "approach.gap",
    );
    expect_field_error(
        &GOOD.replace("table = 0.5", "table = -0.5"),
        "friction.table",
    );
    expect_field_error(&GOOD.replace("\"hard\"", "\"easy\""), "category");
    expect_field_error(
        &GOOD.replace("\"horizontal\"", "\"sideways\""),
        "approach.direction",
    );
    let m = expect_field_error(
        &GOOD.replace("mass = 0.35", "mass = 0.35\nmas = 0.35"),
        "object.mas",
    );
    assert!(m.contains("unknown field"), "{m}");
    let nan = GOOD.replace("radius = 0.033", "radius = nan");
    expect_field_error(&nan, "object.radius");
}

#[test]
fn shape_specific_fields_are_checked() {
    let box_ok = GOOD.replace(
        "shape = \"cylinder\"\nradius = 0.033\nheight = 0.122",
        "shape = \"box\"\nsize = [0.06, 0.07, 0.14]",
    );
    assert!(parse(&box_ok).is_ok());
    expect_field_error(
        &box_ok.replace("[0.06, 0.07, 0.14]", "[0.06, 0.07]"),
        "object.size",
    );
    expect_field_error(
        &box_ok.replace("[0.06, 0.07, 0.14]", "[0.06, -0.07, 0.14]"),
        "object.size",
    );
    // A cylinder field on a box is unknown there.
    expect_field_error(
        &box_ok.replace("mass = 0.35", "mass = 0.35\nradius = 0.03"),
        "object.radius",
    );
    let bottle = GOOD.replace(
        "shape = \"cylinder\"\nradius = 0.033\nheight = 0.122",
        "shape = \"bottle\"\nradius = 0.033\nheight = 0.2\nneck_radius = 0.04\nneck_height = 0.05",
    );
    expect_field_error(&bottle, "object.neck_radius");
}

#[test]
fn bad_files_and_sets_name_the_file() {
    match ObjectSpec::from_file(data("no_such_object.toml")) {
        Err(SimError::InputFile(e)) => assert!(e.path().ends_with("no_such_object.toml")),
        other => panic!("expected an I/O error, got {other:?}"),
    }
    let err = ObjectSpec::from_toml_str("name = [", "broken.toml").unwrap_err();
    assert!(
        matches!(err, SimError::Toml { .. }) && err.to_string().contains("broken.toml"),
        "{err}"
    );

    let dir = std::env::temp_dir().join(format!("tg-sim-objects-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("can.toml"), GOOD).unwrap();
    let set = |body: &str| {
        std::fs::write(dir.join("set.toml"), body).unwrap();
        ObjectSet::from_file(dir.join("set.toml"))
    };
    let ok = set("name = \"s\"\n[[entry]]\nobject = \"can.toml\"\ncount = 3\nseed = 10\n").unwrap();
    let seeds: Vec<u64> = ok.episodes().iter().map(|e| e.1).collect();
    assert_eq!(seeds, [10, 11, 12]);
    match set("name = \"s\"\n[[entry]]\nobject = \"can.toml\"\ncount = 0\n") {
        Err(SimError::InvalidField { field, file, .. }) => {
            assert_eq!(field, "entry[0].count");
            assert!(file.ends_with("set.toml"));
        }
        other => panic!("expected a count error, got {other:?}"),
    }
    match set("name = \"s\"\n[[entry]]\ncount = 1\n") {
        Err(SimError::MissingField { field, .. }) => assert_eq!(field, "entry[0].object"),
        other => panic!("expected a missing object, got {other:?}"),
    }
    std::fs::write(
        dir.join("bad.toml"),
        GOOD.replace("mass = 0.35", "mass = -2"),
    )
    .unwrap();
    match set("name = \"s\"\n[[entry]]\nobject = \"bad.toml\"\ncount = 1\n") {
        Err(SimError::InvalidField { field, file, .. }) => {
            assert_eq!(field, "object.mass");
            assert!(
                file.ends_with("bad.toml"),
                "the listed object file is named: {file}"
            );
        }
        other => panic!("expected the object's error, got {other:?}"),
    }
    match set("name = \"s\"\n[[entry]]\nobject = \"can.toml\"\ncount = 1\n[[entry]]\nobject = \"can.toml\"\ncount = 1\n") {
        Err(SimError::InvalidField { field, .. }) => assert_eq!(field, "entry[1].object"),
        other => panic!("expected a duplicate error, got {other:?}"),
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Every shipped scene loads, has a start clear of the table and of the object, and the
/// object rests where the file puts it.
#[test]
fn every_bench_scene_starts_clean() {
    let set = ObjectSet::from_file(data("bench.toml")).unwrap();
    assert!(set.entries.len() >= 10);
    let categories: Vec<Category> = set.entries.iter().map(|e| e.object.category).collect();
    assert!(categories.contains(&Category::Attainable) && categories.contains(&Category::Hard));
    let config = SimConfig {
        bias: SensorBias::off(),
        ..Default::default()
    };
    for entry in &set.entries {
        let mut sim = Sim::new(
            config.clone(),
            Scene::Object(Box::new(entry.object.clone())),
        )
        .unwrap();
        for seed in [entry.first_seed, entry.first_seed + 1] {
            sim.reset(seed).unwrap();
            let start = sim.start().clone();
            assert!(
                start.clearance >= tg_sim::scene::MIN_CLEARANCE,
                "{} seed {seed}",
                entry.object.name
            );
            assert!(
                start.condition < 20.0,
                "{} seed {seed}: cond {}",
                entry.object.name,
                start.condition
            );
            for _ in 0..50 {
                sim.step(&JointCommand::default()).unwrap();
            }
            let truth = sim.ground_truth();
            assert!(
                !truth.contacts.robot_object && !truth.contacts.robot_fixture,
                "{}: {:?}",
                entry.object.name,
                truth.contacts
            );
            assert!(
                truth.contacts.object_table,
                "{} stands on the table",
                entry.object.name
            );
            let moved = (truth.object_pose.unwrap().translation.vector
                - start.object_pose.unwrap().translation.vector)
                .norm();
            assert!(
                moved < 1e-4,
                "{} settles in place ({moved} m)",
                entry.object.name
            );
            // The palm faces the object at the drawn gap.
            let hand = truth.hand_pose;
            let obj = start.object_pose.unwrap().translation.vector;
            let in_hand = hand.inverse_transform_point(&obj.into());
            assert!(
                in_hand.z > sim.palm_offset() + start.sample.gap - 0.01,
                "{}: object in front of the palm",
                entry.object.name
            );
        }
    }
}

/// The bundled scenes and sets are exactly the files of `crates/sim/data/objects/`, and equal
/// what the files give (only the `source` label differs), so a name and a path select the same
/// scene.
#[test]
fn bundled_scenes_and_sets_are_the_directory_s_files() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/objects");
    let mut stems: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    stems.sort();
    let mut bundled: Vec<String> = ObjectSpec::bundled_names()
        .chain(ObjectSet::bundled_names())
        .map(str::to_owned)
        .collect();
    bundled.sort();
    assert_eq!(bundled, stems, "every file is bundled, once");

    let same_scene = |a: &ObjectSpec, b: &ObjectSpec| {
        ObjectSpec {
            source: b.source.clone(),
            ..a.clone()
        } == *b
    };
    for name in ObjectSpec::bundled_names() {
        let spec = ObjectSpec::bundled(name).unwrap();
        assert_eq!(spec.source, format!("bundled '{name}'"));
        let file = ObjectSpec::from_file(data(&format!("{name}.toml"))).unwrap();
        assert!(same_scene(&spec, &file), "{name}");
        assert_eq!(ObjectSpec::from_name_or_file(name).unwrap(), spec);
    }
    for name in ObjectSet::bundled_names() {
        let set = ObjectSet::bundled(name).unwrap();
        let file = ObjectSet::from_file(data(&format!("{name}.toml"))).unwrap();
        assert_eq!(
            (&set.name, set.entries.len()),
            (&file.name, file.entries.len())
        );
        for (a, b) in set.entries.iter().zip(&file.entries) {
            assert!(
                same_scene(&a.object, &b.object),
                "{name}: {}",
                a.object.name
            );
            assert_eq!((a.count, a.first_seed), (b.count, b.first_seed));
            // The set's scenes are the bundled scenes themselves.
            assert_eq!(a.object, ObjectSpec::bundled(&a.object.name).unwrap());
        }
        assert_eq!(ObjectSet::from_name_or_file(name).unwrap(), set);
    }

    // A path is a path, even with a bundled scene's stem; a bare unknown name lists the names.
    let path = data("soda_can.toml");
    assert_eq!(
        ObjectSpec::from_name_or_file(&path).unwrap().source,
        path,
        "read from the file"
    );
    for err in [
        ObjectSpec::bundled("sodacan").unwrap_err(),
        ObjectSpec::from_name_or_file("sodacan").unwrap_err(),
        ObjectSpec::bundled("bench").unwrap_err(),
    ] {
        let m = err.to_string();
        assert!(
            matches!(err, SimError::UnknownBundled { what: "object", .. })
                && m.contains("soda_can_backstop"),
            "{m}"
        );
    }
    let err = ObjectSet::from_name_or_file("benchmark").unwrap_err();
    assert!(
        matches!(&err, SimError::UnknownBundled { what: "object set", name, .. } if name == "benchmark")
            && err.to_string().contains("bench_small"),
        "{err}"
    );
    assert!(matches!(
        ObjectSpec::from_name_or_file("missing.toml"),
        Err(SimError::InputFile(_))
    ));
}
