-- Uploads, jobs and their artifacts. Bytes live in content-addressed files under the data
-- directory (blobs/sha256/ab/cdef...); rows hold their digests. Times are integer
-- milliseconds since the epoch, written by the daemon.

CREATE TABLE blob (
    digest     TEXT PRIMARY KEY,            -- sha256 hex of the bytes
    size       INTEGER NOT NULL,
    media_type TEXT NOT NULL,
    created_ms INTEGER NOT NULL
) STRICT;

CREATE TABLE mesh (
    id           TEXT PRIMARY KEY REFERENCES blob(digest),
    format       TEXT NOT NULL,
    vertices     INTEGER NOT NULL,
    faces        INTEGER NOT NULL,
    summary_json TEXT NOT NULL,             -- what POST /v1/meshes answered
    created_ms   INTEGER NOT NULL
) STRICT;

CREATE TABLE image (
    id           TEXT PRIMARY KEY REFERENCES blob(digest),
    format       TEXT NOT NULL,
    width        INTEGER NOT NULL,
    height       INTEGER NOT NULL,
    summary_json TEXT NOT NULL,
    created_ms   INTEGER NOT NULL
) STRICT;

CREATE TABLE job (
    seq              INTEGER PRIMARY KEY AUTOINCREMENT, -- order of submission
    id               TEXT NOT NULL UNIQUE,
    owner            TEXT NOT NULL DEFAULT '',          -- API key name
    mesh_id          TEXT NOT NULL REFERENCES mesh(id),
    image_id         TEXT NOT NULL REFERENCES image(id),
    k                INTEGER NOT NULL,
    constraints_json TEXT NOT NULL,
    params_json      TEXT NOT NULL,
    state            TEXT NOT NULL
                     CHECK (state IN ('queued', 'running', 'succeeded', 'failed', 'canceled')),
    cancel_requested INTEGER NOT NULL DEFAULT 0,
    priority         INTEGER NOT NULL DEFAULT 0,
    attempt          INTEGER NOT NULL DEFAULT 0,
    max_attempts     INTEGER NOT NULL,
    run_at_ms        INTEGER NOT NULL,                  -- not claimed before (retry backoff)
    lease_owner      TEXT,                              -- boot id of the daemon running it
    lease_expires_ms INTEGER,
    heartbeat_ms     INTEGER,
    stage            TEXT NOT NULL DEFAULT '',
    progress         REAL NOT NULL DEFAULT 0,
    rev              INTEGER NOT NULL,                  -- bumped on every visible change
    error_json       TEXT,
    metrics_json     TEXT,
    timings_json     TEXT,
    created_ms       INTEGER NOT NULL,
    started_ms       INTEGER,
    finished_ms      INTEGER
) STRICT;

CREATE INDEX job_claim ON job (state, priority, run_at_ms, seq);
CREATE INDEX job_owner_state ON job (owner, state);

CREATE TABLE artifact (
    job_seq    INTEGER NOT NULL REFERENCES job(seq) ON DELETE CASCADE,
    name       TEXT NOT NULL,
    digest     TEXT NOT NULL REFERENCES blob(digest),
    size       INTEGER NOT NULL,
    media_type TEXT NOT NULL,
    PRIMARY KEY (job_seq, name)
) STRICT;

-- Idempotency-Key of POST /v1/jobs: the same key and body give back the same job.
CREATE TABLE idempotency (
    owner       TEXT NOT NULL,
    key         TEXT NOT NULL,
    fingerprint TEXT NOT NULL,                          -- sha256 of the request body
    job_id      TEXT NOT NULL REFERENCES job(id) ON DELETE CASCADE,
    created_ms  INTEGER NOT NULL,
    PRIMARY KEY (owner, key)
) STRICT;
