#!/usr/bin/env bash
# Lint every RTL module with Verilator -Wall, each as its own top (the package first).
set -euo pipefail
cd "$(dirname "$0")/.."
pkg=rtl/pm_pkg.sv
status=0
for f in rtl/*.sv; do
  [ "$f" = "$pkg" ] && continue
  top=$(basename "$f" .sv)
  others=$(ls rtl/*.sv | grep -v "^$pkg$")
  # shellcheck disable=SC2086
  if ! verilator --lint-only -Wall "$pkg" $others --top-module "$top"; then
    echo "lint: $top FAILED" >&2
    status=1
  fi
done
[ $status -eq 0 ] && echo "lint: all RTL modules clean (verilator --lint-only -Wall)"
exit $status
