//! Any serial arm on the command line (`--urdf PATH --tip LINK [--base LINK]`), and a model
//! that knows its robot: `train` stores the arm in the model file, `estimate` uses it and
//! refuses another, a hostile stored URDF is refused, `collect` refuses an arm the simulation
//! does not model. The KUKA LWR4+ URDFs of `../shared/data/real` (or `$TG_REAL_DATA`) load
//! through the same flags, the nominal one with the warning about its second `<origin>`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use tg_kinematics::Robot;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_tactile-grasp"));
    c.arg("--quiet");
    c
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A clean error exit (1, no panic) whose stderr holds every needle.
fn refused(o: &Output, needles: &[&str]) -> String {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(1), "not a clean error exit:\n{e}");
    assert!(!e.contains("panicked"), "{e}");
    for n in needles {
        assert!(e.contains(n), "stderr lacks '{n}':\n{e}");
    }
    e
}

fn ok(o: &Output) {
    assert!(o.status.success(), "failed:\n{}", stderr(o));
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tg-arm-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A 7-joint arm: alternating z and y axes, 1 kg links, under a root link `world`.
fn seven_urdf() -> String {
    let mut s = String::from(
        "<robot name='seven'><link name='world'/><link name='base'/>\
        <joint name='fix' type='fixed'><parent link='world'/><child link='base'/></joint>",
    );
    for j in 1..=7 {
        s += &format!(
            "<link name='l{j}'><inertial><mass value='1'/><origin xyz='0 0 0.1'/>\
             <inertia ixx='0.01' iyy='0.01' izz='0.005' ixy='0' ixz='0' iyz='0'/></inertial></link>\
             <joint name='j{j}' type='revolute'><parent link='{}'/><child link='l{j}'/>\
             <origin xyz='0 0 0.2'/><axis xyz='{}'/><limit lower='-3' upper='3' effort='50' velocity='2'/></joint>",
            if j == 1 { "base".to_string() } else { format!("l{}", j - 1) },
            if j % 2 == 0 { "0 1 0" } else { "0 0 1" }
        );
    }
    s + "</robot>"
}

/// One sample: t, q, qd, tau, qdd.
type Row = (f64, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

/// `seconds` of free motion of `robot` at 100 Hz with a known bias (1.1 x gravity, Coulomb
/// friction, offsets) and a logged acceleration, as CSV rows of the columns
/// `t,q..,qd..,tau..,qdd..`.
fn motion(robot: &Robot, seconds: f64) -> Vec<Row> {
    let n = robot.dof();
    let mut ws = robot.workspace();
    let mut g = vec![0.0; n];
    let rows = (seconds * 100.0) as usize;
    (0..rows)
        .map(|k| {
            let t = k as f64 * 0.01;
            let w = |j: usize| 0.5 + 0.1 * j as f64;
            let q: Vec<f64> = (0..n)
                .map(|j| 0.3 + 0.7 * (w(j) * t + j as f64).sin())
                .collect();
            let qd: Vec<f64> = (0..n)
                .map(|j| 0.7 * w(j) * (w(j) * t + j as f64).cos())
                .collect();
            let qdd: Vec<f64> = (0..n)
                .map(|j| -0.7 * w(j) * w(j) * (w(j) * t + j as f64).sin())
                .collect();
            robot.gravity_torques(&q, &mut ws, &mut g).unwrap();
            let tau = (0..n)
                .map(|j| 1.1 * g[j] + 0.3 * qd[j].signum() + 0.05 * (j + 1) as f64)
                .collect();
            (t, q, qd, tau, qdd)
        })
        .collect()
}

fn write_csv(path: &Path, robot: &Robot, seconds: f64) {
    let n = robot.dof();
    let mut text = String::from("t");
    for b in ["q", "qd", "tau", "qdd"] {
        for j in 1..=n {
            text += &format!(",{b}{j}");
        }
    }
    text.push('\n');
    for (t, q, qd, tau, qdd) in motion(robot, seconds) {
        text += &t.to_string();
        for v in q.iter().chain(&qd).chain(&tau).chain(&qdd) {
            text += &format!(",{v}");
        }
        text.push('\n');
    }
    std::fs::write(path, text).unwrap();
}

/// A recording of the same motion with `/joint_states` named by the robot's joints.
fn write_recording(path: &Path, robot: &Robot, seconds: f64) {
    let names: Vec<String> = robot.joints().iter().map(|j| j.name.clone()).collect();
    let mut rec = tg_recorder::Recorder::builder(names.iter().map(String::as_str))
        .hand_frame(robot.tip_link())
        .create(path)
        .unwrap();
    for (t, q, qd, tau, _) in motion(robot, seconds) {
        let t_ns = (t * 1e9).round() as u64 + 1_000_000;
        rec.record_joint_states(&tg_recorder::JointStatesSample::new(t_ns, &q, &qd, &tau).unwrap())
            .unwrap();
    }
    rec.finish().unwrap();
}

#[test]
fn a_seven_joint_arm_trains_and_estimates_from_its_urdf_and_the_model_refuses_the_mico() {
    let dir = scratch("seven");
    let urdf = dir.join("seven.urdf");
    std::fs::write(&urdf, seven_urdf()).unwrap();
    let robot = Robot::from_urdf_str(&seven_urdf(), "world", "l7").unwrap();
    let (csv, log) = (dir.join("free.csv"), dir.join("session.mcap"));
    write_csv(&csv, &robot, 40.0);
    write_recording(&log, &robot, 10.0);
    let model = dir.join("m.safetensors");
    // --base defaults to the URDF's root link (`world`).
    ok(&run(&[
        "train",
        "--data",
        s(&csv),
        "--kind",
        "model-based",
        "--urdf",
        s(&urdf),
        "--tip",
        "l7",
        "--out",
        s(&model),
    ]));
    let back = tg_calibration::AnyBiasModel::load(&model).unwrap();
    let (stored, source) = back.robot().unwrap();
    assert!(
        matches!(source, tg_calibration::RobotSource::Urdf { base_link, tip_link, .. }
        if base_link == "world" && tip_link == "l7")
    );
    assert!(tg_calibration::same_robot(stored, &robot));

    // estimate takes the arm from the model, with or without the same --urdf.
    let out = dir.join("est");
    ok(&run(&[
        "estimate",
        "--data",
        s(&log),
        "--model",
        s(&model),
        "--out",
        s(&out),
    ]));
    let rows = std::fs::read_to_string(out.join("estimate.csv"))
        .unwrap()
        .lines()
        .count();
    assert_eq!(rows, 1 + 1000);
    let out2 = dir.join("est2");
    ok(&run(&[
        "estimate",
        "--data",
        s(&log),
        "--model",
        s(&model),
        "--urdf",
        s(&urdf),
        "--tip",
        "l7",
        "--out",
        s(&out2),
    ]));

    // The model with another arm: refused, both robots named with their joints and tips.
    let mico_urdf = dir.join("mico.urdf");
    std::fs::write(&mico_urdf, tg_kinematics::mico::URDF).unwrap();
    let e = refused(
        &run(&[
            "estimate",
            "--data",
            s(&log),
            "--model",
            s(&model),
            "--urdf",
            s(&mico_urdf),
            "--base",
            "m1n6s200_link_base",
            "--tip",
            "m1n6s200_end_effector",
            "--out",
            s(&dir.join("est3")),
        ]),
        &[
            "'seven' (7 joints",
            "'m1n6s200' (6 joints",
            "tip link 'l7'",
            "joint counts differ",
        ],
    );
    assert!(e.contains(s(&model)), "{e}");
    // The same chain cut at another tip.
    refused(
        &run(&[
            "estimate",
            "--data",
            s(&log),
            "--model",
            s(&model),
            "--urdf",
            s(&urdf),
            "--tip",
            "l6",
            "--out",
            s(&dir.join("est4")),
        ]),
        &["robot mismatch", "tip link 'l6'"],
    );

    // A paper-mlp model stores its robot too.
    let mlp = dir.join("mlp.safetensors");
    ok(&run(&[
        "train",
        "--data",
        s(&csv),
        "--kind",
        "paper-mlp",
        "--epochs",
        "1",
        "--urdf",
        s(&urdf),
        "--tip",
        "l7",
        "--out",
        s(&mlp),
    ]));
    refused(
        &run(&[
            "estimate",
            "--data",
            s(&log),
            "--model",
            s(&mlp),
            "--urdf",
            s(&mico_urdf),
            "--base",
            "m1n6s200_link_base",
            "--tip",
            "m1n6s200_end_effector",
            "--out",
            s(&dir.join("est5")),
        ]),
        &["'seven' (7 joints", "'m1n6s200' (6 joints"],
    );

    // A network's file that stores no robot (as written before networks stored one): the
    // default arm does not fit it, and the error says to name the arm.
    let bytes = std::fs::read(&mlp).unwrap();
    let (_, header) = safetensors::SafeTensors::read_metadata(&bytes).unwrap();
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let mut meta = header.metadata().clone().unwrap();
    for key in [
        "robot",
        "urdf",
        "gravity",
        "base_link",
        "tip_link",
        "robot_name",
    ] {
        meta.remove(key);
    }
    let bare = dir.join("bare.safetensors");
    std::fs::write(
        &bare,
        safetensors::serialize(st.tensors(), Some(meta)).unwrap(),
    )
    .unwrap();
    refused(
        &run(&[
            "estimate",
            "--data",
            s(&log),
            "--model",
            s(&bare),
            "--out",
            s(&dir.join("e6")),
        ]),
        &[
            "stores no robot",
            "--urdf PATH --tip LINK",
            "the model has 7 joints",
        ],
    );
    ok(&run(&[
        "estimate",
        "--data",
        s(&log),
        "--model",
        s(&bare),
        "--urdf",
        s(&urdf),
        "--tip",
        "l7",
        "--out",
        s(&dir.join("e7")),
    ]));

    // Data of another joint count than the arm: refused before training.
    refused(
        &run(&[
            "train",
            "--data",
            s(&csv),
            "--kind",
            "model-based",
            "--out",
            s(&dir.join("x")),
        ]),
        &["has 7 joints", "the bundled Mico", "--urdf PATH --tip LINK"],
    );
    // --urdf without --tip lists the end links.
    refused(
        &run(&[
            "train",
            "--data",
            s(&csv),
            "--urdf",
            s(&urdf),
            "--out",
            s(&dir.join("y")),
        ]),
        &["needs --tip LINK", "l7"],
    );
    // An unknown tip link is named.
    refused(
        &run(&[
            "train",
            "--data",
            s(&csv),
            "--urdf",
            s(&urdf),
            "--tip",
            "hand",
            "--out",
            s(&dir.join("z")),
        ]),
        &["hand"],
    );
    // The simulation cannot collect on this arm.
    refused(
        &run(&[
            "collect",
            "--out",
            s(&dir.join("c.csv")),
            "--duration",
            "1",
            "--urdf",
            s(&urdf),
            "--tip",
            "l7",
        ]),
        &[
            "simulation models only the bundled Kinova Mico",
            "'seven' (7 joints",
        ],
    );
    assert!(!dir.join("c.csv").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A model file whose stored URDF is nested 100,000 deep: before, `estimate` used it on the
/// Mico without a word; now it is refused, with and without --urdf.
#[test]
fn a_model_with_a_hostile_stored_urdf_is_refused_by_estimate() {
    let dir = scratch("hostile");
    let robot = Robot::mico();
    let csv = dir.join("free.csv");
    write_csv(&csv, &robot, 30.0);
    let model = dir.join("m.safetensors");
    ok(&run(&[
        "train",
        "--data",
        s(&csv),
        "--kind",
        "model-based",
        "--out",
        s(&model),
    ]));
    let bytes = std::fs::read(&model).unwrap();
    let (_, header) = safetensors::SafeTensors::read_metadata(&bytes).unwrap();
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let mut meta = header.metadata().clone().unwrap();
    meta.insert("robot".into(), "urdf".into());
    meta.insert(
        "urdf".into(),
        format!(
            "<robot name='r'>{}{}</robot>",
            "<a>".repeat(100_000),
            "</a>".repeat(100_000)
        ),
    );
    let tensors: Vec<_> = st.tensors();
    let hostile = dir.join("hostile.safetensors");
    std::fs::write(
        &hostile,
        safetensors::serialize(tensors, Some(meta)).unwrap(),
    )
    .unwrap();
    let log = dir.join("session.mcap");
    write_recording(&log, &robot, 5.0);
    refused(
        &run(&[
            "estimate",
            "--data",
            s(&log),
            "--model",
            s(&hostile),
            "--out",
            s(&dir.join("a")),
        ]),
        &[
            "the robot stored in the model cannot be read",
            "max_depth",
            "no robot was given",
        ],
    );
    let mico_urdf = dir.join("mico.urdf");
    std::fs::write(&mico_urdf, tg_kinematics::mico::URDF).unwrap();
    refused(
        &run(&[
            "estimate",
            "--data",
            s(&log),
            "--model",
            s(&hostile),
            "--urdf",
            s(&mico_urdf),
            "--base",
            "m1n6s200_link_base",
            "--tip",
            "m1n6s200_end_effector",
            "--out",
            s(&dir.join("b")),
        ]),
        &["cannot be read", "not used with robot 'm1n6s200' (6 joints"],
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// FloBaRoID's KUKA LWR4+ URDFs train through the flags: the nominal one with a warning on
/// stderr naming the joint with two `<origin>`s (the first is used, as urdfdom does); the
/// identified one (negative joint friction, not read) without.
#[test]
fn the_kuka_urdfs_of_the_real_data_train_through_the_flags() {
    let dir = scratch("kuka");
    for (file, warns) in [
        ("kuka_lwr4.urdf", true),
        ("kuka_lwr4_identified.urdf", false),
    ] {
        let Some(urdf) =
            tg_test_support::real_data::real_data(&format!("kuka-lwr4-flobaroid/{file}"))
        else {
            return;
        };
        let d = tg_kinematics::Description::from_urdf_file(&urdf).unwrap();
        let robot = d.chain(d.root_link().unwrap(), "lwr_7_link").unwrap();
        let csv = dir.join(format!("{file}.csv"));
        write_csv(&csv, &robot, 30.0);
        let model = dir.join(format!("{file}.safetensors"));
        let o = run(&[
            "train",
            "--data",
            s(&csv),
            "--kind",
            "model-based",
            "--urdf",
            s(&urdf),
            "--tip",
            "lwr_7_link",
            "--out",
            s(&model),
        ]);
        ok(&o);
        let e = stderr(&o);
        assert_eq!(
            e.contains("warning:")
                && e.contains("joint 'box_lwr_base_joint' has more than one <origin>"),
            warns,
            "{file}: {e}"
        );
        let back = tg_calibration::AnyBiasModel::load(&model).unwrap();
        let (stored, _) = back.robot().unwrap();
        assert_eq!((stored.dof(), stored.tip_link()), (7, "lwr_7_link"));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
