#!/bin/sh
# Builds the example FMU (examples/fmu/linear: linear.c and modelDescription.xml) with the system
# C compiler and zips it:  sh examples/fmu/build.sh OUT.fmu [EXTRA CFLAGS...]
# (x86_64 Linux: the binary goes to binaries/linux64/linear.so; needs cc and python3's zipfile).
set -eu
here=$(cd "$(dirname "$0")" && pwd)
case "$1" in /*) out=$1 ;; *) out=$(pwd)/$1 ;; esac
shift
stage=$(mktemp -d)
trap 'rm -rf "$stage"' EXIT
mkdir -p "$stage/binaries/linux64" "$stage/sources"
# -ffp-contract=off: no fused multiply-add, so the law rounds as the Rust one does.
cc -shared -fPIC -O2 -ffp-contract=off -fvisibility=hidden -Wall -Wextra \
   -I "$here/../../processes/fmu/fmi2/headers" "$@" \
   -o "$stage/binaries/linux64/linear.so" "$here/linear/linear.c" -lm
cp "$here/linear/modelDescription.xml" "$stage/"
cp "$here/linear/linear.c" "$stage/sources/"
(cd "$stage" && python3 -m zipfile -c model.fmu modelDescription.xml binaries sources)
mv "$stage/model.fmu" "$out"
echo "built $out"
