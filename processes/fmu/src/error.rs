//! Why an FMU cannot be loaded. Each variant's text is the message the user reads; the stage
//! reports a [`LoadError`] as "FMU PATH: PROBLEM" and exits as a failed start-up.

use std::path::PathBuf;

/// An FMU that cannot be loaded, named by its path as the scenario gives it.
#[derive(Debug, thiserror::Error)]
#[error("FMU {path}: {problem}")]
pub struct LoadError {
    pub path: String,
    pub problem: Problem,
}

/// What is wrong with the FMU, or with the machine for it.
#[derive(Debug, thiserror::Error)]
pub enum Problem {
    #[error("cannot create a private folder in {}: {error}", base.display())]
    PrivateFolder {
        base: PathBuf,
        error: std::io::Error,
    },
    #[error(transparent)]
    Archive(#[from] ArchiveError),
    #[error("modelDescription.xml: {0}")]
    ModelDescription(#[from] ModelError),
    #[error("fmiVersion is {0:?}: the bench imports FMI 2.0 co-simulation FMUs")]
    FmiVersion(String),
    #[error(
        "{}: the bench steps an FMU with fmi2DoStep and needs FMI 2.0 co-simulation",
        if *model_exchange {
            "a model-exchange-only FMU (no <CoSimulation> in modelDescription.xml)"
        } else {
            "neither model exchange nor co-simulation (no <CoSimulation>)"
        }
    )]
    NotCoSimulation { model_exchange: bool },
    #[error("FMI 2.0 has no platform folder for {os}-{arch}")]
    NoPlatformFolder {
        os: &'static str,
        arch: &'static str,
    },
    #[error("no binary for this platform: {wanted} is not in the archive (its binaries: {found})")]
    NoBinary { wanted: String, found: String },
    #[error("cannot map its variables to the controller's fields: {}", .0.join("; "))]
    Variables(Vec<String>),
    #[error("{}", .0.join("; "))]
    Params(Vec<String>),
    #[error(transparent)]
    Library(#[from] LibraryError),
    #[error("its fmi2GetVersion() is {0:?}, not \"2.0\"")]
    Version(String),
    #[error(
        "its fmi2GetTypesPlatform() is {0:?}, not \"default\" (the bench passes fmi2Real as a \
         double and fmi2Integer and fmi2Boolean as int)"
    )]
    TypesPlatform(String),
    #[error("{0:?} holds a NUL")]
    Nul(String),
    #[error("fmi2Instantiate returned NULL{logged}")]
    Instantiate { logged: String },
    #[error("{call} returned {status} during start-up{logged}")]
    StartUp {
        call: &'static str,
        status: &'static str,
        logged: String,
    },
}

/// An archive the bench does not unpack: not an FMU, unsafe, too big, or a file-system error.
#[derive(Debug, thiserror::Error)]
pub enum ArchiveError {
    #[error("cannot open it: {0}")]
    Open(std::io::Error),
    #[error(
        "not an FMU: it is not a zip archive ({0}); an FMU is a zip file with \
         modelDescription.xml and binaries/"
    )]
    NotZip(zip::result::ZipError),
    #[error("not an FMU: the archive has no modelDescription.xml")]
    NoModelDescription,
    #[error("its archive has {entries} entries, more than the {max} the bench unpacks")]
    TooManyEntries { entries: usize, max: usize },
    #[error("entry {index} of its archive: {error}")]
    Entry {
        index: usize,
        error: zip::result::ZipError,
    },
    #[error("its entry {0:?} points outside the archive")]
    Outside(String),
    #[error("its entry {0:?} is a symbolic link")]
    Symlink(String),
    #[error("cannot create {}: {error}", path.display())]
    Create {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("it unpacks to more than {max} bytes ({} MiB), the most the bench unpacks", max >> 20)]
    TooBig { max: u64 },
    #[error("cannot unpack {name:?}: {error}")]
    Write { name: String, error: std::io::Error },
    #[error("cannot read its modelDescription.xml: {0}")]
    ReadModelDescription(std::io::Error),
}

/// A modelDescription.xml the bench cannot use; each names what is missing or malformed.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("not valid XML: {0}")]
    Xml(#[from] roxmltree::Error),
    #[error("the root element is <{0}>, not <fmiModelDescription>")]
    Root(String),
    #[error("<fmiModelDescription> has no fmiVersion attribute")]
    NoFmiVersion,
    #[error("<CoSimulation> has no modelIdentifier")]
    NoModelIdentifier,
    #[error(
        "<CoSimulation> modelIdentifier {0:?} is not a plain file name (no `/`, `\\`, `..` or \
         NUL): it names the library binaries/<platform>/<modelIdentifier> of the archive"
    )]
    ModelIdentifier(String),
    #[error("a <ScalarVariable> has no name")]
    NoName,
    #[error("two variables are named {0:?} (a variable's name is unique, FMI 2.0 section 2.2.7)")]
    DuplicateName(String),
    #[error("variable {0} has no valueReference")]
    NoValueReference(String),
    #[error("variable {name}: valueReference {value:?} is not a u32")]
    ValueReference { name: String, value: String },
    #[error("variable {0} has no type element")]
    NoType(String),
}

/// The FMU's shared library: it does not load, or lacks a function of FMI 2.0.
#[derive(Debug, thiserror::Error)]
pub enum LibraryError {
    #[error("cannot load its binary {}: {error}", path.display())]
    Load {
        path: PathBuf,
        error: libloading::Error,
    },
    #[error("its binary {} has no function {function} ({error})", path.display())]
    Missing {
        path: PathBuf,
        function: &'static str,
        error: libloading::Error,
    },
}
