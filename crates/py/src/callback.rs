//! A Python callable as an observer of the control loop (`Sim.run_grasp(..., on_tick=f)`):
//! each tick's record as a dict of floats and numpy arrays.

use pyo3::prelude::*;
use pyo3::types::PyDict;
use tg_controller::ControllerState;
use tg_plant::{Flow, Observer, Tick};
use tg_sim::SimTruth;

use crate::arrays::vec_out;

/// Calls `callback(tick)` every tick, taking the GIL for the call (the episode runs without
/// it). A truthy return ends the episode after that tick; an exception ends it too and is
/// raised by the caller once the episode is over ([`TickCallback::finish`]).
#[derive(Debug)]
pub(crate) struct TickCallback<'a> {
    callback: &'a Py<PyAny>,
    error: Option<PyErr>,
}

impl<'a> TickCallback<'a> {
    pub(crate) fn new(callback: &'a Py<PyAny>) -> Self {
        TickCallback {
            callback,
            error: None,
        }
    }

    /// The callback's exception, if it raised one.
    pub(crate) fn finish(self) -> PyResult<()> {
        self.error.map_or(Ok(()), Err)
    }

    fn call(&self, tick: &Tick<'_, ControllerState, SimTruth>) -> PyResult<bool> {
        Python::attach(|py| {
            let d = tick_dict(py, tick)?;
            self.callback.call1(py, (d,))?.is_truthy(py)
        })
    }
}

impl Observer<ControllerState, SimTruth> for TickCallback<'_> {
    fn observe(&mut self, tick: &Tick<'_, ControllerState, SimTruth>) -> Flow {
        if self.error.is_some() {
            return Flow::Stop;
        }
        match self.call(tick) {
            Ok(false) => Flow::Continue,
            Ok(true) => Flow::Stop,
            Err(e) => {
                self.error = Some(e);
                Flow::Stop
            }
        }
    }
}

/// The record of one tick: `t`, the sample acted on (`q`, `qd`, `tau_s` (6,), `finger_closure`),
/// the command (`joint_velocity` (6,), `finger`), the controller's `status` and estimate
/// (`wrench_hand`, `wrench_sigma` (6,), hand frame), and the truth at the sample
/// (`contact_wrench_hand` (6,), `contact`: any robot-object contact).
fn tick_dict<'py>(
    py: Python<'py>,
    tick: &Tick<'_, ControllerState, SimTruth>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let s = &tick.sample;
    d.set_item("t", s.t)?;
    d.set_item("q", vec_out(py, s.q))?;
    d.set_item("qd", vec_out(py, s.qd))?;
    d.set_item("tau_s", vec_out(py, s.tau_s))?;
    d.set_item("finger_closure", s.finger_closure)?;
    d.set_item("joint_velocity", vec_out(py, &tick.command.joint_velocity))?;
    d.set_item("finger", tick.command.finger)?;
    let state = tick.state;
    d.set_item("status", state.status.name())?;
    d.set_item("wrench_hand", vec_out(py, state.wrench.hand.as_slice()))?;
    d.set_item(
        "wrench_sigma",
        vec_out(py, state.wrench.sigma_hand.as_slice()),
    )?;
    if let Some(truth) = tick.truth {
        let t = &truth.at_sample;
        d.set_item(
            "contact_wrench_hand",
            vec_out(py, t.contact_wrench_hand.as_slice()),
        )?;
        d.set_item("contact", t.contacts.robot_object)?;
    }
    Ok(d)
}
