//! Reading numpy arguments and making numpy results.
//!
//! Inputs are float64 numpy arrays (C-contiguous) or, for convenience, Python sequences of
//! numbers. Anything else (float32 or integer arrays, strided views, wrong shapes, NaN or inf) is
//! rejected with an `InputError` naming the argument: the silent conversions numpy would do
//! (float32 -> float64, copies of strided views) hide bugs and cost time on every call.
//!
//! The fast path copies a small contiguous float64 array into a caller's stack buffer while the
//! GIL is held, without rust-numpy's borrow tracking (measured at about 100 ns per argument).

use numpy::{
    PyArray1, PyArray2, PyArrayDescrMethods, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::{PyList, PyTuple};

use crate::errors::input_error;

/// Copies a 1-D float64 argument of exactly `out.len()` values into `out`, checking finiteness.
pub(crate) fn read_into(argument: &str, obj: &Bound<'_, PyAny>, out: &mut [f64]) -> PyResult<()> {
    if let Ok(arr) = obj.cast::<PyArray1<f64>>() {
        // SAFETY: the GIL is held and the data is copied out at once; no Rust reference into
        // the array outlives this block. `as_slice` itself rejects non-contiguous arrays.
        let slice = unsafe { arr.as_slice() }.map_err(|_| not_contiguous(argument))?;
        check_len(argument, slice.len(), out.len())?;
        out.copy_from_slice(slice);
    } else {
        let v = read_fallback(argument, obj, Some(1))?.1;
        check_len(argument, v.len(), out.len())?;
        out.copy_from_slice(&v);
    }
    check_finite(argument, out)
}

/// A 1-D float64 argument of any length, checked finite.
pub(crate) fn read_vec(argument: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    let v = if let Ok(arr) = obj.cast::<PyArray1<f64>>() {
        // SAFETY: as in `read_into`.
        unsafe { arr.as_slice() }
            .map_err(|_| not_contiguous(argument))?
            .to_vec()
    } else {
        read_fallback(argument, obj, Some(1))?.1
    };
    check_finite(argument, &v)?;
    Ok(v)
}

/// A 2-D float64 argument with `cols` columns (rows x cols, C order), checked finite.
/// Returns the number of rows and the data.
pub(crate) fn read_matrix(
    argument: &str,
    obj: &Bound<'_, PyAny>,
    cols: usize,
) -> PyResult<(usize, Vec<f64>)> {
    let (shape, v) = if let Ok(arr) = obj.cast::<PyArray2<f64>>() {
        // `as_slice` also accepts Fortran order, which would be read transposed.
        if !arr.is_c_contiguous() {
            return Err(not_contiguous(argument));
        }
        // SAFETY: as in `read_into`.
        let slice = unsafe { arr.as_slice() }.map_err(|_| not_contiguous(argument))?;
        (arr.shape().to_vec(), slice.to_vec())
    } else {
        read_fallback(argument, obj, Some(2))?
    };
    if shape.len() != 2 || shape[1] != cols {
        return Err(input_error(format!(
            "argument '{argument}' must have shape (N, {cols}), got {}",
            shape_text(&shape)
        )));
    }
    if let Some(k) = v.iter().position(|x| !x.is_finite()) {
        return Err(input_error(format!(
            "argument '{argument}' holds a non-finite value at row {}, column {}",
            k / cols,
            k % cols
        )));
    }
    Ok((shape[0], v))
}

/// Explains why `obj` is not a contiguous float64 array, or converts a list/tuple of numbers.
/// Returns the shape and the values in C order.
fn read_fallback(
    argument: &str,
    obj: &Bound<'_, PyAny>,
    ndim: Option<usize>,
) -> PyResult<(Vec<usize>, Vec<f64>)> {
    if let Ok(arr) = obj.cast::<PyUntypedArray>() {
        let dtype = arr.dtype();
        let is_f64 = dtype.is_equiv_to(&numpy::dtype::<f64>(obj.py()));
        if !is_f64 {
            return Err(input_error(format!(
                "argument '{argument}' must be a float64 array, got dtype {} \
                 (convert explicitly with np.asarray({argument}, dtype=np.float64))",
                dtype.str()?
            )));
        }
        let shape = arr.shape().to_vec();
        if ndim.is_some_and(|d| d != arr.ndim()) {
            return Err(input_error(format!(
                "argument '{argument}' must be a {}-D array, got shape {}",
                ndim.unwrap_or(0),
                shape_text(&shape)
            )));
        }
        // float64 of the right rank but not accepted above: not C-contiguous (or misaligned).
        return Err(not_contiguous(argument));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let rows: Vec<Bound<'_, PyAny>> = obj.try_iter()?.collect::<PyResult<_>>()?;
        let nested = rows
            .first()
            .is_some_and(|r| r.is_instance_of::<PyList>() || r.is_instance_of::<PyTuple>());
        if ndim == Some(2) && nested {
            let mut data = Vec::new();
            let mut cols = None;
            for (i, row) in rows.iter().enumerate() {
                let r = sequence_values(argument, row)?;
                if *cols.get_or_insert(r.len()) != r.len() {
                    return Err(input_error(format!(
                        "argument '{argument}' is ragged: row {i} has {} values, row 0 has {}",
                        r.len(),
                        cols.unwrap_or(0)
                    )));
                }
                data.extend(r);
            }
            return Ok((vec![rows.len(), cols.unwrap_or(0)], data));
        }
        let v = sequence_values(argument, obj)?;
        return Ok((vec![v.len()], v));
    }
    Err(input_error(format!(
        "argument '{argument}' must be a float64 numpy array, got {}",
        obj.get_type().name()?
    )))
}

fn sequence_values(argument: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    obj.try_iter()?
        .enumerate()
        .map(|(i, item)| {
            item?.extract::<f64>().map_err(|_| {
                input_error(format!(
                    "argument '{argument}' holds a non-number at index {i}"
                ))
            })
        })
        .collect()
}

fn not_contiguous(argument: &str) -> PyErr {
    input_error(format!(
        "argument '{argument}' is not a C-contiguous array \
         (pass np.ascontiguousarray({argument}))"
    ))
}

fn check_len(argument: &str, actual: usize, expected: usize) -> PyResult<()> {
    if actual == expected {
        Ok(())
    } else {
        Err(input_error(format!(
            "argument '{argument}' has length {actual}, expected {expected}"
        )))
    }
}

pub(crate) fn check_finite(argument: &str, values: &[f64]) -> PyResult<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(index) => Err(input_error(format!(
            "argument '{argument}' holds a non-finite value at index {index}"
        ))),
    }
}

/// A finite scalar argument.
pub(crate) fn finite_scalar(argument: &str, value: f64) -> PyResult<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(input_error(format!(
            "argument '{argument}' must be finite, got {value}"
        )))
    }
}

fn shape_text(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(ToString::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// A new 1-D float64 array holding `values`.
pub(crate) fn vec_out<'py>(py: Python<'py>, values: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, values)
}

/// A new rows x cols float64 array filled by `fill(row, col)`.
pub(crate) fn matrix_out<'py>(
    py: Python<'py>,
    rows: usize,
    cols: usize,
    fill: impl Fn(usize, usize) -> f64,
) -> Bound<'py, PyArray2<f64>> {
    let arr = PyArray2::<f64>::zeros(py, [rows, cols], false);
    // SAFETY: the array was just created here, is C-contiguous and nobody else can see it yet.
    let data = unsafe { arr.as_slice_mut() }.expect("a new array is contiguous");
    for r in 0..rows {
        for c in 0..cols {
            data[r * cols + c] = fill(r, c);
        }
    }
    arr
}

/// The largest arm the fixed-size stack buffers serve; longer chains fall back to the heap.
const STACK_DOF: usize = 12;

/// A joint-sized scratch buffer on the stack (heap only for arms longer than `STACK_DOF`).
pub(crate) enum JointBuf {
    Stack([f64; STACK_DOF], usize),
    Heap(Vec<f64>),
}

impl JointBuf {
    pub(crate) fn new(n: usize) -> Self {
        if n <= STACK_DOF {
            JointBuf::Stack([0.0; STACK_DOF], n)
        } else {
            JointBuf::Heap(vec![0.0; n])
        }
    }
}

impl std::ops::Deref for JointBuf {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        match self {
            JointBuf::Stack(a, n) => &a[..*n],
            JointBuf::Heap(v) => v,
        }
    }
}

impl std::ops::DerefMut for JointBuf {
    fn deref_mut(&mut self) -> &mut [f64] {
        match self {
            JointBuf::Stack(a, n) => &mut a[..*n],
            JointBuf::Heap(v) => v,
        }
    }
}
