//! The interface every bias model offers to the controller, called once per control tick, and
//! the caller-owned workspace a prediction runs in.
//!
//! Model and workspace apart, as [`tg_kinematics::Robot`] and [`tg_kinematics::Workspace`] (and
//! Pinocchio's `Model` and `Data`): a bias model is immutable data (weights, parameters, the
//! robot) and every buffer a prediction writes lives in a [`BiasWorkspace`] that the caller owns.
//! One model can then serve several threads at once (`&model` shared, one workspace each), and
//! the one running the 1 kHz loop decides where its memory lives.

use std::fmt;

use tg_kinematics::{Robot, Workspace};

use crate::error::{check_input, check_len, CalibrationError};

/// What a [`BiasWorkspace`] must match to serve a model: the model's kind and joint count, the
/// widths of its networks (one per joint for the paper model, one per ensemble member for the
/// residual model), the length of its `f64` buffer and whether it holds a kinematics
/// [`Workspace`].
///
/// Models of one shape share workspaces (two full-state models with the same widths but other
/// weights can use one workspace in turn); a workspace of another shape is refused: with a
/// [`CalibrationError::WorkspaceMismatch`] naming the first difference by
/// [`BiasModel::check_workspace`] and the `*_checked` predictions, and with a NaN prediction
/// (never a panic, never a read of another model's buffers) by [`BiasModel::predict`].
///
/// ```
/// use tg_calibration::WorkspaceShape;
/// let shape = WorkspaceShape::new("my-model", 6).with_buffer(12).with_network(&[18, 32, 6]);
/// assert_eq!(shape.to_string(), "my-model model of 6 joints, 1 network of widths [18, 32, 6]");
/// ```
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct WorkspaceShape {
    // The cheap fields first: derived equality compares in this order and the unchecked
    // prediction path compares shapes on every call.
    dof: usize,
    buffer_len: usize,
    kinematics: bool,
    kind: &'static str,
    networks: Vec<Vec<usize>>,
}

impl WorkspaceShape {
    /// The shape of a model of `kind` (its [`BiasModel::kind_name`]) for `dof` joints, with no
    /// buffer, no network and no kinematics workspace yet.
    pub fn new(kind: &'static str, dof: usize) -> Self {
        WorkspaceShape {
            dof,
            buffer_len: 0,
            kinematics: false,
            kind,
            networks: Vec::new(),
        }
    }

    /// With an `f64` buffer of `len` values ([`BiasWorkspace::buffer_mut`]).
    pub fn with_buffer(mut self, len: usize) -> Self {
        self.buffer_len = len;
        self
    }

    /// With a kinematics [`Workspace`] for a robot of `dof` joints
    /// ([`BiasWorkspace::kinematics_mut`]).
    pub fn with_kinematics(mut self) -> Self {
        self.kinematics = true;
        self
    }

    /// With one more network, of layer widths `widths` (`[inputs, hidden..., outputs]`).
    pub fn with_network(mut self, widths: &[usize]) -> Self {
        self.networks.push(widths.to_vec());
        self
    }

    /// The model kind.
    pub fn kind(&self) -> &'static str {
        self.kind
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.dof
    }

    /// Length of the `f64` buffer.
    pub fn buffer_len(&self) -> usize {
        self.buffer_len
    }

    /// Whether the workspace holds a kinematics [`Workspace`] (of [`WorkspaceShape::dof`]
    /// joints).
    pub fn kinematics(&self) -> bool {
        self.kinematics
    }

    /// The layer widths of every network, in the model's order.
    pub fn networks(&self) -> &[Vec<usize>] {
        &self.networks
    }

    /// `Ok` when a workspace of shape `found` serves a model of this shape.
    ///
    /// # Errors
    /// [`CalibrationError::WorkspaceMismatch`] naming the first difference: `kind`, `dof`,
    /// `number of networks` (for an ensemble, its size), `layer widths`, `buffer length` or
    /// `kinematics workspace`.
    pub fn check(&self, found: &WorkspaceShape) -> Result<(), CalibrationError> {
        let what = if self.kind != found.kind {
            "kind"
        } else if self.dof != found.dof {
            "dof"
        } else if self.networks.len() != found.networks.len() {
            "number of networks"
        } else if self.networks != found.networks {
            "layer widths"
        } else if self.buffer_len != found.buffer_len {
            "buffer length"
        } else if self.kinematics != found.kinematics {
            "kinematics workspace"
        } else {
            return Ok(());
        };
        Err(CalibrationError::WorkspaceMismatch {
            what,
            model: self.to_string(),
            workspace: found.to_string(),
        })
    }
}

impl fmt::Display for WorkspaceShape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} model of {} joints", self.kind, self.dof)?;
        match self.networks.as_slice() {
            [] => {}
            [first, rest @ ..] if rest.iter().all(|w| w == first) => {
                let k = self.networks.len();
                let s = if k == 1 { "" } else { "s" };
                write!(f, ", {k} network{s} of widths {first:?}")?;
            }
            all => write!(f, ", networks of widths {all:?}")?,
        }
        Ok(())
    }
}

/// Everything a [`BiasModel`] writes while predicting: an `f64` buffer (features, activations,
/// outputs) and, for models with a robot, a kinematics [`Workspace`]. Made by the model
/// ([`BiasModel::workspace`]), owned by whoever runs the loop (the controller's estimator, an
/// evaluation, a Python call), one per thread. After creation no prediction allocates.
///
/// A workspace knows the [`WorkspaceShape`] it was made for; its buffer cannot be resized, so
/// a workspace whose shape matches a model's always has the lengths that model needs.
///
/// ```
/// use tg_calibration::{BiasModel, NoBias};
/// let model = NoBias::new(vec![0.1; 6]);
/// let mut ws = model.workspace();
/// let mut tau_bias = [1.0; 6];
/// model.predict(&[0.0; 6], &[0.0; 6], &mut ws, &mut tau_bias);
/// assert_eq!(tau_bias, [0.0; 6]);
/// // A workspace of another model is refused by name.
/// let mut other = NoBias::new(vec![0.1; 5]).workspace();
/// let err = model.predict_checked(&[0.0; 6], &[0.0; 6], &mut other, &mut tau_bias).unwrap_err();
/// assert!(err.to_string().contains("mismatch in dof"), "{err}");
/// ```
#[derive(Clone, Debug)]
pub struct BiasWorkspace {
    shape: WorkspaceShape,
    buffer: Vec<f64>,
    kinematics: Option<Workspace>,
}

impl BiasWorkspace {
    /// A workspace of `shape`: a zeroed buffer of [`WorkspaceShape::buffer_len`] values and,
    /// when the shape has one, `robot`'s kinematics workspace. Without a robot of the shape's
    /// dof the workspace has no kinematics part and says so in its own [`BiasWorkspace::shape`]
    /// (so a model that needs one refuses it).
    pub fn new(mut shape: WorkspaceShape, robot: Option<&Robot>) -> Self {
        let kinematics = match robot {
            Some(r) if shape.kinematics && r.dof() == shape.dof => Some(r.workspace()),
            _ => None,
        };
        shape.kinematics = kinematics.is_some();
        BiasWorkspace {
            buffer: vec![0.0; shape.buffer_len],
            shape,
            kinematics,
        }
    }

    /// The shape this workspace was made for (what it holds).
    pub fn shape(&self) -> &WorkspaceShape {
        &self.shape
    }

    /// Whether this workspace serves a model of `shape` (a comparison, no allocation).
    #[inline]
    pub fn fits(&self, shape: &WorkspaceShape) -> bool {
        self.shape == *shape
    }

    /// The `f64` buffer ([`WorkspaceShape::buffer_len`] values; its content between calls is
    /// unspecified).
    pub fn buffer_mut(&mut self) -> &mut [f64] {
        &mut self.buffer
    }

    /// The kinematics workspace, when the shape has one.
    pub fn kinematics_mut(&mut self) -> Option<&mut Workspace> {
        self.kinematics.as_mut()
    }

    /// The buffer and the kinematics workspace at once, if this workspace fits `shape`; `None`
    /// otherwise. What a [`BiasModel::predict`] starts with: a model refuses a foreign
    /// workspace here, before touching it.
    #[inline]
    pub fn parts_for(
        &mut self,
        shape: &WorkspaceShape,
    ) -> Option<(&mut [f64], Option<&mut Workspace>)> {
        if self.fits(shape) {
            Some((&mut self.buffer, self.kinematics.as_mut()))
        } else {
            None
        }
    }
}

/// A model of the joint torque sensors' motion bias: tau_bias(q, qd) for all joints, so that
/// the interaction torque is tau_int = tau_s - tau_bias.
///
/// A model is immutable in use: every prediction takes `&self` and writes only into the
/// caller's [`BiasWorkspace`] (made once by [`BiasModel::workspace`]), so one model can be
/// shared by threads, each with its own workspace. The trait is object safe
/// (`Box<dyn BiasModel>`, `&dyn BiasModel`).
///
/// Implementations must not allocate in [`BiasModel::predict`] and
/// [`BiasModel::predict_with_std`]: they run inside the 1 kHz loop. Callers validate lengths
/// and finiteness before calling, and use a workspace made by this model (or one of the same
/// [`WorkspaceShape`]); [`BiasModel::predict_checked`] checks both. A workspace of another shape
/// given to the unchecked path gives NaN (every model of this crate compares the shape first,
/// see [`BiasWorkspace::parts_for`]): the controller turns a non-finite prediction into a
/// fault, where a panic would take down the control loop.
pub trait BiasModel: Send + Sync + fmt::Debug {
    /// Number of joints.
    fn dof(&self) -> usize;

    /// The shape of the workspace this model predicts in.
    fn workspace_shape(&self) -> &WorkspaceShape;

    /// A new workspace for this model (allocates; make it once, before the loop). The default
    /// makes one of [`BiasModel::workspace_shape`] without a kinematics part: models with a
    /// robot override it ([`BiasWorkspace::new`] with the robot).
    fn workspace(&self) -> BiasWorkspace {
        BiasWorkspace::new(self.workspace_shape().clone(), None)
    }

    /// Writes the predicted bias (N m) of every joint into `tau_bias`, using `ws` (made by
    /// [`BiasModel::workspace`]) for every intermediate value.
    /// `q` (rad), `qd` (rad/s) and `tau_bias` all have length [`BiasModel::dof`].
    fn predict(&self, q: &[f64], qd: &[f64], ws: &mut BiasWorkspace, tau_bias: &mut [f64]);

    /// Standard deviation per joint (N m) of the calibrated residual tau_s - tau_bias on held-out
    /// free-motion data: the uncertainty the controller propagates into the wrench estimate.
    fn residual_std(&self) -> &[f64];

    /// A short stable name of the model kind ("none", "model-based", "paper-mlp", "full-state-mlp",
    /// "residual-mlp").
    fn kind_name(&self) -> &'static str;

    /// [`BiasModel::predict`] and, per joint, the predictive standard deviation (N m) of the
    /// calibrated residual at this `(q, qd)`: what the estimator propagates into the hand wrench
    /// and the contact detector's evidence threshold grows with. Models without a per-input
    /// uncertainty return their [`BiasModel::residual_std`] (the default); an ensemble adds its
    /// members' spread, so it reports a larger sigma where it extrapolates. Must not allocate.
    fn predict_with_std(
        &self,
        q: &[f64],
        qd: &[f64],
        ws: &mut BiasWorkspace,
        tau_bias: &mut [f64],
        tau_std: &mut [f64],
    ) {
        self.predict(q, qd, ws, tau_bias);
        tau_std.copy_from_slice(self.residual_std());
    }

    /// `Ok` when `ws` serves this model (same [`WorkspaceShape`]). Does not allocate unless it
    /// fails.
    ///
    /// # Errors
    /// [`CalibrationError::WorkspaceMismatch`] naming the first difference.
    fn check_workspace(&self, ws: &BiasWorkspace) -> Result<(), CalibrationError> {
        self.workspace_shape().check(ws.shape())
    }

    /// [`BiasModel::predict`] with the caller's checks done here: `q` and `qd` must have
    /// [`BiasModel::dof`] finite values, `tau_bias` that length, and `ws` this model's shape.
    /// For callers outside the control loop (Python, tools); the loop validates its inputs once
    /// and calls `predict`.
    ///
    /// # Errors
    /// [`CalibrationError::DimensionMismatch`] or [`CalibrationError::NonFiniteData`] naming
    /// the argument, [`CalibrationError::WorkspaceMismatch`] naming what differs,
    /// [`CalibrationError::NonFiniteResult`] naming the joint when the prediction is not
    /// finite (a damaged model).
    fn predict_checked(
        &self,
        q: &[f64],
        qd: &[f64],
        ws: &mut BiasWorkspace,
        tau_bias: &mut [f64],
    ) -> Result<(), CalibrationError> {
        let n = self.dof();
        check_input("q", q, n)?;
        check_input("qd", qd, n)?;
        check_len("tau_bias", tau_bias, n)?;
        self.check_workspace(ws)?;
        self.predict(q, qd, ws, tau_bias);
        check_prediction("predicted bias", tau_bias)
    }

    /// [`BiasModel::predict_with_std`] with the checks of [`BiasModel::predict_checked`] (and
    /// `tau_std` of length [`BiasModel::dof`]).
    ///
    /// # Errors
    /// As [`BiasModel::predict_checked`].
    fn predict_with_std_checked(
        &self,
        q: &[f64],
        qd: &[f64],
        ws: &mut BiasWorkspace,
        tau_bias: &mut [f64],
        tau_std: &mut [f64],
    ) -> Result<(), CalibrationError> {
        let n = self.dof();
        check_input("q", q, n)?;
        check_input("qd", qd, n)?;
        check_len("tau_bias", tau_bias, n)?;
        check_len("tau_std", tau_std, n)?;
        self.check_workspace(ws)?;
        self.predict_with_std(q, qd, ws, tau_bias, tau_std);
        check_prediction("predicted bias", tau_bias)?;
        check_prediction("predicted bias std", tau_std)
    }
}

/// A finite input must give a finite prediction on the checked path. A model file whose
/// weights pass the loader's checks (finite, positive scales) can still overflow: a byte
/// edited in an exponent makes one weight 1e300, and a deep ReLU network multiplies it on.
/// The control loop treats such a value as a fault; the checked callers (Python, tools) get
/// this error instead of a NaN in their arrays. Allocates only when it fails.
fn check_prediction(what: &str, values: &[f64]) -> Result<(), CalibrationError> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(joint) => Err(CalibrationError::NonFiniteResult {
            what: format!("the {what} of joint {}", joint + 1),
            value: values[joint],
            cause: "the model's arithmetic overflows at this input: its weights are damaged or \
                    not those of a trained model"
                .into(),
        }),
    }
}

/// What a model writes when handed a workspace of another shape on the unchecked path: NaN,
/// which the controller reports as a non-finite prediction (a fault), never a panic.
#[cold]
#[inline(never)]
pub(crate) fn refuse(tau_bias: &mut [f64]) {
    tau_bias.fill(f64::NAN);
}

/// No calibration at all: tau_bias = 0. The raw sensor torques reach the estimator.
#[derive(Clone, Debug)]
pub struct NoBias {
    residual_std: Vec<f64>,
    shape: WorkspaceShape,
}

impl NoBias {
    /// A zero bias for `dof` joints whose raw residual is assumed to have `residual_std` (N m).
    pub fn new(residual_std: Vec<f64>) -> Self {
        NoBias {
            shape: WorkspaceShape::new("none", residual_std.len()),
            residual_std,
        }
    }

    /// A zero bias for `dof` joints with a residual std of 0, after checking `dof` against
    /// [`crate::limits::MAX_DOF`] (callers taking a joint count from a user should come here
    /// before allocating anything of that size).
    ///
    /// ```
    /// use tg_calibration::{BiasModel, NoBias};
    /// assert_eq!(NoBias::with_dof(6).unwrap().dof(), 6);
    /// assert!(NoBias::with_dof(1 << 40).is_err());
    /// ```
    ///
    /// # Errors
    /// [`CalibrationError::InvalidConfig`] for `dof` outside `1..=MAX_DOF`.
    pub fn with_dof(dof: usize) -> Result<Self, CalibrationError> {
        crate::limits::check_dof("dof", dof)?;
        Ok(NoBias::new(vec![0.0; dof]))
    }

    pub(crate) fn set_residual_std(&mut self, residual_std: Vec<f64>) {
        self.shape = WorkspaceShape::new("none", residual_std.len());
        self.residual_std = residual_std;
    }
}

impl BiasModel for NoBias {
    fn dof(&self) -> usize {
        self.residual_std.len()
    }

    fn workspace_shape(&self) -> &WorkspaceShape {
        &self.shape
    }

    fn predict(&self, _q: &[f64], _qd: &[f64], ws: &mut BiasWorkspace, tau_bias: &mut [f64]) {
        // Nothing to compute, but the same contract as every model: a foreign workspace is a
        // caller's bug the controller should see.
        if ws.fits(&self.shape) {
            tau_bias.fill(0.0);
        } else {
            refuse(tau_bias);
        }
    }

    fn residual_std(&self) -> &[f64] {
        &self.residual_std
    }

    fn kind_name(&self) -> &'static str {
        "none"
    }
}
