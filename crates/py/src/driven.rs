//! A simulation driven from Python (`Sim.step`, `SimBatch.step`, an unpickled `Sim` replaying
//! its commands): the control loop's own tick, with the caller as the policy and the episode's
//! grader as the observer, so Python steps exactly what `run_episode` and the grasp step.

use tg_plant::{ControlLoop, ExternalCommand};
use tg_sim::{EpisodeGrader, SimError};

use crate::pickle::{log_entry, LoggedCommand};

/// The most commands an environment keeps for pickling since its reset: 2 minutes at 1 kHz
/// (20 at 100 Hz, twice `run_grasp`'s default episode), 56 bytes each, so 6.7 MB at most, and
/// an unpickling that replays at most about 4 s of simulation. A simulation's state (rapier's
/// world, the sensor noise) is rebuilt by replaying the commands from the reset, not stored;
/// an episode stepped longer than this drops its log (memory stays bounded however long it
/// runs) and can no longer be pickled until the next reset.
pub(crate) const MAX_REPLAY_COMMANDS: usize = 120_000;

/// One environment: the simulation, its grader since the last reset, the loop that ticks it,
/// and the commands since the reset (pickling replays them), up to [`MAX_REPLAY_COMMANDS`].
#[derive(Debug)]
pub(crate) struct Driven {
    pub(crate) sim: tg_sim::Sim,
    /// Grades the episode since the last reset from every physics step's truth.
    pub(crate) grader: EpisodeGrader,
    log: Vec<LoggedCommand>,
    /// Control periods stepped since the reset (the log holds them all while at most
    /// [`MAX_REPLAY_COMMANDS`]).
    steps: u64,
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
            steps: 0,
        }
    }

    /// The commands since the reset, for pickling.
    ///
    /// # Errors
    /// `SimulationError` when the episode ran past [`MAX_REPLAY_COMMANDS`] (the log was dropped).
    pub(crate) fn replay_log(&self) -> pyo3::PyResult<&[LoggedCommand]> {
        if self.steps > MAX_REPLAY_COMMANDS as u64 {
            return Err(crate::errors::SimulationError::new_err(format!(
                "cannot pickle this simulation: it stepped {} control periods since its reset, \
                 and pickling replays the commands since the reset, kept for at most \
                 {MAX_REPLAY_COMMANDS} (2 min at 1 kHz, 6.7 MB); pickle it earlier, or after \
                 reset()",
                self.steps
            )));
        }
        Ok(&self.log)
    }

    /// A new episode with `seed`; on error the environment is as the simulation's reset left
    /// it (reset again before stepping).
    pub(crate) fn reset(&mut self, seed: u64) -> Result<(), SimError> {
        self.sim.reset(seed)?;
        self.grader = EpisodeGrader::begin(self.sim.step_truth());
        self.log.clear();
        self.steps = 0;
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
        self.steps += 1;
        if self.log.len() < MAX_REPLAY_COMMANDS {
            self.log.push(log_entry(joint_velocity, finger));
        } else if !self.log.is_empty() {
            // Past the bound: the memory is given back, pickling refuses until the reset.
            self.log = Vec::new();
        }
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
