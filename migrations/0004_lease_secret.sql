-- Leases bound to their holder: each claim draws a random secret, returned only to the worker
-- that claimed the batch; heartbeats, results, failures and releases must carry it.

ALTER TABLE batches ADD COLUMN lease_secret TEXT;   -- 32 hex digits; NULL while not leased
