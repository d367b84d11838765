-- Verified workers: a worker whose handed-in values differ from the server's recomputation is
-- quarantined; its leases are refused from then on.

ALTER TABLE workers ADD COLUMN quarantined_at INTEGER;   -- Unix ms, NULL while trusted
ALTER TABLE workers ADD COLUMN quarantine_reason TEXT;   -- the mismatch found, for a person
