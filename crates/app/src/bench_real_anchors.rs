//! The published figures the real-data benchmark is read against, in one place: the real logs'
//! README, which computed them with the published models (numpy/Pinocchio). They are quoted,
//! never measured here; `bench_real.json` and the printed table label them `published`.

use serde::Serialize;

/// One published figure.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Anchor {
    /// The model, as published.
    pub model: &'static str,
    /// The data it was scored on.
    pub data: &'static str,
    /// Per joint, torque RMS, N m (when published).
    pub torque_rms_nm: Option<&'static [f64]>,
    /// Per joint, nMSE (when published).
    pub nmse: Option<&'static [f64]>,
    /// RMS of the hand force in free motion, N (when published).
    pub hand_force_rms_n: Option<f64>,
    /// Always "published": where the figure comes from.
    pub provenance: &'static str,
    /// The source, in words.
    pub source: &'static str,
}

/// Where every anchor comes from.
const README: &str = "the real logs' README (figures of the published models, computed with \
                      numpy/Pinocchio; Franka q̈ from a 41-sample Savitzky-Golay derivative)";
/// Gaz et al.'s own paper.
const GAZ: &str = "Gaz et al., IEEE RA-L 4(4) 2019: MSE on their 10 validation trajectories \
                   (not in this log), as RMS";

/// The published anchors (the real logs' README).
pub const ANCHORS: &[Anchor] = &[
    Anchor {
        model: "Panda URDF of example-robot-data, rigid-body dynamics (RNEA)",
        data: "franka: last 20 % (t >= 16.8 s)",
        torque_rms_nm: Some(&[1.244, 4.062, 1.702, 3.658, 0.693, 0.599, 0.275]),
        nmse: None,
        hand_force_rms_n: Some(10.3),
        provenance: "published",
        source: README,
    },
    Anchor {
        model: "Gaz et al.'s identified model (their dynamic parameters and friction)",
        data: "franka: last 20 % (t >= 16.8 s)",
        torque_rms_nm: Some(&[0.743, 1.703, 0.738, 0.983, 0.142, 0.149, 0.065]),
        nmse: None,
        hand_force_rms_n: Some(4.1),
        provenance: "published",
        source: README,
    },
    Anchor {
        model: "Gaz et al.'s identified model plus a per-joint offset fitted on the first 80 %",
        data: "franka: last 20 % (t >= 16.8 s)",
        torque_rms_nm: Some(&[0.733, 1.637, 0.740, 0.982, 0.142, 0.138, 0.065]),
        nmse: None,
        hand_force_rms_n: Some(3.9),
        provenance: "published",
        source: README,
    },
    Anchor {
        model: "Gaz et al.'s identified model, as published",
        data: "franka: their 10 validation trajectories",
        torque_rms_nm: Some(&[0.64, 1.01, 0.77, 0.65, 0.42, 0.20, 0.16]),
        nmse: None,
        hand_force_rms_n: None,
        provenance: "published",
        source: GAZ,
    },
    Anchor {
        model: "KUKA nominal URDF (kuka_lwr4.urdf), RNEA with the logged accelerations",
        data: "kuka: run 2",
        torque_rms_nm: Some(&[1.28, 1.70, 0.78, 0.83, 1.16, 0.89, 0.30]),
        nmse: None,
        hand_force_rms_n: None,
        provenance: "published",
        source: README,
    },
    Anchor {
        model:
            "KUKA identified URDF of FloBaRoID (kuka_lwr4_identified.urdf, inertials only), RNEA",
        data: "kuka: run 2",
        torque_rms_nm: Some(&[1.25, 0.52, 0.61, 0.55, 1.30, 0.79, 0.31]),
        nmse: None,
        hand_force_rms_n: None,
        provenance: "published",
        source: README,
    },
    Anchor {
        model: "the KUKA sensors' non-repeatability (run 2 against run 1)",
        data: "kuka: run 2 against run 1",
        torque_rms_nm: None,
        nmse: Some(&[0.044, 0.0001, 0.007, 0.0004, 0.011, 0.014, 0.003]),
        hand_force_rms_n: None,
        provenance: "published",
        source: README,
    },
];
