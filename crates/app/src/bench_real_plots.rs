//! The real-data benchmark's figures (feature `plots`): measured against predicted torque per
//! joint over the held-out time (the best kind and the physics baseline), and the learning
//! curve, drawn with [`crate::plots::profiles`].

use std::path::Path;

use tg_calibration::BiasKind;

use super::{anchors::ANCHORS, Arm, CurvePoint, Kept, BASELINE};
use crate::error::PipelineError;
use crate::evaluate::{predict_torques, Inertia};
use crate::plots::{profiles, Panel, Series};

/// Points per series in the SVG (the files are committed under docs/figures/).
const MAX_POINTS: usize = 400;

fn thinned(points: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    let stride = points.len().div_ceil(MAX_POINTS).max(1);
    points.into_iter().step_by(stride).collect()
}

fn series(label: String, points: Vec<(f64, f64)>, dashed: bool) -> Series {
    Series {
        label,
        points: thinned(points),
        dashed,
    }
}

/// Measured and predicted torque per joint on `arm`'s held-out data.
fn torques(path: &Path, arm: &Arm, kept: &Kept, best: BiasKind) -> Result<(), PipelineError> {
    let kinds: Vec<BiasKind> = if best == BASELINE {
        vec![BASELINE]
    } else {
        vec![BASELINE, best]
    };
    let n = arm.test.dof();
    let t = arm.test.t();
    let mut predicted = Vec::new();
    for kind in kinds {
        if let Some((_, _, model)) = kept.iter().find(|(a, k, _)| *a == arm.name && *k == kind) {
            predicted.push((
                kind,
                predict_torques(model, &arm.test, &arm.robot, Inertia::Mass)?.tau,
            ));
        }
    }
    let names: Vec<String> = match arm.test.joint_names() {
        Some(names) => names.to_vec(),
        None => (1..=n).map(|j| format!("joint {j}")).collect(),
    };
    let panels: Vec<Panel> = (0..n)
        .map(|j| {
            let column = |v: &[f64]| -> Vec<(f64, f64)> {
                t.iter()
                    .enumerate()
                    .map(|(k, t)| (*t, v[k * n + j]))
                    .collect()
            };
            let mut s = vec![series("measured".into(), column(arm.test.tau()), false)];
            s.extend(
                predicted
                    .iter()
                    .map(|(kind, tau)| series(kind.name().into(), column(tau), true)),
            );
            Panel {
                title: format!("{} ({})", names[j], arm.name),
                y_label: "torque [N m]".into(),
                series: s,
                references: Vec::new(),
                markers: Vec::new(),
            }
        })
        .collect();
    profiles(
        path,
        &panels,
        &format!(
            "{}: measured and predicted joint torque on the held-out data ({})",
            arm.name, arm.split
        ),
    )?;
    Ok(())
}

/// Mean torque RMS over joints against seconds of training data, per arm and kind, and the
/// Franka hand force.
fn learning_curve(path: &Path, curve: &[CurvePoint]) -> Result<(), PipelineError> {
    let mut panels = Vec::new();
    for (arm, what) in [
        ("franka", "torque"),
        ("franka", "force"),
        ("kuka", "torque"),
    ] {
        let mut kinds: Vec<&str> = Vec::new();
        for p in curve.iter().filter(|p| p.arm == arm) {
            if !kinds.contains(&p.kind.as_str()) {
                kinds.push(&p.kind);
            }
        }
        let series_of = |kind: &str| -> Series {
            let points = curve
                .iter()
                .filter(|p| p.arm == arm && p.kind == kind)
                .filter_map(|p| {
                    p.figures.as_ref().map(|f| {
                        let y = if what == "force" {
                            f.hand_force_rms_n
                        } else {
                            f.torque_rms_nm.iter().sum::<f64>() / f.torque_rms_nm.len() as f64
                        };
                        (p.seconds, y)
                    })
                })
                .collect();
            Series {
                label: kind.to_string(),
                points,
                dashed: false,
            }
        };
        // Gaz et al.'s identified model on the same held-out data (published).
        let references = if arm == "franka" {
            ANCHORS
                .get(1)
                .and_then(|a| {
                    let v = if what == "force" {
                        a.hand_force_rms_n?
                    } else {
                        let rms = a.torque_rms_nm?;
                        rms.iter().sum::<f64>() / rms.len() as f64
                    };
                    Some(vec![(v, "Gaz et al. identified (published)".to_string())])
                })
                .unwrap_or_default()
        } else {
            Vec::new()
        };
        panels.push(Panel {
            title: format!(
                "{arm}: {} on the held-out data against seconds of training data (x)",
                if what == "force" {
                    "hand force RMS in free motion"
                } else {
                    "torque RMS, mean over joints"
                }
            ),
            y_label: if what == "force" {
                "force [N]"
            } else {
                "torque [N m]"
            }
            .into(),
            series: kinds.iter().map(|k| series_of(k)).collect(),
            references,
            markers: Vec::new(),
        });
    }
    profiles(
        path,
        &panels,
        "How much free motion a new arm needs: error against seconds of training data",
    )?;
    Ok(())
}

/// Draws every figure into `out`, returning their file names.
pub(super) fn draw(
    out: &Path,
    arms: &[&Arm],
    kept: &Kept,
    best: BiasKind,
    curve: &[CurvePoint],
) -> Result<Vec<String>, PipelineError> {
    let mut names = Vec::new();
    for arm in arms {
        let name = format!("real_{}_torques.svg", arm.name);
        torques(&out.join(&name), arm, kept, best)?;
        names.push(name);
    }
    let name = "real_learning_curve.svg".to_string();
    learning_curve(&out.join(&name), curve)?;
    names.push(name);
    Ok(names)
}
