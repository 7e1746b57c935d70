//! Every parameter once: its dotted key, unit, allowed range and how to reach its field.
//!
//! The table is the one source of the range checks ([`ControllerParams::validate`]), of their
//! error messages (generated from the range and the unit, so a bound written here is the bound
//! the message states) and of typed access by name ([`ControllerParams::get`],
//! [`ControllerParams::set`], the Python module's `p["laws.v_dz"]` and `replace`). The few rules
//! that tie several fields together are code, after the table, in `validate_in`.

use std::fmt;

use super::limits::*;
use super::{ClosingRule, ControllerParams, MotionModel, ZRotationLaw};
use crate::error::ControllerError;

/// One end of an allowed range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Bound {
    /// The value itself is allowed.
    Closed(f64),
    /// Only values beyond it are allowed.
    Open(f64),
    /// At most the value of another parameter, by dotted key (`laws.v_dz` is bounded by
    /// `safety.max_linear_speed`).
    Param(&'static str),
    /// No bound.
    None,
}

/// The values a number may take: finite (unless infinity is allowed) and between two
/// [`Bound`]s, or exactly 0 where 0 means "off" for a parameter whose other values have a
/// lower bound above 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    /// The lower end.
    pub lo: Bound,
    /// The upper end.
    pub hi: Bound,
    /// Whether +inf is allowed (timeouts: inf = never).
    pub infinite: bool,
    /// Whether 0 is allowed outside `[lo, hi]` (0 = off).
    pub off: bool,
}

impl Range {
    const fn new(lo: Bound, hi: Bound) -> Self {
        Range {
            lo,
            hi,
            infinite: false,
            off: false,
        }
    }

    /// Finite and in `[lo, hi]`.
    pub const fn closed(lo: f64, hi: f64) -> Self {
        Self::new(Bound::Closed(lo), Bound::Closed(hi))
    }

    /// Finite and in `(lo, hi]`.
    pub const fn open_closed(lo: f64, hi: f64) -> Self {
        Self::new(Bound::Open(lo), Bound::Closed(hi))
    }

    /// Finite and `>= lo`.
    pub const fn at_least(lo: f64) -> Self {
        Self::new(Bound::Closed(lo), Bound::None)
    }

    /// Finite and `> lo`.
    pub const fn above(lo: f64) -> Self {
        Self::new(Bound::Open(lo), Bound::None)
    }

    /// `> lo`, +inf included.
    pub const fn above_or_infinite(lo: f64) -> Self {
        Range {
            infinite: true,
            ..Self::above(lo)
        }
    }

    /// Finite and in `[lo, <the parameter key>]`.
    pub const fn up_to_param(lo: f64, key: &'static str) -> Self {
        Self::new(Bound::Closed(lo), Bound::Param(key))
    }

    /// The same, or exactly 0 (off).
    pub const fn or_off(self) -> Self {
        Range { off: true, ..self }
    }

    /// Whether `v` is in the range; `param` gives the value of a [`Bound::Param`] (None: that
    /// bound is not checked).
    pub fn holds(&self, v: f64, param: impl Fn(&str) -> Option<f64>) -> bool {
        if self.off && v == 0.0 {
            return true;
        }
        let lo = match self.lo {
            Bound::Closed(x) => v >= x,
            Bound::Open(x) => v > x,
            Bound::Param(key) => param(key).is_none_or(|x| v >= x),
            Bound::None => !v.is_nan(),
        };
        let hi = match self.hi {
            Bound::Closed(x) => v <= x,
            Bound::Open(x) => v < x,
            Bound::Param(key) => param(key).is_none_or(|x| v <= x),
            Bound::None => !v.is_nan(),
        };
        (v.is_finite() || (self.infinite && v == f64::INFINITY)) && lo && hi
    }

    /// The requirement as the error message states it, e.g. `finite, in (0, 10] 1/N`.
    pub fn describe(&self, unit: &str) -> String {
        let unit = if unit.is_empty() {
            String::new()
        } else {
            format!(" {unit}")
        };
        let end = |b: Bound| match b {
            Bound::Closed(x) | Bound::Open(x) => x.to_string(),
            Bound::Param(key) => key.to_string(),
            Bound::None => String::new(),
        };
        let text = match (self.lo, self.hi) {
            (lo, Bound::None) => {
                let op = if matches!(lo, Bound::Open(_)) {
                    ">"
                } else {
                    ">="
                };
                if self.infinite {
                    format!("{op} {}{unit} (inf allowed)", end(lo))
                } else {
                    format!("finite and {op} {}{unit}", end(lo))
                }
            }
            (lo, hi) => {
                let open = if matches!(lo, Bound::Open(_)) {
                    '('
                } else {
                    '['
                };
                let close = if matches!(hi, Bound::Open(_)) {
                    ')'
                } else {
                    ']'
                };
                format!("finite, in {open}{}, {}{close}{unit}", end(lo), end(hi))
            }
        };
        if self.off {
            format!("0 (off) or {text}")
        } else {
            text
        }
    }
}

/// What kind of value a parameter holds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ParamKind {
    /// One number.
    Number,
    /// Three numbers (per axis), each in the range.
    Triple,
    /// A boolean.
    Flag,
    /// One of these names.
    Choice(&'static [&'static str]),
}

/// A parameter's value, as [`ControllerParams::get`] returns it and [`ControllerParams::set`]
/// takes it.
#[derive(Clone, Debug, PartialEq)]
pub enum ParamValue {
    /// A number.
    Number(f64),
    /// Three numbers.
    Triple([f64; 3]),
    /// A boolean.
    Flag(bool),
    /// A choice's name, e.g. `latched`.
    Choice(String),
}

impl fmt::Display for ParamValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamValue::Number(x) => write!(f, "{x}"),
            ParamValue::Triple([a, b, c]) => write!(f, "[{a}, {b}, {c}]"),
            ParamValue::Flag(b) => write!(f, "{b}"),
            ParamValue::Choice(s) => write!(f, "'{s}'"),
        }
    }
}

#[derive(Clone, Copy)]
enum Access {
    Number {
        range: Range,
        get: fn(&ControllerParams) -> &f64,
        get_mut: fn(&mut ControllerParams) -> &mut f64,
    },
    Triple {
        range: Range,
        get: fn(&ControllerParams) -> &[f64; 3],
        get_mut: fn(&mut ControllerParams) -> &mut [f64; 3],
    },
    Flag {
        get: fn(&ControllerParams) -> &bool,
        get_mut: fn(&mut ControllerParams) -> &mut bool,
    },
    Choice {
        names: &'static [&'static str],
        get: fn(&ControllerParams) -> &'static str,
        set: fn(&mut ControllerParams, &str) -> bool,
    },
}

/// One parameter of [`ControllerParams`]: its dotted key (the TOML section and field), unit
/// and allowed range. [`ControllerParams::parameters`] lists them all.
#[derive(Clone, Copy)]
pub struct Param {
    key: &'static str,
    unit: &'static str,
    access: Access,
}

impl fmt::Debug for Param {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Param")
            .field("key", &self.key)
            .field("unit", &self.unit)
            .field("kind", &self.kind())
            .field("range", &self.range())
            .finish()
    }
}

impl Param {
    /// The dotted key, e.g. `closing.contact_force`.
    pub fn key(&self) -> &'static str {
        self.key
    }

    /// The section, e.g. `closing`.
    pub fn section(&self) -> &'static str {
        self.key.split_once('.').map_or(self.key, |(s, _)| s)
    }

    /// The field within the section, e.g. `contact_force`.
    pub fn field(&self) -> &'static str {
        self.key.split_once('.').map_or(self.key, |(_, f)| f)
    }

    /// The SI unit ("" for ratios, fractions and choices).
    pub fn unit(&self) -> &'static str {
        self.unit
    }

    /// What kind of value it holds.
    pub fn kind(&self) -> ParamKind {
        match self.access {
            Access::Number { .. } => ParamKind::Number,
            Access::Triple { .. } => ParamKind::Triple,
            Access::Flag { .. } => ParamKind::Flag,
            Access::Choice { names, .. } => ParamKind::Choice(names),
        }
    }

    /// The allowed range of a number (of each of a triple's numbers).
    pub fn range(&self) -> Option<Range> {
        match self.access {
            Access::Number { range, .. } | Access::Triple { range, .. } => Some(range),
            _ => None,
        }
    }

    /// What the value must satisfy, as the error messages say it.
    pub fn requirement(&self) -> String {
        match self.access {
            Access::Number { range, .. } | Access::Triple { range, .. } => {
                range.describe(self.unit)
            }
            Access::Flag { .. } => "true or false".to_string(),
            Access::Choice { names, .. } => one_of(names),
        }
    }

    /// Its value in `p`.
    pub fn get(&self, p: &ControllerParams) -> ParamValue {
        match self.access {
            Access::Number { get, .. } => ParamValue::Number(*get(p)),
            Access::Triple { get, .. } => ParamValue::Triple(*get(p)),
            Access::Flag { get, .. } => ParamValue::Flag(*get(p)),
            Access::Choice { get, .. } => ParamValue::Choice(get(p).to_string()),
        }
    }

    /// Sets its value in `p`, checked against its own range (a bound that names another
    /// parameter, and the rules that tie several fields together, are
    /// [`ControllerParams::validate`]'s, once every change is made). `p` is unchanged on error.
    ///
    /// # Errors
    /// [`ControllerError::InvalidParameter`] for a number out of its range,
    /// [`ControllerError::ParameterType`] for a value of another kind or an unknown choice.
    pub fn set(&self, p: &mut ControllerParams, value: ParamValue) -> Result<(), ControllerError> {
        let own = |range: Range, v: f64, field: String| {
            if range.holds(v, |_| None) {
                Ok(())
            } else {
                Err(ControllerError::InvalidParameter {
                    file: IN_MEMORY.to_string(),
                    field,
                    value: v,
                    requirement: range.describe(self.unit),
                })
            }
        };
        match (self.access, value) {
            (Access::Number { range, get_mut, .. }, ParamValue::Number(v)) => {
                own(range, v, self.key.to_string())?;
                *get_mut(p) = v;
            }
            (Access::Triple { range, get_mut, .. }, ParamValue::Triple(v)) => {
                for (i, &x) in v.iter().enumerate() {
                    own(range, x, format!("{}[{i}]", self.key))?;
                }
                *get_mut(p) = v;
            }
            (Access::Flag { get_mut, .. }, ParamValue::Flag(v)) => *get_mut(p) = v,
            (Access::Choice { set, names, .. }, ParamValue::Choice(name)) => {
                if !set(p, &name) {
                    let got = ParamValue::Choice(name).to_string();
                    return Err(self.wrong_type(&format!("one of {}", one_of(names)), &got));
                }
            }
            (_, other) => return Err(self.wrong_type(&self.expected(), &other.to_string())),
        }
        Ok(())
    }

    /// "a number", "3 numbers", ...: what [`Param::set`] takes.
    fn expected(&self) -> String {
        match self.kind() {
            ParamKind::Number => "a number".to_string(),
            ParamKind::Triple => "3 numbers".to_string(),
            ParamKind::Flag => "true or false".to_string(),
            ParamKind::Choice(names) => format!("one of {}", one_of(names)),
        }
    }

    fn wrong_type(&self, expected: &str, got: &str) -> ControllerError {
        ControllerError::ParameterType {
            key: self.key.to_string(),
            expected: expected.to_string(),
            got: got.to_string(),
        }
    }

    /// The first value of `p` outside its range, as the error.
    fn check(&self, p: &ControllerParams, file: &str) -> Result<(), ControllerError> {
        let bound = |key: &str| param(key).and_then(|b| b.number(p));
        let fail = |field: String, value: f64, range: Range| ControllerError::InvalidParameter {
            file: file.to_string(),
            field,
            value,
            requirement: range.describe(self.unit),
        };
        match self.access {
            Access::Number { range, get, .. } => {
                let v = *get(p);
                if !range.holds(v, bound) {
                    return Err(fail(self.key.to_string(), v, range));
                }
            }
            Access::Triple { range, get, .. } => {
                for (i, &v) in get(p).iter().enumerate() {
                    if !range.holds(v, bound) {
                        return Err(fail(format!("{}[{i}]", self.key), v, range));
                    }
                }
            }
            Access::Flag { .. } | Access::Choice { .. } => {}
        }
        Ok(())
    }

    fn number(&self, p: &ControllerParams) -> Option<f64> {
        match self.access {
            Access::Number { get, .. } => Some(*get(p)),
            _ => None,
        }
    }

    /// Whether its range names another parameter (checked after the others, so a bad bound is
    /// reported as itself rather than as the fields it bounds).
    fn bounded_by_another(&self) -> bool {
        self.range()
            .is_some_and(|r| matches!(r.lo, Bound::Param(_)) || matches!(r.hi, Bound::Param(_)))
    }
}

/// `'a', 'b', 'c'`.
fn one_of(names: &[&str]) -> String {
    names
        .iter()
        .map(|n| format!("'{n}'"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The label of parameters that did not come from a file.
pub(super) const IN_MEMORY: &str = "in-memory parameters";

/// The parameter with this dotted key.
fn param(key: &str) -> Option<&'static Param> {
    PARAMS.iter().find(|p| p.key == key)
}

/// The parameter with this dotted key, or the error naming what the section has.
pub(super) fn lookup(key: &str) -> Result<&'static Param, ControllerError> {
    param(key).ok_or_else(|| {
        let (section, _) = key.split_once('.').unwrap_or((key, ""));
        let fields: Vec<&str> = PARAMS
            .iter()
            .filter(|p| p.section() == section)
            .map(Param::field)
            .collect();
        let known = if fields.is_empty() {
            let mut sections: Vec<&str> = PARAMS.iter().map(Param::section).collect();
            sections.dedup();
            format!("the sections are: {}", sections.join(", "))
        } else if key == section {
            format!(
                "'{section}' is a section; its fields: {}",
                fields.join(", ")
            )
        } else {
            format!("'{section}' has: {}", fields.join(", "))
        };
        ControllerError::UnknownParameter {
            key: key.to_string(),
            known,
        }
    })
}

/// Every range of the table, the bounds that name another parameter last.
pub(super) fn check_ranges(p: &ControllerParams, file: &str) -> Result<(), ControllerError> {
    let (own, bounded): (Vec<&Param>, Vec<&Param>) =
        PARAMS.iter().partition(|q| !q.bounded_by_another());
    own.into_iter()
        .chain(bounded)
        .try_for_each(|q| q.check(p, file))
}

/// A number field: `number!(section.field, "unit", range)`.
macro_rules! number {
    ($section:ident . $field:ident, $unit:expr, $range:expr) => {
        Param {
            key: concat!(stringify!($section), ".", stringify!($field)),
            unit: $unit,
            access: Access::Number {
                range: $range,
                get: |p| &p.$section.$field,
                get_mut: |p| &mut p.$section.$field,
            },
        }
    };
}

/// A field of three numbers (per axis).
macro_rules! triple {
    ($section:ident . $field:ident, $unit:expr, $range:expr) => {
        Param {
            key: concat!(stringify!($section), ".", stringify!($field)),
            unit: $unit,
            access: Access::Triple {
                range: $range,
                get: |p| &p.$section.$field,
                get_mut: |p| &mut p.$section.$field,
            },
        }
    };
}

/// A boolean field.
macro_rules! flag {
    ($section:ident . $field:ident) => {
        Param {
            key: concat!(stringify!($section), ".", stringify!($field)),
            unit: "",
            access: Access::Flag {
                get: |p| &p.$section.$field,
                get_mut: |p| &mut p.$section.$field,
            },
        }
    };
}

/// An enum field whose type has `NAMES`, `name` and `from_name`.
macro_rules! choice {
    ($section:ident . $field:ident, $ty:ty) => {
        Param {
            key: concat!(stringify!($section), ".", stringify!($field)),
            unit: "",
            access: Access::Choice {
                names: &<$ty>::NAMES,
                get: |p| p.$section.$field.name(),
                set: |p, name| match <$ty>::from_name(name) {
                    Some(v) => {
                        p.$section.$field = v;
                        true
                    }
                    None => false,
                },
            },
        }
    };
}

/// The table below: each section named once, as in the TOML files, and under it its fields, each
/// written `number!(field, ...)` (or `triple!`, `flag!`, `choice!`) and given to that macro as
/// `section.field`. Rustfmt leaves a braced macro's body as written, so each parameter keeps
/// one line rather than the five it took when its range did not fit a call's width.
macro_rules! table {
    ($($section:ident { $($kind:ident!($field:ident $($rest:tt)*),)* })*) => {
        &[$($($kind!($section.$field $($rest)*),)*)*]
    };
}

const GAIN: Range = Range::closed(0.0, MAX_GAIN);
const DAMPING_RATIO: Range = Range::closed(0.0, MAX_DAMPING_RATIO);
const LOW_PASS: Range = Range::closed(0.0, MAX_LOW_PASS_HZ);
const NON_NEGATIVE: Range = Range::at_least(0.0);
const POSITIVE: Range = Range::above(0.0);
const TIMEOUT: Range = Range::above_or_infinite(0.0);
const FRACTION: Range = Range::closed(0.0, 1.0);
const HAND_SPEED: Range = Range::up_to_param(0.0, "safety.max_linear_speed");

/// Every parameter, in the order of the structs (and of the TOML files).
pub(super) static PARAMS: &[Param] = table! {
    laws {
        number!(v_dz, "m/s", HAND_SPEED),
        number!(alpha_vx, "(m/s^2)/N", GAIN),
        number!(alpha_vy, "(m/s^2)/N", GAIN),
        number!(alpha_vz, "1/N", Range::open_closed(0.0, MAX_GAIN)),
        number!(alpha_wx, "(rad/s^2)/(N m)", GAIN),
        number!(alpha_wy, "(rad/s^2)/(N m)", GAIN),
        number!(alpha_wz, "(rad/s^2)/(N m)", GAIN),
        number!(beta_wz, "m", Range::closed(-MAX_BETA_WZ, MAX_BETA_WZ)),
        triple!(b_v, "1/s", DAMPING_RATIO),
        triple!(b_w, "1/s", DAMPING_RATIO),
        choice!(z_rotation, ZRotationLaw),
        flag!(align_before_contact),
    }
    estimator {
        triple!(deadband_force, "N", NON_NEGATIVE),
        triple!(deadband_torque, "N m", NON_NEGATIVE),
        number!(low_pass_hz, "Hz", LOW_PASS),
        number!(tare_time, "s", Range::closed(0.0, MAX_TARE_TIME)),
        number!(zero_tracking_time, "s",
            Range::closed(MIN_ZERO_TRACKING_TIME, MAX_ZERO_TRACKING_TIME).or_off()),
        choice!(motion, MotionModel),
        number!(observer_gain, "1/s", Range::open_closed(0.0, MAX_OBSERVER_GAIN)),
    }
    damping {
        number!(manipulability_threshold, "m^3", NON_NEGATIVE),
        number!(max_damping, "", NON_NEGATIVE),
    }
    closing {
        choice!(rule, ClosingRule),
        number!(contact_force, "N", POSITIVE),
        number!(contact_torque, "N m", POSITIVE),
        number!(contact_sigma, "", NON_NEGATIVE),
        number!(contact_hold_time, "s", Range::closed(0.0, MAX_CONTACT_HOLD_TIME)),
        number!(contact_sustained_time, "s", Range::closed(0.0, MAX_CONTACT_SUSTAINED_TIME)),
        number!(contact_min_travel, "m", Range::closed(0.0, MAX_CONTACT_MIN_TRAVEL)),
        number!(settle_force_tolerance, "N", POSITIVE),
        number!(settle_force_band, "N", POSITIVE),
        number!(settle_lateral_band, "N", POSITIVE),
        number!(settle_tilt_band, "N m", POSITIVE),
        number!(settle_twist_band, "N m", POSITIVE),
        number!(settle_hold_time, "s", POSITIVE),
        number!(settle_low_pass_hz, "Hz", LOW_PASS),
        number!(regulation_timeout, "s", TIMEOUT),
        number!(speed, "1/s", Range::open_closed(0.0, MAX_CLOSING_SPEED)),
        number!(max_closure, "", FRACTION),
        number!(convergence_force_scale, "N", POSITIVE),
        number!(convergence_lateral_scale, "N", POSITIVE),
        number!(convergence_torque_scale, "N m", POSITIVE),
        flag!(approach_while_closing),
        number!(stall_time, "s", POSITIVE),
        number!(stall_progress, "", POSITIVE),
        number!(stall_margin, "", POSITIVE),
        number!(min_grasp_closure, "", NON_NEGATIVE),
        number!(full_closure, "", POSITIVE),
        number!(settle_time, "s", NON_NEGATIVE),
        number!(approach_timeout, "s", TIMEOUT),
        number!(grasp_timeout, "s", TIMEOUT),
    }
    lift {
        number!(speed, "m/s", HAND_SPEED),
        number!(height, "m", Range::closed(0.0, MAX_LIFT_HEIGHT)),
        number!(weigh_delay, "s", NON_NEGATIVE),
    }
    safety {
        number!(force_limit, "N", Range::open_closed(0.0, MAX_FORCE_LIMIT)),
        number!(torque_limit, "N m", Range::open_closed(0.0, MAX_TORQUE_LIMIT)),
        number!(retreat_speed, "m/s", HAND_SPEED),
        number!(retreat_angular_speed, "rad/s",
            Range::up_to_param(0.0, "safety.max_angular_speed")),
        number!(retreat_time, "s", Range::closed(0.0, MAX_RETREAT_TIME)),
        number!(max_linear_speed, "m/s", Range::open_closed(0.0, MAX_HAND_LINEAR_SPEED)),
        number!(max_angular_speed, "rad/s", Range::open_closed(0.0, MAX_HAND_ANGULAR_SPEED)),
        number!(input_timeout, "s", TIMEOUT),
        number!(slow_manipulability, "m^3", NON_NEGATIVE),
        number!(min_singular_scale, "", FRACTION),
        number!(joint_limit_margin, "rad", NON_NEGATIVE),
        number!(joint_limit_horizon, "s", POSITIVE),
    }
};
