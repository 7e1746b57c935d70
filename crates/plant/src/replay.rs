//! A log replayed as a plant: its samples out, commands ignored.

use std::convert::Infallible;

use crate::interface::Plant;
use crate::sample::{Command, SensorSample};

/// Why a log cannot be replayed.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum ReplayError {
    /// No sample at all.
    Empty,
    /// A column whose length is not the sample count times the joint count.
    ColumnLength {
        /// The column's name (`q`, `qd`, `tau_s`).
        column: &'static str,
        /// Its length.
        len: usize,
        /// The length the times and the joint count give.
        expected: usize,
    },
}

impl std::fmt::Display for ReplayError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ReplayError::Empty => write!(f, "the log has no sample to replay"),
            ReplayError::ColumnLength {
                column,
                len,
                expected,
            } => write!(
                f,
                "column '{column}' has {len} values, the log's times and joints make {expected}"
            ),
        }
    }
}

impl std::error::Error for ReplayError {}

/// A recorded session replayed sample by sample: the policy's commands go nowhere (a log cannot
/// be steered), so the loop over a replay is offline estimation. The columns are row-major
/// (`q[k * dof + j]`); the finger closure is not logged and reads 0.
///
/// ```
/// use tg_plant::{ControlLoop, Ended, ExternalCommand, Plant, Replay, Stop};
/// let t = [0.0, 0.01, 0.02];
/// let q = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6];
/// let mut log = Replay::new(&t, &q, &[0.0; 6], &[0.0; 6], 2, 0.01).unwrap();
/// assert_eq!(log.sample().q, &[0.1, 0.2]);
/// let mut control = ControlLoop::for_plant(&log);
/// let ended = control.run(&mut log, &mut ExternalCommand::new(2), &mut [], &Stop::never()).unwrap();
/// assert_eq!((ended, control.ticks()), (Ended::PlantEnded, 3));
/// ```
#[derive(Debug, Clone)]
pub struct Replay<'a> {
    t: &'a [f64],
    q: &'a [f64],
    qd: &'a [f64],
    tau_s: &'a [f64],
    dof: usize,
    period: f64,
    next: usize,
}

impl<'a> Replay<'a> {
    /// Replays the samples at times `t` (s) of `dof` joints; `period` is the rate the consumer
    /// is told (the log's median interval, say).
    ///
    /// # Errors
    /// [`ReplayError`] for an empty log or columns of the wrong length.
    pub fn new(
        t: &'a [f64],
        q: &'a [f64],
        qd: &'a [f64],
        tau_s: &'a [f64],
        dof: usize,
        period: f64,
    ) -> Result<Self, ReplayError> {
        if t.is_empty() {
            return Err(ReplayError::Empty);
        }
        let expected = t.len() * dof;
        for (column, values) in [("q", q), ("qd", qd), ("tau_s", tau_s)] {
            if values.len() != expected {
                return Err(ReplayError::ColumnLength {
                    column,
                    len: values.len(),
                    expected,
                });
            }
        }
        Ok(Replay {
            t,
            q,
            qd,
            tau_s,
            dof,
            period,
            next: 0,
        })
    }

    /// Index of the current sample (the last one once the replay has ended).
    pub fn index(&self) -> usize {
        self.next.min(self.t.len() - 1)
    }
}

impl<'a> Plant for Replay<'a> {
    type Truth = ();
    type Error = Infallible;

    fn dof(&self) -> usize {
        self.dof
    }

    fn period(&self) -> f64 {
        self.period
    }

    fn time(&self) -> f64 {
        self.t[self.index()]
    }

    fn sample(&self) -> SensorSample<'_> {
        let k = self.index();
        let row = |v: &'a [f64]| &v[k * self.dof..(k + 1) * self.dof];
        SensorSample {
            t: self.t[k],
            q: row(self.q),
            qd: row(self.qd),
            tau_s: row(self.tau_s),
            finger_closure: 0.0,
        }
    }

    fn apply(&mut self, _command: &Command) -> Result<(), Infallible> {
        self.next += 1;
        Ok(())
    }

    fn ended(&self) -> bool {
        self.next >= self.t.len()
    }
}
