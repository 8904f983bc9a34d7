#!/usr/bin/env bash
# Set up everything `make demo` / `make test` need, on a fresh Debian/Ubuntu machine:
#   system packages (PostgreSQL + PostGIS; Chromium for browser tests), installed with
#   apt-get when missing and we are root, and a virtualenv at .venv with the project in it.
# Usage: scripts/bootstrap.sh [demo|test]
set -euo pipefail
cd "$(dirname "$0")/.."
purpose="${1:-demo}"

say() { printf '\033[1m==> %s\033[0m\n' "$*" >&2; }

have_postgis() {
    local v
    for initdb in /usr/lib/postgresql/*/bin/initdb; do
        [ -x "$initdb" ] || continue
        v=$(basename "$(dirname "$(dirname "$initdb")")")
        [ -f "/usr/share/postgresql/$v/extension/postgis.control" ] && return 0
    done
    return 1
}

postgis_packages() {
    # the PostGIS package that matches the installed (or default) PostgreSQL major version
    local v=""
    for d in /usr/lib/postgresql/*/bin/initdb; do
        [ -x "$d" ] && v=$(basename "$(dirname "$(dirname "$d")")")
    done
    if [ -z "$v" ] && command -v apt-cache >/dev/null; then
        v=$(apt-cache depends postgresql 2>/dev/null | sed -n 's/.*Depends: postgresql-\([0-9]\+\)$/\1/p' | head -n1)
    fi
    echo "postgresql postgresql-${v:-15}-postgis-3"
}

missing=()
have_postgis || missing+=($(postgis_packages))
if [ "$purpose" = test ] && ! command -v chromium >/dev/null; then missing+=(chromium); fi
command -v runuser >/dev/null || missing+=(util-linux)

if [ ${#missing[@]} -gt 0 ]; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
        say "installing system packages: ${missing[*]}"
        export DEBIAN_FRONTEND=noninteractive
        apt-get update -qq
        apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
        # the distribution's default cluster is not ours; we run our own
        if have_postgis; then :; else
            missing=($(postgis_packages)); apt-get install -y -qq "${missing[@]}" >/dev/null
        fi
    else
        echo "error: missing system packages: ${missing[*]}" >&2
        echo "install them with: sudo apt-get install ${missing[*]}" >&2
        exit 1
    fi
fi

PY="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
    say "creating the virtualenv .venv"
    "$PY" -m venv .venv
fi
stamp=.venv/.frictionmap-installed
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
    say "installing the project into .venv (pip install -e '.[dev]')"
    .venv/bin/python -m pip install -q --upgrade pip >/dev/null
    .venv/bin/python -m pip install -q -e '.[dev]'
    touch "$stamp"
fi
