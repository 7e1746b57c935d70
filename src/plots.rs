//! The figures of a run, as SVG (plotters' SVG backend needs no system fonts): the bias data and
//! fitted curves per joint and direction (the paper's Figs. 3-8), the hand-frame force and torque
//! profiles of a grasp (Figs. 9-10), and the benchmark's success rates.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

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
    /// Fitted bias while moving positive, as a curve over q (the model's own prediction on the
    /// samples, sorted by q).
    pub fit_positive: Vec<(f64, f64)>,
    /// Fitted bias while moving negative.
    pub fit_negative: Vec<(f64, f64)>,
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
/// both movement directions, and the fitted bias for each direction.
///
/// # Errors
/// The file cannot be written.
pub fn bias_fits(path: &Path, joints: &[JointFit], title: &str) -> Result<(), PlotError> {
    let err = plot_err(path);
    let cols = 3;
    let rows = joints.len().div_ceil(cols).max(1);
    let root = SVGBackend::new(path, (1200, 380 * rows as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let root = root
        .titled(title, ("sans-serif", 22))
        .map_err(|e| err(e.to_string()))?;
    let areas = root.split_evenly((rows, cols));
    for (joint, area) in joints.iter().zip(areas.iter()) {
        draw_joint_fit(area, joint).map_err(&err)?;
    }
    root.present().map_err(|e| err(e.to_string()))
}

fn draw_joint_fit(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    joint: &JointFit,
) -> Result<(), String> {
    let all = || {
        joint
            .samples_positive
            .iter()
            .chain(&joint.samples_negative)
            .chain(&joint.fit_positive)
            .chain(&joint.fit_negative)
    };
    let (x0, x1) = range(all().map(|p| p.0));
    let (y0, y1) = range(all().map(|p| p.1));
    let mut chart = ChartBuilder::on(area)
        .caption(&joint.name, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(48)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("q [rad]")
        .y_desc("torque [N m]")
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(|e| e.to_string())?;
    let dots = [
        (
            &joint.samples_positive,
            PALETTE[0].mix(0.25),
            "measured, q' > 0",
        ),
        (
            &joint.samples_negative,
            PALETTE[1].mix(0.25),
            "measured, q' < 0",
        ),
    ];
    for (points, color, label) in dots {
        chart
            .draw_series(thin(points, 1500).map(|p| Circle::new(p, 1, color.filled())))
            .map_err(|e| e.to_string())?
            .label(label)
            .legend(move |(x, y)| Circle::new((x + 8, y), 3, color.filled()));
    }
    let fits = [
        (&joint.fit_positive, PALETTE[0], "fit, q' > 0"),
        (&joint.fit_negative, PALETTE[1], "fit, q' < 0"),
    ];
    for (points, color, label) in fits {
        chart
            .draw_series(LineSeries::new(thin(points, 400), color.stroke_width(2)))
            .map_err(|e| e.to_string())?
            .label(label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK.mix(0.3))
        .label_font(("sans-serif", 11))
        .draw()
        .map_err(|e| e.to_string())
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
        .position(SeriesLabelPosition::LowerRight)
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
