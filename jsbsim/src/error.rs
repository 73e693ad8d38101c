use std::path::PathBuf;

/// Everything that can go wrong talking to JSBSim.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// JSBSim threw, or a shim call failed; the text is JSBSim's own.
    #[error("JSBSim: {0}")]
    Jsbsim(String),
    #[error("cannot load aircraft model '{model}' from {root}: {reason}")]
    ModelLoad { model: String, root: PathBuf, reason: String },
    #[error("unknown JSBSim property '{0}'")]
    UnknownProperty(String),
    #[error("a property handle was used with an FDM that did not create it")]
    ForeignHandle,
    #[error("JSBSim trim (mode {mode}) failed: {reason}")]
    TrimFailed { mode: i32, reason: String },
    #[error("the initial conditions were rejected by JSBSim")]
    InitialConditions,
    #[error("string passed to JSBSim contains a NUL byte: {0:?}")]
    Nul(String),
    #[error("JSBSim runtime data at {path}: {reason}")]
    Data { path: PathBuf, reason: String },
}

pub type Result<T> = std::result::Result<T, Error>;
