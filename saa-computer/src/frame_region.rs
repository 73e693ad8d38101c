//! Shared-memory frame transport for an external SAA computer on the same
//! machine: a file on tmpfs (`/dev/shm`) that holds one capture's frames.
//! The simulator writes a capture's pixels into it before sending the
//! capture's header; the computer maps it (or reads it) and answers; only
//! then is the next capture written, so one region is enough (the exchange
//! is one capture at a time). The pixels then cross no socket.

use std::fs::File;
use std::os::unix::fs::{FileExt, OpenOptionsExt};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// One run's frame region; the file is removed when it is dropped.
#[derive(Debug)]
pub struct FrameRegion {
    path: PathBuf,
    file: File,
    len: u64,
}

/// Regions made by this process (suites hold several runs at once).
static MADE: AtomicU64 = AtomicU64::new(0);

impl FrameRegion {
    /// A region of `len` bytes in `/dev/shm` (where there is one, else the
    /// temporary folder), readable by this user only.
    pub fn create(len: u64) -> std::io::Result<Self> {
        let dir = Path::new("/dev/shm");
        let dir = if dir.is_dir() { dir.to_path_buf() } else { std::env::temp_dir() };
        let n = MADE.fetch_add(1, Ordering::Relaxed);
        let path = dir.join(format!("saa-hil-frames-{}-{n}", std::process::id()));
        let file = std::fs::OpenOptions::new().read(true).write(true).create_new(true).mode(0o600).open(&path)?;
        file.set_len(len)?;
        Ok(Self { path, file, len })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn len(&self) -> u64 {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Writes `data` at `offset` (the caller lays the frames out inside `len`).
    pub fn write_at(&self, data: &[u8], offset: u64) -> std::io::Result<()> {
        if offset + data.len() as u64 > self.len {
            return Err(std::io::Error::other(format!(
                "{} bytes at {offset} do not fit the {}-byte frame region",
                data.len(),
                self.len
            )));
        }
        self.file.write_all_at(data, offset)
    }
}

impl Drop for FrameRegion {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_region_holds_what_was_written_and_goes_when_dropped() {
        let r = FrameRegion::create(8).unwrap();
        r.write_at(&[1, 2, 3], 5).unwrap();
        assert_eq!(std::fs::read(r.path()).unwrap(), [0, 0, 0, 0, 0, 1, 2, 3]);
        assert!(r.write_at(&[1, 2], 7).is_err(), "past the end is refused");
        let path = r.path().to_owned();
        drop(r);
        assert!(!path.exists());
    }
}
