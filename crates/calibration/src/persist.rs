//! Model files: safetensors with PyTorch `state_dict` names and layouts. The exact layout is
//! specified in `crates/calibration/FORMAT.md`.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};
use tg_kinematics::nalgebra::Vector3;
use tg_kinematics::Robot;

use crate::bias::{BiasModel, NoBias};
use crate::direction::Direction;
use crate::error::CalibrationError;
use crate::limits;
use crate::mlp::{Mlp, Normalization, NormalizedMlp};
use crate::models::{
    AnyBiasModel, BiasKind, FullStateMlpBias, IdentifiedBias, ModelBasedBias, MotionResidualBias,
    PaperMlpBias, PhysicalParams, ResidualMlpBias, Support,
};
use crate::robot_source::{bundled_mico, RobotSource};

/// The value of the `format` metadata key.
pub const FORMAT_NAME: &str = "tactile-grasp-bias";
/// The `format_version` this build writes and reads.
pub const FORMAT_VERSION: &str = "1";

/// Element type of the tensors written to a model file. Both are read back.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TensorDtype {
    /// 32-bit floats, what PyTorch uses by default (the round trip is then exact only for
    /// weights that are f32 already).
    F32,
    /// 64-bit floats: the exact weights (default).
    #[default]
    F64,
}

/// A named tensor on its way into a file.
struct Tensor {
    name: String,
    shape: Vec<usize>,
    data: Vec<f64>,
}

const NORMALIZATION_RULE: &str = "y = net((x - input_mean) / input_std) * output_std + output_mean";

fn json<T: Serialize>(v: &T) -> String {
    serde_json::to_string(v).expect("plain data serialises to JSON")
}

fn push_mlp(tensors: &mut Vec<Tensor>, prefix: &str, net: &NormalizedMlp) {
    push_layers(tensors, prefix, &net.mlp);
    push_normalization(tensors, prefix, &net.input, &net.output);
}

fn push_layers(tensors: &mut Vec<Tensor>, prefix: &str, mlp: &Mlp) {
    for l in 0..mlp.n_layers() {
        let (n_in, n_out) = (mlp.sizes()[l], mlp.sizes()[l + 1]);
        // nn.Sequential numbers its children; ReLUs take the odd indices.
        tensors.push(Tensor {
            name: format!("{prefix}{}.weight", 2 * l),
            shape: vec![n_out, n_in],
            data: mlp.torch_weight(l),
        });
        tensors.push(Tensor {
            name: format!("{prefix}{}.bias", 2 * l),
            shape: vec![n_out],
            data: mlp.bias(l).to_vec(),
        });
    }
}

fn push_normalization(
    tensors: &mut Vec<Tensor>,
    prefix: &str,
    input: &Normalization,
    output: &Normalization,
) {
    for (name, v) in [
        ("input_mean", &input.mean),
        ("input_std", &input.std),
        ("output_mean", &output.mean),
        ("output_std", &output.std),
    ] {
        tensors.push(Tensor {
            name: format!("{prefix}{name}"),
            shape: vec![v.len()],
            data: v.clone(),
        });
    }
}

fn encode(model: &AnyBiasModel) -> (Vec<Tensor>, HashMap<String, String>) {
    let mut meta = HashMap::new();
    meta.insert("format".into(), FORMAT_NAME.into());
    meta.insert("format_version".into(), FORMAT_VERSION.into());
    meta.insert("kind".into(), model.kind().name().into());
    meta.insert("dof".into(), model.dof().to_string());
    meta.insert("residual_std".into(), json(&model.residual_std()));
    meta.insert(
        "created_by".into(),
        format!("tg-calibration {}", env!("CARGO_PKG_VERSION")),
    );
    if let Some(names) = model.joint_names() {
        meta.insert("joint_names".into(), json(&names));
    }
    if let Some(d) = model.direction() {
        meta.insert("direction".into(), json(&d));
    }
    if let Some((robot, source)) = model.robot() {
        encode_robot(robot, source, &mut meta);
    }
    let mut tensors = Vec::new();
    match model {
        AnyBiasModel::None(_) => {}
        AnyBiasModel::PaperMlp(m) => {
            meta.insert("features".into(), "q_dir".into());
            meta.insert("layers".into(), json(&m.nets()[0].mlp.sizes()));
            meta.insert("activation".into(), "relu".into());
            meta.insert("normalization".into(), NORMALIZATION_RULE.into());
            for (j, net) in m.nets().iter().enumerate() {
                push_mlp(&mut tensors, &format!("joint{j}."), net);
            }
        }
        AnyBiasModel::FullStateMlp(m) => {
            meta.insert("features".into(), "sin_cos_dir".into());
            meta.insert("layers".into(), json(&m.net().mlp.sizes()));
            meta.insert("activation".into(), "relu".into());
            meta.insert("normalization".into(), NORMALIZATION_RULE.into());
            push_mlp(&mut tensors, "", m.net());
        }
        AnyBiasModel::ModelBased(m) => {
            meta.insert("features".into(), BASELINE_FEATURES.into());
            encode_baseline(m, "", &mut tensors);
        }
        AnyBiasModel::ResidualMlp(m) => {
            meta.insert("features".into(), RESIDUAL_FEATURES.into());
            meta.insert("baseline".into(), BASELINE_FEATURES.into());
            meta.insert("layers".into(), json(&m.members()[0].sizes()));
            meta.insert("members".into(), m.members().len().to_string());
            meta.insert("activation".into(), "relu".into());
            meta.insert("normalization".into(), RESIDUAL_RULE.into());
            meta.insert("aleatoric_std".into(), json(&m.aleatoric_std()));
            encode_baseline(m.baseline(), "baseline.", &mut tensors);
            for (k, member) in m.members().iter().enumerate() {
                push_layers(&mut tensors, &format!("members.{k}."), member);
            }
            push_normalization(&mut tensors, "", m.input(), m.output());
        }
        AnyBiasModel::Identified(m) => {
            meta.insert("features".into(), IDENTIFIED_FEATURES.into());
            encode_identified(m, "", &mut tensors);
        }
        AnyBiasModel::MotionResidual(m) => {
            meta.insert("features".into(), MOTION_FEATURES.into());
            meta.insert("baseline".into(), IDENTIFIED_FEATURES.into());
            meta.insert("layers".into(), json(&m.members()[0].sizes()));
            meta.insert("members".into(), m.members().len().to_string());
            meta.insert("activation".into(), "relu".into());
            meta.insert("normalization".into(), MOTION_RULE.into());
            meta.insert("aleatoric_std".into(), json(&m.aleatoric_std()));
            meta.insert("baseline_std".into(), json(&m.baseline_std()));
            meta.insert("support_width".into(), json(&m.support().width));
            encode_identified(m.baseline(), "baseline.", &mut tensors);
            for (k, member) in m.members().iter().enumerate() {
                push_layers(&mut tensors, &format!("members.{k}."), member);
            }
            push_normalization(&mut tensors, "", m.input(), m.output());
            let sup = m.support();
            for (name, v) in [
                ("support_lo", &sup.lo),
                ("support_hi", &sup.hi),
                ("support_scale", &sup.scale),
            ] {
                tensors.push(Tensor {
                    name: name.into(),
                    shape: vec![v.len()],
                    data: v.clone(),
                });
            }
        }
    }
    (tensors, meta)
}

/// The `features` of an identified model and the `baseline` of a motion-residual one.
const IDENTIFIED_FEATURES: &str =
    "inertial_parameters_offset_coulomb_viscous_asymmetry_eccentricity";
/// The `features` of a motion-residual model.
const MOTION_FEATURES: &str = "sin_cos_dir_absdir_qd_qdd";
const MOTION_RULE: &str = "y = baseline(q, qd, qdd) + w(q, qd, qdd) * (mean_k(members[k]((x - input_mean) / input_std)) * output_std + output_mean), w = support weight";

/// An identified model: its friction terms as a model-based baseline, and `theta` `[n, 10]`.
fn encode_identified(m: &IdentifiedBias, prefix: &str, tensors: &mut Vec<Tensor>) {
    encode_baseline(m.friction(), prefix, tensors);
    tensors.push(Tensor {
        name: format!("{prefix}theta"),
        shape: vec![m.dof(), tg_kinematics::PARAMS_PER_BODY],
        data: m.theta().to_vec(),
    });
}

/// The `features` of a model-based model and the `baseline` of a residual one: the terms of
/// [`PhysicalParams`].
const BASELINE_FEATURES: &str = "gravity_offset_coulomb_viscous_asymmetry_eccentricity_ripple";
/// The baseline without the gear ripple, as files written before it hold it; read with no
/// ripple.
const EXTENDED_BASELINE_FEATURES: &str = "gravity_offset_coulomb_viscous_asymmetry_eccentricity";
/// The classic four-term baseline, as files written before the extended terms hold it; read
/// with the other terms zero.
const CLASSIC_BASELINE_FEATURES: &str = "gravity_offset_coulomb_viscous";
/// The `features` of a residual model.
const RESIDUAL_FEATURES: &str = "sin_cos_dir_absdir_qd";
const RESIDUAL_RULE: &str =
    "y = baseline + mean_k(members[k]((x - input_mean) / input_std)) * output_std + output_mean";

/// The robot metadata: where the robot came from (and its URDF), its chain's links, gravity.
fn encode_robot(robot: &Robot, source: &RobotSource, meta: &mut HashMap<String, String>) {
    let g = robot.gravity();
    meta.insert("gravity".into(), json(&[g.x, g.y, g.z]));
    meta.insert("base_link".into(), robot.base_link().into());
    meta.insert("tip_link".into(), robot.tip_link().into());
    meta.insert("robot_name".into(), robot.name().into());
    let kind = match source {
        RobotSource::BundledMico => "bundled-mico",
        RobotSource::Urdf { urdf, .. } => {
            meta.insert("urdf".into(), urdf.clone());
            "urdf"
        }
        RobotSource::External => "external",
    };
    meta.insert("robot".into(), kind.into());
}

/// The parameter tensors of a model-based baseline (its robot is in the metadata).
fn encode_baseline(m: &ModelBasedBias, prefix: &str, tensors: &mut Vec<Tensor>) {
    let p = m.params();
    for (name, v) in [
        ("gravity_scale", &p.gravity_scale),
        ("offset", &p.offset),
        ("coulomb", &p.coulomb),
        ("viscous", &p.viscous),
        ("coulomb_asymmetry", &p.coulomb_asymmetry),
        ("eccentricity_sin", &p.eccentricity_sin),
        ("eccentricity_cos", &p.eccentricity_cos),
        ("ripple_order", &p.ripple_order),
        ("ripple_sin", &p.ripple_sin),
        ("ripple_cos", &p.ripple_cos),
    ] {
        tensors.push(Tensor {
            name: format!("{prefix}{name}"),
            shape: vec![v.len()],
            data: v.clone(),
        });
    }
}

impl AnyBiasModel {
    /// The model as safetensors bytes with f64 tensors (see `FORMAT.md`). The Python bindings
    /// pickle through this.
    ///
    /// # Errors
    /// [`CalibrationError::Safetensors`] if the serialiser fails (it does not for valid models).
    pub fn to_bytes(&self) -> Result<Vec<u8>, CalibrationError> {
        self.to_bytes_as(TensorDtype::F64)
    }

    /// The model as safetensors bytes with tensors of the given element type.
    ///
    /// # Errors
    /// As [`AnyBiasModel::to_bytes`].
    pub fn to_bytes_as(&self, dtype: TensorDtype) -> Result<Vec<u8>, CalibrationError> {
        let (tensors, meta) = encode(self);
        let bytes: Vec<Vec<u8>> = tensors
            .iter()
            .map(|t| match dtype {
                TensorDtype::F64 => t.data.iter().flat_map(|v| v.to_le_bytes()).collect(),
                TensorDtype::F32 => t
                    .data
                    .iter()
                    .flat_map(|v| (*v as f32).to_le_bytes())
                    .collect(),
            })
            .collect();
        let st_dtype = match dtype {
            TensorDtype::F64 => Dtype::F64,
            TensorDtype::F32 => Dtype::F32,
        };
        let err = |e: safetensors::SafeTensorError| CalibrationError::Safetensors {
            file: PathBuf::from("<memory>"),
            message: e.to_string(),
        };
        let mut views = Vec::with_capacity(tensors.len());
        for (t, b) in tensors.iter().zip(&bytes) {
            views.push((
                t.name.clone(),
                TensorView::new(st_dtype, t.shape.clone(), b).map_err(err)?,
            ));
        }
        safetensors::serialize(views, Some(meta)).map_err(err)
    }

    /// Saves the model to a safetensors file with f64 tensors.
    ///
    /// # Errors
    /// [`CalibrationError::Io`] naming the file.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), CalibrationError> {
        self.save_as(path, TensorDtype::F64)
    }

    /// Saves the model with tensors of the given element type (f32 for the smallest files).
    ///
    /// # Errors
    /// [`CalibrationError::Io`] naming the file.
    pub fn save_as(
        &self,
        path: impl AsRef<Path>,
        dtype: TensorDtype,
    ) -> Result<(), CalibrationError> {
        let path = path.as_ref();
        let bytes = self.to_bytes_as(dtype)?;
        std::fs::write(path, bytes).map_err(|source| CalibrationError::Io {
            path: path.to_path_buf(),
            source,
        })
    }

    /// Reads a model from safetensors bytes (f32 or f64 tensors). A model-based model is rebuilt
    /// with the robot its metadata names (the bundled Mico or an embedded URDF).
    ///
    /// # Errors
    /// Every format error of [`AnyBiasModel::load`], with the file named `<memory>`.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, CalibrationError> {
        decode(bytes, Path::new("<memory>"), None)
    }

    /// As [`AnyBiasModel::from_bytes`], using `robot` for a model-based model (checked against
    /// the joint names in the file).
    ///
    /// # Errors
    /// As [`AnyBiasModel::from_bytes`], and [`CalibrationError::RobotMismatch`].
    pub fn from_bytes_with_robot(bytes: &[u8], robot: &Robot) -> Result<Self, CalibrationError> {
        decode(bytes, Path::new("<memory>"), Some(robot))
    }

    /// Loads a model file.
    ///
    /// # Errors
    /// [`CalibrationError::Io`]; [`CalibrationError::Safetensors`] for a file that is not
    /// safetensors; [`CalibrationError::BadMetadata`] for a missing or malformed metadata entry
    /// (or another format); [`CalibrationError::UnsupportedVersion`];
    /// [`CalibrationError::MissingTensor`], [`CalibrationError::UnexpectedTensor`],
    /// [`CalibrationError::ShapeMismatch`], [`CalibrationError::UnsupportedDtype`],
    /// [`CalibrationError::InvalidTensorValue`] naming the tensor;
    /// [`CalibrationError::RobotRequired`] for a model-based model whose robot is external.
    /// Every error names the file.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, CalibrationError> {
        let path = path.as_ref();
        let bytes = read(path)?;
        decode(&bytes, path, None)
    }

    /// As [`AnyBiasModel::load`], using `robot` for a model-based model.
    ///
    /// # Errors
    /// As [`AnyBiasModel::load`], and [`CalibrationError::RobotMismatch`].
    pub fn load_with_robot(
        path: impl AsRef<Path>,
        robot: &Robot,
    ) -> Result<Self, CalibrationError> {
        let path = path.as_ref();
        let bytes = read(path)?;
        decode(&bytes, path, Some(robot))
    }
}

fn read(path: &Path) -> Result<Vec<u8>, CalibrationError> {
    Ok(tg_input::read_bytes(
        path,
        tg_input::limits::MAX_MODEL_BYTES,
        "bias-model file",
    )?)
}

/// Reads tensors by name, remembering which were used so that leftovers can be reported.
struct Reader<'a> {
    file: &'a Path,
    st: SafeTensors<'a>,
    used: HashSet<String>,
}

impl Reader<'_> {
    fn get(&mut self, name: &str, shape: &[usize]) -> Result<Vec<f64>, CalibrationError> {
        let file = self.file.to_path_buf();
        let view = self
            .st
            .tensor(name)
            .map_err(|_| CalibrationError::MissingTensor {
                file: file.clone(),
                tensor: name.into(),
            })?;
        self.used.insert(name.to_string());
        if view.shape() != shape {
            return Err(CalibrationError::ShapeMismatch {
                file,
                tensor: name.into(),
                expected: shape.to_vec(),
                actual: view.shape().to_vec(),
            });
        }
        let data: Vec<f64> = match view.dtype() {
            Dtype::F64 => view
                .data()
                .chunks_exact(8)
                .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")))
                .collect(),
            Dtype::F32 => view
                .data()
                .chunks_exact(4)
                .map(|b| f64::from(f32::from_le_bytes(b.try_into().expect("4 bytes"))))
                .collect(),
            other => {
                return Err(CalibrationError::UnsupportedDtype {
                    file,
                    tensor: name.into(),
                    dtype: format!("{other:?}"),
                })
            }
        };
        if let Some(index) = data.iter().position(|v| !v.is_finite()) {
            return Err(CalibrationError::InvalidTensorValue {
                file,
                tensor: name.into(),
                index,
                value: data[index],
                message: "weights must be finite",
            });
        }
        Ok(data)
    }

    fn get_positive(&mut self, name: &str, shape: &[usize]) -> Result<Vec<f64>, CalibrationError> {
        let data = self.get(name, shape)?;
        if let Some(index) = data.iter().position(|v| *v <= 0.0) {
            return Err(CalibrationError::InvalidTensorValue {
                file: self.file.to_path_buf(),
                tensor: name.into(),
                index,
                value: data[index],
                message: "a normalisation scale must be > 0",
            });
        }
        Ok(data)
    }

    fn mlp(&mut self, prefix: &str, sizes: &[usize]) -> Result<NormalizedMlp, CalibrationError> {
        let mlp = self.layers(prefix, sizes)?;
        let (input, output) = self.normalization(prefix, sizes)?;
        Ok(NormalizedMlp { mlp, input, output })
    }

    /// The shape a tensor has in the file's header (no data is read).
    fn header_shape(&self, name: &str) -> Result<Vec<usize>, CalibrationError> {
        self.st
            .tensor(name)
            .map(|v| v.shape().to_vec())
            .map_err(|_| CalibrationError::MissingTensor {
                file: self.file.to_path_buf(),
                tensor: name.into(),
            })
    }

    fn layers(&mut self, prefix: &str, sizes: &[usize]) -> Result<Mlp, CalibrationError> {
        // Metadata and tensors must agree before the network is allocated: a claimed width is
        // believed only when the file holds the weights for it.
        for l in 0..sizes.len() - 1 {
            for (name, shape) in [
                (
                    format!("{prefix}{}.weight", 2 * l),
                    vec![sizes[l + 1], sizes[l]],
                ),
                (format!("{prefix}{}.bias", 2 * l), vec![sizes[l + 1]]),
            ] {
                let actual = self.header_shape(&name)?;
                if actual != shape {
                    return Err(CalibrationError::ShapeMismatch {
                        file: self.file.to_path_buf(),
                        tensor: name,
                        expected: shape,
                        actual,
                    });
                }
            }
        }
        let mut mlp =
            Mlp::zeros(sizes).map_err(|e| bad_meta(self.file, "layers", e.to_string()))?;
        for l in 0..sizes.len() - 1 {
            let (n_in, n_out) = (sizes[l], sizes[l + 1]);
            let w = self.get(&format!("{prefix}{}.weight", 2 * l), &[n_out, n_in])?;
            let b = self.get(&format!("{prefix}{}.bias", 2 * l), &[n_out])?;
            mlp.set_torch_layer(l, &w, &b)?;
        }
        Ok(mlp)
    }

    fn normalization(
        &mut self,
        prefix: &str,
        sizes: &[usize],
    ) -> Result<(Normalization, Normalization), CalibrationError> {
        let (ni, no) = (sizes[0], sizes[sizes.len() - 1]);
        let input = Normalization {
            mean: self.get(&format!("{prefix}input_mean"), &[ni])?,
            std: self.get_positive(&format!("{prefix}input_std"), &[ni])?,
        };
        let output = Normalization {
            mean: self.get(&format!("{prefix}output_mean"), &[no])?,
            std: self.get_positive(&format!("{prefix}output_std"), &[no])?,
        };
        Ok((input, output))
    }

    /// Fails on the first tensor (in name order) that was not read.
    fn finish(&self, kind: &str, layers: &str) -> Result<(), CalibrationError> {
        let mut names = self.st.names();
        names.sort();
        match names.into_iter().find(|n| !self.used.contains(*n)) {
            Some(extra) => Err(CalibrationError::UnexpectedTensor {
                file: self.file.to_path_buf(),
                tensor: extra.to_string(),
                kind: kind.into(),
                layers: layers.into(),
            }),
            None => Ok(()),
        }
    }
}

fn bad_meta(file: &Path, key: &str, message: impl Into<String>) -> CalibrationError {
    CalibrationError::BadMetadata {
        file: file.to_path_buf(),
        key: key.into(),
        message: message.into(),
    }
}

struct Meta<'a> {
    file: &'a Path,
    map: HashMap<String, String>,
}

impl Meta<'_> {
    fn get(&self, key: &str) -> Result<&str, CalibrationError> {
        self.map
            .get(key)
            .map(String::as_str)
            .ok_or_else(|| bad_meta(self.file, key, "missing"))
    }

    fn json<T: for<'de> Deserialize<'de>>(&self, key: &str) -> Result<T, CalibrationError> {
        let text = self.get(key)?;
        serde_json::from_str(text).map_err(|e| bad_meta(self.file, key, format!("'{text}': {e}")))
    }

    fn json_opt<T: for<'de> Deserialize<'de>>(
        &self,
        key: &str,
    ) -> Result<Option<T>, CalibrationError> {
        if self.map.contains_key(key) {
            self.json(key).map(Some)
        } else {
            Ok(None)
        }
    }

    fn expect(&self, key: &str, value: &str) -> Result<(), CalibrationError> {
        let found = self.get(key)?;
        if found == value {
            Ok(())
        } else {
            Err(bad_meta(
                self.file,
                key,
                format!("'{found}', expected '{value}'"),
            ))
        }
    }
}

fn decode(
    bytes: &[u8],
    file: &Path,
    robot: Option<&Robot>,
) -> Result<AnyBiasModel, CalibrationError> {
    let st_err = |e: safetensors::SafeTensorError| CalibrationError::Safetensors {
        file: file.to_path_buf(),
        message: e.to_string(),
    };
    let (_, header) = SafeTensors::read_metadata(bytes).map_err(st_err)?;
    let st = SafeTensors::deserialize(bytes).map_err(st_err)?;
    let meta = Meta {
        file,
        map: header.metadata().clone().unwrap_or_default(),
    };
    let Header {
        kind,
        dof,
        residual_std,
        joint_names,
    } = meta.header()?;
    let mut reader = Reader {
        file,
        st,
        used: HashSet::new(),
    };
    // The robot first: a model that does not know its robot, or knows another, is refused
    // before its weights are read.
    let needs_robot = matches!(
        kind,
        BiasKind::ModelBased
            | BiasKind::ResidualMlp
            | BiasKind::Identified
            | BiasKind::MotionResidual
    );
    let arm = if kind == BiasKind::None {
        None
    } else {
        stored_robot(&meta, robot, needs_robot)?
    };
    if kind != BiasKind::None {
        if let Some(fits) = arm.as_ref().map(|(r, _)| r).or(robot) {
            check_fits(file, fits, dof, &joint_names)?;
        }
    }
    let robot = arm.clone();
    let mut model: AnyBiasModel = match kind {
        BiasKind::None => {
            // A file of kind none that carries weights is a mislabelled model: running it
            // uncalibrated would be silent.
            reader.finish(kind.name(), "[]")?;
            NoBias::new(residual_std).into()
        }
        BiasKind::PaperMlp => decode_paper_mlp(&meta, &mut reader, dof, residual_std)?.into(),
        BiasKind::FullStateMlp => {
            decode_full_state_mlp(&meta, &mut reader, dof, residual_std)?.into()
        }
        BiasKind::ModelBased => {
            let terms = baseline_terms(&meta, "features")?;
            let params = read_params(&mut reader, "", dof, terms)?;
            reader.finish(kind.name(), "[]")?;
            baseline(&meta, params, robot, dof, meta.direction()?, residual_std)?.into()
        }
        BiasKind::ResidualMlp => {
            let base = ResidualBase { robot, dof };
            decode_residual_mlp(&meta, &mut reader, base, residual_std)?.into()
        }
        BiasKind::Identified => {
            meta.expect("features", IDENTIFIED_FEATURES)?;
            let base = ResidualBase { robot, dof };
            let m = decode_identified(&meta, &mut reader, &base, "", residual_std)?;
            reader.finish(kind.name(), "[]")?;
            m.into()
        }
        BiasKind::MotionResidual => {
            let base = ResidualBase { robot, dof };
            decode_motion_residual(&meta, &mut reader, base, residual_std)?.into()
        }
    };
    if kind != BiasKind::None {
        model.set_joint_names(joint_names)?;
    }
    if let (Some((stored, source)), BiasKind::PaperMlp | BiasKind::FullStateMlp) = (arm, kind) {
        model = model.with_robot(&stored, source)?;
    }
    Ok(model)
}

/// What every model file's metadata holds, checked.
struct Header {
    kind: BiasKind,
    dof: usize,
    residual_std: Vec<f64>,
    joint_names: Option<Vec<String>>,
}

impl Meta<'_> {
    /// The format, its version, the kind, the joint count, the residual std and the optional
    /// joint names, in the order their errors take precedence.
    fn header(&self) -> Result<Header, CalibrationError> {
        let file = self.file;
        let format = self.get("format")?;
        if format != FORMAT_NAME {
            return Err(bad_meta(
                file,
                "format",
                format!("'{format}' is not a {FORMAT_NAME} model file"),
            ));
        }
        let version = self.get("format_version")?;
        if version != FORMAT_VERSION {
            return Err(CalibrationError::UnsupportedVersion {
                file: file.to_path_buf(),
                found: version.into(),
                supported: FORMAT_VERSION,
            });
        }
        let kind_text = self.get("kind")?;
        let kind: BiasKind = kind_text
            .parse()
            .map_err(|_| bad_meta(file, "kind", format!("unknown kind '{kind_text}'")))?;
        let dof: usize = self
            .get("dof")?
            .parse()
            .map_err(|e| bad_meta(file, "dof", format!("{e}")))?;
        if !(1..=limits::MAX_DOF).contains(&dof) {
            return Err(bad_meta(
                file,
                "dof",
                format!("{dof} is not in 1..={}", limits::MAX_DOF),
            ));
        }
        let residual_std: Vec<f64> = self.json("residual_std")?;
        if residual_std.len() != dof || residual_std.iter().any(|s| !(s.is_finite() && *s >= 0.0)) {
            return Err(bad_meta(
                file,
                "residual_std",
                format!("{residual_std:?}: needs {dof} finite values >= 0"),
            ));
        }
        let joint_names: Option<Vec<String>> = self.json_opt("joint_names")?;
        if joint_names.as_ref().is_some_and(|n| n.len() != dof) {
            return Err(bad_meta(file, "joint_names", format!("needs {dof} names")));
        }
        Ok(Header {
            kind,
            dof,
            residual_std,
            joint_names,
        })
    }

    /// The validated movement-direction model.
    fn direction(&self) -> Result<Direction, CalibrationError> {
        let d: Direction = self.json("direction")?;
        d.validate()
            .map_err(|e| bad_meta(self.file, "direction", e.to_string()))?;
        Ok(d)
    }

    /// The layer sizes of a ReLU network, checked to be an architecture.
    fn layers(&self) -> Result<Vec<usize>, CalibrationError> {
        let file = self.file;
        self.expect("activation", "relu")?;
        let sizes: Vec<usize> = self.json("layers")?;
        if sizes.len() < 2 || sizes.contains(&0) {
            return Err(bad_meta(
                file,
                "layers",
                format!("{sizes:?} is not an architecture"),
            ));
        }
        crate::mlp::parameter_count(&sizes).map_err(|e| bad_meta(file, "layers", e.to_string()))?;
        Ok(sizes)
    }
}

/// The paper's model: one 2-input, 1-output network per joint.
fn decode_paper_mlp(
    meta: &Meta<'_>,
    reader: &mut Reader<'_>,
    dof: usize,
    residual_std: Vec<f64>,
) -> Result<PaperMlpBias, CalibrationError> {
    let file = meta.file;
    meta.expect("features", "q_dir")?;
    let sizes = meta.layers()?;
    if sizes[0] != 2 || sizes[sizes.len() - 1] != 1 {
        return Err(bad_meta(
            file,
            "layers",
            format!("{sizes:?}: the paper model maps 2 inputs to 1 output"),
        ));
    }
    let nets = (0..dof)
        .map(|j| reader.mlp(&format!("joint{j}."), &sizes))
        .collect::<Result<Vec<_>, _>>()?;
    reader.finish(BiasKind::PaperMlp.name(), &json(&sizes))?;
    PaperMlpBias::new(nets, meta.direction()?, residual_std)
}

/// One network from the whole state (sin, cos and direction of every joint) to every joint.
fn decode_full_state_mlp(
    meta: &Meta<'_>,
    reader: &mut Reader<'_>,
    dof: usize,
    residual_std: Vec<f64>,
) -> Result<FullStateMlpBias, CalibrationError> {
    let file = meta.file;
    meta.expect("features", "sin_cos_dir")?;
    let sizes = meta.layers()?;
    if sizes[0] != 3 * dof || sizes[sizes.len() - 1] != dof {
        return Err(bad_meta(
            file,
            "layers",
            format!(
                "{sizes:?}: a full-state model of {dof} joints maps {} inputs to {dof} outputs",
                3 * dof
            ),
        ));
    }
    let net = reader.mlp("", &sizes)?;
    reader.finish(BiasKind::FullStateMlp.name(), &json(&sizes))?;
    FullStateMlpBias::new(net, meta.direction()?, residual_std)
}

/// What the baseline of a residual model is built on besides the file.
struct ResidualBase {
    robot: Option<(Robot, RobotSource)>,
    dof: usize,
}

/// A physical baseline plus an ensemble of networks on its residual.
fn decode_residual_mlp(
    meta: &Meta<'_>,
    reader: &mut Reader<'_>,
    base: ResidualBase,
    residual_std: Vec<f64>,
) -> Result<ResidualMlpBias, CalibrationError> {
    let (file, dof) = (meta.file, base.dof);
    meta.expect("features", RESIDUAL_FEATURES)?;
    let terms = baseline_terms(meta, "baseline")?;
    let sizes = meta.layers()?;
    if sizes[0] != 5 * dof || sizes[sizes.len() - 1] != dof {
        return Err(bad_meta(
            file,
            "layers",
            format!(
                "{sizes:?}: a residual model of {dof} joints maps {} inputs to {dof} outputs",
                5 * dof
            ),
        ));
    }
    let k: usize = meta
        .get("members")?
        .parse()
        .map_err(|e| bad_meta(file, "members", format!("{e}")))?;
    if !(1..=limits::MAX_MEMBERS).contains(&k) {
        return Err(bad_meta(
            file,
            "members",
            format!("{k} is not in 1..={}", limits::MAX_MEMBERS),
        ));
    }
    // Optional: a file written without it charges the whole residual std to noise.
    let aleatoric: Vec<f64> = meta
        .json_opt("aleatoric_std")?
        .unwrap_or_else(|| residual_std.clone());
    if aleatoric.len() != dof || aleatoric.iter().any(|s| !(s.is_finite() && *s >= 0.0)) {
        return Err(bad_meta(
            file,
            "aleatoric_std",
            format!("{aleatoric:?}: needs {dof} finite values >= 0"),
        ));
    }
    let params = read_params(reader, "baseline.", dof, terms)?;
    let members = (0..k)
        .map(|m| reader.layers(&format!("members.{m}."), &sizes))
        .collect::<Result<Vec<_>, _>>()?;
    let (input, output) = reader.normalization("", &sizes)?;
    reader.finish(
        BiasKind::ResidualMlp.name(),
        &format!("{k} x {}", json(&sizes)),
    )?;
    let d = meta.direction()?;
    let baseline = baseline(meta, params, base.robot, dof, d, vec![0.0; dof])?;
    ResidualMlpBias::new(baseline, members, input, output, aleatoric, residual_std)
}

/// Which baseline a file holds, from its metadata `key`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum BaselineTerms {
    /// Gravity scale, offset, Coulomb and viscous friction.
    Classic,
    /// The classic terms plus the Coulomb asymmetry and the eccentricity.
    Extended,
    /// The extended terms plus the gear ripple.
    Ripple,
}

fn baseline_terms(meta: &Meta<'_>, key: &str) -> Result<BaselineTerms, CalibrationError> {
    match meta.get(key)? {
        BASELINE_FEATURES => Ok(BaselineTerms::Ripple),
        EXTENDED_BASELINE_FEATURES => Ok(BaselineTerms::Extended),
        CLASSIC_BASELINE_FEATURES => Ok(BaselineTerms::Classic),
        found => Err(bad_meta(
            meta.file,
            key,
            format!(
                "'{found}', expected '{BASELINE_FEATURES}', '{EXTENDED_BASELINE_FEATURES}' or \
                 '{CLASSIC_BASELINE_FEATURES}'"
            ),
        )),
    }
}

fn read_params(
    reader: &mut Reader<'_>,
    prefix: &str,
    dof: usize,
    terms: BaselineTerms,
) -> Result<PhysicalParams, CalibrationError> {
    let mut get = |name: &str| reader.get(&format!("{prefix}{name}"), &[dof]);
    let classic = PhysicalParams::classic(
        get("gravity_scale")?,
        get("offset")?,
        get("coulomb")?,
        get("viscous")?,
    );
    if terms == BaselineTerms::Classic {
        return Ok(classic);
    }
    let extended = PhysicalParams {
        coulomb_asymmetry: get("coulomb_asymmetry")?,
        eccentricity_sin: get("eccentricity_sin")?,
        eccentricity_cos: get("eccentricity_cos")?,
        ..classic
    };
    if terms == BaselineTerms::Extended {
        return Ok(extended);
    }
    let params = PhysicalParams {
        ripple_order: get("ripple_order")?,
        ripple_sin: get("ripple_sin")?,
        ripple_cos: get("ripple_cos")?,
        ..extended
    };
    // Checked here as well as in PhysicalParams::validate, so that the error names the file
    // and the tensor.
    if let Some(fault) = params.ripple_fault() {
        return Err(CalibrationError::InvalidTensorValue {
            file: reader.file.to_path_buf(),
            tensor: format!("{prefix}{}", fault.field),
            index: fault.joint,
            value: fault.value,
            message: fault.message,
        });
    }
    Ok(params)
}

/// The model-based model (or the residual model's baseline) from its parameters and the robot
/// [`stored_robot`] rebuilt.
fn baseline(
    meta: &Meta<'_>,
    params: PhysicalParams,
    robot: Option<(Robot, RobotSource)>,
    dof: usize,
    direction: Direction,
    residual_std: Vec<f64>,
) -> Result<ModelBasedBias, CalibrationError> {
    let Some((robot, source)) = robot else {
        return Err(CalibrationError::RobotRequired {
            kind: "model-based",
            message: format!(
                "{} was fitted to an external robot; load it with load_with_robot / from_bytes_with_robot",
                meta.file.display()
            ),
        });
    };
    check_fits(meta.file, &robot, dof, &None)?;
    Ok(ModelBasedBias::new(&robot, params, direction, residual_std)?.with_source(source))
}

/// Refuses a robot with another joint count or other joint names than the model's.
fn check_fits(
    file: &Path,
    robot: &Robot,
    dof: usize,
    joint_names: &Option<Vec<String>>,
) -> Result<(), CalibrationError> {
    if robot.dof() != dof {
        return Err(CalibrationError::RobotMismatch {
            message: format!(
                "{}: the model has {dof} joints, robot {}",
                file.display(),
                crate::robot_source::describe(robot)
            ),
        });
    }
    if let Some(names) = joint_names {
        let have: Vec<&str> = robot.joints().iter().map(|j| j.name.as_str()).collect();
        if have != names.iter().map(String::as_str).collect::<Vec<_>>() {
            return Err(CalibrationError::RobotMismatch {
                message: format!(
                    "{}: the model's joints are {names:?}, those of robot {} are {have:?}",
                    file.display(),
                    crate::robot_source::describe(robot)
                ),
            });
        }
    }
    Ok(())
}

/// The robot a file stores, rebuilt (with its gravity) and checked against `given`:
///
/// - none stored (a network's file written without a robot): `None`; an error when `required`
///   (the kinds with the physics baseline);
/// - the bundled Mico or an embedded URDF: rebuilt, and refused with
///   [`CalibrationError::UnreadableRobot`] when the URDF cannot be read (it is read even when
///   the caller gives a robot: a model that cannot say what it was fitted to is not used);
///   a `given` robot must be the same ([`crate::same_robot`]), else
///   [`CalibrationError::RobotMismatch`] naming both;
/// - an external robot: the `given` one with the stored gravity, or `None` without one.
fn stored_robot(
    meta: &Meta<'_>,
    given: Option<&Robot>,
    required: bool,
) -> Result<Option<(Robot, RobotSource)>, CalibrationError> {
    if !required && !meta.map.contains_key("robot") {
        return Ok(None);
    }
    let source = match meta.get("robot")? {
        "bundled-mico" => RobotSource::BundledMico,
        "urdf" => RobotSource::Urdf {
            urdf: meta.get("urdf")?.to_string(),
            base_link: meta.get("base_link")?.to_string(),
            tip_link: meta.get("tip_link")?.to_string(),
        },
        "external" => RobotSource::External,
        other => {
            return Err(bad_meta(
                meta.file,
                "robot",
                format!("unknown robot source '{other}'"),
            ))
        }
    };
    let gravity: [f64; 3] = meta.json("gravity")?;
    if gravity.iter().any(|g| !g.is_finite()) {
        return Err(bad_meta(
            meta.file,
            "gravity",
            format!("{gravity:?} is not finite"),
        ));
    }
    let gravity = Vector3::from(gravity);
    let stored = match &source {
        RobotSource::BundledMico => Some(bundled_mico().with_gravity(gravity)),
        RobotSource::Urdf {
            urdf,
            base_link,
            tip_link,
        } => {
            let robot = Robot::from_urdf_str(urdf, base_link, tip_link).map_err(|e| {
                CalibrationError::UnreadableRobot {
                    file: meta.file.to_path_buf(),
                    message: format!(
                        "its URDF{} with the chain '{base_link}' -> '{tip_link}': {e}",
                        meta.map
                            .get("robot_name")
                            .map_or(String::new(), |n| format!(" of robot '{n}'"))
                    ),
                    used: match given {
                        Some(g) => format!(
                            "it is not used with robot {}",
                            crate::robot_source::describe(g)
                        ),
                        None => "no robot was given".into(),
                    },
                }
            })?;
            Some(robot.with_gravity(gravity))
        }
        RobotSource::External => None,
        // RobotSource is non-exhaustive for other crates only.
    };
    match (stored, given) {
        (Some(stored), Some(given)) if !crate::same_robot(&stored, given) => {
            Err(crate::robot_source::mismatch(meta.file, &stored, given))
        }
        (Some(stored), _) => Ok(Some((stored, source))),
        (None, Some(given)) => Ok(Some((given.with_gravity(gravity), source))),
        (None, None) => Ok(None),
    }
}

/// An identified model (or a motion-residual model's baseline) under `prefix`.
fn decode_identified(
    meta: &Meta<'_>,
    reader: &mut Reader<'_>,
    base: &ResidualBase,
    prefix: &str,
    residual_std: Vec<f64>,
) -> Result<IdentifiedBias, CalibrationError> {
    let dof = base.dof;
    let params = read_params(reader, prefix, dof, BaselineTerms::Ripple)?;
    let theta = reader.get(
        &format!("{prefix}theta"),
        &[dof, tg_kinematics::PARAMS_PER_BODY],
    )?;
    let friction = baseline(
        meta,
        params,
        base.robot.clone(),
        dof,
        meta.direction()?,
        vec![0.0; dof],
    )?;
    IdentifiedBias::new(friction, theta, residual_std)
        .map_err(|e| bad_meta(meta.file, "features", e.to_string()))
}

/// The identified baseline plus an ensemble on (q, qd, qdd) with its support.
fn decode_motion_residual(
    meta: &Meta<'_>,
    reader: &mut Reader<'_>,
    base: ResidualBase,
    residual_std: Vec<f64>,
) -> Result<MotionResidualBias, CalibrationError> {
    let (file, dof) = (meta.file, base.dof);
    meta.expect("features", MOTION_FEATURES)?;
    meta.expect("baseline", IDENTIFIED_FEATURES)?;
    let sizes = meta.layers()?;
    let f = crate::models::MOTION_FEATURES_PER_JOINT * dof;
    if sizes[0] != f || sizes[sizes.len() - 1] != dof {
        return Err(bad_meta(
            file,
            "layers",
            format!("{sizes:?}: a motion-residual model of {dof} joints maps {f} inputs to {dof} outputs"),
        ));
    }
    let k: usize = meta
        .get("members")?
        .parse()
        .map_err(|e| bad_meta(file, "members", format!("{e}")))?;
    if !(1..=limits::MAX_MEMBERS).contains(&k) {
        return Err(bad_meta(
            file,
            "members",
            format!("{k} is not in 1..={}", limits::MAX_MEMBERS),
        ));
    }
    let mut stds = Vec::new();
    for key in ["aleatoric_std", "baseline_std"] {
        let v: Vec<f64> = meta.json(key)?;
        if v.len() != dof || v.iter().any(|s| !(s.is_finite() && *s >= 0.0)) {
            return Err(bad_meta(
                file,
                key,
                format!("{v:?}: needs {dof} finite values >= 0"),
            ));
        }
        stds.push(v);
    }
    let width: f64 = meta.json("support_width")?;
    let baseline = decode_identified(meta, reader, &base, "baseline.", vec![0.0; dof])?;
    let members = (0..k)
        .map(|m| reader.layers(&format!("members.{m}."), &sizes))
        .collect::<Result<Vec<_>, _>>()?;
    let (input, output) = reader.normalization("", &sizes)?;
    let support = Support {
        lo: reader.get("support_lo", &[3 * dof])?,
        hi: reader.get("support_hi", &[3 * dof])?,
        scale: reader.get_positive("support_scale", &[3 * dof])?,
        width,
    };
    reader.finish(
        BiasKind::MotionResidual.name(),
        &format!("{k} x {}", json(&sizes)),
    )?;
    let baseline_std = stds.pop().expect("two");
    let aleatoric = stds.pop().expect("two");
    MotionResidualBias::new(
        baseline,
        members,
        input,
        output,
        aleatoric,
        baseline_std,
        support,
        residual_std,
    )
    .map_err(|e| bad_meta(file, "support", e.to_string()))
}
