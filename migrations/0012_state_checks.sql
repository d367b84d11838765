-- The states' CHECK constraints as comparisons, not `IN` lists (docs/service.md §6). SQLite
-- checks `state IN (5 or 6 constants)` by building a temporary b-tree of the constants on every
-- UPDATE that sets a state: 6 171 of them for 2 048 batches of the roundtrip bench (the claim's
-- and the hand-in's updates among them), each a b-tree opened, two zeroed pages, its inserts
-- and its close. A chain of `=` tests allows the same values and costs a few comparisons.
--
-- SQLite has no ALTER for a CHECK; its documented procedure for a change that existing rows
-- already satisfy is to edit the table's text in sqlite_schema (lang_altertable.html, "Making
-- Other Kinds Of Table Schema Changes"). The migration's hook then bumps the schema version so
-- that every connection parses the new text.
PRAGMA writable_schema = ON;
UPDATE sqlite_schema
SET sql = replace(sql,
    'CHECK (state IN (''queued'', ''leased'', ''done'', ''failed'', ''cancelled''))',
    'CHECK (state = ''queued'' OR state = ''leased'' OR state = ''done'' OR state = ''failed''
                             OR state = ''cancelled'')')
WHERE type = 'table' AND name = 'batches';
UPDATE sqlite_schema
SET sql = replace(sql,
    'CHECK (state IN
                        (''pending'', ''running'', ''cancelling'', ''succeeded'', ''failed'', ''cancelled''))',
    'CHECK (state = ''pending'' OR state = ''running'' OR state = ''cancelling''
                            OR state = ''succeeded'' OR state = ''failed'' OR state = ''cancelled'')')
WHERE type = 'table' AND name = 'studies';
PRAGMA writable_schema = OFF;
