-- The batches a worker handed in for the quorum, by worker (docs/service.md §6): a request that
-- claims for many names asks, for each, whether it has such a batch queued (a name may not take
-- its own), which without this index is a scan of every batch. Only held batches are in it: it
-- stays small, and an update of any other batch only tests its condition.
CREATE INDEX batches_held ON batches (quorum_worker, state) WHERE quorum_worker IS NOT NULL;
