//! Temporary files that an interrupted `mechgen` removes: a process-wide registry of the live
//! ones, and the handler of SIGINT, SIGTERM and SIGHUP that empties it before the process ends.
//!
//! Every temporary file the command writes (the CSV, reports and figures: [`crate::files`]) is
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

/// Installs the handler of SIGINT, SIGTERM and SIGHUP (once, at the start of `main`). Without
/// it a signal would end the process at once and leave the temporary files behind.
pub fn install() {
    #[cfg(unix)]
    {
        use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
        let ignored = ignored_signals();
        let wanted: Vec<i32> =
            [SIGINT, SIGTERM, SIGHUP].into_iter().filter(|&s| !ignored.contains(&s)).collect();
        if wanted.is_empty() {
            return;
        }
        let Ok(mut signals) = signal_hook::iterator::Signals::new(&wanted) else {
            return;
        };
        // Should the thread not start, its closure drops `signals`, which unregisters them: the
        // signals keep their default action rather than being caught and never acted on.
        let _ = std::thread::Builder::new().name("mechgen-signals".into()).spawn(move || {
            if let Some(signal) = signals.forever().next() {
                // Held until the process ends: no temporary file is created or renamed meanwhile.
                let list = live();
                for path in list.iter() {
                    let _ = fs::remove_file(path);
                }
                let _ = signal_hook::low_level::emulate_default_handler(signal);
                std::process::exit(128 + signal);
            }
        });
    }
}

/// The signals ignored by this process (inherited from its parent), read from
/// `/proc/self/status` (`SigIgn`, a hexadecimal mask of bit N - 1 for signal N); none where that
/// cannot be read (other systems than Linux).
#[cfg(unix)]
fn ignored_signals() -> Vec<i32> {
    let Ok(status) = fs::read_to_string("/proc/self/status") else {
        return Vec::new();
    };
    status
        .lines()
        .find_map(|l| l.strip_prefix("SigIgn:"))
        .and_then(|mask| u64::from_str_radix(mask.trim(), 16).ok())
        .map_or_else(Vec::new, |mask| (1..=64).filter(|&s| mask & (1u64 << (s - 1)) != 0).collect())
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
