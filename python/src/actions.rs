//! Reading a joint action from Python: a NumPy integer array of shape `[B, N]`, any integer
//! dtype, any memory order, checked completely (type, dtype, shape, range) before anything is
//! stepped, into a reused `u8` buffer (no allocation per step).

use numpy::{Element, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

/// Number of actions, [`pgl_env::Action`] order.
const N_ACTIONS: i128 = pgl_env::Action::COUNT as i128;

/// Checks `obj` and writes it into `out` (`[b * n]`, row-major).
pub fn read_actions(obj: &Bound<'_, PyAny>, b: usize, n: usize, out: &mut [u8]) -> PyResult<()> {
    macro_rules! by_dtype {
        ($($t:ty),*) => {
            $(
                if let Ok(a) = obj.cast::<PyArrayDyn<$t>>() {
                    return copy_checked(a, b, n, out, |v: $t| v as i128);
                }
            )*
        };
    }
    by_dtype!(i64, i32, u8, i8, i16, u16, u32, u64);
    let dtype = obj
        .getattr("dtype")
        .and_then(|d| d.str().map(|s| s.to_string()));
    Err(match dtype {
        Ok(d) => PyTypeError::new_err(format!(
            "actions: dtype {d} is not allowed; use an integer dtype (int64, int32, uint8, ...) with values 0..=6"
        )),
        Err(_) => PyTypeError::new_err(format!(
            "actions: expected a numpy integer array of shape [{b}, {n}], got {}",
            obj.get_type().name().map_or("?".into(), |s| s.to_string())
        )),
    })
}

fn copy_checked<T: Element + Copy>(
    a: &Bound<'_, PyArrayDyn<T>>,
    b: usize,
    n: usize,
    out: &mut [u8],
    wide: impl Fn(T) -> i128,
) -> PyResult<()> {
    if a.shape() != [b, n] {
        return Err(PyValueError::new_err(format!(
            "actions: shape {:?} is not allowed; expected [{b}, {n}] (environments, UAVs)",
            a.shape()
        )));
    }
    let ro = a.readonly();
    let view = ro.as_array();
    let check = |i: usize, v: T| -> PyResult<u8> {
        let w = wide(v);
        if (0..N_ACTIONS).contains(&w) {
            Ok(w as u8)
        } else {
            Err(PyValueError::new_err(format!(
                "actions[{}, {}]: {w} is not an action; allowed: 0..=6 (+x, -x, +y, -y, +z, -z, stay)",
                i / n,
                i % n
            )))
        }
    };
    match view.as_slice() {
        // The usual case: a C-contiguous array.
        Some(xs) => {
            for (i, (&v, slot)) in xs.iter().zip(out.iter_mut()).enumerate() {
                *slot = check(i, v)?;
            }
        }
        None => {
            for (i, (&v, slot)) in view.iter().zip(out.iter_mut()).enumerate() {
                *slot = check(i, v)?;
            }
        }
    }
    Ok(())
}
