//! The benchmark's tables: the rows of `bench.json` (per cell and object, and per cell over
//! the attainable and the hard scenes), the markdown of `bench.md`, and the success matrices
//! its figures draw.

use std::fmt::Write as _;

use serde::Serialize;

use super::{rule_name, z_law_name, BenchCell, BenchEpisode};
use crate::grade::GraspOutcome;
use crate::stats::median;

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// The aggregate of a group of benchmark episodes.
#[derive(Debug, Clone, Serialize)]
pub struct BenchRow {
    /// Object scene ("all" for a summary over scenes).
    pub object: String,
    /// "attainable", "hard" or "all".
    pub category: String,
    /// Calibration kind.
    pub calibration: String,
    /// z-rotation law.
    pub z_law: String,
    /// Control rate, Hz.
    pub rate_hz: u32,
    /// Closing rule.
    pub rule: String,
    /// Start condition.
    pub condition: String,
    /// Episodes played (those that could not start are not trials: see `cannot_start`).
    pub trials: usize,
    /// Episodes that could not start (no reachable start pose): not played, so in no other
    /// count. Left out of `bench.json` when 0.
    #[serde(skip_serializing_if = "is_zero")]
    pub cannot_start: usize,
    /// Lifted and held (the simulation's verdict).
    pub successes: usize,
    /// Successes that began with a real, felt contact and closed on the object: the headline.
    pub tactile_successes: usize,
    /// Contacts detected before anything touched.
    pub false_contacts: usize,
    /// ... of which while the arm struck the table or the backstop (a real force).
    pub false_contacts_on_fixture: usize,
    /// Contacts detected after the touch with too little true force to feel
    /// ([`GraspOutcome::unfelt_contact`]).
    pub unfelt_contacts: usize,
    /// Episodes the controller refused at the start: it sensed a contact before the hand had
    /// moved (the estimate off at rest). Failures, counted apart from the false contacts.
    pub refused_at_start: usize,
    /// Fingers that started closing with nothing touching.
    pub closings_on_air: usize,
    /// Episodes that ended in a controller fault.
    pub faults: usize,
    /// Median detection latency over the real detections, s.
    pub median_latency_s: Option<f64>,
    /// Median true first-contact time, s.
    pub median_true_contact_s: Option<f64>,
    /// Median closing time after the detected contact, s.
    pub median_closing_after_contact_s: Option<f64>,
    /// Episodes whose regulated rule found a settled window.
    pub settled: usize,
    /// Episodes whose regulated rule closed on its timeout.
    pub timed_out: usize,
    /// Episodes whose window f_z (estimated) is within 5 % of the set force.
    pub fz_estimated_within_5pct: usize,
    /// Episodes whose window f_z (true) is within 10 % of the set force.
    pub fz_true_within_10pct: usize,
    /// Median window f_z, estimated and true, N.
    pub median_window_fz: Option<[f64; 2]>,
    /// Median window |f_x, f_y|, estimated and true, N.
    pub median_window_lateral: Option<[f64; 2]>,
    /// Median window |tau_x, tau_y|, estimated and true, N m.
    pub median_window_tilt: Option<[f64; 2]>,
    /// Median RMS |f_est - f_true| after the true contact, N.
    #[serde(rename = "median_estimate_error_N")]
    pub median_estimate_error_n: Option<f64>,
    /// Median |mass estimate - true mass| over the lifted episodes, g.
    pub median_mass_error_g: Option<f64>,
}

impl BenchRow {
    /// Aggregates `episodes` (all of one cell) under the given object and category labels.
    pub fn aggregate(
        cell: &BenchCell,
        object: &str,
        category: &str,
        episodes: &[&BenchEpisode],
        set_force: f64,
    ) -> Self {
        let played: Vec<(&BenchEpisode, &GraspOutcome)> = episodes
            .iter()
            .filter_map(|e| e.played().map(|o| (*e, o)))
            .collect();
        let o = |f: &dyn Fn(&GraspOutcome) -> Option<f64>| {
            median(played.iter().filter_map(|(_, g)| f(g)).collect())
        };
        let count = |f: &dyn Fn(&GraspOutcome) -> bool| played.iter().filter(|(_, g)| f(g)).count();
        let pair = |f: &dyn Fn(&[f64; 6]) -> f64| -> Option<[f64; 2]> {
            let est = o(&|g| g.window_estimated.as_ref().map(f))?;
            let tru = o(&|g| g.window_true.as_ref().map(f))?;
            Some([est, tru])
        };
        let within = |w: &Option<[f64; 6]>, tol: f64| {
            w.is_some_and(|w| (w[2] - set_force).abs() <= tol * set_force.abs())
        };
        BenchRow {
            object: object.to_string(),
            category: category.to_string(),
            calibration: cell.calibration.name().to_string(),
            z_law: z_law_name(cell.z_law).to_string(),
            rate_hz: cell.rate_hz,
            rule: rule_name(cell.rule).to_string(),
            condition: cell.condition.name().to_string(),
            trials: played.len(),
            cannot_start: episodes.len() - played.len(),
            successes: count(&|g| g.success),
            tactile_successes: count(&|g| g.tactile_success),
            false_contacts: count(&|g| g.false_contact),
            false_contacts_on_fixture: count(&|g| g.false_contact_on_fixture),
            unfelt_contacts: count(&|g| g.unfelt_contact),
            refused_at_start: count(&|g| g.refused_at_start),
            closings_on_air: count(&|g| g.closing_on_air),
            faults: played
                .iter()
                .filter(|(e, _)| e.final_status.starts_with("fault"))
                .count(),
            median_latency_s: o(&|g| g.detection_latency_s),
            median_true_contact_s: o(&|g| g.true_contact_time_s),
            median_closing_after_contact_s: o(&|g| g.closing_after_contact_s),
            settled: count(&|g| g.settled_window_s.is_some()),
            timed_out: count(&|g| g.regulation_timed_out),
            fz_estimated_within_5pct: count(&|g| within(&g.window_estimated, 0.05)),
            fz_true_within_10pct: count(&|g| within(&g.window_true, 0.10)),
            median_window_fz: pair(&|w| w[2]),
            median_window_lateral: pair(&|w| w[0].hypot(w[1])),
            median_window_tilt: pair(&|w| w[3].hypot(w[4])),
            median_estimate_error_n: o(&|g| g.force_estimate_rms_n),
            median_mass_error_g: o(&|g| if g.success { g.mass_error_g() } else { None }),
        }
    }
}

/// Aggregates benchmark episodes per (cell, object), in cell order and then object order.
pub fn bench_rows(cells: &[BenchCell], episodes: &[BenchEpisode], set_force: f64) -> Vec<BenchRow> {
    let mut rows = Vec::new();
    for (c, cell) in cells.iter().enumerate() {
        let mut objects: Vec<(&str, &str)> = Vec::new();
        for e in episodes.iter().filter(|e| e.cell == c) {
            if !objects.iter().any(|(o, _)| *o == e.object) {
                objects.push((&e.object, &e.category));
            }
        }
        for (object, category) in objects {
            let group: Vec<&BenchEpisode> = episodes
                .iter()
                .filter(|e| e.cell == c && e.object == object)
                .collect();
            rows.push(BenchRow::aggregate(
                cell, object, category, &group, set_force,
            ));
        }
    }
    rows
}

/// Per cell, aggregated over the attainable scenes and over the hard ones (the rows of
/// `bench.json`'s `summary`).
pub fn summary_rows(cells: &[BenchCell], played: &[BenchEpisode], set_force: f64) -> Vec<BenchRow> {
    let mut rows = Vec::new();
    for (c, cell) in cells.iter().enumerate() {
        for category in ["attainable", "hard"] {
            let group: Vec<&BenchEpisode> = played
                .iter()
                .filter(|e| e.cell == c && e.category == category)
                .collect();
            if !group.is_empty() {
                rows.push(BenchRow::aggregate(
                    cell, "all", category, &group, set_force,
                ));
            }
        }
    }
    rows
}

/// The episodes of one scene under one condition that could not start.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CannotStart {
    /// Object scene.
    pub object: String,
    /// Start condition.
    pub condition: String,
    /// The seeds that could not start (each once, however many cells played the condition).
    pub seeds: Vec<u64>,
    /// The first seed's reason.
    pub reason: String,
}

/// The benchmark's tables, from its episodes.
#[derive(Debug, Clone)]
pub struct BenchTables {
    /// Per cell over the attainable scenes and over the hard ones ([`summary_rows`]).
    pub summary: Vec<BenchRow>,
    /// Per cell and object ([`bench_rows`]).
    pub rows: Vec<BenchRow>,
    /// The (scene, condition) pairs with episodes that could not start, in episode order.
    pub cannot_start: Vec<CannotStart>,
}

impl BenchTables {
    /// The tables of `episodes` (as [`super::bench`] returns them) played over `cells`;
    /// `set_force` is the parameters' f_z set-point, N, that the window counts compare with.
    pub fn new(cells: &[BenchCell], episodes: &[BenchEpisode], set_force: f64) -> Self {
        let mut cannot_start: Vec<CannotStart> = Vec::new();
        for e in episodes {
            let (Some(reason), Some(cell)) = (&e.cannot_start, cells.get(e.cell)) else {
                continue;
            };
            let condition = cell.condition.name();
            match cannot_start
                .iter_mut()
                .find(|u| u.object == e.object && u.condition == condition)
            {
                Some(u) if u.seeds.contains(&e.seed) => {}
                Some(u) => u.seeds.push(e.seed),
                None => cannot_start.push(CannotStart {
                    object: e.object.clone(),
                    condition: condition.to_string(),
                    seeds: vec![e.seed],
                    reason: reason.clone(),
                }),
            }
        }
        BenchTables {
            summary: summary_rows(cells, episodes, set_force),
            rows: bench_rows(cells, episodes, set_force),
            cannot_start,
        }
    }
}

fn fmt(v: Option<f64>, digits: usize) -> String {
    v.map_or("—".into(), |v| format!("{v:.digits$}"))
}

/// "3" or "3 (1 on a fixture)".
fn false_contacts(all: usize, on_fixture: usize) -> String {
    if on_fixture == 0 {
        all.to_string()
    } else {
        format!("{all} ({on_fixture} on a fixture)")
    }
}

fn pair(v: Option<[f64; 2]>, digits: usize) -> String {
    v.map_or("—".into(), |[a, b]| {
        format!("{a:.digits$} / {b:.digits$}")
    })
}

/// A markdown table line of `cells`.
fn line(cells: &[String]) -> String {
    format!("| {} |", cells.join(" | "))
}

/// A table's header and separator lines. The "cannot start" column (after `after`, a column
/// name) is there only when some episode could not start, so that a benchmark whose every
/// start was reached keeps its table.
fn header(columns: &[&str], after: &str, cannot_start: bool) -> String {
    let mut names: Vec<String> = Vec::new();
    for &c in columns {
        names.push(c.to_string());
        if cannot_start && c == after {
            names.push("cannot start".to_string());
        }
    }
    let rule = vec!["---".to_string(); names.len()];
    format!("{}\n|{}|", line(&names), rule.join("|"))
}

/// `cells` with the cannot-start count inserted at `at`, when shown.
fn with_cannot_start(mut cells: Vec<String>, at: usize, n: usize, shown: bool) -> String {
    if shown {
        cells.insert(at, n.to_string());
    }
    line(&cells)
}

/// The markdown of `bench.md`: the definitions, the headline per calibration, the summaries
/// over the attainable and the hard scenes, the table per object, and the starts that could not
/// be reached. `episodes` is the number of episodes per configuration, `wall` the run's wall
/// time, s.
pub fn markdown(tables: &BenchTables, set: &str, episodes: usize, wall: f64) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Grasp benchmark: `{set}`\n\n{episodes} episodes per configuration, {wall:.0} s wall time.\n\n\
         **tactile success** = lifted 5 cm and held 2 s (the simulation's verdict) *and* the contact \
         was real (detected no more than {tol:.0} ms before the true first contact) *and* the fingers \
         closed on the object (a robot-object contact within {air:.0} ms before closing). Latency = \
         detected − true first contact. False contacts marked \"(k on a fixture)\" came while a robot \
         link struck the table or the backstop: a real force, felt on the wrong thing. Refused at start = \
         the controller sensed a contact before the hand had moved `closing.contact_min_travel` and \
         refused it (the estimate was off at rest): a failure, not a detection. Window = the settled window before closing (regulated rule) \
         or the last second before closing; values are estimated / true.\n",
        tol = 1000.0 * crate::grade::FALSE_CONTACT_TOLERANCE,
        air = 1000.0 * crate::grade::CLOSING_ON_AIR_WINDOW,
    );
    let shown = !tables.cannot_start.is_empty();
    headline(&mut s, &tables.summary, shown);
    summaries(&mut s, &tables.summary, shown);
    per_object(&mut s, &tables.rows, shown);
    if shown {
        let _ = writeln!(
            s,
            "\n## Could not start\n\nThese episodes were not played: no arm configuration reaches \
             their drawn start pose (or the start puts the arm inside something). They are in no \
             other count.\n\n| object | condition | seeds | reason |\n|---|---|---|---|"
        );
        for u in &tables.cannot_start {
            let seeds: Vec<String> = u.seeds.iter().map(u64::to_string).collect();
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} |",
                u.object,
                u.condition,
                seeds.join(", "),
                u.reason.replace('|', "\\|")
            );
        }
    }
    s
}

/// The headline: per calibration, over every configuration played, attainable scenes.
fn headline(s: &mut String, summary: &[BenchRow], shown: bool) {
    let _ = writeln!(
        s,
        "## Per calibration (attainable scenes, every rule, condition and rate played)\n\n{}",
        header(
            &[
                &["calibration"][..],
                &OUTCOME_COLUMNS,
                &[
                    "median latency [s]",
                    "median estimate error [N]",
                    "median mass error [g]",
                ],
            ]
            .concat(),
            "success",
            shown
        )
    );
    let mut names: Vec<&str> = Vec::new();
    for r in summary {
        if !names.contains(&r.calibration.as_str()) {
            names.push(&r.calibration);
        }
    }
    for name in names {
        let rows: Vec<&BenchRow> = summary
            .iter()
            .filter(|r| r.calibration == name && r.category == "attainable")
            .collect();
        let sum = |f: fn(&BenchRow) -> usize| rows.iter().map(|r| f(r)).sum::<usize>();
        let med =
            |f: fn(&BenchRow) -> Option<f64>| median(rows.iter().filter_map(|r| f(r)).collect());
        let trials = sum(|r| r.trials);
        let cells = vec![
            name.to_string(),
            format!("**{}/{trials}**", sum(|r| r.tactile_successes)),
            format!("{}/{trials}", sum(|r| r.successes)),
            false_contacts(
                sum(|r| r.false_contacts),
                sum(|r| r.false_contacts_on_fixture),
            ),
            sum(|r| r.unfelt_contacts).to_string(),
            sum(|r| r.refused_at_start).to_string(),
            sum(|r| r.closings_on_air).to_string(),
            fmt(med(|r| r.median_latency_s), 3),
            fmt(med(|r| r.median_estimate_error_n), 2),
            fmt(med(|r| r.median_mass_error_g), 0),
        ];
        let _ = writeln!(
            s,
            "{}",
            with_cannot_start(cells, 3, sum(|r| r.cannot_start), shown)
        );
    }
    let _ = writeln!(s);
}

/// The columns that name a cell of the matrix, in every table of cells.
const CELL_COLUMNS: [&str; 5] = ["calibration", "rule", "condition", "z law", "rate [Hz]"];

/// The outcome counts that the headline and the per-cell summaries show, in this order.
const OUTCOME_COLUMNS: [&str; 6] = [
    "tactile success",
    "success",
    "false contacts",
    "unfelt contacts",
    "refused at start",
    "closings on air",
];

/// A row's values of [`CELL_COLUMNS`].
fn cell_key(r: &BenchRow) -> [String; 5] {
    [
        r.calibration.clone(),
        r.rule.clone(),
        r.condition.clone(),
        r.z_law.clone(),
        r.rate_hz.to_string(),
    ]
}

/// The columns that end the per-cell summaries and the per-object table, in this order.
const ERROR_COLUMNS: [&str; 3] = ["estimate error [N]", "mass error [g]", "faults"];

/// A row's values of [`ERROR_COLUMNS`].
fn error_cells(r: &BenchRow) -> [String; 3] {
    [
        fmt(r.median_estimate_error_n, 2),
        fmt(r.median_mass_error_g, 0),
        r.faults.to_string(),
    ]
}

/// Per cell over the attainable scenes, then over the hard ones.
fn summaries(s: &mut String, summary: &[BenchRow], shown: bool) {
    let head = header(
        &[
            &CELL_COLUMNS[..],
            &OUTCOME_COLUMNS,
            &[
                "latency [s]",
                "settled / timed out",
                "f_z ±5 % est / ±10 % true",
                "window f_z [N]",
                "window \\|f_xy\\| [N]",
                "window \\|τ_xy\\| [N m]",
            ],
            &ERROR_COLUMNS,
        ]
        .concat(),
        "success",
        shown,
    );
    for category in ["attainable", "hard"] {
        let _ = writeln!(s, "## Summary: {category} scenes\n\n{head}");
        for r in summary.iter().filter(|r| r.category == category) {
            let mut cells = cell_key(r).to_vec();
            cells.extend([
                format!("**{}/{}**", r.tactile_successes, r.trials),
                format!("{}/{}", r.successes, r.trials),
                false_contacts(r.false_contacts, r.false_contacts_on_fixture),
                r.unfelt_contacts.to_string(),
                r.refused_at_start.to_string(),
                r.closings_on_air.to_string(),
                fmt(r.median_latency_s, 3),
                format!("{} / {}", r.settled, r.timed_out),
                format!(
                    "{} / {}",
                    r.fz_estimated_within_5pct, r.fz_true_within_10pct
                ),
                pair(r.median_window_fz, 2),
                pair(r.median_window_lateral, 2),
                pair(r.median_window_tilt, 3),
            ]);
            cells.extend(error_cells(r));
            let _ = writeln!(s, "{}", with_cannot_start(cells, 7, r.cannot_start, shown));
        }
        let _ = writeln!(s);
    }
}

/// Per cell and object.
fn per_object(s: &mut String, rows: &[BenchRow], shown: bool) {
    let _ = writeln!(
        s,
        "## Per object\n\n{}",
        header(
            &[
                &["object", "category"][..],
                &CELL_COLUMNS,
                &[
                    "tactile success",
                    "success",
                    "false contacts",
                    "unfelt contacts",
                    "closings on air",
                    "latency [s]",
                    "true contact [s]",
                    "closing after contact [s]",
                    "window f_z [N]",
                ],
                &ERROR_COLUMNS,
            ]
            .concat(),
            "success",
            shown
        )
    );
    for r in rows {
        let mut cells = vec![r.object.clone(), r.category.clone()];
        cells.extend(cell_key(r));
        cells.extend([
            format!("{}/{}", r.tactile_successes, r.trials),
            format!("{}/{}", r.successes, r.trials),
            r.false_contacts.to_string(),
            r.unfelt_contacts.to_string(),
            r.closings_on_air.to_string(),
            fmt(r.median_latency_s, 3),
            fmt(r.median_true_contact_s, 2),
            fmt(r.median_closing_after_contact_s, 2),
            pair(r.median_window_fz, 2),
        ]);
        cells.extend(error_cells(r));
        let _ = writeln!(s, "{}", with_cannot_start(cells, 9, r.cannot_start, shown));
    }
}

/// Success rates for a grouped bar chart: one group per row label, one bar per column label,
/// `values[row][column]` in [0, 1].
#[derive(Debug, Clone, PartialEq)]
pub struct SuccessMatrix {
    /// Group labels.
    pub rows: Vec<String>,
    /// Bar labels.
    pub columns: Vec<String>,
    /// Tactile success rate per row and column (0 where nothing was played).
    pub values: Vec<Vec<f64>>,
}

/// Tactile success rate on the attainable scenes per calibration (rows) and configuration
/// (columns).
pub fn tactile_matrix(summary: &[BenchRow]) -> SuccessMatrix {
    let attainable: Vec<&BenchRow> = summary
        .iter()
        .filter(|r| r.category == "attainable")
        .collect();
    matrix(
        &attainable,
        |r| r.calibration.clone(),
        |r| format!("{} / {} / {} Hz", r.condition, r.rule, r.rate_hz),
    )
}

/// Tactile success rate per object (rows) and configuration (columns).
pub fn success_matrix(rows: &[BenchRow]) -> SuccessMatrix {
    let all: Vec<&BenchRow> = rows.iter().collect();
    matrix(
        &all,
        |r| r.object.clone(),
        |r| {
            format!(
                "{} / {} / {} / {} Hz",
                r.calibration, r.condition, r.rule, r.rate_hz
            )
        },
    )
}

fn matrix(
    rows: &[&BenchRow],
    row_key: impl Fn(&BenchRow) -> String,
    col_key: impl Fn(&BenchRow) -> String,
) -> SuccessMatrix {
    let mut row_labels: Vec<String> = Vec::new();
    let mut col_labels: Vec<String> = Vec::new();
    for r in rows {
        let (a, b) = (row_key(r), col_key(r));
        if !row_labels.contains(&a) {
            row_labels.push(a);
        }
        if !col_labels.contains(&b) {
            col_labels.push(b);
        }
    }
    let mut values = vec![vec![0.0; col_labels.len()]; row_labels.len()];
    for r in rows {
        let i = row_labels
            .iter()
            .position(|x| *x == row_key(r))
            .unwrap_or(0);
        let j = col_labels
            .iter()
            .position(|x| *x == col_key(r))
            .unwrap_or(0);
        values[i][j] = r.tactile_successes as f64 / r.trials.max(1) as f64;
    }
    SuccessMatrix {
        rows: row_labels,
        columns: col_labels,
        values,
    }
}
