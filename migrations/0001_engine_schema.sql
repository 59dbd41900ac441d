-- The engine's schema: batches of objects, their parts, the job queue with leases and attempt
-- history, content-addressed artifacts, validated grasps and per part/style rejection counts.
--
-- Job states (text + CHECK rather than an enum type, so adding a state is a plain migration):
--   available  waiting to be claimed once `scheduled_at` has passed (new, retried or released)
--   running    leased by a worker until `lease_expires_at`; `attempt` is the fencing token
--   completed  terminal, results committed in the same transaction
--   dead       terminal after `max_attempts` failures or a non-retryable error; operators may requeue
--   cancelled  terminal, the batch was cancelled (running workers learn it on their next heartbeat)

CREATE TABLE batches (
    id            uuid PRIMARY KEY,
    name          text NOT NULL DEFAULT '',
    -- 'active' or 'cancelled'; progress is derived from the jobs.
    state         text NOT NULL DEFAULT 'active' CHECK (state IN ('active', 'cancelled')),
    priority      integer NOT NULL DEFAULT 0,
    seed          bigint NOT NULL DEFAULT 0,
    -- Styles, initial poses per part, shard size and any pipeline configuration, as submitted.
    options       jsonb NOT NULL DEFAULT '{}'::jsonb,
    created_at    timestamptz NOT NULL DEFAULT now(),
    cancelled_at  timestamptz
);

-- Content-addressed blobs: the key is the lowercase hex SHA-256 of `data`, so a put is idempotent.
CREATE TABLE artifacts (
    sha256      text PRIMARY KEY CHECK (sha256 ~ '^[0-9a-f]{64}$'),
    media_type  text NOT NULL DEFAULT 'application/octet-stream',
    size_bytes  bigint NOT NULL CHECK (size_bytes >= 0),
    data        bytea NOT NULL,
    created_at  timestamptz NOT NULL DEFAULT now()
);
-- Large blobs are compressed out of line by TOAST; storing them compressed again gains nothing.
ALTER TABLE artifacts ALTER COLUMN data SET STORAGE EXTERNAL;

CREATE TABLE objects (
    id                 uuid PRIMARY KEY,
    batch_id           uuid NOT NULL REFERENCES batches (id) ON DELETE CASCADE,
    -- Name within the batch (file stem or manifest key).
    name               text NOT NULL,
    category           text NOT NULL DEFAULT '',
    mesh_sha256        text NOT NULL REFERENCES artifacts (sha256),
    -- Optional per-face part labels (SAMesh output) and part names, as uploaded.
    labels_sha256      text REFERENCES artifacts (sha256),
    part_names         text[] NOT NULL DEFAULT '{}',
    -- Filled by the prepare job: the prepared object artifact, normalising transform and summary
    -- (principal direction, convex piece count, …).
    prepared_sha256    text REFERENCES artifacts (sha256),
    transform          jsonb,
    info               jsonb NOT NULL DEFAULT '{}'::jsonb,
    created_at         timestamptz NOT NULL DEFAULT now(),
    prepared_at        timestamptz,
    UNIQUE (batch_id, name)
);
CREATE INDEX objects_category_idx ON objects (category, id);

CREATE TABLE parts (
    object_id   uuid NOT NULL REFERENCES objects (id) ON DELETE CASCADE,
    name        text NOT NULL,
    category    text NOT NULL DEFAULT '',
    -- Oriented bounding box in the normalised object frame (centre, axes, half extents; metres).
    obb         jsonb,
    info        jsonb NOT NULL DEFAULT '{}'::jsonb,
    PRIMARY KEY (object_id, name)
);

CREATE TABLE jobs (
    id                bigint GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
    batch_id          uuid NOT NULL REFERENCES batches (id) ON DELETE CASCADE,
    object_id         uuid REFERENCES objects (id) ON DELETE CASCADE,
    kind              text NOT NULL,
    -- Unique per logical job (e.g. `synthesize/<object>/<part>/<style>/<shard>`): DAG expansion
    -- inserts with ON CONFLICT DO NOTHING, so expanding twice creates nothing.
    dedupe_key        text NOT NULL UNIQUE,
    payload           jsonb NOT NULL DEFAULT '{}'::jsonb,
    priority          integer NOT NULL DEFAULT 0,
    state             text NOT NULL DEFAULT 'available'
                      CHECK (state IN ('available', 'running', 'completed', 'dead', 'cancelled')),
    -- Fencing token: bumped by every claim.
    attempt           integer NOT NULL DEFAULT 0,
    -- Failures (errors and expired leases) counted against `max_attempts`; releases do not count.
    failures          integer NOT NULL DEFAULT 0,
    max_attempts      integer NOT NULL DEFAULT 5 CHECK (max_attempts >= 1),
    rescues           integer NOT NULL DEFAULT 0,
    scheduled_at      timestamptz NOT NULL DEFAULT now(),
    lease_expires_at  timestamptz,
    worker_id         text,
    parent_job_id     bigint REFERENCES jobs (id) ON DELETE SET NULL,
    -- Small result summary written at completion (large outputs are artifacts).
    result            jsonb,
    last_error        text,
    created_at        timestamptz NOT NULL DEFAULT now(),
    started_at        timestamptz,
    finished_at       timestamptz
);
-- The claim walks this per batch: ready jobs by priority then age.
CREATE INDEX jobs_available_idx ON jobs (batch_id, priority DESC, id)
    WHERE state = 'available';
CREATE INDEX jobs_available_scheduled_idx ON jobs (scheduled_at) WHERE state = 'available';
CREATE INDEX jobs_running_lease_idx ON jobs (lease_expires_at) WHERE state = 'running';
CREATE INDEX jobs_batch_state_idx ON jobs (batch_id, state);
CREATE INDEX jobs_object_idx ON jobs (object_id);

-- One row per finished attempt: how it ended and why.
CREATE TABLE job_attempts (
    job_id       bigint NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    attempt      integer NOT NULL,
    worker_id    text,
    -- 'completed', 'failed', 'lease_expired', 'released', 'cancelled'
    outcome      text NOT NULL
                 CHECK (outcome IN ('completed', 'failed', 'lease_expired', 'released', 'cancelled')),
    error        text,
    retryable    boolean,
    started_at   timestamptz,
    finished_at  timestamptz NOT NULL DEFAULT now(),
    PRIMARY KEY (job_id, attempt)
);
-- Failure and rescue totals for metrics read only the (rare) unhappy attempts.
CREATE INDEX job_attempts_unhappy_idx ON job_attempts (outcome)
    WHERE outcome IN ('failed', 'lease_expired');

-- Validated grasps. One column per filterable field plus the whole record
-- (`dexgrasp_format::GraspRecord`, the CLI's JSON Lines field names) as jsonb.
CREATE TABLE grasps (
    id               bigint GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
    object_id        uuid NOT NULL REFERENCES objects (id) ON DELETE CASCADE,
    batch_id         uuid NOT NULL REFERENCES batches (id) ON DELETE CASCADE,
    job_id           bigint REFERENCES jobs (id) ON DELETE SET NULL,
    category         text NOT NULL,
    part             text NOT NULL,
    style            text NOT NULL,
    q1               double precision,
    pen_mm           double precision,
    spen_mm          double precision,
    contact_fingers  text[] NOT NULL DEFAULT '{}',
    caption          text NOT NULL DEFAULT '',
    seed             bigint NOT NULL,
    init_index       bigint NOT NULL,
    valid            boolean NOT NULL DEFAULT false,
    record           jsonb NOT NULL,
    created_at       timestamptz NOT NULL DEFAULT now(),
    -- Re-ingesting the same candidate is a no-op.
    CONSTRAINT grasps_candidate_key UNIQUE (object_id, part, style, seed, init_index)
);
-- Keyset pagination (`id > cursor`) under the common filters.
CREATE INDEX grasps_batch_idx ON grasps (batch_id, id);
CREATE INDEX grasps_category_idx ON grasps (category, id);
CREATE INDEX grasps_part_style_idx ON grasps (part, style, id);
CREATE INDEX grasps_fingers_idx ON grasps USING gin (contact_fingers);

-- Per object, part and style: how many candidates were validated and how many passed.
CREATE TABLE part_yields (
    object_id   uuid NOT NULL REFERENCES objects (id) ON DELETE CASCADE,
    batch_id    uuid NOT NULL REFERENCES batches (id) ON DELETE CASCADE,
    part        text NOT NULL,
    style       text NOT NULL,
    candidates  bigint NOT NULL DEFAULT 0 CHECK (candidates >= 0),
    valid       bigint NOT NULL DEFAULT 0 CHECK (valid >= 0),
    PRIMARY KEY (object_id, part, style)
);

-- Per object, part and style: how many candidates each rejection reason removed.
CREATE TABLE rejection_counts (
    object_id  uuid NOT NULL REFERENCES objects (id) ON DELETE CASCADE,
    batch_id   uuid NOT NULL REFERENCES batches (id) ON DELETE CASCADE,
    part       text NOT NULL,
    style      text NOT NULL,
    reason     text NOT NULL,
    count      bigint NOT NULL DEFAULT 0 CHECK (count >= 0),
    PRIMARY KEY (object_id, part, style, reason)
);
CREATE INDEX rejection_counts_batch_idx ON rejection_counts (batch_id);
CREATE INDEX part_yields_batch_idx ON part_yields (batch_id);
