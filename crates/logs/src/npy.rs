//! A reader of NumPy's `.npy` format (versions 1-3) for float64 arrays: the magic string, the
//! version, the header length, a Python-literal dict with `descr`, `fortran_order` and `shape`,
//! then the data (<https://numpy.org/doc/stable/reference/generated/numpy.lib.format.html>).

/// A float64 array: its shape and its values in C (row-major) order.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Array {
    pub(crate) shape: Vec<usize>,
    pub(crate) values: Vec<f64>,
}

/// Parses `.npy` bytes holding a float64 array (`<f8` or `>f8`; Fortran order is transposed
/// into C order). The error is the message for [`crate::LogError::Npy`].
pub(crate) fn parse(bytes: &[u8]) -> Result<Array, String> {
    const MAGIC: &[u8] = b"\x93NUMPY";
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err("not an .npy array (no \\x93NUMPY magic string)".into());
    }
    let (major, minor) = (bytes[6], bytes[7]);
    let (header_len, start): (usize, usize) = match major {
        1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10),
        2 | 3 => {
            if bytes.len() < 12 {
                return Err("the header length is cut short".into());
            }
            let n = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
            (usize::try_from(n).unwrap_or(usize::MAX), 12)
        }
        _ => {
            return Err(format!(
                ".npy version {major}.{minor} is not read (1.0-3.0 are)"
            ))
        }
    };
    let end = start
        .checked_add(header_len)
        .filter(|&e| e <= bytes.len())
        .ok_or_else(|| format!("the header ({header_len} bytes) runs past the end of the array"))?;
    let header = std::str::from_utf8(&bytes[start..end])
        .map_err(|_| "the header is not text".to_string())?;
    let descr = string_value(header, "descr")?;
    let big_endian = match descr.as_str() {
        "<f8" | "=f8" | "|f8" => false,
        ">f8" => true,
        other => {
            return Err(format!(
                "dtype '{other}' is not float64 ('<f8'): the log's arrays are float64"
            ))
        }
    };
    let fortran = match raw_value(header, "fortran_order")?.trim() {
        "False" => false,
        "True" => true,
        other => return Err(format!("fortran_order '{other}' is neither True nor False")),
    };
    let shape = shape_value(header)?;
    let count = shape
        .iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .ok_or_else(|| format!("shape {shape:?} overflows"))?;
    let data = &bytes[end..];
    if Some(data.len()) != count.checked_mul(8) {
        return Err(format!(
            "shape {shape:?} needs {count} values ({} bytes), the array has {} bytes of data",
            count.saturating_mul(8),
            data.len()
        ));
    }
    let mut values: Vec<f64> = data
        .chunks_exact(8)
        .map(|c| {
            let b = [c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]];
            if big_endian {
                f64::from_be_bytes(b)
            } else {
                f64::from_le_bytes(b)
            }
        })
        .collect();
    if fortran && shape.len() == 2 {
        let (rows, cols) = (shape[0], shape[1]);
        let mut c_order = vec![0.0; values.len()];
        for r in 0..rows {
            for c in 0..cols {
                c_order[r * cols + c] = values[c * rows + r];
            }
        }
        values = c_order;
    } else if fortran && shape.len() > 2 {
        return Err(format!(
            "a Fortran-order array of {} dimensions is not read",
            shape.len()
        ));
    }
    Ok(Array { shape, values })
}

/// The text after `'key':` up to the next top-level comma or the closing brace.
fn raw_value<'h>(header: &'h str, key: &str) -> Result<&'h str, String> {
    let pattern = format!("'{key}':");
    let at = header
        .find(&pattern)
        .ok_or_else(|| format!("the header has no '{key}'"))?;
    let rest = &header[at + pattern.len()..];
    let mut depth = 0usize;
    for (i, ch) in rest.char_indices() {
        match ch {
            '(' | '[' => depth += 1,
            ')' | ']' => depth = depth.saturating_sub(1),
            ',' | '}' if depth == 0 => return Ok(&rest[..i]),
            _ => {}
        }
    }
    Err(format!("the header's '{key}' is not terminated"))
}

/// A quoted string value.
fn string_value(header: &str, key: &str) -> Result<String, String> {
    let raw = raw_value(header, key)?.trim();
    let inner = raw
        .strip_prefix('\'')
        .and_then(|s| s.strip_suffix('\''))
        .ok_or_else(|| format!("the header's '{key}' is not a string (a structured dtype?)"))?;
    Ok(inner.to_string())
}

/// The `shape` tuple.
fn shape_value(header: &str) -> Result<Vec<usize>, String> {
    let raw = raw_value(header, "shape")?.trim();
    let inner = raw
        .strip_prefix('(')
        .and_then(|s| s.strip_suffix(')'))
        .ok_or_else(|| format!("the header's shape '{raw}' is not a tuple"))?;
    inner
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.trim_end_matches('L')
                .parse::<usize>()
                .map_err(|_| format!("the header's shape '{raw}' has a dimension '{s}'"))
        })
        .collect()
}

#[cfg(test)]
/// An `.npy` file of float64 values in C order (for tests and fixtures): version 1.0, header
/// padded to 64 bytes as NumPy writes it.
pub(crate) fn write_f64(shape: &[usize], values: &[f64]) -> Vec<u8> {
    write_raw(
        "<f8",
        shape,
        &values
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect::<Vec<_>>(),
    )
}

#[cfg(test)]
/// An `.npy` file with any `descr` and raw data bytes (for tests of the errors).
pub(crate) fn write_raw(descr: &str, shape: &[usize], data: &[u8]) -> Vec<u8> {
    write_header(descr, false, shape, data)
}

#[cfg(test)]
/// [`write_raw`] with the Fortran-order flag.
fn write_header(descr: &str, fortran: bool, shape: &[usize], data: &[u8]) -> Vec<u8> {
    let order = if fortran { "True" } else { "False" };
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape_text = match dims.len() {
        1 => format!("({},)", dims[0]),
        _ => format!("({})", dims.join(", ")),
    };
    let mut header =
        format!("{{'descr': '{descr}', 'fortran_order': {order}, 'shape': {shape_text}, }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(data);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_fortran_order() {
        let a = parse(&write_f64(&[2, 3], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0])).unwrap();
        assert_eq!(a.shape, vec![2, 3]);
        assert_eq!(a.values, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let data: Vec<u8> = [1.0f64, 4.0, 2.0, 5.0, 3.0, 6.0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let a = parse(&write_header("<f8", true, &[2, 3], &data)).unwrap();
        assert_eq!(a.values, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let big: Vec<u8> = [1.5f64].iter().flat_map(|v| v.to_be_bytes()).collect();
        assert_eq!(
            parse(&write_raw(">f8", &[1], &big)).unwrap().values,
            vec![1.5]
        );
        let one = parse(&write_f64(&[3], &[1.0, 2.0, 3.0])).unwrap();
        assert_eq!(one.shape, vec![3]);
    }

    #[test]
    fn bad_arrays_are_refused_with_what_is_wrong() {
        let int = write_raw("<i8", &[2], &[0; 16]);
        assert!(parse(&int)
            .unwrap_err()
            .contains("dtype '<i8' is not float64"));
        let short = write_raw("<f8", &[2, 7], &[0; 8 * 13]);
        assert!(parse(&short).unwrap_err().contains("needs 14 values"));
        assert!(parse(b"PK\x03\x04....").unwrap_err().contains("magic"));
        let mut huge = write_f64(&[1], &[1.0]);
        huge[8] = 0xff;
        huge[9] = 0xff;
        assert!(parse(&huge).unwrap_err().contains("runs past the end"));
        let mut v9 = write_f64(&[1], &[1.0]);
        v9[6] = 9;
        assert!(parse(&v9).unwrap_err().contains("version 9.0"));
    }
}
