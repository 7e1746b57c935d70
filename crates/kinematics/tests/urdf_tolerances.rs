//! What urdfdom (and so Pinocchio) accepts loads here too: one test per tolerance case, each on
//! a two-link robot whose second link carries the inertial under test.

use tg_kinematics::{Description, KinematicsError, Robot, UrdfWarning};

/// A base and one revolute link with the given `<inertial>` body and extra link content.
fn robot(inertial: &str, extra: &str) -> String {
    format!(
        r#"<robot name="t">
  <link name="base"/>
  <link name="arm">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      {inertial}
    </inertial>
    {extra}
  </link>
  <joint name="j" type="revolute">
    <parent link="base"/><child link="arm"/>
    <origin xyz="0 0 0.5" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/>
  </joint>
</robot>"#
    )
}

fn inertia(ixx: &str, iyy: &str, izz: &str) -> String {
    format!(r#"<inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/>"#)
}

fn load(mass: &str, tensor: &str) -> Result<Description, KinematicsError> {
    Description::from_urdf_str(&robot(&format!(r#"<mass value="{mass}"/>{tensor}"#), ""))
}

/// The gravity torque at q = 0 of the single joint: m g x_com, which every accepted case must
/// reproduce (the value is kept as written).
fn gravity(d: &Description) -> f64 {
    let r: Robot = d.chain("base", "arm").unwrap();
    let mut ws = r.workspace();
    let mut g = [0.0];
    r.gravity_torques(&[0.0], &mut ws, &mut g).unwrap();
    g[0]
}

#[test]
fn a_point_mass_loads_with_a_warning_and_keeps_its_mass() {
    let d = load("2.0", &inertia("0", "0", "0")).unwrap();
    assert!(
        matches!(d.warnings(), [UrdfWarning::PointMass { link, mass }] if link == "arm" && *mass == 2.0),
        "{:?}",
        d.warnings()
    );
    assert!(d.warnings()[0].to_string().contains("'arm'"));
    // The torque that holds a mass 0.1 m out against gravity: m g x.
    assert!(
        (gravity(&d).abs() - 2.0 * 9.81 * 0.1).abs() < 1e-12,
        "{}",
        gravity(&d)
    );
}

#[test]
fn round_off_negative_moments_load_with_a_warning() {
    let d = load("1.0", &inertia("1e-3", "1e-3", "-2.2e-22")).unwrap();
    assert!(
        matches!(d.warnings(), [UrdfWarning::InertiaRoundOff { link, smallest }] if link == "arm" && *smallest == -2.2e-22),
        "{:?}",
        d.warnings()
    );
    // The tensor is kept as written.
    assert_eq!(d.links[1].inertial.unwrap().inertia[(2, 2)], -2.2e-22);
}

#[test]
fn negative_moments_beyond_round_off_load_with_another_warning() {
    let d = load("1.0", &inertia("1e-3", "1e-3", "-1e-4")).unwrap();
    assert!(
        matches!(d.warnings(), [UrdfWarning::InertiaNotPositive { link, moments }] if link == "arm" && moments[0] == -1e-4),
        "{:?}",
        d.warnings()
    );
}

#[test]
fn the_triangle_inequality_is_checked_within_a_tolerance() {
    // Izz = Ixx + Iyy (a flat plate) exactly, and over it by round-off: no warning.
    for izz in ["2e-3", "2.000000000001e-3"] {
        let d = load("1.0", &inertia("1e-3", "1e-3", izz)).unwrap();
        assert!(d.warnings().is_empty(), "{izz}: {:?}", d.warnings());
    }
    // Beyond the tolerance: loads (as in urdfdom) with a warning naming the link.
    let d = load("1.0", &inertia("1e-3", "1e-3", "2.1e-3")).unwrap();
    assert!(
        matches!(d.warnings(), [UrdfWarning::TriangleInequality { link, .. }] if link == "arm"),
        "{:?}",
        d.warnings()
    );
    assert!(d.warnings()[0].to_string().contains("triangle"));
}

#[test]
fn zero_mass_with_an_inertia_loads_with_a_warning_and_keeps_the_inertia() {
    let d = load("0", &inertia("1e-3", "2e-3", "3e-3")).unwrap();
    assert!(
        matches!(d.warnings(), [UrdfWarning::InertiaWithoutMass { link }] if link == "arm"),
        "{:?}",
        d.warnings()
    );
    // The rotational inertia still acts: tau = I_yy qdd about the joint axis y.
    let r = d.chain("base", "arm").unwrap();
    let mut ws = r.workspace();
    let mut tau = [0.0];
    r.inverse_dynamics(&[0.0], &[0.0], &[1.0], &mut ws, &mut tau)
        .unwrap();
    assert!((tau[0] - 2e-3).abs() < 1e-15, "{}", tau[0]);
}

#[test]
fn a_texture_without_a_filename_and_other_visual_only_elements_are_ignored() {
    let visual = r#"<visual>
      <geometry><mesh filename="package://nowhere.dae"/></geometry>
      <material name="skin"><texture/><color rgba="1 0 0 1"/></material>
    </visual>"#;
    let text = robot(
        &format!(r#"<mass value="1"/>{}"#, inertia("1e-3", "1e-3", "1e-3")),
        visual,
    )
    .replace(
        "<link name=\"base\"/>",
        "<material name=\"top\"><texture/></material><link name=\"base\"/>",
    );
    let d = Description::from_urdf_str(&text).unwrap();
    assert!(d.warnings().is_empty());
    assert_eq!(d.links.len(), 2);
    // Without the stripping, urdf-rs refuses the texture: the case is real.
    assert!(urdf_rs_refuses(&text));
}

fn urdf_rs_refuses(text: &str) -> bool {
    urdf_rs::read_from_string(text).is_err()
}

#[test]
fn negative_and_non_finite_masses_are_still_errors() {
    for mass in ["-1", "nan", "inf", "-inf"] {
        let err = load(mass, &inertia("1e-3", "1e-3", "1e-3")).unwrap_err();
        assert!(
            matches!(&err, KinematicsError::InvalidMass { link, .. } if link == "arm"),
            "{mass}: {err}"
        );
    }
    let err = load("1", &inertia("nan", "1e-3", "1e-3")).unwrap_err();
    assert!(
        matches!(err, KinematicsError::NonFiniteModel { .. }),
        "{err}"
    );
}
