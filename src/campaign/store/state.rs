//! [`JobState`]: the state of a job (`jobs.state`) or of one of its stages
//! (`job_stages.state`), stored as its lower-case name.

use rusqlite::types::{FromSql, FromSqlError, FromSqlResult, ToSql, ValueRef};

/// A job's state in the ledger (`jobs.state`); a stage's state (`job_stages.state`) takes
/// the same values. Stored as its [`JobState::name`] (the names the schema's `CHECK`
/// allows): the SQL of the ledger matches these names, and binds a `JobState` where Rust
/// decides the state written.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum JobState {
    /// Waiting for a worker (or a stage not started).
    Pending,
    /// Held by a worker's lease, or by a Slurm task (or a stage in progress).
    Running,
    /// Finished.
    Done,
    /// Failed, with its error; retried on request.
    Failed,
}

impl JobState {
    /// Every state, in lifecycle order.
    pub const ALL: [JobState; 4] = [
        JobState::Pending,
        JobState::Running,
        JobState::Done,
        JobState::Failed,
    ];

    /// The stored, lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            JobState::Pending => "pending",
            JobState::Running => "running",
            JobState::Done => "done",
            JobState::Failed => "failed",
        }
    }

    /// Parse a stored name.
    pub fn from_name(s: &str) -> Option<JobState> {
        JobState::ALL.into_iter().find(|k| k.name() == s)
    }
}

/// The name; padded to the formatter's width (tables).
impl std::fmt::Display for JobState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.name())
    }
}

/// Reads a stored name; any other text is a conversion error.
impl FromSql for JobState {
    fn column_result(v: ValueRef<'_>) -> FromSqlResult<Self> {
        let s = v.as_str()?;
        JobState::from_name(s)
            .ok_or_else(|| FromSqlError::Other(format!("unknown job state {s:?}").into()))
    }
}

/// Binds the name.
impl ToSql for JobState {
    fn to_sql(&self, a: rusqlite::types::Assign) -> rusqlite::Result<()> {
        self.name().to_sql(a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rusqlite::Connection;

    /// The names are the ones the schema's CHECK constraints allow, for jobs and stages.
    #[test]
    fn names_are_the_schema_states() {
        let sql = include_str!("../../../schema/0001_init.sql");
        let check = "CHECK (state IN ('pending', 'running', 'done', 'failed'))";
        assert_eq!(sql.matches(check).count(), 2, "jobs and job_stages");
        let names: Vec<String> = JobState::ALL
            .iter()
            .map(|s| format!("'{}'", s.name()))
            .collect();
        assert!(check.contains(&names.join(", ")));
        for s in JobState::ALL {
            assert_eq!(JobState::from_name(s.name()), Some(s));
            assert_eq!(
                serde_json::to_string(&s).unwrap(),
                format!("\"{}\"", s.name())
            );
        }
        assert_eq!(JobState::from_name("retired"), None);
        assert_eq!(format!("[{:>8}]", JobState::Done), "[    done]");
    }

    /// Bound as its name, read back from it; other text is refused.
    #[test]
    fn round_trips_through_sqlite() {
        let c = Connection::open_in_memory().unwrap();
        for s in JobState::ALL {
            let (text, back): (String, JobState) = c
                .query_row("SELECT ?1, ?1", [s], |r| Ok((r.get(0)?, r.get(1)?)))
                .unwrap();
            assert_eq!((text.as_str(), back), (s.name(), s));
        }
        let bad = c.query_row("SELECT 'retired'", [], |r| r.get::<_, JobState>(0));
        assert!(bad.is_err());
    }
}
