#!/usr/bin/env bash
# Mutation testing of the control-law modules (mutmut 3, one worker): prints, per module, the
# mutants made, killed and survived. Not part of CI (tens of minutes for all modules).
#   scripts/mutation.sh                 # the chapter 2 planar law modules
#   scripts/mutation.sh all             # every law module (docs/testing.md)
#   scripts/mutation.sh wam_control/quaternion.py --basetemp /tmp/me_mut
set -euo pipefail
cd "$(dirname "$0")/.."
.venv/bin/python -c "import mutmut" 2>/dev/null || .venv/bin/pip install -q "mutmut>=3.3,<4"
exec .venv/bin/python scripts/mutation.py "$@"
