-- One row the health probe rewrites, so `/healthz` proves the database still takes writes
-- (a file that became read-only, a full disk) rather than only that it can be read.

CREATE TABLE health (
    id         INTEGER PRIMARY KEY CHECK (id = 1),
    probed_at  INTEGER NOT NULL                 -- Unix ms of the last successful probe
);
