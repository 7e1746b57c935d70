//! The immutable serial-chain model and its per-caller [`Workspace`].

use std::sync::Arc;

use nalgebra::{Isometry3, Matrix3, Matrix6xX, Rotation3, Unit, UnitQuaternion, Vector3};

use crate::description::{Description, Inertial, JointKind, JointLimits};
use crate::error::KinematicsError;

/// Standard gravity used by default, m/s^2 (Pinocchio, MuJoCo and Drake use the same value).
pub const STANDARD_GRAVITY: f64 = 9.81;

/// One actuated joint of the chain, as the user sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct ChainJoint {
    /// URDF joint name.
    pub name: String,
    /// Revolute, continuous or prismatic.
    pub kind: JointKind,
    /// Limits from the URDF.
    pub limits: JointLimits,
    /// Name of the link this joint moves.
    pub child_link: String,
}

/// A rigid placement stored as a rotation matrix and a translation: the kernels multiply
/// matrices, which is cheaper than composing quaternions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Placement {
    pub(crate) rot: Matrix3<f64>,
    pub(crate) pos: Vector3<f64>,
}

impl Placement {
    fn from_isometry(iso: &Isometry3<f64>) -> Self {
        Placement {
            rot: *iso.rotation.to_rotation_matrix().matrix(),
            pos: iso.translation.vector,
        }
    }
}

/// A constant rotation in the form that is cheapest to multiply by. URDF placements are often
/// quarter or half turns (four of the Mico's six are), and right-multiplying by a signed
/// permutation only moves and negates columns.
#[derive(Clone, Copy, Debug)]
pub(crate) enum FixedRotation {
    /// Column j of the product is `sign[j]` times column `source[j]` of the left factor.
    SignedPermutation {
        source: [usize; 3],
        sign: [f64; 3],
    },
    General(Matrix3<f64>),
}

impl FixedRotation {
    fn new(m: &Matrix3<f64>) -> Self {
        let mut source = [0; 3];
        let mut sign = [0.0; 3];
        for j in 0..3 {
            let col = m.column(j);
            match (0..3).find(|&i| (col[i].abs() - 1.0).abs() < 1e-12) {
                Some(i) if (0..3).all(|r| r == i || col[r].abs() < 1e-12) => {
                    source[j] = i;
                    sign[j] = col[i].signum();
                }
                _ => return FixedRotation::General(*m),
            }
        }
        FixedRotation::SignedPermutation { source, sign }
    }

    /// `left * self`.
    #[inline(always)]
    pub(crate) fn right_multiply(&self, left: &Matrix3<f64>) -> Matrix3<f64> {
        match self {
            FixedRotation::SignedPermutation { source, sign } => Matrix3::from_columns(&[
                left.column(source[0]) * sign[0],
                left.column(source[1]) * sign[1],
                left.column(source[2]) * sign[2],
            ]),
            FixedRotation::General(m) => left * m,
        }
    }
}

/// The hot data of one joint: what the kernels walk, kept apart from names and limits.
#[derive(Clone, Copy, Debug)]
pub(crate) struct JointKernel {
    /// Placement of this joint's frame (axis = local z) in the previous joint's moving frame.
    pub(crate) origin_pos: Vector3<f64>,
    pub(crate) origin_rot: FixedRotation,
    pub(crate) prismatic: bool,
    /// Body rigidly attached to this joint's moving frame, in that frame.
    pub(crate) mass: f64,
    pub(crate) com: Vector3<f64>,
    pub(crate) inertia: Matrix3<f64>,
}

#[derive(Debug)]
pub(crate) struct Model {
    pub(crate) name: String,
    pub(crate) base_link: String,
    pub(crate) tip_link: String,
    pub(crate) joints: Vec<ChainJoint>,
    pub(crate) kernels: Vec<JointKernel>,
    /// Tip frame in the last joint's moving frame.
    pub(crate) tip: Placement,
    /// Gravity in the base frame, m/s^2.
    pub(crate) gravity: Vector3<f64>,
}

/// An immutable kinematic and dynamic model of a serial chain from a base link to a tip (hand)
/// link. Cheap to clone (shared behind an `Arc`); all mutable state lives in a [`Workspace`].
///
/// Frames: "base" is the base link's frame, "hand" the tip link's frame. Wrenches and twists are
/// `[linear; angular]` = `[f; tau]` or `[v; omega]`; Jacobians are 6 x n with linear rows first,
/// taken at the origin of the tip frame. See `docs/FRAMES.md`.
///
/// ```
/// use tg_kinematics::{Robot, Frame};
/// let robot = Robot::mico();
/// let mut ws = robot.workspace();
/// let q = [4.8, 2.9, 1.0, 4.2, 1.4, 1.3];
/// let hand = robot.forward(&q, &mut ws).unwrap();
/// assert!(hand.translation.vector.norm() < 1.0);
/// let j = robot.jacobian(&q, Frame::Hand, &mut ws).unwrap();
/// assert_eq!(j.shape(), (6, 6));
/// ```
#[derive(Clone, Debug)]
pub struct Robot {
    pub(crate) model: Arc<Model>,
}

/// Per-caller scratch memory for the algorithms, made by [`Robot::workspace`]. After creation no
/// algorithm allocates. One workspace per thread; results of the last call stay readable in it.
#[derive(Clone, Debug)]
pub struct Workspace {
    pub(crate) n: usize,
    /// Rotation of each joint's moving frame in the base frame.
    pub(crate) rot: Vec<Matrix3<f64>>,
    /// Origin of each joint's frame in the base frame.
    pub(crate) pos: Vec<Vector3<f64>>,
    pub(crate) tip: Placement,
    pub(crate) jacobian: Matrix6xX<f64>,
    /// (J J^T + lambda^2 I)^-1 J, the map from joint torques to the base-frame wrench.
    pub(crate) wrench_map: Matrix6xX<f64>,
    pub(crate) vec_b: Vec<Vector3<f64>>,
    pub(crate) vec_c: Vec<Vector3<f64>>,
    pub(crate) vec_d: Vec<Vector3<f64>>,
}

impl Robot {
    /// The bundled Kinova Mico m1n6s200, from `m1n6s200_link_base` to the hand frame
    /// `m1n6s200_end_effector`.
    pub fn mico() -> Self {
        Description::mico()
            .chain(crate::MICO_BASE_LINK, crate::MICO_HAND_LINK)
            .expect("the bundled Mico URDF forms a chain")
    }

    /// Loads a URDF file and extracts the chain between two links.
    ///
    /// # Errors
    /// Every error of [`Description::from_urdf_file`] and [`Description::chain`].
    pub fn from_urdf_file(
        path: impl AsRef<std::path::Path>,
        base_link: &str,
        tip_link: &str,
    ) -> Result<Self, KinematicsError> {
        Description::from_urdf_file(path)?.chain(base_link, tip_link)
    }

    /// Parses URDF text and extracts the chain between two links.
    ///
    /// # Errors
    /// Every error of [`Description::from_urdf_str`] and [`Description::chain`].
    pub fn from_urdf_str(
        text: &str,
        base_link: &str,
        tip_link: &str,
    ) -> Result<Self, KinematicsError> {
        Description::from_urdf_str(text)?.chain(base_link, tip_link)
    }

    /// A copy of this robot with another gravity vector (base frame, m/s^2). The default is
    /// `(0, 0, -9.81)`: the base frame's z axis points up.
    pub fn with_gravity(&self, gravity: Vector3<f64>) -> Self {
        let model = Model {
            name: self.model.name.clone(),
            base_link: self.model.base_link.clone(),
            tip_link: self.model.tip_link.clone(),
            joints: self.model.joints.clone(),
            kernels: self.model.kernels.clone(),
            tip: self.model.tip,
            gravity,
        };
        Robot {
            model: Arc::new(model),
        }
    }

    /// Number of actuated joints (degrees of freedom).
    pub fn dof(&self) -> usize {
        self.model.joints.len()
    }

    /// Robot name from the URDF.
    pub fn name(&self) -> &str {
        &self.model.name
    }

    /// The actuated joints, from the base.
    pub fn joints(&self) -> &[ChainJoint] {
        &self.model.joints
    }

    /// Base link name.
    pub fn base_link(&self) -> &str {
        &self.model.base_link
    }

    /// Tip (hand) link name.
    pub fn tip_link(&self) -> &str {
        &self.model.tip_link
    }

    /// Gravity in the base frame, m/s^2.
    pub fn gravity(&self) -> Vector3<f64> {
        self.model.gravity
    }

    /// Total mass moved by the joints (kg), fixed descendants included.
    pub fn moving_mass(&self) -> f64 {
        self.model.kernels.iter().map(|k| k.mass).sum()
    }

    /// Mass properties of the body moved by joint `i`, in that joint's frame (axis = z), for
    /// diagnostics and for simulators that need the same lumping.
    pub fn body_inertial(&self, i: usize) -> Option<Inertial> {
        self.model.kernels.get(i).map(|k| Inertial {
            mass: k.mass,
            com: k.com,
            inertia: k.inertia,
        })
    }

    /// Scratch memory for this robot's algorithms.
    pub fn workspace(&self) -> Workspace {
        let n = self.dof();
        Workspace {
            n,
            rot: vec![Matrix3::identity(); n],
            pos: vec![Vector3::zeros(); n],
            tip: Placement {
                rot: Matrix3::identity(),
                pos: Vector3::zeros(),
            },
            jacobian: Matrix6xX::zeros(n),
            wrench_map: Matrix6xX::zeros(n),
            vec_b: vec![Vector3::zeros(); n],
            vec_c: vec![Vector3::zeros(); n],
            vec_d: vec![Vector3::zeros(); n],
        }
    }

    pub(crate) fn check_workspace(&self, ws: &Workspace) -> Result<(), KinematicsError> {
        if ws.n != self.dof() {
            return Err(KinematicsError::DimensionMismatch {
                argument: "workspace",
                expected: self.dof(),
                actual: ws.n,
            });
        }
        Ok(())
    }

    /// Clamps a joint position vector into the joint limits (continuous joints untouched).
    pub fn clamp_to_limits(&self, q: &mut [f64]) {
        for (qi, j) in q.iter_mut().zip(&self.model.joints) {
            *qi = qi.clamp(j.limits.lower, j.limits.upper);
        }
    }
}

impl Workspace {
    /// Number of joints this workspace was made for.
    pub fn dof(&self) -> usize {
        self.n
    }

    /// Pose of the tip (hand) frame in the base frame from the last kinematic call.
    pub fn tip_pose(&self) -> Isometry3<f64> {
        to_isometry(&self.tip)
    }

    /// Pose in the base frame of joint `i`'s moving frame (its axis is the local z axis) from the
    /// last kinematic call.
    pub fn joint_frame(&self, i: usize) -> Isometry3<f64> {
        to_isometry(&Placement {
            rot: self.rot[i],
            pos: self.pos[i],
        })
    }

    /// The Jacobian from the last [`Robot::jacobian`] or wrench/twist call.
    pub fn jacobian(&self) -> &Matrix6xX<f64> {
        &self.jacobian
    }

    /// The damped map M = (J J^T + lambda^2 I)^-1 J from joint torques to the base-frame wrench,
    /// from the last [`Robot::wrench_from_torques_with_uncertainty`] call: F_base = M tau. Used to propagate
    /// torque uncertainty into wrench uncertainty.
    pub fn wrench_map(&self) -> &Matrix6xX<f64> {
        &self.wrench_map
    }
}

fn to_isometry(p: &Placement) -> Isometry3<f64> {
    let rot = Rotation3::from_matrix_unchecked(p.rot);
    Isometry3::from_parts(p.pos.into(), UnitQuaternion::from_rotation_matrix(&rot))
}

/// A rotation that maps the z axis onto `axis`, so that every joint turns about its local z.
fn align_z_to(axis: &Vector3<f64>) -> Matrix3<f64> {
    let r = UnitQuaternion::rotation_between(&Vector3::z(), axis).unwrap_or_else(|| {
        // axis = -z: any half turn about a perpendicular axis.
        UnitQuaternion::from_axis_angle(&Unit::new_normalize(Vector3::x()), std::f64::consts::PI)
    });
    *r.to_rotation_matrix().matrix()
}

impl Description {
    /// Extracts the serial chain from `base_link` to `tip_link`.
    ///
    /// Fixed joints are folded into the neighbouring placements. Links that hang off the chain
    /// (for example the Mico's fingers) are lumped, at their zero position, into the chain body
    /// they hang from, so gravity and inverse dynamics include their mass.
    ///
    /// # Errors
    /// Unknown links, [`KinematicsError::NotAChain`], [`KinematicsError::UnsupportedJoint`] is
    /// caught at parse time.
    pub fn chain(&self, base_link: &str, tip_link: &str) -> Result<Robot, KinematicsError> {
        let path = self.path(base_link, tip_link)?;
        let on_path: Vec<bool> = {
            let mut v = vec![false; self.joints.len()];
            for &j in &path {
                v[j] = true;
            }
            v
        };
        // Off-chain joints by parent link, built once: the lumping below stays linear in size.
        let mut off_chain: Vec<Vec<usize>> = vec![Vec::new(); self.links.len()];
        for (ji, j) in self.joints.iter().enumerate() {
            if !on_path[ji] {
                off_chain[j.parent].push(ji);
            }
        }
        let mut joints = Vec::new();
        let mut kernels: Vec<JointKernel> = Vec::new();
        // Placement of the current link frame in the previous moving joint frame (or the base).
        let mut acc = Isometry3::identity();
        // Which moving frame the current link is attached to, and the link frame in it.
        for &ji in &path {
            let j = &self.joints[ji];
            acc *= j.origin;
            if j.kind.is_actuated() {
                let align = align_z_to(&j.axis);
                let frame = acc
                    * Isometry3::from_parts(
                        Vector3::zeros().into(),
                        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
                            align,
                        )),
                    );
                let origin = Placement::from_isometry(&frame);
                kernels.push(JointKernel {
                    origin_pos: origin.pos,
                    origin_rot: FixedRotation::new(&origin.rot),
                    prismatic: j.kind == JointKind::Prismatic,
                    mass: 0.0,
                    com: Vector3::zeros(),
                    inertia: Matrix3::zeros(),
                });
                joints.push(ChainJoint {
                    name: j.name.clone(),
                    kind: j.kind,
                    limits: j.limits,
                    child_link: self.links[j.child].name.clone(),
                });
                // The child link frame expressed in the new (axis-aligned) moving frame.
                acc = Isometry3::from_parts(
                    Vector3::zeros().into(),
                    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
                        align.transpose(),
                    )),
                );
            }
            // Lump this link and the off-chain subtrees hanging from it into the current body.
            if let Some(body) = kernels.last_mut() {
                let lumped = self.subtree_inertial(j.child, &off_chain);
                let mut inertial = Inertial {
                    mass: body.mass,
                    com: body.com,
                    inertia: body.inertia,
                };
                inertial = inertial.combined(&lumped.transformed(&acc));
                body.mass = inertial.mass;
                body.com = inertial.com;
                body.inertia = inertial.inertia;
            }
        }
        let tip = Placement::from_isometry(&acc);
        Ok(Robot {
            model: Arc::new(Model {
                name: self.name.clone(),
                base_link: base_link.to_string(),
                tip_link: tip_link.to_string(),
                joints,
                kernels,
                tip,
                gravity: Vector3::new(0.0, 0.0, -STANDARD_GRAVITY),
            }),
        })
    }

    /// Mass of `link` plus every descendant not reached through a chain joint, in `link`'s frame.
    ///
    /// Iterative (an explicit post-order stack), so a hostile tree of a million links in a row
    /// cannot overflow the call stack.
    fn subtree_inertial(&self, link: usize, children: &[Vec<usize>]) -> Inertial {
        // Each entry: (link, the joint that reached it). Sums flow child -> parent in `total`.
        let mut total: std::collections::HashMap<usize, Inertial> = Default::default();
        let mut stack = vec![(link, None::<usize>, false)];
        while let Some((l, via, expanded)) = stack.pop() {
            if !expanded {
                stack.push((l, via, true));
                for &ji in &children[l] {
                    stack.push((self.joints[ji].child, Some(ji), false));
                }
                continue;
            }
            let mut sum = self.links[l].inertial.unwrap_or_else(Inertial::zero);
            for &ji in &children[l] {
                let child = self.joints[ji].child;
                if let Some(sub) = total.remove(&child) {
                    sum = sum.combined(&sub.transformed(&self.joints[ji].origin));
                }
            }
            total.insert(l, sum);
        }
        total.remove(&link).unwrap_or_else(Inertial::zero)
    }
}
