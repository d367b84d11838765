//! The state codec: how batch states, study states, outputs and ids are written to the store
//! and read back, so no SQL statement spells a state by hand.

use crate::store::StoreError;
use rusqlite::types::{FromSql, FromSqlError, FromSqlResult, ToSql, ToSqlOutput, ValueRef};
use rusqlite::Row;
use uuid::Uuid;
use vbi_shared::api::StudyState;
use vbi_shared::batch::BatchSpec;

/// Where a batch is in its life cycle; stored as its name in `batches.state` (the names the
/// schema's `CHECK` allows).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BatchState {
    /// Waiting to be claimed.
    Queued,
    /// Claimed by a worker; fenced by its attempt until the lease expires.
    Leased,
    /// Its result is committed.
    Done,
    /// Failed `max_attempts` times (its study failed with it).
    Failed,
    /// Dropped by a cancellation or by the failure of another batch of its study.
    Cancelled,
}

impl BatchState {
    /// Every state, in life-cycle order.
    pub const ALL: [BatchState; 5] = [
        BatchState::Queued,
        BatchState::Leased,
        BatchState::Done,
        BatchState::Failed,
        BatchState::Cancelled,
    ];

    /// The state's name in the database.
    pub fn as_str(self) -> &'static str {
        match self {
            BatchState::Queued => "queued",
            BatchState::Leased => "leased",
            BatchState::Done => "done",
            BatchState::Failed => "failed",
            BatchState::Cancelled => "cancelled",
        }
    }

    /// The states of a batch not yet done: while any batch of a study is in one, the study is
    /// not complete.
    pub const OPEN: [BatchState; 4] = [
        BatchState::Queued,
        BatchState::Leased,
        BatchState::Failed,
        BatchState::Cancelled,
    ];

    /// Parses a name written by [`BatchState::as_str`].
    pub fn parse(name: &str) -> Option<BatchState> {
        BatchState::ALL.into_iter().find(|s| s.as_str() == name)
    }
}

impl ToSql for BatchState {
    fn to_sql(&self) -> rusqlite::Result<ToSqlOutput<'_>> {
        Ok(self.as_str().into())
    }
}

impl FromSql for BatchState {
    fn column_result(value: ValueRef<'_>) -> FromSqlResult<Self> {
        let name = value.as_str()?;
        BatchState::parse(name)
            .ok_or_else(|| FromSqlError::Other(format!("unknown batch state {name:?}").into()))
    }
}

/// Encodes outputs as f64 little-endian bytes: exact, and compact.
pub fn encode_values(values: &[f64]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// The checksum stored beside an output (FNV-1a, 64 bits, as SQLite's signed integer): any
/// change of its bytes changes it with probability 1 - 2^-64, so a damaged page is found when
/// the output is read (docs/service.md §3.8).
pub fn checksum(bytes: &[u8]) -> i64 {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        hash ^= u64::from(b);
        hash = hash.wrapping_mul(0x0100_0000_01b3);
    }
    hash as i64
}

/// Decodes [`encode_values`]'s bytes.
pub fn decode_values(bytes: &[u8]) -> Vec<f64> {
    bytes
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("chunks of 8 bytes")))
        .collect()
}

/// The rows of a batch from the columns `phase_set, row_start, row_end` of a row, the first
/// at `at`.
pub fn read_spec(r: &Row<'_>, at: usize) -> rusqlite::Result<BatchSpec> {
    Ok(BatchSpec {
        phase_set: r.get(at)?,
        row_start: r.get(at + 1)?,
        row_end: r.get(at + 2)?,
    })
}

/// Parses an id the store wrote.
pub fn parse_id(id: &str) -> Result<Uuid, StoreError> {
    Uuid::parse_str(id).map_err(|e| StoreError::Corrupt(format!("bad study id {id:?}: {e}")))
}

/// Parses a study state the store wrote.
pub fn parse_study_state(name: &str) -> Result<StudyState, StoreError> {
    StudyState::parse(name)
        .ok_or_else(|| StoreError::Corrupt(format!("unknown study state {name:?}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_checksum_is_fnv1a_64() {
        // The published test vectors of FNV-1a, 64 bits.
        assert_eq!(checksum(b"") as u64, 0xcbf2_9ce4_8422_2325);
        assert_eq!(checksum(b"a") as u64, 0xaf63_dc4c_8601_ec8c);
        assert_eq!(checksum(b"foobar") as u64, 0x8594_4171_f739_67e8);
    }
}
