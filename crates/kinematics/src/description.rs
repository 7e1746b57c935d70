//! The whole URDF tree, parsed and validated once: links, joints, inertials, collision shapes.
//!
//! [`Description`] is what a simulator needs (every link, the fingers too); [`Description::chain`]
//! extracts the serial [`Robot`](crate::Robot) that the kinematic and dynamic algorithms run on.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};

use crate::error::KinematicsError;
use crate::limits::{read_urdf_file, scan, without_spans, UrdfLimits};

/// Joint types, as in URDF.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis within limits.
    Revolute,
    /// Rotation about the axis without limits.
    Continuous,
    /// Translation along the axis within limits.
    Prismatic,
    /// No motion.
    Fixed,
}

impl JointKind {
    /// Whether the joint moves (has one degree of freedom).
    pub fn is_actuated(self) -> bool {
        !matches!(self, JointKind::Fixed)
    }
}

/// Position, velocity and effort limits of one joint (SI: rad or m, rad/s or m/s, N m or N).
///
/// Continuous joints have infinite position limits. A velocity or effort limit of 0 in the URDF
/// means "not given" and is stored as infinity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits {
    /// Lower position limit.
    pub lower: f64,
    /// Upper position limit.
    pub upper: f64,
    /// Maximum speed (absolute value).
    pub velocity: f64,
    /// Maximum effort (absolute value).
    pub effort: f64,
}

/// Mass properties of a link, in the link frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertial {
    /// Mass in kg.
    pub mass: f64,
    /// Centre of mass in the link frame, m.
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass, axes of the link frame, kg m^2.
    pub inertia: Matrix3<f64>,
}

impl Inertial {
    /// Tolerance on the principal moments of an inertia tensor, kg m^2: a moment down to
    /// `-(RELATIVE_TOLERANCE * largest + ABSOLUTE_TOLERANCE)` counts as round-off, and so does
    /// a triangle-inequality excess up to `RELATIVE_TOLERANCE * largest + ABSOLUTE_TOLERANCE`.
    pub const RELATIVE_TOLERANCE: f64 = 1e-9;
    /// The absolute part of the inertia tolerance, kg m^2 (a 1 g sphere of 1 mm radius has 4e-10).
    pub const ABSOLUTE_TOLERANCE: f64 = 1e-12;

    /// A massless inertial (frames such as the tool frame).
    pub fn zero() -> Self {
        Inertial {
            mass: 0.0,
            com: Vector3::zeros(),
            inertia: Matrix3::zeros(),
        }
    }

    /// This inertial seen from a frame in which the link frame sits at `pose`.
    pub fn transformed(&self, pose: &Isometry3<f64>) -> Self {
        let r = pose.rotation.to_rotation_matrix();
        Inertial {
            mass: self.mass,
            com: pose.transform_point(&Point3::from(self.com)).coords,
            inertia: r.matrix() * self.inertia * r.matrix().transpose(),
        }
    }

    /// The sum of two inertials given in the same frame (parallel-axis theorem).
    pub fn combined(&self, other: &Inertial) -> Inertial {
        let mass = self.mass + other.mass;
        // Massless parts still carry rotational inertia (URDFs give inertias with zero mass,
        // and Pinocchio keeps them); their centre of mass is then immaterial.
        let com = if mass > 0.0 {
            (self.com * self.mass + other.com * other.mass) / mass
        } else {
            Vector3::zeros()
        };
        let shift = |i: &Inertial| {
            let d = i.com - com;
            i.inertia + i.mass * (Matrix3::identity() * d.dot(&d) - d * d.transpose())
        };
        Inertial {
            mass,
            com,
            inertia: shift(self) + shift(other),
        }
    }
}

/// A primitive collision shape. Cylinders and capsules have their axis along local z.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// A box with the given full edge lengths.
    Box {
        /// Edge lengths along x, y, z (m).
        size: Vector3<f64>,
    },
    /// A cylinder along z, centred on the origin.
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Length (m).
        length: f64,
    },
    /// A capsule along z: a cylinder of `length` capped by two hemispheres.
    Capsule {
        /// Radius (m).
        radius: f64,
        /// Length of the cylindrical part (m).
        length: f64,
    },
    /// A sphere.
    Sphere {
        /// Radius (m).
        radius: f64,
    },
    /// A mesh file, kept for completeness; the simulation needs primitives.
    Mesh {
        /// The file name as written.
        filename: String,
    },
}

/// One collision shape of a link.
#[derive(Clone, Debug, PartialEq)]
pub struct Collision {
    /// Pose of the shape in the link frame.
    pub origin: Isometry3<f64>,
    /// The shape.
    pub shape: Shape,
}

/// A link of the tree.
#[derive(Clone, Debug, PartialEq)]
pub struct LinkDescription {
    /// Link name.
    pub name: String,
    /// Mass properties; `None` for massless frames.
    pub inertial: Option<Inertial>,
    /// Collision shapes.
    pub collisions: Vec<Collision>,
}

/// A joint of the tree.
#[derive(Clone, Debug, PartialEq)]
pub struct JointDescription {
    /// Joint name.
    pub name: String,
    /// Joint type.
    pub kind: JointKind,
    /// Index of the parent link in [`Description::links`].
    pub parent: usize,
    /// Index of the child link in [`Description::links`].
    pub child: usize,
    /// Pose of the joint frame (= child link frame at q = 0) in the parent link frame.
    pub origin: Isometry3<f64>,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    /// Limits.
    pub limits: JointLimits,
}

/// A validated URDF robot: every link and joint.
#[derive(Clone, Debug)]
pub struct Description {
    /// Robot name.
    pub name: String,
    /// Links, in file order.
    pub links: Vec<LinkDescription>,
    /// Joints, in file order.
    pub joints: Vec<JointDescription>,
    parent_joint: Vec<Option<usize>>,
    warnings: Vec<UrdfWarning>,
}

/// Something in a URDF that urdfdom and Pinocchio accept but that is physically doubtful. The
/// value is kept as written (so the dynamics agree with Pinocchio) and reported here; see
/// [`Description::warnings`].
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum UrdfWarning {
    /// A mass with an all-zero inertia tensor: a point mass.
    PointMass {
        /// The link.
        link: String,
        /// Its mass, kg.
        mass: f64,
    },
    /// An inertia tensor with zero mass: it still resists angular acceleration.
    InertiaWithoutMass {
        /// The link.
        link: String,
    },
    /// A slightly negative principal moment, within the round-off tolerance.
    InertiaRoundOff {
        /// The link.
        link: String,
        /// The smallest principal moment, kg m^2.
        smallest: f64,
    },
    /// A principal moment negative beyond round-off: no rigid body has this inertia.
    InertiaNotPositive {
        /// The link.
        link: String,
        /// The principal moments, ascending, kg m^2.
        moments: [f64; 3],
    },
    /// The largest principal moment exceeds the sum of the other two beyond the tolerance: no
    /// rigid body has this inertia.
    TriangleInequality {
        /// The link.
        link: String,
        /// The principal moments, ascending, kg m^2.
        moments: [f64; 3],
    },
    /// A joint with a second copy of a child element it has at most once (two `<origin>`s, as
    /// FloBaRoID's KUKA LWR4+ URDF has): the first is used and the others are ignored, as
    /// urdfdom (ROS, Pinocchio) does.
    DuplicateElement {
        /// The joint.
        joint: String,
        /// The element, such as `origin`.
        element: String,
    },
}

impl UrdfWarning {
    /// The link the warning is about (the joint, for [`UrdfWarning::DuplicateElement`]).
    pub fn link(&self) -> &str {
        match self {
            UrdfWarning::PointMass { link, .. }
            | UrdfWarning::InertiaWithoutMass { link }
            | UrdfWarning::InertiaRoundOff { link, .. }
            | UrdfWarning::InertiaNotPositive { link, .. }
            | UrdfWarning::TriangleInequality { link, .. } => link,
            UrdfWarning::DuplicateElement { joint, .. } => joint,
        }
    }
}

impl std::fmt::Display for UrdfWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            UrdfWarning::PointMass { link, mass } => write!(
                f,
                "link '{link}' is a point mass ({mass} kg with a zero inertia tensor)"
            ),
            UrdfWarning::InertiaWithoutMass { link } => {
                write!(f, "link '{link}' has an inertia tensor but zero mass")
            }
            UrdfWarning::InertiaRoundOff { link, smallest } => write!(
                f,
                "link '{link}' has a principal moment of inertia of {smallest:.3e} kg m^2 \
                 (negative within round-off, kept as written)"
            ),
            UrdfWarning::InertiaNotPositive {
                link,
                moments: [a, b, c],
            } => write!(
                f,
                "link '{link}' has principal moments {a:.3e}, {b:.3e}, {c:.3e} kg m^2, not all \
                 >= 0 (physically impossible, kept as written)"
            ),
            UrdfWarning::TriangleInequality {
                link,
                moments: [a, b, c],
            } => write!(
                f,
                "link '{link}' has principal moments {a:.3e}, {b:.3e}, {c:.3e} kg m^2 that \
                 violate the triangle inequality (physically impossible, kept as written)"
            ),
            UrdfWarning::DuplicateElement { joint, element } => write!(
                f,
                "joint '{joint}' has more than one <{element}> element: the first is used and \
                 the others are ignored, as urdfdom does (delete the extra ones to silence this)"
            ),
        }
    }
}

/// Converts a URDF pose (xyz, fixed-axis roll-pitch-yaw) into an isometry.
pub fn urdf_pose(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

impl Description {
    /// The bundled Mico m1n6s200.
    pub fn mico() -> Self {
        Self::from_urdf_str(crate::mico::URDF).expect("the bundled Mico URDF is valid")
    }

    /// The bundled Mico with the simulation's capsule collision shapes ([`crate::mico::SIM_URDF`]).
    pub fn mico_sim() -> Self {
        Self::from_urdf_str(crate::mico::SIM_URDF)
            .expect("the bundled simulation Mico URDF is valid")
    }

    /// Parses and validates a URDF file within the default [`UrdfLimits`].
    ///
    /// # Errors
    /// Every error of [`Description::from_urdf_file_with_limits`].
    pub fn from_urdf_file(path: impl AsRef<Path>) -> Result<Self, KinematicsError> {
        Self::from_urdf_file_with_limits(path, &UrdfLimits::default())
    }

    /// Parses and validates a URDF file within `limits`.
    ///
    /// # Errors
    /// [`KinematicsError::Io`] when the file cannot be read,
    /// [`KinematicsError::NotARegularFile`] for a directory or device, and every error of
    /// [`Description::from_urdf_str_with_limits`], with the file named.
    pub fn from_urdf_file_with_limits(
        path: impl AsRef<Path>,
        limits: &UrdfLimits,
    ) -> Result<Self, KinematicsError> {
        let path = path.as_ref();
        let text = read_urdf_file(path, limits)?;
        Self::from_urdf_str_with_limits(&text, limits).map_err(|e| match e {
            KinematicsError::MalformedUrdf { message, .. } => KinematicsError::MalformedUrdf {
                file: Some(path.to_path_buf()),
                message,
            },
            KinematicsError::UrdfLimitExceeded {
                limit, value, max, ..
            } => KinematicsError::UrdfLimitExceeded {
                file: Some(path.to_path_buf()),
                limit,
                value,
                max,
            },
            other => other,
        })
    }

    /// Parses and validates URDF text within the default [`UrdfLimits`].
    ///
    /// # Errors
    /// Every error of [`Description::from_urdf_str_with_limits`].
    pub fn from_urdf_str(text: &str) -> Result<Self, KinematicsError> {
        Self::from_urdf_str_with_limits(text, &UrdfLimits::default())
    }

    /// Parses and validates URDF text within `limits`.
    ///
    /// Accepts what urdfdom (and so Pinocchio) accepts: visual-only elements (`<visual>`,
    /// `<material>`, textures) are ignored unparsed, and doubtful inertials (point masses,
    /// round-off, impossible tensors) are kept as written and reported in
    /// [`Description::warnings`].
    ///
    /// # Errors
    /// [`KinematicsError::UrdfLimitExceeded`] before parsing; malformed XML, duplicate names, a
    /// link with two parents, a joint naming an unknown link, invalid axes or limits, negative
    /// or non-finite masses, non-finite numbers.
    pub fn from_urdf_str_with_limits(
        text: &str,
        limits: &UrdfLimits,
    ) -> Result<Self, KinematicsError> {
        let scanned = scan(text, limits)?;
        let text = without_spans(text, &scanned.visual_spans);
        let urdf =
            urdf_rs::read_from_string(&text).map_err(|e| KinematicsError::MalformedUrdf {
                file: None,
                message: e.to_string(),
            })?;
        let mut warnings = scanned.warnings;
        let mut index = HashMap::new();
        let mut links = Vec::with_capacity(urdf.links.len());
        for link in &urdf.links {
            if index.insert(link.name.clone(), links.len()).is_some() {
                return Err(KinematicsError::InvalidTree {
                    message: format!("link '{}' is defined twice", link.name),
                });
            }
            links.push(LinkDescription {
                name: link.name.clone(),
                inertial: parse_inertial(link, &mut warnings)?,
                collisions: link
                    .collision
                    .iter()
                    .map(|c| parse_collision(&link.name, c))
                    .collect::<Result<_, _>>()?,
            });
        }
        let available = || {
            urdf.links
                .iter()
                .map(|l| l.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        };
        let mut joints = Vec::with_capacity(urdf.joints.len());
        let mut parent_joint = vec![None; links.len()];
        let mut joint_names = HashMap::new();
        for j in &urdf.joints {
            if joint_names.insert(j.name.clone(), ()).is_some() {
                return Err(KinematicsError::InvalidTree {
                    message: format!("joint '{}' is defined twice", j.name),
                });
            }
            let find = |name: &str, role: &str| {
                index
                    .get(name)
                    .copied()
                    .ok_or_else(|| KinematicsError::InvalidTree {
                        message: format!(
                            "joint '{}' names unknown {role} link '{name}' (the robot has: {})",
                            j.name,
                            available()
                        ),
                    })
            };
            let parent = find(&j.parent.link, "parent")?;
            let child = find(&j.child.link, "child")?;
            if parent_joint[child].is_some() {
                return Err(KinematicsError::InvalidTree {
                    message: format!("link '{}' has two parent joints", j.child.link),
                });
            }
            parent_joint[child] = Some(joints.len());
            joints.push(parse_joint(j, parent, child)?);
        }
        check_acyclic(&links, &joints, &parent_joint)?;
        Ok(Description {
            name: urdf.name,
            links,
            joints,
            parent_joint,
            warnings,
        })
    }

    /// What the URDF has that urdfdom accepts but that is physically doubtful, one entry per
    /// link and problem (empty for the bundled Mico).
    pub fn warnings(&self) -> &[UrdfWarning] {
        &self.warnings
    }

    /// Index of a link by name.
    ///
    /// # Errors
    /// [`KinematicsError::UnknownLink`] naming the link and listing the robot's links.
    pub fn link_index(&self, name: &str) -> Result<usize, KinematicsError> {
        self.links
            .iter()
            .position(|l| l.name == name)
            .ok_or_else(|| KinematicsError::UnknownLink {
                link: name.to_string(),
                available: self
                    .links
                    .iter()
                    .map(|l| l.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }

    /// The root link: the one link that is no joint's child, the default base of a chain.
    ///
    /// ```
    /// use tg_kinematics::Description;
    /// assert_eq!(Description::mico().root_link().unwrap(), "root");
    /// ```
    ///
    /// # Errors
    /// [`KinematicsError::InvalidTree`] for a URDF without links or with several roots (a
    /// forest), naming them.
    pub fn root_link(&self) -> Result<&str, KinematicsError> {
        let roots: Vec<&str> = (0..self.links.len())
            .filter(|&l| self.parent_joint[l].is_none())
            .map(|l| self.links[l].name.as_str())
            .collect();
        match roots.as_slice() {
            [one] => Ok(one),
            [] => Err(KinematicsError::InvalidTree {
                message: "the URDF has no root link".into(),
            }),
            many => Err(KinematicsError::InvalidTree {
                message: format!(
                    "the URDF has {} root links ({}): name the chain's base link",
                    many.len(),
                    many.join(", ")
                ),
            }),
        }
    }

    /// The joint whose child is `link`, if any.
    pub fn parent_joint(&self, link: usize) -> Option<&JointDescription> {
        self.parent_joint[link].map(|j| &self.joints[j])
    }

    /// The joints from `base` down to `tip`, in order from the base.
    ///
    /// # Errors
    /// Unknown links, or [`KinematicsError::NotAChain`] when `tip` is not below `base`.
    pub fn path(&self, base: &str, tip: &str) -> Result<Vec<usize>, KinematicsError> {
        let base_index = self.link_index(base)?;
        let tip_index = self.link_index(tip)?;
        let mut path = Vec::new();
        let mut link = tip_index;
        while link != base_index {
            match self.parent_joint[link] {
                Some(j) => {
                    path.push(j);
                    link = self.joints[j].parent;
                }
                None => {
                    return Err(KinematicsError::NotAChain {
                        base: base.to_string(),
                        tip: tip.to_string(),
                    })
                }
            }
        }
        path.reverse();
        Ok(path)
    }

    /// Joints whose parent is `link`.
    pub fn child_joints(&self, link: usize) -> impl Iterator<Item = &JointDescription> {
        self.joints.iter().filter(move |j| j.parent == link)
    }
}

/// Refuses joints that form a cycle (each link then has one parent, but some never reach a root),
/// which would make every walk up the tree loop for ever. One pass per link with memoised roots.
fn check_acyclic(
    links: &[LinkDescription],
    joints: &[JointDescription],
    parent_joint: &[Option<usize>],
) -> Result<(), KinematicsError> {
    // 0 = not visited, 1 = on the current walk, 2 = reaches a root.
    let mut state = vec![0u8; links.len()];
    let mut walk = Vec::new();
    for start in 0..links.len() {
        let mut link = start;
        while state[link] == 0 {
            state[link] = 1;
            walk.push(link);
            match parent_joint[link] {
                Some(j) => link = joints[j].parent,
                None => break,
            }
        }
        if state[link] == 1 && parent_joint[link].is_some() {
            return Err(KinematicsError::InvalidTree {
                message: format!(
                    "the joints form a cycle through link '{}'",
                    links[link].name
                ),
            });
        }
        for l in walk.drain(..) {
            state[l] = 2;
        }
    }
    Ok(())
}

fn finite(what: impl FnOnce() -> String, values: &[f64]) -> Result<(), KinematicsError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(KinematicsError::NonFiniteModel { what: what() })
    }
}

fn parse_pose(
    what: impl Fn() -> String,
    pose: &urdf_rs::Pose,
) -> Result<Isometry3<f64>, KinematicsError> {
    finite(&what, &pose.xyz[..])?;
    finite(&what, &pose.rpy[..])?;
    Ok(urdf_pose(*pose.xyz, *pose.rpy))
}

fn parse_inertial(
    link: &urdf_rs::Link,
    warnings: &mut Vec<UrdfWarning>,
) -> Result<Option<Inertial>, KinematicsError> {
    let i = &link.inertial;
    let t = &i.inertia;
    let tensor = Matrix3::new(
        t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
    );
    let origin = parse_pose(
        || format!("the inertial origin of link '{}'", link.name),
        &i.origin,
    )?;
    finite(
        || format!("the inertia of link '{}'", link.name),
        tensor.as_slice(),
    )?;
    let mass = i.mass.value;
    let has_tensor = tensor.iter().any(|v| *v != 0.0);
    if mass == 0.0 && !has_tensor {
        return Ok(None);
    }
    if !(mass.is_finite() && mass >= 0.0) {
        return Err(KinematicsError::InvalidMass {
            link: link.name.clone(),
            mass,
        });
    }
    if let Some(w) = inertia_warning(&link.name, mass, &tensor) {
        warnings.push(w);
    }
    let local = Inertial {
        mass,
        com: Vector3::zeros(),
        inertia: tensor,
    };
    Ok(Some(local.transformed(&origin)))
}

/// The one warning an inertial deserves, if any (see [`Inertial::RELATIVE_TOLERANCE`]).
fn inertia_warning(link: &str, mass: f64, tensor: &Matrix3<f64>) -> Option<UrdfWarning> {
    let link = link.to_string();
    let has_tensor = tensor.iter().any(|v| *v != 0.0);
    if !has_tensor {
        return Some(UrdfWarning::PointMass { link, mass });
    }
    if mass == 0.0 {
        return Some(UrdfWarning::InertiaWithoutMass { link });
    }
    let eig = tensor.symmetric_eigenvalues();
    let mut moments = [eig[0], eig[1], eig[2]];
    moments.sort_by(f64::total_cmp);
    let [a, b, c] = moments;
    let largest = a.abs().max(c.abs());
    let tol = Inertial::RELATIVE_TOLERANCE * largest + Inertial::ABSOLUTE_TOLERANCE;
    if a < -tol {
        Some(UrdfWarning::InertiaNotPositive { link, moments })
    } else if a < 0.0 {
        Some(UrdfWarning::InertiaRoundOff { link, smallest: a })
    } else if a + b + tol < c {
        Some(UrdfWarning::TriangleInequality { link, moments })
    } else {
        None
    }
}

fn parse_collision(link: &str, c: &urdf_rs::Collision) -> Result<Collision, KinematicsError> {
    let what = || format!("a collision shape of link '{link}'");
    let origin = parse_pose(what, &c.origin)?;
    let positive = |v: f64| v.is_finite() && v > 0.0;
    let shape = match &c.geometry {
        urdf_rs::Geometry::Box { size } => Shape::Box {
            size: Vector3::new(size[0], size[1], size[2]),
        },
        urdf_rs::Geometry::Cylinder { radius, length } => Shape::Cylinder {
            radius: *radius,
            length: *length,
        },
        urdf_rs::Geometry::Capsule { radius, length } => Shape::Capsule {
            radius: *radius,
            length: *length,
        },
        urdf_rs::Geometry::Sphere { radius } => Shape::Sphere { radius: *radius },
        urdf_rs::Geometry::Mesh { filename, .. } => Shape::Mesh {
            filename: filename.clone(),
        },
    };
    let dims: Vec<f64> = match &shape {
        Shape::Box { size } => size.iter().copied().collect(),
        Shape::Cylinder { radius, length } | Shape::Capsule { radius, length } => {
            vec![*radius, *length]
        }
        Shape::Sphere { radius } => vec![*radius],
        Shape::Mesh { .. } => vec![],
    };
    if !dims.iter().all(|v| positive(*v)) {
        return Err(KinematicsError::NonFiniteModel {
            what: format!("{} (sizes must be finite and > 0, got {dims:?})", what()),
        });
    }
    Ok(Collision { origin, shape })
}

fn parse_joint(
    j: &urdf_rs::Joint,
    parent: usize,
    child: usize,
) -> Result<JointDescription, KinematicsError> {
    use urdf_rs::JointType as T;
    let kind = match j.joint_type {
        T::Revolute => JointKind::Revolute,
        T::Continuous => JointKind::Continuous,
        T::Prismatic => JointKind::Prismatic,
        T::Fixed => JointKind::Fixed,
        ref other => {
            return Err(KinematicsError::UnsupportedJoint {
                joint: j.name.clone(),
                kind: format!("{other:?}").to_lowercase(),
            })
        }
    };
    let origin = parse_pose(|| format!("the origin of joint '{}'", j.name), &j.origin)?;
    let raw = *j.axis.xyz;
    let axis = Vector3::from(raw);
    let norm = axis.norm();
    if kind.is_actuated() && !(norm.is_finite() && norm > 1e-12) {
        return Err(KinematicsError::InvalidAxis {
            joint: j.name.clone(),
            axis: raw,
        });
    }
    let axis = if norm > 1e-12 {
        axis / norm
    } else {
        Vector3::z()
    };
    let l = &j.limit;
    let unlimited = |v: f64| if v > 0.0 { v } else { f64::INFINITY };
    let (lower, upper) = match kind {
        JointKind::Continuous | JointKind::Fixed => (f64::NEG_INFINITY, f64::INFINITY),
        _ => (l.lower, l.upper),
    };
    if lower.is_nan() || upper.is_nan() || lower > upper {
        return Err(KinematicsError::InvalidLimits {
            joint: j.name.clone(),
            message: format!("lower {lower} > upper {upper}"),
        });
    }
    if l.velocity < 0.0 || l.effort < 0.0 || l.velocity.is_nan() || l.effort.is_nan() {
        return Err(KinematicsError::InvalidLimits {
            joint: j.name.clone(),
            message: format!(
                "velocity {} and effort {} must be >= 0",
                l.velocity, l.effort
            ),
        });
    }
    Ok(JointDescription {
        name: j.name.clone(),
        kind,
        parent,
        child,
        origin,
        axis,
        limits: JointLimits {
            lower,
            upper,
            velocity: unlimited(l.velocity),
            effort: unlimited(l.effort),
        },
    })
}
