//! The residual-mlp kind: it beats its physics baseline on a bias the baseline cannot express,
//! its sigma is calibrated on data of known noise and grows away from the training data,
//! training is bit-reproducible, bad settings are typed errors, and its files round-trip
//! exactly and reject metadata that disagrees with the tensors.

mod common;

use common::{parts, rebuild, Parts, Tensor};
use safetensors::tensor::Dtype;
use tg_calibration::{
    evaluate, AnyBiasModel, BiasKind, BiasModel, CalibrationError, FreeMotionDataset, TrainConfig,
};
use tg_kinematics::Robot;
use tg_test_support::synthetic::{free_motion, SyntheticBias};
use tg_test_support::training::train_to_end;

const NOISE: f64 = 0.05;

/// Synthetic Mico free motion (Gaussian noise of std `NOISE`, a friction ripple sin 2q dir(qd)
/// that no baseline term expresses) plus two terms of the simulator's sensor model: the once-per-turn
/// eccentricity a sin(q + phi) and the asymmetric Coulomb branch 0.5 (F+ - F-) |tanh(qd/0.01)|,
/// which the extended baseline fits and the classic one could not.
/// Sampled every `dt` s: a coarse `dt` covers more of the configuration space per sample.
fn sim_like(samples: usize, dt: f64, seed: u64) -> (Robot, FreeMotionDataset) {
    let robot = Robot::mico();
    let bias = SyntheticBias {
        noise_std: NOISE,
        ..SyntheticBias::mico_like()
    };
    let base = free_motion(&robot, &bias, samples, dt, seed).unwrap();
    let ecc = [0.12, 0.25, 0.18, 0.05, 0.05, 0.03];
    let phase = [0.3, 1.9, -0.8, 2.4, -2.0, 0.9];
    let half_diff = [0.04, 0.05, 0.025, 0.01, 0.015, 0.005];
    let mut tau = base.tau().to_vec();
    for k in 0..base.len() {
        let (q, qd) = (base.q_row(k), base.qd_row(k));
        for j in 0..6 {
            tau[k * 6 + j] +=
                ecc[j] * (q[j] + phase[j]).sin() + half_diff[j] * (qd[j] / 0.01).tanh().abs();
        }
    }
    let data = FreeMotionDataset::from_columns(
        6,
        base.t().to_vec(),
        base.q().to_vec(),
        base.qd().to_vec(),
        tau,
    )
    .unwrap();
    (robot, data)
}

fn fit(
    kind: BiasKind,
    tr: &FreeMotionDataset,
    va: &FreeMotionDataset,
    robot: &Robot,
    cfg: &TrainConfig,
) -> AnyBiasModel {
    fit_with_report(kind, tr, va, robot, cfg).0
}

fn fit_with_report(
    kind: BiasKind,
    tr: &FreeMotionDataset,
    va: &FreeMotionDataset,
    robot: &Robot,
    cfg: &TrainConfig,
) -> (AnyBiasModel, tg_calibration::TrainReport) {
    train_to_end(kind, tr, va, cfg, Some(robot)).unwrap()
}

/// Per joint, the RMS error above the noise floor: sqrt(max(0, rmse^2 - noise^2)).
fn excess(rmse: &[f64]) -> Vec<f64> {
    rmse.iter()
        .map(|r| (r * r - NOISE * NOISE).max(0.0).sqrt())
        .collect()
}

#[test]
fn residual_model_removes_most_of_what_the_baseline_leaves() {
    let (robot, data) = sim_like(40_000, 0.025, 31);
    let (tr, rest) = data.split(0.4, 500, 3).unwrap();
    let (va, test) = rest.split(0.5, 500, 4).unwrap();
    let cfg = TrainConfig::default();
    let base = fit(BiasKind::ModelBased, &tr, &va, &robot, &cfg);
    let res = fit(BiasKind::ResidualMlp, &tr, &va, &robot, &cfg);
    // Scored as trained, on the quasi-static torque.
    let test = test.without_inertia(&robot).unwrap();
    let eb = evaluate(&base, &test, Some(&robot)).unwrap();
    let er = evaluate(&res, &test, Some(&robot)).unwrap();
    let (xb, xr) = (excess(&eb.residual_rmse), excess(&er.residual_rmse));
    eprintln!(
        "baseline rmse {:?}\nresidual rmse {:?}",
        eb.residual_rmse, er.residual_rmse
    );
    eprintln!("baseline excess {xb:?}\nresidual excess {xr:?}");
    // The stated factor: the error above the noise floor, summed over joints, at least halves
    // (the baseline leaves 0.03-0.14 N m above the noise per joint).
    let (sb, sr): (f64, f64) = (xb.iter().sum(), xr.iter().sum());
    assert!(sr * 2.0 < sb, "excess {sr} vs baseline {sb}");
    for j in 0..6 {
        assert!(
            er.residual_rmse[j] < eb.residual_rmse[j],
            "joint {j}: {} vs {}",
            er.residual_rmse[j],
            eb.residual_rmse[j]
        );
    }
    let (fb, fr) = (
        eb.residual_wrench.unwrap().force_rms,
        er.residual_wrench.unwrap().force_rms,
    );
    eprintln!("hand force rms: baseline {fb:.4} N, residual {fr:.4} N");
    assert!(fr < fb);
}

#[test]
fn sigma_coverage_is_calibrated_on_data_with_known_noise() {
    let (robot, data) = sim_like(40_000, 0.025, 32);
    let (tr, rest) = data.split(0.4, 500, 5).unwrap();
    let (va, test) = rest.split(0.5, 500, 6).unwrap();
    let model = fit(
        BiasKind::ResidualMlp,
        &tr,
        &va,
        &robot,
        &TrainConfig::default(),
    );
    let AnyBiasModel::ResidualMlp(m) = &model else {
        panic!("not a residual model");
    };
    let aleatoric = m.aleatoric_std().to_vec();
    let test = test.without_inertia(&robot).unwrap();
    let e = evaluate(&model, &test, Some(&robot)).unwrap();
    eprintln!("aleatoric {aleatoric:?}");
    eprintln!("coverage 1 sigma {:?}", e.coverage_1sigma);
    eprintln!("coverage 2 sigma {:?}", e.coverage_2sigma);
    eprintln!(
        "force coverage {:?} {:?}",
        e.force_coverage_1sigma, e.force_coverage_2sigma
    );
    // The noise is the irreducible part: the aleatoric estimate must find it, plus what is left
    // of the systematic misfit (charged to the aleatoric term, see `calibrate_uncertainty`).
    for (j, a) in aleatoric.iter().enumerate() {
        assert!(
            (0.8 * NOISE..1.5 * NOISE).contains(a),
            "joint {j}: aleatoric {a}"
        );
    }
    // The band at 1 sigma reaches 0.80: the aleatoric part is estimated on the validation
    // blocks, and test blocks that the model happens to fit better are over-covered (joint 2
    // of this data: 77 % at 1 sigma, 97 % at 2).
    for j in 0..6 {
        let (c1, c2) = (e.coverage_1sigma[j], e.coverage_2sigma[j]);
        assert!(
            (0.60..=0.80).contains(&c1),
            "joint {j}: 1 sigma coverage {c1}"
        );
        assert!(
            (0.92..=0.98).contains(&c2),
            "joint {j}: 2 sigma coverage {c2}"
        );
    }
    let (f1, f2) = (
        e.force_coverage_1sigma.unwrap(),
        e.force_coverage_2sigma.unwrap(),
    );
    for a in 0..3 {
        assert!((0.60..=0.76).contains(&f1[a]), "force axis {a}: {}", f1[a]);
        assert!((0.92..=0.98).contains(&f2[a]), "force axis {a}: {}", f2[a]);
    }
    // A model that reports sigma = 0 covers nothing: the measure can fail.
    let none = fit(BiasKind::None, &tr, &va, &robot, &TrainConfig::default());
    let zero = AnyBiasModel::from(tg_calibration::NoBias::new(vec![0.0; 6]));
    let ez = evaluate(&zero, &test, None).unwrap();
    assert!(ez.coverage_1sigma.iter().all(|c| *c < 0.01));
    let en = evaluate(&none, &test, None).unwrap();
    assert_eq!(en.coverage_1sigma.len(), 6);
}

/// The members' spread: the predictive variance minus the aleatoric part.
fn mean_epistemic(model: &AnyBiasModel, data: &FreeMotionDataset) -> f64 {
    let AnyBiasModel::ResidualMlp(m) = model else {
        panic!("not a residual model");
    };
    let a: Vec<f64> = m.aleatoric_std().to_vec();
    let (mut b, mut s) = ([0.0; 6], [0.0; 6]);
    let mut sum = 0.0;
    let mut ws = m.workspace();
    for k in 0..data.len() {
        m.predict_with_std(data.q_row(k), data.qd_row(k), &mut ws, &mut b, &mut s);
        for j in 0..6 {
            sum += (s[j] * s[j] - a[j] * a[j]).max(0.0);
        }
    }
    (sum / (6 * data.len()) as f64).sqrt()
}

#[test]
fn ensemble_sigma_is_larger_far_from_the_training_data() {
    let (robot, data) = sim_like(16_000, 0.05, 33);
    let (tr, far) = data.split_far(0.15).unwrap();
    let model = fit(
        BiasKind::ResidualMlp,
        &tr,
        &far,
        &robot,
        &TrainConfig::default(),
    );
    let (on, off) = (mean_epistemic(&model, &tr), mean_epistemic(&model, &far));
    eprintln!("epistemic sigma: training data {on:.4}, far data {off:.4}");
    assert!(off > 1.5 * on, "far {off} vs training {on}");
    // And the total sigma, what the estimator uses, is larger too.
    let (b, mut s_on, mut s_off) = (&mut [0.0; 6], 0.0, 0.0);
    let mut s = [0.0; 6];
    let mut ws = model.workspace();
    for k in 0..tr.len() {
        model.predict_with_std(tr.q_row(k), tr.qd_row(k), &mut ws, b, &mut s);
        s_on += s.iter().sum::<f64>() / tr.len() as f64;
    }
    for k in 0..far.len() {
        model.predict_with_std(far.q_row(k), far.qd_row(k), &mut ws, b, &mut s);
        s_off += s.iter().sum::<f64>() / far.len() as f64;
    }
    assert!(s_off > s_on, "{s_off} vs {s_on}");
}

fn small_cfg(seed: u64) -> TrainConfig {
    TrainConfig {
        seed,
        residual_epochs: 3,
        residual_members: 3,
        residual_hidden: vec![8],
        ..TrainConfig::default()
    }
}

#[test]
fn training_is_bit_reproducible_for_a_seed() {
    let (robot, data) = sim_like(3000, 0.01, 34);
    let (tr, va) = data.split(0.25, 100, 0).unwrap();
    let a = fit(BiasKind::ResidualMlp, &tr, &va, &robot, &small_cfg(7));
    let b = fit(BiasKind::ResidualMlp, &tr, &va, &robot, &small_cfg(7));
    let c = fit(BiasKind::ResidualMlp, &tr, &va, &robot, &small_cfg(8));
    // (Not the file bytes: the metadata map's order is not fixed.)
    let (pa, pb, pc) = (bits(&a, &va), bits(&b, &va), bits(&c, &va));
    assert!(pa == pb, "same seed, different predictions");
    assert!(pa != pc, "different seeds, same predictions");
    assert_eq!(a.residual_std(), b.residual_std());
    // Member k is seeded with seed + k: seed 8's first member is seed 7's second.
    let (AnyBiasModel::ResidualMlp(a), AnyBiasModel::ResidualMlp(c)) = (&a, &c) else {
        panic!("not residual models");
    };
    assert_eq!(a.members()[1].params(), c.members()[0].params());
    assert_ne!(a.members()[0].params(), a.members()[1].params());
}

#[test]
fn bad_residual_settings_are_typed_errors_naming_the_field() {
    let (robot, data) = sim_like(600, 0.01, 35);
    let (tr, va) = data.split(0.25, 50, 0).unwrap();
    let cases: [(&str, TrainConfig); 5] = [
        (
            "residual_members",
            TrainConfig {
                residual_members: 1,
                ..TrainConfig::default()
            },
        ),
        (
            "residual_members",
            TrainConfig {
                residual_members: 0,
                ..TrainConfig::default()
            },
        ),
        (
            "residual_epochs",
            TrainConfig {
                residual_epochs: 0,
                ..TrainConfig::default()
            },
        ),
        (
            "residual_batch_size",
            TrainConfig {
                residual_batch_size: 0,
                ..TrainConfig::default()
            },
        ),
        (
            "residual_hidden",
            TrainConfig {
                residual_hidden: vec![8, 0],
                ..TrainConfig::default()
            },
        ),
    ];
    for (field, cfg) in cases {
        let err = train_to_end(BiasKind::ResidualMlp, &tr, &va, &cfg, Some(&robot)).unwrap_err();
        match err {
            CalibrationError::InvalidConfig { field: f, .. } => assert_eq!(f, field),
            other => panic!("{field}: {other}"),
        }
    }
    let err = train_to_end(BiasKind::ResidualMlp, &tr, &va, &small_cfg(0), None).unwrap_err();
    assert!(
        matches!(
            err,
            CalibrationError::RobotRequired {
                kind: "residual-mlp",
                ..
            }
        ),
        "{err}"
    );
    let cfg: TrainConfig = toml::from_str("residual_members = 3\nresidual_hidden = [16]").unwrap();
    assert_eq!(
        (cfg.residual_members, cfg.residual_hidden.clone()),
        (3, vec![16])
    );
    assert_eq!(TrainConfig::default().residual_members, 5);
    assert_eq!(
        "residual-mlp".parse::<BiasKind>().unwrap(),
        BiasKind::ResidualMlp
    );
    let msg = "nonsense".parse::<BiasKind>().unwrap_err().to_string();
    assert!(msg.contains("residual-mlp"), "{msg}");
}

/// Bits of predict_with_std (bias and sigma) over `data`.
fn bits(model: &AnyBiasModel, data: &FreeMotionDataset) -> Vec<u64> {
    let (mut b, mut s) = ([0.0; 6], [0.0; 6]);
    let mut out = vec![];
    let mut ws = model.workspace();
    for k in 0..data.len() {
        model.predict_with_std(data.q_row(k), data.qd_row(k), &mut ws, &mut b, &mut s);
        out.extend(b.iter().chain(&s).map(|v| v.to_bits()));
        let mut p = [0.0; 6];
        model.predict(data.q_row(k), data.qd_row(k), &mut ws, &mut p);
        assert_eq!(p, b, "predict and predict_with_std disagree");
    }
    out
}

#[test]
fn files_round_trip_exactly_and_disagreeing_metadata_names_the_tensor() {
    let (robot, data) = sim_like(2000, 0.01, 36);
    let (tr, va) = data.split(0.25, 100, 0).unwrap();
    let model = fit(BiasKind::ResidualMlp, &tr, &va, &robot, &small_cfg(1));
    let bytes = model.to_bytes().unwrap();
    let back = AnyBiasModel::from_bytes(&bytes).unwrap();
    assert_eq!(back.kind(), BiasKind::ResidualMlp);
    assert_eq!(back.residual_std(), model.residual_std());
    assert_eq!(bits(&back, &va), bits(&model, &va));

    let Parts { tensors, meta } = parts(&bytes);
    let names: Vec<&str> = tensors.iter().map(|t| t.0.as_str()).collect();
    for name in [
        "members.0.0.weight",
        "members.2.2.bias",
        "input_mean",
        "output_std",
        "baseline.gravity_scale",
        "baseline.viscous",
        "baseline.coulomb_asymmetry",
        "baseline.eccentricity_cos",
    ] {
        assert!(names.contains(&name), "{name} missing from {names:?}");
    }
    assert_eq!(meta["kind"], "residual-mlp");
    assert_eq!(meta["members"], "3");
    assert_eq!(meta["layers"], "[30,8,6]");

    // Metadata says 4 members, the file holds 3.
    let mut m = meta.clone();
    m.insert("members".into(), "4".into());
    match AnyBiasModel::from_bytes(&rebuild(&tensors, &m)).unwrap_err() {
        CalibrationError::MissingTensor { tensor, .. } => assert_eq!(tensor, "members.3.0.weight"),
        other => panic!("{other}"),
    }
    // Metadata says 2 members: the third is unexplained.
    m.insert("members".into(), "2".into());
    match AnyBiasModel::from_bytes(&rebuild(&tensors, &m)).unwrap_err() {
        CalibrationError::UnexpectedTensor { tensor, .. } => {
            assert!(tensor.starts_with("members.2."), "{tensor}")
        }
        other => panic!("{other}"),
    }
    // Metadata says hidden width 9.
    let mut m = meta.clone();
    m.insert("layers".into(), "[30,9,6]".into());
    match AnyBiasModel::from_bytes(&rebuild(&tensors, &m)).unwrap_err() {
        CalibrationError::ShapeMismatch { tensor, .. } => assert_eq!(tensor, "members.0.0.weight"),
        other => panic!("{other}"),
    }
    // Inputs that are not 5 n.
    m.insert("layers".into(), "[18,8,6]".into());
    match AnyBiasModel::from_bytes(&rebuild(&tensors, &m)).unwrap_err() {
        CalibrationError::BadMetadata { key, .. } => assert_eq!(key, "layers"),
        other => panic!("{other}"),
    }
    // A baseline tensor missing.
    let fewer: Vec<Tensor> = tensors
        .iter()
        .filter(|t| t.0 != "baseline.coulomb")
        .cloned()
        .collect();
    match AnyBiasModel::from_bytes(&rebuild(&fewer, &meta)).unwrap_err() {
        CalibrationError::MissingTensor { tensor, .. } => assert_eq!(tensor, "baseline.coulomb"),
        other => panic!("{other}"),
    }
    // The shared normalisation with a wrong length.
    let mut wrong = tensors.clone();
    let t = wrong.iter_mut().find(|t| t.0 == "input_std").unwrap();
    t.2 = vec![29];
    t.3.truncate(29 * 8);
    match AnyBiasModel::from_bytes(&rebuild(&wrong, &meta)).unwrap_err() {
        CalibrationError::ShapeMismatch { tensor, .. } => assert_eq!(tensor, "input_std"),
        other => panic!("{other}"),
    }
    // The minimal metadata a PyTorch exporter writes (model_format.py) loads the same model.
    let mut m = meta.clone();
    for key in ["base_link", "tip_link", "created_by", "joint_names"] {
        m.remove(key);
    }
    let minimal = AnyBiasModel::from_bytes(&rebuild(&tensors, &m)).unwrap();
    assert_eq!(bits(&minimal, &va), bits(&model, &va));
    // Without aleatoric_std the whole residual std is taken as noise.
    let mut m = meta.clone();
    m.remove("aleatoric_std");
    let AnyBiasModel::ResidualMlp(r) = AnyBiasModel::from_bytes(&rebuild(&tensors, &m)).unwrap()
    else {
        panic!("not residual");
    };
    assert_eq!(r.aleatoric_std(), model.residual_std());
}

#[test]
fn prediction_is_the_documented_formula_for_one_and_two_hidden_layers() {
    let (robot, data) = sim_like(1500, 0.02, 37);
    let (tr, va) = data.split(0.25, 100, 0).unwrap();
    for hidden in [vec![8], vec![8, 5]] {
        let cfg = TrainConfig {
            residual_hidden: hidden.clone(),
            ..small_cfg(3)
        };
        let AnyBiasModel::ResidualMlp(model) = fit(BiasKind::ResidualMlp, &tr, &va, &robot, &cfg)
        else {
            panic!("not residual");
        };
        let baseline = model.baseline().clone();
        let dir = model.direction();
        let k = model.members().len() as f64;
        let mut scratch = vec![0.0; model.members()[0].scratch_len()];
        let (mut b, mut s, mut base) = ([0.0; 6], [0.0; 6], [0.0; 6]);
        for r in 0..va.len() {
            let (q, qd) = (va.q_row(r), va.qd_row(r));
            // FORMAT.md, written out: features, normalise, each member, mean and spread.
            let mut x = [0.0; 30];
            for j in 0..6 {
                let d = dir.apply(qd[j]);
                x[j] = q[j].sin();
                x[6 + j] = q[j].cos();
                x[12 + j] = d;
                x[18 + j] = d.abs();
                x[24 + j] = qd[j];
            }
            model.input().normalize(&mut x);
            let outs: Vec<[f64; 6]> = model
                .members()
                .iter()
                .map(|m| {
                    let mut y = [0.0; 6];
                    m.forward(&x, &mut y, &mut scratch).unwrap();
                    y
                })
                .collect();
            baseline.predict(q, qd, &mut baseline.workspace(), &mut base);
            model.predict_with_std(q, qd, &mut model.workspace(), &mut b, &mut s);
            for j in 0..6 {
                let mean = outs.iter().map(|o| o[j]).sum::<f64>() / k;
                let var = outs.iter().map(|o| (o[j] - mean).powi(2)).sum::<f64>() / (k - 1.0);
                let (os, om) = (model.output().std[j], model.output().mean[j]);
                let want = base[j] + mean * os + om;
                let a = model.aleatoric_std()[j];
                let want_s = (a * a + var * os * os).sqrt();
                assert!(
                    (b[j] - want).abs() < 1e-12,
                    "{hidden:?} joint {j}: {} vs {want}",
                    b[j]
                );
                assert!(
                    (s[j] - want_s).abs() < 1e-12,
                    "{hidden:?} joint {j}: {} vs {want_s}",
                    s[j]
                );
            }
        }
    }
}

#[test]
fn a_classic_four_term_baseline_file_reads_with_the_extended_terms_zero() {
    let (robot, data) = sim_like(3000, 0.02, 8);
    let (tr, va) = data.split(0.2, 100, 0).unwrap();
    let model = fit(BiasKind::ModelBased, &tr, &va, &robot, &small_cfg(1));
    let AnyBiasModel::ModelBased(mb) = &model else {
        panic!("wrong kind")
    };
    // The same parameters with the extended terms zeroed, as a classic file holds them.
    let p = mb.params();
    let classic = tg_calibration::PhysicalParams::classic(
        p.gravity_scale.clone(),
        p.offset.clone(),
        p.coulomb.clone(),
        p.viscous.clone(),
    );
    let want: AnyBiasModel = tg_calibration::ModelBasedBias::new(
        &robot,
        classic,
        mb.direction(),
        model.residual_std().to_vec(),
    )
    .unwrap()
    .into();
    let Parts { tensors, mut meta } = parts(&model.to_bytes().unwrap());
    let extended = [
        "coulomb_asymmetry",
        "eccentricity_sin",
        "eccentricity_cos",
        "ripple_order",
        "ripple_sin",
        "ripple_cos",
    ];
    let kept: Vec<Tensor> = tensors
        .into_iter()
        .filter(|t| !extended.contains(&t.0.as_str()))
        .collect();
    meta.insert("features".into(), "gravity_offset_coulomb_viscous".into());
    let back = AnyBiasModel::from_bytes(&rebuild(&kept, &meta)).unwrap();
    assert_eq!(bits(&back, &va), bits(&want, &va));
    // The extended name without its tensors names the first one missing.
    meta.insert(
        "features".into(),
        "gravity_offset_coulomb_viscous_asymmetry_eccentricity".into(),
    );
    match AnyBiasModel::from_bytes(&rebuild(&kept, &meta)).unwrap_err() {
        CalibrationError::MissingTensor { tensor, .. } => assert_eq!(tensor, "coulomb_asymmetry"),
        other => panic!("{other}"),
    }
}

#[test]
fn a_baseline_file_written_before_the_gear_ripple_reads_without_it() {
    let (robot, data) = sim_like(3000, 0.02, 8);
    let (tr, va) = data.split(0.2, 100, 0).unwrap();
    let fitted = fit(BiasKind::ModelBased, &tr, &va, &robot, &small_cfg(1));
    let AnyBiasModel::ModelBased(mb) = &fitted else {
        panic!("wrong kind")
    };
    let model_with = |ripple: bool| -> AnyBiasModel {
        let mut p = mb.params().clone();
        if ripple {
            p.ripple_order = vec![4.0, 0.0, 5.0, 8.0, 0.0, 9.0];
            p.ripple_sin = vec![0.05, 0.0, -0.035, 0.018, 0.0, -0.015];
            p.ripple_cos = vec![0.0, 0.0, 0.049, 0.008, 0.0, 0.004];
        }
        tg_calibration::ModelBasedBias::new(
            &robot,
            p,
            mb.direction(),
            fitted.residual_std().to_vec(),
        )
        .unwrap()
        .into()
    };
    let (model, want) = (model_with(true), model_with(false));
    assert_ne!(bits(&model, &va), bits(&want, &va));
    let Parts { tensors, mut meta } = parts(&model.to_bytes().unwrap());
    assert_eq!(
        meta["features"],
        "gravity_offset_coulomb_viscous_asymmetry_eccentricity_ripple"
    );
    let kept: Vec<Tensor> = tensors
        .into_iter()
        .filter(|t| !t.0.starts_with("ripple_"))
        .collect();
    meta.insert(
        "features".into(),
        "gravity_offset_coulomb_viscous_asymmetry_eccentricity".into(),
    );
    let back = AnyBiasModel::from_bytes(&rebuild(&kept, &meta)).unwrap();
    assert_eq!(bits(&back, &va), bits(&want, &va));
    // A negative order is refused, naming the field.
    let Parts { mut tensors, meta } = parts(&model.to_bytes().unwrap());
    for t in tensors.iter_mut().filter(|t| t.0 == "ripple_order") {
        assert_eq!(t.1, Dtype::F64);
        t.3[16..24].copy_from_slice(&(-3.0f64).to_le_bytes());
    }
    match AnyBiasModel::from_bytes(&rebuild(&tensors, &meta)).unwrap_err() {
        CalibrationError::InvalidTensorValue { tensor, index, .. } => {
            assert_eq!((tensor.as_str(), index), ("ripple_order", 2));
        }
        other => panic!("{other}"),
    }
}

/// The residual's gain: data whose bias the baseline expresses exactly leave the members only
/// noise to fit, and the gain fitted on the holdout takes that correction (nearly) out, so the
/// residual model is no worse than its baseline on unseen data; a residual the baseline cannot
/// express keeps most of its gain.
#[test]
fn a_correction_the_holdout_does_not_confirm_is_shrunk_away() {
    let robot = Robot::mico();
    let cfg = TrainConfig::default();
    let exact = SyntheticBias {
        friction_direction: cfg.direction,
        friction_ripple: vec![0.0; 6],
        noise_std: NOISE,
        ..SyntheticBias::mico_like()
    };
    let data = free_motion(&robot, &exact, 40_000, 0.025, 36).unwrap();
    let (tr, rest) = data.split(0.4, 500, 7).unwrap();
    let (va, test) = rest.split(0.5, 500, 8).unwrap();
    let (res, report) = fit_with_report(BiasKind::ResidualMlp, &tr, &va, &robot, &cfg);
    let base = fit(BiasKind::ModelBased, &tr, &va, &robot, &cfg);
    let gain = report
        .residual_gain
        .expect("a residual model reports its gain");
    let test = test.without_inertia(&robot).unwrap();
    let (eb, er) = (
        evaluate(&base, &test, Some(&robot)).unwrap(),
        evaluate(&res, &test, Some(&robot)).unwrap(),
    );
    let (fb, fr) = (
        eb.residual_wrench.unwrap().force_rms,
        er.residual_wrench.unwrap().force_rms,
    );
    eprintln!("gain {gain:?}\nhand force rms: baseline {fb:.4} N, residual {fr:.4} N");
    assert!(gain.iter().all(|g| (0.0..=1.0).contains(g)));
    let mean_gain = gain.iter().sum::<f64>() / 6.0;
    assert!(mean_gain < 0.5, "mean gain {mean_gain} on pure noise");
    assert!(fr <= fb * 1.01, "residual {fr} N against baseline {fb} N");

    // The same pipeline on a residual the baseline cannot express (the friction ripple).
    let (robot, data) = sim_like(40_000, 0.025, 31);
    let (tr, rest) = data.split(0.4, 500, 3).unwrap();
    let (va, _) = rest.split(0.5, 500, 4).unwrap();
    let (_, report) = fit_with_report(BiasKind::ResidualMlp, &tr, &va, &robot, &cfg);
    let gain = report.residual_gain.unwrap();
    eprintln!("gain with a real residual {gain:?}");
    // Most of it: joint 6's ripple (0.05 N m) is as small as the noise, so its gain is lower.
    let mean_gain = gain.iter().sum::<f64>() / 6.0;
    assert!(mean_gain > 0.8 && gain.iter().all(|g| *g > 0.6), "{gain:?}");
}
