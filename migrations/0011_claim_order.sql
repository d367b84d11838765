-- The lease path's lookups (docs/service.md §6), each an index seek whatever the crowd: the
-- claim's choice of study (claimable studies of one state in round-robin order, read off the
-- index rather than sorted on every lease), the round robin's MAX(claim_order) (otherwise a
-- scan of every study ever submitted, on every lease), and a worker's leased batches (counted
-- on every claim against --max-leases-per-worker: without it, a scan of every leased batch,
-- 10 000 of them with 10 000 workers).

CREATE INDEX studies_claim ON studies (state, claim_order, id);
CREATE INDEX studies_by_claim_order ON studies (claim_order);
CREATE INDEX batches_by_worker ON batches (worker, state);
