#!/usr/bin/env bash
# Prints the Debian packages that provide the shared libraries the installed
# binaries and plugins link directly (their ELF NEEDED entries), one per
# line, sorted: what the runtime image must install.
#
#   docker/runtime-packages.sh PREFIX [PREFIX ...]
#
# Runs where the build happened (the Dockerfile's build stage), so every
# library resolves through ldconfig and dpkg -S knows its package. Fails
# when a library is not found or belongs to no package.
set -euo pipefail
[[ $# -ge 1 ]] || { echo "usage: $0 PREFIX [PREFIX ...]" >&2; exit 2; }
command -v objdump >/dev/null || { echo "$0: objdump (binutils) is required" >&2; exit 2; }
# Candidates: executables and shared objects; objdump skips what is not ELF.
mapfile -t files < <(find "$@" -type f \( -perm -u+x -o -name '*.so' -o -name '*.so.*' \))
[[ ${#files[@]} -gt 0 ]] || { echo "$0: no executables or shared objects under $*" >&2; exit 1; }
mapfile -t libs < <(for f in "${files[@]}"; do objdump -p "$f" 2>/dev/null | awk '$1 == "NEEDED" {print $2}' || true; done | sort -u)
[[ ${#libs[@]} -gt 0 ]] || { echo "$0: no dynamically linked ELF files under $*" >&2; exit 1; }
cache="$(ldconfig -p)"
status=0
pkgs=()
for lib in "${libs[@]}"; do
  path="$(awk -v l="$lib" '$1 == l {print $NF}' <<<"$cache" | head -n1)"
  if [[ -z "$path" ]]; then
    # One of our own shared libraries (none today: ours link statically) lives in the prefix.
    if [[ -n "$(find "$@" -name "$lib" -print -quit)" ]]; then continue; fi
    echo "$0: $lib (needed by the installed files) is not found by ldconfig" >&2
    status=1
    continue
  fi
  pkg="$( (dpkg -S "$(readlink -f "$path")" 2>/dev/null || dpkg -S "$path" 2>/dev/null || true) | head -n1 | cut -d: -f1)"
  if [[ -z "$pkg" ]]; then
    echo "$0: $path belongs to no Debian package" >&2
    status=1
    continue
  fi
  pkgs+=("$pkg")
done
printf '%s\n' "${pkgs[@]}" | sort -u
exit $status
