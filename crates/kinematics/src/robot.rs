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
    /// [`Model::structural_fingerprint`] of the fields above, computed once when the model is
    /// built; what a [`Workspace`] is stamped with.
    pub(crate) fingerprint: u64,
}

impl Model {
    /// Seals a model: computes its fingerprint and shares it behind an `Arc`.
    fn into_robot(mut self) -> Robot {
        self.fingerprint = self.structural_fingerprint();
        Robot {
            model: Arc::new(self),
        }
    }

    /// A 64-bit FNV-1a hash of everything the algorithms read (and the names the user sees):
    /// names, joint kinds and limits, every kernel number bit for bit, the tip placement and
    /// gravity. Deterministic (no per-process seed), so equal models built anywhere, in any
    /// process, get the same value.
    fn structural_fingerprint(&self) -> u64 {
        let mut h = Fnv1a::new();
        h.str(&self.name);
        h.str(&self.base_link);
        h.str(&self.tip_link);
        h.u64(self.joints.len() as u64);
        for j in &self.joints {
            h.str(&j.name);
            h.u64(match j.kind {
                JointKind::Revolute => 0,
                JointKind::Continuous => 1,
                JointKind::Prismatic => 2,
                JointKind::Fixed => 3,
            });
            let l = &j.limits;
            h.f64s(&[l.lower, l.upper, l.velocity, l.effort]);
            h.str(&j.child_link);
        }
        for k in &self.kernels {
            h.f64s(k.origin_pos.as_slice());
            match &k.origin_rot {
                FixedRotation::SignedPermutation { source, sign } => {
                    h.u64(0);
                    for (s, g) in source.iter().zip(sign) {
                        h.u64(*s as u64);
                        h.f64(*g);
                    }
                }
                FixedRotation::General(m) => {
                    h.u64(1);
                    h.f64s(m.as_slice());
                }
            }
            h.u64(u64::from(k.prismatic));
            h.f64(k.mass);
            h.f64s(k.com.as_slice());
            h.f64s(k.inertia.as_slice());
        }
        h.f64s(self.tip.rot.as_slice());
        h.f64s(self.tip.pos.as_slice());
        h.f64s(self.gravity.as_slice());
        h.0
    }
}

/// 64-bit FNV-1a: tiny, seedless and stable across Rust versions (unlike `DefaultHasher`).
struct Fnv1a(u64);

impl Fnv1a {
    fn new() -> Self {
        Fnv1a(0xcbf2_9ce4_8422_2325)
    }

    fn bytes(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 ^= u64::from(*b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }

    fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }

    fn f64s(&mut self, vs: &[f64]) {
        for v in vs {
            self.f64(*v);
        }
    }

    /// Length-prefixed, so ("ab", "c") and ("a", "bc") differ.
    fn str(&mut self, s: &str) {
        self.u64(s.len() as u64);
        self.bytes(s.as_bytes());
    }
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
/// algorithm allocates. One workspace per thread.
///
/// A workspace is scratch only: it holds no result a caller can read. Every algorithm returns
/// what it computed (a value, a view borrowed from the workspace for as long as the call's
/// borrow lasts, or into an output the caller passes), so nothing depends on which algorithm
/// ran last or with which `q`.
///
/// A workspace belongs to one model: it is stamped with its robot's
/// [`fingerprint`](Robot::fingerprint), and every algorithm refuses, with
/// [`KinematicsError::ForeignWorkspace`], a workspace stamped by another model (a workspace of
/// another dof gets [`KinematicsError::DimensionMismatch`] for the argument `"workspace"`).
#[derive(Clone, Debug)]
pub struct Workspace {
    pub(crate) n: usize,
    /// The fingerprint and the name of the model that made this workspace.
    pub(crate) fingerprint: u64,
    pub(crate) robot_name: String,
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

/// The frames of one forward-kinematics call ([`Robot::joint_frames`]): each joint's moving
/// frame and the hand frame, in the base frame, at that call's `q`. It borrows the workspace the
/// call filled, so no later call can change it while it is alive.
#[derive(Clone, Copy, Debug)]
pub struct JointFrames<'w> {
    rot: &'w [Matrix3<f64>],
    pos: &'w [Vector3<f64>],
    tip: Placement,
}

impl<'w> JointFrames<'w> {
    pub(crate) fn new(rot: &'w [Matrix3<f64>], pos: &'w [Vector3<f64>], tip: Placement) -> Self {
        JointFrames { rot, pos, tip }
    }

    /// Number of joint frames (the robot's dof).
    pub fn len(&self) -> usize {
        self.rot.len()
    }

    /// Whether the chain has no actuated joint.
    pub fn is_empty(&self) -> bool {
        self.rot.is_empty()
    }

    /// Pose in the base frame of joint `i`'s moving frame (its axis is the local z axis).
    ///
    /// # Panics
    /// `i >= len()`; [`JointFrames::get`] returns `None` instead.
    pub fn joint(&self, i: usize) -> Isometry3<f64> {
        to_isometry(&Placement {
            rot: self.rot[i],
            pos: self.pos[i],
        })
    }

    /// [`JointFrames::joint`], or `None` for `i >= len()`.
    pub fn get(&self, i: usize) -> Option<Isometry3<f64>> {
        (i < self.len()).then(|| self.joint(i))
    }

    /// The joint frames from the base, as [`JointFrames::joint`] gives them.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = Isometry3<f64>> + 'w {
        let (rot, pos) = (self.rot, self.pos);
        (0..rot.len()).map(move |i| {
            to_isometry(&Placement {
                rot: rot[i],
                pos: pos[i],
            })
        })
    }

    /// Pose of the hand (tip) frame in the base frame: what [`Robot::forward`] returns.
    pub fn hand(&self) -> Isometry3<f64> {
        to_isometry(&self.tip)
    }
}

impl Robot {
    /// The bundled Kinova Mico m1n6s200, from `m1n6s200_link_base` to the hand frame
    /// `m1n6s200_end_effector`.
    pub fn mico() -> Self {
        Description::mico()
            .chain(crate::mico::BASE_LINK, crate::mico::HAND_LINK)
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
    ///
    /// The copy is another model (its gravity torques and inverse dynamics differ), with its own
    /// [`fingerprint`](Robot::fingerprint): a workspace of `self` is refused by it, unless
    /// `gravity` equals `self`'s, which gives the same model back.
    pub fn with_gravity(&self, gravity: Vector3<f64>) -> Self {
        Model {
            name: self.model.name.clone(),
            base_link: self.model.base_link.clone(),
            tip_link: self.model.tip_link.clone(),
            joints: self.model.joints.clone(),
            kernels: self.model.kernels.clone(),
            tip: self.model.tip,
            gravity,
            fingerprint: 0,
        }
        .into_robot()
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

    /// A 64-bit structural fingerprint of the model: a hash of everything the algorithms read
    /// (names, joint kinds and limits, placements, inertias bit for bit, gravity). It is what a
    /// [`Workspace`] is stamped with. Clones share it; so do models built separately from the
    /// same URDF and links (two calls of [`Robot::mico`], a robot rebuilt from a saved file, an
    /// unpickled Python `Arm`); [`Robot::with_gravity`] with another gravity changes it.
    /// Stable across processes and platforms, but not a format: it may change between
    /// versions of this crate, so do not persist it.
    pub fn fingerprint(&self) -> u64 {
        self.model.fingerprint
    }

    /// Scratch memory for this robot's algorithms, stamped with this model's identity: every
    /// algorithm of another model refuses it ([`KinematicsError::ForeignWorkspace`]).
    ///
    /// The identity is the structural [`fingerprint`](Robot::fingerprint), not a per-build
    /// counter. Why: the point is to catch a workspace handed to the wrong *model*, not to the
    /// wrong *object*. Models equal in every number compute bit-identical results, so refusing
    /// one's workspace for the other would only break honest code: [`Robot::mico`] called in
    /// two places (the simulation and the controller each build one), a robot rebuilt from the
    /// URDF stored in a calibration file, a Python `Arm` unpickled in a worker (it is rebuilt
    /// from its URDF text), all of which a per-build id would tell apart. A model that differs
    /// in anything, including only gravity ([`Robot::with_gravity`]) or the links a chain was
    /// cut between ([`Description::chain`]), gets another fingerprint. The cost is one hash when
    /// the model is built and one integer comparison per call; a 64-bit collision between two
    /// different models of the same dof is the only way a foreign workspace passes, and it
    /// would still be memory-safe (the dof is checked separately).
    pub fn workspace(&self) -> Workspace {
        let n = self.dof();
        Workspace {
            n,
            fingerprint: self.model.fingerprint,
            robot_name: self.model.name.clone(),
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

    /// Refuses a workspace of another dof (`DimensionMismatch`, as before workspaces had an
    /// identity) or of another model of the same dof (`ForeignWorkspace`).
    pub(crate) fn check_workspace(&self, ws: &Workspace) -> Result<(), KinematicsError> {
        if ws.n != self.dof() {
            return Err(KinematicsError::DimensionMismatch {
                argument: "workspace",
                expected: self.dof(),
                actual: ws.n,
            });
        }
        if ws.fingerprint != self.model.fingerprint {
            return Err(KinematicsError::ForeignWorkspace {
                workspace_robot: ws.robot_name.clone(),
                workspace_dof: ws.n,
                workspace_fingerprint: ws.fingerprint,
                robot: self.model.name.clone(),
                dof: self.dof(),
                fingerprint: self.model.fingerprint,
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
}

pub(crate) fn to_isometry(p: &Placement) -> Isometry3<f64> {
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
        Ok(Model {
            name: self.name.clone(),
            base_link: base_link.to_string(),
            tip_link: tip_link.to_string(),
            joints,
            kernels,
            tip,
            gravity: Vector3::new(0.0, 0.0, -STANDARD_GRAVITY),
            fingerprint: 0,
        }
        .into_robot())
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
