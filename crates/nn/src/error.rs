//! Typed errors of `pgl-nn`, returned at every public boundary: a layer called with slices of
//! the wrong length, a parameter name that is missing or duplicated, a checkpoint whose tensors
//! do not match the model. The hot-path code validates shapes once per call and never panics on
//! bad input.

use thiserror::Error;

/// Everything that can go wrong in `pgl-nn`.
#[derive(Debug, Error)]
pub enum NnError {
    /// A buffer handed to a layer has the wrong number of elements.
    #[error("{what}: expected {expected} elements, got {got}")]
    Shape {
        /// Which buffer (e.g. `"Linear::forward x"`).
        what: &'static str,
        /// Length the layer needs.
        expected: usize,
        /// Length it was given.
        got: usize,
    },
    /// A parameter with this name already exists in the store.
    #[error("parameter `{0}` is already defined")]
    DuplicateParam(String),
    /// No parameter or tensor of this name.
    #[error("no parameter or tensor named `{0}`")]
    MissingParam(String),
    /// A tensor found under a name has another shape than the parameter.
    #[error("tensor `{name}`: expected shape {expected:?}, found {found:?}")]
    ParamShape {
        /// Parameter name.
        name: String,
        /// Shape in the store.
        expected: Vec<usize>,
        /// Shape found in the file or the other store.
        found: Vec<usize>,
    },
    /// Two parameter stores (online and target, or a store and an optimiser) differ in layout.
    #[error("parameter layouts differ: {0}")]
    LayoutMismatch(String),
    /// A tensor in a checkpoint has a dtype other than the one expected.
    #[error("tensor `{name}`: expected dtype {expected}, found {found}")]
    Dtype {
        /// Tensor name.
        name: String,
        /// Expected dtype, e.g. `F32`.
        expected: &'static str,
        /// Found dtype.
        found: String,
    },
    /// A hyperparameter or argument outside its domain (negative learning rate, τ outside [0, 1]...).
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// An action index is outside `0..n_actions`.
    #[error("action index {index} out of range for {n_actions} actions")]
    ActionOutOfRange {
        /// The offending index.
        index: usize,
        /// Number of actions of the head.
        n_actions: usize,
    },
    /// The safetensors crate rejected a buffer.
    #[error("safetensors: {0}")]
    SafeTensors(#[from] safetensors::SafeTensorError),
    /// Reading or writing a file failed.
    #[error("io error on {path}: {source}")]
    Io {
        /// File involved.
        path: String,
        /// Underlying error.
        #[source]
        source: std::io::Error,
    },
}

/// Result alias used throughout the crate.
pub type Result<T> = std::result::Result<T, NnError>;

/// Returns `NnError::Shape` unless `got == expected`.
#[inline]
pub(crate) fn check_len(what: &'static str, expected: usize, got: usize) -> Result<()> {
    if expected == got {
        Ok(())
    } else {
        Err(NnError::Shape {
            what,
            expected,
            got,
        })
    }
}
