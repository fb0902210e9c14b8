//! Reading files the user names: regular files only, and no more than memory allows.
//!
//! A fifo, a terminal or a device (`/dev/zero`) never ends or blocks forever, so only
//! regular files are read; a file larger than the memory guard allows
//! ([`crate::mem::check_alloc`]) is refused before it is read, and a file that grows
//! while it is read is read only up to its size when opened.

use std::io::Read;
use std::path::Path;

/// Why a file could not be read; the messages follow the file's name.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// It is a directory.
    #[error("is a directory")]
    Directory,
    /// It is a fifo, a device or a socket.
    #[error("is not a regular file ({0}); expected a file on disk")]
    NotRegular(&'static str),
    /// It is larger than the memory guard allows.
    #[error(transparent)]
    TooLarge(#[from] crate::mem::TooLarge),
    /// The system could not read it.
    #[error("cannot read: {0}")]
    Io(#[from] std::io::Error),
}

/// Reads the whole of the regular file `path`.
pub fn read_regular_file(path: &Path) -> Result<Vec<u8>, ReadError> {
    let meta = std::fs::metadata(path)?;
    if meta.is_dir() {
        return Err(ReadError::Directory);
    }
    if !meta.is_file() {
        return Err(ReadError::NotRegular(kind(&meta)));
    }
    let size = meta.len();
    crate::mem::check_alloc(&format!("a file of {size} bytes"), size, 1)?;
    let file = std::fs::File::open(path)?;
    let mut bytes = Vec::with_capacity(size as usize);
    file.take(size).read_to_end(&mut bytes)?;
    Ok(bytes)
}

/// What kind of non-regular file this is, for the message.
fn kind(meta: &std::fs::Metadata) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let t = meta.file_type();
        if t.is_fifo() {
            return "a fifo";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    let _ = meta;
    "not a plain file"
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_and_directories_are_refused_and_files_read() {
        let e = read_regular_file(Path::new("/dev/zero")).expect_err("a device");
        let msg = e.to_string();
        assert!(
            msg.contains("is not a regular file (a character device)"),
            "{msg}"
        );
        let e = read_regular_file(&std::env::temp_dir()).expect_err("a directory");
        assert!(matches!(e, ReadError::Directory));
        let p = std::env::temp_dir().join(format!("accelscope-input-{}", std::process::id()));
        std::fs::write(&p, b"abc").expect("write");
        assert_eq!(read_regular_file(&p).expect("read"), b"abc");
        let _ = std::fs::remove_file(&p);
        let e = read_regular_file(Path::new("/no/such/file")).expect_err("missing");
        assert!(e.to_string().starts_with("cannot read: "), "{e}");
    }
}
