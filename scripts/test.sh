#!/usr/bin/env bash
# road2track tests: sets up (idempotent), then runs every test, lint included, with pytest.
# Extra arguments go to pytest, e.g.  bash scripts/test.sh -k msdv -x
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)
bash "$ROOT/scripts/setup.sh"
cd "$ROOT"
exec "$ROOT/.venv/bin/python" -m pytest "$@"
