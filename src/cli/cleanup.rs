//! Temporary files that an interrupted `mechgen` removes: a process-wide registry of the live
//! ones, and the handler of SIGINT, SIGTERM and SIGHUP that empties it before the process ends.
//!
//! Every temporary file the command writes (the CSV, reports and figures: [`super::files`]) is
//! created by [`TempFile::create_new`] and leaves the registry when it is renamed onto its
//! destination ([`TempFile::persist`]) or removed (dropped). Both happen under the registry's
//! lock, as does the handler's removal, so a signal finds each file either still temporary (and
//! removes it: the destination stays as it was) or already renamed (and leaves it).
//!
//! On a signal the handler removes the registered files, then ends the process by the signal
//! itself (its default action), so that a shell sees the conventional status 128 + N: 130 for
//! SIGINT, 143 for SIGTERM, 129 for SIGHUP. A signal that was ignored when `mechgen` started
//! (`nohup` ignores SIGHUP; a shell without job control ignores SIGINT in background jobs) stays
//! ignored.

use std::fs::{self, File, OpenOptions};
use std::io;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard, PoisonError};

/// The temporary files alive now.
static LIVE: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn live() -> MutexGuard<'static, Vec<PathBuf>> {
    // A panic elsewhere while the lock was held leaves the list as valid as before.
    LIVE.lock().unwrap_or_else(PoisonError::into_inner)
}

/// A temporary file that is removed when dropped, and by the signal handler, unless it was
/// renamed onto its destination first.
#[derive(Debug)]
pub struct TempFile {
    path: PathBuf,
    /// Still at `path` (not renamed away).
    live: bool,
}

impl TempFile {
    /// Creates `path`, which must not exist (`O_EXCL`: a planted file or link is never opened),
    /// and registers it in one step.
    pub fn create_new(path: PathBuf) -> io::Result<(File, TempFile)> {
        let mut list = live();
        let file = OpenOptions::new().write(true).create_new(true).open(&path)?;
        list.push(path.clone());
        Ok((file, TempFile { path, live: true }))
    }

    #[cfg(test)]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Renames the file onto `target`; it is no longer temporary. On failure it stays
    /// registered and is removed when dropped.
    pub fn persist(mut self, target: &Path) -> io::Result<()> {
        let mut list = live();
        fs::rename(&self.path, target)?;
        unregister(&mut list, &self.path);
        self.live = false;
        Ok(())
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        if self.live {
            let mut list = live();
            let _ = fs::remove_file(&self.path);
            unregister(&mut list, &self.path);
        }
    }
}

fn unregister(list: &mut Vec<PathBuf>, path: &Path) {
    if let Some(i) = list.iter().rposition(|p| p == path) {
        list.swap_remove(i);
    }
}

/// The registered temporary files (for tests).
#[cfg(test)]
pub fn registered() -> Vec<PathBuf> {
    live().clone()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn registered_while_alive_then_removed_or_renamed() {
        let dir = std::env::temp_dir().join(format!("mechgen-cleanup-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let tmp = dir.join(".a.tmp");
        let (file, t) = TempFile::create_new(tmp.clone()).unwrap();
        drop(file);
        assert!(registered().contains(&tmp));
        assert!(TempFile::create_new(tmp.clone()).is_err(), "created new only");
        drop(t);
        assert!(!tmp.exists() && !registered().contains(&tmp));

        let (_, t) = TempFile::create_new(tmp.clone()).unwrap();
        t.persist(&dir.join("a")).unwrap();
        assert!(!tmp.exists() && dir.join("a").is_file() && !registered().contains(&tmp));
        fs::remove_dir_all(&dir).unwrap();
    }
}
