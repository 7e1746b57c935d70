//! Cancellation is an argument: a token stops the run it was handed, at its next control period,
//! and never another run (the process-wide flag it replaced stayed set for every later run).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use tg_app::oracle::Calibration;
use tg_app::{
    bench::bench, bench::BenchCell, bench::Condition, collect::collect, grasp::grasp_with_run_info,
    grasp::GraspSetup,
};
use tg_app::{Cancel, PipelineError};
use tg_calibration::{AnyBiasModel, NoBias};
use tg_controller::{ClosingRule, ControllerParams, ZRotationLaw};
use tg_sim::{ExcitationPlan, ObjectSpec, SimConfig};

fn setup() -> GraspSetup {
    let object = ObjectSpec::bundled("soda_can").unwrap();
    GraspSetup {
        max_time: 3.0,
        ..GraspSetup::new(object)
    }
}

fn no_bias() -> AnyBiasModel {
    AnyBiasModel::None(NoBias::new(vec![0.0; 6]))
}

#[test]
fn a_cancelled_episode_ends_at_the_next_control_period_and_the_next_run_is_unaffected() {
    let setup = setup();
    // Cancelled by the 500th check: the episode ends there, at 1 kHz after 0.5 s.
    let checks = Arc::new(AtomicU64::new(0));
    let counter = checks.clone();
    let cancel = Cancel::with_poll(move || counter.fetch_add(1, Ordering::SeqCst) + 1 >= 500);
    let cut = grasp_with_run_info(&setup, no_bias(), None, &[], &cancel).unwrap();
    assert!(cancel.is_cancelled());
    let played = cut.trace.t.len();
    assert!(
        (499..=501).contains(&played),
        "{played} control periods played"
    );
    assert_eq!(cut.report.control_steps as usize, played);

    // A fresh token: the whole episode, 3 s at 1 kHz.
    let full = grasp_with_run_info(&setup, no_bias(), None, &[], &Cancel::new()).unwrap();
    assert!(full.trace.t.len() >= 2999, "{}", full.trace.t.len());
    // The cut run is the full run's beginning: cancelling changes when it ends, nothing else.
    assert_eq!(
        full.trace.wrench_estimated[..played],
        cut.trace.wrench_estimated[..]
    );
}

#[test]
fn a_token_cancelled_from_another_thread_stops_a_run() {
    let setup = GraspSetup {
        max_time: 600.0,
        ..setup()
    };
    let cancel = Cancel::new();
    let remote = cancel.clone();
    let stopper = std::thread::spawn(move || {
        std::thread::sleep(std::time::Duration::from_millis(300));
        remote.cancel();
    });
    let run = grasp_with_run_info(&setup, no_bias(), None, &[], &cancel).unwrap();
    stopper.join().unwrap();
    // 600 s of simulated time would take minutes; the run ended when asked.
    let t_end = *run.trace.t.last().unwrap();
    assert!(t_end < 600.0 - 1.0, "ran to {t_end} s");
}

#[test]
fn a_cancelled_benchmark_is_an_error_not_a_result() {
    let object = setup().object;
    let cell = BenchCell {
        calibration: Calibration::Model(no_bias()),
        z_law: ZRotationLaw::Corrected,
        rate_hz: 1000,
        rule: ClosingRule::Latched,
        condition: Condition::Near,
    };
    let cancel = Cancel::new();
    cancel.cancel();
    let err = bench(
        &[(&object, 0), (&object, 1)],
        &[cell],
        &SimConfig::default(),
        &ControllerParams::default(),
        3.0,
        &|| {},
        &cancel,
    )
    .unwrap_err();
    assert!(matches!(err, PipelineError::Cancelled), "{err}");
}

#[test]
fn a_cancelled_collection_is_an_error_not_a_data_set_and_the_next_one_is_whole() {
    let plan = ExcitationPlan {
        duration: 600.0,
        ..ExcitationPlan::default()
    };
    // Cancelled at the third look (every 0.1 s of simulated time): 0.2 s into 600 s.
    let looks = Arc::new(AtomicU64::new(0));
    let counter = looks.clone();
    let cancel = Cancel::with_poll(move || counter.fetch_add(1, Ordering::SeqCst) + 1 >= 3);
    let started = std::time::Instant::now();
    let err = collect(&SimConfig::default(), &plan, &cancel).unwrap_err();
    assert!(matches!(err, PipelineError::Cancelled), "{err}");
    assert_eq!(looks.load(Ordering::SeqCst), 3);
    // 600 s of collection take tens of seconds; 0.2 s of it, milliseconds.
    assert!(
        started.elapsed().as_secs_f64() < 5.0,
        "{:?}",
        started.elapsed()
    );
    let short = ExcitationPlan {
        duration: 0.5,
        ..ExcitationPlan::default()
    };
    let (data, _) = collect(&SimConfig::default(), &short, &Cancel::new()).unwrap();
    assert_eq!(data.len(), 500);
}
