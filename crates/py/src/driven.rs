//! A simulation driven from Python (`Sim.step`, `SimBatch.step`, an unpickled `Sim` replaying
//! its commands): the control loop's own tick, with the caller as the policy and the episode's
//! grader as the observer, so Python steps exactly what `run_episode` and the grasp step.

use tg_plant::{ControlLoop, ExternalCommand};
use tg_sim::{EpisodeGrader, SimError};

use crate::pickle::{log_entry, LoggedCommand};

/// One environment: the simulation, its grader since the last reset, the loop that ticks it,
/// and every command since the reset (pickling replays them).
#[derive(Debug)]
pub(crate) struct Driven {
    pub(crate) sim: tg_sim::Sim,
    /// Grades the episode since the last reset from every physics step's truth.
    pub(crate) grader: EpisodeGrader,
    pub(crate) log: Vec<LoggedCommand>,
    control: ControlLoop,
    caller: ExternalCommand,
}

impl Driven {
    pub(crate) fn new(sim: tg_sim::Sim) -> Self {
        Driven {
            grader: EpisodeGrader::begin(sim.step_truth()),
            control: ControlLoop::new(6),
            caller: ExternalCommand::new(6),
            sim,
            log: Vec::new(),
        }
    }

    /// A new episode with `seed`; on error the environment is as the simulation's reset left
    /// it (reset again before stepping).
    pub(crate) fn reset(&mut self, seed: u64) -> Result<(), SimError> {
        self.sim.reset(seed)?;
        self.grader = EpisodeGrader::begin(self.sim.step_truth());
        self.log.clear();
        Ok(())
    }

    /// One control period holding the command, graded and logged. The grader's stop at
    /// success is the caller's business here (the run goes on as long as it steps).
    pub(crate) fn step(&mut self, joint_velocity: &[f64; 6], finger: f64) -> Result<(), SimError> {
        let command = &mut self.caller.command;
        command.joint_velocity.copy_from_slice(joint_velocity);
        command.finger = finger;
        self.control
            .tick(&mut self.sim, &mut self.caller, &mut [&mut self.grader])?;
        self.log.push(log_entry(joint_velocity, finger));
        Ok(())
    }

    /// Replays `log` (right after a reset), grading and logging it again.
    pub(crate) fn replay(&mut self, log: &[LoggedCommand]) -> Result<(), SimError> {
        for e in log {
            let mut joint_velocity = [0.0; 6];
            joint_velocity.copy_from_slice(&e[..6]);
            self.step(&joint_velocity, e[6])?;
        }
        Ok(())
    }
}
