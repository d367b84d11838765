-- A checksum of each stored output, written with it and verified on every read, so a damaged
-- page is found rather than served (docs/service.md §3.8).

ALTER TABLE batches ADD COLUMN output_checksum INTEGER;   -- FNV-1a 64 of `output`; NULL if stored before
