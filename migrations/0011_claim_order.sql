-- The claim's choice of study (docs/service.md §6): claimable studies of one state in
-- round-robin order, read off this index rather than sorted on every lease.

CREATE INDEX studies_claim ON studies (state, claim_order, id);
