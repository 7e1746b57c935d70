//! What crosses the plant boundary each tick: the sensor sample out, the command in.

/// One tick's sensor data, borrowed from the plant (a simulation observation, a log record, a
/// live arm's driver buffers).
#[derive(Clone, Copy, Debug)]
pub struct SensorSample<'a> {
    /// Time, s. Must increase from sample to sample, by at most the controller's
    /// `safety.input_timeout`.
    pub t: f64,
    /// Joint angles, rad.
    pub q: &'a [f64],
    /// Joint velocities, rad/s.
    pub qd: &'a [f64],
    /// Measured joint torques, N m (output-side sensors: at rest tau_s = g(q)).
    pub tau_s: &'a [f64],
    /// Measured finger closure, fraction of the full range (0 open, 1 = 6800 Kinova units).
    pub finger_closure: f64,
}

/// The command a policy writes each tick and the plant holds for one control period. Allocate
/// once with [`Command::new`].
#[derive(Clone, Debug, PartialEq)]
pub struct Command {
    /// Joint velocities, rad/s, within the URDF velocity limits.
    pub joint_velocity: Vec<f64>,
    /// Finger target closure in [0, 1] (both fingers).
    pub finger: f64,
}

impl Command {
    /// A zero command for `dof` joints, fingers open.
    pub fn new(dof: usize) -> Self {
        Command {
            joint_velocity: vec![0.0; dof],
            finger: 0.0,
        }
    }
}

/// The loop's own copy of the sample a policy acted on: the plant's buffers move on when the
/// command is applied, and observers see the tick after that. Sized once, so a copy is three
/// `memcpy`s and no allocation.
#[derive(Clone, Debug, Default)]
pub(crate) struct HeldSample {
    t: f64,
    q: Vec<f64>,
    qd: Vec<f64>,
    tau_s: Vec<f64>,
    finger_closure: f64,
}

impl HeldSample {
    pub(crate) fn with_dof(dof: usize) -> Self {
        HeldSample {
            t: 0.0,
            q: Vec::with_capacity(dof),
            qd: Vec::with_capacity(dof),
            tau_s: Vec::with_capacity(dof),
            finger_closure: 0.0,
        }
    }

    /// Copies `s`. A sample longer than the buffers grows them once (no panic on a plant of
    /// another size); then no copy allocates.
    pub(crate) fn copy_from(&mut self, s: &SensorSample<'_>) {
        fn put(buf: &mut Vec<f64>, v: &[f64]) {
            buf.clear();
            buf.extend_from_slice(v);
        }
        self.t = s.t;
        put(&mut self.q, s.q);
        put(&mut self.qd, s.qd);
        put(&mut self.tau_s, s.tau_s);
        self.finger_closure = s.finger_closure;
    }

    pub(crate) fn view(&self) -> SensorSample<'_> {
        SensorSample {
            t: self.t,
            q: &self.q,
            qd: &self.qd,
            tau_s: &self.tau_s,
            finger_closure: self.finger_closure,
        }
    }
}
