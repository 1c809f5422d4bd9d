#!/usr/bin/env bash
# Lint every RTL module with Verilator -Wall, each as its own top (the package first).
set -euo pipefail
cd "$(dirname "$0")/.."
pkg="rtl/pm_pkg.sv rtl/pm_pg_pkg.sv rtl/pm_ctrl_pkg.sv"
status=0
for f in rtl/*.sv; do
  case "$f" in *_pkg.sv) continue ;; esac
  top=$(basename "$f" .sv)
  others=$(ls rtl/*.sv | grep -v "_pkg.sv$")
  # shellcheck disable=SC2086
  if ! verilator --lint-only -Wall -Irtl $pkg $others --top-module "$top"; then
    echo "lint: $top FAILED" >&2
    status=1
  fi
done
[ $status -eq 0 ] && echo "lint: all RTL modules clean (verilator --lint-only -Wall)"
exit $status
