//! Parameter files: the bundled sets, and errors that name the file and the field.

use std::path::PathBuf;

use tg_calibration::NoBias;
use tg_controller::{
    Bound, ClosingRule, ControllerError, ControllerParams, ParamValue, TactileController,
    ZRotationLaw,
};
use tg_kinematics::Robot;

fn data_file(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("data/params")
        .join(name)
}

#[test]
fn bundled_sets_load_and_the_default_is_table1_where_it_does_not_say_otherwise() {
    for name in ControllerParams::bundled_names() {
        let p = ControllerParams::named(name).unwrap();
        p.validate().unwrap();
        let from_file =
            ControllerParams::from_toml_file(data_file(&format!("{name}.toml"))).unwrap();
        assert_eq!(p, from_file, "{name}");
        let round = ControllerParams::from_toml_str(&p.to_toml_string(), "round trip").unwrap();
        assert_eq!(p, round, "{name}");
    }
    let d = ControllerParams::default();
    assert_eq!(d, ControllerParams::named("default").unwrap());
    // The default is Table I plus the tare, with the alignment laws waiting for contact and
    // the z rotation's gain and lever arm turned down (docs/CONTROLLER.md): otherwise the same
    // gains.
    let mut laws = d.laws.clone();
    assert!(!laws.align_before_contact);
    assert!(laws.alpha_wz < 1.0 && laws.beta_wz < 0.025);
    laws.align_before_contact = true;
    (laws.alpha_wz, laws.beta_wz) = (1.0, 0.025);
    assert_eq!(laws, ControllerParams::named("table1").unwrap().laws);
    assert!(d.estimator.tare_time > 0.0);
    assert!(d.estimator.zero_tracking_time > 0.0);
    for paper in ["table1", "table1-published", "experiment"] {
        let e = ControllerParams::named(paper).unwrap().estimator;
        assert_eq!((e.tare_time, e.zero_tracking_time), (0.0, 0.0), "{paper}");
    }
    assert_eq!(d.closing.rule, ClosingRule::Latched);
    assert_eq!(d.laws.z_rotation, ZRotationLaw::Corrected);
}

#[test]
fn table1_is_the_paper_and_the_variants_differ_only_where_they_say() {
    let t = ControllerParams::named("table1").unwrap();
    let l = &t.laws;
    assert_eq!(
        (
            l.v_dz, l.alpha_vx, l.alpha_vy, l.alpha_vz, l.alpha_wx, l.alpha_wy, l.alpha_wz,
            l.beta_wz
        ),
        (0.0055, 0.0025, 0.0025, 0.4, 0.25, 0.0025, 1.0, 0.025)
    );
    assert_eq!((l.b_v, l.b_w), ([1.0; 3], [1.0; 3]));
    assert_eq!(l.set_force(), -2.5);

    let mut e = ControllerParams::named("experiment").unwrap();
    assert_eq!(e.laws.alpha_wx, 0.0025);
    e.laws.alpha_wx = 0.25;
    assert_eq!(e, t);

    let mut p = ControllerParams::named("table1-published").unwrap();
    assert_eq!(p.laws.z_rotation, ZRotationLaw::Published);
    p.laws.z_rotation = ZRotationLaw::Corrected;
    assert_eq!(p, t);
}

fn default_text() -> String {
    std::fs::read_to_string(data_file("default.toml")).unwrap()
}

fn parse_err(text: &str) -> String {
    let e = ControllerParams::from_toml_str(text, "custom.toml").unwrap_err();
    let s = e.to_string();
    assert!(s.contains("custom.toml"), "no file name: {s}");
    s
}

#[test]
fn unknown_missing_and_mistyped_fields_are_named() {
    let text = default_text();
    let s = parse_err(&text.replace("alpha_vz = 0.4", "alpha_vz = 0.4\nalpha_zv = 0.4"));
    assert!(s.contains("alpha_zv"), "{s}");
    let s = parse_err(&text.replace("beta_wz = 0.01", ""));
    assert!(s.contains("beta_wz"), "{s}");
    let s = parse_err(&text.replace("force_limit = 40.0", "force_limit = \"high\""));
    assert!(s.contains("force_limit"), "{s}");
    let s = parse_err(&text.replace("rule = \"latched\"", "rule = \"sometimes\""));
    assert!(s.contains("sometimes") && s.contains("latched"), "{s}");
    let s = parse_err(&text.replace("[lift]", "[lifting]"));
    assert!(s.contains("lifting"), "{s}");
    let s = parse_err("not toml at all [");
    assert!(s.contains("invalid parameter file"), "{s}");
}

#[test]
fn out_of_range_values_are_named() {
    let text = default_text();
    for (from, to, field) in [
        ("alpha_vz = 0.4", "alpha_vz = 0.0", "laws.alpha_vz"),
        ("v_dz = 0.0055", "v_dz = nan", "laws.v_dz"),
        (
            "b_v = [1.0, 1.0, 1.0]",
            "b_v = [1.0, -1.0, 1.0]",
            "laws.b_v[1]",
        ),
        (
            "low_pass_hz = 20.0",
            "low_pass_hz = -5.0",
            "estimator.low_pass_hz",
        ),
        (
            "max_closure = 1.0",
            "max_closure = 1.5",
            "closing.max_closure",
        ),
        (
            "min_grasp_closure = 0.05",
            "min_grasp_closure = 0.99",
            "closing.min_grasp_closure",
        ),
        (
            "input_timeout = 0.05",
            "input_timeout = 0.0",
            "safety.input_timeout",
        ),
        (
            "max_linear_speed = 0.05",
            "max_linear_speed = inf",
            "safety.max_linear_speed",
        ),
    ] {
        assert!(text.contains(from), "{from}");
        let err =
            ControllerParams::from_toml_str(&text.replace(from, to), "custom.toml").unwrap_err();
        assert!(
            matches!(&err, ControllerError::InvalidParameter { field: f, file, .. } if f == field && file == "custom.toml"),
            "{from} -> {to}: {err}"
        );
    }
    // Infinite timeouts are allowed.
    let p = ControllerParams::from_toml_str(
        &text.replace("grasp_timeout = 120.0", "grasp_timeout = inf"),
        "x",
    )
    .unwrap();
    assert!(p.closing.grasp_timeout.is_infinite());
}

#[test]
fn file_and_set_errors_name_the_culprit() {
    let err = ControllerParams::from_toml_file("/nonexistent/params.toml").unwrap_err();
    assert!(matches!(err, ControllerError::InputFile(_)));
    assert!(
        err.to_string().contains("/nonexistent/params.toml"),
        "{err}"
    );

    let err = ControllerParams::named("table2").unwrap_err();
    let s = err.to_string();
    assert!(
        s.contains("table2") && s.contains("table1") && s.contains("experiment"),
        "{s}"
    );
}

#[test]
fn constructor_rejects_bad_rates_and_bias_models() {
    let robot = Robot::mico();
    let p = ControllerParams::default();
    for rate in [0.0, -100.0, f64::NAN, f64::INFINITY] {
        let err = TactileController::new(robot.clone(), NoBias::new(vec![0.0; 6]), p.clone(), rate)
            .unwrap_err();
        assert!(matches!(err, ControllerError::InvalidRate { .. }), "{err}");
    }
    let err = TactileController::new(robot.clone(), NoBias::new(vec![0.0; 5]), p.clone(), 1000.0)
        .unwrap_err();
    assert!(err.to_string().contains("dof has length 5"), "{err}");
    let err = TactileController::new(
        robot.clone(),
        NoBias::new(vec![0.0, 0.0, -1.0, 0.0, 0.0, 0.0]),
        p.clone(),
        1000.0,
    )
    .unwrap_err();
    assert!(err.to_string().contains("m1n6s200_joint_3"), "{err}");
    let mut bad = p;
    bad.safety.torque_limit = -1.0;
    let err = TactileController::new(robot, NoBias::new(vec![0.0; 6]), bad, 1000.0).unwrap_err();
    assert!(err.to_string().contains("safety.torque_limit"), "{err}");
}

/// The flattened TOML keys of `p`: `section.field`.
fn toml_keys(p: &ControllerParams) -> Vec<String> {
    let value: toml::Table = toml::from_str(&p.to_toml_string()).unwrap();
    let mut keys = Vec::new();
    for (section, fields) in &value {
        for field in fields.as_table().unwrap().keys() {
            keys.push(format!("{section}.{field}"));
        }
    }
    keys.sort();
    keys
}

#[test]
fn the_table_names_every_field_once_and_reads_what_the_structs_hold() {
    let p = ControllerParams::default();
    let mut keys: Vec<String> = ControllerParams::parameters()
        .iter()
        .map(|q| q.key().to_string())
        .collect();
    keys.sort();
    let n = keys.len();
    keys.dedup();
    assert_eq!(keys.len(), n, "a key appears twice");
    assert_eq!(keys, toml_keys(&p), "the table and the TOML layout differ");

    // Every value read by name is the field's, and written back by name changes nothing.
    for q in ControllerParams::parameters() {
        let v = p.get(q.key()).unwrap();
        let toml_value =
            &toml::from_str::<toml::Table>(&p.to_toml_string()).unwrap()[q.section()][q.field()];
        match (&v, toml_value) {
            (ParamValue::Number(x), toml::Value::Float(y)) => assert_eq!(x, y, "{}", q.key()),
            (ParamValue::Triple(x), toml::Value::Array(y)) => {
                let y: Vec<f64> = y.iter().map(|e| e.as_float().unwrap()).collect();
                assert_eq!(x.as_slice(), y, "{}", q.key());
            }
            (ParamValue::Flag(x), toml::Value::Boolean(y)) => assert_eq!(x, y, "{}", q.key()),
            (ParamValue::Choice(x), toml::Value::String(y)) => assert_eq!(x, y, "{}", q.key()),
            other => panic!("{}: {other:?}", q.key()),
        }
        let mut copy = p.clone();
        copy.set(q.key(), v).unwrap();
        assert_eq!(copy, p, "{}", q.key());
        // A range that names another parameter names one that exists.
        if let Some(r) = q.range() {
            for b in [r.lo, r.hi] {
                if let Bound::Param(other) = b {
                    assert!(ControllerParams::parameter(other).is_ok(), "{other}");
                }
            }
        }
    }
}

#[test]
fn choice_names_are_the_toml_names() {
    for (i, name) in ClosingRule::NAMES.iter().enumerate() {
        let rule = ClosingRule::from_name(name).unwrap();
        assert_eq!((rule.name(), rule as usize), (*name, i));
        let text = default_text().replace("rule = \"latched\"", &format!("rule = \"{name}\""));
        let p = ControllerParams::from_toml_str(&text, "x");
        // The regulated rule may trip a cross-field rule; it must still parse as that rule.
        if let Ok(p) = p {
            assert_eq!(p.closing.rule, rule);
        }
        assert_eq!(toml::Value::try_from(rule).unwrap().as_str(), Some(*name));
    }
    for (i, name) in ZRotationLaw::NAMES.iter().enumerate() {
        let law = ZRotationLaw::from_name(name).unwrap();
        assert_eq!((law.name(), law as usize), (*name, i));
        assert_eq!(toml::Value::try_from(law).unwrap().as_str(), Some(*name));
    }
    assert_eq!(ClosingRule::from_name("sometimes"), None);
}

#[test]
fn messages_state_the_field_the_value_and_the_range_from_the_table() {
    let text = default_text();
    for (from, to, message) in [
        (
            "contact_force = 1.5",
            "contact_force = -1.0",
            "invalid parameter closing.contact_force = -1 in custom.toml: must be finite and > 0 N",
        ),
        (
            "alpha_vz = 0.4",
            "alpha_vz = 11.0",
            "invalid parameter laws.alpha_vz = 11 in custom.toml: must be finite, in (0, 10] 1/N",
        ),
        (
            "v_dz = 0.0055",
            "v_dz = 0.06",
            "invalid parameter laws.v_dz = 0.06 in custom.toml: must be finite, in [0, safety.max_linear_speed] m/s",
        ),
        (
            "b_w = [1.0, 1.0, 1.0]",
            "b_w = [1.0, 1.0, 101.0]",
            "invalid parameter laws.b_w[2] = 101 in custom.toml: must be finite, in [0, 100] 1/s",
        ),
        (
            "zero_tracking_time = 2.0",
            "zero_tracking_time = 0.5",
            "invalid parameter estimator.zero_tracking_time = 0.5 in custom.toml: must be 0 (off) or finite, in [1, 60] s",
        ),
        (
            "input_timeout = 0.05",
            "input_timeout = -inf",
            "invalid parameter safety.input_timeout = -inf in custom.toml: must be > 0 s (inf allowed)",
        ),
        (
            "beta_wz = 0.01",
            "beta_wz = -0.6",
            "invalid parameter laws.beta_wz = -0.6 in custom.toml: must be finite, in [-0.5, 0.5] m",
        ),
    ] {
        assert!(text.contains(from), "{from}");
        assert_eq!(parse_err(&text.replace(from, to)), message);
    }
    // Zero is "off" for the zero tracking, and allowed.
    let p = ControllerParams::from_toml_str(
        &text.replace("zero_tracking_time = 2.0", "zero_tracking_time = 0.0"),
        "x",
    )
    .unwrap();
    assert_eq!(p.estimator.zero_tracking_time, 0.0);
    // A bad cap is reported as itself, not as the speeds it bounds.
    let s = parse_err(&text.replace("max_linear_speed = 0.05", "max_linear_speed = nan"));
    assert!(s.contains("safety.max_linear_speed = NaN"), "{s}");
}

#[test]
fn access_by_name_is_typed_and_checked() {
    let mut p = ControllerParams::default();
    p.set("closing.rule", ParamValue::Choice("convergence".into()))
        .unwrap();
    assert_eq!(p.closing.rule, ClosingRule::Convergence);
    p.set("laws.b_v", ParamValue::Triple([2.0, 3.0, 4.0]))
        .unwrap();
    assert_eq!(p.laws.b_v, [2.0, 3.0, 4.0]);
    p.set("laws.align_before_contact", ParamValue::Flag(true))
        .unwrap();
    assert!(p.laws.align_before_contact);
    let before = p.clone();

    let err = p.set("laws.v_zz", ParamValue::Number(1.0)).unwrap_err();
    assert!(
        matches!(&err, ControllerError::UnknownParameter { key, .. } if key == "laws.v_zz"),
        "{err}"
    );
    assert!(
        err.to_string()
            .starts_with("unknown parameter 'laws.v_zz' ('laws' has: v_dz, alpha_vx"),
        "{err}"
    );
    let err = p.get("law.v_dz").unwrap_err().to_string();
    assert!(
        err.contains("the sections are: laws, estimator, damping, closing, lift, safety"),
        "{err}"
    );
    let err = p.get("laws").unwrap_err().to_string();
    assert!(err.contains("'laws' is a section"), "{err}");

    let err = p.set("laws.v_dz", ParamValue::Flag(true)).unwrap_err();
    assert_eq!(
        err.to_string(),
        "parameter 'laws.v_dz' must be a number, got true"
    );
    let err = p
        .set("closing.rule", ParamValue::Choice("sometimes".into()))
        .unwrap_err();
    assert_eq!(
        err.to_string(),
        "parameter 'closing.rule' must be one of 'latched', 'convergence', 'regulated', 'disabled', got 'sometimes'"
    );
    let err = p
        .set("laws.b_v", ParamValue::Triple([1.0, -1.0, 1.0]))
        .unwrap_err();
    assert!(
        matches!(&err, ControllerError::InvalidParameter { field, value, .. } if field == "laws.b_v[1]" && *value == -1.0),
        "{err}"
    );
    // A bound naming another parameter waits for validate: the changes may come in any order.
    p.set("laws.v_dz", ParamValue::Number(0.1)).unwrap();
    assert!(p.validate().unwrap_err().to_string().contains("laws.v_dz"));
    p.set("safety.max_linear_speed", ParamValue::Number(0.2))
        .unwrap();
    p.set("estimator.tare_time", ParamValue::Number(0.0))
        .unwrap();
    p.validate().unwrap();
    let mut q = before.clone();
    assert!(q
        .set("safety.force_limit", ParamValue::Number(101.0))
        .is_err());
    assert_eq!(q, before, "unchanged on error");
}
