-- The convergence check of each study's pilot runs (docs/physics.md §8), run by the server off
-- the request path once the study is accepted; NULL until it has run.

ALTER TABLE studies ADD COLUMN convergence TEXT;   -- a StudyConvergence document (JSON)
