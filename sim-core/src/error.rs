use std::path::PathBuf;

/// Everything a run can fail with.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
    #[error(transparent)]
    Jsbsim(#[from] jsbsim::Error),
    #[error("{0}")]
    Setup(String),
    /// A setup failure that one scenario field explains (the run names its file and line).
    #[error("{field}: {message}")]
    Field { field: String, message: String },
    #[error(transparent)]
    Controller(#[from] hil_bridge::Error),
    #[error(transparent)]
    Session(#[from] hil_bridge::session::SessionError),
    #[error(transparent)]
    Link(#[from] hil_bridge::controller::ControllerError),
    #[error("the flight dynamics diverged at t = {t_s:.3} s: {property} is not a number")]
    Diverged { t_s: f64, property: &'static str },
    /// The external SAA computer stopped answering or went away (the run is aborted, its files kept).
    #[error(transparent)]
    SaaComputer(#[from] saa_computer::external::ExternalError),
    #[error("telemetry: {0}")]
    Telemetry(String),
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
}

pub type Result<T> = std::result::Result<T, SimError>;
