//! Output folders that never destroy what the user did not ask to replace.
//!
//! Every folder this project writes into carries a record,
//! [`RECORD_FILE`] (`.inertia-cube.json`), listing the files it wrote there
//! and, for a run folder, what kind of run it holds and whether it
//! succeeded. The rules, in order:
//!
//! - A file is only ever replaced if the folder's record lists it. A folder
//!   holding anything the record does not list is refused as the target of
//!   a run, before any work, and nothing in it is touched.
//! - A run is written into a unique hidden staging folder beside its target
//!   and moved into place only when it is complete, by an atomic exchange
//!   (Linux `renameat2(RENAME_EXCHANGE)`; elsewhere rename-aside, rename-in,
//!   delete, with the aside copy recovered at the next start).
//! - A failed or interrupted run never replaces a successful one unless the
//!   caller asks for it ([`Replace::Always`]): it is written beside it, as
//!   `NAME.failed`.
//! - While a run is being prepared and written, its target is locked
//!   (`flock`), so a second writer fails at [`RunFolder::prepare`] with a
//!   clear message instead of losing its result after the work.
//! - Staging folders are removed on every exit path that unwinds; after a
//!   kill, the next [`RunFolder::prepare`] for the same target removes the
//!   staging folders of processes that no longer exist.

use std::collections::BTreeSet;
use std::fmt;
use std::fs::{self, File};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use serde::{Deserialize, Serialize};

/// The record of what this project wrote into a folder.
pub const RECORD_FILE: &str = ".inertia-cube.json";

/// Version of [`FolderRecord`]'s format.
pub const RECORD_FORMAT: u32 = 1;

/// What a folder's record says.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FolderRecord {
    pub format: u32,
    /// Files (names inside the folder) this project wrote.
    pub files: BTreeSet<String>,
    /// Set when the folder is a run folder.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run: Option<RunRecord>,
}

/// What kind of run a run folder holds.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunRecord {
    /// E.g. `"trajopt"`, `"closed-loop"`.
    pub kind: String,
    pub success: bool,
    /// False while the run is being written (only ever seen in a staging folder).
    pub complete: bool,
}

/// Whether an existing successful run may be replaced by an unsuccessful one.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Replace {
    /// A failed run is written beside a successful one, as `NAME.failed`.
    #[default]
    UnlessItWouldReplaceASuccess,
    /// The new run replaces the old one whatever their outcomes (`--overwrite`).
    Always,
}

/// Why a folder or file cannot be written.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FolderError {
    pub path: PathBuf,
    pub reason: String,
}

impl fmt::Display for FolderError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.reason)
    }
}

impl std::error::Error for FolderError {}

fn error(path: &Path, reason: impl Into<String>) -> FolderError {
    FolderError { path: path.to_path_buf(), reason: reason.into() }
}

fn io_error(path: &Path, what: &str, e: std::io::Error) -> FolderError {
    error(path, format!("{what}: {e}"))
}

/// The folder's record, `None` when it has none.
pub fn read_record(dir: &Path) -> Result<Option<FolderRecord>, FolderError> {
    let path = dir.join(RECORD_FILE);
    let text = match fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io_error(&path, "cannot read the folder's record", e)),
    };
    let record: FolderRecord = serde_json::from_str(&text)
        .map_err(|e| error(&path, format!("is not a record this project wrote ({e}); move the folder or choose another")))?;
    if record.format != RECORD_FORMAT {
        return Err(error(&path, format!("record format {} is not {RECORD_FORMAT}", record.format)));
    }
    Ok(Some(record))
}

fn record_json(record: &FolderRecord) -> String {
    serde_json::to_string_pretty(record).expect("a record serializes") + "\n"
}

/// What is in an existing target folder, as far as replacing it goes.
#[derive(Clone, Debug, PartialEq, Eq)]
enum Existing {
    Absent,
    Empty,
    /// A complete run folder holding only files it lists.
    Run { success: bool },
}

fn entries(dir: &Path) -> Result<Vec<String>, FolderError> {
    let mut names = vec![];
    for entry in fs::read_dir(dir).map_err(|e| io_error(dir, "cannot list the folder", e))? {
        let entry = entry.map_err(|e| io_error(dir, "cannot list the folder", e))?;
        names.push(entry.file_name().to_string_lossy().into_owned());
    }
    names.sort();
    Ok(names)
}

fn list_some(names: &[String]) -> String {
    let shown: Vec<&str> = names.iter().take(5).map(String::as_str).collect();
    let more = if names.len() > shown.len() { format!(" and {} more", names.len() - shown.len()) } else { String::new() };
    format!("{}{more}", shown.join(", "))
}

/// Classify `path` as a target: refuses anything that holds what this
/// project did not write.
fn inspect(path: &Path) -> Result<Existing, FolderError> {
    let meta = match fs::symlink_metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Existing::Absent),
        Err(e) => return Err(io_error(path, "cannot inspect", e)),
    };
    if meta.file_type().is_symlink() {
        return Err(error(path, "is a symbolic link; give the folder it points to, or a new folder"));
    }
    if !meta.is_dir() {
        return Err(error(path, "exists and is not a folder; choose a folder name"));
    }
    let names = entries(path)?;
    if names.is_empty() {
        return Ok(Existing::Empty);
    }
    let Some(record) = read_record(path)? else {
        return Err(error(
            path,
            format!("is not empty and is not a run folder of this project (it holds {}); nothing was changed: choose a new or empty folder", list_some(&names)),
        ));
    };
    let Some(run) = record.run else {
        return Err(error(path, "holds files this project wrote, but is not a run folder; choose a new or empty folder"));
    };
    let foreign: Vec<String> = names.into_iter().filter(|n| n != RECORD_FILE && !record.files.contains(n)).collect();
    if !foreign.is_empty() {
        return Err(error(
            path,
            format!("is a run folder, but also holds {}, which this project did not write; nothing was changed: move them or choose another folder", list_some(&foreign)),
        ));
    }
    Ok(Existing::Run { success: run.success && run.complete })
}

fn sibling(target: &Path, suffix: &str) -> Result<PathBuf, FolderError> {
    let name = target.file_name().ok_or_else(|| error(target, "is not a folder name"))?;
    Ok(target.with_file_name(format!("{}{suffix}", name.to_string_lossy())))
}

fn parent_of(path: &Path) -> PathBuf {
    path.parent().filter(|p| !p.as_os_str().is_empty()).map_or_else(|| PathBuf::from("."), Path::to_path_buf)
}

fn unique_suffix() -> String {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.subsec_nanos());
    format!("{}-{nanos:09}-{}", std::process::id(), COUNTER.fetch_add(1, Ordering::Relaxed))
}

/// Hidden folders beside `target`: `.NAME.staging-PID-...` and `.NAME.aside-PID-...`.
fn hidden_prefix(target: &Path, what: &str) -> Result<String, FolderError> {
    let name = target.file_name().ok_or_else(|| error(target, "is not a folder name"))?;
    Ok(format!(".{}.{what}-", name.to_string_lossy()))
}

fn process_alive(pid: i32) -> bool {
    // SAFETY: kill with signal 0 only checks for the process's existence.
    let rc = unsafe { libc::kill(pid, 0) };
    rc == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}

/// Remove staging folders of dead processes and recover an aside copy left
/// by an interrupted replacement.
fn recover(target: &Path) -> Result<(), FolderError> {
    let parent = parent_of(target);
    let Ok(dir) = fs::read_dir(&parent) else { return Ok(()) };
    let staging = hidden_prefix(target, "staging")?;
    let aside = hidden_prefix(target, "aside")?;
    for entry in dir.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let (rest, is_aside) = if let Some(r) = name.strip_prefix(&staging) {
            (r, false)
        } else if let Some(r) = name.strip_prefix(&aside) {
            (r, true)
        } else {
            continue;
        };
        let Some(pid) = rest.split('-').next().and_then(|p| p.parse::<i32>().ok()) else { continue };
        if process_alive(pid) {
            continue;
        }
        let path = entry.path();
        // Only folders this project made: they carry a record from their first moment.
        if read_record(&path).ok().flatten().is_none() {
            continue;
        }
        if is_aside && fs::symlink_metadata(target).is_err() {
            // Killed between moving the old run aside and moving the new one in.
            fs::rename(&path, target).map_err(|e| io_error(&path, "cannot restore the previous run", e))?;
        } else {
            fs::remove_dir_all(&path).map_err(|e| io_error(&path, "cannot remove a stale staging folder", e))?;
        }
    }
    Ok(())
}

fn lock_dir(path: &Path) -> Result<File, FolderError> {
    let file = File::open(path).map_err(|e| io_error(path, "cannot open the folder", e))?;
    #[cfg(unix)]
    {
        use std::os::unix::io::AsRawFd;
        // SAFETY: flock on a file descriptor this function owns.
        let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
        if rc != 0 {
            let e = std::io::Error::last_os_error();
            if e.raw_os_error() == Some(libc::EWOULDBLOCK) {
                return Err(error(path, "another inertia-cube process is writing this folder; wait for it or choose another folder"));
            }
            return Err(io_error(path, "cannot lock the folder", e));
        }
    }
    Ok(file)
}

/// Exchange two existing paths atomically where the platform can.
fn exchange(a: &Path, b: &Path) -> std::io::Result<bool> {
    #[cfg(target_os = "linux")]
    {
        use std::ffi::CString;
        use std::os::unix::ffi::OsStrExt;
        let ca = CString::new(a.as_os_str().as_bytes()).map_err(|_| std::io::ErrorKind::InvalidInput)?;
        let cb = CString::new(b.as_os_str().as_bytes()).map_err(|_| std::io::ErrorKind::InvalidInput)?;
        const RENAME_EXCHANGE: libc::c_uint = 1 << 1;
        // SAFETY: two NUL-terminated paths relative to the working directory.
        let rc = unsafe { libc::syscall(libc::SYS_renameat2, libc::AT_FDCWD, ca.as_ptr(), libc::AT_FDCWD, cb.as_ptr(), RENAME_EXCHANGE) };
        if rc == 0 {
            return Ok(true);
        }
        let e = std::io::Error::last_os_error();
        return match e.raw_os_error() {
            // Not supported by the kernel or the file system: fall back.
            Some(libc::ENOSYS) | Some(libc::EINVAL) | Some(libc::EOPNOTSUPP) => Ok(false),
            _ => Err(e),
        };
    }
    #[allow(unreachable_code)]
    Ok(false)
}

fn sync_dir(path: &Path) {
    if let Ok(d) = File::open(path) {
        let _ = d.sync_all();
    }
}

/// Put the complete `staging` folder at `target`. The previous content of
/// `target` (checked to be replaceable) is deleted afterwards.
fn move_into_place(staging: &Path, target: &Path) -> Result<(), FolderError> {
    match fs::symlink_metadata(target) {
        Err(_) => {
            fs::rename(staging, target).map_err(|e| io_error(target, "cannot move the run into place", e))?;
        }
        Ok(_) => {
            if exchange(staging, target).map_err(|e| io_error(target, "cannot exchange the run into place", e))? {
                // `staging` now holds the previous content.
                fs::remove_dir_all(staging).map_err(|e| io_error(staging, "cannot remove the previous run", e))?;
            } else {
                let aside = parent_of(target).join(format!("{}{}", hidden_prefix(target, "aside")?, unique_suffix()));
                fs::rename(target, &aside).map_err(|e| io_error(target, "cannot move the previous run aside", e))?;
                if let Err(e) = fs::rename(staging, target) {
                    let _ = fs::rename(&aside, target);
                    return Err(io_error(target, "cannot move the run into place", e));
                }
                fs::remove_dir_all(&aside).map_err(|e| io_error(&aside, "cannot remove the previous run", e))?;
            }
        }
    }
    sync_dir(&parent_of(target));
    Ok(())
}

/// Where a committed run went.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Committed {
    pub path: PathBuf,
    /// Written beside the target (`NAME.failed`) to keep a successful run.
    pub beside: bool,
}

/// A run's output folder, checked and locked before the work starts.
#[derive(Debug)]
pub struct RunFolder {
    target: PathBuf,
    failed: PathBuf,
    existing: Existing,
    replace: Replace,
    staging: PathBuf,
    /// We made `target` (empty) to lock it; removed again if nothing is committed.
    created_target: bool,
    _lock: File,
    committed: bool,
}

impl RunFolder {
    /// Check `target` (and `NAME.failed`) before any work: refuse a path that
    /// is a file, a symbolic link, or a folder holding anything this project
    /// did not write; make sure a staging folder can be created beside it;
    /// lock it against other writers.
    pub fn prepare(target: &Path, replace: Replace) -> Result<RunFolder, FolderError> {
        if target.file_name().is_none() {
            return Err(error(target, "is not a folder name (it ends in `..` or is a root)"));
        }
        recover(target)?;
        let existing = inspect(target)?;
        let failed = sibling(target, ".failed")?;
        inspect(&failed)?;
        let parent = parent_of(target);
        fs::create_dir_all(&parent).map_err(|e| io_error(&parent, "cannot create the parent folder", e))?;
        // Only a folder this process made is removed again on failure: another
        // writer may have made it a moment earlier.
        let created_target = existing == Existing::Absent
            && match fs::create_dir(target) {
                Ok(()) => true,
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => false,
                Err(e) => return Err(io_error(target, "cannot create the folder", e)),
            };
        let lock = lock_dir(target).inspect_err(|_| {
            if created_target {
                let _ = fs::remove_dir(target);
            }
        })?;
        // Checked again under the lock: another process may have written it meanwhile.
        let existing = match inspect(target)? {
            Existing::Absent => Existing::Empty,
            other => other,
        };
        let staging = parent.join(format!("{}{}", hidden_prefix(target, "staging")?, unique_suffix()));
        let me = RunFolder { target: target.to_path_buf(), failed, existing, replace, staging, created_target, _lock: lock, committed: false };
        fs::create_dir(&me.staging).map_err(|e| io_error(&me.staging, "cannot create a staging folder beside the output (is the parent writable?)", e))?;
        let probe = FolderRecord { format: RECORD_FORMAT, files: BTreeSet::new(), run: Some(RunRecord { kind: String::new(), success: false, complete: false }) };
        me.write_file_in_staging(RECORD_FILE, record_json(&probe).as_bytes())?;
        Ok(me)
    }

    fn write_file_in_staging(&self, name: &str, bytes: &[u8]) -> Result<(), FolderError> {
        let path = self.staging.join(name);
        let mut f = File::create(&path).map_err(|e| io_error(&path, "cannot write", e))?;
        f.write_all(bytes).map_err(|e| io_error(&path, "cannot write", e))?;
        f.sync_all().map_err(|e| io_error(&path, "cannot write", e))?;
        Ok(())
    }

    /// Write `files` and move them into place; see the module docs for
    /// where an unsuccessful run goes.
    pub fn commit(mut self, kind: &str, success: bool, files: &[(&str, &[u8])]) -> Result<Committed, FolderError> {
        let mut names = BTreeSet::new();
        for (name, bytes) in files {
            if name.is_empty() || *name == RECORD_FILE || name.contains('/') || name.starts_with('.') {
                return Err(error(&self.target, format!("{name:?} is not a file name a run may write")));
            }
            self.write_file_in_staging(name, bytes)?;
            names.insert(name.to_string());
        }
        let record = FolderRecord { format: RECORD_FORMAT, files: names, run: Some(RunRecord { kind: kind.to_string(), success, complete: true }) };
        self.write_file_in_staging(RECORD_FILE, record_json(&record).as_bytes())?;
        sync_dir(&self.staging);
        let keep_success = matches!(self.existing, Existing::Run { success: true }) && !success && self.replace != Replace::Always;
        let mut destination = if keep_success { self.failed.clone() } else { self.target.clone() };
        let mut beside = keep_success;
        // Checked again: the user may have put files into the old folder
        // during the run. Then the old folder stays as it is and the run
        // goes to the first free `NAME.N`.
        if inspect(&destination).is_err() {
            destination = (1..)
                .map(|k| sibling(&self.target, &format!(".{k}")))
                .find(|p| p.as_ref().map_or(true, |p| fs::symlink_metadata(p).is_err()))
                .expect("an unbounded search")?;
            beside = true;
        }
        move_into_place(&self.staging, &destination)?;
        self.committed = true;
        Ok(Committed { path: destination, beside })
    }
}

impl Drop for RunFolder {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.staging);
        if self.created_target && !self.committed {
            // Only removes it while still empty.
            let _ = fs::remove_dir(&self.target);
        }
    }
}

/// Write one file atomically, replacing an existing file only when the
/// folder's record lists it (or `overwrite`); the file is added to the
/// folder's record. For outputs that are single files (figures, CSV
/// tables, animations).
pub fn write_owned_file(path: &Path, bytes: &[u8], overwrite: bool) -> Result<(), FolderError> {
    let dir = parent_of(path);
    fs::create_dir_all(&dir).map_err(|e| io_error(&dir, "cannot create the folder", e))?;
    let lock = lock_dir_blocking(&dir)?;
    let (dir, name, mut record) = owned_file_target(path, overwrite)?;
    let tmp = dir.join(format!(".{name}.tmp-{}", unique_suffix()));
    let result = (|| {
        let mut f = File::create(&tmp).map_err(|e| io_error(&tmp, "cannot write", e))?;
        f.write_all(bytes).map_err(|e| io_error(&tmp, "cannot write", e))?;
        f.sync_all().map_err(|e| io_error(&tmp, "cannot write", e))?;
        fs::rename(&tmp, path).map_err(|e| io_error(path, "cannot move into place", e))
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result?;
    if record.files.insert(name) {
        let rec_tmp = dir.join(format!(".{RECORD_FILE}.tmp-{}", unique_suffix()));
        fs::write(&rec_tmp, record_json(&record)).map_err(|e| io_error(&rec_tmp, "cannot write the folder's record", e))?;
        fs::rename(&rec_tmp, dir.join(RECORD_FILE)).map_err(|e| io_error(&dir, "cannot write the folder's record", e))?;
    }
    drop(lock);
    Ok(())
}

/// The checks of [`write_owned_file`], without writing: for a command to
/// refuse an output before its work rather than after.
pub fn check_owned_file(path: &Path, overwrite: bool) -> Result<(), FolderError> {
    let (dir, _, _) = owned_file_target(path, overwrite)?;
    let probe = dir.join(format!(".probe.tmp-{}", unique_suffix()));
    File::create(&probe).map_err(|e| io_error(&dir, "cannot write into the folder", e))?;
    let _ = fs::remove_file(&probe);
    Ok(())
}

fn owned_file_target(path: &Path, overwrite: bool) -> Result<(PathBuf, String, FolderRecord), FolderError> {
    let dir = parent_of(path);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .filter(|n| n != RECORD_FILE)
        .ok_or_else(|| error(path, "is not a file name"))?;
    fs::create_dir_all(&dir).map_err(|e| io_error(&dir, "cannot create the folder", e))?;
    let record = read_record(&dir)?.unwrap_or(FolderRecord { format: RECORD_FORMAT, ..FolderRecord::default() });
    match fs::symlink_metadata(path) {
        Ok(m) if m.is_dir() => return Err(error(path, "is a folder; give a file name")),
        Ok(_) if !overwrite && !record.files.contains(&name) => {
            return Err(error(path, "exists and was not written by this project; nothing was changed: choose another name (or pass --overwrite)"))
        }
        _ => {}
    }
    Ok((dir, name, record))
}

fn lock_dir_blocking(path: &Path) -> Result<File, FolderError> {
    let file = File::open(path).map_err(|e| io_error(path, "cannot open the folder", e))?;
    #[cfg(unix)]
    {
        use std::os::unix::io::AsRawFd;
        // A run folder being written is locked for the whole run; a figure
        // written into it must not wait for that, so only a short wait.
        for _ in 0..50 {
            // SAFETY: flock on a file descriptor this function owns.
            if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } == 0 {
                return Ok(file);
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        return Err(error(path, "another inertia-cube process is writing this folder"));
    }
    #[allow(unreachable_code)]
    Ok(file)
}
