//! Output files written all or none.
//!
//! A command that writes several files (`trace --out --cells --objects`, a figure, an
//! export) opens them all first through [`Outputs`], so a bad path fails before any
//! work is done. Each regular file is written to a temporary file beside it and moved
//! into place only when [`Outputs::commit`] is called after every output succeeded: a
//! failed write leaves no truncated file and replaces nothing, and two runs writing
//! the same path never interleave (the last to finish wins whole). `-` (standard
//! output) and paths that exist but are not regular files (`/dev/stdout`, a fifo) are
//! streamed as they are written. Two outputs naming the same path are refused.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Why an output could not be written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// Two outputs of one command name the same file.
    #[error("{0}: named by two outputs; give each output its own path")]
    SamePath(String),
    /// The file (or its temporary file) could not be created.
    #[error("{path}: cannot create: {cause}")]
    Create {
        /// The output path.
        path: String,
        /// Why.
        cause: std::io::Error,
    },
    /// Writing failed (a full disk, a file-size limit, a closed pipe).
    #[error("{path}: write failed: {cause}")]
    Write {
        /// The output path.
        path: String,
        /// Why.
        cause: std::io::Error,
    },
    /// The finished file could not be moved into place.
    #[error("{path}: cannot move the finished file into place: {cause}")]
    Rename {
        /// The output path.
        path: String,
        /// Why.
        cause: std::io::Error,
    },
}

/// Where one output goes.
enum Target {
    /// Standard output.
    Stdout,
    /// A path that is not a regular file, written as it is.
    Stream(File),
    /// A regular file, staged: written to `tmp`, renamed to `dest` on commit.
    Staged {
        tmp: PathBuf,
        dest: PathBuf,
        file: Option<File>,
    },
}

/// The outputs of one command (see the module docs). Dropped without
/// [`Outputs::commit`], it removes its temporary files and leaves every destination
/// as it was.
pub struct Outputs {
    targets: Vec<(String, Target)>,
}

/// A number that makes each temporary file name unique within the process.
static NEXT_TEMP: AtomicU64 = AtomicU64::new(0);

/// The path as the file system resolves it, for comparing outputs: the absolute path
/// with its directory's symlinks resolved when the directory exists.
fn identity(path: &Path) -> PathBuf {
    let abs = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    match (abs.parent(), abs.file_name()) {
        (Some(dir), Some(name)) => dir
            .canonicalize()
            .map(|d| d.join(name))
            .unwrap_or_else(|_| abs.clone()),
        _ => abs,
    }
}

impl Outputs {
    /// Opens every output in `paths` (`-` for standard output): regular files as
    /// temporary files beside them. Fails, creating nothing that stays, on a path that
    /// cannot be created or on two outputs naming the same path.
    pub fn open<'a>(paths: impl IntoIterator<Item = &'a Path>) -> Result<Self, OutputError> {
        let mut out = Outputs {
            targets: Vec::new(),
        };
        let mut seen: Vec<PathBuf> = Vec::new();
        for path in paths {
            let shown = path.display().to_string();
            let id = if shown == "-" {
                PathBuf::from("-")
            } else {
                identity(path)
            };
            if seen.contains(&id) {
                return Err(OutputError::SamePath(shown));
            }
            seen.push(id);
            let target = Self::target(path, &shown)?;
            out.targets.push((shown, target));
        }
        Ok(out)
    }

    fn target(path: &Path, shown: &str) -> Result<Target, OutputError> {
        let create = |cause| OutputError::Create {
            path: shown.to_string(),
            cause,
        };
        if shown == "-" {
            return Ok(Target::Stdout);
        }
        if let Ok(meta) = std::fs::metadata(path) {
            if meta.is_dir() {
                return Err(create(std::io::Error::other("it is a directory")));
            }
            if !meta.is_file() {
                let file = File::options().write(true).open(path).map_err(create)?;
                return Ok(Target::Stream(file));
            }
        }
        let name = path
            .file_name()
            .ok_or_else(|| create(std::io::Error::other("not a file name")))?;
        let n = NEXT_TEMP.fetch_add(1, Ordering::Relaxed);
        let tmp = path.with_file_name(format!(
            ".{}.{}-{n}.tmp",
            name.to_string_lossy(),
            std::process::id()
        ));
        let file = File::create(&tmp).map_err(create)?;
        Ok(Target::Staged {
            tmp,
            dest: path.to_path_buf(),
            file: Some(file),
        })
    }

    /// Writes output `index` (in the order given to [`Outputs::open`]) with `f`,
    /// through a buffer.
    pub fn write(
        &mut self,
        index: usize,
        f: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
    ) -> Result<(), OutputError> {
        let Some((shown, target)) = self.targets.get_mut(index) else {
            return Ok(());
        };
        let result = match target {
            Target::Stdout => {
                let mut w = BufWriter::new(std::io::stdout().lock());
                f(&mut w).and_then(|_| w.flush())
            }
            Target::Stream(file) => {
                let mut w = BufWriter::new(file);
                f(&mut w).and_then(|_| w.flush())
            }
            Target::Staged { file, .. } => match file.take() {
                Some(file) => {
                    let mut w = BufWriter::new(file);
                    f(&mut w).and_then(|_| w.flush())
                }
                None => Ok(()),
            },
        };
        result.map_err(|cause| OutputError::Write {
            path: shown.clone(),
            cause,
        })
    }

    /// Moves every staged file into place: call it once every output is written.
    pub fn commit(mut self) -> Result<(), OutputError> {
        let targets = std::mem::take(&mut self.targets);
        let mut result = Ok(());
        for (shown, target) in targets {
            if let Target::Staged { tmp, dest, .. } = target {
                if result.is_ok() {
                    result = std::fs::rename(&tmp, &dest)
                        .map_err(|cause| OutputError::Rename { path: shown, cause });
                }
                let _ = std::fs::remove_file(&tmp);
            }
        }
        result
    }
}

impl Drop for Outputs {
    fn drop(&mut self) {
        for (_, target) in &self.targets {
            if let Target::Staged { tmp, .. } = target {
                let _ = std::fs::remove_file(tmp);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d =
            std::env::temp_dir().join(format!("accelscope-output-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).expect("temp dir");
        d
    }

    fn entries(d: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .expect("read dir")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn outputs_appear_only_on_commit_and_whole() {
        let d = dir("commit");
        let (a, b) = (d.join("a.csv"), d.join("b.csv"));
        std::fs::write(&a, "old\n").expect("old file");
        let mut o = Outputs::open([a.as_path(), b.as_path()]).expect("open");
        o.write(0, |w| w.write_all(b"new a\n")).expect("write a");
        o.write(1, |w| w.write_all(b"new b\n")).expect("write b");
        // Nothing is in place before the commit; the old file is untouched.
        assert_eq!(std::fs::read_to_string(&a).expect("a"), "old\n");
        assert!(!b.exists());
        o.commit().expect("commit");
        assert_eq!(std::fs::read_to_string(&a).expect("a"), "new a\n");
        assert_eq!(std::fs::read_to_string(&b).expect("b"), "new b\n");
        assert_eq!(entries(&d), ["a.csv", "b.csv"]);
    }

    #[test]
    fn a_failed_output_leaves_nothing_behind() {
        let d = dir("fail");
        let (a, b) = (d.join("a.csv"), d.join("b.csv"));
        std::fs::write(&a, "old\n").expect("old file");
        let mut o = Outputs::open([a.as_path(), b.as_path()]).expect("open");
        o.write(0, |w| w.write_all(b"new a\n")).expect("write a");
        let e = o
            .write(1, |_| Err(std::io::Error::other("File too large")))
            .expect_err("fails");
        assert!(
            e.to_string()
                .contains("b.csv: write failed: File too large"),
            "{e}"
        );
        drop(o);
        assert_eq!(std::fs::read_to_string(&a).expect("a"), "old\n");
        assert_eq!(entries(&d), ["a.csv"]);
    }

    #[test]
    fn two_outputs_naming_one_file_are_refused() {
        let d = dir("same");
        let a = d.join("x.csv");
        let also_a = d.join(".").join("x.csv");
        let e = Outputs::open([a.as_path(), also_a.as_path()])
            .err()
            .expect("refused");
        assert!(matches!(e, OutputError::SamePath(_)), "{e}");
        assert!(entries(&d).is_empty(), "{:?}", entries(&d));
        assert!(Outputs::open([Path::new("-"), Path::new("-")]).is_err());
    }

    #[test]
    fn a_directory_or_a_missing_folder_cannot_be_an_output() {
        let d = dir("bad");
        assert!(Outputs::open([d.as_path()]).is_err());
        assert!(Outputs::open([d.join("no/such/dir/x.csv").as_path()]).is_err());
    }
}
