#!/usr/bin/env bash
# Sets everything up (idempotent) and runs the main job on the embedded default.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/setup.sh"
exec "$root/.venv/bin/fiasco-sim" run "$@"
