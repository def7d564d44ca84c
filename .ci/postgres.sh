#!/usr/bin/env bash
# A throwaway PostgreSQL server for the service tests (marker `postgres`).
#
#   source .ci/postgres.sh           start; exports ANTID_TEST_POSTGRES_URL (+ _DATA, for stop)
#   eval "$(.ci/postgres.sh)"        the same, run as a command that prints the export lines
#   .ci/postgres.sh stop [DATADIR]   stop it and delete its files (DATADIR defaults to $ANTID_TEST_POSTGRES_DATA)
#
# Installs Debian's `postgresql` package when no server binaries are found (needs root and
# the Debian mirror), initdb's a cluster in a fresh temp dir owned by an unprivileged user
# (`postgres` when run as root), starts it on a free loopback port with password auth, and
# creates a database. Only the export lines go to stdout; progress goes to stderr.

if [[ "${BASH_SOURCE[0]}" != "$0" ]]; then
    # Sourced: do the work in a child shell (its `set -e` and traps stay out of the
    # caller's shell) and take over the variables it prints.
    _antid_pg_env=$(bash "${BASH_SOURCE[0]}" "$@") || return 1
    eval "$_antid_pg_env"
    unset _antid_pg_env
    return 0
fi
set -euo pipefail

say() { echo "postgres.sh: $*" >&2; }

pg_bindir() {
    local d
    d=$(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -n 1 || true)
    if [[ -n "$d" && -x "$d/initdb" && -x "$d/pg_ctl" ]]; then echo "$d"; return; fi
    if command -v initdb >/dev/null && command -v pg_ctl >/dev/null; then dirname "$(command -v initdb)"; fi
}

# Run a command as the unprivileged cluster owner (PostgreSQL refuses to run as root).
as_owner() {
    if [[ $(id -u) -eq 0 ]]; then runuser -u "$OWNER" -- "$@"; else "$@"; fi
}

if [[ "${1:-}" == "stop" ]]; then
    DATA=${2:-${ANTID_TEST_POSTGRES_DATA:?no data directory given and ANTID_TEST_POSTGRES_DATA is unset}}
    BIN=$(pg_bindir)
    OWNER=$(stat -c %U "$DATA")
    as_owner "$BIN/pg_ctl" -D "$DATA/data" -m fast -w stop >&2 || true
    rm -rf -- "$DATA"
    exit 0
fi

BIN=$(pg_bindir)
if [[ -z "$BIN" ]]; then
    [[ $(id -u) -eq 0 ]] || { say "no PostgreSQL server binaries and not root: install the postgresql package"; exit 1; }
    say "installing Debian's postgresql package"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq >&2
    # policy-rc.d 101: the package must not start its own cluster service; we run our own.
    if [[ ! -e /usr/sbin/policy-rc.d ]]; then
        printf '#!/bin/sh\nexit 101\n' > /usr/sbin/policy-rc.d && chmod +x /usr/sbin/policy-rc.d
        trap 'rm -f /usr/sbin/policy-rc.d' EXIT
    fi
    apt-get install -y -qq --no-install-recommends postgresql >&2
    BIN=$(pg_bindir)
    [[ -n "$BIN" ]] || { say "postgresql installed but no initdb/pg_ctl found"; exit 1; }
fi

if [[ $(id -u) -eq 0 ]]; then
    OWNER=postgres
    id "$OWNER" >/dev/null 2>&1 || useradd --system --no-create-home --shell /usr/sbin/nologin "$OWNER"
else
    OWNER=$(id -un)
fi

PORT=${ANTID_PG_PORT:-}
if [[ -z "$PORT" ]]; then
    for p in $(seq 55432 55531); do
        if ! (exec 3<>"/dev/tcp/127.0.0.1/$p") 2>/dev/null; then PORT=$p; break; fi
    done
    [[ -n "$PORT" ]] || { say "no free port in 55432-55531"; exit 1; }
fi

DATA=$(mktemp -d "${TMPDIR:-/tmp}/antid-pg.XXXXXX")
PASSWORD=$(head -c 18 /dev/urandom | base64 | tr -d '/+=' | head -c 20)
printf '%s\n' "$PASSWORD" > "$DATA/pwfile"
chmod 700 "$DATA"; chmod 600 "$DATA/pwfile"
[[ $(id -u) -ne 0 ]] || chown -R "$OWNER" "$DATA"

say "initdb in $DATA/data ($("$BIN/postgres" --version))"
as_owner "$BIN/initdb" -D "$DATA/data" -U antid --pwfile="$DATA/pwfile" -E UTF8 --locale=C.UTF-8 \
    --auth-local=scram-sha-256 --auth-host=scram-sha-256 >"$DATA/initdb.log" 2>&1 \
    || { cat "$DATA/initdb.log" >&2; exit 1; }
rm -f "$DATA/pwfile"
# fsync off: a test cluster, thrown away afterwards; the socket lives in DATA, not /run.
as_owner "$BIN/pg_ctl" -D "$DATA/data" -l "$DATA/server.log" -w -t 60 \
    -o "-c listen_addresses=127.0.0.1 -p $PORT -k $DATA -c fsync=off -c max_connections=200" start >&2 \
    || { cat "$DATA/server.log" >&2; exit 1; }
PGPASSWORD=$PASSWORD as_owner "$BIN/createdb" -h 127.0.0.1 -p "$PORT" -U antid antid_test

URL="postgresql+psycopg://antid:$PASSWORD@127.0.0.1:$PORT/antid_test"
say "PostgreSQL running on 127.0.0.1:$PORT (data $DATA)"
echo "export ANTID_TEST_POSTGRES_URL='$URL'"
echo "export ANTID_TEST_POSTGRES_DATA='$DATA'"
