//! The bounds of the parameters' ranges that are not plain signs: named, with why each is
//! what it is. The parameter table (`params/table.rs`) is their one user in the checks.

/// Upper bound of `safety.max_linear_speed`, m/s: the maximum Cartesian speed of Kinova's
/// specification of the Mico arm as commonly quoted (20 cm/s; not checked against a Kinova
/// document here; the URDF gives joint limits only). Every other hand speed (`laws.v_dz`,
/// `lift.speed`, `safety.retreat_speed`) is bounded by the cap itself.
pub const MAX_HAND_LINEAR_SPEED: f64 = 0.2;
/// Upper bound of `safety.max_angular_speed`, rad/s: the wrist joints' URDF velocity limit
/// (48 deg/s); one wrist joint alone turns the hand this fast.
pub const MAX_HAND_ANGULAR_SPEED: f64 = 0.8378;
/// Upper bound of `estimator.tare_time`, s.
pub const MAX_TARE_TIME: f64 = 1.0;
/// Lower bound of a non-zero `estimator.zero_tracking_time`, s: a faster zero would follow the
/// first rise of a touch itself (the tracking stops at half the contact threshold, and a 1 s
/// time constant follows a rise that takes 50 ms to get there by under 5 %).
pub const MIN_ZERO_TRACKING_TIME: f64 = 1.0;
/// Upper bound of `estimator.zero_tracking_time`, s: the sensors' drift (120 s time constant
/// in the simulation) must still be followed.
pub const MAX_ZERO_TRACKING_TIME: f64 = 60.0;
/// Upper bound of `closing.contact_hold_time`, s: a touch confirmed later than this has already
/// pressed for a second at the approach speed.
pub const MAX_CONTACT_HOLD_TIME: f64 = 1.0;
/// Upper bound of `closing.speed`, fraction of the full finger range per second: full closure
/// in a tenth of a second is already faster than the fingers move.
pub const MAX_CLOSING_SPEED: f64 = 10.0;
/// Upper bound of `closing.contact_sustained_time`, s: a sixth of the default approach
/// timeout, so a steady push is still confirmed before the approach gives up.
pub const MAX_CONTACT_SUSTAINED_TIME: f64 = 10.0;
/// The farthest the hand may travel during the tare, m: `tare_time * v_dz` must not exceed it.
/// Every start must leave at least [`MIN_START_GAP`] between the palm and the object, so the
/// tare window always closes before the hand can touch anything (on a real arm too: place the
/// hand at least that far from the object).
pub const MAX_TARE_TRAVEL: f64 = 0.005;
/// The smallest palm-to-object gap a start may have, m (twice [`MAX_TARE_TRAVEL`]). The
/// simulation's object files are checked against the same figure (`tg_sim::object::limits::MIN_START_GAP`).
pub const MIN_START_GAP: f64 = 0.01;
/// Upper bound of `closing.contact_min_travel`, m (half of [`MIN_START_GAP`]): the check must
/// end before the approach can reach an object placed by the rules.
pub const MAX_CONTACT_MIN_TRAVEL: f64 = 0.005;
/// Upper bound of `safety.force_limit`, N: about what the 80 N m shoulder can push at the
/// Mico's 0.7 m reach (114 N), and below the fingers' 120 N actuator.
pub const MAX_FORCE_LIMIT: f64 = 100.0;
/// Upper bound of `safety.torque_limit`, N m: the wrist joints' effort limit.
pub const MAX_TORQUE_LIMIT: f64 = 20.0;
/// Upper bound of the feedback gains `alpha_*` (per N or per N m). At the force limit a gain of
/// 10 asks for 1000 m/s^2; the speed caps bound the result anyway, larger gains only chatter.
pub const MAX_GAIN: f64 = 10.0;
/// Upper bound of |beta_wz|, m: a lever arm larger than the hand is not a torque-per-force.
pub const MAX_BETA_WZ: f64 = 0.5;
/// Upper bound of the damping-to-inertia ratios `b_v`, `b_w`, 1/s: at the real Mico's 100 Hz
/// command rate b dt stays at or below 1, where the discretised velocity dynamics are well damped.
pub const MAX_DAMPING_RATIO: f64 = 100.0;
/// Upper bound of `estimator.low_pass_hz`: the Nyquist frequency of 1 kHz sampling.
pub const MAX_LOW_PASS_HZ: f64 = 500.0;
/// Upper bound of `estimator.observer_gain`, 1/s: a 1 ms time constant, one tick at 1 kHz;
/// a faster observer passes the velocity's differentiation noise unfiltered.
pub const MAX_OBSERVER_GAIN: f64 = 1000.0;
/// Upper bound of `safety.retreat_time`, s (at most 5 cm of retreat at 1 cm/s).
pub const MAX_RETREAT_TIME: f64 = 5.0;
/// Upper bound of `lift.height`, m.
pub const MAX_LIFT_HEIGHT: f64 = 0.5;
