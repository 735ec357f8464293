-- Index of the cached mesh distance fields (SPEC section 2: per mesh content hash, method,
-- method parameters and source vertex). The field itself is a file under cache/fields/,
-- named by its key (gm_geofield_key); a row without its file, or a file without its row,
-- is simply a miss.

CREATE TABLE field_cache (
    key           TEXT PRIMARY KEY,    -- gm_geofield_key: digest-method-params-vertex
    mesh_digest   TEXT NOT NULL,
    method        TEXT NOT NULL,
    source_vertex INTEGER NOT NULL,
    bytes         INTEGER NOT NULL,
    created_ms    INTEGER NOT NULL,
    last_used_ms  INTEGER NOT NULL,
    hits          INTEGER NOT NULL DEFAULT 0
) STRICT;

CREATE INDEX field_cache_lru ON field_cache (last_used_ms);
CREATE INDEX field_cache_mesh ON field_cache (mesh_digest);
