//! A start that cannot be reached is a result, not an abort: a scene whose `far` start (9 cm
//! farther out) has no inverse-kinematics solution is found before the play, its episodes are
//! reported as "cannot start", and the rest of the benchmark runs.

use std::path::PathBuf;

use tg_app::bench::{
    bench, check_starts, BenchCell, BenchEpisode, BenchTables, Condition, CANNOT_START,
};
use tg_app::oracle::Calibration;
use tg_app::Cancel;
use tg_calibration::{AnyBiasModel, NoBias};
use tg_controller::{ClosingRule, ControllerParams, ZRotationLaw};
use tg_sim::{ObjectSet, ObjectSpec, SimConfig};
use tg_test_support::scenes::edge_of_reach_set;

/// The plain can and the can at the edge of reach ([`edge_of_reach_set`]), written under cargo's
/// temporary folder, in a folder of its own per test (they run at once).
fn set_file(test: &str) -> PathBuf {
    edge_of_reach_set(&PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(test))
}

/// The benchmark of `cells` over `episodes` with the default simulation and parameters, 2 s
/// an episode.
fn play(episodes: &[(&ObjectSpec, u64)], cells: &[BenchCell]) -> Vec<BenchEpisode> {
    bench(
        episodes,
        cells,
        &SimConfig::default(),
        &ControllerParams::default(),
        2.0,
        &|| {},
        &Cancel::new(),
    )
    .unwrap()
}

fn cell(condition: Condition) -> BenchCell {
    BenchCell {
        calibration: Calibration::Model(AnyBiasModel::None(NoBias::new(vec![0.0; 6]))),
        z_law: ZRotationLaw::Corrected,
        rate_hz: 100,
        rule: ClosingRule::Latched,
        condition,
    }
}

#[test]
fn an_unreachable_far_start_is_reported_and_the_rest_runs() {
    let set = ObjectSet::from_file(set_file("unreachable-start-reported")).unwrap();
    let episodes = set.episodes();
    let found = check_starts(
        &episodes,
        &[Condition::Near, Condition::Far],
        &SimConfig::default(),
    )
    .unwrap();
    assert_eq!(found.len(), 1, "{found:?}");
    assert_eq!(
        (
            found[0].object.as_str(),
            found[0].condition,
            found[0].episode
        ),
        ("can_at_the_edge", Condition::Far, 1)
    );
    assert!(
        found[0].reason.contains("no start configuration"),
        "{}",
        found[0].reason
    );

    let cells = [cell(Condition::Near), cell(Condition::Far)];
    let played = play(&episodes, &cells);
    // Every (cell, episode) is there, in order; only the edge scene's far start is unplayed.
    let shape: Vec<(usize, &str, bool)> = played
        .iter()
        .map(|e| (e.cell, e.object.as_str(), e.played().is_some()))
        .collect();
    assert_eq!(
        shape,
        [
            (0, "soda_can", true),
            (0, "can_at_the_edge", true),
            (1, "soda_can", true),
            (1, "can_at_the_edge", false),
        ]
    );
    let unstarted = &played[3];
    assert_eq!(unstarted.final_status, CANNOT_START);
    assert_eq!(
        unstarted.cannot_start.as_deref(),
        Some(found[0].reason.as_str())
    );
    let json = serde_json::to_value(unstarted).unwrap();
    assert!(json.get("outcome").is_none() && json["cannot_start"].is_string());
    // A played episode's JSON is as before: no cannot_start key.
    assert!(serde_json::to_value(&played[0])
        .unwrap()
        .get("cannot_start")
        .is_none());

    let tables = BenchTables::new(&cells, &played, -2.5);
    let far_edge = tables
        .rows
        .iter()
        .find(|r| r.condition == "far" && r.object == "can_at_the_edge")
        .unwrap();
    assert_eq!((far_edge.trials, far_edge.cannot_start), (0, 1));
    let far_hard = tables
        .summary
        .iter()
        .find(|r| r.condition == "far" && r.category == "hard")
        .unwrap();
    assert_eq!((far_hard.trials, far_hard.cannot_start), (1, 1));
    assert_eq!(tables.cannot_start.len(), 1);
    assert_eq!(tables.cannot_start[0].seeds, [0]);
    let md = tg_app::bench::markdown(&tables, "edge", 2, 1.0);
    assert!(md.contains("| cannot start |"), "{md}");
    assert!(md.contains("## Could not start"), "{md}");
    assert!(
        md.contains("| can_at_the_edge | far | 0 | scene 'can_at_the_edge'"),
        "{md}"
    );
}

#[test]
fn the_tables_keep_their_columns_when_every_start_is_reached() {
    let set = ObjectSet::from_file(set_file("unreachable-start-columns")).unwrap();
    let episodes: Vec<_> = set.episodes().into_iter().take(1).collect();
    let cells = [cell(Condition::Near)];
    let played = play(&episodes, &cells);
    let tables = BenchTables::new(&cells, &played, -2.5);
    assert!(tables.cannot_start.is_empty());
    let md = tg_app::bench::markdown(&tables, "edge", 1, 1.0);
    assert!(
        !md.contains("cannot start") && !md.contains("Could not start"),
        "{md}"
    );
    let row = serde_json::to_value(&tables.rows[0]).unwrap();
    assert!(row.get("cannot_start").is_none(), "{row}");
}
