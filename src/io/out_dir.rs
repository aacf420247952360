//! The output folder, and which of its files are floe's.
//!
//! Every command that writes into an output folder (`floe run` and its
//! `--resume`, `floe surface`, `floe render`, `floe serve --out`) records
//! each file it writes in the folder's `.floe-manifest.json`: its path
//! relative to the folder, size, SHA-256 and modification time. A later
//! command removes or overwrites only files the manifest lists and that
//! still match it; a listed file that changed since is the user's (it is
//! dropped from the manifest and left alone), as is every file the
//! manifest does not list. Readers (`floe render`, `--resume`, `floe
//! view`) take as floe's frames and checkpoints only what it lists.
//!
//! **Opening a folder** ([`OutDir::open`]):
//! - missing or empty: floe's from now on;
//! - with a manifest: as it says;
//! - without one, holding floe-named files and a `scene.toml` that parses
//!   (the output of a floe from before manifests): those files are taken
//!   over once, with a warning naming them;
//! - anything else is refused unless `force`. Even then floe writes only
//!   beside the files it did not write: a name it needs that is taken by
//!   one is an error naming it.
//!
//! Never touched, `force` or not: the inputs of the command (the scene
//! file, its meshes), and anything reached through a symbolic link (a
//! folder on the way that is a link is refused; floe makes no links, so a
//! file that is one is not floe's).
//!
//! **Writing.** A file is written under a temporary name only floe makes
//! (`.floe-tmp.<pid>.<n>.<name>`), hashed as it is written, then renamed
//! into place. Names a run will write are first *reserved* in the
//! manifest on disk (`"writing": pid`), so that a run killed at any point
//! leaves nothing unlisted: the next command takes whatever a dead
//! process reserved and left behind as floe's. Runs reserve the files of
//! the frames ahead in chunks that grow with the run ([`OutDir::reserve_frames`]),
//! so the manifest is saved a logarithmic number of times. A pass that
//! replaces a whole folder (`render/`, `surfaces/`) writes its new files
//! into a staging folder (`.floe-staging.<pid>.<n>`) and swaps them in only
//! when all are made ([`Batch`]): a failure leaves the previous ones
//! intact. Two floe processes may share a folder: saving merges this
//! process's changes into the manifest as it is on disk, and temporary
//! files and staging folders are cleaned only when their process is gone.

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::fs;
use std::io::{self, BufWriter, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::UNIX_EPOCH;

/// The manifest's file name in the output folder.
pub const MANIFEST: &str = ".floe-manifest.json";
/// Prefix of floe's temporary files: `.floe-tmp.<pid>.<n>.<name>`.
pub const TMP_PREFIX: &str = ".floe-tmp.";
/// Prefix of the staging folders of [`Batch`]: `.floe-staging.<pid>.<n>`.
pub const STAGING_PREFIX: &str = ".floe-staging.";
/// The folders floe writes into, below the output folder.
const FOLDERS: [&str; 5] = ["", "frames", "surfaces", "render", "checkpoints"];
/// Names shown in the take-over warning before "and N more".
const NAMED: usize = 12;

/// What the manifest records of one file.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Entry {
    /// Bytes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size: Option<u64>,
    /// SHA-256 of the contents, hex.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sha256: Option<String>,
    /// Modification time (ns since 1970) as floe left it: a file whose
    /// size and time are both unchanged is not read again to compare.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub modified_ns: Option<u64>,
    /// Reserved by this process, which is writing it (or about to).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub writing: Option<u32>,
}

/// `.floe-manifest.json`.
#[derive(Debug, Default, Serialize, Deserialize)]
struct ManifestFile {
    #[serde(default)]
    about: String,
    #[serde(default)]
    floe: String,
    #[serde(default)]
    files: BTreeMap<String, Entry>,
}

const ABOUT: &str = "The files floe wrote in this folder (paths relative to it). floe removes or overwrites only these, and only while they match size and sha256; everything else here is left alone.";

/// How [`OutDir::open`] may take a folder.
#[derive(Clone, Debug, Default)]
pub struct Open {
    /// Create the folder when it is missing (a run); otherwise it must
    /// hold a floe run (a pass over one).
    pub create: bool,
    /// Write into a folder that holds files floe did not write (beside
    /// them, never over them).
    pub force: bool,
    /// The command's input files, never written or removed.
    pub inputs: Vec<PathBuf>,
}

/// Whose a name in the folder is.
#[derive(Debug, PartialEq, Eq)]
enum Slot {
    /// Nothing there.
    Free,
    /// floe's, as the manifest records it (or reserved by this process).
    Ours,
    /// The user's; why.
    Theirs(String),
}

struct Inner {
    /// The folder as named, and its canonical path.
    root: PathBuf,
    canonical: PathBuf,
    files: BTreeMap<String, Entry>,
    /// This process's changes since the manifest was last saved (`None`:
    /// removed), merged into the manifest on disk at each save.
    changes: BTreeMap<String, Option<Entry>>,
    /// Canonical paths of the inputs.
    inputs: Vec<PathBuf>,
    /// Files taken over from a folder without a manifest.
    taken_over: Vec<String>,
    pid: u32,
    counter: u64,
    finished: bool,
}

/// An output folder opened for writing: what floe owns in it, shared by
/// the threads of a run (the surface worker writes too).
#[derive(Clone)]
pub struct OutDir {
    root: PathBuf,
    inner: Arc<Mutex<Inner>>,
}

/// An error of the output folder, with what to do about it.
pub type Error = String;

/// `rel` is a relative path of `/`-separated names, none of them `.`,
/// `..` or empty.
fn valid_rel(rel: &str) -> bool {
    !rel.is_empty()
        && rel
            .split('/')
            .all(|c| !c.is_empty() && c != "." && c != "..")
}

/// Modification time of `m` in ns since 1970.
fn modified_ns(m: &fs::Metadata) -> Option<u64> {
    let t = m.modified().ok()?.duration_since(UNIX_EPOCH).ok()?;
    u64::try_from(t.as_nanos()).ok()
}

/// SHA-256 (hex) and size of the file at `path`.
fn hash_file(path: &Path) -> io::Result<(String, u64)> {
    let mut f = fs::File::open(path)?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    let mut size = 0u64;
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
        size += n as u64;
    }
    Ok((hex(&h.finalize()), size))
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The entry of a file as it is now on disk (`None`: not a regular file).
fn entry_of(path: &Path) -> Option<Entry> {
    let m = fs::symlink_metadata(path).ok()?;
    if !m.file_type().is_file() {
        return None;
    }
    let (sha, size) = hash_file(path).ok()?;
    Some(Entry {
        size: Some(size),
        sha256: Some(sha),
        modified_ns: modified_ns(&m),
        writing: None,
    })
}

/// True while process `pid` runs (Linux: `/proc/<pid>`; elsewhere only
/// this process is known to run).
fn alive(pid: u32) -> bool {
    pid == std::process::id()
        || (Path::new("/proc/self").exists() && Path::new("/proc").join(pid.to_string()).exists())
}

/// The process that made a temporary file or staging folder, from its name.
fn maker(name: &str) -> Option<u32> {
    let rest = name
        .strip_prefix(TMP_PREFIX)
        .or_else(|| name.strip_prefix(STAGING_PREFIX))?;
    rest.split('.').next()?.parse().ok()
}

/// A writer that hashes and counts what passes through it.
struct Hashing<W: Write> {
    inner: W,
    hash: Sha256,
    size: u64,
}

impl<W: Write> Write for Hashing<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.hash.update(&buf[..n]);
        self.size += n as u64;
        Ok(n)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

/// Write `path` through `f` under a temporary sibling name, then rename it
/// into place; the entry of what was written. Nothing is left under the
/// temporary name when it fails.
fn write_renamed(
    path: &Path,
    tmp: &Path,
    f: &mut dyn FnMut(&mut dyn Write) -> io::Result<()>,
) -> io::Result<Entry> {
    let result = (|| {
        let mut w = Hashing {
            inner: BufWriter::new(fs::File::create(tmp)?),
            hash: Sha256::new(),
            size: 0,
        };
        f(&mut w)?;
        w.flush()?;
        let (sha, size) = (hex(&w.hash.finalize_reset()), w.size);
        drop(w);
        fs::rename(tmp, path)?;
        let m = fs::symlink_metadata(path)?;
        Ok(Entry {
            size: Some(size),
            sha256: Some(sha),
            modified_ns: modified_ns(&m),
            writing: None,
        })
    })();
    if result.is_err() {
        let _ = fs::remove_file(tmp);
    }
    result
}

/// The names floe gave its outputs before it kept a manifest (a folder of
/// such files with a `scene.toml` is taken over once).
fn legacy_name(rel: &str) -> bool {
    let (folder, name) = rel.rsplit_once('/').unwrap_or(("", rel));
    let numbered = |prefix: &str, exts: &[&str]| {
        name.strip_prefix(prefix)
            .and_then(|n| n.rsplit_once('.'))
            .is_some_and(|(n, ext)| {
                exts.contains(&ext) && !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit())
            })
    };
    match folder {
        "" => ["frames.pvd", "stats.jsonl", "scene.toml"].contains(&name),
        "frames" => numbered("frame_", &["vtu", "ply"]),
        "surfaces" => {
            numbered("liquid_", &["obj", "ply", "vtu"])
                || numbered("solid_", &["obj", "ply", "vtu"])
        }
        "render" => {
            numbered("frame_", &["png"]) || name == "animation.gif" || name == "animation.mp4"
        }
        "checkpoints" => numbered("checkpoint_", &["bin"]),
        _ => false,
    }
}

/// The relative paths of the entries of `root`'s floe folders, but the
/// manifest, temporary files and staging folders of floe (all kinds of
/// entry: files, folders, links).
fn entries_of(root: &Path) -> Vec<(String, fs::FileType)> {
    let mut found = Vec::new();
    for folder in FOLDERS {
        let dir = root.join(folder);
        if !folder.is_empty() && fs::symlink_metadata(&dir).is_ok_and(|m| !m.is_dir()) {
            continue;
        }
        for e in fs::read_dir(&dir).into_iter().flatten().flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name == MANIFEST || maker(&name).is_some() {
                continue;
            }
            let Ok(kind) = e.file_type() else { continue };
            let rel = if folder.is_empty() {
                name
            } else {
                format!("{folder}/{name}")
            };
            if kind.is_dir() && folder.is_empty() && FOLDERS.contains(&rel.as_str()) {
                continue;
            }
            found.push((rel, kind));
        }
    }
    found.sort_by(|a, b| a.0.cmp(&b.0));
    found
}

/// Remove temporary files and staging folders of processes that are gone.
fn remove_leftovers(root: &Path) {
    for folder in FOLDERS {
        let dir = root.join(folder);
        if fs::symlink_metadata(&dir).is_ok_and(|m| m.file_type().is_symlink()) {
            continue;
        }
        for e in fs::read_dir(&dir).into_iter().flatten().flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let Some(pid) = maker(&name) else { continue };
            if alive(pid) {
                continue;
            }
            match e.file_type() {
                Ok(t) if t.is_dir() && name.starts_with(STAGING_PREFIX) => {
                    let _ = fs::remove_dir_all(e.path());
                }
                Ok(t) if t.is_file() && name.starts_with(TMP_PREFIX) => {
                    let _ = fs::remove_file(e.path());
                }
                _ => {}
            }
        }
    }
}

/// The manifest of `root` as it is on disk: `Ok(None)` without one.
fn load(root: &Path) -> Result<Option<ManifestFile>, Error> {
    let path = root.join(MANIFEST);
    match fs::read_to_string(&path) {
        Ok(text) => serde_json::from_str(&text).map(Some).map_err(|e| {
            format!(
                "{} is damaged ({e}), so floe cannot tell its files from yours: choose another folder with --out, or pass --force to write beside what is there (floe then takes over only the files it recognises as a run's, when the folder holds its scene.toml)",
                path.display()
            )
        }),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(format!("cannot read {}: {e}", path.display())),
    }
}

/// The files listed in `root`'s manifest that are there (a name reserved
/// by a run may not be written yet), or `None` without a manifest: what a
/// reader takes as floe's (frames, checkpoints).
pub fn listed(root: &Path) -> Option<Vec<String>> {
    let m = load(root).ok()??;
    let there = |rel: &String| fs::symlink_metadata(root.join(rel)).is_ok_and(|m| m.is_file());
    Some(m.files.into_keys().filter(there).collect())
}

/// The files of `folder` (a folder of `root`, no trailing `/`) that a
/// reader takes as floe's: those the manifest lists, or every file there
/// in a folder from before manifests; relative paths.
pub fn files_in(root: &Path, folder: &str) -> Vec<String> {
    let prefix = format!("{folder}/");
    match listed(root) {
        Some(listed) => listed
            .into_iter()
            .filter(|rel| rel.starts_with(&prefix))
            .collect(),
        None => fs::read_dir(root.join(folder))
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| format!("{prefix}{}", e.file_name().to_string_lossy()))
            .collect(),
    }
}

impl OutDir {
    /// Open `root` for writing, by the rules of the module doc.
    pub fn open(root: &Path, how: Open) -> Result<OutDir, Error> {
        let exists = fs::symlink_metadata(root).is_ok();
        if !exists {
            if !how.create {
                return Err(format!(
                    "{} does not exist: give the output folder of a `floe run`",
                    root.display()
                ));
            }
            fs::create_dir_all(root).map_err(|e| {
                format!(
                    "cannot create the output folder {}: {e} (choose a writable folder with --out)",
                    root.display()
                )
            })?;
        }
        if !fs::metadata(root).is_ok_and(|m| m.is_dir()) {
            return Err(format!(
                "{} is not a folder: choose an output folder with --out",
                root.display()
            ));
        }
        let canonical = root
            .canonicalize()
            .map_err(|e| format!("cannot open {}: {e}", root.display()))?;
        remove_leftovers(root);
        let pid = std::process::id();
        let mut taken_over = Vec::new();
        let files = match load(root) {
            Ok(Some(m)) => m.files,
            Err(e) if !how.force => return Err(e),
            Err(_) | Ok(None) => {
                let present = entries_of(root);
                let scene_parses = fs::read_to_string(root.join("scene.toml"))
                    .is_ok_and(|t| crate::scene::parse(&t, "scene.toml").is_ok());
                let ours: Vec<&String> = present
                    .iter()
                    .filter(|(rel, kind)| kind.is_file() && legacy_name(rel))
                    .map(|(rel, _)| rel)
                    .collect();
                if scene_parses && !ours.is_empty() {
                    taken_over = ours.into_iter().cloned().collect();
                    BTreeMap::new()
                } else if present.is_empty() || how.force {
                    BTreeMap::new()
                } else {
                    let first = root.join(&present[0].0);
                    return Err(if how.create {
                        format!(
                            "{} holds {} which floe did not write (there is no {MANIFEST} of floe's in it): choose an empty or new folder with --out, or pass --force to write beside what is there (floe never overwrites or removes a file it did not write)",
                            root.display(),
                            first.display(),
                        )
                    } else {
                        format!(
                            "{} holds {} which floe did not write, and no {MANIFEST}: give the output folder of a `floe run`",
                            root.display(),
                            first.display(),
                        )
                    });
                }
            }
        };
        let inputs = how
            .inputs
            .iter()
            .filter_map(|p| p.canonicalize().ok())
            .collect();
        let mut inner = Inner {
            root: root.to_path_buf(),
            canonical,
            files,
            changes: BTreeMap::new(),
            inputs,
            taken_over,
            pid,
            counter: 0,
            finished: false,
        };
        // What a process that is gone reserved is floe's, if it left a
        // file there; so is what was taken over.
        let dead: Vec<String> = inner
            .files
            .iter()
            .filter(|(_, e)| e.writing.is_some_and(|p| !alive(p)))
            .map(|(rel, _)| rel.clone())
            .chain(inner.taken_over.iter().cloned())
            .collect();
        for rel in dead {
            let now = entry_of(&root.join(&rel));
            inner.set(&rel, now);
        }
        let out = OutDir {
            root: root.to_path_buf(),
            inner: Arc::new(Mutex::new(inner)),
        };
        if !out.lock().changes.is_empty() || !exists {
            out.save()?;
        }
        Ok(out)
    }

    fn lock(&self) -> MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The folder, as named.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The absolute path of `rel` in the folder.
    pub fn path(&self, rel: &str) -> PathBuf {
        self.root.join(rel)
    }

    /// The warning to print after a take-over of a folder without a
    /// manifest, if there was one: the files taken over.
    pub fn take_over_warning(&self) -> Option<String> {
        let taken = self.lock().taken_over.clone();
        if taken.is_empty() {
            return None;
        }
        let shown: Vec<&str> = taken.iter().take(NAMED).map(String::as_str).collect();
        let more = taken.len().saturating_sub(NAMED);
        Some(format!(
            "{} has no {MANIFEST} (written by an earlier floe): taking over the {} files of its run: {}{}; they are listed in {} now, and everything else there is left alone",
            self.root.display(),
            taken.len(),
            shown.join(", "),
            if more > 0 {
                format!(" and {more} more")
            } else {
                String::new()
            },
            self.root.join(MANIFEST).display()
        ))
    }

    /// The files floe owns under `prefix` (a folder with a trailing `/`,
    /// or "" for all), sorted.
    pub fn owned(&self, prefix: &str) -> Vec<String> {
        self.lock()
            .files
            .keys()
            .filter(|k| k.starts_with(prefix))
            .cloned()
            .collect()
    }

    /// Reserve `rels` for writing: each must be free or floe's (else an
    /// error naming it), and is marked as this process's in the manifest
    /// on disk before this returns.
    pub fn reserve<I: IntoIterator<Item = String>>(&self, rels: I) -> Result<(), Error> {
        let mut inner = self.lock();
        let pid = inner.pid;
        let mut marked = false;
        for rel in rels {
            inner.writable(&rel)?;
            let entry = inner.files.get(&rel);
            if entry.is_some_and(|e| e.writing == Some(pid)) {
                continue;
            }
            let mut e = entry.cloned().unwrap_or_default();
            e.writing = Some(pid);
            inner.set(&rel, Some(e));
            marked = true;
        }
        if marked {
            inner.save()?;
        }
        Ok(())
    }

    /// Reserve the files of the frames from `frame` on, ahead of the run,
    /// unless `ahead` (the first frame not reserved yet, kept by the
    /// caller) is past it: each time about half as many frames again as
    /// were written, at least 16, up to `last`. `names` lists a frame's files.
    pub fn reserve_frames(
        &self,
        ahead: &mut u32,
        frame: u32,
        last: Option<u32>,
        names: impl Fn(u32, &mut Vec<String>),
    ) -> Result<(), Error> {
        if frame < *ahead {
            return Ok(());
        }
        let mut to = frame.saturating_add((frame / 2).max(16));
        if let Some(last) = last {
            to = to.min(last.max(frame));
        }
        let mut rels = Vec::new();
        for f in frame..=to {
            names(f, &mut rels);
        }
        self.reserve(rels)?;
        *ahead = to.saturating_add(1);
        Ok(())
    }

    /// Write `rel` (free or floe's, else an error naming it) atomically
    /// and record it.
    pub fn write(
        &self,
        rel: &str,
        mut f: impl FnMut(&mut dyn Write) -> io::Result<()>,
    ) -> Result<(), (PathBuf, io::Error)> {
        let path = self.path(rel);
        let tmp = {
            let mut inner = self.lock();
            inner
                .writable(rel)
                .map_err(|e| (path.clone(), io::Error::other(e)))?;
            inner.temporary(&path)
        };
        let entry = write_renamed(&path, &tmp, &mut f).map_err(|e| (path.clone(), e))?;
        let mut inner = self.lock();
        let writing = inner.files.get(rel).and_then(|e| e.writing);
        inner.set(rel, Some(Entry { writing, ..entry }));
        Ok(())
    }

    /// Open `rel` (free or floe's) to append to it, reserved until
    /// [`OutDir::finish`] records what it holds.
    pub fn append(&self, rel: &str) -> Result<fs::File, (PathBuf, io::Error)> {
        let path = self.path(rel);
        self.reserve([rel.to_string()])
            .map_err(|e| (path.clone(), io::Error::other(e)))?;
        fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(|e| (path, e))
    }

    /// Remove `rel` if it is floe's and unchanged (a reservation of this
    /// process stays); a changed one is the user's: dropped from the
    /// manifest and left. False only for such a file.
    pub fn remove(&self, rel: &str) -> bool {
        self.lock().remove(rel)
    }

    /// Remove every file floe owns here (an earlier run's outputs);
    /// returns the listed files that changed and are left as the user's.
    pub fn clear(&self) -> Vec<String> {
        let mut inner = self.lock();
        let rels: Vec<String> = inner.files.keys().cloned().collect();
        rels.into_iter().filter(|rel| !inner.remove(rel)).collect()
    }

    /// A staging folder for a pass that replaces a set of files at once.
    pub fn batch(&self) -> Result<Batch, Error> {
        let dir = {
            let mut inner = self.lock();
            inner.counter += 1;
            inner
                .root
                .join(format!("{STAGING_PREFIX}{}.{}", inner.pid, inner.counter))
        };
        fs::create_dir(&dir)
            .map_err(|e| format!("cannot create the staging folder {}: {e}", dir.display()))?;
        Ok(Batch {
            out: self.clone(),
            dir,
        })
    }

    /// Save the manifest: this process's changes merged into it as it is
    /// on disk.
    pub fn save(&self) -> Result<(), Error> {
        self.lock().save()
    }

    /// Record what this process's reserved files hold now (a reserved
    /// name left unwritten is dropped) and save. Called at the end of a
    /// command however it ends (and on drop, as a last resort).
    pub fn finish(&self) -> Result<(), Error> {
        let mut inner = self.lock();
        inner.finished = true;
        let pid = inner.pid;
        let reserved: Vec<String> = inner
            .files
            .iter()
            .filter(|(_, e)| e.writing == Some(pid))
            .map(|(rel, _)| rel.clone())
            .collect();
        for rel in reserved {
            let path = inner.root.join(&rel);
            let e = inner.files[&rel].clone();
            let now = match (e.sha256.is_some(), fs::symlink_metadata(&path)) {
                // Written by `write`: hashed then; unchanged since?
                (true, Ok(m))
                    if m.file_type().is_file()
                        && Some(m.len()) == e.size
                        && modified_ns(&m) == e.modified_ns =>
                {
                    Some(Entry { writing: None, ..e })
                }
                _ => entry_of(&path),
            };
            inner.set(&rel, now);
        }
        inner.save()
    }
}

impl Drop for Inner {
    fn drop(&mut self) {
        if !self.finished && !self.changes.is_empty() {
            let _ = self.save();
        }
    }
}

impl Inner {
    /// Record `entry` for `rel` (`None`: drop it).
    fn set(&mut self, rel: &str, entry: Option<Entry>) {
        match &entry {
            Some(e) => self.files.insert(rel.to_string(), e.clone()),
            None => self.files.remove(rel),
        };
        self.changes.insert(rel.to_string(), entry);
    }

    /// A fresh temporary name beside `path`.
    fn temporary(&mut self, path: &Path) -> PathBuf {
        self.counter += 1;
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        path.with_file_name(format!("{TMP_PREFIX}{}.{}.{name}", self.pid, self.counter))
    }

    /// Whose `rel` is.
    fn slot(&self, rel: &str) -> Slot {
        let path = self.root.join(rel);
        let meta = fs::symlink_metadata(&path);
        let manifest = self.root.join(MANIFEST);
        match (self.files.get(rel), meta) {
            (_, Err(_)) => Slot::Free,
            (Some(e), Ok(_)) if e.writing == Some(self.pid) && e.sha256.is_none() => Slot::Ours,
            (Some(e), Ok(_)) if e.writing.is_some_and(|p| p != self.pid) => Slot::Theirs(format!(
                "{} is being written by another floe (process {}) in the same folder: let it finish, or choose another folder with --out",
                path.display(),
                e.writing.unwrap_or(0)
            )),
            (Some(e), Ok(m)) => {
                let same = m.file_type().is_file()
                    && Some(m.len()) == e.size
                    && (modified_ns(&m) == e.modified_ns
                        || hash_file(&path).is_ok_and(|(h, _)| Some(h) == e.sha256));
                if same {
                    Slot::Ours
                } else {
                    Slot::Theirs(format!(
                        "{} changed since floe wrote it, so it is yours now and floe leaves it alone: move it away, or choose another folder with --out",
                        path.display()
                    ))
                }
            }
            (None, Ok(_)) => Slot::Theirs(format!(
                "{} is not floe's (it is not in {}), and floe never overwrites a file it did not write: move it away, or choose another folder with --out",
                path.display(),
                manifest.display()
            )),
        }
    }

    /// Check that floe may write `rel`, making the folders on its way
    /// (none of which may be a link or a file).
    fn writable(&self, rel: &str) -> Result<(), Error> {
        if !valid_rel(rel) {
            return Err(format!("{rel}: not a path inside the output folder"));
        }
        let mut dir = self.root.clone();
        let parts: Vec<&str> = rel.split('/').collect();
        for part in &parts[..parts.len() - 1] {
            dir.push(part);
            match fs::symlink_metadata(&dir) {
                Ok(m) if m.file_type().is_symlink() => {
                    return Err(format!(
                        "{} is a symbolic link, and floe writes only inside the output folder {}: remove the link, or choose another folder with --out",
                        dir.display(),
                        self.root.display()
                    ))
                }
                Ok(m) if !m.is_dir() => {
                    return Err(format!(
                        "{} is a file where floe writes a folder: move it away, or choose another folder with --out",
                        dir.display()
                    ))
                }
                Ok(_) => {}
                Err(_) => fs::create_dir(&dir)
                    .or_else(|e| if dir.is_dir() { Ok(()) } else { Err(e) })
                    .map_err(|e| format!("cannot create {}: {e}", dir.display()))?,
            }
        }
        let target = self.canonical.join(rel);
        if self.inputs.contains(&target) {
            return Err(format!(
                "{} is an input of this command (the scene or a mesh it reads), which floe never overwrites: choose another folder with --out",
                self.root.join(rel).display()
            ));
        }
        match self.slot(rel) {
            Slot::Theirs(why) => Err(why),
            Slot::Free | Slot::Ours => Ok(()),
        }
    }

    fn remove(&mut self, rel: &str) -> bool {
        let Some(entry) = self.files.get(rel) else {
            return true;
        };
        let reserved = (entry.writing == Some(self.pid)).then(|| Entry {
            writing: Some(self.pid),
            ..Entry::default()
        });
        match self.slot(rel) {
            Slot::Ours => {
                let _ = fs::remove_file(self.root.join(rel));
                self.set(rel, reserved);
                true
            }
            Slot::Free => {
                self.set(rel, reserved);
                true
            }
            Slot::Theirs(_) => {
                self.set(rel, None);
                false
            }
        }
    }

    fn save(&mut self) -> Result<(), Error> {
        let mut files = match load(&self.root) {
            Ok(Some(m)) => m.files,
            _ => BTreeMap::new(),
        };
        for (rel, change) in &self.changes {
            match change {
                Some(e) => files.insert(rel.clone(), e.clone()),
                None => files.remove(rel),
            };
        }
        let file = ManifestFile {
            about: ABOUT.into(),
            floe: env!("CARGO_PKG_VERSION").into(),
            files,
        };
        let text = serde_json::to_string_pretty(&file).map_err(|e| e.to_string())?;
        let path = self.root.join(MANIFEST);
        let tmp = self.temporary(&path);
        write_renamed(&path, &tmp, &mut |w| w.write_all(text.as_bytes())).map_err(|e| {
            format!(
                "cannot write {}: {e} (choose a writable folder with --out)",
                path.display()
            )
        })?;
        self.files = file.files;
        self.changes.clear();
        Ok(())
    }
}

/// A staging folder whose files replace a set of floe's files at once
/// ([`Batch::commit`]); dropped uncommitted, it is removed and nothing in
/// the output folder changed.
pub struct Batch {
    out: OutDir,
    dir: PathBuf,
}

impl Batch {
    /// The staging path of `rel` (its folders made): write the file there
    /// by any means.
    pub fn path(&self, rel: &str) -> io::Result<PathBuf> {
        if !valid_rel(rel) {
            return Err(io::Error::other(format!("{rel}: not a relative path")));
        }
        let path = self.dir.join(rel);
        if let Some(parent) = path.parent() {
            fs::create_dir_all(parent)?;
        }
        Ok(path)
    }

    /// Write `rel` into the staging folder.
    pub fn write(
        &self,
        rel: &str,
        f: impl FnOnce(&mut dyn Write) -> io::Result<()>,
    ) -> Result<(), (PathBuf, io::Error)> {
        let target = self.out.path(rel);
        let path = self.path(rel).map_err(|e| (target.clone(), e))?;
        let mut w = BufWriter::new(fs::File::create(&path).map_err(|e| (target.clone(), e))?);
        f(&mut w).and_then(|_| w.flush()).map_err(|e| (target, e))
    }

    /// The files staged so far, relative paths, sorted.
    fn staged(&self) -> Vec<String> {
        fn walk(dir: &Path, prefix: &str, out: &mut Vec<String>) {
            for e in fs::read_dir(dir).into_iter().flatten().flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                let rel = if prefix.is_empty() {
                    name
                } else {
                    format!("{prefix}/{name}")
                };
                match e.file_type() {
                    Ok(t) if t.is_dir() => walk(&e.path(), &rel, out),
                    Ok(t) if t.is_file() => out.push(rel),
                    _ => {}
                }
            }
        }
        let mut v = Vec::new();
        walk(&self.dir, "", &mut v);
        v.sort();
        v
    }

    /// Swap the staged files in for floe's files under `replacing` (a
    /// folder with a trailing `/`): first every staged name is checked
    /// (an error naming the first the user's file holds, nothing
    /// changed), then floe's old files there go and the new ones are
    /// moved in. Returns the old files left as the user's (changed since
    /// floe wrote them).
    pub fn commit(self, replacing: &str) -> Result<Vec<String>, Error> {
        let staged = self.staged();
        self.out.reserve(staged.iter().cloned())?;
        let mut left = Vec::new();
        for rel in self.out.owned(replacing) {
            if staged.contains(&rel) {
                continue;
            }
            if !self.out.remove(&rel) {
                left.push(rel);
            }
        }
        for rel in &staged {
            let (from, to) = (self.dir.join(rel), self.out.path(rel));
            fs::rename(&from, &to)
                .map_err(|e| format!("cannot move {} into place: {e}", to.display()))?;
            let mut inner = self.out.lock();
            let entry = entry_of(&to);
            inner.set(rel, entry);
        }
        self.out.save()?;
        Ok(left)
    }
}

impl Drop for Batch {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.dir);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("floe-outdir-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn create() -> Open {
        Open {
            create: true,
            ..Open::default()
        }
    }

    #[test]
    fn names_floe_used_before_the_manifest_and_only_those() {
        for ok in [
            "stats.jsonl",
            "frames/frame_00012.vtu",
            "frames/frame_3.ply",
            "surfaces/solid_00001.obj",
            "render/animation.gif",
            "checkpoints/checkpoint_00004.bin",
        ] {
            assert!(legacy_name(ok), "{ok}");
        }
        for bad in [
            ".draft.tmp.md",
            "frames/frame_x.vtu",
            "frames/frame_.vtu",
            "notes.txt",
            "frames/stats.jsonl",
            "render/frame_00001.jpg",
        ] {
            assert!(!legacy_name(bad), "{bad}");
        }
        assert_eq!(maker(".floe-tmp.123.4.frame_00001.vtu"), Some(123));
        assert_eq!(maker(".floe-staging.77.1"), Some(77));
        assert_eq!(maker(".draft.tmp.md"), None);
    }

    #[test]
    fn only_listed_unchanged_files_are_overwritten_or_removed() {
        let dir = scratch("listed");
        let out = OutDir::open(&dir, create()).unwrap();
        out.reserve(["a.txt".to_string(), "frames/b.txt".to_string()])
            .unwrap();
        out.write("a.txt", |w| w.write_all(b"one")).unwrap();
        out.write("frames/b.txt", |w| w.write_all(b"two")).unwrap();
        out.finish().unwrap();
        let m = load(&dir).unwrap().unwrap();
        let a = &m.files["a.txt"];
        assert_eq!(a.size, Some(3));
        assert_eq!(
            a.sha256.as_deref(),
            Some("7692c3ad3540bb803c020b3aee66cd8887123234ea0c6e7143c0add73ff431ed")
        );
        assert_eq!(a.writing, None);
        // A file of the user's is never written over; a changed one of
        // floe's becomes the user's.
        fs::write(dir.join("mine.txt"), "mine").unwrap();
        fs::write(dir.join("frames/b.txt"), "edited").unwrap();
        let out = OutDir::open(&dir, create()).unwrap();
        assert!(out.write("mine.txt", |w| w.write_all(b"x")).is_err());
        let e = out.reserve(["frames/b.txt".to_string()]).unwrap_err();
        assert!(e.contains("changed since floe wrote it"), "{e}");
        assert_eq!(out.clear(), vec!["frames/b.txt".to_string()]);
        assert!(!dir.join("a.txt").exists());
        assert_eq!(
            fs::read_to_string(dir.join("frames/b.txt")).unwrap(),
            "edited"
        );
        assert_eq!(fs::read_to_string(dir.join("mine.txt")).unwrap(), "mine");
        out.finish().unwrap();
        assert!(load(&dir).unwrap().unwrap().files.is_empty());
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn what_a_dead_process_reserved_is_floes_and_its_temporaries_go() {
        let dir = scratch("dead");
        let out = OutDir::open(&dir, create()).unwrap();
        out.reserve(["x.bin".to_string(), "y.bin".to_string()])
            .unwrap();
        drop(out);
        // As if the process died after writing x.bin: its reservations
        // name a process that is gone.
        let text = fs::read_to_string(dir.join(MANIFEST)).unwrap().replace(
            &format!("\"writing\": {}", std::process::id()),
            "\"writing\": 4000000000",
        );
        fs::write(dir.join(MANIFEST), text).unwrap();
        fs::write(dir.join("x.bin"), "half").unwrap();
        fs::write(dir.join(".floe-tmp.4000000000.1.y.bin"), "tmp").unwrap();
        fs::write(dir.join(".draft.tmp.md"), "the user's").unwrap();
        let out = OutDir::open(&dir, create()).unwrap();
        assert_eq!(out.owned(""), vec!["x.bin".to_string()]);
        assert!(!dir.join(".floe-tmp.4000000000.1.y.bin").exists());
        assert!(dir.join(".draft.tmp.md").exists());
        assert!(out.remove("x.bin") && !dir.join("x.bin").exists());
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_batch_swaps_in_whole_or_not_at_all() {
        let dir = scratch("batch");
        let out = OutDir::open(&dir, create()).unwrap();
        let b = out.batch().unwrap();
        b.write("render/1.png", |w| w.write_all(b"old 1")).unwrap();
        b.write("render/2.png", |w| w.write_all(b"old 2")).unwrap();
        b.commit("render/").unwrap();
        // A pass that fails (dropped uncommitted) changes nothing.
        let b = out.batch().unwrap();
        b.write("render/1.png", |w| w.write_all(b"new 1")).unwrap();
        drop(b);
        assert_eq!(
            fs::read_to_string(dir.join("render/1.png")).unwrap(),
            "old 1"
        );
        assert_eq!(
            fs::read_to_string(dir.join("render/2.png")).unwrap(),
            "old 2"
        );
        // One that succeeds replaces the folder's old files with its own.
        let b = out.batch().unwrap();
        b.write("render/1.png", |w| w.write_all(b"new 1")).unwrap();
        b.commit("render/").unwrap();
        assert_eq!(
            fs::read_to_string(dir.join("render/1.png")).unwrap(),
            "new 1"
        );
        assert!(!dir.join("render/2.png").exists());
        assert_eq!(out.owned("render/"), vec!["render/1.png".to_string()]);
        let leftovers: Vec<_> = fs::read_dir(&dir)
            .unwrap()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().starts_with(STAGING_PREFIX))
            .collect();
        assert!(leftovers.is_empty());
        let _ = fs::remove_dir_all(&dir);
    }

    #[cfg(unix)]
    #[test]
    fn nothing_is_written_through_a_link() {
        let dir = scratch("link");
        let elsewhere = scratch("link-target");
        std::os::unix::fs::symlink(&elsewhere, dir.join("frames")).unwrap();
        // Not floe's: refused, and with force written beside, never through.
        assert!(OutDir::open(&dir, create()).is_err());
        let force = Open {
            force: true,
            ..create()
        };
        let out = OutDir::open(&dir, force).unwrap();
        let e = out
            .reserve(["frames/frame_00000.vtu".to_string()])
            .unwrap_err();
        assert!(e.contains("symbolic link"), "{e}");
        assert!(out
            .write("frames/frame_00000.vtu", |w| w.write_all(b"x"))
            .is_err());
        assert_eq!(fs::read_dir(&elsewhere).unwrap().count(), 0);
        let _ = fs::remove_dir_all(&dir);
        let _ = fs::remove_dir_all(&elsewhere);
    }
}
