#!/bin/sh
# run_out_of_tree.sh BUILD_DIR EXAMPLE_DIR CXX MAKE_PROGRAM GENERATOR
# Installs BUILD_DIR into a temporary prefix (outside any build tree, so only installed files
# are used), builds the example plugin against it and checks it loads and conforms.
set -eu
build=$1; example=$2; cxx=$3; make_program=$4; shift 4; generator="$*"
work=$(mktemp -d "${TMPDIR:-/tmp}/rheo-oot-XXXXXX")
trap 'rm -rf "$work"' EXIT
prefix="$work/prefix"
echo "== install $build -> $prefix"
cmake --install "$build" --prefix "$prefix" > "$work/install.log"
test -x "$prefix/bin/rheo" && test -x "$prefix/bin/rheo-conformance"
test -f "$prefix/include/rheo/plugin.hpp"

echo "== configure + build $example out of tree"
cmake -S "$example" -B "$work/build" -G "$generator" -DCMAKE_MAKE_PROGRAM="$make_program" \
  -DCMAKE_CXX_COMPILER="$cxx" -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH="$prefix" > "$work/configure.log" \
  || { cat "$work/configure.log"; exit 1; }
cmake --build "$work/build" || exit 1
test -f "$work/build/plugins/librheo_hold_heading.so"

echo "== load it by name"
"$prefix/bin/rheo" plugins --plugin-path "$work/build/plugins" > "$work/plugins.txt" || { cat "$work/plugins.txt"; exit 1; }
grep -q "^hold_heading (task)" "$work/plugins.txt" || { echo "hold_heading not listed:"; cat "$work/plugins.txt"; exit 1; }
"$prefix/bin/rheo" check "$example/scene.toml" --plugin-path "$work/build/plugins"
# Without --plugin-path it is not found, and the error names the plugin path.
if "$prefix/bin/rheo" check "$example/scene.toml" > "$work/missing.txt" 2>&1; then
  echo "the scene checked without --plugin-path"; exit 1
fi
grep -q "unknown task plugin 'hold_heading'" "$work/missing.txt" || { cat "$work/missing.txt"; exit 1; }

echo "== conformance"
"$prefix/bin/rheo-conformance" --plugin hold_heading --plugin-path "$work/build/plugins"
(cd "$work/build" && ctest --output-on-failure)
echo "out-of-tree plugin: built, loaded by name, conformant"
