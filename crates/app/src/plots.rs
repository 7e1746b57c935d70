//! The figures of a run, as SVG (plotters' SVG backend needs no system fonts): the bias data and
//! fitted curves per joint and direction (the paper's Figs. 3-8), the hand-frame force and torque
//! profiles of a grasp (Figs. 9-10), and the benchmark's success rates.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use tg_calibration::{BiasModel, FreeMotionDataset};

/// Errors from drawing, reduced to a message naming the file.
#[derive(Debug, thiserror::Error)]
#[error("cannot draw {path}: {message}")]
pub struct PlotError {
    path: String,
    message: String,
}

fn plot_err(path: &Path) -> impl Fn(String) -> PlotError + '_ {
    move |message| PlotError {
        path: path.display().to_string(),
        message,
    }
}

/// One joint's calibration data and fits, for [`bias_fits`].
#[derive(Clone, Debug, Default)]
pub struct JointFit {
    /// Joint name.
    pub name: String,
    /// Measured samples moving in the positive direction: (q, tau_s) in (rad, N m).
    pub samples_positive: Vec<(f64, f64)>,
    /// Measured samples moving in the negative direction.
    pub samples_negative: Vec<(f64, f64)>,
    /// Fitted bias while moving positive (direction +1), as a curve over a sorted grid of q.
    pub fit_positive: Vec<(f64, f64)>,
    /// Fitted bias while moving negative (direction -1), as a curve over a sorted grid of q.
    pub fit_negative: Vec<(f64, f64)>,
}

/// Joint speeds below this, rad/s, count as standstill: such samples belong to neither
/// direction's points.
const STANDSTILL: f64 = 1e-3;

/// The paper's Figs. 3-8 data for one model: per joint, the measured torques split by the
/// joint's direction of motion (at most `max_points` samples, evenly thinned), and the model's
/// bias as a curve over a sorted grid of `grid` angles spanning the angles each direction's
/// samples cover, at direction +1 and -1 (joint velocity +-1 rad/s, where every direction
/// convention has saturated). The other joints sit at the data's per-joint median angle; the
/// paper's per-joint model ignores them, for the other kinds the curve is that slice.
///
/// ```
/// use tg_app::plots::joint_fits;
/// use tg_calibration::{FreeMotionDataset, NoBias};
/// let t: Vec<f64> = (0..100).map(|k| k as f64 * 0.01).collect();
/// let q: Vec<f64> = t.iter().flat_map(|s| [*s; 6]).collect();
/// let qd = vec![1.0; 600];
/// let data = FreeMotionDataset::from_columns(6, t, q, qd, vec![0.5; 600]).unwrap();
/// let fits = joint_fits(&NoBias::new(vec![0.0; 6]), &data, 1000, 50);
/// assert_eq!(fits[0].samples_positive.len(), 100);
/// assert_eq!(fits[0].fit_positive.len(), 50);
/// assert!(fits[0].samples_negative.is_empty() && fits[0].fit_negative.is_empty());
/// ```
pub fn joint_fits(
    model: &dyn BiasModel,
    data: &FreeMotionDataset,
    max_points: usize,
    grid: usize,
) -> Vec<JointFit> {
    let n = data.dof();
    let names: Vec<String> = data
        .joint_names()
        .map(|v| v.to_vec())
        .unwrap_or_else(|| (1..=n).map(|i| format!("joint {i}")).collect());
    let stride = data.len().div_ceil(max_points.max(1)).max(1);
    let mut fits: Vec<JointFit> = names
        .into_iter()
        .map(|name| JointFit {
            name,
            ..Default::default()
        })
        .collect();
    for k in (0..data.len()).step_by(stride) {
        let (q, qd, tau) = (data.q_row(k), data.qd_row(k), data.tau_row(k));
        for j in 0..n {
            if qd[j] > STANDSTILL {
                fits[j].samples_positive.push((q[j], tau[j]));
            } else if qd[j] < -STANDSTILL {
                fits[j].samples_negative.push((q[j], tau[j]));
            }
        }
    }
    let median: Vec<f64> = (0..n)
        .map(|j| {
            let mut v: Vec<f64> = (0..data.len()).map(|k| data.q_row(k)[j]).collect();
            v.sort_by(f64::total_cmp);
            v.get(v.len() / 2).copied().unwrap_or(0.0)
        })
        .collect();
    let mut pred = vec![0.0; n];
    let mut ws = model.workspace();
    let grid = grid.max(2);
    for (j, fit) in fits.iter_mut().enumerate() {
        for (dir, samples, curve) in [
            (1.0, &fit.samples_positive, &mut fit.fit_positive),
            (-1.0, &fit.samples_negative, &mut fit.fit_negative),
        ] {
            if samples.is_empty() {
                continue;
            }
            let (lo, hi) = samples
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                    (lo.min(p.0), hi.max(p.0))
                });
            let mut q = median.clone();
            let mut qd = vec![0.0; n];
            qd[j] = dir;
            for g in 0..grid {
                q[j] = lo + (hi - lo) * g as f64 / (grid - 1) as f64;
                model.predict(&q, &qd, &mut ws, &mut pred);
                curve.push((q[j], pred[j]));
            }
        }
    }
    fits
}

/// The paper's Figs. 3-8 of a trained model on (held-out) data, drawn by [`bias_fits`] from
/// [`joint_fits`] (6000 measured points, a 200-point grid per direction).
///
/// # Errors
/// The file cannot be written.
pub fn calibration_fits(
    path: &Path,
    model: &dyn BiasModel,
    data: &FreeMotionDataset,
    title: &str,
) -> Result<(), PlotError> {
    bias_fits(path, &joint_fits(model, data, 6000, 200), title)
}

/// A time series with a label and colour index, for [`profiles`].
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// (t, value) points.
    pub points: Vec<(f64, f64)>,
    /// Dashed (for ground truth and set-points).
    pub dashed: bool,
}

const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-6);
    (lo - pad, hi + pad)
}

/// Thins a series to at most `max` points so the SVG stays small.
fn thin(points: &[(f64, f64)], max: usize) -> impl Iterator<Item = (f64, f64)> + '_ {
    let stride = points.len().div_ceil(max.max(1)).max(1);
    points.iter().step_by(stride).copied()
}

/// The paper's Figs. 3-8 in one SVG: per joint, the measured torque against the joint angle for
/// both movement directions (small light dots) and the fitted bias curve of each direction, with
/// one legend for all panels in a strip under the title, off the data.
///
/// # Errors
/// The file cannot be written.
pub fn bias_fits(path: &Path, joints: &[JointFit], title: &str) -> Result<(), PlotError> {
    let err = plot_err(path);
    let cols = 3;
    let rows = joints.len().div_ceil(cols).max(1);
    let root = SVGBackend::new(path, (1200, 360 * rows as u32 + 40)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let root = root
        .titled(title, ("sans-serif", 22))
        .map_err(|e| err(e.to_string()))?;
    let (legend, body) = root.split_vertically(34);
    draw_fit_legend(&legend).map_err(&err)?;
    let areas = body.split_evenly((rows, cols));
    for (joint, area) in joints.iter().zip(areas.iter()) {
        draw_joint_fit(area, joint).map_err(&err)?;
    }
    root.present().map_err(|e| err(e.to_string()))
}

/// The dots and lines of [`bias_fits`], explained once, in a strip of their own.
fn draw_fit_legend(area: &DrawingArea<SVGBackend<'_>, Shift>) -> Result<(), String> {
    let font = ("sans-serif", 14).into_font().color(&BLACK);
    let (w, _) = area.dim_in_pixel();
    let entries = [
        (PALETTE[0], false, "measured, q' > 0"),
        (PALETTE[1], false, "measured, q' < 0"),
        (PALETTE[0], true, "fit, direction +1"),
        (PALETTE[1], true, "fit, direction -1"),
    ];
    let step = 190;
    let mut x = (w as i32 - step * entries.len() as i32) / 2;
    let y = 16;
    for (color, line, label) in entries {
        if line {
            area.draw(&PathElement::new(
                vec![(x, y), (x + 24, y)],
                color.stroke_width(3),
            ))
            .map_err(|e| e.to_string())?;
        } else {
            for dx in [4, 12, 20] {
                area.draw(&Circle::new((x + dx, y), 2, color.mix(0.5).filled()))
                    .map_err(|e| e.to_string())?;
            }
        }
        area.draw(&Text::new(label, (x + 32, y - 8), font.clone()))
            .map_err(|e| e.to_string())?;
        x += step;
    }
    Ok(())
}

/// The range of `values` without its outer `trim` fraction on each side (vibration spikes),
/// padded.
fn trimmed_range(values: impl Iterator<Item = f64>, trim: f64) -> (f64, f64) {
    let mut v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return (-1.0, 1.0);
    }
    v.sort_by(f64::total_cmp);
    let cut = ((v.len() as f64 * trim) as usize).min((v.len() - 1) / 2);
    range(v[cut..v.len() - cut].iter().copied())
}

fn draw_joint_fit(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    joint: &JointFit,
) -> Result<(), String> {
    let samples = || joint.samples_positive.iter().chain(&joint.samples_negative);
    let fits = || joint.fit_positive.iter().chain(&joint.fit_negative);
    let (x0, x1) = range(samples().chain(fits()).map(|p| p.0));
    // The y axis shows the curves and all but the outer 0.5 % of the samples on each side.
    let (y0, y1) = trimmed_range(samples().map(|p| p.1), 0.005);
    let (f0, f1) = range(fits().map(|p| p.1));
    let (y0, y1) = (y0.min(f0), y1.max(f1));
    let mut chart = ChartBuilder::on(area)
        .caption(&joint.name, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(36)
        .y_label_area_size(52)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    // As many decimals as a fifth of the span needs, so that the tick labels never run into
    // each other on a narrow range.
    let decimals = (-((x1 - x0) / 5.0).log10()).ceil().clamp(0.0, 6.0) as usize;
    chart
        .configure_mesh()
        .x_desc("q [rad]")
        .y_desc("torque [N m]")
        .x_labels(6)
        .x_label_formatter(&|x| format!("{x:.decimals$}"))
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(|e| e.to_string())?;
    let inside = |p: &(f64, f64)| p.1 >= y0 && p.1 <= y1;
    for (points, color) in [
        (&joint.samples_positive, PALETTE[0]),
        (&joint.samples_negative, PALETTE[1]),
    ] {
        chart
            .draw_series(
                thin(points, 1500)
                    .filter(inside)
                    .map(|p| Circle::new(p, 1, color.mix(0.25).filled())),
            )
            .map_err(|e| e.to_string())?;
    }
    for (points, color) in [
        (&joint.fit_positive, PALETTE[0]),
        (&joint.fit_negative, PALETTE[1]),
    ] {
        chart
            .draw_series(LineSeries::new(
                points.iter().copied(),
                color.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// A panel of time series with horizontal reference lines (set-points), e.g. the paper's Fig. 9
/// (forces with f_z = -1/alpha_vz marked) or Fig. 10 (torques with tau_z = beta_wz f_z marked).
#[derive(Clone, Debug)]
pub struct Panel {
    /// Panel title.
    pub title: String,
    /// Y-axis label.
    pub y_label: String,
    /// The series.
    pub series: Vec<Series>,
    /// Horizontal reference lines: (value, label).
    pub references: Vec<(f64, String)>,
    /// Vertical markers (time, label), e.g. first contact.
    pub markers: Vec<(f64, String)>,
}

/// Draws panels stacked vertically into one SVG.
///
/// # Errors
/// The file cannot be written.
pub fn profiles(path: &Path, panels: &[Panel], title: &str) -> Result<(), PlotError> {
    let err = plot_err(path);
    let root = SVGBackend::new(path, (1100, 360 * panels.len().max(1) as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let root = root
        .titled(title, ("sans-serif", 22))
        .map_err(|e| err(e.to_string()))?;
    let areas = root.split_evenly((panels.len().max(1), 1));
    for (panel, area) in panels.iter().zip(areas.iter()) {
        draw_panel(area, panel).map_err(&err)?;
    }
    root.present().map_err(|e| err(e.to_string()))
}

fn draw_panel(area: &DrawingArea<SVGBackend<'_>, Shift>, panel: &Panel) -> Result<(), String> {
    let (x0, x1) = range(
        panel
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.0)),
    );
    let (y0, y1) = range(
        panel
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1))
            .chain(panel.references.iter().map(|r| r.0)),
    );
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(32)
        .y_label_area_size(56)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc(panel.y_label.as_str())
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(|e| e.to_string())?;
    for (i, s) in panel.series.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let style = if s.dashed {
            color.mix(0.6).stroke_width(1)
        } else {
            color.stroke_width(2)
        };
        let points: Vec<(f64, f64)> = thin(&s.points, 2000).collect();
        let anno = if s.dashed {
            chart
                .draw_series(DashedLineSeries::new(points, 6, 4, style))
                .map_err(|e| e.to_string())?
        } else {
            chart
                .draw_series(LineSeries::new(points, style))
                .map_err(|e| e.to_string())?
        };
        anno.label(s.label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], style));
    }
    for (value, label) in &panel.references {
        let style = BLACK.mix(0.7).stroke_width(1);
        chart
            .draw_series(DashedLineSeries::new(
                vec![(x0, *value), (x1, *value)],
                3,
                3,
                style,
            ))
            .map_err(|e| e.to_string())?
            .label(label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], style));
    }
    for (t, label) in &panel.markers {
        let style = RGBColor(120, 120, 120).stroke_width(1);
        chart
            .draw_series(LineSeries::new(vec![(*t, y0), (*t, y1)], style))
            .map_err(|e| e.to_string())?
            .label(label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x + 8, y - 6), (x + 8, y + 6)], style));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .label_font(("sans-serif", 12))
        .draw()
        .map_err(|e| e.to_string())
}

/// A grouped bar chart: one group per row label, one bar per column, values in [0, 1].
///
/// # Errors
/// The file cannot be written.
pub fn success_rates(
    path: &Path,
    title: &str,
    rows: &[String],
    columns: &[String],
    values: &[Vec<f64>],
) -> Result<(), PlotError> {
    let err = plot_err(path);
    let root = SVGBackend::new(path, (1100, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let groups = rows.len().max(1);
    let bars = columns.len().max(1);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(90)
        .y_label_area_size(50)
        .build_cartesian_2d(0f64..groups as f64, 0f64..1.05f64)
        .map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(groups)
        .x_label_formatter(&|x| {
            let i = x.floor() as usize;
            rows.get(i).cloned().unwrap_or_default()
        })
        .y_desc("success rate")
        .draw()
        .map_err(|e| err(e.to_string()))?;
    let width = 0.8 / bars as f64;
    for (c, column) in columns.iter().enumerate() {
        let color = PALETTE[c % PALETTE.len()];
        chart
            .draw_series(values.iter().enumerate().filter_map(|(r, row)| {
                let v = *row.get(c)?;
                let x = r as f64 + 0.1 + c as f64 * width;
                Some(Rectangle::new(
                    [(x, 0.0), (x + width * 0.9, v)],
                    color.filled(),
                ))
            }))
            .map_err(|e| err(e.to_string()))?
            .label(column.as_str())
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], color.filled()));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    root.present().map_err(|e| err(e.to_string()))
}

/// The paper's Figs. 9-10 for a grasp: estimated (and true, dashed) hand forces and torques,
/// with the set-point -1/alpha_vz and the expected tau_z marked, and the detected contact, the
/// settled window and the closing as markers.
///
/// # Errors
/// The file cannot be written.
pub fn grasp_profiles(
    path: &Path,
    run: &crate::grasp::GraspRun,
    params: &tg_controller::ControllerParams,
    title: &str,
) -> Result<(), PlotError> {
    let tr = &run.trace;
    let series = |k: usize, label: &str, truth: bool| Series {
        label: label.to_string(),
        points: tr
            .t
            .iter()
            .zip(if truth {
                &tr.wrench_true
            } else {
                &tr.wrench_estimated
            })
            .map(|(t, w)| (*t, w[k]))
            .collect(),
        dashed: truth,
    };
    let mut markers = Vec::new();
    if let Some(t) = run.outcome.detected_contact_time_s {
        markers.push((t, "contact".to_string()));
    }
    if let Some([start, _]) = run.outcome.settled_window_s {
        markers.push((start, "settled".to_string()));
    }
    if let Some(t) = run.outcome.closing_time_s {
        markers.push((t, "closing".to_string()));
    }
    let fz = -1.0 / params.laws.alpha_vz;
    let tau_z = params.laws.beta_wz * fz;
    let panel = |title: &str, y_label: &str, first: usize, names: [&str; 3]| Panel {
        title: title.into(),
        y_label: y_label.into(),
        series: (0..2)
            .flat_map(|truth| {
                (0..3).map(move |k| {
                    let label = if truth == 1 {
                        format!("{} true", names[k])
                    } else {
                        names[k].to_string()
                    };
                    (first + k, label, truth == 1)
                })
            })
            .map(|(k, label, truth)| series(k, &label, truth))
            .collect(),
        references: Vec::new(),
        markers: markers.clone(),
    };
    let force = Panel {
        references: vec![(fz, format!("-1/alpha_vz = {fz:.2} N"))],
        ..panel(
            "hand-frame force (estimated; true dashed)",
            "force [N]",
            0,
            ["f_x", "f_y", "f_z"],
        )
    };
    let torque = Panel {
        references: vec![(
            -tau_z,
            format!("tau_z = -beta_wz f_z = {:+.4} N m (reaction)", -tau_z),
        )],
        ..panel(
            "hand-frame torque (estimated; true dashed)",
            "torque [N m]",
            3,
            ["tau_x", "tau_y", "tau_z"],
        )
    };
    profiles(path, &[force, torque], title)
}
