-- Quorum: a sample of batches is computed twice, by two different workers, and committed only
-- when the two hand-ins agree bit for bit (docs/service.md §4.1).

ALTER TABLE batches ADD COLUMN quorum_output BLOB;   -- the first hand-in, held for a second worker's
ALTER TABLE batches ADD COLUMN quorum_worker TEXT;   -- who handed it in; the batch goes to any other
ALTER TABLE workers ADD COLUMN unreplicated INTEGER NOT NULL DEFAULT 0;  -- accepted hand-ins since its last held one
