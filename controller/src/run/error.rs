//! [`RunError`]: why the main job refused to start (a bad setting, file or
//! plant), with the text the CLI prints after `error:`.

use crate::experiment::ConfigError;
use crate::policy_file::PolicyFileError;
use crate::report::folder::FolderError;
use crate::run::limits::LimitError;
use crate::run::plant::PlantError;

/// Why a run could not be prepared or started; nothing was written.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A setting, a file or the plant unfit for the run, said in full.
    #[error("{0}")]
    Input(String),
    /// `context` failed for `source` (`cannot open room.fmu`: ...).
    #[error("{context}")]
    Context {
        /// What was being done.
        context: String,
        /// Why it failed.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The experiment config.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A saved policy (`--init-policy`).
    #[error(transparent)]
    PolicyFile(#[from] PolicyFileError),
    /// The plant FMU does not fit the experiment.
    #[error(transparent)]
    Plant(#[from] PlantError),
    /// A size above its limit.
    #[error(transparent)]
    Limit(#[from] LimitError),
    /// The output folder.
    #[error(transparent)]
    Folder(#[from] FolderError),
}

/// `Err(RunError::Input(format!(...)))`.
macro_rules! bail {
    ($($arg:tt)*) => {
        return Err($crate::run::RunError::Input(format!($($arg)*)))
    };
}
pub(crate) use bail;

/// [`RunError::Context`] around an error, as anyhow's `with_context`.
pub(crate) trait Context<T> {
    /// Wraps the error with the text `context()`.
    fn with_context<C: Into<String>>(self, context: impl FnOnce() -> C) -> Result<T, RunError>;
    /// Wraps the error with the text `context`.
    fn context(self, context: &str) -> Result<T, RunError>;
}

impl<T, E: std::error::Error + Send + Sync + 'static> Context<T> for Result<T, E> {
    fn with_context<C: Into<String>>(self, context: impl FnOnce() -> C) -> Result<T, RunError> {
        self.map_err(|e| RunError::Context {
            context: context().into(),
            source: Box::new(e),
        })
    }
    fn context(self, context: &str) -> Result<T, RunError> {
        self.with_context(|| context)
    }
}

impl<T> Context<T> for Option<T> {
    fn with_context<C: Into<String>>(self, context: impl FnOnce() -> C) -> Result<T, RunError> {
        self.ok_or_else(|| RunError::Input(context().into()))
    }
    fn context(self, context: &str) -> Result<T, RunError> {
        self.with_context(|| context)
    }
}
