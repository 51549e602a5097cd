//! Opening a ledger: read-write (creating and migrating it) or read-only, SQLite's
//! integrity check, the numbered migrations ([`MIGRATIONS`]), and the identity of the
//! ledger's files (a run stops when they are replaced under it).

use std::path::{Path, PathBuf};
use std::time::Duration;

use rusqlite::{Connection, OpenFlags, TransactionBehavior};

use super::{Store, StoreError, sql_error};

/// The migrations, in order: (user_version after applying, file name, SQL).
pub const MIGRATIONS: &[(u32, &str, &str)] = &[
    (
        1,
        "0001_init.sql",
        include_str!("../../../schema/0001_init.sql"),
    ),
    (
        2,
        "0002_slurm.sql",
        include_str!("../../../schema/0002_slurm.sql"),
    ),
    (
        3,
        "0003_executor.sql",
        include_str!("../../../schema/0003_executor.sql"),
    ),
    (
        4,
        "0004_ensembles.sql",
        include_str!("../../../schema/0004_ensembles.sql"),
    ),
    (
        5,
        "0005_variants.sql",
        include_str!("../../../schema/0005_variants.sql"),
    ),
    (
        6,
        "0006_analysis_version.sql",
        include_str!("../../../schema/0006_analysis_version.sql"),
    ),
    (
        7,
        "0007_stages.sql",
        include_str!("../../../schema/0007_stages.sql"),
    ),
];

/// The schema version this program writes: the last migration's, so a new migration cannot
/// be added without it (it would otherwise be skipped on ledgers at the old version).
pub const SCHEMA_VERSION: u32 = MIGRATIONS[MIGRATIONS.len() - 1].0;

const BUSY_TIMEOUT: Duration = Duration::from_secs(60);

/// How long an empty ledger file is taken for one another process is creating.
const CREATION_WAIT: Duration = Duration::from_secs(2);

/// Refuse a folder given as the ledger (SQLite says "disk I/O error" of it).
fn not_a_folder(path: &Path) -> Result<(), StoreError> {
    if path.is_dir() {
        return Err(StoreError::Folder(path.to_path_buf()));
    }
    Ok(())
}

/// Whether `path` is an empty file modified within [`CREATION_WAIT`]: perhaps a ledger
/// another process is creating (an older empty file is a damaged one).
fn just_created_empty(path: &Path) -> bool {
    std::fs::metadata(path).is_ok_and(|m| {
        m.len() == 0
            && m.modified()
                .ok()
                .and_then(|t| t.elapsed().ok())
                .is_some_and(|age| age < CREATION_WAIT)
    })
}

/// Whether `e` is SQLite's "busy" or "locked": another process holds the lock at a moment
/// the busy handler is not asked (a fresh file switched to WAL, for one).
fn is_busy(e: &StoreError) -> bool {
    matches!(
        e,
        StoreError::Sql { cause, .. } if matches!(
            cause.sqlite_error_code(),
            Some(rusqlite::ErrorCode::DatabaseBusy) | Some(rusqlite::ErrorCode::DatabaseLocked)
        )
    )
}

/// Whether a ledger file exists at `path`, refusing an empty one ([`StoreError::Damaged`]:
/// SQLite would take it for a new database).
fn not_empty(path: &Path) -> Result<bool, StoreError> {
    match std::fs::metadata(path) {
        Ok(m) if m.len() == 0 => Err(StoreError::Damaged {
            path: path.to_path_buf(),
            why: "the file is empty (0 bytes), not a ledger (a failed copy or a truncated file?)"
                .into(),
        }),
        Ok(_) => Ok(true),
        Err(_) => Ok(false),
    }
}

/// Identity of a ledger's files ([`Store::file_identity`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LedgerFiles {
    db: Option<(u64, u64)>,
    wal: Option<(u64, u64)>,
}

impl Store {
    fn configure(conn: &Connection, path: &Path) -> Result<(), StoreError> {
        let e = sql_error(path);
        conn.busy_timeout(BUSY_TIMEOUT).map_err(e)?;
        conn.pragma_update(None, "foreign_keys", "ON").map_err(e)?;
        conn.pragma_update(None, "synchronous", "FULL").map_err(e)?;
        Ok(())
    }

    fn user_version(conn: &Connection, path: &Path) -> Result<u32, StoreError> {
        conn.pragma_query_value(None, "user_version", |r| r.get(0))
            .map_err(sql_error(path))
    }

    /// Open the ledger, creating it (and its folder) if missing, and migrate it. Two
    /// processes creating one ledger at once (two first `plan`s) wait for each other.
    pub fn open(path: &Path) -> Result<Store, StoreError> {
        not_a_folder(path)?;
        let t0 = std::time::Instant::now();
        loop {
            match Self::open_once(path) {
                Err(e) if is_busy(&e) && t0.elapsed() < BUSY_TIMEOUT => {}
                // An empty file may be one that another process has just created and is
                // about to write: a damaged ledger only if it stays empty.
                Err(StoreError::Damaged { .. })
                    if t0.elapsed() < CREATION_WAIT && just_created_empty(path) => {}
                r => return r,
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    fn open_once(path: &Path) -> Result<Store, StoreError> {
        if let Some(dir) = path.parent()
            && !dir.as_os_str().is_empty()
        {
            // An I/O failure, carried as SQLite's (the ledger's messages and hints).
            std::fs::create_dir_all(dir).map_err(|io| {
                sql_error(path)(rusqlite::Error::ToSqlConversionFailure(Box::new(io)))
            })?;
        }
        let existed = not_empty(path)?;
        let conn = Connection::open(path).map_err(sql_error(path))?;
        let mut s = Store {
            conn,
            path: path.to_path_buf(),
        };
        if existed {
            s.check_integrity()?;
        }
        s.migrate()?;
        Ok(s)
    }

    /// The identity (device, inode) of the ledger file and of its `-wal` file now, for
    /// [`Store::files_unchanged`].
    pub fn file_identity(&self) -> LedgerFiles {
        use std::os::unix::fs::MetadataExt;
        let id = |p: &Path| std::fs::metadata(p).ok().map(|m| (m.dev(), m.ino()));
        let mut wal = self.path.clone().into_os_string();
        wal.push("-wal");
        LedgerFiles {
            db: id(&self.path),
            wal: id(Path::new(&wal)),
        }
    }

    /// Whether the ledger's files are still the ones `before` saw. SQLite keeps the WAL
    /// file while any connection is open; deleted or replaced under an open connection,
    /// that connection goes on in a private copy no other process sees (a second run would
    /// take its jobs again), so a run that finds this stops.
    pub fn files_unchanged(&self, before: &LedgerFiles) -> bool {
        let now = self.file_identity();
        now.db == before.db && (before.wal.is_none() || now.wal == before.wal)
    }

    /// SQLite's `PRAGMA quick_check` (milliseconds for a campaign's ledger): a damaged file
    /// is refused with [`StoreError::Damaged`] before anything reads or writes it.
    pub fn check_integrity(&self) -> Result<(), StoreError> {
        self.conn
            .busy_timeout(BUSY_TIMEOUT)
            .map_err(sql_error(&self.path))?;
        let damaged = |why: String| StoreError::Damaged {
            path: self.path.clone(),
            why,
        };
        let rows: Vec<String> =
            match self
                .conn
                .prepare("PRAGMA quick_check(5)")
                .and_then(|mut q| {
                    q.query_map([], |r| r.get::<_, String>(0))?
                        .collect::<Result<Vec<_>, _>>()
                }) {
                Ok(r) => r,
                Err(e)
                    if matches!(
                        e.sqlite_error_code(),
                        Some(rusqlite::ErrorCode::DatabaseCorrupt)
                            | Some(rusqlite::ErrorCode::NotADatabase)
                    ) =>
                {
                    return Err(damaged(e.to_string()));
                }
                Err(e) => return Err(sql_error(&self.path)(e)),
            };
        if rows.len() == 1 && rows[0] == "ok" {
            return Ok(());
        }
        Err(damaged(format!("integrity check: {}", rows.join("; "))))
    }

    /// Open an existing ledger (error if missing) and migrate it.
    pub fn open_existing(path: &Path) -> Result<Store, StoreError> {
        not_a_folder(path)?;
        if !path.exists() {
            return Err(StoreError::Missing(path.to_path_buf()));
        }
        Self::open(path)
    }

    /// Open read-only for reading results (`campaign report` of another model's ledger):
    /// like [`Store::open_read_only`] but a ledger at an older schema is read as it is,
    /// never migrated (from schema 5 on, whose tables the report reads; the columns
    /// added since are not read by it).
    pub fn open_for_reading(path: &Path) -> Result<Store, StoreError> {
        not_a_folder(path)?;
        if !path.exists() {
            return Err(StoreError::Missing(path.to_path_buf()));
        }
        Self::open_read_only_from(path, 5)
    }

    /// Open read-only for inspection (dry runs): None when there is no ledger yet.
    pub fn open_read_only(path: &Path) -> Result<Option<Store>, StoreError> {
        not_a_folder(path)?;
        if !path.exists() {
            return Ok(None);
        }
        Self::open_read_only_from(path, SCHEMA_VERSION).map(Some)
    }

    /// Open an existing ledger read-only, check its integrity, and refuse a schema newer
    /// than this binary's or older than `oldest` (never migrated).
    fn open_read_only_from(path: &Path, oldest: u32) -> Result<Store, StoreError> {
        let conn = Connection::open_with_flags(path, OpenFlags::SQLITE_OPEN_READ_ONLY)
            .map_err(sql_error(path))?;
        conn.busy_timeout(BUSY_TIMEOUT).map_err(sql_error(path))?;
        not_empty(path)?;
        let store = Store {
            conn,
            path: path.to_path_buf(),
        };
        store.check_integrity()?;
        let v = Self::user_version(&store.conn, path)?;
        if v > SCHEMA_VERSION {
            return Err(StoreError::TooNew {
                path: path.to_path_buf(),
                found: v,
                known: SCHEMA_VERSION,
            });
        }
        if v < oldest {
            return Err(StoreError::NeedsMigration {
                path: path.to_path_buf(),
                found: v,
                known: SCHEMA_VERSION,
            });
        }
        Ok(store)
    }

    fn migrate(&mut self) -> Result<(), StoreError> {
        let path = self.path.clone();
        let e = sql_error(&path);
        // Refuse a newer database before changing anything, even pragmas.
        self.conn.busy_timeout(BUSY_TIMEOUT).map_err(e)?;
        let v = Self::user_version(&self.conn, &path)?;
        if v > SCHEMA_VERSION {
            return Err(StoreError::TooNew {
                path,
                found: v,
                known: SCHEMA_VERSION,
            });
        }
        Self::configure(&self.conn, &path)?;
        if v == SCHEMA_VERSION {
            return Ok(());
        }
        if v == 0 {
            // Fresh file: WAL once, persistent in the file.
            let mode: String = self
                .conn
                .query_row("PRAGMA journal_mode = WAL", [], |r| r.get(0))
                .map_err(e)?;
            if !mode.eq_ignore_ascii_case("wal") {
                eprintln!(
                    "warning: ledger {}: journal mode {mode}, not WAL (file system without shared memory?)",
                    path.display()
                );
            }
        }
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Exclusive)
            .map_err(e)?;
        // Re-read inside the lock: another process may have migrated meanwhile.
        let v: u32 = tx
            .pragma_query_value(None, "user_version", |r| r.get(0))
            .map_err(e)?;
        if v > SCHEMA_VERSION {
            return Err(StoreError::TooNew {
                path,
                found: v,
                known: SCHEMA_VERSION,
            });
        }
        for (n, _name, sql) in MIGRATIONS {
            if *n > v {
                tx.execute_batch(sql).map_err(e)?;
                if *n == 7 {
                    // Stage ids are blake3 of text SQL cannot form: filled here, in the
                    // same transaction.
                    super::stages::backfill(&tx).map_err(e)?;
                }
                tx.pragma_update(None, "user_version", n).map_err(e)?;
            }
        }
        tx.commit().map_err(e)?;
        Ok(())
    }

    /// The ledger file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The folder holding the ledger; checkpoint paths are relative to it.
    pub fn root(&self) -> PathBuf {
        match self.path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        }
    }

    /// Schema version of the open database.
    pub fn schema_version(&self) -> Result<u32, StoreError> {
        Self::user_version(&self.conn, &self.path)
    }
}
