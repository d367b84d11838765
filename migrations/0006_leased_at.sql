-- When each batch's current lease began, so progress can spread a batch's runs over the time it
-- took: a rate that moves smoothly from the first heartbeat instead of jumping per batch.

ALTER TABLE batches ADD COLUMN leased_at INTEGER;   -- Unix ms of the last claim; NULL if never leased
