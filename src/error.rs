//! The one error type of the library.
//!
//! Every variant names what a user needs to fix the input: the file, the line and
//! the field for parse errors, the option and the value for bad parameters.

use std::path::{Path, PathBuf};

/// Everything that can go wrong in cempack.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A malformed input file: names the file, the 1-based line and the field.
    #[error("{}:{line}: {field}: {message}", path.display())]
    Parse {
        /// The file (or `<input>` for an in-memory reader).
        path: PathBuf,
        /// 1-based line number (0 when the problem is the whole file).
        line: usize,
        /// The field or column that is wrong.
        field: String,
        /// What is wrong with it.
        message: String,
    },
    /// An I/O failure on a named file.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A parameter out of its domain.
    #[error("invalid {field}: {message}")]
    Invalid {
        /// The option or config key.
        field: String,
        /// What is wrong with it.
        message: String,
    },
    /// A batch study failed: the message names the plan file, line and key, or the job
    /// and what went wrong in it.
    #[error("{0}")]
    Study(String),
    /// RSA could not place a particle.
    #[error(
        "could not place a particle of phase {phase} with diameter {diameter} voxels \
         ({placed} of {count} in this class placed) after {tries} tries: solid fraction \
         reached {reached:.4} of the target {target:.4}; lower the solid fraction, reduce \
         the dispersion distance, or pass --allow-shortfall"
    )]
    Placement {
        /// Phase name.
        phase: String,
        /// Diameter of the class in voxels.
        diameter: u32,
        /// Particles of the class already placed.
        placed: usize,
        /// Particles requested in the class.
        count: usize,
        /// Tries spent on the particle that failed.
        tries: u64,
        /// Solid fraction reached when it failed.
        reached: f64,
        /// The target solid fraction.
        target: f64,
    },
}

/// A token for an error message: cut to 40 characters with its length said, so that a
/// 200 MB token is not echoed whole. A file path (a token with a `/` or `\\`, up to
/// [`MAX_PATH_TOKEN`] characters) is kept whole: the user needs to see which file is
/// meant, and checkouts often sit deep in long folders.
///
/// ```
/// use cempack::error::short_token;
/// assert_eq!(short_token("0.4"), "0.4");
/// let long = "9".repeat(1000);
/// assert!(short_token(&long).starts_with("9999") && short_token(&long).ends_with("(1000 characters)"));
/// let path = format!("/check/{}/a.mhd", "deep/".repeat(20));
/// assert_eq!(short_token(&path), path);
/// let huge = "a/".repeat(5000);
/// assert!(short_token(&huge).ends_with("(10000 characters)"));
/// ```
pub fn short_token(s: &str) -> String {
    const KEEP: usize = 40;
    let n = s.chars().count();
    if n <= KEEP || is_path_token(s, n) {
        return s.to_string();
    }
    let head: String = s.chars().take(KEEP).collect();
    format!("{head}... ({n} characters)")
}

/// Longest token that [`short_token`] keeps whole as a path (Linux's `PATH_MAX`).
pub const MAX_PATH_TOKEN: usize = 4096;

fn is_path_token(s: &str, chars: usize) -> bool {
    chars <= MAX_PATH_TOKEN && s.contains(['/', '\\'])
}

/// A message with every span quoted in backticks (and every single-quoted span without
/// a space, as clap quotes values) cut by [`short_token`]: the tokens that errors echo
/// from the input.
///
/// ```
/// let m = format!("`{}` is not a number", "7".repeat(500));
/// let s = cempack::error::shorten_quoted(&m);
/// assert!(s.len() < 100 && s.ends_with("(500 characters)` is not a number"));
/// assert_eq!(cempack::error::shorten_quoted("the box's edge, the cement's PSD"), "the box's edge, the cement's PSD");
/// ```
pub fn shorten_quoted(message: &str) -> String {
    let mut out = String::with_capacity(message.len().min(4096));
    let mut rest = message;
    while let Some(i) = rest.find(['`', '\'']) {
        let q = if rest.as_bytes()[i] == b'`' {
            '`'
        } else {
            '\''
        };
        out.push_str(&rest[..=i]);
        let after = &rest[i + 1..];
        match after.find(q) {
            Some(j) if q == '`' || !after[..j].contains(char::is_whitespace) => {
                out.push_str(&short_token(&after[..j]));
                out.push(q);
                rest = &after[j + 1..];
            }
            _ => rest = after,
        }
    }
    out.push_str(rest);
    out
}

/// Shorthand for results of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// A parse error on an unnamed input; [`Error::in_file`] names the file later.
    pub fn parse(line: usize, field: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Parse {
            path: PathBuf::from("<input>"),
            line,
            field: field.into(),
            message: shorten_quoted(&message.into()),
        }
    }

    /// A bad parameter.
    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Invalid {
            field: shorten_quoted(&field.into()),
            message: shorten_quoted(&message.into()),
        }
    }

    /// An I/O error on `path`.
    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.as_ref().to_path_buf(),
            source,
        }
    }

    /// Attach a file name to a parse or I/O error that came from an unnamed reader.
    pub fn in_file(self, file: impl AsRef<Path>) -> Self {
        match self {
            Error::Parse {
                line,
                field,
                message,
                ..
            } => Error::Parse {
                path: file.as_ref().to_path_buf(),
                line,
                field,
                message,
            },
            Error::Io { source, .. } => Error::io(file, source),
            other => other,
        }
    }
}

impl From<std::io::Error> for Error {
    fn from(source: std::io::Error) -> Self {
        Error::Io {
            path: PathBuf::from("<input>"),
            source,
        }
    }
}
