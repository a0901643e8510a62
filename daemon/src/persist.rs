//! The state file: the static links, saved whenever they change and reloaded at start, so a
//! daemon restart keeps them (tf2 loses statics for late joiners).
//!
//! The file is JSON, readable and editable by hand:
//! `{"version": 1, "statics": [{"parent": "map", "child": "odom", "x": 0, "y": 0, "theta": 0, "stamp_ns": 0}]}`.
//! It is written atomically (see [`save`]): to an exclusively made temporary file beside it,
//! `fsync`ed, renamed over the old one, and the directory `fsync`ed, so a crash leaves the old
//! file or the new one, never half of one. It is mode 0600 (0640 with `serve --group`). A file that cannot be read or parsed is an error and is left as it is.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use frametree::{InsertError, Se2, Stamp, StampedTransform};
use serde::{Deserialize, Serialize};

/// The version of the file's layout.
const FILE_VERSION: u32 = 1;

/// Why the state file could not be used. The file itself is never changed on an error.
#[derive(Debug, thiserror::Error)]
pub enum StateError {
    /// The file exists but cannot be read.
    #[error("cannot read the state file {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not a state file of this version.
    #[error("the state file {path} is corrupt ({detail}); it was left as it is: fix or move it")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
    /// A link in the file would be refused by the buffer.
    #[error("static link {index} of the state file {path} is refused: {error}; the file was left as it is")]
    Refused {
        /// The file.
        path: PathBuf,
        /// The link's index in the file.
        index: usize,
        /// Why.
        error: InsertError,
    },
    /// Another user owns the file, or others may write to it: its links cannot be trusted.
    #[error(
        "the state file {path} {why}; another user could have written its links, so it is not \
         loaded: move it away, or `chown`/`chmod 600` it if it is yours"
    )]
    Untrusted {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        why: String,
    },
    /// The file cannot be written.
    #[error("cannot write the state file {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

#[derive(Serialize, Deserialize)]
struct File {
    version: u32,
    statics: Vec<Entry>,
}

#[derive(Serialize, Deserialize)]
struct Entry {
    parent: String,
    child: String,
    x: f64,
    y: f64,
    theta: f64,
    #[serde(default)]
    stamp_ns: i64,
}

/// The static links saved in `path`; none when the file does not exist yet.
///
/// # Errors
/// [`StateError::Read`] or [`StateError::Corrupt`]; [`StateError::Refused`] for a link the
/// buffer would refuse (checked here, so that loading is all or nothing).
pub fn load(path: &Path) -> Result<Vec<StampedTransform>, StateError> {
    use std::os::unix::fs::MetadataExt;
    if let Ok(meta) = fs::metadata(path) {
        // SAFETY: geteuid cannot fail.
        let uid = unsafe { libc::geteuid() };
        let untrusted = |why: String| StateError::Untrusted { path: path.to_owned(), why };
        if meta.uid() != uid {
            return Err(untrusted(format!("belongs to uid {}, not to this user (uid {uid})", meta.uid())));
        }
        if meta.mode() & 0o022 != 0 {
            return Err(untrusted(format!("has mode {:04o} (others may write to it)", meta.mode() & 0o7777)));
        }
    }
    let text = match fs::read_to_string(path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(source) => return Err(StateError::Read { path: path.to_owned(), source }),
    };
    let corrupt = |detail: String| StateError::Corrupt { path: path.to_owned(), detail };
    let file: File = serde_json::from_str(&text).map_err(|e| corrupt(e.to_string()))?;
    if file.version != FILE_VERSION {
        return Err(corrupt(format!("version {}, this build reads {FILE_VERSION}", file.version)));
    }
    file.statics
        .into_iter()
        .enumerate()
        .map(|(index, e)| {
            let t = StampedTransform::new(
                &e.parent,
                &e.child,
                Stamp::from_nanos(e.stamp_ns),
                Se2::new(e.x, e.y, e.theta),
            );
            t.check().map_err(|error| StateError::Refused { path: path.to_owned(), index, error })?;
            Ok(t)
        })
        .collect()
}

/// Saves `statics` to `path` atomically, readable by this user only (mode 0600) or, with
/// `group`, also by that group (0640).
///
/// The new content goes to a temporary file beside `path`, made exclusively (`O_EXCL`) under
/// an unpredictable name with mode 0600, so no other user can make it first or link it
/// elsewhere; it is then `fsync`ed and renamed over `path`, and the directory `fsync`ed.
///
/// # Errors
/// [`StateError::Write`]; the old file is then still whole.
pub fn save(path: &Path, statics: &[StampedTransform], group: Option<u32>) -> Result<(), StateError> {
    use std::os::unix::fs::PermissionsExt;
    let file = File {
        version: FILE_VERSION,
        statics: statics
            .iter()
            .map(|t| Entry {
                parent: t.parent.to_string(),
                child: t.child.to_string(),
                x: t.transform.x(),
                y: t.transform.y(),
                theta: t.transform.theta(),
                stamp_ns: t.stamp.as_nanos(),
            })
            .collect(),
    };
    let write_error = |source| StateError::Write { path: path.to_owned(), source };
    let mut text = serde_json::to_string_pretty(&file).map_err(|e| write_error(std::io::Error::other(e)))?;
    text.push('\n');
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let written = (|| {
        // Dropped on any error below: the temporary file is removed with it.
        let mut tmp =
            tempfile::Builder::new().prefix(&format!(".{name}.")).suffix(".tmp").tempfile_in(dir)?;
        if let Some(gid) = group {
            std::os::unix::fs::fchown(tmp.as_file(), None, Some(gid))?;
            tmp.as_file().set_permissions(fs::Permissions::from_mode(0o640))?;
        }
        tmp.write_all(text.as_bytes())?;
        tmp.as_file().sync_all()?;
        tmp.persist(path).map_err(|e| e.error)?;
        fs::File::open(dir)?.sync_all()
    })();
    written.map_err(write_error)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("frametree-persist-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn round_trip_keeps_every_static() {
        let d = dir("roundtrip");
        let path = d.join("state.json");
        assert!(load(&path).unwrap().is_empty(), "a missing file is an empty state");
        let statics = vec![
            StampedTransform::new("map", "odom", Stamp::from_nanos(5), Se2::new(1.0, 2.0, 0.5)),
            StampedTransform::new("base_link", "laser", Stamp::ZERO, Se2::new(0.2, 0.0, -3.0)),
        ];
        save(&path, &statics, None).unwrap();
        assert_eq!(fs::metadata(&path).unwrap().permissions().mode() & 0o777, 0o600);
        let back = load(&path).unwrap();
        assert_eq!(back.len(), 2);
        for (a, b) in statics.iter().zip(&back) {
            assert_eq!((&a.parent, &a.child, a.stamp), (&b.parent, &b.child, b.stamp));
            assert!(a.transform.approx_eq(&b.transform, 1e-12));
        }
        assert_eq!(fs::read_dir(&d).unwrap().count(), 1, "no temporary file left");
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn corrupt_files_are_errors_and_are_kept() {
        let d = dir("corrupt");
        let path = d.join("state.json");
        for text in ["{not json", r#"{"version": 9, "statics": []}"#, r#"{"version": 1}"#] {
            fs::write(&path, text).unwrap();
            let e = load(&path).unwrap_err();
            assert!(matches!(e, StateError::Corrupt { .. }), "{text}: {e}");
            assert!(e.to_string().contains("left as it is"));
            assert_eq!(fs::read_to_string(&path).unwrap(), text, "the file is kept");
        }
        let bad =
            r#"{"version": 1, "statics": [{"parent": "/map", "child": "odom", "x": 0, "y": 0, "theta": 0}]}"#;
        fs::write(&path, bad).unwrap();
        assert!(matches!(load(&path), Err(StateError::Refused { index: 0, .. })));
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_file_others_may_write_is_not_loaded() {
        let d = dir("untrusted");
        let path = d.join("state.json");
        save(&path, &[], None).unwrap();
        fs::set_permissions(&path, fs::Permissions::from_mode(0o666)).unwrap();
        let e = load(&path).unwrap_err();
        assert!(matches!(e, StateError::Untrusted { .. }) && e.to_string().contains("mode 0666"), "{e}");
        fs::set_permissions(&path, fs::Permissions::from_mode(0o640)).unwrap();
        assert!(load(&path).unwrap().is_empty());
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn unwritable_place_is_an_error() {
        let e = save(Path::new("/proc/frametree-cannot-write/state.json"), &[], None).unwrap_err();
        assert!(matches!(e, StateError::Write { .. }), "{e}");
    }
}
