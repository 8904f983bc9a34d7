#!/bin/sh
# Container entrypoint: wait for the database, migrate it, then run the given command
# (default: serve). The same programs and settings as the native `make demo`.
set -eu
: "${DATABASE_URL:?DATABASE_URL must point at the PostGIS service}"
tries=0
until frictionmap db upgrade; do
    tries=$((tries + 1))
    if [ "$tries" -ge "${DB_WAIT_TRIES:-30}" ]; then
        echo "database not reachable after $tries tries" >&2
        exit 1
    fi
    sleep 2
done
if [ "$#" -eq 0 ]; then
    set -- frictionmap serve --host 0.0.0.0 --port "${FRICTIONMAP_PORT:-8000}" --no-migrate
fi
exec "$@"
