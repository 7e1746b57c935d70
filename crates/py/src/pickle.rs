//! What a pickled simulation carries: the commands since its reset, as little-endian float64
//! bytes (unpickling replays them: the simulation is deterministic); and the `__reduce__` form
//! every pickled class shares.

use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyTuple};
use pyo3::BoundObject;

use crate::errors::input_error;

/// What a class's `__reduce__` returns: its `_from_state` and `args`, so that unpickling calls
/// `_from_state(*args)` (of the object's own class, a subclass included).
pub(crate) fn reduce_to_from_state<'py, T, A>(
    slf: &Bound<'py, T>,
    args: A,
) -> PyResult<Bound<'py, PyTuple>>
where
    A: IntoPyObject<'py, Target = PyTuple>,
    A::Error: Into<PyErr>,
{
    let py = slf.py();
    let args = args.into_pyobject(py).map_err(Into::into)?.into_bound();
    let ctor = slf.as_any().get_type().getattr("_from_state")?;
    PyTuple::new(py, [ctor, args.into_any()])
}

/// One joint-velocity command and the finger target, as logged for replay.
pub(crate) type LoggedCommand = [f64; 7];

/// The log entry of a command.
pub(crate) fn log_entry(joint_velocity: &[f64; 6], finger: f64) -> LoggedCommand {
    let mut e = [0.0; 7];
    e[..6].copy_from_slice(joint_velocity);
    e[6] = finger;
    e
}

/// Little-endian float64 bytes (the pickled command log).
pub(crate) fn f64_bytes<'py>(
    py: Python<'py>,
    values: impl Iterator<Item = f64>,
) -> Bound<'py, PyBytes> {
    let bytes: Vec<u8> = values.flat_map(f64::to_le_bytes).collect();
    PyBytes::new(py, &bytes)
}

/// The inverse of [`f64_bytes`], in rows of `stride` values.
pub(crate) fn f64_rows(argument: &str, bytes: &[u8], stride: usize) -> PyResult<Vec<f64>> {
    if !bytes.len().is_multiple_of(8 * stride) {
        return Err(input_error(format!(
            "argument '{argument}' has {} bytes, not a whole number of {stride}-value rows",
            bytes.len()
        )));
    }
    Ok(bytes
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
        .collect())
}

/// The command log of [`f64_bytes`] back.
pub(crate) fn commands_from_bytes(argument: &str, bytes: &[u8]) -> PyResult<Vec<LoggedCommand>> {
    let v = f64_rows(argument, bytes, 7)?;
    Ok(v.chunks_exact(7)
        .map(|c| c.try_into().expect("7 values"))
        .collect())
}
