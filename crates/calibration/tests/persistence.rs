//! Model files: exact round trips for every kind, PyTorch-style f32 files, and every kind of
//! bad file rejected with a typed error naming the file and the tensor.

mod common;

use std::collections::HashMap;
use std::path::PathBuf;

use common::{parts, Parts};
use safetensors::tensor::Dtype;
use tg_calibration::{
    AnyBiasModel, BiasKind, BiasModel, CalibrationError, FreeMotionDataset, TensorDtype,
    TrainConfig,
};
use tg_kinematics::{mico, Robot};
use tg_test_support::synthetic::{free_motion, SyntheticBias};
use tg_test_support::training::train_to_end;

fn data() -> (Robot, FreeMotionDataset, FreeMotionDataset) {
    let robot = Robot::mico();
    let all = free_motion(&robot, &SyntheticBias::mico_like(), 800, 0.01, 2).unwrap();
    let (tr, va) = all.split(0.25, 50, 0).unwrap();
    (robot, tr, va)
}

fn trained(kind: BiasKind) -> (AnyBiasModel, FreeMotionDataset) {
    let (robot, tr, va) = data();
    let cfg = TrainConfig {
        epochs: 2,
        ..TrainConfig::default()
    };
    let (m, _) = train_to_end(kind, &tr, &va, &cfg, Some(&robot)).unwrap();
    (m, va)
}

fn predictions(model: &AnyBiasModel, data: &FreeMotionDataset) -> Vec<u64> {
    let mut out = vec![0.0; data.dof()];
    let mut bits = vec![];
    let mut ws = model.workspace();
    for k in 0..data.len() {
        model.predict(data.q_row(k), data.qd_row(k), &mut ws, &mut out);
        bits.extend(out.iter().map(|v| v.to_bits()));
    }
    bits
}

fn load_err(bytes: &[u8]) -> CalibrationError {
    // Through a real file, so that the error must name it.
    let path = std::env::temp_dir().join(format!(
        "tg-calibration-bad-{}-{}.safetensors",
        std::process::id(),
        rand_name()
    ));
    std::fs::write(&path, bytes).unwrap();
    let err = AnyBiasModel::load(&path).unwrap_err();
    std::fs::remove_file(&path).unwrap();
    assert!(
        err.to_string().contains(path.to_str().unwrap()),
        "error does not name the file: {err}"
    );
    err
}

fn rand_name() -> u64 {
    use std::sync::atomic::{AtomicU64, Ordering};
    static N: AtomicU64 = AtomicU64::new(0);
    N.fetch_add(1, Ordering::Relaxed)
}

#[test]
fn every_kind_round_trips_exactly_through_bytes_and_files() {
    for kind in BiasKind::ALL {
        let (model, va) = trained(kind);
        let before = predictions(&model, &va);
        let back = AnyBiasModel::from_bytes(&model.to_bytes().unwrap()).unwrap();
        assert_eq!(back.kind(), kind);
        assert_eq!(back.residual_std(), model.residual_std());
        assert_eq!(back.joint_names(), model.joint_names());
        assert_eq!(back.direction(), model.direction());
        assert_eq!(
            predictions(&back, &va),
            before,
            "{kind}: predictions changed"
        );
        let path: PathBuf = std::env::temp_dir().join(format!(
            "tg-calibration-{}-{kind}.safetensors",
            std::process::id()
        ));
        model.save(&path).unwrap();
        let loaded = AnyBiasModel::load(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        assert_eq!(predictions(&loaded, &va), before, "{kind}: file round trip");
    }
}

#[test]
fn f32_files_load_with_the_f32_rounded_weights() {
    let (model, va) = trained(BiasKind::FullStateMlp);
    let bytes = model.to_bytes_as(TensorDtype::F32).unwrap();
    assert!(parts(&bytes).tensors.iter().all(|t| t.1 == Dtype::F32));
    let back = AnyBiasModel::from_bytes(&bytes).unwrap();
    let (AnyBiasModel::FullStateMlp(a), AnyBiasModel::FullStateMlp(b)) = (&model, &back) else {
        panic!()
    };
    for (x, y) in a.net().mlp.params().iter().zip(b.net().mlp.params()) {
        assert_eq!(*y, f64::from(*x as f32));
    }
    // f32 weights predict within f32 precision of the f64 model.
    let (m64, m32) = (model.clone(), back);
    let (mut o1, mut o2) = ([0.0; 6], [0.0; 6]);
    // One workspace serves both: the f32 file gives a model of the same shape.
    let mut ws = m64.workspace();
    m64.predict(va.q_row(3), va.qd_row(3), &mut ws, &mut o1);
    m32.predict(va.q_row(3), va.qd_row(3), &mut ws, &mut o2);
    for j in 0..6 {
        assert!((o1[j] - o2[j]).abs() < 1e-4 * (1.0 + o1[j].abs()));
    }
}

/// A file written the way FORMAT.md tells a PyTorch user to write one (f32 tensors from a
/// `state_dict`, metadata by hand) loads and computes the documented function.
#[test]
fn a_hand_written_pytorch_style_paper_file_loads_and_computes_the_documented_formula() {
    let f32s = |v: &[f32]| -> Vec<u8> { v.iter().flat_map(|x| x.to_le_bytes()).collect() };
    let mut tensors = vec![];
    // One joint: Linear(2, 2), ReLU, Linear(2, 1).
    let spec: [(&str, Vec<usize>, Vec<f32>); 8] = [
        ("joint0.0.weight", vec![2, 2], vec![1.0, 0.0, 0.0, -1.0]),
        ("joint0.0.bias", vec![2], vec![0.0, 0.5]),
        ("joint0.2.weight", vec![1, 2], vec![2.0, 3.0]),
        ("joint0.2.bias", vec![1], vec![0.25]),
        ("joint0.input_mean", vec![2], vec![1.0, 0.0]),
        ("joint0.input_std", vec![2], vec![2.0, 1.0]),
        ("joint0.output_mean", vec![1], vec![10.0]),
        ("joint0.output_std", vec![1], vec![0.5]),
    ];
    for (name, shape, data) in &spec {
        tensors.push((name.to_string(), Dtype::F32, shape.clone(), f32s(data)));
    }
    let meta: HashMap<String, String> = [
        ("format", "tactile-grasp-bias"),
        ("format_version", "1"),
        ("kind", "paper-mlp"),
        ("dof", "1"),
        ("layers", "[2, 2, 1]"),
        ("activation", "relu"),
        ("features", "q_dir"),
        ("direction", r#"{"kind": "deadband", "eps": 0.0}"#),
        ("residual_std", "[0.1]"),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v.to_string()))
    .collect();
    let bytes = Parts { tensors, meta }.bytes();
    let model = AnyBiasModel::from_bytes(&bytes).unwrap();
    // x = (q, dir) = (3, -1): normalised (1, -1); hidden relu(1, 1.5); out 2 + 4.5 + 0.25.
    let mut out = [0.0];
    model.predict(&[3.0], &[-0.2], &mut model.workspace(), &mut out);
    assert_eq!(out[0], 6.75 * 0.5 + 10.0);
    assert_eq!(model.residual_std(), &[0.1]);
}

#[test]
fn bad_files_are_typed_errors_naming_file_and_tensor() {
    let (model, _) = trained(BiasKind::PaperMlp);
    let good = model.to_bytes().unwrap();

    let mut p = parts(&good);
    p.tensors.retain(|t| t.0 != "joint3.2.weight");
    match load_err(&p.bytes()) {
        CalibrationError::MissingTensor { tensor, .. } => assert_eq!(tensor, "joint3.2.weight"),
        e => panic!("missing tensor: {e}"),
    }

    // joint1.2 is the 32 x 32 hidden layer of joint 1's Sequential (index 1 is the ReLU).
    let mut p = parts(&good);
    let t = p.tensor("joint1.2.weight");
    t.2 = vec![32, 16];
    t.3 = vec![0; 32 * 16 * 8];
    match load_err(&p.bytes()) {
        CalibrationError::ShapeMismatch {
            tensor,
            expected,
            actual,
            ..
        } => assert_eq!(
            (tensor.as_str(), expected, actual),
            ("joint1.2.weight", vec![32, 32], vec![32, 16])
        ),
        e => panic!("shape: {e}"),
    }

    // One joint too few for the dof in the metadata.
    let mut p = parts(&good);
    p.meta.insert("dof".into(), "7".into());
    p.meta
        .insert("residual_std".into(), "[0, 0, 0, 0, 0, 0, 0]".into());
    p.meta.remove("joint_names");
    // The file stores its (6-joint) robot, which is checked before the tensors.
    assert!(matches!(
        load_err(&p.bytes()),
        CalibrationError::RobotMismatch { .. }
    ));
    // Without it (as files written before networks stored one), the tensors are.
    for key in ["robot", "gravity", "base_link", "tip_link", "robot_name"] {
        p.meta.remove(key);
    }
    match load_err(&p.bytes()) {
        CalibrationError::MissingTensor { tensor, .. } => assert_eq!(tensor, "joint6.0.weight"),
        e => panic!("dof: {e}"),
    }
}

#[test]
fn wrong_shape_unknown_version_dtype_and_non_finite_weights() {
    let (model, _) = trained(BiasKind::FullStateMlp);
    let good = model.to_bytes().unwrap();

    let mut p = parts(&good);
    let t = p.tensor("2.weight");
    t.2 = vec![64, 32];
    t.3 = vec![0; 64 * 32 * 8];
    match load_err(&p.bytes()) {
        CalibrationError::ShapeMismatch {
            tensor,
            expected,
            actual,
            ..
        } => {
            assert_eq!(tensor, "2.weight");
            assert_eq!((expected, actual), (vec![64, 64], vec![64, 32]));
        }
        e => panic!("shape: {e}"),
    }

    let mut p = parts(&good);
    p.meta.insert("format_version".into(), "2".into());
    match load_err(&p.bytes()) {
        CalibrationError::UnsupportedVersion { found, .. } => assert_eq!(found, "2"),
        e => panic!("version: {e}"),
    }

    let mut p = parts(&good);
    let t = p.tensor("0.bias");
    t.1 = Dtype::F16;
    t.3.truncate(64 * 2);
    match load_err(&p.bytes()) {
        CalibrationError::UnsupportedDtype { tensor, dtype, .. } => {
            assert_eq!((tensor.as_str(), dtype.as_str()), ("0.bias", "F16"))
        }
        e => panic!("dtype: {e}"),
    }

    let mut p = parts(&good);
    p.tensor("4.weight").3[8..16].copy_from_slice(&f64::NAN.to_le_bytes());
    match load_err(&p.bytes()) {
        CalibrationError::InvalidTensorValue { tensor, index, .. } => {
            assert_eq!((tensor.as_str(), index), ("4.weight", 1))
        }
        e => panic!("nan: {e}"),
    }

    let mut p = parts(&good);
    p.tensor("input_std").3[..8].copy_from_slice(&0.0f64.to_le_bytes());
    match load_err(&p.bytes()) {
        CalibrationError::InvalidTensorValue { tensor, .. } => assert_eq!(tensor, "input_std"),
        e => panic!("std: {e}"),
    }

    // An extra layer the metadata does not declare.
    let mut p = parts(&good);
    p.tensors
        .push(("6.weight".into(), Dtype::F64, vec![6, 6], vec![0; 36 * 8]));
    match load_err(&p.bytes()) {
        CalibrationError::UnexpectedTensor { tensor, .. } => assert_eq!(tensor, "6.weight"),
        e => panic!("extra: {e}"),
    }

    // Metadata that disagrees with the weights.
    let mut p = parts(&good);
    p.meta.insert("layers".into(), "[18, 32, 6]".into());
    assert!(matches!(
        load_err(&p.bytes()),
        CalibrationError::ShapeMismatch { .. }
    ));
    let mut p = parts(&good);
    p.meta.insert("features".into(), "q_dir".into());
    assert!(
        matches!(load_err(&p.bytes()), CalibrationError::BadMetadata { ref key, .. } if key == "features")
    );
    let mut p = parts(&good);
    p.meta.remove("kind");
    assert!(
        matches!(load_err(&p.bytes()), CalibrationError::BadMetadata { ref key, .. } if key == "kind")
    );
    let mut p = parts(&good);
    p.meta.insert("format".into(), "something-else".into());
    assert!(
        matches!(load_err(&p.bytes()), CalibrationError::BadMetadata { ref key, .. } if key == "format")
    );
    let mut p = parts(&good);
    p.meta
        .insert("direction".into(), r#"{"kind": "tanh", "eps": -1}"#.into());
    assert!(
        matches!(load_err(&p.bytes()), CalibrationError::BadMetadata { ref key, .. } if key == "direction")
    );

    // Not safetensors at all, or cut short.
    assert!(matches!(
        load_err(b"not a model"),
        CalibrationError::Safetensors { .. }
    ));
    assert!(matches!(
        load_err(&good[..good.len() - 9]),
        CalibrationError::Safetensors { .. }
    ));
    let err = AnyBiasModel::load("/nonexistent/model.safetensors").unwrap_err();
    assert!(
        matches!(&err, CalibrationError::InputFile(f) if f.io_error().is_some()),
        "{err}"
    );
    assert_eq!(err.category(), "io");
}

#[test]
fn model_based_files_rebuild_their_robot() {
    let (model, va) = trained(BiasKind::ModelBased);
    let AnyBiasModel::ModelBased(m) = &model else {
        panic!()
    };
    assert_eq!(m.source(), &tg_calibration::RobotSource::BundledMico);
    let bytes = model.to_bytes().unwrap();
    assert_eq!(parts(&bytes).meta["robot"], "bundled-mico");

    // An embedded URDF rebuilds the same robot.
    let with_urdf: AnyBiasModel = m
        .clone()
        .with_source(tg_calibration::RobotSource::Urdf {
            urdf: mico::URDF.into(),
            base_link: m.robot().base_link().into(),
            tip_link: m.robot().tip_link().into(),
        })
        .into();
    let back = AnyBiasModel::from_bytes(&with_urdf.to_bytes().unwrap()).unwrap();
    let orig = model.clone();
    assert_eq!(predictions(&back, &va), predictions(&orig, &va));

    // An external robot must be passed in, and must match the joints in the file.
    let external: AnyBiasModel = m
        .clone()
        .with_source(tg_calibration::RobotSource::External)
        .into();
    let bytes = external.to_bytes().unwrap();
    let err = AnyBiasModel::from_bytes(&bytes).unwrap_err();
    assert!(
        matches!(err, CalibrationError::RobotRequired { .. }),
        "{err}"
    );
    let with = AnyBiasModel::from_bytes_with_robot(&bytes, m.robot()).unwrap();
    assert_eq!(predictions(&with, &va), predictions(&orig, &va));
    let mut p = parts(&bytes);
    p.meta
        .insert("joint_names".into(), r#"["a","b","c","d","e","f"]"#.into());
    let err = AnyBiasModel::from_bytes_with_robot(&p.bytes(), m.robot()).unwrap_err();
    assert!(
        matches!(err, CalibrationError::RobotMismatch { .. }),
        "{err}"
    );
}
