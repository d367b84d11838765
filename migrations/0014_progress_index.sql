-- A study's batches by state in plan order, with when each finished and its runs done
-- (docs/service.md §6): the claim seeks its next queued batch in this index as before, and a
-- read of a running study now finds its progress (batches and runs by state) and its results'
-- version (done batches, the latest commit) in the index alone. Before, each read looked up
-- every batch's row: about 35 ms a status and results pair for 30 000 done batches of 60 000.
-- The claim and the hand-in change an entry they already rewrote (its state); a heartbeat now
-- rewrites its batch's entry too.
DROP INDEX batches_queued;
CREATE INDEX batches_queued ON batches (study_id, state, seq, finished_at, runs_done);
