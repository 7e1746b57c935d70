//! Parameter files: the bundled sets, and errors that name the file and the field.

use std::path::PathBuf;

use tg_calibration::NoBias;
use tg_controller::{
    ClosingRule, ControllerError, ControllerParams, TactileController, ZRotationLaw,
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
