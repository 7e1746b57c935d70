//! The URDFs of the real arms under `../shared/data/real/` (or `$TG_REAL_DATA`): FloBaRoID's
//! KUKA LWR4+ files, nominal and identified. Missing files fail under `CI=true` and are a loud
//! skip otherwise.

use tg_kinematics::{Description, Robot, UrdfWarning};
use tg_test_support::real_data::real_data;

const TIP: &str = "lwr_7_link";
const JOINTS: [&str; 7] = [
    "lwr_0_joint",
    "lwr_1_joint",
    "lwr_2_joint",
    "lwr_3_joint",
    "lwr_4_joint",
    "lwr_5_joint",
    "lwr_6_joint",
];

fn chain(d: &Description) -> Robot {
    let root = d.root_link().unwrap().to_string();
    let robot = d.chain(&root, TIP).unwrap();
    let names: Vec<&str> = robot.joints().iter().map(|j| j.name.as_str()).collect();
    assert_eq!(names, JOINTS);
    robot
}

/// The nominal URDF's `box_lwr_base_joint` has two `<origin>` elements. urdfdom takes the
/// first, and so does this loader, with a warning naming the joint; the chain from the root
/// then starts 1 m up and 0.25 m back, where the first origin puts it.
#[test]
fn the_nominal_kuka_urdf_loads_with_the_first_of_two_origins_and_a_warning() {
    let Some(path) = real_data("kuka-lwr4-flobaroid/kuka_lwr4.urdf") else {
        return;
    };
    let d = Description::from_urdf_file(&path).unwrap();
    let duplicates: Vec<&UrdfWarning> = d
        .warnings()
        .iter()
        .filter(|w| matches!(w, UrdfWarning::DuplicateElement { .. }))
        .collect();
    assert_eq!(
        duplicates,
        [&UrdfWarning::DuplicateElement {
            joint: "box_lwr_base_joint".into(),
            element: "origin".into()
        }]
    );
    let text = duplicates[0].to_string();
    assert!(
        text.contains("box_lwr_base_joint") && text.contains("first is used"),
        "{text}"
    );
    let robot = chain(&d);
    let mut ws = robot.workspace();
    let frames = robot.joint_frames(&[0.0; 7], &mut ws).unwrap();
    let first = frames.joint(0).translation.vector;
    assert!((first.x + 0.25).abs() < 1e-12, "{first}");
    assert!(first.z > 1.0, "{first}");
    // The moving mass is the LWR's, about 14 kg in this file.
    assert!(robot.moving_mass() > 10.0 && robot.moving_mass() < 20.0);
}

/// The identified URDF's `<dynamics damping friction>` values, some negative, are not read:
/// the rigid-body dynamics take the inertials only (the calibration fits friction itself), so
/// the file loads as it is, as the data's README uses it.
#[test]
fn the_identified_kuka_urdf_loads_despite_negative_joint_friction() {
    let Some(path) = real_data("kuka-lwr4-flobaroid/kuka_lwr4_identified.urdf") else {
        return;
    };
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("friction=\"-"), "the file changed");
    let d = Description::from_urdf_file(&path).unwrap();
    let robot = chain(&d);
    let mut ws = robot.workspace();
    let mut g = [0.0; 7];
    robot
        .gravity_torques(&[0.1, 0.5, 0.0, -0.8, 0.0, 0.4, 0.0], &mut ws, &mut g)
        .unwrap();
    assert!(g.iter().all(|v| v.is_finite()) && g[1].abs() > 1.0, "{g:?}");
    assert!(!d
        .warnings()
        .iter()
        .any(|w| matches!(w, UrdfWarning::DuplicateElement { .. })));
}
