#!/usr/bin/env bash
# A PostgreSQL server of the tests' own: a fresh data directory DIR, listening on
# 127.0.0.1:PORT only (and a Unix socket in DIR), trust authentication for the local
# user `postgres`. Installs Debian's `postgresql` package when the machine has no server
# (root only). Prints the server's URL on stdout; `bash DIR/stop` stops it. PORT
# defaults to a free one.
#
#   dir=$(mktemp -d); url=$(bash tests/postgres/start.sh "$dir")
#   export INS_HEALTH_TEST_POSTGRES="$url"     # the ledger tests then run on both backends
#   ...; bash "$dir/stop"
set -euo pipefail
dir=${1:?usage: start.sh DIR [PORT]}
port=${2:-$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')}

bin=""
find_bin() {
  for d in /usr/lib/postgresql/*/bin; do
    [ -x "$d/initdb" ] && bin="$d"
  done
  if [ -z "$bin" ] && command -v initdb >/dev/null 2>&1; then
    bin=$(dirname "$(command -v initdb)")
  fi
}
find_bin
if [ -z "$bin" ]; then
  if [ "$(id -u)" != 0 ]; then
    echo "start.sh: no PostgreSQL server here and not root to install Debian's postgresql" >&2
    exit 1
  fi
  echo "start.sh: installing Debian's postgresql" >&2
  apt-get update -qq >&2 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq postgresql >&2
  find_bin
fi
[ -n "$bin" ] || { echo "start.sh: no initdb after installing postgresql" >&2; exit 1; }

mkdir -p "$dir"
dir=$(cd "$dir" && pwd)
# The server refuses to run as root: as root, run it as the package's `postgres` user.
as_owner=()
if [ "$(id -u)" = 0 ]; then
  id postgres >/dev/null 2>&1 || useradd --system --no-create-home postgres
  chown postgres "$dir"
  chmod 700 "$dir"
  as_owner=(runuser -u postgres --)
fi
"${as_owner[@]}" "$bin/initdb" -D "$dir/data" -U postgres --auth=trust -E UTF8 >"$dir/initdb.log" 2>&1 \
  || { cat "$dir/initdb.log" >&2; exit 1; }
"${as_owner[@]}" "$bin/pg_ctl" -D "$dir/data" -l "$dir/server.log" -w -t 60 \
  -o "-c listen_addresses=127.0.0.1 -p $port -k $dir -c max_connections=100 -c fsync=off" start >&2 \
  || { cat "$dir/server.log" >&2; exit 1; }
printf '%s\n' "${as_owner[*]} $bin/pg_ctl -D $dir/data -m fast stop" >"$dir/stop"
"$bin/pg_isready" -h 127.0.0.1 -p "$port" -t 30 >&2
echo "postgresql://postgres@127.0.0.1:$port/postgres"
