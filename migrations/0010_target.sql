-- Studies that stop when precise enough (docs/statistics.md §4.3): the progress of a target
-- study at its last checkpoint decided, which GET /v1/studies/{id} shows; NULL for a fixed
-- study and before the first decision.

ALTER TABLE studies ADD COLUMN target TEXT;   -- a TargetProgress document (JSON)
