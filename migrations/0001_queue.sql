-- The study queue: studies, their batches (the unit of work, leased with a fencing attempt) and
-- the workers seen. Times are Unix milliseconds (UTC).

CREATE TABLE studies (
    id               TEXT PRIMARY KEY,          -- UUID v7, time-ordered
    name             TEXT NOT NULL,
    definition       TEXT NOT NULL,             -- the definition as submitted (JSON)
    state            TEXT NOT NULL CHECK (state IN
                        ('pending', 'running', 'cancelling', 'succeeded', 'failed', 'cancelled')),
    error            TEXT,
    runs_per_row     INTEGER NOT NULL,
    values_per_row   INTEGER NOT NULL,          -- runs_per_row x outputs analysed
    runs_total       INTEGER NOT NULL,
    idempotency_key  TEXT UNIQUE,
    results          TEXT,                      -- the final results document (JSON), once aggregated
    claim_order      INTEGER NOT NULL DEFAULT 0, -- sequence of the last claim, for round-robin
    created_at       INTEGER NOT NULL,
    started_at       INTEGER,
    finished_at      INTEGER
);

CREATE INDEX studies_by_state ON studies (state, id);

CREATE TABLE batches (
    id                INTEGER PRIMARY KEY,
    study_id          TEXT NOT NULL REFERENCES studies (id) ON DELETE CASCADE,
    seq               INTEGER NOT NULL,           -- position in the study's plan
    phase_set         INTEGER NOT NULL,
    row_start         INTEGER NOT NULL,
    row_end           INTEGER NOT NULL,
    state             TEXT NOT NULL CHECK (state IN ('queued', 'leased', 'done', 'failed', 'cancelled')),
    attempt           INTEGER NOT NULL DEFAULT 0, -- fencing token, +1 on every claim
    failures          INTEGER NOT NULL DEFAULT 0, -- failed or expired attempts
    worker            TEXT,
    lease_expires_at  INTEGER,
    runs_done         INTEGER NOT NULL DEFAULT 0,
    last_error        TEXT,
    output            BLOB,                       -- f64 little-endian, bit-exact
    finished_at       INTEGER,
    UNIQUE (study_id, seq)
);

CREATE INDEX batches_queued ON batches (study_id, state, seq);
CREATE INDEX batches_leases ON batches (state, lease_expires_at);
CREATE INDEX batches_finished ON batches (finished_at) WHERE finished_at IS NOT NULL;

CREATE TABLE workers (
    id            TEXT PRIMARY KEY,
    first_seen    INTEGER NOT NULL,
    last_seen     INTEGER NOT NULL,
    batches_done  INTEGER NOT NULL DEFAULT 0
);
